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
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import typer

from bioloid.cli.common import check_controller_name, console, emit_json, floats, option_groups
from bioloid.errors import InputError, RunFailed

if TYPE_CHECKING:
    from bioloid.bus import Bus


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
    from bioloid.run import virtual_gymnast
    from bioloid.studies.scenarios import DEFAULT_X0

    if robot_name != "gymnast":
        raise InputError(f"--physics needs --robot gymnast, got --robot {robot_name!r}")
    if record is not None:
        check_writable(Path(record))
    if x0 == "hanging":
        from bioloid.robots import load_chain_robot
        from bioloid.simulation.plants import make_plant
        from bioloid.studies.hangtest import hanging_x0

        start: Any = hanging_x0(make_plant("planar", load_chain_robot("gymnast"), com="real"))
    else:
        start = floats(x0, 6, "--x0") if x0 is not None else DEFAULT_X0
    vg = virtual_gymnast(
        physics,  # type: ignore[arg-type]
        clock,  # type: ignore[arg-type]
        period=period,
        x0=start,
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


#: Options shared by ``run handstand`` and ``run hangtest`` (the same loop, the same bus).
PORT = typer.Option(..., "--port", help="Serial port, pty path or socket://host:port.")
LOG = typer.Option(None, "--log", help="Write the per-cycle CSV log here.")
BAUD = typer.Option(1_000_000, "--baud", help="Line speed (bit/s).")
RETRIES = typer.Option(2, "--retries", help="Retries of a lost or corrupt reply.")
LATENCY = typer.Option(0.02, "--latency", help="Timeout allowance for the adapter and the OS (s).")
BOARD_ID = typer.Option(100, "--board-id", help="The sensor board's (gyro's) id.")
HANDS = typer.Option(
    "board",
    "--hands",
    help="q1 from the board's angle channel (board) or integrated from the gyro (gyro).",
)
PACE = typer.Option(
    True,
    "--pace/--no-pace",
    help="Keep the rate by the wall clock; --no-pace for a lockstep virtual bus.",
)
JSON_OUT = typer.Option(False, "--json", help="Print the report as JSON.")


@dataclass(frozen=True)
class BusLoop:
    """The options of a loop through the bus, shared by ``run handstand`` and ``run
    hangtest`` (an option group, :func:`~bioloid.cli.common.option_groups`: typer fills
    every field from the command line)."""

    port: str = PORT
    log: str | None = LOG
    baud: int = BAUD
    retries: int = RETRIES
    latency: float = LATENCY
    board_id: int = BOARD_ID
    pace: bool = PACE
    json_out: bool = JSON_OUT

    def open(self) -> Bus:
        """The bus on ``port`` at ``baud``, with the retries and the latency allowance."""
        from bioloid.bus import Bus, SerialTransport

        transport = SerialTransport(self.port, self.baud)
        return Bus(transport, baud=self.baud, retries=self.retries, latency=self.latency)


def _check_loop(rate: float, duration: float, board_id: int, hands: str) -> None:
    """Refuse a bad loop rate, duration, board id or hands source (one line each)."""
    if not (math.isfinite(rate) and rate > 0):
        raise InputError(f"--rate {rate!r}: expected a positive loop rate in Hz")
    if not (math.isfinite(duration) and duration > 0):
        raise InputError(f"--duration {duration!r}: expected a positive number of seconds")
    if not 0 <= board_id <= 253:
        raise InputError(f"--board-id {board_id!r}: expected an id in 0..253")
    if hands not in ("board", "gyro"):
        raise InputError(f"--hands {hands!r}: expected board or gyro")


def _print_report(rep: Any, rate: float, what: str = "") -> None:
    """A run's stop and loop figures, for the terminal (``what``: said before the cycles)."""
    lp = rep.loop
    console.print(f"{rep.stop}: {rep.reason}; torque off: {rep.torque_off}")
    if lp is not None:
        console.print(
            f"{what}{lp.cycles} cycles at {lp.rate:.2f} Hz (asked {rate:g}); period p50 "
            f"{1e3 * lp.period_p50:.3f} ms p99 {1e3 * lp.period_p99:.3f} ms; jitter "
            f"p50 {1e3 * lp.jitter_p50:.3f} ms p99 {1e3 * lp.jitter_p99:.3f} ms; "
            f"round trip p50 {1e3 * lp.latency_p50:.3f} ms p99 "
            f"{1e3 * lp.latency_p99:.3f} ms"
        )


def save_identification(path: Path, record: Any, robot: str, port: str, rate: float) -> None:
    """Write the hanging experiment's estimate to ``path`` as JSON, atomically."""
    import json

    from bioloid.io import atomic_write_text

    ident = record.identification
    data = {
        **ident.to_dict(),
        "robot": robot,
        "port": port,
        "rate": rate,
        "samples": len(record.t),
        "reason": record.meta.get("reason", ""),
    }
    atomic_write_text(path, json.dumps(data, indent=2) + "\n")


def load_identification(path: str, robot: Any) -> dict[str, Any]:
    """The ``identified`` controller's options from a file of ``bioloid run hangtest --save``.

    Raises
    ------
    InputError
        The file cannot be read, is not JSON, or is not a chain identification of ``robot``
        (the message names the file and the field).
    """
    import json

    from bioloid.identification.chain import ChainIdentification
    from bioloid.studies.hangtest import controller_options

    file = Path(path)
    try:
        text = file.read_text(encoding="utf-8")
    except OSError as exc:
        raise InputError(f"--identification {path}: cannot read it ({exc.strerror})") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(
            f"--identification {path}: not JSON ({exc.msg} at line {exc.lineno})"
        ) from None
    if isinstance(data, dict) and data.get("robot", robot.name) != robot.name:
        raise InputError(
            f"--identification {path}: robot is {data.get('robot')!r}, expected {robot.name!r}"
        )
    try:
        ident = ChainIdentification.from_dict(data, robot.view("controller", friction=False))
    except InputError as exc:
        raise InputError(f"--identification {path}: {exc}") from None
    return controller_options(ident, robot)


def _exit_if_interrupted(rep: Any) -> None:
    """Ctrl-C stopped the run (torque is off): say so on stderr and exit 130."""
    if rep.stop == "sigint":
        print(f"interrupted: {rep.reason}; torque off: {rep.torque_off}", file=sys.stderr)
        raise typer.Exit(130)


def register(app: typer.Typer) -> None:
    """Add ``run handstand`` to the ``run`` group (``app``)."""

    @app.command("handstand")
    @option_groups
    def handstand(
        link: BusLoop,
        rate: float = typer.Option(100.0, "--rate", help="Loop rate (Hz); the controller's 1/ts."),
        controller: str = typer.Option("dlqr", "--controller", help="Controller: lqr, dlqr, …"),
        compensation: str = typer.Option(
            "table",
            "--compensation",
            help="Angle compensation (if the controller takes one): none, hands, table, 'a,b,c'.",
        ),
        duration: float = typer.Option(10.0, "--duration", help="Run time (s)."),
        hands: str = HANDS,
        hands_start: float = typer.Option(
            0.08, "--hands-start", help="--hands gyro: q1 − π/2 at the start (rad)."
        ),
        identification: str | None = typer.Option(
            None,
            "--identification",
            help="--controller identified: the estimate saved by bioloid run hangtest --save.",
        ),
    ) -> None:
        """Run the handstand controller through the bus against a virtual or a real gymnast.

        Each cycle reads every servo and the gyro board, estimates the state as the simulator
        does, computes the torques, sends them as wheel-mode speeds (eq. 3.3) in one SYNC
        WRITE and logs the cycle. Any failure, SIGTERM or Ctrl-C disables torque on every
        servo. Exit 0: ran its duration; 1: stopped early; 130: Ctrl-C.

        Example: bioloid run handstand --port /tmp/bioloid-bus --duration 10 --log run.csv --json

        Example: bioloid run handstand --port /tmp/bioloid-bus --controller identified
        --identification hang.json (the estimate of bioloid run hangtest)
        """
        from bioloid.control.registry import CONTROLLERS, NEEDS_IDENTIFICATION, make_controller
        from bioloid.robots import load_chain_robot
        from bioloid.run import HandstandRunner

        _check_loop(rate, duration, link.board_id, hands)
        check_controller_name(controller)
        robot = load_chain_robot("gymnast")
        options: dict[str, Any] = {"ts": 1.0 / rate}
        if controller in NEEDS_IDENTIFICATION:
            if identification is None:
                raise InputError(
                    f"--controller {controller} is designed on the hanging experiment's "
                    "estimate: run bioloid run hangtest --save FILE on the hanging robot "
                    "first, then give --identification FILE"
                )
            options.update(load_identification(identification, robot))
        elif identification is not None:
            raise InputError(
                f"--identification is for --controller {'/'.join(sorted(NEEDS_IDENTIFICATION))}"
                f", not {controller!r}: that controller is designed on the nominal data"
            )
        if "compensation" in inspect.signature(CONTROLLERS[controller]).parameters:
            comp: Any = compensation
            if compensation not in ("none", "hands", "table"):
                comp = floats(compensation, 3, "--compensation")
            options["compensation"] = comp
        ctrl = make_controller(controller, robot, **options)
        if link.log is not None:
            from bioloid.io import check_writable

            check_writable(Path(link.log))
        bus = link.open()
        try:
            runner = HandstandRunner(
                bus,
                ctrl,
                robot,
                rate=rate,
                board_id=link.board_id,
                pace=link.pace,
                hands="gyro" if hands == "gyro" else "board",
                hands_start=math.pi / 2 + hands_start,
            )
            rep = runner.run(duration, link.log)
        finally:
            bus.close()
        if link.json_out:
            emit_json({"port": link.port, "controller": controller, "rate": rate, **rep.to_dict()})
        else:
            _print_report(rep, rate)
        _exit_if_interrupted(rep)
        if not rep.ok:
            raise RunFailed(f"handstand stopped: {rep.reason} (torque off: {rep.torque_off})")

    @app.command("hangtest")
    @option_groups
    def hangtest(
        link: BusLoop,
        save: str = typer.Option(
            ..., "--save", help="Write the estimate here (JSON, for --identification)."
        ),
        rate: float = typer.Option(100.0, "--rate", help="Loop rate (Hz)."),
        duration: float = typer.Option(10.0, "--duration", help="Length of the excitation (s)."),
    ) -> None:
        """Identify the hanging gymnast through the bus (the experiment of `identified`).

        With the gymnast hanging at rest below the bar, the shoulders and hips follow a
        5-tone multisine through a PD torque loop while the hands swing; the loop logs
        what it read and commanded, and the chain's base parameters, the hand friction and
        the servos' dead zones are identified from that log alone (as the simulator does
        before every `identified` run). The estimate is written to --save only when the
        experiment ran its whole duration. The hands' angle comes from the sensor board's
        angle channel: integrated from the 10 °/s gyro over the experiment's swings it
        drifts 0.08 rad in 10 s and the estimate is unusable (docs/run.md). Exit 0: saved;
        1: stopped early (nothing saved); 130: Ctrl-C.

        Example: bioloid run hangtest --port /tmp/bioloid-bus --save hang.json --json
        """
        from bioloid.io import check_writable
        from bioloid.robots import load_chain_robot
        from bioloid.run import run_hanging_experiment_bus
        from bioloid.studies.hangtest import HangingExperiment

        _check_loop(rate, duration, link.board_id, "board")
        check_writable(Path(save))
        if link.log is not None:
            check_writable(Path(link.log))
        robot = load_chain_robot("gymnast")
        experiment = HangingExperiment(duration=duration, ts=1.0 / rate)
        bus = link.open()
        try:
            rep, record = run_hanging_experiment_bus(
                bus,
                robot,
                experiment=experiment,
                rate=rate,
                board_id=link.board_id,
                pace=link.pace,
                log=link.log,
            )
        finally:
            bus.close()
        if record is not None:
            save_identification(Path(save), record, robot.name, link.port, rate)
        if link.json_out:
            emit_json(
                {
                    "port": link.port,
                    "rate": rate,
                    **rep.to_dict(),
                    "saved": save if record is not None else None,
                    "identification": (
                        record.identification.to_dict() if record is not None else None
                    ),
                }
            )
        else:
            _print_report(rep, rate)
            if record is not None:
                ident = record.identification
                console.print(
                    f"hand friction {ident.friction[0]:.4f} N·m·s/rad, dead zones "
                    f"{', '.join(f'{v:.3f}' for v in ident.deadzone_torque)} N·m; saved {save}"
                )
        _exit_if_interrupted(rep)
        if record is None:
            raise RunFailed(
                f"hanging experiment stopped: {rep.reason} (torque off: {rep.torque_off}); "
                f"nothing identified, {save} left as it was"
            )
