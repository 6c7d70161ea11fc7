"""A physics-backed virtual gymnast behind the bus: servos whose registers are simulated joints.

:class:`GymnastWorld` couples a simulated plant (anything with the small :class:`JointPlant`
interface: the MuJoCo or planar gymnast of :mod:`bioloid.simulation.plants`) to Protocol 1.0
devices:

* one :class:`~bioloid.bus.virtual.VirtualAX12` per servo, with the full control table, whose
  motion is a :class:`JointServoModel`: Present Position is the joint angle (servo centre,
  tick 512, is the straight joint q = 0), Present Speed the joint rate, Present Load the
  servo's torque; in wheel mode Moving Speed becomes a torque through ``servo_torque`` (the
  AX-12's eq. 3.3 with its dead zone and 1 N·m saturation, injected by the caller), scaled
  down by Torque Limit; torque off or joint mode gives no torque (joint mode is not
  modelled: the handstand drives the servos in wheel mode only);
* a :class:`SensorBoard` (default id 100): the Kondo KRG3 gyroscope on the sensor board,
  answering PING/READ/WRITE like a servo (its control table is :data:`BOARD_TABLE`).

Time: every device keeps the time it was brought up to; the world integrates the plant (in
whole steps of its ``h``) up to the latest of them, holding the torques the registers asked
for. The world starts *held* at its initial posture (a person holding the gymnast) and is let
go by the first SYNC WRITE (:meth:`GymnastWorld.release`). With a lockstep bus the
:class:`PhysicsEndpoint` advances the bus by exactly one ``period`` after each valid SYNC WRITE
instruction has taken effect: cycle k of a controller (read, compute, SYNC WRITE) then sees
the state at k·period, exactly as a sampled-data simulation does.

Layering: this module imports only the bus and the servo *interface*; the plant and the
servo torque law are injected (``bioloid bus serve --physics`` builds them).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Generic, Protocol, TypeVar

import numpy as np
from numpy.typing import ArrayLike

from bioloid import units
from bioloid.bus.device import RegisterDevice
from bioloid.bus.virtual import DynamixelEndpoint, Reply, VirtualAX12, VirtualBus
from bioloid.errors import InputError
from bioloid.protocol.errors import ErrorBit
from bioloid.protocol.packet import BROADCAST_ID, Instruction, InstructionPacket, StatusPacket
from bioloid.protocol.table import default_image
from bioloid.servo.interface import ServoCommand, ServoState
from bioloid.units import FloatArray

BOARD_ID = 100
"""The sensor board's default id (our choice: clear of the humanoid's servo ids 1-18)."""
BOARD_MODEL_NUMBER = 0x4B33
"""Model number the sensor board reports (our choice: ``"3K"``, KRG3)."""
BOARD_TABLE_SIZE = 40
"""Bytes in the sensor board's control table (addresses 0-39)."""
KRG3_STEPS = 556
"""The KRG3's output resolution (§2.1): ±278 counts about rest."""
PRESENT_ANGLE = 36
"""Sensor board: the hands' angle q1 (int16 little-endian, servo ticks of 0.293°, 0 = +x)."""
PRESENT_RATE = 38
"""Sensor board: the torso's absolute rate (sign-magnitude, bit 10 = negative, in counts of
the gyro resolution, 10 °/s)."""
BOARD_TABLE: tuple[tuple[int, int, str, str], ...] = (
    (0, 2, "R", "model number (0x4B33)"),
    (2, 1, "R", "firmware version (1)"),
    (3, 1, "RW", "id (default 100)"),
    (4, 1, "R", "baud rate register (1: 1 Mbps)"),
    (5, 1, "RW", "return delay time (2 µs a unit, as the AX-12)"),
    (16, 1, "RW", "status return level (0, 1, 2 as the AX-12)"),
    (36, 2, "R", "present hands angle q1: int16 ticks of 0.293° (virtual channel, see docs)"),
    (38, 2, "R", "present torso rate: sign-magnitude counts of 10 °/s (KRG3, ±278 counts)"),
)
"""The sensor board's registers: (address, size, access, meaning). Other addresses read 0."""


