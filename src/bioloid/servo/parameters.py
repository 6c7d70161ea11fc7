"""The AX-12's parameters (``servo/data/ax12.toml``) and the torque–speed fit of eq. 3.3.

Everything the models of :mod:`bioloid.servo.ax12` and :mod:`bioloid.servo.bank` are built
from, each with its source:

* :data:`TABLE_3_1` and :func:`fit_torque_speed`: the torque–speed line of eq. 3.3, fitted by
  least squares to the non-zero rows of Table 3.1 (not typed in);
* :class:`AX12Parameters` and :func:`load_parameters`: every parameter of the servo (the
  velocity response of eq. 3.5, the position loop's defaults, the limits, the dead zone).
"""

from __future__ import annotations

import functools
import math
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from bioloid.errors import ConfigError, InputError
from bioloid.units import FloatArray

__all__ = [
    "TABLE_3_1",
    "AX12Parameters",
    "TorqueSpeedFit",
    "fit_torque_speed",
    "load_parameters",
]


def _load_raw() -> dict[str, Any]:
    text = resources.files("bioloid.servo").joinpath("data/ax12.toml").read_text("utf-8")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:  # pragma: no cover - package data is checked by tests
        raise ConfigError(f"servo/data/ax12.toml: {exc}") from None


_RAW = _load_raw()

TABLE_3_1: tuple[tuple[float, float, float], ...] = tuple(
    (float(r[0]), float(r[1]), float(r[2])) for r in _RAW["torque_speed"]["table_3_1"]
)
"""Table 3.1: (input speed units, CG displacement in degrees, load torque N·m)."""


@dataclass(frozen=True)
class TorqueSpeedFit:
    """The torque–speed line of eq. 3.3: ``T = slope·ω − intercept`` for ω > 0 (mirror for ω < 0).

    Attributes
    ----------
    slope
        N·m per wheel-mode speed unit.
    intercept
        N·m; ``intercept / slope`` is the speed (units) below which no torque comes out.
    """

    slope: float
    intercept: float

    @property
    def zero_torque_units(self) -> float:
        """Speed units at which the fitted line crosses zero torque (the dead zone of eq. 3.3)."""
        return self.intercept / self.slope

    def torque(self, units: ArrayLike) -> FloatArray:
        """Torque (N·m) of eq. 3.3 for signed speed units, zero inside ``±zero_torque_units``."""
        w = np.asarray(units, dtype=float)
        out: FloatArray = np.sign(w) * np.maximum(0.0, self.slope * np.abs(w) - self.intercept)
        return out


def fit_torque_speed(
    table: tuple[tuple[float, float, float], ...] | ArrayLike = TABLE_3_1,
) -> TorqueSpeedFit:
    """Least-squares line through the non-zero-torque rows of Table 3.1 (eq. 3.3).

    Parameters
    ----------
    table
        Rows of (speed units, CG displacement deg, torque N·m); rows with zero torque (the
        dead zone) are left out of the fit.

    Returns
    -------
    TorqueSpeedFit
        ``T = slope·ω − intercept``; from Table 3.1: 1.025e-3 N·m/unit and 61.0e-3 N·m
        (printed: 1.023e-3 and 60.61e-3).

    Raises
    ------
    InputError
        If fewer than two rows carry a non-zero torque.
    """
    rows = np.asarray(table, dtype=float)
    if rows.ndim != 2 or rows.shape[1] < 2:
        raise InputError(
            f"torque-speed table must have rows of (speed, ..., torque), got shape {rows.shape}"
        )
    speed, torque = rows[:, 0], rows[:, -1]
    keep = torque != 0.0
    if int(keep.sum()) < 2:
        n = int(keep.sum())
        raise InputError(f"torque-speed table needs at least 2 non-zero rows, got {n}")
    slope, offset = np.polyfit(speed[keep], torque[keep], 1)
    return TorqueSpeedFit(slope=float(slope), intercept=float(-offset))


