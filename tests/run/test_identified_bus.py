"""The chosen balance controller, ``identified``, through the bus: the hanging experiment
(``bioloid run hangtest``) and then the handstand (``bioloid run handstand --controller
identified --identification FILE``).

In lockstep every quantity crosses the bus as the integer the simulator rounds to, so the
bus's experiment must log exactly what the simulator's logs, its estimate must be the
simulator's, and the handstand designed on it must be the direct simulation's
(``all-nonidealities`` with ``identified``, which runs the same experiment first).
"""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from bioloid.bus import Bus, MemoryTransport
from bioloid.cli.main import main
from bioloid.cli.run_cmd import load_identification
from bioloid.control.registry import make_controller
from bioloid.identification.chain import IDENTIFICATION_FORMAT, ChainIdentification
from bioloid.robots import ChainRobot, load_chain_robot
from bioloid.run import (
    HandstandRunner,
    run_hanging_experiment_bus,
    virtual_gymnast,
)
from bioloid.simulation.actuators import ServoActuator
from bioloid.simulation.loop import simulate
from bioloid.simulation.plants import make_plant
from bioloid.simulation.sensors import SensorConfig
from bioloid.studies.hangtest import (
    HangingRecord,
    controller_options,
    hanging_x0,
    run_hanging_experiment,
)
from bioloid.studies.scenarios import get_scenario, run_scenario

from .conftest import BIOLOID, ENV, Proc

TOL = 1e-12


def _real(robot: ChainRobot) -> ChainRobot:
    """The gymnast with the bar's friction, 0.3 N·m·s/rad (what `--friction` serves)."""
    hands = dataclasses.replace(robot.joints[0], friction=0.3)
    return dataclasses.replace(robot, joints=(hands, *robot.joints[1:]))


def _direct_experiment(deadzone: float) -> tuple[HangingRecord, np.ndarray]:
    """The simulator's hanging experiment on the planar gymnast with the bar's friction."""
    real = _real(load_chain_robot("gymnast"))
    plant = make_plant("planar", real, com="real", friction=True)
    rec = run_hanging_experiment(
        plant,
        sensors=SensorConfig(encoder=True, gyro=True),
        actuator=ServoActuator(real, deadzone=deadzone),
    )
    return rec, hanging_x0(plant)


def _direct_handstand(duration: float) -> np.ndarray:
    """``all-nonidealities`` on the planar plant with ``identified``: [t, q, q̇, τ] rows."""
    sc = get_scenario("all-nonidealities").replace(
        plant="planar", duration=duration, controller="identified"
    )
    res = run_scenario(sc)
    assert res.outcome.balanced
    tr = res.trajectory
    return np.column_stack([tr.t, tr.q, tr.qd, tr.u])


def test_identified_through_the_bus_is_the_direct_simulation() -> None:
    robot = load_chain_robot("gymnast")
    direct, x0 = _direct_experiment(0.10)
    ep = virtual_gymnast("planar", "lockstep", x0=x0, deadzone=0.10, friction=True).endpoint()
    rep, rec = run_hanging_experiment_bus(Bus(MemoryTransport(ep), retries=0), robot, pace=False)
    assert rep.ok and rep.cycles == 1001 and rec is not None
    # the same log: what was measured and commanded, cycle for cycle
    np.testing.assert_array_equal(rec.t, direct.t)
    np.testing.assert_array_equal(rec.q, direct.q)
    np.testing.assert_array_equal(rec.u, direct.u)
    ident, ref = rec.identification, direct.identification
    np.testing.assert_array_equal(ident.theta, ref.theta)
    np.testing.assert_array_equal(ident.friction, ref.friction)
    np.testing.assert_array_equal(ident.deadzone_torque, ref.deadzone_torque)
    # and an estimate of the robot: the bar's 0.3 and the servos' 10 % (0.21 N·m a joint)
    assert abs(ident.friction[0] - 0.3) < 0.02
    np.testing.assert_allclose(ident.deadzone_torque, 0.2097, atol=0.01)

    ctrl = make_controller("identified", robot, ts=0.01, **controller_options(ident, robot))
    ep2 = virtual_gymnast("planar", "lockstep", deadzone=0.10, friction=True).endpoint()
    rep2 = HandstandRunner(Bus(MemoryTransport(ep2), retries=0), ctrl, robot, pace=False).run(3.0)
    assert rep2.ok
    true = np.array([[s.t, *s.q, *s.qd, *s.tau] for s in ep2.world.samples])
    ref_run = _direct_handstand(3.0)
    assert true.shape == ref_run.shape == (301, 9)
    np.testing.assert_allclose(true, ref_run, rtol=0, atol=TOL)


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [*BIOLOID, "run", *args], capture_output=True, text=True, env=ENV, timeout=180
    )


