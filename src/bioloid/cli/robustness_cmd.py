"""``bioloid robustness``: Monte Carlo robustness of a balance controller beside the DLQR baseline.

``bioloid recovery``: the Monte Carlo draws' recovery excursions (the linear bound of
:mod:`bioloid.control.recovery`), beside a run's outcomes.

Exit code 0 when the sweep completed (the rates are data); 2 for bad input.
"""

from __future__ import annotations

import sys
from contextlib import nullcontext
from pathlib import Path
from typing import Any

import typer

from bioloid.cli.common import check_controller_name, console, emit_json, new_table
from bioloid.errors import InputError
from bioloid.io import check_writable

#: Recovery excursions (rad) the ``recovery`` table counts the draws above.
RECOVERY_THRESHOLDS = (0.1, 0.2, 0.3, 0.4, 0.6, 1.0)

#: Samples per work unit: the grain of ``--samples-csv``'s checkpoint, so at most this many
#: samples per worker are lost when a run is stopped (a 30 s ``identified`` sample and its
#: baseline take about 10 s of CPU).
CHECKPOINT_SAMPLES = 10

#: The initial leans (rad) of the basin sweep.
BASIN_LEANS = (-0.06, -0.05, -0.04, -0.03, -0.02, -0.01, 0.0, 0.01, 0.02, 0.03, 0.04, 0.05, 0.06)


def _check_engine(engine: str, scheduler: str | None) -> None:
    """Refuse an unknown ``--engine``, and a ``--scheduler`` that it would not use."""
    if engine not in ("local", "dask"):
        raise InputError(f"--engine must be 'local' or 'dask', got {engine!r}")
    if scheduler is not None and engine != "dask":
        raise InputError(f"--scheduler {scheduler!r} needs --engine dask, got --engine {engine}")


