"""Entry point of the ``bioloid`` command line.

Exit codes: 0 success, 1 the run failed (it ran but did not reach its goal, or a bus or
simulation failure), 2 bad input (a value, a file, an option). Errors print one line.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable
from typing import Any

# MuJoCo picks its offscreen OpenGL back-end once, when first imported (by a plant, the
# renderer, the viewer): headless EGL unless the user chose one.
os.environ.setdefault("MUJOCO_GL", "egl")

import click
import typer

from bioloid import __version__
from bioloid.cli import (
    analysis,
    bus_cmd,
    experiment_cmd,
    identify_cmd,
    model,
    motion_cmd,
    report_cmd,
    robustness_cmd,
    run_cmd,
    run_walk_cmd,
    simulate_cmd,
    swingup_cmd,
    view_cmd,
    walk_cmd,
)
from bioloid.errors import BioloidError, InputError

#: A command module's ``register(app)``: it adds its commands to the app it is given.
Register = Callable[[typer.Typer], None]

app = typer.Typer(
    name="bioloid",
    help="bioloid: the digital twin of the ROBOTIS Bioloid humanoid (servos, bus, body, control).",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=False,
)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"bioloid {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: bool = typer.Option(
        False, "--version", callback=_version, is_eager=True, help="Print the version and exit."
    ),
) -> None:
    """bioloid: model, identify, simulate and control the Bioloid humanoid."""


#: The commands of ``bioloid`` itself, in the order ``bioloid --help`` lists them.
COMMANDS: tuple[Register, ...] = (
    analysis.register,  # linearize, lqr
    identify_cmd.register,  # identify
    view_cmd.register,  # view
    robustness_cmd.register,  # robustness, recovery
)

#: The command groups: (name, help, the modules that add commands to the group).
GROUPS: tuple[tuple[str, str, tuple[Register, ...]], ...] = (
    ("model", "Robot models: show the parameters, export MJCF/URDF.", (model.register,)),
    (
        "bus",
        "The Dynamixel Protocol 1.0 bus: serve virtual servos, scan, read, write.",
        (bus_cmd.register,),
    ),
    (
        "experiment",
        "Identification experiments through the bus (real or virtual servos).",
        (experiment_cmd.register,),
    ),
    (
        "simulate",
        "Simulate the gymnast (the chapter-6 handstand suite, swing-up) and the humanoid's walk.",
        (simulate_cmd.register, swingup_cmd.register, walk_cmd.register),
    ),
    ("report", "Reports that reproduce the thesis.", (report_cmd.register,)),
    (
        "motion",
        "RoboPlus Motion (.mtn) pages: show a file, play a page, record one.",
        (motion_cmd.register,),
    ),
    (
        "run",
        "Run a controller against a robot through the bus (virtual or real).",
        (run_cmd.register, run_walk_cmd.register),
    ),
)

for _register in COMMANDS:
    _register(app)
for _name, _help, _registers in GROUPS:
    _group = typer.Typer(help=_help, no_args_is_help=True)
    for _register in _registers:
        _register(_group)
    app.add_typer(_group, name=_name)


# typer >= 0.20 raises the errors of its own copy of click (typer._click), not click's
_CLICK_ERRORS: tuple[Any, ...] = tuple(
    {click.ClickException, getattr(typer, "_click", click).ClickException}
)


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code."""
    command = typer.main.get_command(app)
    try:
        rv = command.main(args=argv, prog_name="bioloid", standalone_mode=False)
    except (click.exceptions.Exit, typer.Exit) as exc:
        return int(exc.exit_code)
    except _CLICK_ERRORS as exc:  # usage errors: one line, exit code 2
        exc.show()
        return 2
    except (click.exceptions.Abort, typer.Abort):
        print("aborted", file=sys.stderr)
        return 130
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except BioloidError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    except OSError as exc:
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    if rv == 130:  # typer turns a KeyboardInterrupt into exit code 130, silently
        workers = sys.modules.get("bioloid.simulation.workers")
        signum = workers.last_stop() if workers is not None else None
        if workers is not None and signum is not None:  # a pool stopped by SIGINT/SIGTERM
            workers.ignore_until_exit()  # a second signal now changes nothing
            print("interrupted" if signum == 2 else f"stopped (signal {signum})", file=sys.stderr)
            return 128 + int(signum)
    return rv if isinstance(rv, int) else 0


if __name__ == "__main__":
    sys.exit(main())
