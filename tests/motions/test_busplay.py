"""A page through the bus: one SYNC WRITE a board tick, the compliance in the page's first,
the servos' registers end on the board's goals."""

from __future__ import annotations

import pytest

from bioloid.bus import Bus, DynamixelEndpoint, MemoryTransport, VirtualAX12, VirtualBus
from bioloid.bus.virtual import Reply
from bioloid.motions.busplay import play_on_bus
from bioloid.motions.mtn import SLOTS, MotionFile, Page, Step
from bioloid.motions.playback import BOARD_TICK, board_ticks
from bioloid.motions.stock import READY, load_stock
from bioloid.protocol.packet import Instruction
from bioloid.servo.simple import SimpleServo


class _Spy(DynamixelEndpoint):
    """Counts the instructions the bus carries."""

    def __init__(self, bus: VirtualBus) -> None:
        super().__init__(bus)
        self.packets: list[bytes] = []

    def feed(self, data: bytes) -> list[Reply]:
        self.packets.append(bytes(data))
        return super().feed(data)


def _bus() -> tuple[Bus, VirtualBus, _Spy]:
    servos = VirtualBus([VirtualAX12(i, SimpleServo()) for i in range(1, 19)], clock="lockstep")
    spy = _Spy(servos)
    return Bus(MemoryTransport(spy)), servos, spy


def test_one_sync_write_a_tick_compliance_first_and_the_goals_arrive() -> None:
    motion = load_stock()
    bus, servos, spy = _bus()
    out = play_on_bus(bus, motion, "Bow", realtime=False)
    start = [512] * SLOTS  # the virtual servos start centred
    ticks = list(board_ticks(motion, motion.find("Bow"), start))
    assert out.ticks == out.sync_writes == len(ticks)
    assert out.duration == pytest.approx(len(ticks) * BOARD_TICK)
    assert out.compliance_writes == 1 and out.pages_played == [motion.find("Bow")]
    sync = [p for p in spy.packets if p[4] == Instruction.SYNC_WRITE]
    assert len(sync) == len(ticks)
    assert sync[0][5:7] == bytes([28, 4]) and all(p[5:7] == bytes([30, 2]) for p in sync[1:])
    for i in range(1, 19):
        dev = servos.device(i)
        assert dev is not None
        assert dev.get("goal_position") == READY[i - 1] == out.final_goals[i]
        assert dev.get("cw_compliance_slope") == dev.get("ccw_compliance_slope") == 32
        assert dev.get("torque_enable") == 1  # the board turned the torque on first


def test_the_wall_clock_paces_the_ticks_and_a_loop_needs_a_duration() -> None:
    step = Step(READY + (512,) * (SLOTS - 18), 0.0, 0.2)
    loop = MotionFile.from_pages(
        {1: Page("A", next=2, steps=(step,)), 2: Page("B", next=1, steps=(step,))}
    )
    bus, _, _ = _bus()
    with pytest.raises(ValueError, match="plays forever; give --duration"):
        play_on_bus(bus, loop, "A", realtime=False)
    now = [0.0]
    waits: list[float] = []

    def sleep(dt: float) -> None:
        waits.append(dt)
        now[0] += dt

    out = play_on_bus(bus, loop, 1, duration=0.6, clock=lambda: now[0], sleep=sleep)
    assert out.ticks == 75 and out.pages_played == [1, 2, 1]  # 25 ticks a page
    assert out.late_ticks == 0 and now[0] == pytest.approx(75 * BOARD_TICK)
    assert all(w == pytest.approx(BOARD_TICK) for w in waits[1:])


@pytest.mark.serial
def test_motion_play_port_against_bus_serve(capsys: pytest.CaptureFixture[str]) -> None:
    import json

    from bioloid.cli.main import main
    from tests.bus.conftest import start_server

    srv = start_server(["--robot", "humanoid", "--servo-model", "simple", "--tcp", "127.0.0.1:0"])
    try:
        argv = ["motion", "play", "bioloid", "--page", "Bow", "--port", srv.address]
        assert main([*argv, "--clock", "lockstep", "--json"]) == 0
        data = json.loads(capsys.readouterr().out)
        assert data["sync_writes"] == data["ticks"] and data["compliance_writes"] == 1
        assert data["final_goals"] == {str(i): READY[i - 1] for i in range(1, 19)}
        # the servos' own registers, on a second connection (a loaded machine: 0.5 s latency)
        with Bus.open(srv.address, latency=0.5) as bus:
            assert [bus.read_raw(i, "goal_position") for i in range(1, 19)] == list(READY)
            assert {bus.read_raw(i, "cw_compliance_slope") for i in range(1, 19)} == {32}
    finally:
        assert srv.stop() == 0


def test_through_a_lockstep_bus_the_humanoid_moves_as_in_the_direct_simulation() -> None:
    """The Bow through the virtual bus of ``bus serve --robot humanoid --physics mujoco
    --clock lockstep --period 0.008`` (in memory) and on the plant directly: the same state,
    bit for bit."""
    import numpy as np

    from bioloid.bus.physics import PhysicsEndpoint
    from bioloid.run.humanoid import HumanoidWorld
    from bioloid.simulation.humanoid import HumanoidPlant
    from bioloid.simulation.motionplay import play_on_humanoid

    motion = load_stock()
    world = HumanoidWorld(HumanoidPlant())
    servos = VirtualBus(world.devices(), clock="lockstep")
    out = play_on_bus(
        Bus(MemoryTransport(PhysicsEndpoint(servos, world, BOARD_TICK))),
        motion,
        "Bow",
        realtime=False,
    )
    direct = HumanoidPlant()
    sim = play_on_humanoid(motion, "Bow", plant=direct, reset=False, duration=out.duration)
    assert world.plant.t == pytest.approx(direct.t) == pytest.approx(out.duration)
    np.testing.assert_array_equal(world.plant.data.qpos, direct.data.qpos)
    np.testing.assert_array_equal(world.plant.data.qvel, direct.data.qvel)
    assert not sim.fell and sim.torso_tilt_max_deg > 30.0
