"""ZMP preview control: the model, the gains against python-control, tracking, the LIPM."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest
import scipy.signal
from numpy.testing import assert_allclose

from bioloid.errors import InputError
from bioloid.locomotion.footsteps import VelocityCommand, plan_footsteps
from bioloid.locomotion.params import GaitParams
from bioloid.locomotion.preview import (
    augmented_system,
    cart_table,
    plan_com,
    preview_gains,
    track,
    zmp_reference,
)

P = GaitParams()
GAINS = preview_gains(P)


def test_cart_table_is_the_sampled_triple_integrator() -> None:
    a, b, c = cart_table(P.dt, P.com_height, P.gravity)
    ac = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]])
    bc = np.array([[0.0], [0.0], [1.0]])
    ad, bd, *_ = scipy.signal.cont2discrete((ac, bc, np.eye(3), np.zeros((3, 1))), P.dt, "zoh")
    assert_allclose(a, ad, atol=1e-15)
    assert_allclose(b, bd, atol=1e-15)
    assert_allclose(c, [[1.0, 0.0, -P.com_height / P.gravity]], atol=0)


def test_feedback_gains_are_python_controls_dlqr() -> None:
    at, bt = augmented_system(GAINS.A, GAINS.B, GAINS.C)
    k, s, _ = control.dlqr(at, bt, np.diag([P.zmp_weight, 0.0, 0.0, 0.0]), P.jerk_weight)
    assert_allclose(np.concatenate([[GAINS.K_i], GAINS.K_x]), np.asarray(k)[0], rtol=1e-8)
    assert_allclose(GAINS.P, s, rtol=1e-7)


def test_preview_gains_are_the_lq_gains_of_the_reference_shift_register() -> None:
    """Independent: the reference's increments Δp(k+1..k+N) as states of one big LQ problem
    (e(k+1) = e + CAΔx + CBΔu − Δp(k+1), the register shifting up), solved by dlqr: its
    gains on the register are G_d."""
    n = GAINS.horizon
    at, bt = augmented_system(GAINS.A, GAINS.B, GAINS.C)
    big = np.zeros((4 + n, 4 + n))
    big[:4, :4] = at
    big[0, 4] = -1.0
    big[4:-1, 5:] = np.eye(n - 1)
    bb = np.vstack([bt, np.zeros((n, 1))])
    q = np.zeros((4 + n, 4 + n))
    q[0, 0] = P.zmp_weight
    k, _, _ = control.dlqr(big, bb, q, P.jerk_weight)
    k = np.asarray(k)[0]
    assert_allclose(k[:4], np.concatenate([[GAINS.K_i], GAINS.K_x]), rtol=1e-7)
    assert_allclose(k[4:], GAINS.G_d, rtol=1e-6, atol=1e-6 * abs(GAINS.G_d).max())
    assert GAINS.G_d[0] == -GAINS.K_i and abs(GAINS.G_d[-1]) < 0.01 * abs(GAINS.G_d).max()


COMMANDS = {
    "straight": VelocityCommand(vx=0.2),
    "turn": VelocityCommand(yaw_rate=0.5),
    "sideways": VelocityCommand(vy=0.04),
    "arc": VelocityCommand(vx=0.12, yaw_rate=0.3),
}


@pytest.mark.parametrize("name", list(COMMANDS))
def test_zmp_tracks_the_reference_and_stays_on_the_support_sole(name: str) -> None:
    plan = plan_footsteps(P, COMMANDS[name], 10)
    traj = plan_com(plan, GAINS)
    err = np.linalg.norm(traj.zmp - traj.zmp_reference, axis=1)
    assert err.max() < 0.008  # m, worst at the double supports' corners
    assert math.sqrt(float(np.mean(err**2))) < 0.002
    # in single support the ZMP is inside the support foot's sole (100 × 60 mm), 20 mm in
    feet = {"left": plan.left0, "right": plan.right0}
    for s in plan.steps:
        support = feet["right" if s.side == "left" else "left"]
        inside = (traj.t >= s.lift_off) & (traj.t <= s.touch_down)
        d = traj.zmp[inside] - support[:2]
        c, sn = math.cos(support[2]), math.sin(support[2])
        along, across = c * d[:, 0] + sn * d[:, 1], -sn * d[:, 0] + c * d[:, 1]
        assert np.all(np.abs(along) < 0.05 - 0.02) and np.all(np.abs(across) < 0.03 - 0.02)
        feet[s.side] = s.pose
    # it ends at rest over the final feet
    left, right = plan.final_feet()
    assert_allclose(traj.com[-1], 0.5 * (left[:2] + right[:2]), atol=5e-4)
    assert np.abs(traj.com_velocity[-1]).max() < 5e-3


def test_com_obeys_the_lipm() -> None:
    """p = x − (z_c/g)·ẍ, with ẍ from the positions alone: for a jerk held over each sample
    the central second difference is exactly ẍ(k) + (u(k) − u(k−1))·dt/6."""
    plan = plan_footsteps(P, VelocityCommand(vx=0.15, yaw_rate=0.2), 8)
    traj = plan_com(plan, GAINS)
    dt, x, u = P.dt, traj.com, traj.jerk
    acc = (x[2:] - 2 * x[1:-1] + x[:-2]) / dt**2 - (u[1:-1] - u[:-2]) * dt / 6
    assert_allclose(acc, traj.com_acceleration[1:-1], atol=1e-9)
    zmp = x[1:-1] - P.com_height / P.gravity * acc
    assert_allclose(zmp, traj.zmp[1:-1], atol=1e-10)
    assert_allclose(
        traj.zmp, traj.com - P.com_height / P.gravity * traj.com_acceleration, atol=1e-15
    )


def test_straight_walk_com_moves_at_the_commanded_speed() -> None:
    plan = plan_footsteps(P, VelocityCommand(vx=0.2), 16)
    traj = plan_com(plan, GAINS)
    a, b = plan.steps[2].start, plan.steps[14].start  # 12 steps of steady walking
    ia, ib = round(a / P.dt), round(b / P.dt)
    speed = (traj.com[ib, 0] - traj.com[ia, 0]) / (b - a)
    assert speed == pytest.approx(0.2, rel=0.01)
    # sway: the CoM moves towards each support foot, not all the way (inverted pendulum)
    sway = np.abs(traj.com[ia:ib, 1]).max()
    assert 0.005 < sway < P.foot_separation / 2


def test_reference_follows_the_feet() -> None:
    plan = plan_footsteps(P, VelocityCommand(vx=0.1), 4)
    t, ref = zmp_reference(plan)
    assert_allclose(ref[0], [0.0, 0.0], atol=1e-15)
    first = plan.steps[0]  # left swings first: the ZMP on the right foot while it does
    k = round((first.lift_off + first.touch_down) / 2 / P.dt)
    assert_allclose(ref[k], plan.right0[:2], atol=1e-12)
    left, right = plan.final_feet()
    assert_allclose(ref[-1], 0.5 * (left[:2] + right[:2]), atol=1e-12)
    assert t[-1] == pytest.approx(plan.duration, abs=1e-9)


def test_bad_input_says_why() -> None:
    with pytest.raises(InputError, match="cart-table needs dt, com_height and gravity > 0"):
        cart_table(0.0, 0.16, 9.81)
    with pytest.raises(InputError, match="reference must be a non-empty 1-D array"):
        track(GAINS, [])
    with pytest.raises(InputError, match="x0 must be"):
        track(GAINS, [0.0, 0.0], x0=[0.0])
