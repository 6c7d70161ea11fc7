"""``bioloid simulate walk``: the closed-loop walk on the humanoid twin (issue 28).

Exit code 0 whenever the run completed, fallen or not: the outcome is data (``walked`` in the
JSON). Exit 2 for bad input.
"""

from __future__ import annotations

import math
from typing import Annotated

import typer

from bioloid.cli.common import console, emit_json, new_table
from bioloid.errors import InputError


def walk(
    vx: Annotated[float, typer.Option("--vx", help="Forward speed (m/s).")] = 0.0,
    vy: Annotated[float, typer.Option("--vy", help="Speed to the left (m/s).")] = 0.0,
    yaw_rate: Annotated[
        float, typer.Option("--yaw-rate", help="Turn rate (deg/s, to the left).")
    ] = 0.0,
    distance: Annotated[
        float | None, typer.Option("--distance", help="Walk this far along the command (m).")
    ] = None,
    duration: Annotated[
        float | None, typer.Option("--duration", help="Walk for this long (s).")
    ] = None,
    terrain: Annotated[
        str, typer.Option("--terrain", help="flat, slope:DEG, step:M or rough:M.")
    ] = "flat",
    push: Annotated[
        list[str] | None,
        typer.Option("--push", help="A push on the torso T:FX,FY,FZ:DT (s, N world, s)."),
    ] = None,
    seed: Annotated[int, typer.Option("--seed", help="Sensor noise and rough-ground seed.")] = 0,
    ts: Annotated[
        float, typer.Option("--ts", help="Controller sample time (s): 0.01 (100 Hz), 0.02.")
    ] = 0.01,
    json_out: Annotated[bool, typer.Option("--json", help="Print the outcome as JSON.")] = False,
    plot: Annotated[
        str | None, typer.Option("--plot", help="Write the walk's plot (.png/.pdf/.svg).")
    ] = None,
    video: Annotated[
        str | None, typer.Option("--video", help="Render a video (.mp4/.gif) with footsteps/ZMP.")
    ] = None,
    html: Annotated[
        str | None, typer.Option("--html", help="Write a 3D web page of the walk.")
    ] = None,
) -> None:
    """Walk the humanoid twin (AX-12 models, quantised IMU) closed loop; measure the walk.

    The robot starts facing +x. Without --distance or --duration it walks 10 s.

    Example: bioloid simulate walk --vx 0.2 --distance 2 --json
    """
    from bioloid.locomotion.footsteps import VelocityCommand
    from bioloid.simulation.terrain import Push, parse_terrain
    from bioloid.simulation.walk import simulate_walk

    if distance is not None and duration is not None:
        raise InputError("give --distance or --duration, not both")
    if distance is None and duration is None:
        duration = 10.0
    pushes = [Push.parse(p) for p in (push or [])]
    ter = parse_terrain(terrain)
    if plot is not None:
        from bioloid.viz.figure import FIGURE_FORMATS, check_format

        check_format(plot, FIGURE_FORMATS, "figure")
    if video is not None:
        from bioloid.viz.video import check_video_path

        check_video_path(video)
    if html is not None:
        from bioloid.viz.html import check_html_path

        check_html_path(html)
    command = VelocityCommand(vx=vx, vy=vy, yaw_rate=math.radians(yaw_rate))
    out = simulate_walk(
        command, distance=distance, duration=duration, terrain=ter, pushes=pushes, seed=seed,
        ts=ts, record=bool(plot or video or html),
    )  # fmt: skip
    title = f"walk vx {vx:g} vy {vy:g} yaw {yaw_rate:g}°/s on {ter.spec}"
    if out.record is not None:
        if plot is not None:
            from bioloid.viz.walk_plot import write_walk_plot

            write_walk_plot(out.record, plot, title)
        if video is not None:
            from bioloid.viz.walk_plot import walk_video

            walk_video(out.record, video, title=title)
        if html is not None:
            import mujoco

            from bioloid.viz.humanoid_page import write_humanoid_html

            model = mujoco.MjModel.from_xml_string(out.record.mjcf)
            step = max(1, round(0.04 / (out.record.t[1] - out.record.t[0])))
            write_humanoid_html(
                model, list(out.record.qpos[::step]), list(out.record.t[::step]), html,
                title=f"bioloid {title}",
            )  # fmt: skip
    if json_out:
        emit_json(out.to_json())
        return
    t = new_table(title, ("measure", "value"))
    t.add_row("walked", "yes" if out.walked else f"fell at {out.fell_at:.2f} s")
    t.add_row("distance (m)", f"{out.distance:.3f}")
    t.add_row("mean speed (m/s)", f"{out.mean_speed:.3f}")
    t.add_row("lateral drift (m)", f"{out.lateral_drift:+.3f}")
    t.add_row("heading error (deg)", f"{out.heading_error_deg:+.1f}")
    t.add_row("ZMP margin min (m)", f"{out.zmp_margin_min:+.4f}")
    t.add_row("foot slip (m)", f"{out.foot_slip:.3f}")
    t.add_row("peak torque (N·m)", f"{max(out.peak_torque.values()):.2f}")
    t.add_row("saturation", f"{out.saturation:.3f}")
    t.add_row("duration (s)", f"{out.duration:.2f}")
    console.print(t)


def register(app: typer.Typer) -> None:
    """Add ``simulate walk`` to the ``simulate`` group."""
    app.command("walk")(walk)
