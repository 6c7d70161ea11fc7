"""The capture point's deviation from the plan, from the servos' encoders and the torso's tilt.

The linear inverted pendulum's capture point ξ = c + ċ/ω (ω = √(g/z_c)) is where the robot
must step to come to rest over its foot (Pratt et al. 2006; the "divergent component of
motion"). The walk knows the planned CoM relative to the support foot; the robot measures
its own: the stance leg's six Present Positions give the sole point in the torso's frame
(:meth:`~bioloid.locomotion.kinematics.LegKinematics.forward`), all eighteen the whole body's
CoM in it (:meth:`~bioloid.locomotion.pattern.WalkPattern.body_com`), and the tilt estimate
turns the difference into the heading frame (x forward, y left, horizontal):

    e = R(roll, pitch)·(c_b(q) − p_b(q))  −  (c_b(q_ref) − p_b(q_ref)),

the same kinematics on the plan's joint angles taking off what the plan itself does. Its rate
ė is the difference of successive samples through a first-order low-pass (the encoders'
0.29° steps over a 0.15 m leg are 0.8 mm; differenced at 100 Hz that is 0.08 m/s of noise),
and the capture point's deviation δξ = e + ė/ω. The reference foot is the one carrying the
robot: the stance foot in single support, in double support the one that stays down next;
at a change the difference starts again (the rate is kept).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from bioloid.errors import InputError
from bioloid.locomotion.kinematics import Side, rpy_matrix
from bioloid.locomotion.pattern import WalkPattern
from bioloid.units import FloatArray

__all__ = ["CaptureEstimator"]


class CaptureEstimator:
    """The capture point's deviation from the plan (see the module docstring).

    Parameters
    ----------
    pattern
        The walk's pattern (its legs, its robot, its CoM height).
    rate_tau
        The rate's low-pass time constant (s).
    """

    def __init__(self, pattern: WalkPattern, rate_tau: float = 0.03) -> None:
        if not (math.isfinite(rate_tau) and rate_tau > 0):
            raise InputError(f"rate_tau must be > 0 s, got {rate_tau!r}")
        self.pattern = pattern
        self.omega = 1.0 / pattern.params.time_constant
        """The pendulum's √(g/z_c) (1/s)."""
        self.rate_tau = float(rate_tau)
        ids = pattern.robot.servo_ids
        legs = pattern.legs
        self._index = {
            side: np.array([ids.index(s) for s in legs.leg(side).servo_ids])
            for side in ("left", "right")
        }
        self.reset()

    def reset(self) -> None:
        """Forget the last sample and the rate."""
        self.deviation = np.zeros(2)
        """The CoM's deviation e from the plan relative to the reference foot (m, heading)."""
        self.rate = np.zeros(2)
        """Its filtered rate ė (m/s)."""
        self._side: Side | None = None

    def com_over_foot(self, q: ArrayLike, side: Side, tilt: ArrayLike = (0.0, 0.0)) -> FloatArray:
        """The whole body's CoM less the ``side`` sole point, heading frame (m; x, y, z), for
        the 18 joint angles ``q`` (servo-id order) and the torso's (roll, pitch)."""
        qa = np.asarray(q, dtype=float)
        left, right = qa[self._index["left"]], qa[self._index["right"]]
        leg = self.pattern.legs.leg(side)
        sole = leg.hip_origin + leg.forward(left if side == "left" else right).position
        r = np.asarray(tilt, dtype=float)
        out: FloatArray = rpy_matrix(float(r[0]), float(r[1]), 0.0) @ (
            self.pattern.body_com(left, right) - sole
        )
        return out

    def update(
        self, dt: float, q: ArrayLike, q_ref: ArrayLike, side: Side, tilt: ArrayLike
    ) -> FloatArray:
        """One sample: the measured and the planned joint angles, the reference foot, the
        tilt estimate; returns the capture point's deviation δξ (m, heading frame, x and y)."""
        e = (self.com_over_foot(q, side, tilt) - self.com_over_foot(q_ref, side))[:2]
        if self._side == side:
            a = dt / (self.rate_tau + dt)
            self.rate = (1.0 - a) * self.rate + a * (e - self.deviation) / dt
        self._side = side
        self.deviation = e
        out: FloatArray = e + self.rate / self.omega
        return out
