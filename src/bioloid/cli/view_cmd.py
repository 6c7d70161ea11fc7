"""``bioloid view``: MuJoCo's interactive viewer on a robot model."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import typer

from bioloid.cli.common import console, emit_json
from bioloid.errors import InputError, RunFailed


def _model_xml(robot: str) -> tuple[str, str | None]:
    """The MJCF of a built-in robot or a chain TOML, and the keyframe to start from."""
    from bioloid.robots.mjcf import gymnast_mjcf, humanoid_mjcf

    if robot == "gymnast":
        return gymnast_mjcf(), "handstand"
    if robot == "humanoid":
        return humanoid_mjcf(), "stand"
    path = Path(robot)
    if path.suffix.lower() == ".toml":
        return gymnast_mjcf(str(path)), "handstand"
    raise InputError(
        f"unknown robot {robot!r}; expected gymnast, humanoid, a .mjcf/.xml file or a chain .toml"
    )


def _load(robot: str) -> tuple[Any, Any]:
    import mujoco

    path = Path(robot)
    key: str | None = None
    try:
        if path.suffix.lower() in (".xml", ".mjcf"):
            if not path.is_file():
                raise InputError(f"MJCF file {path} does not exist")
            model = mujoco.MjModel.from_xml_path(str(path))  # includes resolve beside it
        else:
            xml, key = _model_xml(robot)
            model = mujoco.MjModel.from_xml_string(xml)
    except InputError:
        raise
    except ValueError as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else "invalid MJCF"
        raise InputError(f"MuJoCo cannot load {robot!r}: {first}") from None
    data = mujoco.MjData(model)
    kid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, key) if key else -1
    if kid >= 0:
        mujoco.mj_resetDataKeyframe(model, data, kid)
    mujoco.mj_forward(model, data)
    return model, data


def _summary(robot: str, model: Any) -> dict[str, Any]:
    def names(kind: str, count: int) -> list[str]:
        return [getattr(model, kind)(i).name for i in range(count)]

    return {
        "robot": robot,
        "bodies": names("body", model.nbody)[1:],
        "joints": names("joint", model.njnt),
        "actuators": names("actuator", model.nu),
        "cameras": names("camera", model.ncam),
        "nq": int(model.nq),
        "nv": int(model.nv),
        "timestep": float(model.opt.timestep),
        "total_mass": float(sum(model.body_mass)),
    }


def has_display() -> bool:
    """Whether an interactive window can be opened (X11 or Wayland)."""
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def view(
    robot: str = typer.Argument(..., help="gymnast, humanoid, a .mjcf/.xml file or a chain .toml"),
    info: bool = typer.Option(
        False, "--info", help="Print the model's bodies, joints, actuators and cameras; no window."
    ),
    json_out: bool = typer.Option(False, "--json", help="With --info: print JSON."),
) -> None:
    """Open MuJoCo's interactive viewer on a robot (needs a display).

    The gymnast starts in the handstand, the humanoid standing. Without a display (no
    DISPLAY or WAYLAND_DISPLAY) the command explains so and exits with code 1; use
    `bioloid simulate handstand --video FILE.mp4` or `--html FILE.html` instead.

    Example: bioloid view gymnast --info --json
    """
    model, data = _load(robot)
    if info or json_out:
        summary = _summary(robot, model)
        if json_out:
            emit_json(summary)
            return
        for key in ("bodies", "joints", "actuators", "cameras"):
            console.print(f"{key}: {', '.join(summary[key]) or '(none)'}")
        console.print(
            f"nq = {summary['nq']}, nv = {summary['nv']}, "
            f"timestep = {summary['timestep']:g} s, "
            f"mass = {summary['total_mass']:.4f} kg"
        )
        return
    if not has_display():
        raise RunFailed(
            "no display to open the viewer on (DISPLAY and WAYLAND_DISPLAY are unset); "
            "use `bioloid simulate handstand --video FILE.mp4` or `--html FILE.html`"
        )
    import mujoco.viewer

    mujoco.viewer.launch(model, data)


def register(app: typer.Typer) -> None:
    """Add ``bioloid view`` to the command line."""
    app.command("view")(view)
