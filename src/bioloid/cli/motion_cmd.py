"""``bioloid motion``: RoboPlus Motion (``.mtn``) files: show, play, record.

A self-contained command module: :func:`register` adds the ``motion`` group to the app.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import typer
from rich.table import Table

from bioloid.cli.common import console, emit_json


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


def _video(frames: list[Any], plant: Any, every: int, path: str, page: str) -> None:
    import numpy as np

    from bioloid.motions.playback import BOARD_TICK
    from bioloid.robots.humanoid_mjcf import humanoid_mjcf
    from bioloid.simulation.trajectory import Trajectory
    from bioloid.viz.video import render_video

    n = len(frames)
    names = tuple(plant.robot.by_id(i).name for i in plant.ids)
    zeros = np.zeros((n, len(names)))
    traj = Trajectory(
        t=np.arange(1, n + 1, dtype=np.float64) * (every * BOARD_TICK),
        q=zeros,
        qd=zeros,
        u=zeros,
        u_cmd=zeros,
        joint_names=names,
        actuated=(True,) * len(names),
        qpos=np.array(frames),
        robot="humanoid",
        meta={"scenario": f"motion {page}"},
    )
    render_video(traj, path, mjcf=humanoid_mjcf(plant.robot, timestep=plant.h))


def _play_on_port(
    motion: Any, page: str, port: str, baud: int, clock: str, duration: float | None, js: bool
) -> None:
    from dataclasses import asdict

    from bioloid.bus.client import Bus
    from bioloid.errors import InputError
    from bioloid.motions.busplay import play_on_bus

    if clock not in ("realtime", "lockstep"):
        raise InputError(f"--clock must be 'realtime' or 'lockstep', got {clock!r}")
    with Bus.open(port, baud) as bus:
        out = play_on_bus(bus, motion, page, duration=duration, realtime=clock == "realtime")
    data = asdict(out)
    data["final_goals"] = {str(k): v for k, v in out.final_goals.items()}
    if js:
        emit_json(data)
        return
    console.print(
        f"page {out.page} (pages {out.pages_played}) on {port}: {out.sync_writes} SYNC WRITEs "
        f"({out.compliance_writes} with the compliance) in {out.duration:.3f} s, "
        f"{out.late_ticks} ticks late (worst {1000 * out.max_late:.1f} ms)"
    )


def play(
    file: str = typer.Argument(..., help="The .mtn file, or 'bioloid' for our packaged pages."),
    page: str = typer.Option(..., "--page", help="The page to play: its number or its name."),
    start: str = typer.Option(
        "standing", "--from", help="standing (ready pose), prone (face down) or supine (face up)."
    ),
    duration: float | None = typer.Option(
        None, "--duration", help="Simulated seconds (default: the page chain's time + 1 s)."
    ),
    plant: str = typer.Option("mujoco", "--plant", help="The simulated humanoid: mujoco."),
    video: str | None = typer.Option(None, "--video", help="Write a video (.mp4 or .gif)."),
    html: str | None = typer.Option(None, "--html", help="Write a 3D web page of the run."),
    port: str | None = typer.Option(
        None, "--port", help="Play through the bus: a serial port, pty or socket://HOST:PORT."
    ),
    baud: int = typer.Option(1_000_000, "--baud", help="With --port: the line speed."),
    clock: str = typer.Option(
        "realtime", "--clock", help="With --port: realtime (8 ms a tick) or lockstep (no wait)."
    ),
    json_out: bool = typer.Option(False, "--json", help="Print JSON instead of text."),
) -> None:
    """Play a page (and the pages it links to) as the CM-5/CM-510 board does.

    On the simulated humanoid: the board's 8 ms interpolation, the speed rate, the page's
    compliance written to each servo first, repeats and next links; the JSON says whether
    the robot fell and how it moved. With --port the same goals go through the bus to
    real or virtual servos: one SYNC WRITE of the 18 goals a board tick, the page's
    compliance in the first (the JSON then counts the packets).

    Example: bioloid motion play bioloid --page Bow --json
    """
    from bioloid.errors import InputError
    from bioloid.motions.mtn import read_mtn
    from bioloid.motions.stock import resolve

    motion = read_mtn(resolve(file))
    if port is not None:
        _play_on_port(motion, page, port, baud, clock, duration, json_out)
        return
    if plant != "mujoco":
        raise InputError(f"--plant must be 'mujoco' (the humanoid's), got {plant!r}")
    if html is not None:
        from bioloid.viz.html import check_html_path

        check_html_path(html)
    if video is not None:
        from bioloid.viz.video import check_video_path

        check_video_path(video)
    from bioloid.simulation.humanoid import HumanoidPlant
    from bioloid.simulation.motionplay import STARTS, play_on_humanoid

    if start not in STARTS:
        raise InputError(f"--from must be one of {', '.join(STARTS)}, got {start!r}")
    body = HumanoidPlant(start=start)  # type: ignore[arg-type]
    frames: list[Any] | None = [] if (video or html) else None
    outcome = play_on_humanoid(
        motion, page, start=start, duration=duration, plant=body, qpos=frames, reset=False
    )
    if video is not None and frames is not None:
        _video(frames, body, 4, video, page)
    if html is not None and frames is not None:
        from bioloid.motions.playback import BOARD_TICK
        from bioloid.viz.humanoid_page import write_humanoid_html

        times = [(k + 1) * 4 * BOARD_TICK for k in range(len(frames))]
        write_humanoid_html(body.model, frames, times, html, title=f"bioloid motion {page}")
    data = outcome.to_json()
    if json_out:
        emit_json(data)
        return
    fell = f"fell at {data['fell_at']:.2f} s" if data["fell"] else "did not fall"
    console.print(
        f"page {data['page']} (pages {data['pages_played']}) from {start}: {fell}; tilt max "
        f"{data['torso_tilt_max_deg']:.1f}°, final {data['final_tilt_deg']:.1f}°, height "
        f"{data['final_height']:.3f} m, moved {data['displacement'][0]:+.3f} "
        f"{data['displacement'][1]:+.3f} m, turned {data['heading_change_deg']:+.1f}° in "
        f"{data['duration']:.2f} s"
    )


def register(app: typer.Typer) -> None:
    """Add the ``motion`` commands (show, play, record) to ``app`` (the ``motion`` group)."""
    app.command("show")(show)
    app.command("play")(play)
    app.command("record")(record)
