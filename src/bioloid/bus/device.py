"""A virtual AX-12: the whole control table, obeying Protocol 1.0 as the ROBOTIS manuals
describe; its motion comes from a :class:`~bioloid.servo.interface.ServoModel`.

Layering note: this module imports :mod:`bioloid.servo.interface` (the dependency-free
dataclasses every servo model speaks), never a servo model itself: models are injected.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Literal

from bioloid import units
from bioloid.errors import InputError
from bioloid.protocol.errors import ErrorBit
from bioloid.protocol.packet import BROADCAST_ID, Instruction, InstructionPacket, StatusPacket
from bioloid.protocol.parser import Frame
from bioloid.protocol.table import (
    EEPROM_SIZE,
    LOCK_WRITABLE,
    TABLE_SIZE,
    default_image,
    register,
    register_at,
)
from bioloid.servo.interface import ServoCommand, ServoModel, ServoState

BadPacketPolicy = Literal["reply", "drop"]

_REG = {
    name: register(name)
    for name in (
        "id",
        "return_delay_time",
        "cw_angle_limit",
        "ccw_angle_limit",
        "temperature_limit",
        "min_voltage_limit",
        "max_voltage_limit",
        "max_torque",
        "status_return_level",
        "alarm_led",
        "shutdown",
        "torque_enable",
        "led",
        "cw_compliance_margin",
        "ccw_compliance_margin",
        "cw_compliance_slope",
        "ccw_compliance_slope",
        "goal_position",
        "moving_speed",
        "torque_limit",
        "present_position",
        "present_speed",
        "present_load",
        "present_voltage",
        "present_temperature",
        "registered",
        "moving",
        "lock",
        "punch",
    )
}

SETTLE_CHECK = 20
"""Substeps between two asks of a model whether it has settled (spans of 20 or more)."""
OVERLOAD_TIME = 1.0
"""Seconds of saturated torque at standstill before the overload bit is set (our choice)."""


class RegisterDevice:
    """A Protocol 1.0 device's register image ``mem``, with the id (address 3) and the
    Return Delay Time (address 5) that every Dynamixel device keeps at the same places."""

    mem: bytearray

    @property
    def id(self) -> int:
        """The current ID register."""
        return self.mem[3]

    @property
    def return_delay(self) -> float:
        """Return Delay Time in seconds (2 µs a unit)."""
        return units.return_delay_s(self.mem[5])


class VirtualAX12(RegisterDevice):
    """A virtual AX-12: the full control table with the manual's semantics.

    Parameters
    ----------
    ident
        The servo id at power-on when no EEPROM image is given.
    model
        The servo model behind the registers (any :class:`ServoModel`).
    eeprom
        A saved EEPROM image (24 bytes, addresses 0-23), e.g. from ``--state FILE``.
    position
        The shaft's angle at power-on (rad about the centre).
    supply_voltage
        The battery voltage (V) the servo sees.
    bad_packets
        ``"reply"``: answer a packet with a bad checksum, or an unknown instruction, with the
        error bit (as the manuals say); ``"drop"``: ignore bad-checksum packets silently (as
        ROBOTIS's Dynamixel2Arduino slave does).
    on_eeprom_change
        Called with the servo after each write that changed its EEPROM.
    max_step
        The longest model step (s) :meth:`advance` takes.

    Notes
    -----
    A model may have a ``settled(command) -> bool`` method: True when stepping it under
    ``command`` changes nothing, for any step. Over a span of :data:`SETTLE_CHECK` steps or
    more, :meth:`advance` asks it every :data:`SETTLE_CHECK` steps and skips the rest of the
    span once it says so, which is exact (a servo at rest at its goal, torque off, wheel at
    speed 0), so idle time costs nothing.
    """

    def __init__(
        self,
        ident: int,
        model: ServoModel,
        *,
        eeprom: bytes | None = None,
        position: float = 0.0,
        supply_voltage: float = 10.0,
        bad_packets: BadPacketPolicy = "reply",
        on_eeprom_change: Callable[[VirtualAX12], None] | None = None,
        max_step: float = 0.005,
    ) -> None:
        if not 0 <= ident <= 253:
            raise InputError(f"servo id must be in 0..253, got {ident!r}")
        if bad_packets not in ("reply", "drop"):
            raise InputError(f"bad_packets must be 'reply' or 'drop', got {bad_packets!r}")
        self.model = model
        self.supply_voltage = supply_voltage
        self.bad_packets: BadPacketPolicy = bad_packets
        self.on_eeprom_change = on_eeprom_change
        self.max_step = max_step
        self.mem = default_image()
        self.mem[3] = ident
        if eeprom is not None:
            if len(eeprom) != EEPROM_SIZE:
                raise InputError(f"an EEPROM image has {EEPROM_SIZE} bytes, got {len(eeprom)}")
            self.mem[:EEPROM_SIZE] = eeprom
        self._registered: tuple[int, bytes] | None = None
        self._command: ServoCommand | None = None
        self._command_key: tuple[bytes, float] = (b"", 0.0)
        self._stalled = 0.0
        self._refreshed: tuple[ServoState, bytes, float, bool] | None = None
        self._conditions = 0
        self.alarm_led = False
        """True while a condition in the Alarm LED mask holds (the LED blinks)."""
        self.model.reset(position)
        self.power_on()

    # ----------------------------------------------------------------- registers
    def get(self, name: str | int) -> int:
        """The raw value of a register (by name or address)."""
        r = _REG.get(name) if isinstance(name, str) else None
        if r is None:
            r = register(name)
        return int.from_bytes(self.mem[r.address : r.address + r.size], "little")

    def _set(self, name: str, value: int) -> None:
        r = _REG[name]
        self.mem[r.address : r.address + r.size] = int(value).to_bytes(r.size, "little")

    @property
    def wheel_mode(self) -> bool:
        """CW and CCW angle limits both 0."""
        return self.get("cw_angle_limit") == 0 and self.get("ccw_angle_limit") == 0

    def eeprom(self) -> bytes:
        """The EEPROM image (addresses 0-23)."""
        return bytes(self.mem[:EEPROM_SIZE])

    def power_on(self) -> None:
        """RAM to power-on values: torque off, Torque Limit = Max Torque, goal = present."""
        img = default_image()
        self.mem[EEPROM_SIZE:] = img[EEPROM_SIZE:]
        self._set("torque_limit", self.get("max_torque"))
        self._registered = None
        self._refresh(self.model.state)
        self._set("goal_position", self.get("present_position"))

    def command(self) -> ServoCommand:
        """The registers as the SI command the model obeys (cached while they are unchanged)."""
        key = (bytes(self.mem), self.supply_voltage)
        if self._command is None or key != self._command_key:
            self._command = self._make_command()
            self._command_key = key
        return self._command

    def _make_command(self) -> ServoCommand:
        g = self.get
        ms = g("moving_speed")
        if self.wheel_mode:
            speed = units.decode_signed(ms) / units.MAGNITUDE_MASK
        else:
            speed = (ms & units.MAGNITUDE_MASK) * units.RADS_PER_SPEED_UNIT
        return ServoCommand(
            torque_enabled=bool(g("torque_enable")),
            wheel_mode=self.wheel_mode,
            goal_position=units.ticks_to_rad(g("goal_position")),
            moving_speed=speed,
            torque_limit=g("torque_limit") / units.MAGNITUDE_MASK,
            cw_margin=g("cw_compliance_margin") * units.RAD_PER_TICK,
            ccw_margin=g("ccw_compliance_margin") * units.RAD_PER_TICK,
            cw_slope=g("cw_compliance_slope") * units.RAD_PER_TICK,
            ccw_slope=g("ccw_compliance_slope") * units.RAD_PER_TICK,
            punch=g("punch") / units.MAGNITUDE_MASK,
            cw_limit=units.ticks_to_rad(g("cw_angle_limit")),
            ccw_limit=units.ticks_to_rad(g("ccw_angle_limit")),
            supply_voltage=self.supply_voltage,
        )

    def _refresh(self, s: ServoState) -> None:
        mem = self.mem
        # the registers are a function of (state, table, supply, overload): skip a refresh
        # that would write what is already there (a servo at rest, read again and again)
        key = (s, bytes(mem), self.supply_voltage, self._stalled >= OVERLOAD_TIME)
        if key == self._refreshed:
            return
        ticks = round(s.position / units.RAD_PER_TICK) + units.POSITION_CENTER_TICK
        ticks = 0 if ticks < 0 else min(units.POSITION_MAX_TICK, ticks)
        speed = units.rads_to_speed(s.velocity)
        load = units.fraction_to_load(max(-1.0, min(1.0, s.load)))
        mem[36] = ticks & 0xFF
        mem[37] = ticks >> 8
        mem[38] = speed & 0xFF
        mem[39] = speed >> 8
        mem[40] = load & 0xFF
        mem[41] = load >> 8
        mem[42] = max(0, min(255, round(s.voltage / units.VOLT_PER_UNIT)))
        mem[43] = max(0, min(255, round(s.temperature)))
        mem[46] = int(s.moving)
        volts = self.supply_voltage / units.VOLT_PER_UNIT
        cond = 0
        if not mem[12] <= volts <= mem[13]:  # min / max voltage limit
            cond |= ErrorBit.INPUT_VOLTAGE
        if s.temperature > mem[11]:  # temperature limit
            cond |= ErrorBit.OVERHEATING
        if self._stalled >= OVERLOAD_TIME:
            cond |= ErrorBit.OVERLOAD
        self._conditions = cond
        self.alarm_led = bool(cond & mem[17])
        if cond & mem[18]:  # shutdown mask
            # e-manual: the alarm shutdown sets Torque Limit to 0 (2006 manual: torque off)
            mem[34] = mem[35] = 0
        self._refreshed = (s, bytes(mem), self.supply_voltage, self._stalled >= OVERLOAD_TIME)

    def advance(self, dt: float) -> None:
        """Step the model ``dt`` seconds (in steps of at most ``max_step``)."""
        if not math.isfinite(dt) or dt < 0:
            raise InputError(f"time step must be a non-negative number, got {dt!r}")
        if dt == 0:
            self._refresh(self.model.state)
            return
        n = max(1, math.ceil(dt / self.max_step - 1e-9))
        h = dt / n
        cmd = self.command()
        model = self.model
        s = model.state
        tl = cmd.torque_limit if cmd.torque_enabled else 0.0
        # a model that can tell it is settled (stepping changes nothing under this command)
        # skips the rest of a long span in closed form: nothing moves
        settled = getattr(model, "settled", None) if n >= SETTLE_CHECK else None
        for k in range(n):
            if settled is not None and k % SETTLE_CHECK == 0 and settled(cmd):
                if tl > 0 and abs(s.load) >= 0.999 * tl and not s.moving:
                    self._stalled += (n - k) * h
                else:
                    self._stalled = 0.0
                break
            s = model.step(h, cmd)
            if tl > 0 and abs(s.load) >= 0.999 * tl and not s.moving:
                self._stalled += h
            else:
                self._stalled = 0.0
        self._refresh(s)

    # ----------------------------------------------------------------- protocol
    def _answers(self, packet_id: int, instruction: int) -> bool:
        if instruction == Instruction.PING:
            return True
        if packet_id == BROADCAST_ID:
            return False
        level = self.mem[16]
        if instruction == Instruction.READ:
            return level >= 1
        return level >= 2

    def _status(self, error: int, params: bytes = b"", ident: int | None = None) -> StatusPacket:
        return StatusPacket(self.id if ident is None else ident, error | self._conditions, params)

    def read_reply(self, params: bytes) -> bytes | None:
        """The encoded answer to a READ (not broadcast) with ``params``: what
        :meth:`handle` answers, without building packet objects (the bus's fast path)."""
        mem = self.mem
        if mem[16] < 1:  # status return level 0: only PING answers
            return None
        error: int = 0
        body = b""
        if len(params) != 2:
            error = ErrorBit.INSTRUCTION
        elif params[0] + params[1] > TABLE_SIZE or params[1] == 0:
            error = ErrorBit.RANGE
        else:
            body = bytes(mem[params[0] : params[0] + params[1]])
        head = bytes((0xFF, 0xFF, mem[3], len(body) + 2, error | self._conditions))
        total = head[2] + head[3] + head[4] + sum(body)
        return head + body + bytes((~total & 0xFF,))

    def handle_corrupt(self, frame: Frame) -> StatusPacket | None:
        """A frame with a bad checksum addressed to this servo: the checksum error bit."""
        if self.bad_packets == "drop" or not self._answers(frame.id, frame.code):
            return None
        return self._status(ErrorBit.CHECKSUM)

    def _check_write(self, address: int, data: bytes) -> tuple[int, bytearray]:
        """Validate a write; return (error bits, the new image)."""
        if not data:
            return ErrorBit.INSTRUCTION, self.mem
        end = address + len(data)
        if end > TABLE_SIZE:
            return ErrorBit.RANGE, self.mem
        locked = self.mem[47] == 1
        touched = set()
        for a in range(address, end):
            r = register_at(a)
            if r is None or not r.writable or (locked and a not in LOCK_WRITABLE):
                return ErrorBit.RANGE, self.mem
            touched.add(r)
        new = bytearray(self.mem)
        new[address:end] = data
        for r in touched:
            value = int.from_bytes(new[r.address : r.address + r.size], "little")
            if not r.min <= value <= r.max:
                return ErrorBit.RANGE, self.mem
        cw = int.from_bytes(new[6:8], "little")
        ccw = int.from_bytes(new[8:10], "little")
        wheel = cw == 0 and ccw == 0
        ms = _REG["moving_speed"]
        if not wheel and ms in touched and int.from_bytes(new[32:34], "little") > 1023:
            return ErrorBit.RANGE, self.mem
        if _REG["goal_position"] in touched and not wheel:
            goal = int.from_bytes(new[30:32], "little")
            if not cw <= goal <= ccw:
                return ErrorBit.ANGLE_LIMIT, self.mem
        return 0, new

    def _apply(self, new: bytearray) -> None:
        eeprom_changed = new[:EEPROM_SIZE] != self.mem[:EEPROM_SIZE]
        self.mem[:] = new
        if eeprom_changed and self.on_eeprom_change is not None:
            self.on_eeprom_change(self)

    def handle(self, packet: InstructionPacket) -> StatusPacket | None:
        """Obey one instruction (addressed to this servo or broadcast); return the answer."""
        ident = self.id
        ins, p = packet.instruction, packet.params
        reply = self._answers(packet.id, ins)
        error = 0
        params = b""
        if ins == Instruction.PING:
            if p:
                error = ErrorBit.INSTRUCTION
        elif ins == Instruction.READ:
            if len(p) != 2:
                error = ErrorBit.INSTRUCTION
            elif p[0] + p[1] > TABLE_SIZE or p[1] == 0:
                error = ErrorBit.RANGE
            else:
                params = bytes(self.mem[p[0] : p[0] + p[1]])
        elif ins in (Instruction.WRITE, Instruction.REG_WRITE):
            if len(p) < 2:
                error = ErrorBit.INSTRUCTION
            else:
                error, new = self._check_write(p[0], p[1:])
                if not error:
                    if ins == Instruction.WRITE:
                        self._apply(new)
                    else:
                        self._registered = (p[0], bytes(p[1:]))
                        self.mem[44] = 1
        elif ins == Instruction.ACTION:
            if self._registered is None or p:
                error = ErrorBit.INSTRUCTION
            else:
                address, data = self._registered
                self._registered = None
                self.mem[44] = 0
                error, new = self._check_write(address, data)
                if not error:
                    self._apply(new)
        elif ins == Instruction.RESET:
            if p:
                error = ErrorBit.INSTRUCTION
            else:
                new = default_image()
                new[EEPROM_SIZE:] = self.mem[EEPROM_SIZE:]
                self._apply(new)
                self.power_on()
        elif ins == Instruction.SYNC_WRITE:
            error = self._sync_write(p, ident)
        else:
            error = ErrorBit.INSTRUCTION
        if not reply:
            return None
        return self._status(error, params, ident)

    def _sync_write(self, p: bytes, ident: int) -> int:
        if len(p) < 2 or p[1] == 0 or (len(p) - 2) % (p[1] + 1):
            return ErrorBit.INSTRUCTION
        address, length = p[0], p[1]
        for k in range(2, len(p), length + 1):
            if p[k] == ident:
                error, new = self._check_write(address, p[k + 1 : k + 1 + length])
                if not error:
                    self._apply(new)
                return error
        return 0