@pytest.mark.slow
@pytest.mark.serial  # real ptys and subprocesses: `make test` runs these after the rest
def test_hangtest_then_handstand_over_a_pty(gymnast: Callable[..., Proc], tmp_path: Path) -> None:
    """The two commands a user runs, each against `bus serve --physics` on a real pty."""
    ident_file, rec = tmp_path / "hang.json", tmp_path / "true.csv"
    srv = gymnast(
        "--physics", "planar", "--clock", "lockstep", "--x0", "hanging",
        "--friction", "--deadzone", "0.1",
    )  # fmt: skip
    run = _run("hangtest", "--port", srv.address, "--no-pace", "--latency", "0.5",
               "--save", str(ident_file), "--json")  # fmt: skip
    assert run.returncode == 0, run.stderr
    rep = json.loads(run.stdout)
    assert rep["ok"] and rep["torque_off"] == "sent" and rep["saved"] == str(ident_file)
    assert srv.stop() == 0
    srv.output()
    saved = json.loads(ident_file.read_text())
    assert saved["format"] == IDENTIFICATION_FORMAT and saved["robot"] == "gymnast"
    direct, _ = _direct_experiment(0.10)
    assert saved["theta"] == direct.identification.theta.tolist()

    srv2 = gymnast(
        "--physics", "planar", "--clock", "lockstep", "--friction", "--deadzone", "0.1",
        "--record", str(rec),
    )  # fmt: skip
    run2 = _run("handstand", "--port", srv2.address, "--no-pace", "--latency", "0.5",
                "--controller", "identified", "--identification", str(ident_file),
                "--duration", "2", "--json")  # fmt: skip
    assert run2.returncode == 0, run2.stderr
    assert json.loads(run2.stdout)["ok"]
    assert srv2.stop() == 0
    srv2.output()
    # the direct simulation of the controller designed on the file (its experiment is the
    # one compared above, so none is run again here)
    robot = load_chain_robot("gymnast")
    options = load_identification(str(ident_file), robot)
    ctrl = make_controller("identified", robot, ts=0.01, **options)
    real = _real(robot)
    res = simulate(
        make_plant("planar", real, com="real", friction=True),
        ctrl,
        duration=2.0,
        q0=[math.pi / 2 + 0.05, 0.0, 0.0],
        sensors=SensorConfig(encoder=True, gyro=True),
        actuator=ServoActuator(real, deadzone=0.10),
    )
    tr = res.trajectory
    true = np.loadtxt(rec, delimiter=",", skiprows=1, ndmin=2)
    np.testing.assert_allclose(true, np.column_stack([tr.t, tr.q, tr.qd, tr.u]), rtol=0, atol=TOL)


@pytest.mark.serial
def test_a_stopped_hangtest_saves_nothing(gymnast: Callable[..., Proc], tmp_path: Path) -> None:
    ident_file = tmp_path / "hang.json"
    ident_file.write_text("earlier estimate\n")
    srv = gymnast("--physics", "planar", "--clock", "lockstep", "--x0", "hanging")
    run = _run("hangtest", "--port", srv.address, "--no-pace", "--latency", "0.05",
               "--retries", "0", "--board-id", "99", "--save", str(ident_file))  # fmt: skip
    assert run.returncode == 1
    err = run.stderr.strip().splitlines()
    assert len(err) == 1 and "sensor board 99 does not answer" in err[0]
    assert "nothing identified" in err[0]
    assert ident_file.read_text() == "earlier estimate\n"


def _saved(tmp_path: Path, **change: object) -> Path:
    data = {
        "format": IDENTIFICATION_FORMAT,
        "robot": "gymnast",
        "theta": [1.0] * 15,
        "friction": [0.3, 0.0, 0.0],
        "deadzone_torque": [0.2, 0.2],
        "rms": 0.01,
        "rows": 100,
        "condition": 50.0,
        **change,
    }
    path = tmp_path / "hang.json"
    path.write_text(json.dumps(data))
    return path


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--controller", "identified"], "run bioloid run hangtest --save FILE"),
        (["--controller", "dlqr", "--identification", "x.json"], "--identification is for"),
        (["--controller", "identified", "--identification", "missing.json"], "cannot read it"),
    ],
)
def test_handstand_identified_bad_input(
    argv: list[str], message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = [str(tmp_path / a) if a.endswith(".json") else a for a in argv]
    assert main(["run", "handstand", "--port", str(tmp_path / "no-port"), *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and message in err[0]


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"format": "other/2"}, "format is 'other/2', expected"),
        ({"robot": "humanoid"}, "robot is 'humanoid', expected 'gymnast'"),
        ({"theta": [1.0] * 14}, "theta must be 15 finite numbers for this 3-link chain"),
        ({"theta": "many"}, "theta must be"),
        ({"friction": [-0.1, 0.0, 0.0]}, "friction must not be negative"),
        ({"deadzone_torque": [0.2, None]}, "deadzone_torque must be 2 finite numbers"),
        ({"rows": "a hundred"}, "rows must be a number, got 'a hundred'"),
    ],
)
def test_a_bad_identification_file_is_named(
    change: dict[str, object], message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _saved(tmp_path, **change)
    argv = ["run", "handstand", "--port", str(tmp_path / "no-port"), "--controller",
            "identified", "--identification", str(path)]  # fmt: skip
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"--identification {path}: " in err[0] and message in err[0]


def test_not_json_is_named(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "hang.json"
    path.write_text("{theta: 1")
    argv = ["run", "handstand", "--port", str(tmp_path / "no-port"), "--controller",
            "identified", "--identification", str(path)]  # fmt: skip
    assert main(argv) == 2
    assert "not JSON" in capsys.readouterr().err


def test_identification_round_trips_through_json() -> None:
    robot = load_chain_robot("gymnast")
    template = robot.view("controller", friction=False)
    rng = np.random.default_rng(3)
    ident = ChainIdentification(
        theta=rng.normal(size=15),
        friction=np.array([0.123456789012345, 0.0, 0.0]),
        deadzone_torque=rng.uniform(0, 0.3, 2),
        rms=0.0123,
        rows=321,
        condition=45.6,
    )
    back = ChainIdentification.from_dict(json.loads(json.dumps(ident.to_dict())), template)
    for f in dataclasses.fields(ident):
        np.testing.assert_array_equal(getattr(back, f.name), getattr(ident, f.name))
