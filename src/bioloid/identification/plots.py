"""Figures of the identification (matplotlib without pyplot, headless): they consume results."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from numpy.typing import NDArray

from bioloid.identification.experiments import DeadzoneResult, ExperimentData, TorqueSpeedResult
from bioloid.identification.pem import PolynomialModel
from bioloid.io import atomic_path

__all__ = [
    "FORMATS",
    "check_plot_path",
    "plot_compare",
    "plot_deadzone",
    "plot_servo_id",
    "plot_torque_speed",
]

FORMATS = ("png", "pdf", "svg")


def check_plot_path(path: str | Path) -> Path:
    """Fail early on a plot path with an unknown format or an unwritable folder."""
    from bioloid.errors import InputError
    from bioloid.io import check_writable

    p = Path(path)
    if p.suffix.lstrip(".").lower() not in FORMATS:
        raise InputError(f"plot file {str(p)!r}: expected a .png, .pdf or .svg name")
    return check_writable(p)


def _save(fig: Figure, path: str | Path) -> None:
    """Grid every axis, lay the figure out and write it (atomically) in the path's format."""
    for ax in fig.axes:
        ax.grid(alpha=0.3)
    fig.tight_layout()
    suffix = Path(path).suffix.lstrip(".") or "png"
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format=suffix, dpi=120)


def plot_compare(
    model: PolynomialModel,
    y: NDArray[np.float64],
    u: NDArray[np.float64],
    path: str | Path,
    *,
    output_name: str = "y",
    unit: str = "",
) -> None:
    """Measured vs simulated output, as Fig. 3.16 (fit % in the legend)."""
    t = np.arange(y.size) * model.ts
    y_sim = model.simulate(u)
    fig = Figure(figsize=(9, 4))
    ax = fig.subplots()
    ax.plot(t, y, lw=0.8, label="measured")
    ax.plot(
        t,
        y_sim,
        lw=1.0,
        label=f"{model.structure.upper()} simulated ({model.fit_percent(y, u):.1f} % fit)",
    )
    ax.set_xlabel("time (s)")
    ax.set_ylabel(f"{output_name} ({unit})" if unit else output_name)
    ax.set_title("Measured vs model output (thesis Fig. 3.16)")
    ax.legend(loc="upper right")
    _save(fig, path)


def plot_servo_id(data: ExperimentData, path: str | Path) -> None:
    """Reference speed, estimated velocity and position, as Fig. 3.15."""
    fig = Figure(figsize=(9, 6))
    a1, a2 = fig.subplots(2, 1, sharex=True)
    a1.plot(data.t, data.u, lw=0.8, label="reference speed")
    a1.plot(data.t, data.y, lw=0.8, label="estimated velocity (eq. 3.4)")
    a1.plot(data.t, data.velocity_filtered, lw=0.8, label="online filter")
    a1.set_ylabel("angular velocity (rad/s)")
    a1.legend(loc="upper right")
    a1.set_title("Servo identification data (thesis Fig. 3.15)")
    a2.plot(data.t, data.position, lw=0.8)
    a2.set_ylabel("position (rad)")
    a2.set_xlabel("time (s)")
    _save(fig, path)


def plot_deadzone(result: DeadzoneResult, path: str | Path) -> None:
    """Steady speed against wheel command, as Fig. 3.11."""
    fig = Figure(figsize=(7, 4.5))
    ax = fig.subplots()
    ax.plot(result.command * 100, result.speed, "o-", ms=3)
    ax.axvspan(
        result.lower * 100,
        result.upper * 100,
        alpha=0.15,
        color="red",
        label=f"dead zone ±{result.width * 100:.1f} % of range",
    )
    ax.set_xlabel("wheel command (% of 1023)")
    ax.set_ylabel("present speed (rad/s)")
    ax.set_title("Stiction dead zone (thesis Fig. 3.11)")
    ax.legend()
    _save(fig, path)


def plot_torque_speed(result: TorqueSpeedResult, path: str | Path) -> None:
    """Torque against wheel command with the eq. 3.3 fit, as Fig. 3.14 / Table 3.1."""
    fig = Figure(figsize=(7, 4.5))
    ax = fig.subplots()
    ax.plot(np.abs(result.command_units), np.abs(result.torque), "o", label="measured (eq. 3.2)")
    if result.fit is not None:
        w = np.linspace(0, max(np.abs(result.command_units).max(), 1.0), 100)
        ax.plot(
            w,
            result.fit.torque(w),
            "-",
            label=f"T = {result.fit.slope * 1e3:.3f}e-3·ω − {result.fit.intercept * 1e3:.2f}e-3",
        )
    ax.set_xlabel("wheel command ω (speed units)")
    ax.set_ylabel("load torque (N·m)")
    ax.set_title("Speed to torque relation (thesis Table 3.1, Fig. 3.14)")
    ax.legend()
    _save(fig, path)
