"""Swing-foot trajectories: lift, carry, land with zero velocity and acceleration.

Over the swing's phase τ = (t − lift_off)/(touch_down − lift_off) ∈ [0, 1]:

* horizontally (x, y and the heading) the minimum-jerk quintic s(τ) = 10τ³ − 15τ⁴ + 6τ⁵
  from the lift-off footprint to the landing one (heading along the shorter way round), or,
  with ``ramp`` r in (0, ½], a cruise between raised-cosine speed ramps of r of the swing
  each: its top speed 1/(1 − r) of the mean against the quintic's 1.875, which suits the
  AX-12, whose torque falls with its speed (the back-EMF), better; with ``yaw_delay`` d the
  heading turns over τ ∈ [d, 1 − d] only (the same profile, squeezed): the foot is off the
  floor before it turns and does not twist the robot on its stance sole;
* vertically z(τ) = h·64·τ³(1 − τ)³, up to the apex h = ``foot_lift`` at τ = ½.

Both start and end with zero velocity and zero acceleration, so the foot leaves and meets
the ground without a jolt; outside the swing the foot is on the ground at its footprint.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from bioloid.errors import InputError
from bioloid.units import FloatArray


@dataclass(frozen=True)
class SwingState:
    """The swing foot's (x, y, z, yaw) and its rate (m, rad; per second)."""

    pose: FloatArray
    velocity: FloatArray


def _angle_step(a: float, b: float) -> float:
    return (b - a + math.pi) % (2.0 * math.pi) - math.pi


def _profile(tau: float, ramp: float) -> tuple[float, float]:
    """(s, ds/dτ) of the horizontal profile."""
    if ramp == 0.0:
        return tau**3 * (10.0 - 15.0 * tau + 6.0 * tau * tau), 30.0 * tau * tau * (1.0 - tau) ** 2
    top = 1.0 / (1.0 - ramp)
    if tau > 0.5:
        s, v = _profile(1.0 - tau, ramp)
        return 1.0 - s, v
    if tau < ramp:
        w = math.pi * tau / ramp
        return top * (tau / 2 - ramp * math.sin(w) / (2 * math.pi)), top * (1 - math.cos(w)) / 2
    return top * (ramp / 2 + tau - ramp), top


def swing_state(
    start: ArrayLike,
    end: ArrayLike,
    window: tuple[float, float],
    lift: float,
    t: float,
    *,
    ramp: float = 0.0,
    yaw_delay: float = 0.0,
) -> SwingState:
    """The swing foot at time ``t`` between footprints ``start`` and ``end`` ((x, y, yaw)).

    Parameters
    ----------
    start, end
        The lift-off and the landing footprints: sole point (x, y) and heading (m, rad).
    window
        (lift-off, touch-down) times (s); before it the foot is at ``start``, after it
        at ``end``.
    lift
        The apex's height above the ground (m).
    t
        The time (s).
    ramp, yaw_delay
        The horizontal profile's ramps and the heading's delay (fractions of the swing; the
        module docstring).

    Raises
    ------
    InputError
        A swing of no duration, a negative lift, or footprints that are not (x, y, yaw).
    """
    a, b = np.asarray(start, dtype=float), np.asarray(end, dtype=float)
    if a.shape != (3,) or b.shape != (3,):
        raise InputError(f"footprints must be (x, y, yaw), got {a.tolist()!r}, {b.tolist()!r}")
    lift_off, touch_down = float(window[0]), float(window[1])
    span = touch_down - lift_off
    if not span > 0:
        raise InputError(f"touch_down must come after lift_off, got {lift_off!r}..{touch_down!r}")
    if not lift >= 0:
        raise InputError(f"lift must be >= 0 m, got {lift!r}")
    if not 0.0 <= ramp <= 0.5:
        raise InputError(f"swing ramp must lie in [0, 0.5] of the swing, got {ramp!r}")
    if not 0.0 <= yaw_delay < 0.5:
        raise InputError(f"swing yaw_delay must lie in [0, 0.5) of the swing, got {yaw_delay!r}")
    tau = min(max((t - lift_off) / span, 0.0), 1.0)
    s, ds = _profile(tau, float(ramp))
    ds /= span
    z = lift * 64.0 * tau**3 * (1.0 - tau) ** 3
    dz = lift * 192.0 * tau * tau * (1.0 - tau) ** 2 * (1.0 - 2.0 * tau) / span
    delta = np.array([b[0] - a[0], b[1] - a[1], _angle_step(a[2], b[2])])
    squeeze = 1.0 - 2.0 * yaw_delay  # the heading turns over the middle of the swing only
    ty = min(max((tau - yaw_delay) / squeeze, 0.0), 1.0)
    sy, dsy = _profile(ty, float(ramp))
    dsy = dsy / (span * squeeze) if 0.0 < ty < 1.0 else 0.0
    pose = np.array([a[0] + s * delta[0], a[1] + s * delta[1], z, a[2] + sy * delta[2]])
    vel = np.array([ds * delta[0], ds * delta[1], dz, dsy * delta[2]])
    if t <= lift_off or t >= touch_down:
        vel = np.zeros(4)
    return SwingState(pose, vel)
