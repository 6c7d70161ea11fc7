"""The ``bioloid`` command line: a thin layer over the library."""
