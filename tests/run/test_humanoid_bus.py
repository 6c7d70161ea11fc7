"""The humanoid behind the bus: 18 virtual AX-12 and the sensor board on the simulated body.

A controller that writes torque on and then, each cycle, one SYNC WRITE of 18 goal positions
and reads the 18 present positions and the gyro, gets through the lockstep bus exactly the
trajectory of a direct simulation that writes the same registers and steps one period.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from bioloid.bus import Bus, MemoryTransport, SerialTransport
from bioloid.run.humanoid import PITCH_RATE, humanoid_bus
from bioloid.simulation.humanoid import HumanoidPlant

from .conftest import Proc, start_server

TOL = 1e-12
PERIOD = 0.01
READY = HumanoidPlant().robot.ready_ticks


def goals(k: int) -> dict[int, int]:
    """Cycle k's goals: the ready pose, the arms swinging forward and back (±60 ticks)."""
    g = dict(zip(range(1, 19), READY, strict=True))
    swing = round(60 * math.sin(2 * math.pi * k * PERIOD / 0.8))
    g[1] += swing
    g[2] -= swing
    return g


def drive(bus: Bus, cycles: int) -> list[dict[int, int]]:
    bus.sync_write("torque_enable", dict.fromkeys(range(1, 19), 1), raw=True)
    seen = []
    for k in range(cycles):
        bus.sync_write("goal_position", goals(k), raw=True)
        seen.append({i: bus.read_raw(i, "present_position") for i in range(1, 19)})
        bus.read_bytes(100, PITCH_RATE, 2)
    return seen


def direct(cycles: int) -> tuple[np.ndarray, list[dict[int, int]]]:
    plant = HumanoidPlant()
    plant.set_goal_ticks(list(READY))  # the registers' goal at power-on: present position
    rows = [(plant.t, *plant.data.qpos, *plant.data.qvel)]
    plant.step(PERIOD)  # the torque-enable SYNC WRITE's period
    seen = []
    for k in range(cycles):
        rows.append((plant.t, *plant.data.qpos, *plant.data.qvel))
        plant.set_goal_ticks(goals(k))
        plant.step(PERIOD)
        seen.append(plant.present_ticks())
    return np.array(rows), seen


def test_in_memory_lockstep_equals_direct_simulation() -> None:
    make, _, what, world = humanoid_bus("lockstep", period=PERIOD)
    assert "ids 1-18" in what
    cycles = 60
    seen = drive(Bus(MemoryTransport(make()), retries=0), cycles)
    true = np.array(world.samples)
    ref, ref_seen = direct(cycles)
    assert true.shape == ref.shape == (cycles + 1, 1 + 25 + 24)
    np.testing.assert_allclose(true, ref, rtol=0, atol=TOL)
    assert seen == ref_seen
    # the arms moved, the robot still stands
    assert abs(seen[20][1] - READY[0]) > 30
    assert math.degrees(world.plant.torso_tilt()) < 15


@pytest.mark.serial
def test_pty_lockstep_equals_direct_simulation(tmp_path: Path) -> None:
    rec = tmp_path / "true.csv"
    srv: Proc = start_server(
        [
            "--robot", "humanoid", "--physics", "mujoco", "--clock", "lockstep",
            "--period", str(PERIOD), "--record", str(rec), "--pty", str(tmp_path / "bus"),
        ]
    )  # fmt: skip
    cycles = 40
    try:
        with Bus(SerialTransport(srv.address, 1_000_000), latency=0.5) as bus:
            seen = drive(bus, cycles)
    finally:
        assert srv.stop() == 0
        srv.output()
    true = np.loadtxt(rec, delimiter=",", skiprows=1, ndmin=2)
    ref, ref_seen = direct(cycles)
    np.testing.assert_allclose(true, ref, rtol=0, atol=TOL)
    assert seen == ref_seen


def test_humanoid_physics_options_are_checked(capsys: pytest.CaptureFixture[str]) -> None:
    from bioloid.cli.main import main

    args = ["bus", "serve", "--robot", "humanoid", "--physics", "planar", "--pty", "/tmp/never"]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "error: --robot humanoid serves --physics mujoco in dynamixel mode only" in err


def test_page_budget_from_the_wire_format_and_the_virtual_bus() -> None:
    """One cycle of a page: a SYNC WRITE of 18 goals and 18 READs of Present Position."""
    from bioloid.bus.budget import budget
    from bioloid.bus.cm5 import reply_size
    from bioloid.protocol.packet import InstructionPacket, StatusPacket

    ids = range(1, 19)
    sync = len(InstructionPacket.sync_write(30, 2, {i: b"\x00\x02" for i in ids}).encode())
    read = len(InstructionPacket.read(1, 36, 2).encode())
    status = len(StatusPacket(1, 0, b"\x00\x02").encode())
    wire = sync + 18 * (read + status)
    assert (sync, read, status, wire) == (62, 8, 8, 350)
    # measured: the bytes one cycle puts on the virtual bus
    make, _, _, _ = humanoid_bus("lockstep", period=PERIOD)
    tr = MemoryTransport(make())
    bus = Bus(tr, retries=0)
    bus.sync_write("torque_enable", dict.fromkeys(ids, 1), raw=True)
    tx0, rx0 = tr.tx_bytes, tr.rx_bytes
    bus.sync_write("goal_position", goals(0), raw=True)
    for i in ids:
        bus.read_raw(i, "present_position")
    assert tr.tx_bytes - tx0 + tr.rx_bytes - rx0 == wire
    # eq. 2.1's counting at 1 Mbps: 285.7 Hz without return delays, 80 Hz at the factory 500 µs
    direct = budget("sync-write-read", 1_000_000, 18)
    assert direct.bytes_per_cycle == wire and direct.rate == pytest.approx(1e6 / 3500)
    assert budget("sync-write-read", 1_000_000, 18, return_delay=500e-6).rate == pytest.approx(80.0)
    # through the CM-5 relay at 57600 baud: a goal a request, each answered by (18 + 1) x 2
    # bytes (eq. 2.1), so a page step of 18 goals takes 18 exchanges: 8.4 Hz
    relay = budget("cm5", 57600, 18)
    assert relay.bytes_per_cycle == reply_size("positions", 18) == 38
    assert relay.rate / 18 == pytest.approx(57600 / (18 * 38 * 10))
    assert 8.4 < relay.rate / 18 < 8.5
