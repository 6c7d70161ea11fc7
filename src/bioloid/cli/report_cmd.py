"""``bioloid report thesis``: run the chapter-6 suite and write one page (Markdown + HTML)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from bioloid.cli.common import console, emit_json, err_console, progress_enabled
from bioloid.errors import InputError
from bioloid.io import atomic_write_text


def register(app: typer.Typer) -> None:
    """Add ``report thesis`` to the ``report`` group."""

    @app.command("thesis")
    def thesis(
        out: str = typer.Option(
            ..., "--out", "-o", help="Folder for report.md, report.html and the plots."
        ),
        duration: float | None = typer.Option(
            None, "--duration", help="Simulated time per scenario (s); default 10."
        ),
        plant: str | None = typer.Option(None, "--plant", help="planar (default) or mujoco."),
        scenario: Annotated[
            list[str] | None,
            typer.Option("--scenario", "-s", help="Only these scenarios (repeatable)."),
        ] = None,
        json_out: bool = typer.Option(False, "--json", help="Print the rows and claims as JSON."),
    ) -> None:
        """Run the chapter-6 scenarios and write the thesis-vs-ours report with plots.

        Example: bioloid report thesis -o report/ --json
        """
        from bioloid.studies.report import compare, report_html, report_markdown, run_suite
        from bioloid.studies.scenarios import SCENARIOS
        from bioloid.viz.trajectory_plot import plot_trajectory

        out_dir = Path(out)
        if out_dir.exists() and not out_dir.is_dir():
            raise InputError(f"--out {out_dir} exists and is not a folder")
        names = list(scenario) if scenario else list(SCENARIOS)
        unknown = [n for n in names if n not in SCENARIOS]
        if unknown:
            raise InputError(f"unknown scenario(s) {unknown}; expected some of {list(SCENARIOS)}")
        if plant is not None and plant not in ("planar", "mujoco"):
            raise InputError(f"--plant must be planar or mujoco, got {plant!r}")
        if duration is not None and not duration > 0:
            raise InputError(f"--duration must be positive seconds, got {duration!r}")
        out_dir.mkdir(parents=True, exist_ok=True)
        show = progress_enabled()
        results = run_suite(
            names,
            duration=duration,
            plant=plant,
            progress=(lambda n: err_console.print(f"running {n}…")) if show else None,
        )
        rows, claims = compare(results)
        plots: dict[str, str] = {}
        for name, res in results.items():
            fname = f"{name}.png"
            plot_trajectory(res.trajectory, out_dir / fname)
            plots[name] = fname
        atomic_write_text(out_dir / "report.md", report_markdown(rows, claims, plots))
        atomic_write_text(out_dir / "report.html", report_html(rows, claims, plots))
        data = {
            "report": str(out_dir / "report.md"),
            "html": str(out_dir / "report.html"),
            "agree": sum(r.agrees for r in rows),
            "scenarios": len(rows),
            "rows": [
                {
                    "scenario": r.scenario.name,
                    "figure": r.scenario.figure,
                    "thesis_balanced": r.scenario.thesis_balanced,
                    **r.result.outcome.to_dict(),
                    "agrees": r.agrees,
                    "note": r.note,
                }
                for r in rows
            ],
            "claims": [{"text": c.text, "ours": c.ours, "holds": c.holds} for c in claims],
        }
        if json_out:
            emit_json(data)
            return
        console.print(
            f"{data['agree']} of {data['scenarios']} scenarios agree with the thesis; "
            f"{sum(c.holds for c in claims)} of {len(claims)} statements hold. "
            f"Wrote {data['report']} and {data['html']}."
        )
