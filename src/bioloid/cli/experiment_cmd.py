"""``bioloid experiment ...``: the chapter-3 servo experiments through the bus (CSV + plot)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Protocol, TypeVar

import typer

from bioloid.cli.common import console, emit_json, option_groups
from bioloid.errors import InputError

if TYPE_CHECKING:
    from bioloid.bus import Bus


def _outputs(out: Path, plot: Path | None) -> Path:
    from bioloid.identification.plots import check_plot_path
    from bioloid.io import check_writable

    if out.suffix.lower() != ".csv":
        raise InputError(f"-o {str(out)!r}: expected a .csv file name")
    check_writable(out)
    p = plot if plot is not None else out.with_suffix(".png")
    check_plot_path(p)
    return p


R = TypeVar("R", bound="_Recorded")


class _Recorded(Protocol):
    def to_csv_text(self) -> str: ...


@dataclass(frozen=True)
class ServoLink:
    """The options every experiment takes, declared once: the servo, its bus, the figure,
    the output form (an option group, :func:`~bioloid.cli.common.option_groups`)."""

    port: Annotated[
        str, typer.Option("--port", help="Serial port, pty path or socket://host:port.")
    ]
    ident: Annotated[int, typer.Option("--id", help="Servo id.")]
    baud: Annotated[int, typer.Option("--baud", help="Line speed (bit/s).")] = 1_000_000
    latency: Annotated[
        float, typer.Option("--latency", help="Seconds added to each reply timeout (adapter, OS).")
    ] = 0.02
    plot: Annotated[
        Path | None, typer.Option("--plot", help="Figure (default: the CSV's name, .png).")
    ] = None
    json_out: Annotated[bool, typer.Option("--json", help="Print JSON.")] = False

    def __post_init__(self) -> None:
        if not 0 <= self.ident <= 253:
            raise InputError(f"--id {self.ident}: expected a servo id in 0..253")

    def _open(self) -> Bus:
        from bioloid.bus import Bus, SerialTransport

        if not (math.isfinite(self.latency) and 0 <= self.latency <= 5):
            raise InputError(f"--latency {self.latency!r}: expected seconds in 0..5")
        if self.baud <= 0:
            raise InputError(f"--baud {self.baud!r}: expected a positive bit rate")
        return Bus(SerialTransport(self.port, self.baud), baud=self.baud, latency=self.latency)

    def record(
        self, out: Path, experiment: Callable[[Bus], R], draw: Callable[[R, Path], object]
    ) -> tuple[R, Path]:
        """Check the outputs, run ``experiment`` on the bus, write its CSV and its figure."""
        from bioloid.io import atomic_write_text

        plot_path = _outputs(out, self.plot)
        with self._open() as bus:
            res = experiment(bus)
        atomic_write_text(out, res.to_csv_text())
        draw(res, plot_path)
        return res, plot_path


def register(app: typer.Typer) -> None:
    """Add ``servo-id``, ``deadzone`` and ``torque-speed`` to the ``experiment`` group."""

    @app.command("servo-id")
    @option_groups
    def servo_id(
        link: ServoLink,
        out: Annotated[
            Path, typer.Option("-o", "--output", help="CSV to write (t, u, y, position, ...).")
        ],
        signal: Annotated[str, typer.Option("--signal", help="prbs, steps or chirp.")] = "prbs",
        duration: Annotated[
            float, typer.Option("--duration", help="Seconds of excitation.")
        ] = 30.0,
        amplitude: Annotated[
            float, typer.Option("--amplitude", help="Wheel command amplitude (fraction of 1023).")
        ] = 0.4,
        seed: Annotated[int, typer.Option("--seed", help="PRBS seed.")] = 0,
    ) -> None:
        """Drive one servo in wheel mode at 100 Hz (Fig. 3.15) and log reference speed u
        (rad/s), eq. 3.4 velocity y (rad/s), position and the online-filtered velocity.

        Example: bioloid experiment servo-id --port /tmp/bus --id 1 --duration 30 -o servo.csv
        """
        from bioloid.identification.experiments import servo_id_experiment
        from bioloid.identification.plots import plot_servo_id
        from bioloid.identification.signals import SIGNALS

        if signal not in SIGNALS:
            raise InputError(f"--signal {signal!r}: expected one of {', '.join(SIGNALS)}")
        data, plot_path = link.record(
            out,
            lambda bus: servo_id_experiment(
                bus, link.ident, signal=signal, duration=duration, amplitude=amplitude, seed=seed
            ),
            plot_servo_id,
        )
        summary: dict[str, Any] = {
            "csv": str(out),
            "plot": str(plot_path),
            "samples": int(data.t.size),
            "rate_hz": (data.t.size - 1) / float(data.t[-1] - data.t[0]),
            **{k: v for k, v in data.meta.items() if k != "paced"},
        }
        late = float(data.meta["late_fraction"])  # type: ignore[arg-type]
        longest = float(data.meta["max_period"]) * 1e3  # type: ignore[arg-type]
        if late > 0.01:
            typer.echo(
                f"warning: {late:.0%} of the cycles came late (period over 1.5 × 10 ms, longest "
                f"{longest:.0f} ms): the data is not evenly sampled; 'bioloid identify' "
                "refuses its t column (give --ts to override)",
                err=True,
            )
        if link.json_out:
            emit_json(summary)
            return
        console.print(
            f"{summary['samples']} samples at {summary['rate_hz']:.1f} Hz -> {out}, "
            f"plot {plot_path}"
        )

    @app.command("deadzone")
    @option_groups
    def deadzone(
        link: ServoLink,
        out: Annotated[Path, typer.Option("-o", "--output", help="CSV to write (command, speed).")],
        amplitude: Annotated[
            float, typer.Option("--amplitude", help="Sweep from +A to -A (fraction of 1023).")
        ] = 0.3,
        steps: Annotated[int, typer.Option("--steps", help="Command levels in the sweep.")] = 61,
        hold: Annotated[float, typer.Option("--hold", help="Seconds at each level.")] = 0.3,
    ) -> None:
        """The stiction sweep of Fig. 3.11: the wheel slowed from +A through 0 to -A; the
        band of commands with no motion is the dead zone.

        Example: bioloid experiment deadzone --port /tmp/bioloid-bus --id 1 -o deadzone.csv
        """
        from bioloid.identification.experiments import deadzone_experiment
        from bioloid.identification.plots import plot_deadzone

        res, plot_path = link.record(
            out,
            lambda bus: deadzone_experiment(
                bus, link.ident, amplitude=amplitude, steps=steps, hold=hold
            ),
            plot_deadzone,
        )
        summary = {
            "csv": str(out),
            "plot": str(plot_path),
            "lower": res.lower,
            "upper": res.upper,
            "deadzone_fraction": res.width,
        }
        if link.json_out:
            emit_json(summary)
            return
        console.print(
            f"dead zone {res.lower * 100:+.1f} % .. {res.upper * 100:+.1f} % of the "
            f"range (±{res.width * 100:.1f} %) -> {out}, plot {plot_path}"
        )

    @app.command("torque-speed")
    @option_groups
    def torque_speed(
        link: ServoLink,
        out: Annotated[
            Path, typer.Option("-o", "--output", help="CSV to write (Table 3.1's columns).")
        ],
        mgl: Annotated[
            float | None,
            typer.Option(
                "--mgl", help="m·g·L_CG of the lifted pendulum (N·m); default one gymnast leg."
            ),
        ] = None,
        commands: Annotated[
            str, typer.Option("--commands", help="Wheel commands (speed units).")
        ] = "0,40,80,100,150,200,250,300",
        settle: Annotated[
            float, typer.Option("--settle", help="Seconds to settle at each command.")
        ] = 3.0,
    ) -> None:
        """Table 3.1: the servo lifts a leg at each wheel command; the angle it holds gives
        the torque (eq. 3.2) and a line through them eq. 3.3.

        Example: bioloid experiment torque-speed --port /dev/ttyUSB0 --id 11 -o torque.csv
        """
        from bioloid.identification.experiments import leg_mgl, torque_speed_experiment
        from bioloid.identification.plots import plot_torque_speed

        try:
            cmds = [float(c) for c in commands.split(",") if c.strip()]
        except ValueError:
            raise InputError(f"--commands {commands!r}: expected numbers like 0,100,200") from None
        load = leg_mgl() if mgl is None else mgl
        if not math.isfinite(load) or load <= 0:
            raise InputError(f"--mgl {mgl!r}: expected a positive torque in N·m")
        res, plot_path = link.record(
            out,
            lambda bus: torque_speed_experiment(
                bus, link.ident, load, commands=cmds, settle=settle
            ),
            plot_torque_speed,
        )
        summary: dict[str, Any] = {
            "csv": str(out),
            "plot": str(plot_path),
            "mgl": load,
            "slope": res.fit.slope if res.fit else None,
            "intercept": res.fit.intercept if res.fit else None,
            "rows": [
                [c, math.degrees(a), t]
                for c, a, t in zip(res.command_units, res.angle, res.torque, strict=True)
            ],
        }
        if link.json_out:
            emit_json(summary)
            return
        for c, a, t in summary["rows"]:
            console.print(f"  {c:6.0f} units  {a:7.2f} deg  {t:6.3f} N·m")
        if res.fit is not None:
            console.print(f"T = {res.fit.slope:.4e}·ω − {res.fit.intercept:.4e} N·m (eq. 3.3)")
        console.print(f"-> {out}, plot {plot_path}")
