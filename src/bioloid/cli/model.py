"""``bioloid model``: show the robot data."""

from __future__ import annotations

from pathlib import Path

import typer

from bioloid.cli.common import console, emit_json, new_table
from bioloid.robots import load_chain_robot, load_humanoid


def show(
    robot: str = typer.Argument(..., help="gymnast, humanoid, or the path of a chain TOML file"),
    json_out: bool = typer.Option(False, "--json", help="Print JSON (values with units)."),
) -> None:
    """Show a robot's parameters, with units.

    Example: bioloid model show gymnast --json
    """
    if robot == "humanoid":
        h = load_humanoid()
        data = {
            "name": h.name,
            "description": h.description,
            "total_mass": {"value": h.total_mass, "unit": "kg"},
            "blocks": [
                {
                    "name": b.name,
                    "parent": b.parent,
                    "servo_id": b.servo_id,
                    "position": {"value": b.position.tolist(), "unit": "m"},
                    "mass": {"value": b.mass, "unit": "kg"},
                    "inertia": {"value": b.inertia.tolist(), "unit": "kg*m^2"},
                }
                for b in h.blocks
            ],
        }
        if json_out:
            emit_json(data)
            return
        t = new_table(
            f"{h.name}: {h.description}", ("block", "parent", "servo", "position (mm)", "mass (g)")
        )
        for b in h.blocks:
            t.add_row(
                b.name,
                b.parent or "",
                "" if b.servo_id is None else str(b.servo_id),
                ", ".join(f"{1000 * v:.2f}" for v in b.position),
                f"{1000 * b.mass:.1f}",
            )
        console.print(t)
        return
    r = load_chain_robot(robot)
    if json_out:
        emit_json(r.to_dict())
        return
    t = new_table(
        f"{r.name}: {r.description}",
        ("link", "joint", "l (mm)", "lc (mm)", "γ (°)", "ε (°)", "m (g)", "Izz (g·cm²)"),
        justify="right",
    )
    import math

    for lk in r.links:
        t.add_row(
            lk.name,
            lk.joint,
            f"{1000 * lk.length:.1f}",
            f"{1000 * lk.com_distance:.1f}",
            f"{math.degrees(lk.gamma):.2f}",
            f"{math.degrees(lk.epsilon):.2f}",
            f"{1000 * lk.mass:.1f}",
            f"{1e7 * lk.inertia[2, 2]:.1f}",
        )
    console.print(t)
    j = new_table("joints", ("joint", "actuated", "limits (°)", "friction (N·m·s/rad)", "servos"))
    for jt in r.joints:
        j.add_row(
            jt.name,
            "yes" if jt.actuated else "no",
            f"{math.degrees(jt.lower):.1f} … {math.degrees(jt.upper):.1f}",
            f"{jt.friction:g}",
            f"{jt.servos} {list(jt.servo_ids)}",
        )
    console.print(j)
    console.print(f"gravity: {r.gravity} m/s²")


def export(
    robot: str = typer.Argument(..., help="gymnast, humanoid, or the path of a chain TOML file"),
    fmt: str = typer.Option("mjcf", "--format", "-f", help="mjcf or urdf"),
    out: str = typer.Option(..., "--out", "-o", help="File to write (atomically)."),
    com: str = typer.Option(
        "real", "--com", help="Gymnast CoGs: real (Table 4.1) or axis (Table 5.1)."
    ),
    json_out: bool = typer.Option(False, "--json", help="Print what was written as JSON."),
) -> None:
    """Export a robot as MJCF (MuJoCo) or URDF, generated from the robot data.

    Example: bioloid model export gymnast --format mjcf -o gymnast.xml
    """
    from bioloid.errors import InputError
    from bioloid.io import atomic_write_text, check_writable
    from bioloid.robots import mjcf, urdf

    if fmt not in ("mjcf", "urdf"):
        raise InputError(f"--format must be mjcf or urdf, got {fmt!r}")
    if com not in ("real", "axis"):
        raise InputError(f"--com must be real or axis, got {com!r}")
    path = check_writable(Path(out))
    if robot == "humanoid":
        text = mjcf.humanoid_mjcf() if fmt == "mjcf" else urdf.humanoid_urdf()
    else:
        chain = load_chain_robot(robot)
        placement: mjcf.ComPlacement = "real" if com == "real" else "axis"
        text = (
            mjcf.gymnast_mjcf(chain, com=placement)
            if fmt == "mjcf"
            else urdf.gymnast_urdf(chain, com=placement)
        )
    atomic_write_text(path, text)
    if json_out:
        emit_json({"robot": robot, "format": fmt, "path": str(out), "bytes": len(text.encode())})
    else:
        console.print(f"wrote {out} ({fmt}, {len(text.encode())} bytes)")


def register(app: typer.Typer) -> None:
    """Add ``show`` and ``export`` to the ``model`` group (``app``)."""
    app.command("show")(show)
    app.command("export")(export)
