"""The simulated humanoid behind the bus: 18 virtual AX-12 and the sensor board on its body.

:class:`HumanoidWorld` puts a :class:`~bioloid.simulation.humanoid.HumanoidPlant` behind
Protocol 1.0 devices, as :class:`bioloid.bus.physics.GymnastWorld` does for the gymnast:

* one :class:`~bioloid.bus.virtual.VirtualAX12` per servo (ids 1–18, the full control table);
  when the world integrates, every servo's registers (decoded by the virtual servo into a
  :class:`~bioloid.servo.interface.ServoCommand`) are written to the plant's servo model, so
  the registers act on the body exactly as :meth:`HumanoidPlant.command` does; Present
  Position, Speed and Load are the shaft's angle, rate and motor torque;
* a :class:`HumanoidBoard` (id 100): the torso's two KRG-3 gyros and the accelerometer, in
  counts (:data:`HUMANOID_BOARD_TABLE`).

Time as in the gymnast's world: each device keeps the time it was brought up to, the world
integrates the plant in whole steps up to the latest; the world is *held* (standing, or lying,
as started: a person holding it) until the first SYNC WRITE, and with a lockstep bus the
:class:`~bioloid.bus.physics.PhysicsEndpoint` advances the bus by one ``period`` after each
valid SYNC WRITE, so cycle k of a controller sees the state at k·period, as a direct
simulation that writes the same registers and steps ``period`` does
(tests/run/test_humanoid_bus.py: equal to 1e-12).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

from bioloid import units
from bioloid.bus.cm5frames import ACCEL_X, ACCEL_Y, ACCEL_Z, PITCH_RATE, ROLL_RATE
from bioloid.bus.cm5pose import CM5PoseEndpoint
from bioloid.bus.physics import (
    BOARD_ID,
    DeviceClocks,
    PhysicsEndpoint,
    SensorBoard,
    WorldServoModel,
)
from bioloid.bus.virtual import VirtualAX12, VirtualBus
from bioloid.errors import InputError
from bioloid.servo.interface import ServoCommand, ServoState
from bioloid.simulation.humanoid import HumanoidPlant, Start

HUMANOID_BOARD_TABLE: tuple[tuple[int, int, str, str], ...] = (
    (26, 2, "R", "accelerometer x (forward): int16 counts of 4 g/1024"),
    (28, 2, "R", "accelerometer y (up): int16 counts"),
    (30, 2, "R", "accelerometer z (right): int16 counts"),
    (32, 2, "R", "torso roll rate (about x): sign-magnitude KRG-3 counts of 10 °/s"),
    (38, 2, "R", "torso pitch rate (about z): sign-magnitude KRG-3 counts (the gymnast's 38)"),
)
"""The humanoid's sensor-board registers besides the common ones of
:data:`bioloid.bus.physics.BOARD_TABLE` (model number, id, return delay, status level)."""

__all__ = [
    "ACCEL_X",
    "ACCEL_Y",
    "ACCEL_Z",
    "HUMANOID_BOARD_TABLE",
    "PITCH_RATE",
    "ROLL_RATE",
    "HumanoidBoard",
    "HumanoidWorld",
    "humanoid_bus",
    "humanoid_csv",
]


class _ServoOnBody(WorldServoModel["HumanoidWorld"]):
    """The :class:`~bioloid.servo.interface.ServoModel` of one servo of the world's body."""

    def __init__(self, world: HumanoidWorld, k: int) -> None:
        super().__init__(world)
        self.k = k

    @property
    def state(self) -> ServoState:
        """The shaft's angle, rate and motor torque (as a load fraction)."""
        p = self.world.plant
        k = self.k
        theta = float(p.shaft_angles()[k])
        omega = float(self.world.directions[k] * p.qd[k])
        load = float(p.servos.torque[k]) / p.servos.params.max_torque
        return ServoState(
            position=theta,
            velocity=omega,
            load=max(-1.0, min(1.0, load)),
            voltage=float(p.servos.supply_voltage[k]),
            temperature=p.servos.params.temperature,
            moving=abs(omega) >= units.RADS_PER_SPEED_UNIT,
        )


class HumanoidBoard(SensorBoard):
    """The sensor board on the humanoid's torso: gyro and accelerometer counts."""

    def __init__(self, world: HumanoidWorld, ident: int = BOARD_ID) -> None:
        super().__init__(world, ident, world.plant.robot.gyro.resolution)  # type: ignore[arg-type]
        self.humanoid = world

    def _refresh(self) -> None:
        r = self.humanoid.plant.read_imu()
        roll, pitch = (int(v) for v in r.gyro_counts)
        for addr, c in ((ROLL_RATE, roll), (PITCH_RATE, pitch)):
            self.mem[addr : addr + 2] = units.encode_signed(c).to_bytes(2, "little")
        for addr, c in zip((ACCEL_X, ACCEL_Y, ACCEL_Z), r.accel_counts, strict=True):
            self.mem[addr : addr + 2] = int(c).to_bytes(2, "little", signed=True)


