"""Any PoseController through the bus (run/body.py): on a lockstep bus, over either link, the
run equals the direct loop (simulation/bodyloop.py) bit for bit; the CM-5's pose exchange on
the simulated body; torque off when the bus is lost."""

from __future__ import annotations

import json
import math
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

from bioloid.bus import Bus, MemoryTransport, budget
from bioloid.bus.cm5pose import (
    BAD_REQUEST,
    POLL,
    CM5PoseClient,
    decode_pose_reply,
    encode_control_request,
    encode_pose_request,
)
from bioloid.cli.run_walk_cmd import closed_loop_walk, open_loop_walk
from bioloid.control.body import BodyMeasurement, PoseCommand
from bioloid.errors import ProtocolError
from bioloid.locomotion import VelocityCommand
from bioloid.run import read_log
from bioloid.run.body import BodyLink, BodyRunner, CM5Link, DynamixelLink
from bioloid.run.humanoid import HumanoidWorld, humanoid_bus
from bioloid.simulation.bodyloop import PoseLoopResult, run_pose_loop
from bioloid.simulation.humanoid import HumanoidPlant
from bioloid.units import RAD_PER_TICK

from .conftest import BIOLOID, ENV, Proc, start_server

TOL = 1e-12
IDS = list(range(1, 19))
SEED = 7


class Probe:
    """A controller that uses every part of the measurement and of the command (and keeps a
    state, so that its reset counts): arm swings fed back on the encoders, the gyros and the
    accelerometer; new compliance slopes every 0.1 s; torque off for the last 0.06 s."""

    name = "probe"

    def __init__(self, ts: float, duration: float) -> None:
        self.ts = ts
        self.duration = duration
        self.ready = HumanoidPlant().robot.ready_q
        self.reset()

    def reset(self) -> None:
        self.last = 0.0

    def compute(self, t: float, meas: BodyMeasurement) -> PoseCommand:
        g, a = meas.gyro, meas.accel
        feedback = 0.3 * g[0] - 0.7 * g[2] + 0.02 * (a @ [1.0, 2.0, 3.0]) - 0.4 + self.last
        self.last = 0.5 * float(np.tanh(feedback))
        goal = self.ready.copy()
        goal[0:2] += 0.4 * math.sin(2 * math.pi * t / 0.5) + 0.1 * self.last
        goal[0] += 0.2 * (meas.q[1] - self.ready[1])
        level = 3 + int(t / 0.1) % 4
        slope = np.full(18, 2**level * 0.00511)
        return PoseCommand(goal=goal, slope=slope, torque=t < self.duration - 0.06)


def _world(mode: str, ts: float) -> tuple[object, HumanoidWorld]:
    served = "cm5" if mode.startswith("cm5") else mode
    make, _, _, world = humanoid_bus("lockstep", period=ts, seed=SEED, mode=served)
    return make(), world


def _link(mode: str, endpoint: object) -> BodyLink:
    """``cm5``: the pose exchange's word frame; ``cm5-pose10``: its packed frame."""
    tr = MemoryTransport(endpoint)  # type: ignore[arg-type]
    if mode.startswith("cm5"):
        return CM5Link(CM5PoseClient(tr, 18, latency=0.0, packed=mode == "cm5-pose10"))
    return DynamixelLink(Bus(tr, retries=0), IDS)


def _direct(ctrl: object, duration: float) -> tuple[PoseLoopResult, HumanoidPlant]:
    plant = HumanoidPlant(seed=SEED)
    return run_pose_loop(plant, ctrl, duration), plant  # type: ignore[arg-type]


