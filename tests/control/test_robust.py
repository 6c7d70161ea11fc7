"""The issue-7 balance controller: its parts against the thesis, the servo model and physics."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from bioloid.control.lqr import dlqr
from bioloid.control.registry import make_controller
from bioloid.control.robust import RobustBalance, RobustOptions, robust_controller
from bioloid.control.uncertainty import plant_family, spectral_radius
from bioloid.dynamics import PlanarChain, linearize
from bioloid.errors import InputError
from bioloid.robots import load_chain_robot
from bioloid.servo.ax12 import JointActuator
from bioloid.studies.scenarios import get_scenario, run_scenario

# eq. 6.8 (Ts = 0.01, Q = 100·I6, R = I2), with the ERRATA's sign of entry (2, 2)
K_6_8 = np.array(
    [
        [-75.7584, -32.1872, -11.4543, -13.0048, -6.2134, -2.3442],
        [-62.057, -26.9283, -9.0351, -10.6539, -5.1619, -1.8225],
    ]
)


def test_without_its_additions_the_core_is_the_thesis_dlqr() -> None:
    c = RobustBalance(
        load_chain_robot("gymnast"),
        RobustOptions(
            Q=100.0, R=1.0, posture=(0.0, 0.0), friction=False, kalman=False, deadzone=0.0
        ),
        ts=0.01,
    )
    assert_allclose(c.K, K_6_8, rtol=2e-4, atol=2e-3)


def test_deadzone_compensation_inverts_the_servo_dead_zone() -> None:
    c = robust_controller(deadzone=0.10)
    servo = JointActuator(servos=2, deadzone=0.10)
    u = np.linspace(-1.5, 1.5, 61)
    u = u[np.abs(u) >= c.smoothing]
    delivered = servo(np.array([c.compensate([v, v])[0] for v in u]))
    # within the servo's command rounding (one speed unit on two servos)
    assert_allclose(delivered, u, atol=servo.resolution)
    # without compensation the dead zone eats 10 % of 1023 units on each servo
    expected = np.sign(u) * np.maximum(0.0, np.abs(u) - c.tau_dz[0])
    assert_allclose(servo(u), expected, atol=servo.resolution)


def test_saturation_is_what_the_servos_can_deliver() -> None:
    c = robust_controller(deadzone=0.10)
    servo = JointActuator(servos=2, deadzone=0.10)
    assert_allclose(c.u_max, servo.joint_max_torque)
    assert c.u_max[0] < 2.0  # the dead zone takes its share of the 1023 units


def test_the_lqr_gain_spectral_radius_is_that_of_its_design() -> None:
    robot = load_chain_robot("gymnast")
    chain = PlanarChain(robot.view("controller", friction=True))
    m = linearize(chain).discretize(0.01)
    d = dlqr(m.A, m.B, 100.0, 10.0, 0.01)
    fam = plant_family(robot, friction=(0.3,), draws=0, cog_offset=0.0)
    assert_allclose(spectral_radius(fam, d.K), np.abs(d.closed_loop_poles).max(), rtol=1e-9)


def test_the_registry_builds_it() -> None:
    c = make_controller("robust", None, ts=0.01, compensation="table")
    assert isinstance(c, RobustBalance)
    assert c.ts == 0.01


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"posture": (0.1,)}, "posture must have 2"),
        ({"deadzone": 1.5}, "deadzone must be a fraction"),
        ({"gain": "magic"}, "gain must be 'lqr' or 'minimax'"),
        ({"model": "ideal"}, "model must be 'controller' or 'real'"),
        ({"smoothing": 0.0}, "smoothing must be a positive"),
        ({"torque_noise": -1.0}, "torque_noise must be a finite number >= 0 N·m, got -1.0"),
        ({"torque_noise": float("nan")}, "torque_noise must be a finite number >= 0 N·m, got nan"),
    ],
)
def test_bad_options_are_refused(options: dict[str, object], match: str) -> None:
    with pytest.raises(InputError, match=match):
        robust_controller(**options)  # type: ignore[arg-type]


@pytest.mark.slow
def test_with_every_non_ideality_it_balances_30_s_where_the_dlqr_falls() -> None:
    sc = get_scenario("all-nonidealities")
    assert sc.duration == 30.0 and sc.deadzone == 0.10 and sc.friction and sc.encoder and sc.gyro
    base = run_scenario(sc, plant_step=2e-3).outcome
    ours = run_scenario(sc.replace(controller="robust"), plant_step=2e-3)
    assert not base.balanced and base.fell_at is not None and base.fell_at < 6.0
    assert ours.outcome.balanced, ours.outcome.reason
    # physics: balanced means the real CoG ends over the bar and the torques stay in range
    assert abs(ours.outcome.final_cog_angle) < math.radians(2.0)
    assert max(ours.outcome.peak_torque) <= 2.0


# --- the near-uncontrollable friction f* and the identified controller's estimators ---


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_uncontrollable_friction_is_the_two_link_closed_form(seed: int) -> None:
    """One passive joint, one actuated: the PBH minimum is an exact loss of controllability.

    With the actuated joint's acceleration as the input (collocated feedback, which keeps
    controllability), M₁₁q̈₁ + M₁₂q̈₂ + f·q̇₁ + K₁₁q₁ + K₁₂q₂ = 0 loses a mode exactly when
    λ² = −K₁₂/M₁₂ and f = (−K₁₁ − λ²M₁₁)/λ (K the gravity stiffness at the handstand).
    """
    from bioloid.control.uncertainty import uncontrollable_friction
    from bioloid.dynamics import ChainParameters, upright_equilibrium

    rng = np.random.default_rng(seed)
    chain = PlanarChain(
        ChainParameters(
            length=rng.uniform(0.1, 0.4, 2),
            com_along=rng.uniform(0.05, 0.2, 2),
            com_across=np.zeros(2),
            mass=rng.uniform(0.2, 1.5, 2),
            inertia=rng.uniform(1e-3, 1e-2, 2),
            friction=np.zeros(2),
            actuated=np.array([False, True]),
        )
    )
    q = upright_equilibrium(chain, [0.0])
    m = chain.mass_matrix(q)
    h = 1e-6
    k = np.array(
        [(chain.gravity(q + h * e) - chain.gravity(q - h * e)) / (2 * h) for e in np.eye(2)]
    )
    k = k.T  # k[i, j] = ∂g_i/∂q_j
    lam2 = -k[0, 1] / m[0, 1]
    assert lam2 > 0
    f_closed = (-k[0, 0] - lam2 * m[0, 0]) / math.sqrt(lam2)
    assert f_closed > 0
    f_star, sigma = uncontrollable_friction(chain, upper=max(0.5, 2 * f_closed))
    assert f_star == pytest.approx(f_closed, abs=1e-4)
    assert sigma < 1e-4


def test_uncontrollable_friction_follows_the_chain_dynamics_not_its_template() -> None:
    """An identified chain keeps its dynamics in θ and only kinematics in its template: f* is
    the dynamics' (here the real robot's), whatever masses the template carries."""
    import dataclasses

    from bioloid.control.uncertainty import uncontrollable_friction

    robot = load_chain_robot("gymnast")
    real = PlanarChain(robot.view("real", friction=True))
    template = dataclasses.replace(real.params, mass=real.params.mass * 1.3)
    ident = PlanarChain.from_base_parameters(
        template, real.base_parameters(), friction=real.params.friction
    )
    f_real, _ = uncontrollable_friction(real)
    f_template, _ = uncontrollable_friction(PlanarChain(template))
    assert abs(f_template - f_real) > 0.005  # the template alone would say otherwise
    assert uncontrollable_friction(ident)[0] == pytest.approx(f_real, abs=1e-6)


def test_the_servo_torques_leave_the_hands_momentum_to_the_model() -> None:
    """The momentum filter's process noise enters through B. The bar's angular momentum
    p₁ = M₁·q̇ (first row of the mass matrix) is blind to it: no servo torque changes p₁
    (exactly in continuous time; to O(ts²) through the 10 ms hold)."""
    robot = load_chain_robot("gymnast")
    ctrl = RobustBalance(
        robot, RobustOptions(torque_noise=3.0, process_noise=0.01, setpoint="model")
    )
    n = ctrl.n
    m1 = ctrl.chain.mass_matrix(ctrl.q_star)[0]
    cont = linearize(ctrl.chain, ctrl.q_star)
    rates = cont.B[n:]
    assert np.abs(m1 @ rates).max() < 1e-9 * np.abs(m1).max() * np.abs(rates).max()
    bd = ctrl._kf.B[n:]
    cos = np.abs(m1 @ bd) / (np.linalg.norm(m1) * np.linalg.norm(bd, axis=0))
    assert cos.max() < 0.05


@pytest.mark.parametrize(("friction", "kind"), [(0.05, "momentum"), (0.3, "rates")])
def test_auto_estimator_takes_the_side_of_f_star(friction: float, kind: str) -> None:
    import dataclasses

    from bioloid.control.robust import ESTIMATORS, identified_controller
    from bioloid.control.uncertainty import hand_friction

    robot = load_chain_robot("gymnast")
    params = robot.view("controller", friction=True)
    chain = PlanarChain(dataclasses.replace(params, friction=hand_friction(params, friction)))
    ctrl = identified_controller(robot, chain=chain, mpc_horizon=0)
    assert ctrl.estimator == kind
    assert ctrl.torque_noise == ESTIMATORS[kind]["torque_noise"]
    assert ctrl.process_noise == ESTIMATORS[kind]["process_noise"]


def test_an_unknown_estimator_is_refused_by_name() -> None:
    from bioloid.control.robust import identified_controller

    robot = load_chain_robot("gymnast")
    chain = PlanarChain(robot.view("controller", friction=True))
    with pytest.raises(
        InputError, match="estimator must be one of auto, momentum, rates, got 'ekf'"
    ):
        identified_controller(robot, chain=chain, estimator="ekf")
    with pytest.raises(InputError, match="need 0 < step < upper"):
        from bioloid.control.uncertainty import uncontrollable_friction

        uncontrollable_friction(chain, step=0.0)
    with pytest.raises(InputError, match=r"mpc_soft must be a finite price >= 0, got -1\.0"):
        identified_controller(robot, chain=chain, mpc_soft=-1.0)