class HumanoidWorld:
    """The humanoid plant behind 18 virtual AX-12 and its sensor board (see the module).

    Parameters
    ----------
    plant
        The humanoid (at its start; default: a new :class:`HumanoidPlant`, standing).
    board_id
        The sensor board's id.
    supply_voltage
        The battery voltage the servos see (V).
    """

    def __init__(
        self,
        plant: HumanoidPlant | None = None,
        *,
        board_id: int = BOARD_ID,
        supply_voltage: float = 10.0,
    ) -> None:
        self.plant = plant if plant is not None else HumanoidPlant()
        if board_id in self.plant.ids:
            raise InputError(f"board id {board_id} must differ from the servo ids 1-18")
        self.h = self.plant.h
        self.clocks = DeviceClocks(self.h)
        self.held = True
        self.samples: list[tuple[float, ...]] = []
        self.directions = self.plant.robot.directions
        """Each servo's direction sign, id order (the robot data's, looked up once)."""
        self._pushed: list[ServoCommand | None] = [None] * len(self.plant.ids)
        self.servos = [
            VirtualAX12(sid, _ServoOnBody(self, k), supply_voltage=supply_voltage)
            for k, sid in enumerate(self.plant.ids)
        ]
        self.board = HumanoidBoard(self, board_id)

    def devices(self) -> list[VirtualAX12 | SensorBoard]:
        """The bus devices: the servos in id order, then the sensor board."""
        return [*self.servos, self.board]

    def release(self) -> None:
        """Let go (the first SYNC WRITE does this); record the state at every SYNC WRITE."""
        self.held = False
        d = self.plant.data
        self.samples.append((self.plant.t, *d.qpos.tolist(), *d.qvel.tolist()))

    def catch_up(self, device: object, dt: float) -> None:
        """``device``'s clock moved by ``dt``: integrate the plant up to the latest clock."""
        n = self.clocks.due(device, dt)
        if n == 0:
            return
        self.clocks.steps += n
        if self.held:
            return
        pushed = self._pushed
        for k, s in enumerate(self.servos):
            cmd = s.command()  # the same object while the registers are unchanged
            if cmd is not pushed[k]:
                self.plant.command(s.id, cmd)
                pushed[k] = cmd
        self.plant.step(n * self.h)


def humanoid_csv(world: HumanoidWorld) -> str:
    """The state at each SYNC WRITE as CSV: t, qpos (7 + 18), qvel (6 + 18), round-trip floats."""
    m = world.plant.model
    head = ["t", *(f"qpos{i}" for i in range(m.nq)), *(f"qvel{i}" for i in range(m.nv))]
    lines = [",".join(head)]
    lines += [",".join(repr(float(v)) for v in s) for s in world.samples]
    return "\n".join(lines) + "\n"


def humanoid_bus(
    clock: str = "lockstep",
    *,
    period: float = 0.01,
    start: str = "standing",
    voltage: float = 10.0,
    record: str | None = None,
    seed: int | None = None,
    mode: str = "dynamixel",
) -> tuple[Callable[[], Any], Callable[[], None], str, HumanoidWorld]:
    """The humanoid behind ``bioloid bus serve --robot humanoid --physics mujoco``.

    ``seed`` seeds the torso sensors' noise (``None``: fresh entropy); ``mode`` is
    ``"dynamixel"`` (the PC on the servos' bus) or ``"cm5"`` (the CM-5 running the pose
    exchange of :mod:`bioloid.bus.cm5pose`: the SYNC WRITE of each pose lets the world go
    and, in lockstep, advances it one ``period``, as the Dynamixel endpoint's).

    Returns the endpoint factory for :class:`~bioloid.bus.BusServer`, a function to call when
    the server stops (writes ``record``: :func:`humanoid_csv`), a one-line description, and
    the world.
    """
    from bioloid.io import atomic_write_text, check_writable

    if clock not in ("realtime", "lockstep"):
        raise InputError(f"--clock {clock!r}: expected realtime or lockstep")
    if not (isinstance(period, (int, float)) and math.isfinite(period) and period > 0):
        raise InputError(f"--period {period!r}: expected a positive number of seconds")
    if start not in ("standing", "prone", "supine"):
        raise InputError(f"--x0 {start!r}: the humanoid starts standing, prone or supine")
    if mode not in ("dynamixel", "cm5"):
        raise InputError(f"--mode {mode!r}: the humanoid is served in dynamixel or cm5 mode")
    if seed is not None and not (isinstance(seed, int) and seed >= 0):
        raise InputError(f"--seed {seed!r}: expected a non-negative integer")
    if record is not None:
        check_writable(Path(record))
    s: Start = start  # type: ignore[assignment]
    world = HumanoidWorld(HumanoidPlant(start=s, seed=seed), supply_voltage=voltage)
    bus = VirtualBus(world.devices(), clock="lockstep" if clock == "lockstep" else "wall")

    def after_sync_write() -> None:
        world.release()
        if bus.clock == "lockstep":
            bus.advance(period)

    def make() -> Any:
        if mode == "cm5":
            ids = world.plant.ids
            return CM5PoseEndpoint(bus, ids, world.board.id, after_sync_write)
        return PhysicsEndpoint(bus, world, period)

    def on_stop() -> None:
        if record is not None:
            atomic_write_text(Path(record), humanoid_csv(world))

    what = (
        f"the humanoid {start} on mujoco physics ({clock} clock"
        + (f", {1e3 * period:g} ms a SYNC WRITE" if clock == "lockstep" else "")
        + f"): AX-12 ids 1-18, sensor board id {world.board.id}"
        + (", behind the CM-5's pose exchange" if mode == "cm5" else "")
    )
    return make, on_stop, what, world
