"""bioloid: the digital twin of the ROBOTIS Bioloid humanoid.

Layers, bottom-up: ``protocol`` (bytes) → ``bus`` → ``servo`` → ``robots`` (body data and
model generators) → ``dynamics`` (n-link chain) → ``control`` → ``identification`` →
``simulation`` → ``viz`` → ``cli``. A layer imports only the layers below it.
"""

from __future__ import annotations

__version__ = "0.1.0"

__all__ = ["__version__"]
