"""The thesis's balancing controllers: continuous LQR (§6.1-6.2) and DLQR (§6.3-6.4).

Both are linear state feedback ``u = −K·(x − x_ref)`` on the thesis's state
``x = [q1, q2, q3, q̇1, q̇2, q̇3]`` shifted by the set point
``x_ref = [π/2 + α1, α2, α3, 0, 0, 0]``, where α is the *angle compensation* of §6.2:

* ``"none"``: α = 0, the handstand of the model of chapter 5 (Fig. 6.2a).
* ``"hands"``: α1 = the angle of the whole CoG from the vertical in the handstand, computed
  from the real CoG offsets (Fig. 6.1), α2 = α3 = 0 (Figs. 6.2b, 6.4).
* ``"table"``: Table 6.1 (hands 0.04, shoulders 0.05, hips −0.05 rad) (Figs. 6.5-6.7).
* three numbers: any α (rad).

The gains come from the controller model: the chain with CoGs on the link axes (Table 5.1),
linearised at the handstand (eq. 5.27), as in the thesis.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from bioloid.control.base import Measurement
from bioloid.control.lqr import LQRResult, dlqr, lqr
from bioloid.dynamics import PlanarChain, linearize
from bioloid.errors import InputError
from bioloid.robots import ChainRobot, load_chain_robot
from bioloid.units import FloatArray

CompensationName = Literal["none", "hands", "table"]
Compensation = CompensationName | Sequence[float]

#: Table 6.1, "Best Angle Compensation" (rad): hands, shoulders, hips.
TABLE_6_1 = (0.04, 0.05, -0.05)


def cog_angle(robot: ChainRobot, q: ArrayLike | None = None) -> float:
    """Angle of the whole CoG from the vertical through the bar (rad, + towards −x).

    With the real CoG offsets (Table 4.1) at posture ``q`` (default the handstand
    (π/2, 0, 0)). This is the α of Fig. 6.1: turning the arms by α puts the CoG over the bar.
    """
    chain = PlanarChain(robot.view("real", friction=False))
    qq = np.zeros(robot.n) if q is None else np.asarray(q, dtype=float)
    if q is None:
        qq[0] = math.pi / 2
    x, y = chain.com(qq)
    return float(math.atan2(x, y))


def compensation_angles(robot: ChainRobot, compensation: Compensation = "none") -> FloatArray:
    """The set-point offsets α (rad), one per joint, for a compensation name or values."""
    if isinstance(compensation, str):
        if compensation == "none":
            return np.zeros(robot.n)
        if compensation == "hands":
            a = np.zeros(robot.n)
            a[0] = cog_angle(robot)
            return a
        if compensation == "table":
            if robot.n != len(TABLE_6_1):
                raise InputError(
                    f"Table 6.1 compensation is for the 3-link gymnast, robot has n = {robot.n}"
                )
            return np.array(TABLE_6_1)
        raise InputError(
            "compensation must be 'none', 'hands', 'table' or "
            f"{robot.n} angles, got {compensation!r}"
        )
    arr = np.asarray(compensation, dtype=float).reshape(-1)
    if arr.size != robot.n or not np.all(np.isfinite(arr)):
        raise InputError(
            f"compensation must have {robot.n} finite angles (rad), got {list(compensation)!r}"
        )
    return arr


class StateFeedback:
    """``u = −K·(x − x_ref)`` held over ``ts`` (a :class:`~bioloid.control.base.Controller`).

    Parameters
    ----------
    K
        Gain (l × 2n).
    x_ref
        Set point [q_ref, q̇_ref] (absolute q1), shape (2n,).
    ts
        Sample time (s).
    name
        A label for reports.
    design
        The LQR design the gain came from, if any.
    """

    def __init__(
        self,
        K: ArrayLike,
        x_ref: ArrayLike,
        ts: float,
        *,
        name: str = "state-feedback",
        design: LQRResult | None = None,
    ) -> None:
        self.K = np.asarray(K, dtype=float)
        self.x_ref = np.asarray(x_ref, dtype=float).reshape(-1)
        if self.K.ndim != 2 or self.K.shape[1] != self.x_ref.size:
            raise InputError(
                f"K must be l × {self.x_ref.size} for a state of {self.x_ref.size}, "
                f"got {self.K.shape}"
            )
        if not (math.isfinite(ts) and ts > 0):
            raise InputError(f"ts must be a positive sample time in seconds, got {ts!r}")
        self.ts = float(ts)
        self.name = name
        self.design = design

    @property
    def q_ref(self) -> FloatArray:
        """The angle set point (rad)."""
        return self.x_ref[: self.x_ref.size // 2].copy()

    def reset(self) -> None:
        """Static feedback: nothing to forget."""

    def compute(self, t: float, meas: Measurement) -> FloatArray:
        """Torques (N·m) of the actuated joints."""
        return np.asarray(-self.K @ (meas.state - self.x_ref))


def _weights(q: float | ArrayLike, r: float | ArrayLike) -> tuple[FloatArray, FloatArray]:
    return np.atleast_2d(np.asarray(q, dtype=float)), np.atleast_2d(np.asarray(r, dtype=float))


def _x_ref(robot: ChainRobot, compensation: Compensation) -> FloatArray:
    alpha = compensation_angles(robot, compensation)
    q_ref = alpha.copy()
    q_ref[0] += math.pi / 2
    return np.concatenate([q_ref, np.zeros(robot.n)])


def lqr_controller(
    robot: ChainRobot | None = None,
    *,
    ts: float = 1e-3,
    Q: float | ArrayLike = 1.0,
    R: float | ArrayLike = 1.0,
    compensation: Compensation = "none",
) -> StateFeedback:
    """The continuous LQR of §6.1 (Q = I6, R = I2: eq. 6.5), applied every ``ts`` seconds.

    A continuous design sampled finely (default 1 ms, the planar plant's step) stands for the
    thesis's continuous-time loop.
    """
    robot = robot if robot is not None else load_chain_robot("gymnast")
    model = linearize(PlanarChain(robot.view("controller")))
    qm, rm = _weights(Q, R)
    design = lqr(model.A, model.B, qm if qm.size > 1 else qm[0, 0], rm if rm.size > 1 else rm[0, 0])
    return StateFeedback(design.K, _x_ref(robot, compensation), ts, name="lqr", design=design)


def dlqr_controller(
    robot: ChainRobot | None = None,
    *,
    ts: float = 0.01,
    Q: float | ArrayLike = 100.0,
    R: float | ArrayLike = 1.0,
    compensation: Compensation = "hands",
) -> StateFeedback:
    """The DLQR of §6.3 on the ZOH model at ``ts`` (Q = 100·I6, R = I2: eqs. 6.8, 6.9)."""
    robot = robot if robot is not None else load_chain_robot("gymnast")
    model = linearize(PlanarChain(robot.view("controller"))).discretize(ts)
    qm, rm = _weights(Q, R)
    design = dlqr(
        model.A, model.B, qm if qm.size > 1 else qm[0, 0], rm if rm.size > 1 else rm[0, 0], ts
    )
    return StateFeedback(design.K, _x_ref(robot, compensation), ts, name="dlqr", design=design)
