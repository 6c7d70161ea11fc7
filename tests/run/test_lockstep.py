"""What it must show (1): through the virtual bus in lockstep, the handstand run *is* the direct
simulation with the same controller and non-idealities.

Every quantity crosses the bus as the integer the direct simulation rounds to (encoder ticks,
speed units, gyro counts, wheel-mode speed units), and the physics advances exactly one
period per SYNC WRITE, so the trajectories agree to round-off; we assert 1e-12 (rad, rad/s,
N·m) and in practice they are bit for bit the same.
"""

from __future__ import annotations

import json
import math
import subprocess
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from bioloid import units
from bioloid.bus import Bus, MemoryTransport
from bioloid.control.registry import make_controller
from bioloid.dynamics import PlanarChain
from bioloid.robots import load_chain_robot
from bioloid.run import HandstandRunner, read_log, virtual_gymnast
from bioloid.studies.scenarios import get_scenario, run_scenario

from .conftest import BIOLOID, ENV, Proc

#: times real I/O or the wall clock: `make test` runs it alone, after the parallel pass
pytestmark = pytest.mark.serial

TOL = 1e-12


def _true(path: Path) -> np.ndarray:
    return np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)


def test_pty_lockstep_run_equals_direct_simulation(
    gymnast: Callable[..., Proc], tmp_path: Path
) -> None:
    rec, log = tmp_path / "true.csv", tmp_path / "run.csv"
    srv = gymnast("--physics", "mujoco", "--clock", "lockstep", "--record", str(rec))
    run = subprocess.run(
        [
            *BIOLOID,
            "run",
            "handstand",
            "--port",
            srv.address,
            "--no-pace",
            "--latency",
            "0.5",
            "--duration",
            "3",
            "--log",
            str(log),
            "--json",
        ],
        capture_output=True,
        text=True,
        env=ENV,
        timeout=120,
    )
    assert run.returncode == 0, run.stderr
    rep = json.loads(run.stdout)
    assert rep["ok"] and rep["stop"] == "completed" and rep["torque_off"] == "sent"
    assert srv.stop() == 0
    srv.output()

    sc = get_scenario("gyro-quantized").replace(plant="mujoco", duration=3.0)
    direct = run_scenario(sc)
    assert direct.outcome.balanced
    tr = direct.trajectory
    true = _true(rec)
    assert true.shape == (len(tr.t), 1 + 3 + 3 + 2) == (301, 9)
    np.testing.assert_allclose(true[:, 0], tr.t, rtol=0, atol=TOL)
    np.testing.assert_allclose(true[:, 1:4], tr.q, rtol=0, atol=TOL)
    np.testing.assert_allclose(true[:, 4:7], tr.qd, rtol=0, atol=TOL)
    np.testing.assert_allclose(true[:, 7:9], tr.u, rtol=0, atol=TOL)
    cols, stop = read_log(log)
    assert stop.startswith("completed") and "torque off: sent" in stop
    np.testing.assert_allclose(cols["u_shoulders"], tr.u_cmd[:, 0], rtol=0, atol=TOL)
    np.testing.assert_allclose(cols["u_hips"], tr.u_cmd[:, 1], rtol=0, atol=TOL)
    # what was read is the direct simulation's quantised measurement
    step = math.radians(300.0) / 1023
    np.testing.assert_array_equal(cols["pos_1"], np.round(tr.q[:, 1] / step) + 512)
    np.testing.assert_array_equal(cols["pos_11"], np.round(tr.q[:, 2] / step) + 512)
    np.testing.assert_array_equal(cols["board_angle"], np.round(tr.q[:, 0] / step))


@pytest.mark.parametrize(("scenario", "deadzone"), [("gyro-quantized", 0.0), ("deadzone", 0.10)])
def test_planar_physics_in_memory_equals_direct_simulation(scenario: str, deadzone: float) -> None:
    """The planar plant, and the thesis's dead zone (Fig. 6.6d: it fails in both)."""
    duration = 2.0 if deadzone == 0 else 6.0  # the dead zone fails after 4-5 s
    sc = get_scenario(scenario).replace(duration=duration)
    ep = virtual_gymnast("planar", "lockstep", deadzone=deadzone).endpoint()
    robot = load_chain_robot("gymnast")
    ctrl = make_controller("dlqr", robot, ts=0.01, compensation="table")
    rep = HandstandRunner(Bus(MemoryTransport(ep), retries=0), ctrl, robot, pace=False).run(
        duration
    )
    direct = run_scenario(sc)
    tr = direct.trajectory
    true = np.array([[s.t, *s.q, *s.qd, *s.tau] for s in ep.world.samples])
    # Present Speed saturates at 1023 units (11.9 rad/s), the direct simulation's rate does
    # not: the runs are the same until a joint first moves faster than that (while falling).
    # The state is the same up to that sample; the torque computed from it already differs.
    fast = np.abs(tr.qd[:, 1:]).max(axis=1) > units.MAGNITUDE_MASK * units.RADS_PER_SPEED_UNIT
    n = min(len(true), len(tr.t), int(np.argmax(fast)) if fast.any() else len(tr.t))
    assert n > 150
    np.testing.assert_allclose(true[: n + 1, 0], tr.t[: n + 1], rtol=0, atol=TOL)
    np.testing.assert_allclose(true[: n + 1, 1:4], tr.q[: n + 1], rtol=0, atol=TOL)
    np.testing.assert_allclose(true[: n + 1, 4:7], tr.qd[: n + 1], rtol=0, atol=TOL)
    np.testing.assert_allclose(true[:n, 7:9], tr.u[:n], rtol=0, atol=TOL)
    assert rep.ok == direct.outcome.balanced == (deadzone == 0.0)
    if not rep.ok:  # Fig. 6.6d: not stabilised, on the bus as in the direct simulation
        why = {"limit": "hips past its limit", "fell": "fell at"}  # the bus's stop: the loop's
        assert direct.outcome.reason.startswith(why[rep.stop])
        assert abs(rep.duration - direct.outcome.duration) <= 0.05


def test_hands_integrated_from_the_gyro_hold_10s_in_lockstep() -> None:
    """A real robot has no encoder on the hands: q1 from the integrated KRG3 rate holds too."""
    ep = virtual_gymnast("mujoco", "lockstep").endpoint()
    robot = load_chain_robot("gymnast")
    ctrl = make_controller("dlqr", robot, ts=0.01, compensation="table")
    bus = Bus(MemoryTransport(ep), retries=0)
    runner = HandstandRunner(bus, ctrl, robot, pace=False, hands="gyro")
    rep = runner.run(10.0)
    assert rep.ok and rep.cycles == 1001
    true = np.array([s.q for s in ep.world.samples])
    chain = PlanarChain(robot.view("real", friction=False))
    x, y = chain.com(true).T
    assert np.max(np.abs(np.arctan2(x, y))) < math.radians(30.0)
    # the estimate is not the direct simulation's (it drifts with the integrated 10 °/s
    # quantisation error) but stays within 0.05 rad of the true hands' angle over 10 s
    assert abs(rep.final_q[0] - true[-1, 0]) < 0.05
