"""Trajectories for the pictures: motions whose geometry is known in closed form."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bioloid.simulation.trajectory import Trajectory

JOINTS = ("hands", "shoulders", "hips")


def make_traj(
    duration: float = 1.0,
    dt: float = 0.01,
    lean0: float = 0.4,
    lean1: float = -0.4,
    robot: str = "gymnast",
    scenario: str = "viz-test",
) -> Trajectory:
    """The gymnast swinging from a lean of ``lean0`` to ``lean1`` (rad from the handstand),
    shoulders and hips bending on the way; rates are the exact derivatives."""
    t = np.arange(0.0, duration + 1e-12, dt)
    s = 0.5 - 0.5 * np.cos(math.pi * t / duration)  # 0 → 1 smoothly
    sd = 0.5 * math.pi / duration * np.sin(math.pi * t / duration)
    q = np.column_stack(
        [
            math.pi / 2 + lean0 + (lean1 - lean0) * s,
            0.6 * np.sin(math.pi * s),
            0.5 * np.sin(math.pi * s),
        ]
    )
    qd = np.column_stack(
        [
            (lean1 - lean0) * sd,
            0.6 * math.pi * np.cos(math.pi * s) * sd,
            0.5 * math.pi * np.cos(math.pi * s) * sd,
        ]
    )
    u = np.column_stack([np.sin(2 * math.pi * t), 0.5 * np.cos(2 * math.pi * t)])
    return Trajectory(
        t=t,
        q=q,
        qd=qd,
        u=u,
        u_cmd=1.1 * u,
        joint_names=JOINTS,
        actuated=(False, True, True),
        robot=robot,
        meta={"scenario": scenario},
    )


@pytest.fixture
def swing() -> Trajectory:
    """One second of swinging through the handstand, 100 Hz."""
    return make_traj()
