"""Locomotion: the humanoid's walking pattern, piece by piece (docs/locomotion.md).

* :mod:`~bioloid.locomotion.params`: :class:`GaitParams`, every gait parameter (SI);
* :mod:`~bioloid.locomotion.kinematics`: the 6-DOF leg's forward and closed-form inverse
  kinematics from the robot data;
* :mod:`~bioloid.locomotion.footsteps`: footstep plans from a velocity command;
* :mod:`~bioloid.locomotion.preview`: ZMP preview control on the cart-table (Kajita 2003);
* :mod:`~bioloid.locomotion.swing`: swing-foot trajectories;
* :mod:`~bioloid.locomotion.pattern`: :class:`WalkPattern`, the pieces together into the 18
  joint angles over time (open loop; the stabiliser is still to come).

It may import from control/robots and below, never from simulation (docs/architecture.md).
"""

from bioloid.locomotion.footsteps import (
    Footstep,
    FootstepPlan,
    VelocityCommand,
    plan_footsteps,
    steps_for_distance,
)
from bioloid.locomotion.kinematics import FootPose, LegKinematics, Legs
from bioloid.locomotion.params import GaitParams
from bioloid.locomotion.pattern import WalkPattern, WalkSample
from bioloid.locomotion.preview import CoMTrajectory, PreviewGains, plan_com, preview_gains

__all__ = [
    "CoMTrajectory",
    "FootPose",
    "Footstep",
    "FootstepPlan",
    "GaitParams",
    "LegKinematics",
    "Legs",
    "PreviewGains",
    "VelocityCommand",
    "WalkPattern",
    "WalkSample",
    "plan_com",
    "plan_footsteps",
    "preview_gains",
    "steps_for_distance",
]
