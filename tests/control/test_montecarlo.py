"""Monte Carlo robustness: reproducible draws, the same answers on every engine, the basin."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from bioloid.cli.main import main
from bioloid.errors import InputError
from bioloid.robots import load_chain_robot
from bioloid.simulation.montecarlo import (
    MonteCarloConfig,
    basin_radius,
    basin_sweeps,
    draw_sample,
    perturbed_robot,
    run_montecarlo,
    run_sample,
    upright_q1,
)

SMALL = MonteCarloConfig(samples=6, seed=3, duration=0.6)


def _key(r: object) -> tuple[object, ...]:
    return tuple(dataclasses.asdict(r).values())  # type: ignore[call-overload]


def test_draws_are_reproducible_and_within_the_ranges() -> None:
    cfg = MonteCarloConfig(samples=200, seed=7)
    draws = [draw_sample(cfg, i) for i in range(200)]
    assert draws[17] == draw_sample(cfg, 17)
    assert draws[17] != draw_sample(dataclasses.replace(cfg, seed=8), 17)
    m = np.array([d.mass for d in draws])
    assert m.min() >= 0.9 and m.max() <= 1.1 and m.std() > 0.04  # uniform ±10 %: σ = 0.058
    assert all(0 <= d.friction <= 0.5 and 0 <= d.deadzone <= 0.12 for d in draws)
    assert max(abs(d.lean) for d in draws) <= cfg.lean


def test_perturbed_robot_scales_the_data() -> None:
    robot = load_chain_robot("gymnast")
    d = draw_sample(MonteCarloConfig(seed=1), 0)
    p = perturbed_robot(robot, d)
    for a, b, m, i, ln in zip(robot.links, p.links, d.mass, d.inertia, d.length, strict=True):
        assert_allclose(b.mass, a.mass * m)
        assert_allclose(b.inertia, a.inertia * i)
        assert_allclose([b.length, b.com_distance], [a.length * ln, a.com_distance * ln])
    assert p.joints[0].friction == d.friction
    # physics: the start is the sample's own balance point (its real CoG over the bar)
    from bioloid.dynamics import PlanarChain

    q1 = upright_q1(p, d.joint_offset)
    cog = PlanarChain(p.view("real")).com(np.r_[q1, d.joint_offset])
    assert abs(float(cog[0])) < 1e-12


def test_local_processes_give_the_same_answers_as_one_process() -> None:
    one = run_montecarlo(("robust", "identified", "dlqr"), SMALL, workers=1)
    two = run_montecarlo(("robust", "identified", "dlqr"), SMALL, workers=2)
    for name in ("robust", "identified", "dlqr"):
        assert [_key(r) for r in one.results[name]] == [_key(r) for r in two.results[name]]
    assert one.summary["robust"].samples == SMALL.samples


def test_dask_local_cluster_gives_the_same_answers() -> None:
    from distributed import Client, LocalCluster

    local = run_montecarlo(("robust",), SMALL, workers=1)
    with (
        LocalCluster(
            n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None
        ) as cluster,
        Client(cluster) as client,
    ):
        dist = run_montecarlo(("robust",), SMALL, engine="dask", client=client, workers=2)
    assert [_key(r) for r in dist.results["robust"]] == [_key(r) for r in local.results["robust"]]
    assert dist.engine == "dask"


def test_basin_sweeps_on_two_processes_equal_one() -> None:
    leans = [0.0, 0.03, -0.03, 0.2]
    one = basin_sweeps(("robust", "dlqr"), leans, duration=0.5, workers=1)
    two = basin_sweeps(("robust", "dlqr"), leans, duration=0.5, workers=2)
    for name in ("robust", "dlqr"):
        assert one[name].success.tolist() == two[name].success.tolist()
        assert one[name].radius == two[name].radius
    # the two sweeps are not swapped or shifted: robust holds small leans, the DLQR none
    assert one["robust"].success.tolist() == [True, True, True, False]
    assert not one["dlqr"].success.any()
    with pytest.raises(InputError, match="workers must be an integer >= 1, got 0"):
        basin_sweeps(("dlqr",), leans, workers=0)


def test_basin_radius_closed_form() -> None:
    leans = np.array([-0.03, -0.02, -0.01, 0.0, 0.01, 0.02, 0.03])
    assert basin_radius(leans, np.array([0, 1, 1, 1, 1, 0, 1], bool)) == pytest.approx(0.01)
    assert basin_radius(leans, np.ones(7, bool)) == pytest.approx(0.03)
    assert basin_radius(leans, np.array([1, 1, 1, 0, 1, 1, 1], bool)) == 0.0


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"samples": 0}, "samples must be a positive"),
        ({"deadzone": (0.2, 0.1)}, "deadzone range"),
        ({"friction": (-1.0, 0.5)}, "friction range"),
        ({"plant": "moon"}, "plant must be"),
        ({"gyro": "yes"}, "gyro must be True or False"),
    ],
)
def test_bad_configs_are_refused(kwargs: dict[str, object], match: str) -> None:
    with pytest.raises(InputError, match=match):
        MonteCarloConfig(**kwargs)  # type: ignore[arg-type]


def test_unknown_controller_is_refused_before_any_work() -> None:
    with pytest.raises(InputError, match="unknown controller"):
        run_montecarlo(("nope",), SMALL)


def test_robustness_cli_json_and_plot(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    png = tmp_path / "basin.png"
    argv = ["robustness", "--samples", "4", "--duration", "0.5", "--workers", "2"]
    argv += ["--plot", str(png), "--json"]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    rob, base = out["controllers"]["identified"], out["controllers"]["dlqr"]
    assert rob["samples"] == base["samples"] == 4
    assert 0.0 <= rob["success_rate"] <= 1.0 and "basin" in rob and "basin" in base
    assert out["rollouts_per_second"] > 0
    assert png.stat().st_size > 1000


def test_the_gyro_switch_reaches_the_run() -> None:
    """The 10 °/s gyro step is what the balance pays for (docs/control.md, attribution).

    Through the rate gain (≈ 30 N·m per rad/s) one step of 0.17 rad/s is worth several N·m,
    so the quantised gyro must drive the torques much harder than the true rate does; the
    encoders' 0.293° is worth far less.
    """
    peak = {}
    for gyro in (True, False):
        cfg = MonteCarloConfig(samples=1, seed=0, duration=0.5, gyro=gyro)
        r = run_sample("robust", cfg, 0)
        assert r.success
        peak[gyro] = max(r.peak_torque)
    assert peak[True] > 1.5 * peak[False]


def test_robustness_cli_samples_csv_matches_the_summary(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    import csv

    path = tmp_path / "samples.csv"
    argv = ["robustness", "--samples", "3", "--duration", "0.3", "--no-basin", "--json"]
    assert main([*argv, "--samples-csv", str(path), "--ideal-encoders"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["config"]["encoders"] is False and out["config"]["gyro"] is True
    with path.open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 6 and {r["controller"] for r in rows} == {"identified", "dlqr"}
    for name, summary in out["controllers"].items():
        mine = [r for r in rows if r["controller"] == name]
        assert sorted(int(r["index"]) for r in mine) == [0, 1, 2]
        assert sum(r["success"] == "True" for r in mine) == summary["successes"]
        assert all(r["reason"] for r in mine)


@pytest.mark.parametrize(
    ("argv", "word"),
    [
        (["robustness", "--controller", "nope"], "nope"),
        (["robustness", "--workers", "0"], "--workers"),
        (["robustness", "--engine", "ray"], "ray"),
    ],
)
def test_robustness_cli_bad_input(
    argv: list[str], word: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert word in err and len(err.strip().splitlines()) == 1


@pytest.mark.slow
def test_monte_carlo_the_identified_controller_beats_the_baseline() -> None:
    """40 samples at 5 s (the 1,000 × 30 s figures of docs/control.md take ~90 min).

    Measured 2026-12-16 on the float plant: `identified` 38 of these 40 (Wilson
    83.5–98.6 %), `dlqr` 0 of 40 (0–8.8 %); on the first 100 samples, 95 and 0. 40 samples
    keep the two intervals apart at under half the time of 100 (about 2 min on 2 cores)."""
    cfg = MonteCarloConfig(samples=40, seed=0, duration=HORIZON)
    mc = run_montecarlo(("identified", "dlqr"), cfg, workers=2)
    ours, base = mc.summary["identified"], mc.summary["dlqr"]
    assert ours.samples == base.samples == 40
    # Wilson 95 % intervals do not overlap: the difference is not sampling noise
    from bioloid.viz.plots import success_rate

    _, low, _ = success_rate([r.success for r in mc.results["identified"]])
    _, _, base_high = success_rate([r.success for r in mc.results["dlqr"]])
    assert low > base_high
    # measured on these samples: see docs/control.md (the 1,000 × 30 s run gives less);
    # 0.75 is 36 of 40, two falls more than measured (one round-off-sensitive draw may flip)
    assert low > 0.75
    assert max(ours.peak_torque) <= 2.0
    print(json.dumps(mc.to_dict()["controllers"], indent=1))


#: The horizon of the Monte Carlo test (s).
HORIZON = 5.0
assert math.isfinite(HORIZON)
