"""Plots of bioloid's result types, made to be read on paper.

Every axis carries its unit, every plot with more than one line a legend, and a plot that
reproduces a figure of the thesis names it in its title. All functions return a matplotlib
:class:`~matplotlib.figure.Figure` (made without pyplot, so they work headless and in
threads) and, given ``path``, also save it atomically (``.png``, ``.pdf`` or ``.svg``).

* trajectories (thesis Figs. 6.2-6.7): :func:`plot_trajectory`, from
  :mod:`bioloid.viz.trajectory_plot` (the simulator's plot, re-exported here);
* identification (thesis Figs. 3.11, 3.14-3.16): ``plot_compare`` (measured vs model output,
  Fig. 3.16), ``plot_servo_id``, ``plot_deadzone``, ``plot_torque_speed``, from
  :mod:`bioloid.identification.plots` (re-exported here);
* Monte Carlo outcomes (success rate, basin of attraction): :func:`plot_montecarlo`, with
  the numbers behind it in :func:`success_rate` and :func:`basin_radius` (from
  :mod:`bioloid.studies.basin`, re-exported here);
* the formats and the atomic save (:func:`save_figure`), from :mod:`bioloid.viz.figure`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from bioloid.errors import InputError
from bioloid.studies.basin import basin_radius
from bioloid.units import FloatArray
from bioloid.viz.figure import FIGURE_FORMATS, new_figure, save_figure
from bioloid.viz.trajectory_plot import plot_trajectory  # the simulator's plot, re-exported

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from bioloid.identification.plots import (
        plot_compare,
        plot_deadzone,
        plot_servo_id,
        plot_torque_speed,
    )

__all__ = [
    "FIGURE_FORMATS",
    "basin_radius",
    "plot_compare",
    "plot_deadzone",
    "plot_montecarlo",
    "plot_servo_id",
    "plot_torque_speed",
    "plot_trajectory",
    "save_figure",
    "success_rate",
]


# axis labels (with units) of the outcome names the simulator and the Monte Carlo use
_LABELS = {
    "lean": "initial lean q₁ − π/2 (rad)",
    "lean_deg": "initial lean q₁ − 90° (°)",
    "q1_offset": "initial offset of q₁ (rad)",
    "q2_offset": "initial offset of q₂ (rad)",
    "q3_offset": "initial offset of q₃ (rad)",
    "peak_torque": "peak torque (N·m)",
    "rms_torque": "RMS torque (N·m)",
    "final_error": "final error (rad)",
    "fell_at": "time of fall (s)",
    "bar_friction": "hand-bar friction (N·m·s/rad)",
    "friction": "hand-bar friction (N·m·s/rad)",
    "deadzone": "servo dead zone (fraction of range)",
    "mass_scale": "mass scale (-)",
}


def _label(name: str, given: str | None) -> str:
    return given if given is not None else _LABELS.get(name, name)


# --------------------------------------------------------------------------- identification

# The identification's figures (Figs. 3.11, 3.14-3.16) live beside the identification, which
# draws them from its own result types; they are re-exported here, imported on first use
# (the identification pulls in scipy.signal).
_IDENTIFICATION_PLOTS = ("plot_compare", "plot_deadzone", "plot_servo_id", "plot_torque_speed")


def __getattr__(name: str) -> Any:
    if name in _IDENTIFICATION_PLOTS:
        from bioloid.identification import plots as identification_plots

        return getattr(identification_plots, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _unit_of(label: str) -> str:
    if label.endswith(")") and "(" in label:
        return label[label.rindex("(") + 1 : -1]
    return "-"


# --------------------------------------------------------------------------- Monte Carlo


def success_rate(success: ArrayLike, *, z: float = 1.959963984540054) -> tuple[float, float, float]:
    """Success rate with its Wilson score interval (95 % for the default ``z``).

    Parameters
    ----------
    success
        One boolean per sample.
    z
        The normal quantile of the interval.

    Returns
    -------
    tuple of float
        ``(rate, low, high)``.
    """
    s = np.asarray(success, dtype=bool).reshape(-1)
    n = s.size
    if n == 0:
        raise InputError("success_rate: no samples")
    p = float(s.mean())
    den = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return p, max(0.0, min(p, centre - half)), min(1.0, max(p, centre + half))


def _column(samples: Any, key: str, label: str) -> FloatArray:
    """One outcome of all samples, whatever container they come in."""
    if isinstance(samples, Mapping):
        if key not in samples:
            raise InputError(
                f"plot_montecarlo: {label!r} has no {key!r}; it has {', '.join(map(str, samples))}"
            )
        return np.asarray(samples[key], dtype=float).reshape(-1)
    if isinstance(samples, Sequence) and not isinstance(samples, (str, bytes)):
        out = []
        for i, rec in enumerate(samples):
            if isinstance(rec, Mapping):
                if key not in rec:
                    raise InputError(f"plot_montecarlo: {label!r} sample {i} has no {key!r}")
                v = rec[key]
            elif dataclasses.is_dataclass(rec) or hasattr(rec, key):
                if not hasattr(rec, key):
                    raise InputError(f"plot_montecarlo: {label!r} sample {i} has no {key!r}")
                v = getattr(rec, key)
            else:
                raise InputError(
                    f"plot_montecarlo: {label!r} sample {i} is a {type(rec).__name__}; "
                    f"expected a mapping or an object with attribute {key!r}"
                )
            if v is None:  # e.g. fell_at of a sample that did not fall
                out.append(math.nan)
                continue
            arr = np.asarray(v, dtype=float).reshape(-1)
            out.append(float(np.max(np.abs(arr))) if arr.size > 1 else float(arr[0]))
        return np.asarray(out, dtype=float)
    raise InputError(
        f"plot_montecarlo: {label!r} is a {type(samples).__name__}; expected a mapping of "
        "columns or a sequence of samples"
    )


def plot_montecarlo(
    runs: Mapping[str, Any],
    *,
    x: str = "lean",
    y: str | None = None,
    success: str = "success",
    hist: str | None = None,
    x_label: str | None = None,
    y_label: str | None = None,
    hist_label: str | None = None,
    bins: int = 12,
    title: str = "Monte Carlo robustness of the handstand",
    path: str | Path | None = None,
) -> Figure:
    """Plot Monte Carlo outcomes: success rate, basin of attraction, an outcome's spread.

    Parameters
    ----------
    runs
        Controller label → its samples, e.g. ``{"DLQR (thesis)": base, "robust": rob}``.
        Each value is either a mapping of columns (``{"lean": array, "success": array,
        ...}``) or a sequence of samples, each a mapping or an object (a dataclass) with the
        named fields. A field holding one value per actuated joint (``peak_torque``) is
        reduced to its largest magnitude; ``None`` (``fell_at`` of a sample that did not
        fall) is NaN, left out of the histogram.
    x
        The field on the horizontal axis of the basin panel (e.g. the initial lean, rad).
    y
        A second perturbation field: the basin panel becomes a scatter in the (x, y) plane,
        one panel per controller. Without it the basin panel shows the success rate against
        binned ``|x|`` with the basin radius (:func:`basin_radius`) marked.
    success
        The boolean field telling whether a sample succeeded (balanced).
    hist
        A numeric field to histogram per controller, e.g. ``"peak_torque"`` (``None``: no
        histogram panel).
    x_label, y_label, hist_label
        Axis labels with units (defaults for the usual field names, e.g. ``peak_torque`` →
        "peak torque (N·m)").
    bins
        Number of bins of ``|x|`` and of the histogram.
    title
        The figure's title.
    path
        Save the figure there too (see :func:`save_figure`).

    Returns
    -------
    Figure
        The figure. Its ``bioloid_summary`` attribute holds, per label, the sample count,
        the success rate with its Wilson 95 % interval and the basin radius.

    Examples
    --------
    >>> runs = {"DLQR": {"lean": [0.01, 0.05, 0.2], "success": [True, True, False]}}
    >>> fig = plot_montecarlo(runs)
    >>> fig.bioloid_summary["DLQR"]["basin"]
    0.05
    """
    if not runs:
        raise InputError("plot_montecarlo: no runs given")
    data: dict[str, dict[str, FloatArray]] = {}
    for label, samples in runs.items():
        cols = {"x": _column(samples, x, label), "success": _column(samples, success, label)}
        if y is not None:
            cols["y"] = _column(samples, y, label)
        if hist is not None:
            cols["hist"] = _column(samples, hist, label)
        sizes = {k: v.size for k, v in cols.items()}
        if len(set(sizes.values())) != 1 or cols["x"].size == 0:
            raise InputError(f"plot_montecarlo: {label!r} fields have different lengths {sizes}")
        data[str(label)] = cols

    colours = ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown"]
    with_hist = hist is not None
    n_basin = len(data) if y is not None else 1
    n_panels = 1 + n_basin + (1 if with_hist else 0)
    fig = new_figure(4.2 * n_panels, 3.8)
    axes = fig.subplots(1, n_panels, squeeze=False)[0]
    summary: dict[str, dict[str, float]] = {}

    # success rate with Wilson 95 % intervals
    ax = axes[0]
    for i, (label, cols) in enumerate(data.items()):
        ok = cols["success"].astype(bool)
        p, lo, hi = success_rate(ok)
        basin = basin_radius(cols["x"], ok)
        summary[label] = {
            "n": float(ok.size),
            "success_rate": p,
            "low": lo,
            "high": hi,
            "basin": basin,
        }
        ax.bar(i, 100 * p, color=colours[i % len(colours)], alpha=0.8, label=label)
        ax.errorbar(i, 100 * p, yerr=[[100 * (p - lo)], [100 * (hi - p)]], color="k", capsize=4)
        ax.annotate(
            f"{int(ok.sum())}/{ok.size}",
            (i, 100 * hi),
            textcoords="offset points",
            xytext=(0, 6),
            ha="center",
        )
    ax.set_xticks(range(len(data)), list(data), rotation=15)
    ax.set_ylim(0, 110)
    ax.set_ylabel("success rate, Wilson 95 % interval (%)")
    ax.set_title("success rate")
    ax.grid(axis="y", alpha=0.3)

    xl = _label(x, x_label)
    if y is None:
        ax = axes[1]
        xa_all = np.concatenate([np.abs(c["x"]) for c in data.values()])
        edges = np.linspace(0.0, float(xa_all.max()) or 1.0, bins + 1)
        for i, (label, cols) in enumerate(data.items()):
            xa, ok = np.abs(cols["x"]), cols["success"].astype(bool)
            idx = np.clip(np.digitize(xa, edges) - 1, 0, bins - 1)
            centres, rates = [], []
            for b in range(bins):
                sel = idx == b
                if sel.any():
                    centres.append(0.5 * (edges[b] + edges[b + 1]))
                    rates.append(100 * float(ok[sel].mean()))
            c = colours[i % len(colours)]
            ax.plot(centres, rates, "o-", color=c, label=label)
            ax.axvline(
                summary[label]["basin"],
                color=c,
                ls="--",
                lw=1,
                label=f"basin of {label}: {summary[label]['basin']:.3g}",
            )
        unit = _unit_of(xl)
        bare = xl[: xl.rindex("(")].strip() if xl.endswith(")") and "(" in xl else xl
        ax.set_xlabel(f"|{bare}| ({unit})")
        ax.set_ylabel("success rate in bin (%)")
        ax.set_ylim(-5, 105)
        ax.set_title("basin of attraction")
        ax.legend(loc="best", fontsize="small")
        ax.grid(alpha=0.3)
    else:
        yl = _label(y, y_label)
        for i, (label, cols) in enumerate(data.items()):
            ax = axes[1 + i]
            ok = cols["success"].astype(bool)
            ax.scatter(
                cols["x"][ok], cols["y"][ok], s=14, marker="o", color="tab:green", label="balanced"
            )
            ax.scatter(
                cols["x"][~ok], cols["y"][~ok], s=18, marker="x", color="tab:red", label="fell"
            )
            ax.set_xlabel(xl)
            ax.set_ylabel(yl)
            ax.set_title(f"basin of attraction: {label}")
            ax.legend(loc="best", fontsize="small")
            ax.grid(alpha=0.3)

    if with_hist and hist is not None:
        ax = axes[-1]
        allv = np.concatenate([c["hist"] for c in data.values()])
        allv = allv[np.isfinite(allv)]
        rng = (float(allv.min()), float(allv.max())) if allv.size else (0.0, 1.0)
        if rng[0] == rng[1]:
            rng = (rng[0] - 0.5, rng[1] + 0.5)
        for i, (label, cols) in enumerate(data.items()):
            v = cols["hist"][np.isfinite(cols["hist"])]
            ax.hist(
                v,
                bins=bins,
                range=rng,
                histtype="step",
                lw=1.5,
                color=colours[i % len(colours)],
                label=label,
            )
        ax.set_xlabel(_label(hist, hist_label))
        ax.set_ylabel("samples (count)")
        ax.set_title(f"distribution of {hist.replace('_', ' ')}")
        ax.legend(loc="best", fontsize="small")
        ax.grid(alpha=0.3)

    fig.suptitle(title)
    fig.bioloid_summary = summary  # type: ignore[attr-defined]
    if path is not None:
        save_figure(fig, path)
    return fig
