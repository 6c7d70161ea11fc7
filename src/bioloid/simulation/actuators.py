"""Actuator models between a controller's torque request and the plant.

* :class:`IdealActuator`: saturation only (servos × 1 N·m per joint, §6.4).
* :class:`ServoActuator`: each joint through :class:`bioloid.servo.ax12.JointActuator`
  (two AX-12 in wheel mode: the torque–speed line of eq. 3.3, command rounding, the dead
  zone of §6.4 as a fraction of the speed range, 1 N·m saturation per servo).
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike

from bioloid.errors import InputError
from bioloid.robots import ChainRobot
from bioloid.servo.ax12 import JointActuator
from bioloid.units import FloatArray


@runtime_checkable
class Actuator(Protocol):
    """Maps requested joint torques (N·m, shape (l,)) to the torques delivered."""

    @property
    def limit(self) -> FloatArray:
        """The most torque each joint delivers (N·m, shape (l,)): a request beyond it is
        counted as saturated (``Outcome.saturation``)."""
        ...

    def __call__(self, u: ArrayLike) -> FloatArray:
        """The delivered torques (N·m)."""
        ...


class IdealActuator:
    """Clamp each joint's torque to ± ``limit`` (N·m)."""

    def __init__(self, limit: ArrayLike) -> None:
        self.limit = np.asarray(limit, dtype=float)
        if np.any(~np.isfinite(self.limit)) or np.any(self.limit <= 0):
            raise InputError(f"torque limit must be positive N·m, got {self.limit.tolist()}")

    def __call__(self, u: ArrayLike) -> FloatArray:
        """Saturated torques."""
        out: FloatArray = np.clip(np.asarray(u, dtype=float), -self.limit, self.limit)
        return out


class ServoActuator:
    """The actuated joints of a chain robot, each driven by its AX-12 pair.

    Parameters
    ----------
    robot
        The robot (the number of servos per joint comes from its data).
    deadzone
        Fraction of the speed range giving no torque (§6.4: 0.10); 0 for none.
    max_torque
        Saturation of one servo (N·m).
    """

    def __init__(
        self, robot: ChainRobot, *, deadzone: float = 0.0, max_torque: float = 1.0
    ) -> None:
        self.joints = [
            JointActuator(servos=max(j.servos, 1), deadzone=deadzone, max_torque=max_torque)
            for j in robot.joints
            if j.actuated
        ]
        self.deadzone = deadzone

    @property
    def limit(self) -> FloatArray:
        """The largest torque each joint can deliver (N·m)."""
        return np.array([j.joint_max_torque for j in self.joints])

    def __call__(self, u: ArrayLike) -> FloatArray:
        """The torques the servos deliver for the requests ``u``."""
        arr = np.asarray(u, dtype=float).reshape(-1)
        if arr.size != len(self.joints):
            raise InputError(f"u must have {len(self.joints)} entries, got {arr.size}")
        return np.array([float(j(v)) for j, v in zip(self.joints, arr, strict=True)])