class JointPlant(Protocol):
    """What the world needs of a simulated chain (the plants of ``bioloid.simulation``)."""

    h: float

    @property
    def q(self) -> FloatArray:
        """Joint angles (rad), q1 absolute, the others relative."""
        ...

    @property
    def qd(self) -> FloatArray:
        """Joint rates (rad/s)."""
        ...

    def reset(self, q: ArrayLike, qd: ArrayLike | None = None) -> None:
        """Put the chain at ``q``, ``qd``."""
        ...

    def step(self, u: ArrayLike, dt: float) -> None:
        """Hold actuated-joint torques ``u`` (N·m) for ``dt`` seconds."""
        ...

    def torso_rate(self) -> float:
        """Absolute rate of the gyroscope's body (rad/s)."""
        ...


@dataclass(frozen=True)
class WorldSample:
    """The true state when a SYNC WRITE arrived, and the torques it set (for records)."""

    t: float
    q: tuple[float, ...]
    qd: tuple[float, ...]
    tau: tuple[float, ...]


class DeviceClocks:
    """The clocks of a world's devices: each device's own time, and how many whole plant
    steps ``h`` the latest of them has reached.

    Parameters
    ----------
    h
        The plant's step (s).
    """

    def __init__(self, h: float) -> None:
        self.h = float(h)
        self.steps = 0
        self._clock: dict[int, float] = {}

    def due(self, device: object, dt: float) -> int:
        """Move ``device``'s clock on by ``dt``: the whole steps now due (0 or more) beyond
        :attr:`steps`, which the world adds to :attr:`steps` once it has taken them."""
        key = id(device)
        self._clock[key] = self._clock.get(key, 0.0) + dt
        target = math.floor(max(self._clock.values()) / self.h + 1e-6)
        return max(0, target - self.steps)


class ClockedWorld(Protocol):
    """A world that its devices' clocks drive (:meth:`catch_up`)."""

    def catch_up(self, device: object, dt: float) -> None:
        """``device``'s clock moved by ``dt``: integrate up to the latest clock."""


_W = TypeVar("_W", bound=ClockedWorld)


class WorldServoModel(ABC, Generic[_W]):
    """The :class:`~bioloid.servo.interface.ServoModel` of a servo on a world's body.

    The world integrates the body; stepping the servo only tells the world how far this
    servo's clock has gone. A subclass says what the servo senses (:attr:`state`).
    """

    def __init__(self, world: _W) -> None:
        self.world = world

    def reset(self, position: float = 0.0) -> None:
        """The world holds the posture: nothing to reset here."""

    def step(self, dt: float, command: ServoCommand, external_torque: float = 0.0) -> ServoState:
        """Bring the world up to this servo's clock; return the servo's state."""
        self.world.catch_up(self, dt)
        return self.state

    @property
    @abstractmethod
    def state(self) -> ServoState:
        """What the servo senses of the body now."""


class JointServoModel(WorldServoModel["GymnastWorld"]):
    """The servo model of a servo that moves a gymnast world's joint.

    Its state is the joint's (times ``direction``).
    """

    def __init__(self, world: GymnastWorld, joint: int, direction: int = 1) -> None:
        super().__init__(world)
        self.joint = joint
        self.direction = direction
        self.servo: VirtualAX12 | None = None
        self.load = 0.0

    @property
    def state(self) -> ServoState:
        """The joint's angle and rate as this servo senses them."""
        q, qd = self.world.joint_state(self.joint)
        return ServoState(
            position=self.direction * q,
            velocity=self.direction * qd,
            load=max(-1.0, min(1.0, self.load)),
            voltage=self.servo.supply_voltage if self.servo is not None else 10.0,
            temperature=30.0,
            moving=abs(qd) >= units.RADS_PER_SPEED_UNIT,
        )


