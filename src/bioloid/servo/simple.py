"""A simple first-order servo model behind the :class:`~bioloid.servo.interface.ServoModel`
interface: enough for the virtual bus to move; the identified model is ``bioloid.servo.ax12``.

Joint mode: the shaft approaches the goal exponentially with time constant ``tau``, at most
at the speed limit (Moving Speed, or the no-load speed when it is 0), and stops inside the
compliance margin. Wheel mode: the shaft turns at ``output × no-load speed``. Torque off: the
shaft stays where it is (no external torque model). Load is the fraction of the maximum torque
the position loop asks for (error / compliance slope) plus the external torque, clipped to
the torque limit.
"""

from __future__ import annotations

import math

from bioloid.errors import InputError
from bioloid.servo.interface import ServoCommand, ServoState

NO_LOAD_SPEED = 114 * 2.0 * math.pi / 60.0
"""AX-12A no-load speed, 114 rpm at 12 V (≈ 11.94 rad/s)."""
STALL_TORQUE = 1.5
"""AX-12A stall torque at 12 V (N·m)."""


class SimpleServo:
    """First-order AX-12 stand-in.

    Parameters
    ----------
    tau
        Time constant of the position response (s).
    no_load_speed
        Speed at full output (rad/s).
    stall_torque
        Torque at full output (N·m), to express the external torque as load.
    temperature
        The constant temperature it reports (°C).
    """

    def __init__(
        self,
        tau: float = 0.05,
        no_load_speed: float = NO_LOAD_SPEED,
        stall_torque: float = STALL_TORQUE,
        temperature: float = 30.0,
    ) -> None:
        for name, value in (
            ("tau", tau),
            ("no_load_speed", no_load_speed),
            ("stall_torque", stall_torque),
        ):
            if not math.isfinite(value) or value <= 0:
                raise InputError(f"{name} must be a positive number, got {value!r}")
        self.tau = tau
        self.no_load_speed = no_load_speed
        self.stall_torque = stall_torque
        self.temperature = temperature
        self._state = ServoState(0.0, 0.0, 0.0, 10.0, temperature)

    def reset(self, position: float = 0.0) -> None:
        """Put the shaft at ``position`` (rad), at rest."""
        self._state = ServoState(position, 0.0, 0.0, self._state.voltage, self.temperature)

    @property
    def state(self) -> ServoState:
        """The current sensed state."""
        return self._state

    def settled(self, command: ServoCommand) -> bool:
        """True when a step under ``command`` (no external torque, any ``dt``) changes
        nothing: the shaft is at rest where the command holds it."""
        before = self._state
        after = self.step(self.tau, command)
        self._state = before
        return after == before

    def step(self, dt: float, command: ServoCommand, external_torque: float = 0.0) -> ServoState:
        """Advance ``dt`` seconds under ``command``; returns the new state."""
        if not math.isfinite(dt) or dt < 0:
            raise InputError(f"time step must be a non-negative number, got {dt!r}")
        pos = self._state.position
        vmax = self.no_load_speed * min(1.0, command.supply_voltage / 12.0)
        ext = external_torque / self.stall_torque
        demand = 0.0
        if not command.torque_enabled or command.torque_limit <= 0.0 or dt == 0.0:
            new = pos
        elif command.wheel_mode:
            new = pos + command.moving_speed * vmax * dt
            demand = command.moving_speed
        else:
            err = command.goal_position - pos
            margin = command.ccw_margin if err > 0 else command.cw_margin
            if abs(err) <= margin:
                new = pos
            else:
                limit = vmax if command.moving_speed <= 0 else min(vmax, command.moving_speed)
                move = err * (1.0 - math.exp(-dt / self.tau))
                move = max(-limit * dt, min(limit * dt, move))
                new = pos + move
                slope = command.ccw_slope if err > 0 else command.cw_slope
                demand = err / slope if slope > 0 else math.copysign(1.0, err)
            new = max(command.cw_limit, min(command.ccw_limit, new))
        tl = command.torque_limit if command.torque_enabled else 0.0
        load = max(-tl, min(tl, demand + ext)) if tl > 0 else 0.0
        vel = (new - pos) / dt if dt > 0 else 0.0
        self._state = ServoState(
            position=new,
            velocity=vel,
            load=load,
            voltage=command.supply_voltage,
            temperature=self.temperature,
            moving=abs(vel) > 1e-3,
        )
        return self._state
