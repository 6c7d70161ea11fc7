"""``bioloid bus ...``: serve virtual AX-12s, scan, read, write, loop-rate budget, loop."""

from __future__ import annotations

import importlib
import importlib.util
import sys
from collections.abc import Callable
from dataclasses import asdict
from typing import Annotated, Any

import typer

from bioloid.bus import (
    Bus,
    BusServer,
    CM5Client,
    CM5Endpoint,
    DynamixelEndpoint,
    EepromStore,
    SerialTransport,
    VirtualAX12,
    VirtualBus,
    budget,
    run_cm5_stream,
    run_loop,
    run_pose_stream,
)
from bioloid.bus.server import MAX_CLIENTS, MAX_OUTPUT
from bioloid.cli.common import console, emit_json
from bioloid.errors import InputError
from bioloid.protocol.table import register as lookup_register
from bioloid.servo.interface import ServoModel

DEFAULT_EXCHANGES = ["cm5", "sync-write-read"]


def parse_ids(text: str) -> list[int]:
    """Parse ``"1-18"``, ``"1,2,11,12"`` or ``"1-3,7"`` into a list of servo ids."""
    ids: list[int] = []
    try:
        for part in text.split(","):
            part = part.strip()
            if "-" in part:
                lo, hi = (int(v) for v in part.split("-", 1))
                if hi < lo:
                    raise ValueError
                ids.extend(range(lo, hi + 1))
            else:
                ids.append(int(part))
    except ValueError:
        raise InputError(f"--ids {text!r}: expected ids like 1-18 or 1,2,11,12") from None
    bad = [i for i in ids if not 0 <= i <= 253]
    if bad:
        raise InputError(f"--ids {text!r}: servo ids must be in 0..253, got {bad[0]}")
    if len(set(ids)) != len(ids):
        raise InputError(f"--ids {text!r}: an id appears twice")
    return ids


def robot_ids(robot: str) -> list[int]:
    """The servo ids of a built-in robot (humanoid: 1-18; gymnast: from its joints)."""
    from bioloid.robots import load_chain_robot, load_humanoid

    if robot == "humanoid":
        return list(load_humanoid().servo_ids)
    if robot == "gymnast":
        return sorted({i for j in load_chain_robot("gymnast").joints for i in j.servo_ids})
    raise InputError(f"--robot {robot!r}: expected humanoid or gymnast")


def model_factory(name: str) -> Callable[[], ServoModel]:
    """The servo model class for ``--servo-model`` (``ax12`` is imported only when asked)."""
    if name == "simple":
        from bioloid.servo.simple import SimpleServo

        return SimpleServo
    if name == "ax12":
        if importlib.util.find_spec("bioloid.servo.ax12") is None:
            raise InputError(
                "--servo-model ax12: bioloid.servo.ax12 is not in this build yet; use simple"
            )
        mod = importlib.import_module("bioloid.servo.ax12")
        cls: Callable[[], ServoModel] = mod.AX12Model
        return cls
    raise InputError(f"--servo-model {name!r}: expected simple or ax12")


def _parse_tcp(text: str) -> tuple[str, int]:
    host, sep, port = text.rpartition(":")
    if not sep:
        host, port = "127.0.0.1", text
    try:
        p = int(port)
    except ValueError:
        raise InputError(f"--tcp {text!r}: expected HOST:PORT, e.g. 127.0.0.1:7000") from None
    if not 0 <= p <= 65535:
        raise InputError(f"--tcp {text!r}: port must be in 0..65535")
    return host or "127.0.0.1", p


def _bus(port: str, baud: int, retries: int = 2, latency: float = 0.05) -> Bus:
    return Bus(SerialTransport(port, baud), baud=baud, retries=retries, latency=latency)


