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
from bioloid.studies.basin import basin_radius, basin_sweeps
from bioloid.studies.draws import MonteCarloConfig, draw_sample, perturbed_robot, upright_q1
from bioloid.studies.engine import local_cluster
from bioloid.studies.montecarlo import run_montecarlo, run_sample

SMALL = MonteCarloConfig(samples=6, seed=3, duration=0.6)


def _through_csv(rows: list[dict[str, object]]) -> list[dict[str, str]]:
    """Rows written by csv.DictWriter and read back, as a --samples-csv file gives them."""
    import csv
    import io

    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0]))
    writer.writeheader()
    writer.writerows(rows)
    return list(csv.DictReader(io.StringIO(buf.getvalue())))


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
    from distributed import Client

    local = run_montecarlo(("robust",), SMALL, workers=1)
    leans = [0.0, 0.03, -0.03, 0.2]
    basin_local = basin_sweeps(("robust", "dlqr"), leans, duration=0.5, workers=1)
    with local_cluster(2) as cluster, Client(cluster) as client:
        seen: list[int] = []
        dist = run_montecarlo(
            ("robust",),
            SMALL,
            engine="dask",
            client=client,
            workers=2,
            on_chunk=lambda rs: seen.extend(r.index for r in rs),
        )
        # the basin sweep on the same cluster, through its scheduler's address this time
        basin_dist = basin_sweeps(
            ("robust", "dlqr"),
            leans,
            duration=0.5,
            workers=2,
            engine="dask",
            client=cluster.scheduler_address,
        )
        assert client.status == "running"  # a given client is the caller's: left open
    assert [_key(r) for r in dist.results["robust"]] == [_key(r) for r in local.results["robust"]]
    assert sorted(seen) == list(range(SMALL.samples))  # each chunk handed back once
    assert dist.engine == "dask"
    for name in ("robust", "dlqr"):
        assert basin_dist[name].success.tolist() == basin_local[name].success.tolist()
        assert basin_dist[name].radius == basin_local[name].radius
    assert basin_local["robust"].success.tolist() == [True, True, True, False]
    with pytest.raises(InputError, match="engine must be 'local' or 'dask', got 'ray'"):
        basin_sweeps(("dlqr",), leans, engine="ray")  # type: ignore[arg-type]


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


def test_robustness_cli_on_dask_gives_the_local_answers(
    capsys: pytest.CaptureFixture[str],
) -> None:
    """``--engine dask`` runs the samples and the basin sweep on one LocalCluster, with the
    local processes' outcomes point by point."""
    argv = ["robustness", "--controller", "robust", "--samples", "2", "--duration", "0.3"]
    argv += ["--workers", "2", "--json"]
    out = {}
    for engine in ("local", "dask"):
        assert main([*argv, "--engine", engine]) == 0
        out[engine] = json.loads(capsys.readouterr().out)
    assert out["dask"]["engine"] == "dask"
    for name in ("robust", "dlqr"):
        loc, dist = out["local"]["controllers"][name], out["dask"]["controllers"][name]
        assert len(dist["basin_success"]) == 13
        for key in ("basin", "basin_leans", "basin_success", "successes", "peak_torque"):
            assert dist[key] == loc[key], (name, key)
    # the two sweeps are not swapped: robust holds the upright start (lean 0), the DLQR not
    rob, base = (out["dask"]["controllers"][n]["basin_success"] for n in ("robust", "dlqr"))
    assert rob[6] is True and base[6] is False and sum(rob) > sum(base)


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


def test_a_run_resumed_from_part_of_its_results_equals_the_whole_run() -> None:
    """Sample i's draw is ``default_rng([seed, i])``, so the samples an interrupted run
    finished are the whole run's: resuming runs only the others and changes nothing."""
    from bioloid.studies.montecarlo import results_from_rows, sample_rows

    names = ("robust", "dlqr")
    whole = run_montecarlo(names, SMALL, workers=1)
    # what a checkpoint file would hold: 2 samples of robust, 4 of dlqr, read back as text
    part = [r for r in whole.results["robust"] if r.index in (1, 4)]
    part += [r for r in whole.results["dlqr"] if r.index < 4]
    back = results_from_rows(SMALL, _through_csv(sample_rows(SMALL, part)))
    assert [_key(r) for r in back] == [_key(r) for r in part]
    ran: list[tuple[int, str]] = []
    resumed = run_montecarlo(
        names,
        SMALL,
        workers=2,
        done=back,
        chunk_size=1,
        on_chunk=lambda rs: ran.extend((r.index, r.controller) for r in rs),
    )
    for name in names:
        assert [_key(r) for r in resumed.results[name]] == [_key(r) for r in whole.results[name]]
    assert resumed.summary == whole.summary
    assert resumed.resumed == 6
    assert sorted(ran) == sorted(
        {(i, c) for i in range(SMALL.samples) for c in names}
        - {(r.index, r.controller) for r in part}
    )


