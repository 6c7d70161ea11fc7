"""``bioloid simulate handstand|scenarios``: the chapter-6 suite on the command line.

Exit code 0 whenever the run completed, balanced or not: the outcome is data (``balanced``
in the JSON). Exit 2 for bad input, 1 for a simulation that could not be carried out.
"""

from __future__ import annotations

import inspect
from pathlib import Path
from typing import Annotated, Any

import typer

from bioloid.cli.common import check_controller_name, console, emit_json, floats, new_table
from bioloid.errors import InputError
from bioloid.io import check_writable

#: The options of ``simulate handstand`` a ``--config`` file may set, declared once: the
#: name (the flag is ``--name``, a switch ``--name/--no-name``), the kind of value it takes
#: in the file (:data:`bioloid.config.OptionType`) and the help. On the command line each is
#: a string, number or switch, ``None`` when not given.
HANDSTAND_OPTIONS: tuple[tuple[str, str, str], ...] = (
    ("scenario", "str", "Scenario (bioloid simulate scenarios); default dlqr-10ms."),
    ("duration", "float", "Simulated time (s); default 10."),
    ("seed", "int", "Seed of the sensor noise (default 0)."),
    ("controller", "str", "Controller: lqr, dlqr, …"),
    ("ts", "float", "Controller sample time (s)."),
    ("compensation", "numbers", "Angle compensation: none, hands, table or 'a1,a2,a3' (rad)."),
    ("deadzone", "float", "Servo dead zone, fraction of the speed range (thesis 0.1)."),
    ("friction", "bool", "Hand-bar friction 0.3 N·m·s/rad."),
    ("bar_friction", "float", "Hand-bar friction (N·m·s/rad); implies --friction."),
    ("encoder", "bool", "Quantised encoders (0.293°)."),
    ("gyro", "bool", "Quantised gyro (10 °/s)."),
    ("plant", "str", "Plant: planar or mujoco."),
    ("x0", "numbers", "Initial state 'q1-π/2,q2,q3,q̇1,q̇2,q̇3' (rad, rad/s)."),
    ("plot", "str", "Write the angles/rates/torques plot (.png/.pdf/.svg)."),
    ("out", "str", "Write the trajectory CSV (and a .json beside it)."),
    ("video", "str", "Render a video (.mp4/.gif)."),
    ("html", "str", "Write an interactive HTML animation."),
)
_SHORT = {"scenario": "-s"}

#: The options of ``simulate handstand`` a ``--config`` file may set: all but --config, --json.
CONFIG_OPTIONS = tuple(name for name, *_ in HANDSTAND_OPTIONS)
_OPTION_TYPES = {name: kind for name, kind, _ in HANDSTAND_OPTIONS}
# the type of each kind of value on the command line (a list of numbers: its text)
_CLI_TYPES: dict[str, type] = {"float": float, "int": int, "bool": bool, "str": str, "numbers": str}


def _flags(name: str, kind: str) -> list[str]:
    flag = "--" + name.replace("_", "-")
    flags = [f"{flag}/--no-{flag[2:]}" if kind == "bool" else flag]
    return [*flags, _SHORT[name]] if name in _SHORT else flags


def _handstand_signature() -> inspect.Signature:
    keyword = inspect.Parameter.KEYWORD_ONLY

    def option(name: str, kind: type, flags: list[str], text: str, default: Any = None) -> Any:
        typ = kind if default is not None else kind | None
        ann = Annotated[typ, typer.Option(*flags, help=text)]  # type: ignore[valid-type]
        return inspect.Parameter(name, keyword, annotation=ann, default=default)

    return inspect.Signature(
        [
            *(option(n, _CLI_TYPES[k], _flags(n, k), h) for n, k, h in HANDSTAND_OPTIONS),
            option("config", str, ["--config"], "TOML file with these options."),
            option("json_out", bool, ["--json"], "Print the outcome as JSON.", default=False),
        ]
    )


def _compensation(text: str) -> Any:
    if text in ("none", "hands", "table"):
        return text
    return floats(text, 3, "--compensation (none, hands, table or three angles in rad)")


