"""The interface between a whole-body controller (the humanoid's) and whatever runs it.

The gymnast's controllers (:mod:`bioloid.control.base`) return joint torques; the humanoid's
18 AX-12 servos take *goal positions*, as on the bus. A :class:`PoseController` sees a
:class:`BodyMeasurement` every ``ts`` seconds (the servos' Present Positions and the torso's
IMU, SI) and returns a :class:`PoseCommand` (18 goal joint angles, and optionally the
compliance and torque enable), which the runner writes to the servos and holds until the next
sample. The same object runs on :class:`bioloid.simulation.humanoid.HumanoidPlant`, on the
virtual bus and on a real robot.

Angles are the model's joint angles q (rad, 0 in Table 4.3's posture, right-handed about each
block's axis), in servo-id order (ids 1-18); the runner converts them to ticks with the
robot data's zeros and directions (``HumanoidRobot.q_to_ticks``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from bioloid.errors import InputError
from bioloid.units import FloatArray

N_SERVOS = 18


@dataclass(frozen=True)
class BodyMeasurement:
    """What the humanoid's sensors report at one sample, SI.

    Attributes
    ----------
    t
        Sample time (s).
    q
        The 18 joint angles from the servos' Present Position (rad, quantised to the encoder's
        step), servo-id order.
    gyro
        The torso's angular rate (rad/s) as the gyroscopes report it, torso frame
        (x forward, y up, z to the robot's right, the data's convention); axes without a
        gyroscope read 0.
    accel
        The accelerometer's specific force (m/s²), torso frame.
    """

    t: float
    q: FloatArray
    gyro: FloatArray
    accel: FloatArray


@dataclass(frozen=True)
class PoseCommand:
    """What a whole-body controller asks of the 18 servos for one sample.

    Attributes
    ----------
    goal
        Goal joint angles (rad), shape (18,), servo-id order.
    slope
        Compliance slope (rad, both sides) per servo, shape (18,), or ``None`` to leave the
        registers as they are.
    torque
        Torque enable of every servo.
    """

    goal: FloatArray
    slope: FloatArray | None = None
    torque: bool = True

    def __post_init__(self) -> None:
        goal = np.asarray(self.goal, dtype=float)
        if goal.shape != (N_SERVOS,) or not np.all(np.isfinite(goal)):
            raise InputError(
                f"PoseCommand.goal must be 18 finite joint angles (rad), got shape {goal.shape}"
            )
        if self.slope is not None:
            slope = np.asarray(self.slope, dtype=float)
            if slope.shape != (N_SERVOS,) or not np.all(slope > 0):
                raise InputError(
                    f"PoseCommand.slope must be 18 positive angles (rad), got {self.slope!r}"
                )


@runtime_checkable
class PoseController(Protocol):
    """A sampled-data whole-body controller of the humanoid.

    Attributes
    ----------
    ts
        Sample time (s): ``compute`` is called every ``ts`` seconds, its command held.
    """

    ts: float

    def reset(self) -> None:
        """Forget any internal state before a new run."""
        ...

    def compute(self, t: float, meas: BodyMeasurement) -> PoseCommand:
        """The servos' command for the measurement at ``t``."""
        ...
