"""``bioloid run handstand``: the handstand controller through the bus; the physics server.

Exit codes: 0 the run lasted its duration; 1 it stopped early (fall, lost reply, error bits,
SIGTERM: torque disabled, the reason in the log and on stderr); 130 stopped by Ctrl-C
(SIGINT, torque disabled too); 2 bad input.
"""

from __future__ import annotations

import inspect
import math
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import typer

from bioloid.cli import groups
from bioloid.cli.common import console, emit_json
from bioloid.errors import InputError, RunFailed


def _floats(text: str, n: int, what: str) -> tuple[float, ...]:
    try:
        vals = tuple(float(v) for v in text.replace(" ", "").split(","))
    except ValueError:
        raise InputError(f"{what} must be {n} comma-separated numbers, got {text!r}") from None
    if len(vals) != n or not all(math.isfinite(v) for v in vals):
        raise InputError(f"{what} must be {n} comma-separated finite numbers, got {text!r}")
    return vals


def physics_bus(
    robot_name: str,
    physics: str,
    clock: str,
    *,
    period: float = 0.01,
    x0: str | None = None,
    deadzone: float = 0.0,
    friction: bool = False,
    voltage: float = 10.0,
    record: str | None = None,
) -> tuple[Callable[[], Any], Callable[[], None], str]:
    """The virtual gymnast behind ``bioloid bus serve --physics``.

    Returns the endpoint factory for :class:`~bioloid.bus.BusServer`, a function to call
    when the server stops (writes ``record``), and a one-line description.
    """
    from bioloid.bus.physics import world_csv
    from bioloid.io import atomic_write_text, check_writable
    from bioloid.simulation.busloop import virtual_gymnast
    from bioloid.simulation.scenarios import DEFAULT_X0

    if robot_name != "gymnast":
        raise InputError(f"--physics needs --robot gymnast, got --robot {robot_name!r}")
    if record is not None:
        check_writable(Path(record))
    vg = virtual_gymnast(
        physics,  # type: ignore[arg-type]
        clock,  # type: ignore[arg-type]
        period=period,
        x0=_floats(x0, 6, "--x0") if x0 is not None else DEFAULT_X0,
        deadzone=deadzone,
        friction=friction,
        voltage=voltage,
    )
    world = vg.world

    def make() -> Any:
        return vg.endpoint()

    def on_stop() -> None:
        if record is not None:
            atomic_write_text(Path(record), world_csv(world))

    ids = ", ".join(str(s.id) for s in world.servos)
    what = (
        f"the gymnast on {physics} physics ({clock} clock"
        + (f", {1e3 * period:g} ms a SYNC WRITE" if clock == "lockstep" else "")
        + f", dead zone {deadzone:g}, bar friction {'on' if friction else 'off'}): "
        f"AX-12 ids {ids}, sensor board id {world.board.id}"
    )
    return make, on_stop, what