def register(app: typer.Typer) -> None:
    """Add the top-level ``robustness`` command."""

    @app.command("robustness")
    def robustness(
        controller: str = typer.Option("identified", "--controller", help="Controller to test."),
        samples: int = typer.Option(100, "--samples", help="Monte Carlo samples."),
        workers: int = typer.Option(1, "--workers", help="Worker processes."),
        engine: str = typer.Option("local", "--engine", help="local (processes) or dask."),
        scheduler: str | None = typer.Option(
            None, "--scheduler", help="Dask scheduler address (default: a LocalCluster)."
        ),
        duration: float = typer.Option(5.0, "--duration", help="Simulated seconds per sample."),
        seed: int = typer.Option(0, "--seed", help="Seed of the draws."),
        baseline: str = typer.Option("dlqr", "--baseline", help="Baseline run beside it."),
        basin: bool = typer.Option(True, "--basin/--no-basin", help="Sweep the initial lean."),
        plot: str | None = typer.Option(None, "--plot", help="Write the basin plot (.png/.svg)."),
        json_out: bool = typer.Option(False, "--json", help="Print the results as JSON."),
        samples_csv: str | None = typer.Option(
            None,
            "--samples-csv",
            help="Write every sample's outcome to this CSV file (FILE.partial while it runs).",
        ),
        resume: bool = typer.Option(
            False,
            "--resume",
            help="Keep the samples --samples-csv's FILE.partial (or FILE) already holds; "
            "run the rest.",
        ),
        ideal_gyro: bool = typer.Option(
            False, "--ideal-gyro", help="Give the gyroscope the true rate (no 10 °/s steps)."
        ),
        ideal_encoders: bool = typer.Option(
            False, "--ideal-encoders", help="Give the encoders the true angles and speeds."
        ),
    ) -> None:
        """Monte Carlo over masses, inertias, lengths (±10 %), friction, dead zone and start.

        Every non-ideality is on (``--ideal-gyro`` / ``--ideal-encoders`` take one sensor's
        quantisation away, for studies); the DLQR baseline runs on the same samples.

        With ``--samples-csv FILE`` the outcomes so far are written to ``FILE.partial``
        (atomically) as each chunk of samples finishes, and ``FILE`` replaces it at the end,
        so a stopped run keeps what it finished and never touches an earlier ``FILE``;
        ``--resume`` with the same options goes on from there.

        Example: bioloid robustness --controller identified --samples 200 --workers 2 --json
        """
        from bioloid.studies.basin import basin_sweeps
        from bioloid.studies.montecarlo import (
            MonteCarloConfig,
            SampleResult,
            check_done,
            dask_client,
            results_from_rows,
            run_montecarlo,
            sample_rows,
        )

        for name, what in ((controller, "--controller"), (baseline, "--baseline")):
            check_controller_name(name, what + " {name!r} is unknown; expected one of {names}")
        _check_engine(engine, scheduler)
        if workers < 1:
            raise InputError(f"--workers must be >= 1, got {workers}")
        for path in (plot, samples_csv):
            if path is not None:
                check_writable(path)
        if resume and samples_csv is None:
            raise InputError("--resume needs --samples-csv FILE: the run to go on with")
        names = (controller,) if baseline == controller else (controller, baseline)
        cfg = MonteCarloConfig(
            samples=samples,
            seed=seed,
            duration=duration,
            encoders=not ideal_encoders,
            gyro=not ideal_gyro,
        )
        partial = f"{samples_csv}.partial"
        if samples_csv is not None and not resume and Path(partial).exists():
            raise InputError(
                f"{partial} holds a stopped run: add --resume to go on with it, "
                "or remove it to start again"
            )
        done: list[SampleResult] = []
        if resume and samples_csv is not None:
            source = next((p for p in (partial, samples_csv) if Path(p).is_file()), None)
            if source is None:
                print(
                    f"--resume: neither {partial} nor {samples_csv} exists; "
                    f"running all {samples} samples",
                    file=sys.stderr,
                )
            else:
                done = results_from_rows(cfg, _read_rows(source), source)
                check_done(names, cfg, done, source)
                print(f"--resume: {len(done)} outcomes from {source}", file=sys.stderr)
        kept = list(done)

        def checkpoint(rs: list[SampleResult]) -> None:
            kept.extend(rs)
            kept.sort(key=lambda r: (names.index(r.controller), r.index))
            _write_csv(partial, sample_rows(cfg, kept))

        # one Dask client (and LocalCluster) for the samples and the basin sweep
        with dask_client(workers, scheduler) if engine == "dask" else nullcontext() as client:
            try:
                mc = run_montecarlo(
                    names,
                    cfg,
                    workers=workers,
                    engine=engine,  # type: ignore[arg-type]
                    client=client,
                    chunk_size=CHECKPOINT_SAMPLES,
                    done=done,
                    on_chunk=checkpoint if samples_csv is not None else None,
                )
            except KeyboardInterrupt:
                if samples_csv is not None and Path(partial).is_file():
                    print(
                        f"interrupted: {len(kept)} outcomes kept in {partial}; "
                        "the same command with --resume goes on",
                        file=sys.stderr,
                    )
                raise
            if samples_csv is not None:
                _write_csv(samples_csv, mc.rows())
                Path(partial).unlink(missing_ok=True)
            basins = {}
            if basin:  # 13 leans per controller, on the same engine as the samples
                basins = basin_sweeps(
                    names,
                    BASIN_LEANS,
                    duration=duration,
                    encoders=cfg.encoders,
                    gyro=cfg.gyro,
                    workers=workers,
                    engine=engine,  # type: ignore[arg-type]
                    client=client,
                )
        result: dict[str, Any] = mc.to_dict()
        for nm, b in basins.items():
            result["controllers"][nm]["basin"] = b.radius
            result["controllers"][nm]["basin_leans"] = b.leans.tolist()
            result["controllers"][nm]["basin_success"] = b.success.tolist()
        if plot is not None:
            from bioloid.viz.plots import plot_montecarlo

            # the basin panel shows the lean sweep when there is one, else the samples
            runs = {}
            for nm in names:
                if nm in basins:
                    runs[nm] = {"lean": basins[nm].leans, "success": basins[nm].success}
                else:
                    cols = mc.columns(nm)
                    runs[nm] = {"lean": cols["lean"], "success": cols["success"]}
            what = "initial-lean sweep, nominal robot" if basins else f"{samples} samples"
            plot_montecarlo(
                runs,
                x="lean",
                x_label="initial lean (rad)",
                title=f"handstand with all non-idealities: {what}",
                path=plot,
            )
        if json_out:
            emit_json(result)
            return
        t = new_table(
            f"Monte Carlo: {samples} samples, {duration:g} s each ({engine})",
            ("controller", "success rate", "peak torque (N·m)", "basin (rad)"),
        )
        for nm in names:
            s = mc.summary[nm]
            t.add_row(
                nm,
                f"{100 * s.success_rate:.1f} % ({s.successes}/{s.samples})",
                ", ".join(f"{v:.2f}" for v in s.peak_torque),
                f"{basins[nm].radius:.3f}" if nm in basins else "-",
            )
        console.print(t)
        console.print(f"{mc.rollouts_per_second:.2f} rollouts/s on {workers} worker(s)")
        if mc.resumed:
            console.print(f"{mc.resumed} outcomes resumed from the file, not run again")

    @app.command("recovery")
    def recovery(
        samples: int = typer.Option(100, "--samples", help="Monte Carlo samples."),
        seed: int = typer.Option(0, "--seed", help="Seed of the draws."),
        workers: int = typer.Option(1, "--workers", help="Worker processes."),
        engine: str = typer.Option("local", "--engine", help="local (processes) or dask."),
        scheduler: str | None = typer.Option(
            None, "--scheduler", help="Dask scheduler address (default: a LocalCluster)."
        ),
        horizon: float = typer.Option(
            0.8, "--horizon", help="Seconds within which the unstable modes must be cancelled."
        ),
        outcomes: str | None = typer.Option(
            None, "--outcomes", help="A robustness --samples-csv file to set beside the bound."
        ),
        controller: str = typer.Option(
            "identified", "--controller", help="Whose outcomes to read from --outcomes."
        ),
        samples_csv: str | None = typer.Option(
            None, "--samples-csv", help="Write every sample's excursion to this CSV file."
        ),
        json_out: bool = typer.Option(False, "--json", help="Print the results as JSON."),
    ) -> None:
        """How far each Monte Carlo draw's joints must swing, at least, to be saved.

        For every draw of ``bioloid robustness`` (same --samples and --seed), the linear
        program of bioloid.control.recovery on the draw's true linearised plant: the smallest
        peak swing of shoulders and hips with which 2 N·m servos can cancel its unstable modes
        within --horizon, with perfect knowledge. With --outcomes, the draws above each
        threshold are set beside how many of them the controller balanced.

        Example: bioloid recovery --samples 1000 --workers 2 --outcomes samples.csv
        """
        import math

        import numpy as np

        from bioloid.studies.montecarlo import MonteCarloConfig
        from bioloid.studies.recovery import recovery_excursions

        if workers < 1:
            raise InputError(f"--workers must be >= 1, got {workers}")
        _check_engine(engine, scheduler)
        if not (math.isfinite(horizon) and 0.01 <= horizon <= 5.0):
            raise InputError(f"--horizon must be 0.01…5 s, got {horizon!r}")
        cfg = MonteCarloConfig(samples=samples, seed=seed)
        ok = read_outcomes(outcomes, controller, samples, seed) if outcomes else None
        if samples_csv is not None:
            check_writable(samples_csv)
        exc = recovery_excursions(
            cfg,
            workers=workers,
            duration=horizon,
            engine=engine,  # type: ignore[arg-type]
            client=scheduler,
        )
        if samples_csv is not None:
            rows = [
                {"index": i, "recovery_excursion": float(v)}
                | ({"success": ok[i]} if ok is not None else {})
                for i, v in enumerate(exc)
            ]
            _write_csv(samples_csv, rows)
        table = []
        for th in RECOVERY_THRESHOLDS:  # unsolved draws (nan) are in neither column
            above, below = exc > th, exc <= th
            row: dict[str, Any] = {"threshold": th, "draws_above": int(above.sum())}
            if ok is not None:
                okv = np.array(ok)
                row["balanced_above"] = int(okv[above].sum())
                row["balanced_at_or_below"] = int(okv[below].sum())
            table.append(row)
        result: dict[str, Any] = {
            "samples": samples,
            "seed": seed,
            "horizon": horizon,
            "median_excursion": float(np.nanmedian(exc)),
            "infeasible": int(np.sum(np.isinf(exc))),
            "unsolved": int(np.sum(np.isnan(exc))),
            "thresholds": table,
        }
        if ok is not None:
            result["controller"] = controller
            result["balanced"] = int(sum(ok))
        if json_out:
            emit_json(result)
            return
        t = new_table(
            f"Recovery excursion of {samples} draws (seed {seed}, {horizon:g} s)",
            ["excursion above (rad)", "draws"] + ([] if ok is None else [f"{controller} balanced"]),
        )
        for row in table:
            cells = [f"{row['threshold']:g}", str(row["draws_above"])]
            if ok is not None:
                cells.append(f"{row['balanced_above']}/{row['draws_above']}")
            t.add_row(*cells)
        console.print(t)
        if result["unsolved"]:
            console.print(f"{result['unsolved']} draw(s) unsolved within the solver's time limit")


