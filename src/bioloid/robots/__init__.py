"""Robot data (package data, SI) and the views generated from it.

``load_chain_robot("gymnast")`` gives the gymnast; any TOML file with the same schema
stands wherever ``"gymnast"`` does. ``load_humanoid()`` gives the 19-block walking humanoid.
A chain robot builds the :class:`bioloid.dynamics.ChainParameters` its dynamics compute
with (:meth:`ChainRobot.view`).
"""

from __future__ import annotations

from bioloid.robots.humanoid import HumanoidBlock, HumanoidRobot, load_humanoid
from bioloid.robots.model import (
    ChainRobot,
    JointData,
    LinkData,
    load_chain_robot,
    robot_names,
)

__all__ = [
    "ChainRobot",
    "HumanoidBlock",
    "HumanoidRobot",
    "JointData",
    "LinkData",
    "load_chain_robot",
    "load_humanoid",
    "robot_names",
]