@pytest.mark.parametrize(("mode", "ts"), [("dynamixel", 0.01), ("cm5", 0.02), ("cm5-pose10", 0.02)])
def test_lockstep_equals_the_direct_loop(mode: str, ts: float, tmp_path: Path) -> None:
    duration = 0.6
    ctrl = Probe(ts, duration)
    ref, plant = _direct(ctrl, duration)
    endpoint, world = _world(mode, ts)
    rep = BodyRunner(_link(mode, endpoint), ctrl, world.plant.robot, pace=False).run(
        duration, tmp_path / "run.csv"
    )
    assert rep.ok and rep.torque_off == "held" and rep.cycles == len(ref.t) == round(duration / ts)
    # the true state at every SYNC WRITE, and at the end
    np.testing.assert_allclose(np.array(world.samples), ref.state, rtol=0, atol=TOL)
    d = world.plant.data
    np.testing.assert_allclose([world.plant.t, *d.qpos, *d.qvel], ref.final_state, rtol=0, atol=TOL)
    # what was measured and written, cycle by cycle
    cols, stop = read_log(tmp_path / "run.csv")
    assert stop.startswith("completed")
    pos = np.column_stack([cols[f"pos_{i}"] for i in IDS])
    np.testing.assert_array_equal(pos, ref.ticks)
    np.testing.assert_array_equal(np.column_stack([cols[f"goal_{i}"] for i in IDS]), ref.goal)
    assert np.array_equal(cols["torque"].astype(bool), ref.torque) and not ref.torque[-1]
    assert rep.final_ticks == tuple(plant.present_ticks()[i] for i in IDS)
    # the probe did move the arms, and the registers it wrote are the servos'
    assert np.ptp(ref.ticks[:, 0]) > 100
    slope = world.servos[0].get("cw_compliance_slope")
    assert slope == round(plant.servos.cw_slope[0] / RAD_PER_TICK) != 32
    assert world.servos[0].get("torque_enable") == 0


class OneBehind:
    """The direct loop's view of ``--ahead 2``: the controller is shown the measurement of
    one sample before (the first one twice), under the current time."""

    def __init__(self, inner: Probe) -> None:
        self.inner = inner
        self.ts = inner.ts

    def reset(self) -> None:
        self.inner.reset()
        self.seen: list[BodyMeasurement] = []

    def compute(self, t: float, meas: BodyMeasurement) -> PoseCommand:
        self.seen.append(meas)
        m = self.seen[max(0, len(self.seen) - 2)]
        return self.inner.compute(t, BodyMeasurement(t, m.q, m.gyro, m.accel))


def test_two_requests_ahead_is_the_direct_loop_one_sample_behind() -> None:
    ts, duration = 0.02, 0.6
    ref, plant = _direct(OneBehind(Probe(ts, duration)), duration)
    endpoint, world = _world("cm5", ts)
    link = CM5Link(CM5PoseClient(MemoryTransport(endpoint), 18, latency=0.0), ahead=2)  # type: ignore[arg-type]
    rep = BodyRunner(link, Probe(ts, duration), world.plant.robot, pace=False).run(duration)
    assert rep.ok and rep.cycles == len(ref.t)
    np.testing.assert_allclose(np.array(world.samples), ref.state, rtol=0, atol=TOL)
    assert rep.final_ticks == tuple(plant.present_ticks()[i] for i in IDS)
    # and it is not the one-ahead run
    endpoint1, world1 = _world("cm5", ts)
    BodyRunner(_link("cm5", endpoint1), Probe(ts, duration), world1.plant.robot, pace=False).run(
        duration
    )
    assert np.abs(np.array(world1.samples) - ref.state).max() > 1e-3


class _Drop:
    """An endpoint whose answers are lost after ``after`` requests (the line cut one way);
    what it is sent still reaches the servos."""

    def __init__(self, inner: object, after: int) -> None:
        self.inner = inner
        self.after = after
        self.fed = 0

    def feed(self, data: bytes) -> list[object]:
        out = self.inner.feed(data)  # type: ignore[attr-defined]
        self.fed += len(out)
        return out if self.fed <= self.after else []

    def expire(self) -> list[object]:
        return []


@pytest.mark.parametrize(
    ("mode", "after", "torque"),
    [("dynamixel", 19 * 3 + 100, "sent"), ("cm5", 10, "sent, unanswered")],
)
def test_torque_off_when_the_answers_stop(mode: str, after: int, torque: str) -> None:
    endpoint, world = _world(mode, 0.02)
    ctrl = open_loop_walk(VelocityCommand(0.1), 2.0, 0.02)
    link = _link(mode, _Drop(endpoint, after))
    if mode == "dynamixel":
        link.bus.latency = 0.0  # type: ignore[attr-defined]
    rep = BodyRunner(link, ctrl, world.plant.robot, pace=False).run(2.0)
    assert rep.stop == "timeout" and "lost reply" in rep.reason
    assert rep.torque_off.startswith(torque)
    assert 0 < rep.cycles < 100
    assert all(s.get("torque_enable") == 0 for s in world.servos)