def register(app: typer.Typer) -> None:
    """Add the ``bus`` commands to the ``bus`` group (``app``)."""

    @app.command("serve")
    def serve(
        robot: str = typer.Option(
            "humanoid", "--robot", help="humanoid (ids 1-18) or gymnast (ids 1, 2, 11, 12)."
        ),
        ids: str | None = typer.Option(
            None, "--ids", help="Servo ids instead of the robot's, e.g. 1-19."
        ),
        pty: str | None = typer.Option(
            None, "--pty", help="Make this path a symlink to a new pseudo-terminal."
        ),
        tcp: str | None = typer.Option(
            None, "--tcp", help="Listen on HOST:PORT (port 0: any free port)."
        ),
        baud: int | None = typer.Option(
            None, "--baud", help="Line speed for --realtime (default 1000000; cm5 57600)."
        ),
        realtime: bool = typer.Option(
            False, "--realtime", help="Pace bytes at the baud rate and honour return delays."
        ),
        state: str | None = typer.Option(
            None, "--state", help="Keep the servos' EEPROM in this file (atomic)."
        ),
        servo_model: str = typer.Option(
            "ax12", "--servo-model", help="simple or ax12 (the identified model)."
        ),
        mode: str = typer.Option(
            "dynamixel", "--mode", help="dynamixel (Protocol 1.0) or cm5 (the thesis's relay)."
        ),
        exchange: str = typer.Option(
            "positions",
            "--exchange",
            help="cm5 mode: positions (eq. 2.1), telemetry (App. B) or pose (the humanoid's "
            "whole-body exchange, either frame, pose or pose10; with --robot humanoid --physics "
            "mujoco).",
        ),
        bad_packets: str = typer.Option(
            "reply", "--bad-packets", help="reply (checksum error bit) or drop."
        ),
        voltage: float = typer.Option(
            10.0, "--voltage", help="Battery voltage the servos see (V)."
        ),
        physics: str = typer.Option(
            "none",
            "--physics",
            help="none, or the gymnast on mujoco or planar physics, the humanoid on mujoco.",
        ),
        clock: str = typer.Option(
            "realtime", "--clock", help="--physics: realtime or lockstep (--period a SYNC WRITE)."
        ),
        period: float = typer.Option(0.01, "--period", help="--clock lockstep: seconds a step."),
        x0: str | None = typer.Option(
            None,
            "--x0",
            help="--physics: initial 'q1-π/2,q2,q3,q̇1,q̇2,q̇3' (0.05,0,0,0,0,0), or 'hanging' "
            "(at rest below the bar, joints at the hanging experiment's centre); the "
            "humanoid: standing (ready pose), prone or supine.",
        ),
        deadzone: float = typer.Option(0.0, "--deadzone", help="--physics: servo dead zone."),
        friction: bool = typer.Option(False, "--friction", help="--physics: hand-bar friction."),
        record: str | None = typer.Option(
            None, "--record", help="--physics: on exit, write the true state a SYNC WRITE (CSV)."
        ),
        seed: int | None = typer.Option(
            None, "--seed", help="--robot humanoid --physics: seed of the torso sensors' noise."
        ),
        max_clients: int = typer.Option(
            MAX_CLIENTS, "--max-clients", help="TCP clients served at once; more are refused."
        ),
        max_output: int = typer.Option(
            MAX_OUTPUT, "--max-output", help="Unread answer bytes before a client is cut off."
        ),
    ) -> None:
        """Serve virtual AX-12 servos on a pty or TCP socket until SIGTERM/SIGINT.

        Prints the address to open (the pty path, or socket://HOST:PORT) on the first line.

        Example: bioloid bus serve --robot gymnast --pty /tmp/bioloid-bus --state eeprom.json
        """
        if (pty is None) == (tcp is None):
            raise InputError("give exactly one of --pty PATH or --tcp HOST:PORT")
        if mode not in ("dynamixel", "cm5"):
            raise InputError(f"--mode {mode!r}: expected dynamixel or cm5")
        if exchange not in ("positions", "telemetry", "pose"):
            raise InputError(f"--exchange {exchange!r}: expected positions, telemetry or pose")
        pose = mode == "cm5" and exchange == "pose"
        if pose and not (robot == "humanoid" and physics == "mujoco"):
            raise InputError(
                "--exchange pose relays the humanoid's servos and sensor board: give "
                "--robot humanoid --physics mujoco"
            )
        if seed is not None and not (robot == "humanoid" and physics != "none"):
            raise InputError("--seed is for --robot humanoid --physics mujoco (its sensor noise)")
        if bad_packets not in ("reply", "drop"):
            raise InputError(f"--bad-packets {bad_packets!r}: expected reply or drop")
        if not 0 < voltage < 25.5:
            raise InputError(f"--voltage {voltage!r}: expected a battery voltage in (0, 25.5) V")
        line = baud if baud is not None else (57600 if mode == "cm5" else 1_000_000)
        if line <= 0:
            raise InputError(f"--baud {line!r}: expected a positive bit rate")
        id_list = parse_ids(ids) if ids is not None else robot_ids(robot)
        factory = model_factory(servo_model)
        store = EepromStore(state) if state is not None else None
        servos = []
        for i in id_list:
            s = VirtualAX12(
                i,
                factory(),
                eeprom=store.get(i) if store else None,
                supply_voltage=voltage,
                bad_packets="drop" if bad_packets == "drop" else "reply",
            )
            if store is not None:
                store.bind(s, i)
            servos.append(s)
        vbus = VirtualBus(servos, clock="wall")
        if mode == "cm5" and not pose:

            def make() -> Any:
                return CM5Endpoint(vbus, id_list, exchange)  # type: ignore[arg-type]
        else:

            def make() -> Any:
                return DynamixelEndpoint(vbus)

        on_stop = store.close if store is not None else None
        what = f"{len(servos)} virtual AX-12 ({mode}, {servo_model} model, ids {ids or robot})"
        if physics == "none" and clock != "realtime":
            raise InputError(f"--clock {clock!r} needs --physics mujoco or planar")
        if physics != "none" and robot == "humanoid":
            from bioloid.run.humanoid import humanoid_bus

            if (
                physics != "mujoco"
                or (mode != "dynamixel" and not pose)
                or ids is not None
                or state is not None
            ):
                raise InputError(
                    "--robot humanoid serves --physics mujoco in dynamixel mode only "
                    "(or --mode cm5 --exchange pose)"
                )
            make, on_stop, what, _ = humanoid_bus(
                clock,
                period=period,
                start=x0 or "standing",
                voltage=voltage,
                record=record,
                seed=seed,
                mode=mode,
            )
        elif physics != "none":
            from bioloid.cli.run_cmd import physics_bus

            if mode != "dynamixel" or ids is not None or state is not None:
                raise InputError("--physics serves the gymnast's ids in dynamixel mode only")
            make, on_stop, what = physics_bus(
                robot, physics, clock, period=period, x0=x0, deadzone=deadzone,
                friction=friction, voltage=voltage, record=record,
            )  # fmt: skip
        server = BusServer(
            make, baud=line, realtime=realtime, full_duplex=mode == "cm5", on_stop=on_stop,
            tick=vbus.sync if physics == "none" else None, max_clients=max_clients,
            max_output=max_output,
        )  # fmt: skip
        if pty is not None:

            def ready_pty(name: str) -> None:
                print(pty, flush=True)
                print(f"serving {what} on {pty} -> {name}", file=sys.stderr, flush=True)

            server.serve_pty(pty, ready_pty)
        else:
            host, port = _parse_tcp(tcp or "")

            def ready_tcp(h: str, p: int) -> None:
                print(f"socket://{h}:{p}", flush=True)
                print(f"serving {what} on {h}:{p}", file=sys.stderr, flush=True)

            server.serve_tcp(host, port, ready_tcp)

    @app.command("scan")
    def scan(
        port: str = typer.Option(
            ..., "--port", help="Serial port, pty path or socket://host:port."
        ),
        baud: int = typer.Option(1_000_000, "--baud", help="Line speed (bit/s)."),
        ids: str = typer.Option("0-253", "--ids", help="Ids to ping."),
        timeout: float = typer.Option(0.03, "--timeout", help="Seconds to wait for each id."),
        json_out: bool = typer.Option(False, "--json", help="Print JSON."),
    ) -> None:
        """Ping every id; list the servos that answer (id, model number, firmware, error bits).

        Example: bioloid bus scan --port /tmp/bioloid-bus --ids 1-18 --json
        """
        if not timeout > 0:
            raise InputError(f"--timeout {timeout!r}: expected a positive number of seconds")
        with _bus(port, baud) as bus:
            found = bus.scan(parse_ids(ids), timeout=timeout)
        if json_out:
            emit_json({"port": port, "baud": baud, "servos": [asdict(f) for f in found]})
            return
        for f in found:
            console.print(
                f"id {f.id:3d}  model {f.model_number}  firmware {f.firmware_version}"
                f"  error 0x{f.error:02X}"
            )
        console.print(f"{len(found)} servo(s) found")

    @app.command("read")
    def read(
        port: str = typer.Argument(..., help="Serial port, pty path or socket://host:port."),
        ident: int = typer.Argument(..., metavar="ID", help="Servo id."),
        reg: str = typer.Argument(
            ...,
            metavar="REGISTER",
            help="Register name (goal_position, 'Present Load') or address.",
        ),
        baud: int = typer.Option(1_000_000, "--baud", help="Line speed (bit/s)."),
        json_out: bool = typer.Option(False, "--json", help="Print JSON."),
    ) -> None:
        """Read one register: its raw value and its value in SI.

        Example: bioloid bus read /tmp/bioloid-bus 1 present_position --json
        """
        r = lookup_register(reg)
        with _bus(port, baud) as bus:
            raw = bus.read_raw(ident, r)
        si = r.converter.to_si(raw)
        if json_out:
            emit_json(
                {
                    "id": ident,
                    "register": r.name,
                    "address": r.address,
                    "raw": raw,
                    "value": si,
                    "unit": r.converter.unit,
                }
            )
            return
        unit = f" {r.converter.unit}" if r.converter.unit else ""
        console.print(f"{r.name} = {raw} (raw) = {si:.6g}{unit}")

    @app.command("write")
    def write(
        port: str = typer.Argument(..., help="Serial port, pty path or socket://host:port."),
        ident: int = typer.Argument(
            ..., metavar="ID", help="Servo id (254: broadcast, no answer)."
        ),
        reg: str = typer.Argument(..., metavar="REGISTER", help="Register name or address."),
        value: float = typer.Argument(
            ..., help="Value in SI (rad, rad/s, V, s, fraction), or raw with --raw."
        ),
        raw: bool = typer.Option(False, "--raw", help="VALUE is the raw register value."),
        baud: int = typer.Option(1_000_000, "--baud", help="Line speed (bit/s)."),
        json_out: bool = typer.Option(False, "--json", help="Print JSON."),
    ) -> None:
        """Write one register (SI value by default; --raw for register units).

        Example: bioloid bus write /tmp/bioloid-bus 1 goal_position 0.5
        """
        r = lookup_register(reg)
        with _bus(port, baud) as bus:
            if ident == 254:
                bus.broadcast_write(r, value, raw=raw)
            elif raw:
                bus.write_raw(ident, r, value)  # type: ignore[arg-type]
            else:
                bus.write(ident, r, value)
        if json_out:
            emit_json({"id": ident, "register": r.name, "value": value, "raw": raw})
            return
        console.print(f"wrote {r.name} = {value:g}{' (raw)' if raw else ' ' + r.converter.unit}")

    @app.command("budget")
    def budget_cmd(
        baud: float = typer.Option(57600, "--baud", help="Line speed (bit/s)."),
        servos: int = typer.Option(19, "--servos", help="Number of servos."),
        exchange: Annotated[
            list[str] | None,
            typer.Option(
                "--exchange",
                help="One of cm5, cm5-telemetry, cm5-pose, cm5-pose10, sync-write-read, read, "
                "pose; repeatable (default: cm5 and sync-write-read).",
            ),
        ] = None,
        return_delay_us: float = typer.Option(
            0.0, "--return-delay-us", help="Each servo's return delay (µs; factory 500)."
        ),
        read_bytes: int = typer.Option(
            2, "--read-bytes", help="Bytes read per servo (Dynamixel exchanges)."
        ),
        write_bytes: int = typer.Option(2, "--write-bytes", help="Bytes sync-written per servo."),
        no_overlap: bool = typer.Option(
            False, "--no-overlap", help="CM-5: count the PC's request bytes too."
        ),
        slopes: bool = typer.Option(
            False, "--slopes", help="cm5-pose(10): every request carries the compliance slopes."
        ),
        json_out: bool = typer.Option(False, "--json", help="Print JSON."),
    ) -> None:
        """The loop rate a bus allows for an exchange (eq. 2.1: cm5, 19 servos, 57600 → 144 Hz).

        Example: bioloid bus budget --baud 57600 --servos 19 --exchange cm5 --json

        Example: bioloid bus budget --baud 57600 --servos 18 --exchange cm5-pose (the humanoid's
        pose exchange: 115.2 Hz; 64.0 Hz with --no-overlap)
        """
        rows = [
            budget(
                e,
                baud,
                servos,
                read_bytes=read_bytes,
                write_bytes=write_bytes,
                return_delay=return_delay_us * 1e-6,
                overlap=not no_overlap,
                slopes=slopes,
            )
            for e in (exchange or DEFAULT_EXCHANGES)
        ]
        if json_out:
            emit_json({"budgets": [asdict(b) for b in rows]})
            return
        for b in rows:
            console.print(
                f"{b.exchange:16s} {b.baud:>9g} baud  {b.servos:2d} servos  "
                f"{b.bytes_per_cycle:4d} B/cycle  {b.rate:8.2f} Hz   ({b.formula})"
            )

    @app.command("loop")
    def loop(
        port: str = typer.Option(
            ..., "--port", help="Serial port, pty path or socket://host:port."
        ),
        ids: str = typer.Option(
            "1-18",
            "--ids",
            help="Servo ids (dynamixel) or number of relay slots (cm5: their count).",
        ),
        rate: float = typer.Option(
            100.0, "--rate", help="Loop rate (Hz); 0 runs as fast as the bus allows."
        ),
        cycles: int = typer.Option(500, "--cycles", help="Cycles to run."),
        exchange: str = typer.Option(
            "dynamixel",
            "--exchange",
            help="dynamixel (sync write + reads), cm5, or cm5-pose / cm5-pose10 (the humanoid's "
            "pose exchange, words or 10-bit packed).",
        ),
        baud: int | None = typer.Option(
            None, "--baud", help="Line speed (default 1000000; cm5 57600)."
        ),
        pipeline: int = typer.Option(
            1, "--pipeline", help="cm5 free-running: requests kept ahead."
        ),
        json_out: bool = typer.Option(False, "--json", help="Print JSON."),
    ) -> None:
        """Run a read/write loop through the bus; report rate, period jitter and latency.

        dynamixel: each cycle sync-writes every goal position (held at its current value)
        and reads every present position. cm5: each cycle is one relay request/answer;
        with --rate 0 it free-runs with --pipeline requests ahead (eq. 2.1's condition).

        Example: bioloid bus loop --port /tmp/bioloid-bus --ids 1-18 --rate 100 --cycles 300
        """
        id_list = parse_ids(ids)
        if exchange == "cm5":
            line = baud or 57600
            tr = SerialTransport(port, line)
            try:
                client = CM5Client(tr, len(id_list), baud=line)
                if rate == 0:
                    rep = run_cm5_stream(client, cycles, pipeline)
                else:
                    rep = run_loop(lambda k: client.transact(), cycles, rate)
            finally:
                tr.close()
        elif exchange in ("cm5-pose", "cm5-pose10"):
            from bioloid.bus.cm5pose import CM5PoseClient

            line = baud or 57600
            tr = SerialTransport(port, line)
            try:
                pose = CM5PoseClient(tr, len(id_list), baud=line, packed=exchange == "cm5-pose10")
                pose.send_poll()
                held = list(pose.receive().positions)  # hold the pose it stands in

                def exchange_pose(k: int) -> None:
                    pose.send_pose(held)
                    pose.receive()

                if rate == 0:
                    rep = run_pose_stream(pose, held, cycles, pipeline)
                else:
                    rep = run_loop(exchange_pose, cycles, rate)
            finally:
                tr.close()
        elif exchange == "dynamixel":
            line = baud or 1_000_000
            with _bus(port, line) as bus:
                goals = {i: bus.read_raw(i, "goal_position") for i in id_list}

                def step(k: int) -> None:
                    bus.sync_write("goal_position", goals, raw=True)
                    for i in id_list:
                        bus.read_raw(i, "present_position")

                rep = run_loop(step, cycles, rate)
        else:
            raise InputError(
                f"--exchange {exchange!r}: expected dynamixel, cm5, cm5-pose or cm5-pose10"
            )
        out = asdict(rep) | {"exchange": exchange, "baud": line, "servos": len(id_list)}
        if json_out:
            emit_json(out)
            return
        console.print(
            f"{rep.cycles} cycles, {rep.rate:.2f} Hz (asked {rate:g}), period p50 "
            f"{1e3 * rep.period_p50:.3f} ms p99 {1e3 * rep.period_p99:.3f} ms, jitter p50 "
            f"{1e3 * rep.jitter_p50:.3f} ms p99 {1e3 * rep.jitter_p99:.3f} ms, round trip p50 "
            f"{1e3 * rep.latency_p50:.3f} ms p99 {1e3 * rep.latency_p99:.3f} ms"
        )
