"""The one interface between a controller and whatever runs it (simulator, virtual or real bus).

A controller sees a :class:`Measurement` (what the sensors report, SI) every ``ts`` seconds and
returns the torques of the actuated joints (N·m); the runner holds them until the next sample
(zero-order hold).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from bioloid.units import FloatArray


@dataclass(frozen=True)
class Measurement:
    """What the sensors report at one sample, SI, thesis joint convention.

    Attributes
    ----------
    t
        Sample time (s).
    q
        Estimated joint angles (rad), shape (n,): q1 absolute from +x, the others relative.
        The actuated joints come from their encoders; q1 (the hands, no encoder) from the
        sensor model's estimate (see ``bioloid.simulation.sensors``).
    qd
        Estimated joint rates (rad/s), shape (n,).
    encoders
        The raw encoder angles of the actuated joints (rad, quantised if the encoders are),
        shape (l,).
    gyro
        The torso's absolute rate as the gyroscope reports it (rad/s), or ``None`` when the
        robot has no gyroscope in this configuration.
    """

    t: float
    q: FloatArray
    qd: FloatArray
    encoders: FloatArray
    gyro: float | None = None

    @property
    def state(self) -> FloatArray:
        """The estimated state [q, q̇] (absolute q, not shifted), shape (2n,)."""
        return np.concatenate([self.q, self.qd])


@runtime_checkable
class Controller(Protocol):
    """A sampled-data controller.

    Attributes
    ----------
    ts
        Sample time (s): ``compute`` is called every ``ts`` seconds, its output held.
    """

    ts: float

    def reset(self) -> None:
        """Forget any internal state (integrators, filters) before a new run."""
        ...

    def compute(self, t: float, meas: Measurement) -> FloatArray:
        """Torques of the actuated joints (N·m), shape (l,), for the measurement at ``t``."""
        ...


@runtime_checkable
class HasSetPoint(Protocol):
    """A controller that balances about a set point of its own (not the straight handstand).

    Attributes
    ----------
    q_ref
        The joint angles it steers to (rad, absolute q1), shape (n,).
    """

    @property
    def q_ref(self) -> FloatArray:
        """The set point's joint angles (rad)."""
        ...


@runtime_checkable
class Named(Protocol):
    """A controller with a name for logs and reports (``"dlqr"``, ``"identified"``, …)."""

    @property
    def name(self) -> str:
        """The controller's name."""
        ...


def controller_name(controller: object) -> str:
    """``controller.name`` for a :class:`Named` controller, else its class name."""
    return controller.name if isinstance(controller, Named) else type(controller).__name__