def test_the_pose_endpoint_refuses_a_corrupt_request_and_writes_nothing() -> None:
    endpoint, world = _world("cm5", 0.02)
    before = [s.get("goal_position") for s in world.servos]
    req = bytearray(encode_pose_request([600] * 18))
    req[5] ^= 0x01
    (r,) = endpoint.feed(b"\x00\x42" + bytes(req))  # type: ignore[attr-defined]
    assert r.data[2] & BAD_REQUEST
    with pytest.raises(ProtocolError, match="arrived corrupt"):
        decode_pose_reply(r.data, 18)
    assert [s.get("goal_position") for s in world.servos] == before and world.held
    (r,) = endpoint.feed(encode_control_request(POLL))  # type: ignore[attr-defined]
    ans = decode_pose_reply(r.data, 18)
    assert list(ans.positions) == [world.plant.present_ticks()[i] for i in IDS]
    # the board's counts, through the relay: the second draw of a plant of the same seed
    # (the refused request's answer read the board once too)
    twin = HumanoidPlant(seed=SEED)
    twin.read_imu()
    imu = twin.read_imu()
    assert ans.gyro_counts == tuple(imu.gyro_counts) and ans.accel == tuple(imu.accel_counts)


def _walk(duration: float, ts: float) -> PoseLoopResult:
    """The direct loop of ``run walk``'s default controller, the closed-loop walk."""
    ctrl = closed_loop_walk(VelocityCommand(0.2), duration, ts)
    return _direct(ctrl, duration)[0]


@pytest.mark.slow  # lockstep: no wall clock, so not serial
@pytest.mark.parametrize(("link", "ts"), [("dxl", 0.01), ("cm5", 0.02)])
def test_pty_lockstep_run_walk_equals_the_direct_loop(link: str, ts: float, tmp_path: Path) -> None:
    """The CM-5 case runs ``run walk``'s default frame, the packed ``pose10`` (the word frame
    is the in-memory case's, and goes through a pty in the kill test below)."""
    duration = 2.0
    rec, log = tmp_path / "true.csv", tmp_path / "run.csv"
    mode = ["--mode", "cm5", "--exchange", "pose"] if link == "cm5" else []
    srv: Proc = start_server(
        ["--robot", "humanoid", "--physics", "mujoco", "--clock", "lockstep", "--period", str(ts),
         "--seed", str(SEED), "--record", str(rec), "--pty", str(tmp_path / "bus"), *mode]
    )  # fmt: skip
    try:
        run = subprocess.run(
            [*BIOLOID, "run", "walk", "--port", srv.address, "--link", link, "--rate",
             str(1 / ts), "--duration", str(duration), "--lockstep", "--log", str(log),
             "--latency", "0.5", "--json"],
            capture_output=True, text=True, env=ENV, timeout=120,
        )  # fmt: skip
    finally:
        assert srv.stop() == 0
        srv.output()
    assert run.returncode == 0, run.stderr
    rep = json.loads(run.stdout)
    assert rep["controller"] == "walk" and rep["cycles"] == round(duration / ts)
    ref = _walk(duration, ts)
    true = np.loadtxt(rec, delimiter=",", skiprows=1, ndmin=2)
    np.testing.assert_allclose(true, ref.state, rtol=0, atol=TOL)
    cols, _ = read_log(log)
    np.testing.assert_array_equal(np.column_stack([cols[f"pos_{i}"] for i in IDS]), ref.ticks)


