"""Eq. 3.3 from Table 3.1 and the wheel-mode joint actuator of §3.2.9/§6.4."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from bioloid.errors import InputError
from bioloid.servo.ax12 import JointActuator
from bioloid.servo.parameters import TABLE_3_1, TorqueSpeedFit, fit_torque_speed, load_parameters


def test_fit_within_one_percent_of_eq_3_3() -> None:
    fit = fit_torque_speed()
    p = load_parameters()
    assert abs(fit.slope / p.printed_slope - 1) < 0.01
    assert abs(fit.intercept / p.printed_intercept - 1) < 0.01


def test_fit_matches_independent_least_squares() -> None:
    rows = np.array([r for r in TABLE_3_1 if r[2] != 0.0])
    design = np.column_stack([rows[:, 0], -np.ones(len(rows))])
    (slope, intercept), *_ = np.linalg.lstsq(design, rows[:, 2], rcond=None)
    fit = fit_torque_speed()
    assert_allclose([fit.slope, fit.intercept], [slope, intercept], rtol=1e-12)


def test_table_3_1_torques_follow_eq_3_2() -> None:
    # T = m g L sin(alpha - gamma): the torque column is proportional to sin of the CG angle
    rows = np.array([r for r in TABLE_3_1 if r[2] != 0.0])
    ratio = rows[:, 2] / np.sin(np.radians(rows[:, 1]))
    assert np.ptp(ratio) / ratio.mean() < 0.02  # one leg: one m·g·L_CG, up to the rounding
    assert np.all(np.diff(rows[:, 2]) > 0)


def test_fit_rejects_too_few_rows() -> None:
    with pytest.raises(InputError, match="non-zero rows"):
        fit_torque_speed([(0, 0, 0), (100, 1, 0.05)])


def test_full_scale_torque_is_about_one_newton_metre() -> None:
    # §3.2.9: "When the velocity is set to a maximum of 1023 ... the output torque is about 0.99 Nm"
    fit = fit_torque_speed()
    assert fit.torque(1023.0) == pytest.approx(0.99, abs=0.02)
    assert fit.torque(-1023.0) == pytest.approx(-float(fit.torque(1023.0)))
    assert fit.torque(fit.zero_torque_units * 0.99) == 0.0


def test_actuator_is_identity_without_deadzone() -> None:
    act = JointActuator(deadzone=0.0)
    tau = np.linspace(-1.9, 1.9, 401)
    out = act(tau)
    assert out.shape == tau.shape
    # rounding to whole units on each servo: at most half a unit per servo off
    assert np.max(np.abs(out - tau)) <= 0.5 * act.resolution + 1e-12


def test_actuator_unquantized_is_exact() -> None:
    act = JointActuator(deadzone=0.0, quantize=False)
    tau = np.array([[-0.3, 0.2], [1.5, -1.9]])
    assert_allclose(act(tau), tau, rtol=1e-12)
    assert act.command(tau).shape == (2, 2, 2)


def test_thesis_deadzone_swallows_small_torques() -> None:
    act = JointActuator(deadzone=0.10)
    slope = fit_torque_speed().slope
    edge = act.servos * slope * 0.10 * 1023  # joint torque whose command sits at the dead-zone edge
    small = np.linspace(-0.99 * edge, 0.99 * edge, 51)
    assert np.all(act(small) == 0.0)
    big = np.array([0.5, -0.5])
    # above the edge the dead zone takes the edge off: out = tau - edge (sign-wise), to quantisation
    assert_allclose(act(big), np.sign(big) * (np.abs(big) - edge), atol=act.resolution)


def test_saturation_at_one_newton_metre_per_servo() -> None:
    act = JointActuator(deadzone=0.0, max_torque=1.0, servos=2)
    assert act(np.array([5.0, -5.0])).tolist() == [2.0, -2.0]
    assert np.all(np.abs(act.command(100.0)) <= 1023)
    assert act.joint_max_torque == 2.0


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"servos": 0}, "servos"),
        ({"deadzone": 1.5}, "deadzone"),
        ({"deadzone": -0.1}, "deadzone"),
        ({"max_torque": 0.0}, "max_torque"),
    ],
)
def test_actuator_rejects_bad_arguments(kwargs: dict[str, float], match: str) -> None:
    with pytest.raises(InputError, match=match):
        JointActuator(**kwargs)  # type: ignore[arg-type]


def test_command_rejects_nan() -> None:
    with pytest.raises(InputError, match="finite"):
        JointActuator().command([0.1, float("nan")])


def test_parameters_carry_sources() -> None:
    p = load_parameters()
    assert p.tf_dc_gain == pytest.approx(0.06217 / (1 - 1.469 + 0.5544), rel=1e-12)
    assert p.tf_dc_gain == pytest.approx(0.728, abs=1e-3)
    assert {"torque_speed", "max_torque", "deadzone", "velocity_tf"} <= set(p.sources)
    assert "3.5" in p.sources["velocity_tf"]
    assert isinstance(p.torque_speed, TorqueSpeedFit)
