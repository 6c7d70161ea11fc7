"""A policy as a Controller, in simulate and in the Monte Carlo; a Controller as a policy."""

from __future__ import annotations

import numpy as np
import pytest

from bioloid.control.base import Controller
from bioloid.control.registry import ControllerSpec, make_controller, register_controller
from bioloid.envs import ControllerPolicy, HandstandEnv, PolicyController
from bioloid.errors import InputError
from bioloid.studies.draws import MonteCarloConfig
from bioloid.studies.montecarlo import run_sample
from bioloid.studies.scenarios import get_scenario, run_scenario


def test_a_policy_runs_as_a_controller_in_simulate() -> None:
    # the DLQR wrapped both ways is the DLQR, to the bit
    sc = get_scenario("gyro-quantized").replace(duration=1.0)
    plain = run_scenario(sc, seed=0)
    wrapped_ctrl = PolicyController(
        ControllerPolicy(make_controller("dlqr", ts=0.01, compensation="table")), ts=0.01
    )
    assert isinstance(wrapped_ctrl, Controller)
    from bioloid.robots import load_chain_robot
    from bioloid.simulation.actuators import ServoActuator
    from bioloid.simulation.loop import simulate
    from bioloid.simulation.plants import make_plant
    from bioloid.simulation.sensors import SensorConfig

    robot = load_chain_robot("gymnast")
    res = simulate(
        make_plant("planar", robot, com="real", friction=False),
        wrapped_ctrl,
        duration=1.0,
        q0=[np.pi / 2 + 0.05, 0.0, 0.0],
        sensors=SensorConfig(encoder=True, gyro=True),
        actuator=ServoActuator(robot),
    )
    np.testing.assert_array_equal(res.trajectory.q, plain.trajectory.q)
    np.testing.assert_array_equal(res.trajectory.u, plain.trajectory.u)
    assert res.outcome.balanced and res.outcome.reason == plain.outcome.reason


def test_a_policy_runs_in_the_monte_carlo() -> None:
    def factory(robot, *, ts: float = 0.01, **_: object) -> PolicyController:  # type: ignore[no-untyped-def]
        inner = make_controller("dlqr", robot, ts=ts, compensation="hands")
        return PolicyController(ControllerPolicy(inner), ts=ts, name="policy-dlqr")

    # a registration is process-wide: the name is this test's own
    register_controller("policy-dlqr", ControllerSpec(factory, description="test"), replace=True)
    cfg = MonteCarloConfig(samples=2, duration=0.6, seed=1)
    for i in range(2):
        a = run_sample("dlqr", cfg, i)
        b = run_sample("policy-dlqr", cfg, i)
        assert (a.success, a.fell_at, a.peak_torque, a.reason) == (
            b.success,
            b.fell_at,
            b.peak_torque,
            b.reason,
        )


def test_policy_controller_takes_predict_tuples_and_checks_sizes() -> None:
    env = HandstandEnv("dlqr-10ms", duration=0.05)
    obs, _ = env.reset(seed=0)
    pc = PolicyController(lambda o: (np.array([0.5, -0.25]), None))
    from bioloid.envs import measurement

    np.testing.assert_array_equal(pc.compute(0.0, measurement(obs, 0.0)), [1.0, -0.5])
    bad = PolicyController(lambda o: np.zeros(3))
    with pytest.raises(InputError, match="returned 3 values"):
        bad.compute(0.0, measurement(obs, 0.0))
    with pytest.raises(InputError, match="callable"):
        PolicyController(42)  # type: ignore[arg-type]
    with pytest.raises(InputError, match="ts"):
        PolicyController(lambda o: o, ts=0.0)


def test_controller_policy_refuses_another_period() -> None:
    pol = ControllerPolicy(make_controller("dlqr", ts=0.02))
    with pytest.raises(InputError, match=r"ts = 0\.02"):
        pol.check(HandstandEnv("dlqr-10ms"))
    with pytest.raises(InputError, match="ts, reset"):
        ControllerPolicy(object())  # type: ignore[arg-type]
