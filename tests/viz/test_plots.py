"""Plots: numbers behind them, units on every axis, legends, thesis figure in the title."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import binomtest

from bioloid.errors import InputError
from bioloid.viz.plots import (
    basin_radius,
    plot_montecarlo,
    plot_trajectory,
    save_figure,
    success_rate,
)

from .conftest import make_traj


def _labels_have_units(fig) -> None:
    for ax in fig.axes:
        for label in (ax.get_xlabel(), ax.get_ylabel()):
            if label:
                assert "(" in label and label.endswith(")"), label


@pytest.mark.parametrize(("k", "n"), [(0, 10), (3, 10), (136, 200), (50, 50), (1, 1000)])
def test_success_rate_is_the_wilson_interval(k: int, n: int) -> None:
    ci = binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
    rate, lo, hi = success_rate([True] * k + [False] * (n - k))
    assert rate == pytest.approx(k / n)
    assert lo == pytest.approx(ci.low, abs=1e-9)
    assert hi == pytest.approx(ci.high, abs=1e-9)


def test_basin_radius() -> None:
    lean = [0.3, -0.05, 0.1, -0.2, 0.25, 0.02]
    ok = [False, True, True, True, False, True]
    assert basin_radius(lean, ok) == pytest.approx(0.2)
    assert basin_radius([0.1, 0.2], [True, True]) == pytest.approx(0.2)
    assert basin_radius([0.01, 0.2], [False, True]) == 0.0
    with pytest.raises(InputError, match="same non-zero length"):
        basin_radius([0.1], [True, False])


@dataclass(frozen=True)
class _Sample:
    lean: float
    deadzone: float
    success: bool
    peak_torque: tuple[float, float]


def test_plot_montecarlo_takes_columns_records_or_dataclasses(rng, tmp_path: Path) -> None:
    lean = rng.uniform(-0.4, 0.4, 300)
    dz = rng.uniform(0.0, 0.12, 300)
    ok = np.abs(lean) < 0.25 - dz
    peak = np.abs(lean) * 5.0
    columns = {"lean": lean, "deadzone": dz, "success": ok, "peak_torque": peak}
    records = [dict(zip(columns, v, strict=True)) for v in zip(*columns.values(), strict=True)]
    objects = [_Sample(a, b, c, (d, d / 2)) for a, b, c, d in zip(lean, dz, ok, peak, strict=True)]
    fig = plot_montecarlo(
        {"columns": columns, "records": records, "dataclasses": objects},
        hist="peak_torque",
        path=tmp_path / "mc.png",
    )
    summ = fig.bioloid_summary
    expected_basin = basin_radius(lean, ok)
    for label in ("columns", "records", "dataclasses"):
        assert summ[label]["n"] == 300
        assert summ[label]["success_rate"] == pytest.approx(ok.mean())
        assert summ[label]["basin"] == pytest.approx(expected_basin)
    assert (tmp_path / "mc.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    _labels_have_units(fig)
    titles = [ax.get_title() for ax in fig.axes]
    assert titles == ["success rate", "basin of attraction", "distribution of peak torque"]
    assert fig.axes[1].get_legend() is not None and fig.axes[2].get_legend() is not None
    # the basin panel's success rate per bin of |lean| is the data's
    line = fig.axes[1].get_lines()[0]
    xs, ys = line.get_data()
    edges = np.linspace(0, np.abs(lean).max(), 13)
    first = np.abs(lean) < edges[1]
    assert xs[0] == pytest.approx(edges[1] / 2)
    assert ys[0] == pytest.approx(100 * ok[first].mean())


def test_plot_montecarlo_scatter_in_two_perturbations(rng) -> None:
    lean = rng.uniform(-0.3, 0.3, 50)
    dz = rng.uniform(0.0, 0.12, 50)
    ok = np.abs(lean) < 0.2 - dz
    fig = plot_montecarlo({"DLQR": {"lean": lean, "deadzone": dz, "success": ok}}, y="deadzone")
    assert len(fig.axes) == 2
    ax = fig.axes[1]
    assert ax.get_xlabel() == "initial lean q₁ − π/2 (rad)"
    assert ax.get_ylabel() == "servo dead zone (fraction of range)"
    balanced, fell = ax.collections[:2]
    assert len(balanced.get_offsets()) == ok.sum() and len(fell.get_offsets()) == (~ok).sum()


def test_plot_montecarlo_bad_input() -> None:
    with pytest.raises(InputError, match="'DLQR' has no 'lean'"):
        plot_montecarlo({"DLQR": {"x": [1.0], "success": [True]}})
    with pytest.raises(InputError, match="no runs"):
        plot_montecarlo({})


def test_identification_plots_are_the_identifications() -> None:
    from bioloid.identification import plots as identification_plots
    from bioloid.viz import plots

    for name in ("plot_compare", "plot_deadzone", "plot_servo_id", "plot_torque_speed"):
        assert getattr(plots, name) is getattr(identification_plots, name)
        assert name in plots.__all__
    with pytest.raises(AttributeError, match="no attribute 'plot_nothing'"):
        _ = plots.plot_nothing


def test_trajectory_plot_is_the_simulators(tmp_path: Path) -> None:
    from bioloid.viz import trajectory_plot

    assert plot_trajectory is trajectory_plot.plot_trajectory
    fig = plot_trajectory(make_traj(), tmp_path / "traj.pdf")
    assert (tmp_path / "traj.pdf").read_bytes()[:5] == b"%PDF-"
    _labels_have_units(fig)


def test_save_figure_refuses_and_leaves_nothing(tmp_path: Path) -> None:
    fig = plot_montecarlo({"DLQR": {"lean": [0.1, 0.2], "success": [True, False]}})
    with pytest.raises(InputError, match=r"unsupported figure format '\.jpg'.*\.png, \.pdf, \.svg"):
        save_figure(fig, tmp_path / "fit.jpg")
    with pytest.raises(InputError, match=r"cannot write .*fit\.png: folder .*nowhere"):
        save_figure(fig, tmp_path / "nowhere" / "fit.png")
    assert os.listdir(tmp_path) == []


def test_none_outcomes_are_left_out_of_the_histogram() -> None:
    records = [
        {"lean": 0.01, "success": True, "fell_at": None},
        {"lean": 0.2, "success": False, "fell_at": 1.5},
        {"lean": 0.3, "success": False, "fell_at": 0.5},
    ]
    fig = plot_montecarlo({"DLQR": records}, hist="fell_at")
    (step,) = fig.axes[2].patches  # the histogram of the two falls, one per bin
    assert step.get_path().vertices[:, 1].max() == pytest.approx(1.0)
    assert fig.axes[2].get_xlabel() == "time of fall (s)"
    assert fig.bioloid_summary["DLQR"]["basin"] == pytest.approx(0.01)


@pytest.mark.parametrize("n", [1, 7, 50, 1000])
def test_wilson_bounds_stay_on_their_side_at_the_extremes(n: int) -> None:
    p, lo, hi = success_rate([False] * n)
    assert p == lo == 0.0 < hi
    p, lo, hi = success_rate([True] * n)
    assert lo < hi == p == 1.0
