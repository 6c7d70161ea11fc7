"""``bioloid run walk``: a walking controller through the bus (Dynamixel at 1 Mbps, or the CM-5's
pose exchange at 57600 baud).

Exit codes: 0 the run lasted its duration (the servos hold the last pose); 1 it stopped early
(a lost reply, error bits, a corrupt answer, SIGTERM: torque disabled, the reason in the log
and on stderr); 130 stopped by Ctrl-C (SIGINT, torque disabled too); 2 bad input.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import typer

from bioloid.cli.common import emit_json
from bioloid.cli.run_cmd import (
    BOARD_ID,
    JSON_OUT,
    LATENCY,
    LOG,
    PORT,
    RETRIES,
    _exit_if_interrupted,
    _print_report,
)
from bioloid.control.base import controller_name
from bioloid.control.body import PoseController
from bioloid.errors import InputError, RunFailed
from bioloid.locomotion.footsteps import VelocityCommand

WalkFactory = Callable[[VelocityCommand, float, float], PoseController]
"""Builds the walk's controller from the command, the run's duration (s) and ``ts`` (s)."""


def open_loop_walk(command: VelocityCommand, duration: float, ts: float) -> PoseController:
    """The open-loop baseline: the walk pattern of ``command`` played as goals."""
    from bioloid.locomotion.player import PatternPlayer

    return PatternPlayer.from_command(command, duration, ts)


def closed_loop_walk(command: VelocityCommand, duration: float, ts: float) -> PoseController:
    """The closed-loop walk (:class:`~bioloid.locomotion.walker.WalkController`, the gait
    :data:`~bioloid.locomotion.walker.WALK_GAIT` at the loop's ``ts``), planned for as many
    steps as fit in ``duration``: what ``bioloid simulate walk --duration`` runs."""
    from bioloid.locomotion.walker import WalkController

    return WalkController.planned(command, duration=duration, ts=ts)


WALK_CONTROLLER: WalkFactory = closed_loop_walk
"""The controller ``bioloid run walk`` runs (``open_loop_walk`` is the open-loop baseline)."""

LINKS = ("dxl", "cm5")
LINK = typer.Option(
    "dxl", "--link", help="dxl (the servos' 1 Mbps bus) or cm5 (the CM-5's pose exchange)."
)
WALK_BAUD = typer.Option(None, "--baud", help="Line speed (bit/s; default 1000000, cm5 57600).")
WALK_RATE = typer.Option(None, "--rate", help="Loop rate (Hz; default 100, cm5 50).")
AHEAD = typer.Option(
    1,
    "--ahead",
    help="cm5: pose requests in flight (2: the controller a sample behind, the longer frame's "
    "rate instead of the round trip's).",
)
EXCHANGE = typer.Option(
    "pose10",
    "--exchange",
    help="cm5: the frame, pose10 (10-bit words packed: 27 + 33 bytes, 96 Hz waiting for each "
    "answer) or pose (2-byte words: 40 + 50 bytes, 64 Hz).",
)
CM5_FRAMES = ("pose", "pose10")
"""The CM-5 link's frames: ``pose`` (2-byte words, 40 + 50 bytes a cycle) and ``pose10``
(10-bit words packed, 27 + 33 bytes): :mod:`bioloid.bus.cm5pose`."""


def _check(link: str, rate: float, duration: float, baud: int, board_id: int) -> None:
    if link not in LINKS:
        raise InputError(f"--link {link!r}: expected dxl or cm5")
    if not (math.isfinite(rate) and rate > 0):
        raise InputError(f"--rate {rate!r}: expected a positive loop rate in Hz")
    if not (math.isfinite(duration) and duration > 0):
        raise InputError(f"--duration {duration!r}: expected a positive number of seconds")
    if baud <= 0:
        raise InputError(f"--baud {baud!r}: expected a positive bit rate")
    if not 0 <= board_id <= 253:
        raise InputError(f"--board-id {board_id!r}: expected an id in 0..253")


def register(app: typer.Typer) -> None:
    """Add ``run walk`` to the ``run`` group (``app``)."""

    @app.command("walk")
    def walk(
        port: str = PORT,
        vx: float = typer.Option(0.2, "--vx", help="Forward speed (m/s)."),
        vy: float = typer.Option(0.0, "--vy", help="Leftward speed (m/s)."),
        yaw_rate: float = typer.Option(0.0, "--yaw-rate", help="Turn rate (°/s, to the left)."),
        duration: float = typer.Option(10.0, "--duration", help="Run time (s)."),
        link: str = LINK,
        baud: int | None = WALK_BAUD,
        rate: float | None = WALK_RATE,
        ahead: int = AHEAD,
        exchange: str = EXCHANGE,
        lockstep: bool = typer.Option(
            False,
            "--lockstep",
            help="Cycles back to back, for a --clock lockstep server (no wall-clock pacing).",
        ),
        log: str | None = LOG,
        retries: int = RETRIES,
        latency: float = LATENCY,
        board_id: int = BOARD_ID,
        json_out: bool = JSON_OUT,
    ) -> None:
        """Walk the humanoid through the bus, against a virtual or a real robot.

        Each cycle measures the 18 positions and the torso's IMU, computes the walk's 18
        goals and writes them: on the 1 Mbps bus (--link dxl: 18 READs, an IMU READ, one SYNC
        WRITE) or through the CM-5 at 57600 baud (--link cm5: one pose request and its
        answer). The controller is the closed-loop walk of `bioloid simulate walk` (the
        gait at the loop's rate). Any failure, SIGTERM or Ctrl-C disables torque.
        Exit 0: ran its duration; 1: stopped early; 130: Ctrl-C.

        Example: bioloid run walk --port /tmp/bioloid-bus --vx 0.2 --duration 10 --log run.csv

        Example: bioloid run walk --port /tmp/cm5 --link cm5 --json (the server:
        bioloid bus serve --robot humanoid --physics mujoco --mode cm5 --exchange pose
        --realtime --pty /tmp/cm5)
        """
        from bioloid.bus import Bus, SerialTransport
        from bioloid.bus.cm5pose import CM5PoseClient
        from bioloid.io import check_writable
        from bioloid.robots import load_humanoid
        from bioloid.run.body import BodyLink, BodyRunner, CM5Link, DynamixelLink

        line = baud if baud is not None else (57600 if link == "cm5" else 1_000_000)
        hz = rate if rate is not None else (50.0 if link == "cm5" else 100.0)
        _check(link, hz, duration, line, board_id)
        if ahead not in (1, 2) or (ahead != 1 and link != "cm5"):
            raise InputError(f"--ahead {ahead!r}: expected 1, or 2 with --link cm5")
        if exchange not in CM5_FRAMES:
            raise InputError(f"--exchange {exchange!r}: expected pose10 or pose (--link cm5)")
        command = VelocityCommand(vx, vy, math.radians(yaw_rate))
        ctrl = WALK_CONTROLLER(command, duration, 1.0 / hz)
        if log is not None:
            check_writable(Path(log))
        robot = load_humanoid()
        transport = SerialTransport(port, line)
        try:
            body: BodyLink
            if link == "cm5":
                client = CM5PoseClient(
                    transport,
                    len(robot.servo_ids),
                    baud=line,
                    latency=latency,
                    packed=exchange == "pose10",
                )
                body = CM5Link(client, ahead)
            else:
                bus = Bus(transport, baud=line, retries=retries, latency=latency)
                body = DynamixelLink(bus, robot.servo_ids, board_id)
            runner = BodyRunner(body, ctrl, robot, pace=not lockstep)
            rep = runner.run(duration, log)
        finally:
            transport.close()
        name = controller_name(ctrl)
        if json_out:
            emit_json(
                {
                    "port": port,
                    "controller": name,
                    "command": {"vx": vx, "vy": vy, "yaw_rate_deg_s": yaw_rate},
                    "rate": hz,
                    "baud": line,
                    **rep.to_dict(),
                }
            )
        else:
            _print_report(rep, hz, f"{name} over {link} at {line} baud: ")
        _exit_if_interrupted(rep)
        if not rep.ok:
            raise RunFailed(f"walk stopped: {rep.reason} (torque off: {rep.torque_off})")
