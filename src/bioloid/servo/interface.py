"""The one interface between a servo model and whatever drives it (virtual bus, simulator).

Everything here is SI. The virtual AX-12 on the bus turns its registers into a
:class:`ServoCommand`, steps a :class:`ServoModel`, and turns the returned
:class:`ServoState` back into registers; the simulator steps the same models.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable


@dataclass(frozen=True)
class ServoCommand:
    """What the control table currently asks of the servo (SI).

    Attributes
    ----------
    torque_enabled
        Torque Enable (24).
    wheel_mode
        True when CW and CCW angle limits are both 0 (endless turn, §2.2.1).
    goal_position
        Goal Position (30) as an angle about the centre (rad).
    moving_speed
        Joint mode: speed limit (rad/s), 0 meaning "no limit" as on the AX-12.
        Wheel mode: signed output fraction in [-1, 1] (Moving Speed / 1023, bit 10 = CW).
    torque_limit
        Torque Limit (34) as a fraction of the maximum torque, 0..1.
    cw_margin, ccw_margin
        Compliance margins (rad).
    cw_slope, ccw_slope
        Compliance slopes (rad).
    punch
        Punch (48) as a fraction of the maximum torque.
    cw_limit, ccw_limit
        Angle limits (rad about the centre).
    supply_voltage
        The battery voltage (V).
    """

    torque_enabled: bool = False
    wheel_mode: bool = False
    goal_position: float = 0.0
    moving_speed: float = 0.0
    torque_limit: float = 1.0
    cw_margin: float = 0.0
    ccw_margin: float = 0.0
    cw_slope: float = 0.0
    ccw_slope: float = 0.0
    punch: float = 0.0
    cw_limit: float = -2.6179938779914944
    ccw_limit: float = 2.6179938779914944
    supply_voltage: float = 10.0


@dataclass(frozen=True)
class ServoState:
    """What the servo senses (SI): the Present * registers."""

    position: float
    velocity: float
    load: float
    voltage: float
    temperature: float
    moving: bool = False


@runtime_checkable
class ServoModel(Protocol):
    """A servo's motion behind its registers.

    ``step`` advances the model by ``dt`` seconds under ``command`` with an optional
    external load torque (N·m, e.g. gravity from the simulated body) and returns the new
    sensed state.
    """

    def reset(self, position: float = 0.0) -> None:
        """Put the output shaft at ``position`` (rad), at rest."""
        ...

    def step(self, dt: float, command: ServoCommand, external_torque: float = 0.0) -> ServoState:
        """Advance by ``dt`` (s) and return the sensed state."""
        ...

    @property
    def state(self) -> ServoState:
        """The current sensed state."""
        ...