def read_outcomes(path: str, controller: str, samples: int, seed: int) -> list[bool]:
    """Read one controller's per-sample success from a ``robustness --samples-csv`` file.

    Each row's friction is checked against the draw of the same index (``seed``), so a file
    from another seed or configuration is refused rather than joined to the wrong draws.
    """
    from bioloid.studies.montecarlo import MonteCarloConfig, draw_sample

    if not Path(path).is_file():
        raise InputError(f"--outcomes {path!r}: no such file (write one with --samples-csv)")
    all_rows = _read_rows(path)
    need = {"index", "controller", "success", "friction"}
    if not all_rows or not need <= set(all_rows[0]):
        raise InputError(
            f"--outcomes {path!r}: expected the columns {sorted(need)} of "
            f"robustness --samples-csv, got {sorted(all_rows[0]) if all_rows else 'no rows'}"
        )
    rows = {int(r["index"]): r for r in all_rows if r["controller"] == controller}
    missing = [i for i in range(samples) if i not in rows]
    if missing:
        raise InputError(
            f"--outcomes {path!r}: controller {controller!r} lacks samples {missing[:5]}"
            f"{' …' if len(missing) > 5 else ''} of 0…{samples - 1}"
        )
    cfg = MonteCarloConfig(samples=samples, seed=seed)
    for i in (0, samples - 1):
        f = draw_sample(cfg, i).friction
        if abs(float(rows[i]["friction"]) - f) > 1e-9:
            raise InputError(
                f"--outcomes {path!r}: sample {i} has friction {rows[i]['friction']}, "
                f"but seed {seed} draws {f!r}: the file comes from another run"
            )
    return [rows[i]["success"] == "True" for i in range(samples)]


def _read_rows(path: str) -> list[dict[str, str]]:
    """The rows of a CSV file with a header line, as strings."""
    import csv

    with Path(path).open(newline="") as fh:
        return list(csv.DictReader(fh))


def _write_csv(path: str, rows: list[dict[str, Any]]) -> None:
    """Write the per-sample rows to ``path`` atomically (a crash leaves the old file)."""
    import csv
    import io

    from bioloid.io import atomic_write_text

    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0]))  # a run has >= 1 sample
    writer.writeheader()
    writer.writerows(rows)
    atomic_write_text(path, buf.getvalue())