def register(app: typer.Typer) -> None:
    """Add ``run handstand`` to :data:`bioloid.cli.groups.run_app`."""

    @groups.run_app.command("handstand")
    def handstand(
        port: str = typer.Option(
            ..., "--port", help="Serial port, pty path or socket://host:port."
        ),
        rate: float = typer.Option(100.0, "--rate", help="Loop rate (Hz); the controller's 1/ts."),
        controller: str = typer.Option("dlqr", "--controller", help="Controller: lqr, dlqr, …"),
        compensation: str = typer.Option(
            "table",
            "--compensation",
            help="Angle compensation (if the controller takes one): none, hands, table, 'a,b,c'.",
        ),
        duration: float = typer.Option(10.0, "--duration", help="Run time (s)."),
        log: str | None = typer.Option(None, "--log", help="Write the per-cycle CSV log here."),
        baud: int = typer.Option(1_000_000, "--baud", help="Line speed (bit/s)."),
        retries: int = typer.Option(2, "--retries", help="Retries of a lost or corrupt reply."),
        latency: float = typer.Option(
            0.02, "--latency", help="Timeout allowance for the adapter and the OS (s)."
        ),
        board_id: int = typer.Option(100, "--board-id", help="The sensor board's (gyro's) id."),
        hands: str = typer.Option(
            "board",
            "--hands",
            help="q1 from the board's angle channel (board) or integrated from the gyro (gyro).",
        ),
        hands_start: float = typer.Option(
            0.08, "--hands-start", help="--hands gyro: q1 − π/2 at the start (rad)."
        ),
        pace: bool = typer.Option(
            True,
            "--pace/--no-pace",
            help="Keep the rate by the wall clock; --no-pace for a lockstep virtual bus.",
        ),
        json_out: bool = typer.Option(False, "--json", help="Print the report as JSON."),
    ) -> None:
        """Run the handstand controller through the bus against a virtual or a real gymnast.

        Each cycle reads every servo and the gyro board, estimates the state as the simulator
        does, computes the torques, sends them as wheel-mode speeds (eq. 3.3) in one SYNC
        WRITE and logs the cycle. Any failure, SIGTERM or Ctrl-C disables torque on every
        servo. Exit 0: ran its duration; 1: stopped early; 130: Ctrl-C.

        Example: bioloid run handstand --port /tmp/bioloid-bus --duration 10 --log run.csv --json
        """
        from bioloid.bus import Bus, SerialTransport
        from bioloid.control.registry import CONTROLLERS, make_controller
        from bioloid.robots import load_chain_robot
        from bioloid.simulation.busloop import HandstandRunner

        if not (math.isfinite(rate) and rate > 0):
            raise InputError(f"--rate {rate!r}: expected a positive loop rate in Hz")
        if not (math.isfinite(duration) and duration > 0):
            raise InputError(f"--duration {duration!r}: expected a positive number of seconds")
        if not 0 <= board_id <= 253:
            raise InputError(f"--board-id {board_id!r}: expected an id in 0..253")
        if hands not in ("board", "gyro"):
            raise InputError(f"--hands {hands!r}: expected board or gyro")
        if controller not in CONTROLLERS:
            raise InputError(f"--controller {controller!r}: expected one of {sorted(CONTROLLERS)}")
        robot = load_chain_robot("gymnast")
        options: dict[str, Any] = {"ts": 1.0 / rate}
        if "compensation" in inspect.signature(CONTROLLERS[controller]).parameters:
            comp: Any = compensation
            if compensation not in ("none", "hands", "table"):
                comp = _floats(compensation, 3, "--compensation")
            options["compensation"] = comp
        ctrl = make_controller(controller, robot, **options)
        if log is not None:
            from bioloid.io import check_writable

            check_writable(Path(log))
        bus = Bus(SerialTransport(port, baud), baud=baud, retries=retries, latency=latency)
        try:
            runner = HandstandRunner(
                bus,
                ctrl,
                robot,
                rate=rate,
                board_id=board_id,
                pace=pace,
                hands="gyro" if hands == "gyro" else "board",
                hands_start=math.pi / 2 + hands_start,
            )
            rep = runner.run(duration, log)
        finally:
            bus.close()
        if json_out:
            emit_json({"port": port, "controller": controller, "rate": rate, **rep.to_dict()})
        else:
            lp = rep.loop
            console.print(f"{rep.stop}: {rep.reason}; torque off: {rep.torque_off}")
            if lp is not None:
                console.print(
                    f"{lp.cycles} cycles at {lp.rate:.2f} Hz (asked {rate:g}); period p50 "
                    f"{1e3 * lp.period_p50:.3f} ms p99 {1e3 * lp.period_p99:.3f} ms; jitter "
                    f"p50 {1e3 * lp.jitter_p50:.3f} ms p99 {1e3 * lp.jitter_p99:.3f} ms; "
                    f"round trip p50 {1e3 * lp.latency_p50:.3f} ms p99 "
                    f"{1e3 * lp.latency_p99:.3f} ms"
                )
        if rep.stop == "sigint":
            print(f"interrupted: {rep.reason}; torque off: {rep.torque_off}", file=sys.stderr)
            raise typer.Exit(130)
        if not rep.ok:
            raise RunFailed(f"handstand stopped: {rep.reason} (torque off: {rep.torque_off})")
