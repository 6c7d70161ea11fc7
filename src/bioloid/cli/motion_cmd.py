"""``bioloid motion``: RoboPlus Motion (``.mtn``) files: show, play, record.

A self-contained command module: :func:`register` adds the ``motion`` group to the app.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import typer
from rich.table import Table

from bioloid.cli.common import console, emit_json

motion_app = typer.Typer(
    help="RoboPlus Motion (.mtn) pages: show a file, play a page, record one.",
    no_args_is_help=True,
)


def describe(path: Path) -> dict[str, Any]:
    """The ``--json`` of ``motion show``: the file's used pages, links and durations."""
    from bioloid.motions.mtn import read_mtn
    from bioloid.motions.playback import chain, page_duration
    from bioloid.motions.stock import resolve

    path = resolve(str(path))
    motion = read_mtn(path)
    pages = []
    for number in motion.used():
        page = motion.page(number)
        links = chain(motion, number)
        pages.append(
            {
                "number": number,
                "name": page.name,
                "steps": len(page.steps),
                "next": page.next,
                "exit": page.exit,
                "repeat": page.repeat,
                "speed_rate": page.speed_rate,
                "inertial_force": page.inertial_force,
                "compliance": list(page.compliance),
                "duration": page_duration(page),
                "chain": list(links.pages),
                "loops_to": links.loops_to,
                "chain_duration": links.duration,
            }
        )
    return {
        "file": str(path),
        "version": motion.version,
        "ids": [i + 1 for i, on in enumerate(motion.enable) if on],
        "pages": pages,
    }


def show(
    file: str = typer.Argument(..., help="The .mtn file, or 'bioloid' for our packaged pages."),
    json_out: bool = typer.Option(False, "--json", help="Print JSON instead of a table."),
) -> None:
    """Show a .mtn file's pages: names, steps, links (next, exit), repeats, speed, durations.

    A page's duration is one play with its repeats at its speed rate; the chain's follows
    its next links to the end (none when they loop).

    Example: bioloid motion show bioloid --json
    """
    data = describe(Path(file))
    if json_out:
        emit_json(data)
        return
    ids = data["ids"]
    table = Table(title=f"{file}: ids {ids[0]}-{ids[-1]}" if ids else file)
    for col in ("page", "name", "steps", "next", "exit", "repeat", "speed", "s", "chain s"):
        table.add_column(col, no_wrap=True)
    for p in data["pages"]:
        loops = f"loops to {p['loops_to']}"
        table.add_row(
            str(p["number"]),
            p["name"],
            str(p["steps"]),
            str(p["next"] or "-"),
            str(p["exit"] or "-"),
            str(p["repeat"]),
            f"{p['speed_rate']:g}x",
            f"{p['duration']:.3f}",
            loops if p["chain_duration"] is None else f"{p['chain_duration']:.3f}",
        )
    console.print(table)


def record(
    trajectory: str = typer.Argument(
        ..., help="Poses with times: a .csv (header t,1,2,...) or .json."
    ),
    out: str = typer.Option(..., "--out", help="The .mtn file to write."),
    into: str | None = typer.Option(
        None, "--into", help="Add the pages to this .mtn file (default: a new 255-page file)."
    ),
    page: int = typer.Option(1, "--page", help="The first page's number (1-255)."),
    name: str = typer.Option("Recorded", "--name", help="The first page's name (13 characters)."),
    units: str = typer.Option("rad", "--units", help="rad (the humanoid's joint angles) or ticks."),
    lead: float = typer.Option(1.0, "--lead", help="Seconds to reach the first pose."),
    compliance: int = typer.Option(5, "--compliance", help="Compliance level 1-7 of every servo."),
    json_out: bool = typer.Option(False, "--json", help="Print JSON instead of text."),
) -> None:
    """Write a trajectory (poses with times) as .mtn pages that RoboPlus and the board play.

    One step a pose, times rounded to the board's 8 ms (each pose within 4 ms, no drift),
    gaps over 2.04 s split on the straight line, 7 steps a page, pages linked by next.
    Servos the trajectory does not name keep the ready pose.

    Example: bioloid motion record poses.csv --out mine.mtn --name Wave --units ticks
    """
    from bioloid.io import check_writable
    from bioloid.motions.mtn import read_mtn, write_mtn
    from bioloid.motions.record import read_trajectory, record_pages, recording_summary
    from bioloid.motions.stock import resolve

    check_writable(out)
    traj = read_trajectory(trajectory, units)
    q_to_ticks = None
    if units == "rad":
        from bioloid.robots import load_humanoid

        q_to_ticks = load_humanoid().q_to_ticks
    base = read_mtn(resolve(into)) if into else None
    rec = record_pages(
        traj,
        into=base,
        first=page,
        name=name,
        lead=lead,
        compliance=compliance,
        q_to_ticks=q_to_ticks,
    )
    write_mtn(rec.motion, out)
    data = recording_summary(rec, Path(out))
    if json_out:
        emit_json(data)
        return
    console.print(
        f"wrote {out}: pages {data['pages']} ({data['steps']} steps, {data['duration']:.3f} s; "
        f"poses within {1000 * data['max_time_error']:.1f} ms of their times)"
    )


def register(app: typer.Typer) -> None:
    """Add the ``motion`` group (show, play, record) to ``app``."""
    motion_app.command("show")(show)
    motion_app.command("record")(record)
    app.add_typer(motion_app, name="motion")
