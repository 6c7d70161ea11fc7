"""The humanoid torso's sensors: two KRG-3 gyroscopes and a 3-axis accelerometer.

Both read the true values of the MuJoCo ``imu`` site (in the torso frame: x forward, y up,
z right), add white noise and quantise to whole counts within the part's range, with the
numbers of the robot data (``[gyro]`` and ``[accelerometer]`` in humanoid.toml):

* gyroscope: the thesis's KRG-3 (§2.1: 556 steps; §4.2: about 10 °/s a step), one about the
  torso's x (roll rate) and one about z (pitch rate); counts ±278 about rest;
* accelerometer: the specific force (+g along the torso's up at rest), a ±2 g 10-bit part.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from bioloid.robots.humanoid import HumanoidRobot
from bioloid.units import FloatArray

IntArray = NDArray[np.int64]

_INDEX = {"x": 0, "y": 1, "z": 2}


@dataclass(frozen=True)
class IMUReading:
    """One reading of the torso's sensors.

    Attributes
    ----------
    gyro_counts, gyro
        The gyroscopes' counts and the rates they stand for (rad/s), one per gyro axis.
    accel_counts, accel
        The accelerometer's counts and the specific force they stand for (m/s²).
    """

    gyro_counts: IntArray
    gyro: FloatArray
    accel_counts: IntArray
    accel: FloatArray


class TorsoSensors:
    """Noise and quantisation of the torso's gyroscopes and accelerometer (robot data).

    Parameters
    ----------
    robot
        The humanoid (its ``gyro`` and ``accel`` data).
    seed
        Seed of the noise (``None``: fresh entropy).
    noise
        Add the data's white noise (``False``: quantisation only).
    """

    def __init__(self, robot: HumanoidRobot, *, seed: int | None = None, noise: bool = True):
        self.gyro = robot.gyro
        self.accel = robot.accel
        self.noise = bool(noise)
        self._rng = np.random.default_rng(seed)
        self._g_axes = [_INDEX[a] for a in self.gyro.axes]
        self._a_axes = [_INDEX[a] for a in self.accel.axes]
        self._g_max = self.gyro.steps // 2
        self._a_max = round(self.accel.range / self.accel.resolution)

    def read(self, rate: ArrayLike, specific_force: ArrayLike) -> IMUReading:
        """Counts and values for the true torso rate (rad/s) and specific force (m/s²)."""
        w = np.asarray(rate, dtype=float)[self._g_axes]
        a = np.asarray(specific_force, dtype=float)[self._a_axes]
        if self.noise:
            w = w + self._rng.normal(0.0, self.gyro.noise, w.shape)
            a = a + self._rng.normal(0.0, self.accel.noise, a.shape)
        gc = np.clip(np.round(w / self.gyro.resolution), -self._g_max, self._g_max).astype(np.int64)
        ac = np.clip(np.round(a / self.accel.resolution), -self._a_max, self._a_max - 1)
        acc = ac.astype(np.int64)
        return IMUReading(
            gyro_counts=gc,
            gyro=gc.astype(float) * self.gyro.resolution,
            accel_counts=acc,
            accel=acc.astype(float) * self.accel.resolution,
        )
