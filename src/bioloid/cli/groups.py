"""Command groups shared by several subsystems; each subsystem's ``*_cmd`` module adds to them."""

from __future__ import annotations

import typer

bus_app = typer.Typer(
    help="The Dynamixel Protocol 1.0 bus: serve virtual servos, scan, read, write.",
    no_args_is_help=True,
)
experiment_app = typer.Typer(
    help="Identification experiments through the bus (real or virtual servos).",
    no_args_is_help=True,
)
simulate_app = typer.Typer(
    help="Simulate the gymnast: the chapter-6 handstand suite, swing-up.", no_args_is_help=True
)
report_app = typer.Typer(help="Reports that reproduce the thesis.", no_args_is_help=True)
run_app = typer.Typer(
    help="Run a controller against a robot through the bus (virtual or real).", no_args_is_help=True
)
