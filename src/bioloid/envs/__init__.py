"""The twin as Gymnasium environments on the AX-12 robot: the gymnast's handstand and swing-up,
the humanoid standing.

Importing this package registers ``bioloid/Handstand-v0``, ``bioloid/Swingup-v0`` and
``bioloid/HumanoidStand-v0``
(:func:`~bioloid.envs.registration.register_envs`); ``gymnasium.make("bioloid.envs:
bioloid/Handstand-v0")`` imports it itself. See docs/envs.md.
"""

from __future__ import annotations

from bioloid.envs.gymnast import (
    GymnastEnv,
    HandstandEnv,
    SwingupEnv,
    measurement,
    observation,
)
from bioloid.envs.humanoid import HumanoidStandEnv
from bioloid.envs.options import GymnastOptions, resolve_options
from bioloid.envs.registration import ENVS, register_envs
from bioloid.envs.vector import GymnastVectorEnv, HandstandVectorEnv, SwingupVectorEnv
from bioloid.envs.wrappers import ControllerPolicy, PolicyController

__all__ = [
    "ENVS",
    "ControllerPolicy",
    "GymnastEnv",
    "GymnastOptions",
    "GymnastVectorEnv",
    "HandstandEnv",
    "HandstandVectorEnv",
    "HumanoidStandEnv",
    "PolicyController",
    "SwingupEnv",
    "SwingupVectorEnv",
    "measurement",
    "observation",
    "register_envs",
    "resolve_options",
]

register_envs()