def _run_handstand(opts: dict[str, Any], json_out: bool) -> None:
    from bioloid.studies.scenarios import get_scenario, run_scenario

    sc = get_scenario(str(opts.get("scenario") or "dlqr-10ms"))
    x0 = opts.get("x0")
    comp = opts.get("compensation")
    if opts.get("controller") is not None:
        check_controller_name(
            str(opts["controller"]), "unknown controller {name!r}; expected one of {names}"
        )
    sc = sc.replace(
        duration=opts.get("duration"),
        controller=opts.get("controller"),
        ts=opts.get("ts"),
        compensation=None
        if comp is None
        else (_compensation(comp) if isinstance(comp, str) else tuple(comp)),
        deadzone=opts.get("deadzone"),
        friction=True if opts.get("bar_friction") is not None else opts.get("friction"),
        bar_friction=opts.get("bar_friction"),
        encoder=opts.get("encoder"),
        gyro=opts.get("gyro"),
        plant=opts.get("plant"),
        x0=None if x0 is None else (floats(x0, 6, "--x0") if isinstance(x0, str) else tuple(x0)),
    )
    outputs = {k: opts.get(k) for k in ("plot", "out", "video", "html")}
    for path in outputs.values():
        if path is not None:
            check_writable(Path(path))
    if outputs["plot"] is not None:
        from bioloid.viz.plots import FIGURE_FORMATS

        if Path(outputs["plot"]).suffix.lower() not in FIGURE_FORMATS:
            raise InputError(
                f"--plot {outputs['plot']}: expected a file ending in {', '.join(FIGURE_FORMATS)}"
            )
    if outputs["video"] is not None:
        from bioloid.viz.video import check_video_path

        check_video_path(Path(outputs["video"]))
    if outputs["html"] is not None:
        from bioloid.viz.html import check_html_path

        check_html_path(Path(outputs["html"]))
    seed = opts.get("seed") or 0
    result = run_scenario(sc, seed=seed)
    traj, out = result.trajectory, result.outcome
    if outputs["out"] is not None:
        traj.to_csv(Path(outputs["out"]))
    if outputs["plot"] is not None:
        from bioloid.viz.trajectory_plot import plot_trajectory

        plot_trajectory(traj, Path(outputs["plot"]))
    if outputs["video"] is not None:
        from bioloid.viz.video import render_video

        render_video(traj, Path(outputs["video"]))
    if outputs["html"] is not None:
        from bioloid.viz.html import write_html

        write_html(traj, Path(outputs["html"]))
    data = {
        "scenario": sc.name,
        "figure": sc.figure,
        **out.to_dict(),
        "joints": [n for n, a in zip(traj.joint_names, traj.actuated, strict=True) if a],
        "thesis": {"balanced": sc.thesis_balanced, "outcome": sc.thesis_outcome},
        "config": sc.to_dict(),
        "seed": seed,
        "files": {k: v for k, v in outputs.items() if v is not None},
    }
    if outputs["out"] is not None:
        # the results beside the trajectory, with the configuration, version and seed
        from bioloid.config import write_run_record

        record = Path(outputs["out"]).with_suffix(".record.json")
        data["files"]["record"] = str(record)
        write_run_record(record, {**opts, "scenario_config": sc.to_dict()}, seed, data)
    if json_out:
        emit_json(data)
        return
    t = new_table(f"{sc.name} (thesis Fig. {sc.figure}): {sc.title}", ("quantity", "value"))
    t.add_row("outcome", out.reason)
    t.add_row("balanced", "yes" if out.balanced else "no")
    t.add_row("peak torque (N·m)", ", ".join(f"{v:.3f}" for v in out.peak_torque))
    t.add_row("RMS torque (N·m)", ", ".join(f"{v:.3f}" for v in out.rms_torque))
    t.add_row("final error (rad)", f"{out.final_error:.4f}")
    t.add_row("thesis", f"{'balances' if sc.thesis_balanced else 'fails'}: {sc.thesis_outcome}")
    console.print(t)


def handstand(**given: Any) -> None:
    """Run a chapter-6 handstand scenario; report whether the gymnast stays up.

    Exit code 0 when the run completed, whether it balanced or not.

    Example: bioloid simulate handstand --scenario dlqr-10ms --plot fig64a.png --json
    """
    opts: dict[str, Any] = {k: given[k] for k in CONFIG_OPTIONS}  # None: not given
    config = given["config"]
    if config is not None:
        from bioloid.config import load_config

        for k, v in load_config(
            Path(config), CONFIG_OPTIONS, section="simulate", types=_OPTION_TYPES
        ).items():
            if opts.get(k) is None:
                opts[k] = v
    _run_handstand(opts, given["json_out"])


handstand.__signature__ = _handstand_signature()  # type: ignore[attr-defined]


def register(app: typer.Typer) -> None:
    """Add ``simulate handstand`` and ``simulate scenarios`` to the ``simulate`` group."""
    app.command("handstand")(handstand)

    @app.command("scenarios")
    def scenarios(json_out: bool = typer.Option(False, "--json", help="Print JSON.")) -> None:
        """List the chapter-6 scenarios and what the thesis reports for each.

        Example: bioloid simulate scenarios --json
        """
        from bioloid.studies.scenarios import SCENARIOS

        if json_out:
            emit_json([s.to_dict() for s in SCENARIOS.values()])
            return
        t = new_table("chapter-6 scenarios", ("name", "figure", "setup", "thesis"))
        for s in SCENARIOS.values():
            t.add_row(
                s.name,
                s.figure,
                s.title,
                f"{'balances' if s.thesis_balanced else 'fails'}: {s.thesis_outcome}",
            )
        console.print(t)