@dataclass(frozen=True)
class AX12Parameters:
    """Every parameter of the AX-12 model, with its source (``sources`` maps name → source).

    Attributes
    ----------
    torque_speed
        Eq. 3.3 fitted to Table 3.1 (:func:`fit_torque_speed`).
    printed_slope, printed_intercept
        Eq. 3.3 as printed (for comparison only).
    ideal_slope
        Fig. 3.14's "ideal" line through the origin, N·m per unit.
    torque_nominal_voltage
        Supply voltage of the torque–speed experiment (9.8 V, §3.2.9).
    max_torque
        N·m per servo (1.0, §6.4).
    servos_per_joint
        Servos in parallel on one gymnast joint (2).
    speed_units
        Full scale of Moving Speed (1023).
    deadzone
        Fraction of the speed range with no output (0.10, §6.4; 0.07–0.10 in §3.2.5).
    position_resolution
        Position quantum (rad), 0.293°.
    tf_b, tf_f
        Eq. 3.5 as B and F in powers of q⁻¹ (B with nk leading zeros).
    tf_ts
        Sample time of eq. 3.5 (s).
    tf_nominal_voltage
        Supply voltage at which eq. 3.5 holds (10 V, §3.2.6).
    margin_ticks, slope_ticks, punch_units
        Control-table defaults of the position loop (e-manual).
    temperature
        Constant temperature (°C, §3.2.7: no visible effect).
    sources
        Name → source (equation, table, section or manual).
    """

    torque_speed: TorqueSpeedFit
    printed_slope: float
    printed_intercept: float
    ideal_slope: float
    torque_nominal_voltage: float
    max_torque: float
    servos_per_joint: int
    speed_units: int
    deadzone: float
    position_resolution: float
    tf_b: tuple[float, ...]
    tf_f: tuple[float, ...]
    tf_ts: float
    tf_nominal_voltage: float
    margin_ticks: int
    slope_ticks: int
    punch_units: int
    temperature: float
    sources: dict[str, str] = field(default_factory=dict, compare=False)

    @property
    def tf_dc_gain(self) -> float:
        """Steady-state gain B(1)/F(1) of eq. 3.5 (≈ 0.728)."""
        return float(sum(self.tf_b) / sum(self.tf_f))


@functools.lru_cache(maxsize=1)
def load_parameters() -> AX12Parameters:
    """The AX-12 parameters from the package data ``servo/data/ax12.toml``."""
    ts, lim, dz = _RAW["torque_speed"], _RAW["limits"], _RAW["deadzone"]
    pos, tf, pl, th = _RAW["position"], _RAW["velocity_tf"], _RAW["position_loop"], _RAW["thermal"]
    sources = {
        "torque_speed": ts["source"],
        "max_torque": lim["max_torque_source"],
        "deadzone": dz["source"],
        "position_resolution": pos["source"],
        "velocity_tf": tf["source"],
        "position_loop": pl["source"],
        "temperature": th["source"],
    }
    return AX12Parameters(
        torque_speed=fit_torque_speed(TABLE_3_1),
        printed_slope=float(ts["printed_slope"]),
        printed_intercept=float(ts["printed_intercept"]),
        ideal_slope=float(ts["ideal_slope"]),
        torque_nominal_voltage=float(ts["nominal_voltage"]),
        max_torque=float(lim["max_torque"]),
        servos_per_joint=int(lim["servos_per_joint"]),
        speed_units=int(lim["speed_units"]),
        deadzone=float(dz["fraction"]),
        position_resolution=math.radians(float(pos["resolution_deg"])),
        tf_b=tuple(float(x) for x in tf["B"]),
        tf_f=tuple(float(x) for x in tf["F"]),
        tf_ts=float(tf["ts"]),
        tf_nominal_voltage=float(tf["nominal_voltage"]),
        margin_ticks=int(pl["margin_ticks"]),
        slope_ticks=int(pl["slope_ticks"]),
        punch_units=int(pl["punch"]),
        temperature=float(th["temperature"]),
        sources=sources,
    )