class SensorBoard(RegisterDevice):
    """The sensor board with the Kondo KRG3 gyroscope, as a Protocol 1.0 device.

    It answers PING, READ and WRITE (id, return delay, status return level) like a servo;
    other instructions get the instruction error bit. Its registers are :data:`BOARD_TABLE`.

    Parameters
    ----------
    world
        The world whose torso rate (and hands' angle) it reports.
    ident
        Its id (default :data:`BOARD_ID`).
    rate_step
        Rad/s per gyro count (the robot data's ``gyro_resolution``, 10 °/s).
    """

    def __init__(self, world: GymnastWorld, ident: int = BOARD_ID, rate_step: float = 0.0) -> None:
        if not 0 <= ident <= 253:
            raise InputError(f"sensor board id must be in 0..253, got {ident!r}")
        if not (math.isfinite(rate_step) and rate_step > 0):
            raise InputError(f"gyro resolution must be a positive rad/s, got {rate_step!r}")
        self.world = world
        self.rate_step = float(rate_step)
        self.mem = bytearray(BOARD_TABLE_SIZE)
        self.mem[0:2] = BOARD_MODEL_NUMBER.to_bytes(2, "little")
        self.mem[2] = 1
        self.mem[3] = ident
        self.mem[4] = 1
        self.mem[5] = default_image()[5]
        self.mem[16] = 2

    def rate_counts(self) -> int:
        """The gyro's output now: the torso rate in counts, saturated at ±278."""
        c = round(self.world.torso_rate() / self.rate_step)
        return max(-KRG3_STEPS // 2, min(KRG3_STEPS // 2, int(c)))

    def angle_ticks(self) -> int:
        """The hands' angle q1 now, in servo ticks (int16)."""
        t = round(self.world.joint_state(0)[0] / units.RAD_PER_TICK)
        return max(-32768, min(32767, int(t)))

    def advance(self, dt: float) -> None:
        """Bring the world up to this device's clock."""
        self.world.catch_up(self, dt)

    def _refresh(self) -> None:
        self.mem[PRESENT_ANGLE : PRESENT_ANGLE + 2] = self.angle_ticks().to_bytes(
            2, "little", signed=True
        )
        self.mem[PRESENT_RATE : PRESENT_RATE + 2] = units.encode_signed(
            self.rate_counts()
        ).to_bytes(2, "little")

    def _write(self, p: bytes) -> int:
        """WRITE ``p[1:]`` at ``p[0]``: only id (≤ 253), return delay and status return level
        (≤ 2) are writable; anything else is a range error and changes nothing."""
        if len(p) < 2:
            return ErrorBit.INSTRUCTION
        start, data = p[0], p[1:]
        limits = {3: 253, 5: 255, 16: 2}
        for offset, value in enumerate(data):
            top = limits.get(start + offset)
            if top is None or value > top:
                return ErrorBit.RANGE
        self.mem[start : start + len(data)] = data
        return 0

    def handle(self, packet: InstructionPacket) -> StatusPacket | None:
        """Obey PING, READ or WRITE; answer as a servo would."""
        ins, p = packet.instruction, packet.params
        level = self.mem[16]
        if ins == Instruction.PING:
            answer = True
        elif packet.id == BROADCAST_ID:
            answer = False
        else:
            answer = level >= (1 if ins == Instruction.READ else 2)
        ident, error, params = self.id, 0, b""
        if ins == Instruction.PING:
            error = ErrorBit.INSTRUCTION if p else 0
        elif ins == Instruction.READ:
            if len(p) != 2:
                error = ErrorBit.INSTRUCTION
            elif p[1] == 0 or p[0] + p[1] > BOARD_TABLE_SIZE:
                error = ErrorBit.RANGE
            else:
                self._refresh()
                params = bytes(self.mem[p[0] : p[0] + p[1]])
        elif ins == Instruction.WRITE:
            error = self._write(p)
        elif ins == Instruction.SYNC_WRITE:
            return None
        else:
            error = ErrorBit.INSTRUCTION
        if not answer:
            return None
        return StatusPacket(ident, error, params)


class GymnastWorld:
    """A simulated chain whose actuated joints are driven by virtual AX-12s in wheel mode.

    Parameters
    ----------
    plant
        The simulated chain (reset here to ``q0``, ``qd0``).
    joint_servos
        Servo ids of each actuated joint, in joint order (the gymnast: ``[(1, 2), (11, 12)]``);
        the actuated joints are joints 1..l of the chain (joint 0, the hands, is passive).
    servo_torque
        Torque (N·m) one servo delivers for a signed wheel-mode command in speed units
        (e.g. ``JointActuator(servos=1, deadzone=d).output``: eq. 3.3, dead zone, 1 N·m).
    q0, qd0
        Initial posture and rates.
    rate_step
        Gyro resolution (rad/s a count).
    max_torque
        One servo's torque at Torque Limit 1023 (N·m), for Present Load and Torque Limit.
    board_id
        Id of the sensor board.
    directions
        ``{servo id: ±1}``: a servo mounted mirrored reads −q and turns the joint by −u.
    supply_voltage
        The battery voltage the servos see (V).
    """

    def __init__(
        self,
        plant: JointPlant,
        joint_servos: Sequence[Sequence[int]],
        servo_torque: Callable[[float], float],
        *,
        q0: ArrayLike,
        qd0: ArrayLike | None = None,
        rate_step: float,
        max_torque: float = 1.0,
        board_id: int = BOARD_ID,
        directions: Mapping[int, int] | None = None,
        supply_voltage: float = 10.0,
    ) -> None:
        dirs = dict(directions or {})
        ids = [i for js in joint_servos for i in js]
        if len(set(ids)) != len(ids) or board_id in ids:
            raise InputError(f"servo ids {ids} and board id {board_id} must all differ")
        if any(d not in (-1, 1) for d in dirs.values()):
            raise InputError(f"servo directions must be +1 or -1, got {dirs!r}")
        self.plant = plant
        self.h = float(plant.h)
        self.servo_torque = servo_torque
        self.max_torque = float(max_torque)
        self.plant.reset(q0, qd0)
        self._q = np.asarray(plant.q, dtype=float)
        self._qd = np.asarray(plant.qd, dtype=float)
        self._rate = float(plant.torso_rate())
        self.clocks = DeviceClocks(self.h)
        self._base = 0
        self.held = True
        self.diverged = False
        self.samples: list[WorldSample] = []
        self.joints: list[list[VirtualAX12]] = []
        for j, js in enumerate(joint_servos):
            row = []
            for ident in js:
                model = JointServoModel(self, j + 1, dirs.get(ident, 1))
                servo = VirtualAX12(ident, model, supply_voltage=supply_voltage)
                model.servo = servo
                row.append(servo)
            self.joints.append(row)
        self.board = SensorBoard(self, board_id, rate_step)

    @property
    def n(self) -> int:
        """Number of joints of the chain."""
        return int(self._q.size)

    @property
    def servos(self) -> list[VirtualAX12]:
        """Every servo, joint by joint."""
        return [s for row in self.joints for s in row]

    @property
    def t(self) -> float:
        """Simulated time since release (s)."""
        return (self.clocks.steps - self._base) * self.h

    def joint_state(self, j: int) -> tuple[float, float]:
        """Angle (rad) and rate (rad/s) of joint ``j`` now."""
        return float(self._q[j]), float(self._qd[j])

    def torso_rate(self) -> float:
        """The gyro body's absolute rate now (rad/s)."""
        return self._rate

    def torques(self) -> FloatArray:
        """The joint torques the servos' registers ask for now (N·m)."""
        tau = np.zeros(len(self.joints))
        for j, row in enumerate(self.joints):
            per = []
            for s in row:
                model = s.model
                assert isinstance(model, JointServoModel)
                cmd = s.command()
                if not (cmd.torque_enabled and cmd.wheel_mode):
                    model.load = 0.0
                    per.append(0.0)
                    continue
                ticks = round(cmd.moving_speed * units.MAGNITUDE_MASK)
                out = float(self.servo_torque(float(model.direction * ticks)))
                cap = self.max_torque * cmd.torque_limit
                out = max(-cap, min(cap, out))
                model.load = model.direction * out / self.max_torque
                per.append(out)
            tau[j] = float(np.sum(per))
        return tau

    def release(self) -> None:
        """Let the gymnast go (the first SYNC WRITE does this); record every SYNC WRITE."""
        self.held = False
        self.samples.append(
            WorldSample(
                self.t,
                tuple(self._q.tolist()),
                tuple(self._qd.tolist()),
                tuple(self.torques().tolist()),
            )
        )

    def catch_up(self, device: object, dt: float) -> None:
        """``device``'s clock moved by ``dt``: integrate the plant to the latest clock."""
        n = self.clocks.due(device, dt)
        if n == 0:
            return
        if self.held or self.diverged:
            self.clocks.steps += n
            self._base += n if self.held else 0
            return
        self.plant.step(self.torques(), n * self.h)
        self.clocks.steps += n
        q, qd = np.asarray(self.plant.q, dtype=float), np.asarray(self.plant.qd, dtype=float)
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))):
            self.diverged = True  # keep the last finite state on the registers
            return
        self._q, self._qd, self._rate = q, qd, float(self.plant.torso_rate())

    def devices(self) -> list[VirtualAX12 | SensorBoard]:
        """The bus devices: the servos, then the sensor board."""
        return [*self.servos, self.board]


