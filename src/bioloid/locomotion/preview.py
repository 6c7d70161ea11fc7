"""ZMP preview control on the cart-table model (Kajita et al. 2003).

The linear inverted pendulum with its CoM at a constant height z_c, sampled at ``dt`` with
the CoM's jerk held over each sample (the *cart-table*), one axis at a time::

    x(k+1) = A x(k) + B u(k),    p(k) = C x(k),      x = (position, velocity, acceleration)
    A = [[1, dt, dt²/2], [0, 1, dt], [0, 0, 1]],  B = [dt³/6, dt²/2, dt],  C = [1, 0, −z_c/g]

so that the ZMP is p = x − (z_c/g)·ẍ. The controller is Katayama et al.'s optimal preview
servo as Kajita et al. use it: on the incremental system X̃ = (e, Δx) with e = p − p_ref,
``Ã = [[1, C A], [0, A]]``, ``B̃ = [C B; B]``, cost Σ Q e² + R Δu², the discrete Riccati
equation (:func:`scipy.linalg.solve_discrete_are`) gives P̃ and::

    u(k) = −K_i Σ_{i≤k} e(i) − K_x x(k) − Σ_{j=1..N} G_d(j) p_ref(k+j)
    [K_i, K_x] = (R + B̃ᵀP̃B̃)⁻¹ B̃ᵀP̃Ã,   G_d(1) = −K_i,
    G_d(j) = (R + B̃ᵀP̃B̃)⁻¹ B̃ᵀ X(j−1),  X(1) = −Ãcᵀ P̃ [1, 0, 0, 0]ᵀ,  X(j) = Ãcᵀ X(j−1)

with Ãc = Ã − B̃[K_i, K_x] and N = preview_time/dt. The ZMP reference comes from a footstep
plan (:func:`zmp_reference`): between the initial feet, then on each support foot's sole
point during its single support, moving linearly across in each double support, and back
between the final feet.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike

from bioloid.errors import InputError
from bioloid.locomotion.footsteps import FootstepPlan
from bioloid.locomotion.params import GaitParams
from bioloid.units import FloatArray


def cart_table(
    dt: float, com_height: float, gravity: float
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The discrete cart-table model ``(A, B, C)`` (module docstring) for one axis."""
    if not dt > 0 or not com_height > 0 or not gravity > 0:
        raise InputError(
            f"cart-table needs dt, com_height and gravity > 0, got {dt!r}, {com_height!r}, "
            f"{gravity!r}"
        )
    a = np.array([[1.0, dt, dt * dt / 2.0], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
    b = np.array([[dt**3 / 6.0], [dt * dt / 2.0], [dt]])
    c = np.array([[1.0, 0.0, -com_height / gravity]])
    return a, b, c


@dataclass(frozen=True)
class PreviewGains:
    """The preview controller of one axis (module docstring).

    Attributes
    ----------
    A, B, C
        The cart-table model.
    K_i, K_x
        The gains on the summed ZMP error (scalar) and on the state (3,).
    G_d
        The preview gains on p_ref(k+1) … p_ref(k+N) (N,).
    P
        The Riccati solution of the incremental system (4 × 4).
    """

    A: FloatArray
    B: FloatArray
    C: FloatArray
    K_i: float
    K_x: FloatArray
    G_d: FloatArray
    P: FloatArray

    @property
    def horizon(self) -> int:
        """N, the number of previewed samples."""
        return int(self.G_d.shape[0])


def augmented_system(a: FloatArray, b: FloatArray, c: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The incremental system ``(Ã, B̃)`` of the preview servo (state (e, Δx), input Δu)."""
    at = np.zeros((4, 4))
    at[0, 0] = 1.0
    at[0, 1:] = (c @ a)[0]
    at[1:, 1:] = a
    bt = np.vstack([c @ b, b])
    return at, bt


def preview_gains(params: GaitParams) -> PreviewGains:
    """The preview controller for the gait's ``dt``, ``com_height``, weights and horizon."""
    a, b, c = cart_table(params.dt, params.com_height, params.gravity)
    at, bt = augmented_system(a, b, c)
    q = np.zeros((4, 4))
    q[0, 0] = params.zmp_weight
    r = np.array([[params.jerk_weight]])
    p = scipy.linalg.solve_discrete_are(at, bt, q, r)
    inv = 1.0 / float(r[0, 0] + (bt.T @ p @ bt)[0, 0])
    k = inv * (bt.T @ p @ at)[0]
    ac = at - bt @ k[None, :]
    n = round(params.preview_time / params.dt)
    gd = np.empty(n)
    gd[0] = -k[0]
    x = -ac.T @ p @ np.array([1.0, 0.0, 0.0, 0.0])
    for j in range(1, n):
        gd[j] = inv * float(bt[:, 0] @ x)
        x = ac.T @ x
    return PreviewGains(a, b, c, float(k[0]), k[1:].copy(), gd, p)


@dataclass(frozen=True)
class CoMTrajectory:
    """The CoM planned by preview control, sampled every ``dt``; arrays (n, 2) are (x, y).

    Attributes
    ----------
    t
        Sample times (s), from 0.
    com, com_velocity, com_acceleration
        The CoM's horizontal position (m), velocity (m/s), acceleration (m/s²).
    jerk
        The input held over each sample (m/s³).
    zmp
        The model's ZMP ``com − (z_c/g)·com_acceleration`` (m).
    zmp_reference
        The reference it tracks (m).
    com_height
        z_c (m).
    """

    t: FloatArray
    com: FloatArray
    com_velocity: FloatArray
    com_acceleration: FloatArray
    jerk: FloatArray
    zmp: FloatArray
    zmp_reference: FloatArray
    com_height: float


def track(
    gains: PreviewGains, reference: ArrayLike, x0: ArrayLike | None = None
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Run the preview servo of one axis along ``reference`` (n samples, m).

    The reference is held at its last value beyond its end (the preview needs N samples
    more). Returns the states (n, 3), the jerks (n,) and the ZMPs (n,).
    """
    ref = np.asarray(reference, dtype=float)
    if ref.ndim != 1 or ref.size < 1 or not np.all(np.isfinite(ref)):
        raise InputError("reference must be a non-empty 1-D array of finite ZMPs (m)")
    n, horizon = ref.size, gains.horizon
    padded = np.concatenate([ref, np.full(horizon, ref[-1])])
    x = np.array([ref[0], 0.0, 0.0]) if x0 is None else np.asarray(x0, dtype=float).copy()
    if x.shape != (3,):
        raise InputError(f"x0 must be (position, velocity, acceleration), got {x.tolist()!r}")
    a, b, c = gains.A, gains.B[:, 0], gains.C[0]
    states, jerks, zmps = np.empty((n, 3)), np.empty(n), np.empty(n)
    err_sum = 0.0
    for k in range(n):
        p = float(c @ x)
        err_sum += p - ref[k]
        u = (
            -gains.K_i * err_sum
            - float(gains.K_x @ x)
            - float(gains.G_d @ padded[k + 1 : k + 1 + horizon])
        )
        states[k], jerks[k], zmps[k] = x, u, p
        x = a @ x + b * u
    return states, jerks, zmps


def zmp_reference(plan: FootstepPlan, dt: float | None = None) -> tuple[FloatArray, FloatArray]:
    """The ZMP reference (times (n,), points (n, 2)) of a footstep plan, every ``dt``."""
    step = plan.params.dt if dt is None else dt
    n = round(plan.duration / step) + 1
    t: FloatArray = np.arange(n, dtype=float) * step
    knots_t: list[float] = [0.0]
    knots_p: list[FloatArray] = [0.5 * (plan.left0[:2] + plan.right0[:2])]
    feet = {"left": plan.left0, "right": plan.right0}
    inset = plan.params.zmp_inset
    for s in plan.steps:
        side = "right" if s.side == "left" else "left"
        x, y, yaw = feet[side]
        inward = -1.0 if side == "left" else 1.0  # towards the other foot, in the foot's axes
        support = np.array([x - inward * inset * math.sin(yaw), y + inward * inset * math.cos(yaw)])
        knots_t += [s.start, s.lift_off, s.touch_down]
        knots_p += [knots_p[-1], support, support]
        feet[s.side] = s.pose
    last = plan.steps[-1].touch_down
    knots_t += [last, last + plan.params.double_support_time, plan.duration]
    final = 0.5 * (feet["left"][:2] + feet["right"][:2])
    knots_p += [knots_p[-1], final, final]
    kt, kp = np.array(knots_t), np.array(knots_p)
    ref: FloatArray = np.column_stack([np.interp(t, kt, kp[:, i]) for i in range(2)])
    return t, ref


def plan_com(plan: FootstepPlan, gains: PreviewGains | None = None) -> CoMTrajectory:
    """The CoM of a footstep plan by preview control (x and y independently)."""
    g = preview_gains(plan.params) if gains is None else gains
    t, ref = zmp_reference(plan)
    cols = [track(g, ref[:, i]) for i in range(2)]
    states = np.stack([c[0] for c in cols], axis=1)  # (n, 2 axes, 3)
    return CoMTrajectory(
        t=t,
        com=states[:, :, 0].copy(),
        com_velocity=states[:, :, 1].copy(),
        com_acceleration=states[:, :, 2].copy(),
        jerk=np.column_stack([c[1] for c in cols]),
        zmp=np.column_stack([c[2] for c in cols]),
        zmp_reference=ref,
        com_height=plan.params.com_height,
    )