def test_resuming_refuses_results_of_another_run() -> None:
    from bioloid.studies.montecarlo import check_done, results_from_rows, sample_rows

    one = run_montecarlo(("dlqr",), dataclasses.replace(SMALL, samples=2), workers=1)
    rs = list(one.results["dlqr"])
    with pytest.raises(InputError, match="controller 'dlqr', which this run does not run"):
        check_done(("robust",), SMALL, rs, "f.csv")
    with pytest.raises(InputError, match=r"f.csv: sample 1 .* outside this run's 0…0"):
        check_done(("dlqr",), dataclasses.replace(SMALL, samples=1), rs, "f.csv")
    with pytest.raises(InputError, match="sample 0 of 'dlqr' appears twice"):
        check_done(("dlqr",), SMALL, [rs[0], rs[0]])
    with pytest.raises(InputError, match="but seed 4 draws"):
        check_done(("dlqr",), dataclasses.replace(SMALL, seed=4), rs)
    rows = _through_csv(sample_rows(SMALL, rs))
    longer = dataclasses.replace(SMALL, duration=30.0)
    with pytest.raises(InputError, match=r"row 1: duration is '0.6', but this run has"):
        results_from_rows(longer, rows)
    with pytest.raises(InputError, match="gyro is 'True'"):
        results_from_rows(dataclasses.replace(SMALL, gyro=False), rows)
    with pytest.raises(InputError, match="row 2: no column 'reason'"):
        results_from_rows(SMALL, [rows[0], {k: v for k, v in rows[1].items() if k != "reason"}])


def test_a_stopped_robustness_run_keeps_its_chunks_and_resumes(tmp_path: Path) -> None:
    """Real processes, stopped mid-run by Ctrl-C and by SIGKILL: the earlier --samples-csv
    file stays untouched, FILE.partial holds whole rows of the finished chunks, and
    --resume ends with the file an uninterrupted run writes."""
    import csv
    import signal
    import subprocess
    import sys
    import time

    def rows(p: Path) -> list[dict[str, str]]:
        with p.open(newline="") as fh:
            return list(csv.DictReader(fh))

    argv = ["robustness", "--controller", "robust", "--samples", "12", "--duration", "2"]
    argv += ["--no-basin", "--json"]
    whole = tmp_path / "whole.csv"
    assert main([*argv, "--samples-csv", str(whole)]) == 0
    assert not Path(f"{whole}.partial").exists()
    out = tmp_path / "run.csv"
    out.write_text("an earlier result\n")
    part = Path(f"{out}.partial")
    cmd = [sys.executable, "-m", "bioloid.cli.main", *argv, "--samples-csv", str(out)]

    def stop_after_a_chunk(extra: list[str], sig: int) -> tuple[int, str]:
        before = len(rows(part)) if part.exists() else 0
        proc = subprocess.Popen(  # SIGINT as at a terminal, even where pytest ignores it
            [*cmd, *extra],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
        )
        deadline = time.monotonic() + 120
        while proc.poll() is None and time.monotonic() < deadline:
            if part.exists() and len(rows(part)) > before:
                break
            time.sleep(0.005)
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=60)
        return proc.returncode, err

    rc, err = stop_after_a_chunk([], signal.SIGINT)
    assert rc == 130, f"the run ended before its first checkpoint: {err}"
    kept = rows(part)
    assert 0 < len(kept) < 24 and len(kept) % 2 == 0  # whole samples, both controllers
    assert f"{len(kept)} outcomes kept in {part}" in err and "--resume" in err
    assert main([*argv, "--samples-csv", str(out)]) == 2  # a new run would overwrite it
    rc, err = stop_after_a_chunk(["--resume"], signal.SIGKILL)
    assert rc == -signal.SIGKILL, f"the resumed run ended before its checkpoint: {err}"
    assert f"--resume: {len(kept)} outcomes from {part}" in err
    assert len(kept) < len(rows(part)) < 24
    assert all(r in rows(part) for r in kept)  # what the first run finished is kept
    assert out.read_text() == "an earlier result\n"
    assert main([*argv, "--samples-csv", str(out), "--resume"]) == 0
    assert rows(out) == rows(whole)
    assert not part.exists()