class World(Protocol):
    """What :class:`PhysicsEndpoint` needs of the world behind the bus (the gymnast's
    :class:`GymnastWorld`, or the humanoid's of :mod:`bioloid.run.humanoid`)."""

    def release(self) -> None:
        """Let the world go (it is held until the first SYNC WRITE)."""


class PhysicsEndpoint(DynamixelEndpoint):
    """A Dynamixel endpoint that lets the world go on the first SYNC WRITE and, in lockstep,
    advances the bus by ``period`` after every valid SYNC WRITE instruction."""

    def __init__(self, bus: VirtualBus, world: World, period: float) -> None:
        if not (math.isfinite(period) and period > 0):
            raise InputError(
                f"lockstep period must be a positive number of seconds, got {period!r}"
            )
        super().__init__(bus)
        self.world = world
        self.period = float(period)

    def feed(self, data: bytes) -> list[Reply]:
        """Bytes from the controller; answers out; SYNC WRITE releases / steps the world."""
        out: list[Reply] = []
        for frame in self.parser.feed(data):
            out += self.bus.handle_frame(frame)
            if frame.valid and frame.code == Instruction.SYNC_WRITE and frame.id == BROADCAST_ID:
                self.world.release()
                if self.bus.clock == "lockstep":
                    self.bus.advance(self.period)
        return out


def world_csv(world: GymnastWorld) -> str:
    """The world's SYNC WRITE samples as CSV text: t, q*, qd*, tau* (round-trip floats)."""
    n = world.n
    m = len(world.joints)
    head = ["t", *(f"q{i + 1}" for i in range(n)), *(f"qd{i + 1}" for i in range(n))]
    head += [f"tau{j + 2}" for j in range(m)]
    lines = [",".join(head)]
    for s in world.samples:
        lines.append(",".join(repr(float(v)) for v in (s.t, *s.q, *s.qd, *s.tau)))
    return "\n".join(lines) + "\n"


__all__ = [
    "BOARD_ID",
    "BOARD_MODEL_NUMBER",
    "BOARD_TABLE",
    "ClockedWorld",
    "DeviceClocks",
    "GymnastWorld",
    "JointPlant",
    "JointServoModel",
    "PhysicsEndpoint",
    "SensorBoard",
    "WorldSample",
    "WorldServoModel",
    "world_csv",
]
