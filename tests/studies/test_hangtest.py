"""The hanging experiment identifies the gymnast on the bar; the controller built on it."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from bioloid.cli.main import main
from bioloid.control.registry import make_controller
from bioloid.control.robust import IDENTIFIED_POSTURE, RobustBalance, RobustOptions
from bioloid.dynamics import PlanarChain
from bioloid.errors import InputError
from bioloid.robots import load_chain_robot
from bioloid.servo.ax12 import JointActuator
from bioloid.simulation.actuators import ServoActuator
from bioloid.simulation.plants import make_plant
from bioloid.simulation.sensors import SensorConfig
from bioloid.studies.draws import MonteCarloConfig, draw_sample, perturbed_robot
from bioloid.studies.hangtest import HangingExperiment, plant_controller, run_hanging_experiment


def _normalised_error(estimate: np.ndarray, true: np.ndarray) -> float:
    return float(np.abs(estimate - true).max() / np.abs(true).max())


def test_exact_sensors_recover_the_real_chain_friction_and_dead_zone() -> None:
    robot = load_chain_robot("gymnast")
    plant = make_plant("planar", robot, com="real", friction=True, h=2e-3)
    rec = run_hanging_experiment(
        plant, sensors=SensorConfig(), actuator=ServoActuator(robot, deadzone=0.10)
    )
    ident = rec.identification
    true = PlanarChain(robot.view("real", friction=True)).base_parameters()
    # the real view: the CoG offsets of Table 4.1, which the controller view does not have
    assert _normalised_error(ident.theta, true) < 0.015
    assert abs(ident.friction[0] - robot.joints[0].friction) < 0.01
    tau_dz = JointActuator(servos=2, deadzone=0.10)
    expected = tau_dz.deadzone_units * tau_dz.resolution
    np.testing.assert_allclose(ident.deadzone_torque, expected, atol=0.01)
    # the hips never went near their stop and the hands swung
    assert rec.q[:, 2].min() > math.radians(-11.7)
    assert np.ptp(rec.q[:, 0]) > 0.2


@pytest.mark.parametrize("index", [0, 2, 3])
def test_quantised_sensors_on_perturbed_robots(index: int) -> None:
    cfg = MonteCarloConfig()
    d = draw_sample(cfg, index, 3)
    real = perturbed_robot(load_chain_robot("gymnast"), d)
    plant = make_plant("planar", real, com="real", friction=True, h=2e-3)
    rec = run_hanging_experiment(
        plant,
        sensors=SensorConfig(encoder=True, gyro=True),
        actuator=ServoActuator(real, deadzone=d.deadzone),
        seed=index,
    )
    true = PlanarChain(real.view("real", friction=True)).base_parameters()
    assert _normalised_error(rec.identification.theta, true) < 0.03
    assert abs(rec.identification.friction[0] - d.friction) < 0.02


def test_the_identified_controller_is_designed_on_the_estimate() -> None:
    robot = load_chain_robot("gymnast")
    plant = make_plant("planar", robot, com="real", friction=True, h=2e-3)
    act = ServoActuator(robot, deadzone=0.10)
    ctrl = plant_controller(
        "identified", robot, plant, sensors=SensorConfig(encoder=True, gyro=True), actuator=act
    )
    assert isinstance(ctrl, RobustBalance) and ctrl.name == "identified"
    # its gain is the DLQR of the real chain (CoG offsets and friction it measured) ...
    oracle = RobustBalance(robot, RobustOptions(model="real", posture=IDENTIFIED_POSTURE))
    assert np.abs(ctrl.K - oracle.K).max() / np.abs(oracle.K).max() < 0.12
    # ... and its set point the real chain's upright equilibrium
    assert abs(ctrl.q_ref[0] - oracle.q_star[0]) < 2e-3


def test_the_identified_controller_needs_an_experiment() -> None:
    with pytest.raises(InputError, match="hanging experiment"):
        make_controller("identified")


def test_bad_experiments_are_refused() -> None:
    with pytest.raises(InputError, match="one entry per actuated joint"):
        HangingExperiment(centre=(0.0,), amplitude=(0.1, 0.2))
    with pytest.raises(InputError, match="frequencies must be positive"):
        HangingExperiment(frequencies=(0.5, -1.0))
    plant = make_plant("planar", load_chain_robot("gymnast"), com="real", h=2e-3)
    with pytest.raises(InputError, match="moves 3 joints"):
        run_hanging_experiment(
            plant, experiment=HangingExperiment(centre=(0, 0, 0), amplitude=(0.1, 0.1, 0.1))
        )


@pytest.mark.slow
def test_all_nonidealities_identified_balances_30_s_where_the_dlqr_falls(
    capsys: pytest.CaptureFixture[str],
) -> None:
    argv = ["simulate", "handstand", "--scenario", "all-nonidealities", "--json"]
    assert main([*argv, "--controller", "identified"]) == 0
    ours = json.loads(capsys.readouterr().out)
    assert main(argv) == 0
    base = json.loads(capsys.readouterr().out)
    assert ours["balanced"] and ours["duration"] == 30.0, ours["reason"]
    assert not base["balanced"] and base["fell_at"] < 6.0
    assert max(ours["peak_torque"]) <= 2.0
    assert abs(ours["final_cog_angle"]) < math.radians(2.0)