@pytest.mark.slow  # lockstep: no wall clock, so not serial
def test_killing_the_cm5_stops_the_walk_with_torque_off_attempted(tmp_path: Path) -> None:
    log = tmp_path / "run.csv"
    srv = start_server(
        ["--robot", "humanoid", "--physics", "mujoco", "--clock", "lockstep", "--mode", "cm5",
         "--exchange", "pose", "--period", "0.02", "--pty", str(tmp_path / "cm5")]
    )  # fmt: skip
    run = subprocess.Popen(
        [*BIOLOID, "run", "walk", "--port", srv.address, "--link", "cm5", "--duration", "10",
         "--exchange", "pose", "--log", str(log), "--latency", "0.5"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV,
    )  # fmt: skip
    try:
        end = time.monotonic() + 60
        while time.monotonic() < end:
            tmp = list(tmp_path.glob(".run.*.csv"))
            if tmp and tmp[0].read_text(encoding="utf-8").count("\n") > 20:
                break
            time.sleep(0.05)
        srv.proc.kill()
        srv.proc.wait(10)
        t_kill = time.monotonic()
        rc = run.wait(30)
        took = time.monotonic() - t_kill
    finally:
        if run.poll() is None:
            run.kill()
        srv.stop()
        srv.output()
    err = run.communicate(timeout=10)[1]
    assert rc == 1, err
    lines = [ln for ln in err.splitlines() if ln.startswith("error:")]
    assert len(lines) == 1 and lines[0].startswith("error: walk stopped: bus failed:"), err
    assert "torque off: failed" in lines[0]
    assert took < 5.0
    cols, stop = read_log(log)
    assert stop.startswith("bus-error: bus failed:") and "torque off: failed" in stop
    # every cycle up to the kill (a slot is skipped only when the loop ran a period late):
    # at least the 20 rows seen under the header before the kill
    assert len(cols["cycle"]) >= 20 and np.all(np.diff(cols["cycle"]) >= 1)
    np.testing.assert_allclose(cols["t"], cols["cycle"] * 0.02, rtol=1e-12)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (
            ["run", "walk", "--port", "/nonexistent/p", "--link", "usb"],
            "--link 'usb': expected dxl or cm5",
        ),
        (
            ["run", "walk", "--port", "/nonexistent/p", "--rate", "0"],
            "--rate 0.0: expected a positive",
        ),
        (
            ["bus", "serve", "--mode", "cm5", "--exchange", "pose", "--pty", "/nonexistent/p"],
            "--exchange pose relays the humanoid's servos and sensor board",
        ),
        (
            ["bus", "serve", "--seed", "3", "--pty", "/nonexistent/p"],
            "--seed is for --robot humanoid",
        ),
        (
            ["run", "walk", "--port", "/nonexistent/p", "--link", "cm5", "--exchange", "pose11"],
            "--exchange 'pose11': expected pose10 or pose",
        ),
    ],
)
def test_bad_walk_and_serve_options_are_one_line_errors(
    args: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    from bioloid.cli.main import main

    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and message in err[0], err


def test_budget_command_prints_the_pose_exchanges(capsys: pytest.CaptureFixture[str]) -> None:
    from bioloid.cli.main import main

    args = ["bus", "budget", "--baud", "57600", "--servos", "18", "--exchange", "cm5-pose"]
    assert main([*args, "--exchange", "pose", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)["budgets"]
    assert [(r["exchange"], r["bytes_per_cycle"]) for r in rows] == [
        ("cm5-pose", 50),
        ("pose", 378),
    ]
    assert rows[0]["rate"] == pytest.approx(115.2)
    assert main([*args, "--no-overlap", "--slopes", "--json"]) == 0
    (row,) = json.loads(capsys.readouterr().out)["budgets"]
    assert row["bytes_per_cycle"] == 108 and row["rate"] == pytest.approx(57600 / 1080)


@pytest.mark.serial
@pytest.mark.slow
def test_pose_stream_through_the_realtime_cm5_reaches_its_budget(tmp_path: Path) -> None:
    """Two pose requests kept ahead (eq. 2.1's condition): the 50-byte answers fill the
    57600-baud line, 115.2 Hz."""
    from bioloid.bus import SerialTransport, run_pose_stream

    srv = start_server(
        ["--robot", "humanoid", "--physics", "mujoco", "--clock", "realtime", "--realtime",
         "--mode", "cm5", "--exchange", "pose", "--baud", "57600", "--pty", str(tmp_path / "c")]
    )  # fmt: skip
    tr = SerialTransport(srv.address, 57600)
    try:
        client = CM5PoseClient(tr, 18, latency=0.5)
        client.send_poll()
        goals = list(client.receive().positions)
        rep = run_pose_stream(client, goals, 230, pipeline=2)  # ≈ 2 s
    finally:
        tr.close()
        srv.stop()
        srv.output()
    bound = budget("cm5-pose", 57600, 18).rate
    assert bound == pytest.approx(115.2)
    # the median period (robust to a loaded machine's stalls) is the line's; the line is
    # never beaten: every answer's 50 bytes cross it after the first request went out
    assert 1.0 / rep.period_p50 == pytest.approx(bound, rel=0.02)
    assert rep.cycles / rep.elapsed < bound
