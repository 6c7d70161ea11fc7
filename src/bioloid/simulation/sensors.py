"""Sensor models of chapter 6: servo encoders and the torso gyroscope.

* Encoders (§4.2 "Servos resolution"): each actuated joint's angle rounded to the AX-12's
  0.293° (300°/1023, :data:`bioloid.units.RAD_PER_TICK`); its rate is the servo's Present
  Speed, rounded to 0.111 rpm (:data:`bioloid.units.RADS_PER_SPEED_UNIT`).
* The hands have no encoder. The thesis's simulator fed the controller the simulated q1;
  we do the same and, when the encoders are quantised, round q1 at the same resolution (the
  reading of Fig. 6.5b: "the angular position resolution of a real servo is used").
* Gyroscope (§4.2, §2.1): the torso's absolute rate θ̇ = q̇1 + q̇2 rounded to steps of
  ``gyro_resolution`` (≈ 10 °/s, robot data). With the gyro on, q̇1 is estimated as
  gyro − q̇2 (the hands' rate is not measured otherwise); with it off, q̇1 is the true rate.
* Optional white noise (standard deviations in SI), seeded, for Monte Carlo studies.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from bioloid.control.base import Measurement
from bioloid.errors import InputError
from bioloid.units import RAD_PER_TICK, RADS_PER_SPEED_UNIT, FloatArray


def quantize(x: FloatArray | float, step: float) -> FloatArray:
    """Round to the nearest multiple of ``step`` (``step = 0``: unchanged)."""
    arr = np.asarray(x, dtype=float)
    if step <= 0:
        return arr.copy()
    return np.asarray(np.round(arr / step) * step)


@dataclass(frozen=True)
class SensorConfig:
    """Which sensor non-idealities are on.

    Attributes
    ----------
    encoder
        Quantise the angles at ``encoder_resolution`` and the joint rates at
        ``speed_resolution`` (Fig. 6.5b).
    gyro
        Estimate the hands' rate from the quantised torso gyroscope (Fig. 6.6c).
    encoder_resolution
        Encoder step (rad); default 0.293°.
    speed_resolution
        Present Speed step (rad/s); default 0.111 rpm.
    gyro_resolution
        Gyro step (rad/s); ``None``: the robot data's (10 °/s).
    angle_noise, rate_noise, gyro_noise
        Standard deviations of additive white noise (rad, rad/s, rad/s), before rounding.
    """

    encoder: bool = False
    gyro: bool = False
    encoder_resolution: float = RAD_PER_TICK
    speed_resolution: float = RADS_PER_SPEED_UNIT
    gyro_resolution: float | None = None
    angle_noise: float = 0.0
    rate_noise: float = 0.0
    gyro_noise: float = 0.0

    def __post_init__(self) -> None:
        for name in (
            "encoder_resolution",
            "speed_resolution",
            "angle_noise",
            "rate_noise",
            "gyro_noise",
        ):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise InputError(f"sensor {name} must be a finite number >= 0, got {v!r}")
        g = self.gyro_resolution
        if g is not None and not (math.isfinite(g) and g >= 0):
            raise InputError(f"sensor gyro_resolution must be >= 0 rad/s, got {g!r}")


class Sensors:
    """Turns a plant's true state into the controller's :class:`Measurement`.

    Parameters
    ----------
    config
        The sensor options.
    actuated
        Which joints have a servo (an encoder).
    gyro_link
        Index of the link carrying the gyroscope (its absolute rate is Σ q̇ up to it).
    gyro_resolution
        The robot's gyro step (rad/s), used when ``config.gyro_resolution`` is ``None``.
    seed
        Seed of the noise generator.
    """

    def __init__(
        self,
        config: SensorConfig,
        actuated: NDArray[np.bool_],
        gyro_link: int = 1,
        gyro_resolution: float = math.radians(10.0),
        seed: int = 0,
    ) -> None:
        self.config = config
        self.actuated = np.asarray(actuated, dtype=bool)
        self.gyro_link = int(gyro_link)
        self.gyro_step = (
            gyro_resolution if config.gyro_resolution is None else config.gyro_resolution
        )
        self.seed = seed
        self._rng = np.random.default_rng(seed)

    def reset(self, seed: int | None = None) -> None:
        """Restart the noise sequence (from ``seed``, default the constructor's)."""
        self._rng = np.random.default_rng(self.seed if seed is None else seed)

    def _noise(self, std: float, size: int) -> FloatArray:
        if std == 0.0:
            return np.zeros(size)
        return np.asarray(self._rng.normal(0.0, std, size))

    def measure(self, t: float, q: FloatArray, qd: FloatArray) -> Measurement:
        """The measurement of the true state ``q``, ``qd`` at time ``t``."""
        c = self.config
        n = q.size
        q_m = q + self._noise(c.angle_noise, n)
        qd_m = qd + self._noise(c.rate_noise, n)
        if c.encoder:
            q_m = quantize(q_m, c.encoder_resolution)
            qd_m = np.where(self.actuated, quantize(qd_m, c.speed_resolution), qd_m)
        k = self.gyro_link
        gyro_true = float(qd[: k + 1].sum())
        gyro: float | None = None
        if c.gyro:
            gyro = float(
                quantize(gyro_true + float(self._noise(c.gyro_noise, 1)[0]), self.gyro_step)
            )
            qd_m = qd_m.copy()
            qd_m[0] = gyro - float(qd_m[1 : k + 1].sum())
        return Measurement(
            t=float(t),
            q=np.asarray(q_m, dtype=float),
            qd=np.asarray(qd_m, dtype=float),
            encoders=np.asarray(q_m[self.actuated], dtype=float),
            gyro=gyro if gyro is not None else gyro_true,
        )
