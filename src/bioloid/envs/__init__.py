"""The twin as Gymnasium environments on the AX-12 robot: the gymnast's handstand and swing-up,
the humanoid standing and walking.

Importing this package registers ``bioloid/Handstand-v0``, ``bioloid/Swingup-v0``,
``bioloid/HumanoidStand-v0`` and ``bioloid/HumanoidWalk-v0``
(:func:`~bioloid.envs.registration.register_envs`), and so does ``import gymnasium`` once
bioloid is installed (the plugin hook, :mod:`bioloid._gymnasium_hook`). The classes are
imported on first use. See docs/envs.md.
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

from bioloid.envs.registration import ENVS, register_envs

#: Where each public name lives; imported on first use (PEP 562), so that the registration,
#: which Gymnasium's import runs through the plugin hook, imports no environment module.
_LAZY = {
    "GymnastEnv": "gymnast",
    "HandstandEnv": "gymnast",
    "SwingupEnv": "gymnast",
    "measurement": "gymnast",
    "observation": "gymnast",
    "HumanoidStandEnv": "humanoid",
    "HumanoidWalkEnv": "humanoid_walk",
    "PosePolicy": "humanoid_walk",
    "GymnastOptions": "options",
    "resolve_options": "options",
    "GymnastVectorEnv": "vector",
    "HandstandVectorEnv": "vector",
    "SwingupVectorEnv": "vector",
    "ControllerPolicy": "wrappers",
    "PolicyController": "wrappers",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(import_module(f"bioloid.envs.{_LAZY[name]}"), name)
    raise AttributeError(f"module 'bioloid.envs' has no attribute {name!r}")


__all__ = [
    "ENVS",
    "ControllerPolicy",
    "GymnastEnv",
    "GymnastOptions",
    "GymnastVectorEnv",
    "HandstandEnv",
    "HandstandVectorEnv",
    "HumanoidStandEnv",
    "HumanoidWalkEnv",
    "PolicyController",
    "PosePolicy",
    "SwingupEnv",
    "SwingupVectorEnv",
    "measurement",
    "observation",
    "register_envs",
    "resolve_options",
]

register_envs()
