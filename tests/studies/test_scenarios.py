"""The chapter-6 suite: what the thesis reports, on our physics."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from bioloid.control.controllers import (
    cog_angle,
    compensation_angles,
    dlqr_controller,
    lqr_controller,
)
from bioloid.control.registry import CONTROLLERS, make_controller
from bioloid.errors import InputError
from bioloid.robots import load_chain_robot
from bioloid.simulation.actuators import IdealActuator
from bioloid.simulation.loop import simulate
from bioloid.simulation.plants import MujocoPlant, PlanarPlant
from bioloid.studies.report import compare, friction_growth_rate
from bioloid.studies.scenarios import SCENARIOS, get_scenario, run_scenario

EQ_6_5 = [
    [-146.7206, -63.3382, -23.2078, -25.2863, -11.8534, -5.0644],
    [-92.6369, -41.0629, -13.3245, -15.8651, -8.1298, -2.2096],
]
EQ_6_8 = [
    [-75.7584, -32.1872, -11.4543, -13.0048, -6.2134, -2.3442],
    [-62.057, -26.9283, -9.0351, -10.6539, -5.1619, -1.8225],
]  # ERRATA: −26.9283
EQ_6_9 = [
    [-37.8516, -15.5385, -5.5276, -6.4685, -3.0698, -1.154],
    [-31.0699, -13.2839, -4.2395, -5.3157, -2.5617, -0.8983],
]


def test_controller_gains_are_the_thesis_s() -> None:
    # the thesis's k^T is our K with u = −K·x; its printed signs are those of K
    assert_allclose(lqr_controller().K, EQ_6_5, atol=6e-5)
    assert_allclose(dlqr_controller(ts=0.01).K, EQ_6_8, atol=6e-5)
    assert_allclose(dlqr_controller(ts=0.02).K, EQ_6_9, atol=6e-5)


def test_hands_compensation_puts_the_cog_over_the_bar() -> None:
    robot = load_chain_robot("gymnast")
    alpha = compensation_angles(robot, "hands")
    assert alpha[0] == pytest.approx(0.0543, abs=5e-4) and alpha[0] > 0
    assert abs(cog_angle(robot, [math.pi / 2 + alpha[0], 0.0, 0.0])) < 1e-12
    assert_allclose(compensation_angles(robot, "table"), [0.04, 0.05, -0.05])
    with pytest.raises(InputError, match="compensation"):
        compensation_angles(robot, "some")


@pytest.mark.parametrize("name", ["dlqr-10ms", "compensated-all"])
def test_the_must_show_scenarios_balance(name: str) -> None:
    res = run_scenario(name)
    o = res.outcome
    assert o.balanced, o.reason
    assert max(o.peak_torque) < 2.0  # §6.4: the 2 N·m is never reached
    assert abs(o.final_cog_angle) < 1e-3  # at rest over the bar
    assert np.all(np.abs(res.trajectory.qd[-1]) < 1e-2)


def test_failing_scenarios_fail_as_the_thesis_says() -> None:
    for name in ("lqr-uncompensated", "deadzone", "bar-friction"):
        o = run_scenario(name).outcome
        assert not o.balanced, name
        assert o.fell_at is not None
    assert run_scenario("bar-friction").outcome.fell_at < 6.0  # type: ignore[operator]
    assert run_scenario("deadzone").outcome.saturation > 0.0


def test_friction_makes_the_linearised_loop_unstable() -> None:
    assert friction_growth_rate(0.0) < 0 < friction_growth_rate(0.3)


@pytest.mark.parametrize("bar_friction", [0.05, 0.08])
def test_linear_stability_predicts_the_friction_that_fails(bar_friction: float) -> None:
    # the linearised loop turns unstable between 0.05 and 0.08 N·m·s/rad; so does the plant
    sc = get_scenario("compensated-all").replace(
        friction=True, bar_friction=bar_friction, duration=4.0
    )
    stable = friction_growth_rate(bar_friction) < 0
    assert run_scenario(sc).outcome.balanced == stable


def test_mujoco_and_planar_run_the_same_closed_loop_alike() -> None:
    # through ideal actuators the two plants give the same loop to round-off …
    robot = load_chain_robot("gymnast")
    q0 = [math.pi / 2 + 0.05, 0.0, 0.0]
    runs = [
        simulate(
            p,
            dlqr_controller(robot, compensation="table"),
            duration=2.0,
            q0=q0,
            actuator=IdealActuator([2.0, 2.0]),
        )
        for p in (PlanarPlant(robot, friction=False), MujocoPlant(robot, friction=False))
    ]
    assert_allclose(runs[0].trajectory.q, runs[1].trajectory.q, atol=1e-8)
    # … and through the servos (commands rounded to whole speed units) the same outcome
    sc = get_scenario("compensated-all").replace(duration=2.0)
    a, b = run_scenario(sc).outcome, run_scenario(sc.replace(plant="mujoco")).outcome
    assert a.balanced and b.balanced
    assert_allclose(a.peak_torque, b.peak_torque, rtol=1e-2)


@pytest.mark.slow
def test_the_whole_suite_agrees_with_the_thesis() -> None:
    results = {n: run_scenario(n) for n in SCENARIOS}
    rows, claims = compare(results)
    assert all(r.agrees for r in rows), [r.note for r in rows if not r.agrees]
    assert all(c.holds for c in claims), [c.text for c in claims if not c.holds]


def test_scenario_options_are_checked() -> None:
    sc = get_scenario("dlqr-10ms")
    with pytest.raises(InputError, match="unknown scenario option"):
        sc.replace(speed=3)
    with pytest.raises(InputError, match="x0"):
        sc.replace(x0=(0.1, 0.0))
    with pytest.raises(InputError, match="unknown scenario"):
        get_scenario("handstand")
    with pytest.raises(InputError, match="deadzone"):
        sc.replace(deadzone=1.5)
    assert sc.replace(duration=None) == sc


def test_registry() -> None:
    assert {"lqr", "dlqr"} <= set(CONTROLLERS)
    c = make_controller("dlqr", ts=0.02, compensation="table")
    assert c.ts == 0.02
    with pytest.raises(InputError, match="unknown controller"):
        make_controller("pid")
    with pytest.raises(InputError, match="dlqr"):
        make_controller("dlqr", gain=3)