@pytest.mark.parametrize(
    ("argv", "word"),
    [
        (["robustness", "--resume"], "--resume needs --samples-csv"),
        (["robustness", "--controller", "nope"], "nope"),
        (["robustness", "--workers", "0"], "--workers"),
        (["robustness", "--engine", "ray"], "ray"),
        (["robustness", "--scheduler", "tcp://h:8786"], "needs --engine dask"),
        (["recovery", "--engine", "ray"], "ray"),
        (["recovery", "--scheduler", "tcp://h:8786"], "needs --engine dask"),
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

    Measured 2026-12-17 with the soft limits and the hips at 0.1 rad: `identified` 40 of
    these 40 (Wilson 91.2–100 %; 38 before them), `dlqr` 0 of 40 (0–8.8 %). 40 samples keep
    the two intervals apart at under half the time of 100 (about 2.5 min on 2 cores)."""
    cfg = MonteCarloConfig(samples=40, seed=0, duration=HORIZON)
    # batched: the same per-draw results as one simulate a draw (test_batch_robust.py)
    mc = run_montecarlo(("identified", "dlqr"), cfg, workers=2, batched=True)
    ours, base = mc.summary["identified"], mc.summary["dlqr"]
    assert ours.samples == base.samples == 40
    # Wilson 95 % intervals do not overlap: the difference is not sampling noise
    from bioloid.viz.plots import success_rate

    _, low, _ = success_rate([r.success for r in mc.results["identified"]])
    _, _, base_high = success_rate([r.success for r in mc.results["dlqr"]])
    assert low > base_high
    # measured on these samples: see docs/control.md (the 1,000 × 30 s run gives less);
    # 0.83 is 38 of 40 (Wilson 83.5 %), two falls more than measured
    assert low > 0.83
    assert max(ours.peak_torque) <= 2.0
    print(json.dumps(mc.to_dict()["controllers"], indent=1))


#: The horizon of the Monte Carlo test (s).
HORIZON = 5.0
assert math.isfinite(HORIZON)


def test_the_sensors_resolutions_reach_plant_sensors_and_controller() -> None:
    """A study of finer sensors sets them in the configuration (no module patched): the
    plant's robot and the sensors take them, and the controller is told with its option."""
    from bioloid.control.robust import RobustBalance
    from bioloid.studies.montecarlo import build_sample

    gyro, enc = math.radians(1.0), math.radians(0.088)
    cfg = MonteCarloConfig(samples=1, duration=0.1, encoder_resolution=enc, gyro_resolution=gyro)
    setup = build_sample("robust", cfg, 0, {"encoder_resolution": enc})
    assert setup.real.gyro_resolution == gyro
    assert setup.sensors.encoder_resolution == enc
    plain = build_sample("robust", MonteCarloConfig(samples=1, duration=0.1), 0)
    assert plain.real.gyro_resolution == math.radians(10.0)
    # the filter's measurement noise is the quantisation variance of the finer steps
    fine, thesis = setup.controller, plain.controller
    assert isinstance(fine, RobustBalance) and isinstance(thesis, RobustBalance)
    assert fine.kalman_design.L[0, 0] != thesis.kalman_design.L[0, 0]
    with pytest.raises(InputError, match=r"gyro_resolution must be a positive step, got 0\.0"):
        MonteCarloConfig(gyro_resolution=0.0)


def test_single_threaded_blas_sets_numpy_and_scipy_openblas() -> None:
    """In a fresh process (this one keeps its threads): both OpenBLAS builds report 1."""
    import subprocess
    import sys

    code = (
        "import ctypes, numpy, scipy.linalg\n"
        "from bioloid.studies.engine import single_threaded_blas\n"
        "print(single_threaded_blas())\n"
        "for p in sorted({l.split()[-1] for l in open('/proc/self/maps') if 'openblas' in l}):\n"
        "    lib = ctypes.CDLL(p)\n"
        "    for n in ('scipy_openblas_get_num_threads64_', 'scipy_openblas_get_num_threads'):\n"
        "        if hasattr(lib, n):\n"
        "            print(getattr(lib, n)())\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout.split()
    if out[0] == "0":
        pytest.skip("no OpenBLAS found in /proc/self/maps (another BLAS or platform)")
    assert out[1:] == ["1"] * int(out[0])
