"""bioloid: the digital twin of the ROBOTIS Bioloid humanoid.

Layers, bottom-up (docs/architecture.md): ``protocol`` (bytes) → ``bus`` → ``servo`` →
``dynamics`` (the n-link chain) → ``robots`` (body data and model generators) → ``control`` →
``identification`` → ``motions``, ``locomotion`` → ``simulation`` → ``studies`` → ``run``,
``envs`` → ``viz`` → ``cli``. A layer imports only the layers below it.
"""

from __future__ import annotations

__version__ = "0.1.0"

__all__ = ["__version__"]
