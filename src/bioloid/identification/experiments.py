"""The servo experiments of thesis chapter 3, run through the bus (real or virtual servo).

* :func:`servo_id_experiment`: wheel mode at 100 Hz (Fig. 3.15): a reference speed signal
  goes out every 10 ms and the present position comes back; the velocity is estimated by
  eq. 3.4 and by the online filter.
* :func:`deadzone_experiment`: the stiction sweep of Fig. 3.11: a slow staircase of wheel
  commands from +A to −A, the steady Present Speed at each step.
* :func:`torque_speed_experiment`: Table 3.1: the servo lifts a known pendulum (the leg) at
  several wheel commands; the angle it holds gives the torque by eq. 3.2.

Each cycle reads first and writes second, so the position read at sample k has seen the
commands up to k − 1 (the ``nk = 1`` of eq. 3.5). Timing comes from a *pacer*: by default
the wall clock (absolute deadlines, as a real servo needs); a test on an in-memory
lockstep :class:`~bioloid.bus.VirtualBus` passes a pacer that advances the virtual time.
"""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field

import numpy as np

from bioloid import units
from bioloid.bus import Bus
from bioloid.errors import BioloidError, InputError, RunFailed
from bioloid.identification.signals import make_signal
from bioloid.identification.velocity import OnlineVelocityFilter, difference_velocity
from bioloid.servo.parameters import TorqueSpeedFit, fit_torque_speed, load_parameters
from bioloid.units import FloatArray

Pacer = Callable[[int], None]
"""``pace(k)`` returns when sample ``k`` is due (blocks until ``t0 + k·Ts`` on the wall clock)."""

__all__ = [
    "DeadzoneResult",
    "ExperimentData",
    "TorqueSpeedResult",
    "WallClock",
    "deadzone_experiment",
    "leg_mgl",
    "position_safe",
    "servo_id_experiment",
    "torque_speed_experiment",
]


class WallClock:
    """A wall-clock pacer with absolute deadlines (no drift): sample k is due at t0 + k·ts."""

    def __init__(self, ts: float) -> None:
        if not ts > 0:
            raise InputError(f"sample time must be positive, got {ts!r}")
        self.ts = ts
        self._t0: float | None = None

    def __call__(self, k: int) -> None:
        now = time.monotonic()
        if self._t0 is None or k == 0:
            self._t0 = now
            return
        deadline = self._t0 + k * self.ts
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                return
            time.sleep(left - 0.0005 if left > 0.001 else 0)


@dataclass(frozen=True)
class ExperimentData:
    """What an identification run logged (SI; the CSV columns, in this order).

    Attributes
    ----------
    t
        Sample times (s) from the start (wall clock, or the nominal ``k·Ts`` when paced
        virtually).
    u
        Reference speed (rad/s): the wheel command × 1023 × 0.111 rpm a unit.
    y
        Estimated velocity by eq. 3.4 (rad/s).
    position
        Present Position (rad about the centre), as read.
    velocity_filtered
        The online filter's estimate (rad/s).
    command_units
        The signed Moving Speed units sent.
    meta
        Servo id, signal, sample time, amplitude and pacing.
    """

    t: FloatArray
    u: FloatArray
    y: FloatArray
    position: FloatArray
    velocity_filtered: FloatArray
    command_units: FloatArray
    meta: dict[str, object] = field(default_factory=dict, compare=False)

    COLUMNS = ("t", "u", "y", "position", "velocity_filtered", "command_units")

    @property
    def ts(self) -> float:
        """The nominal sample time (s)."""
        return float(self.meta.get("ts", 0.01))  # type: ignore[arg-type]

    def to_csv_text(self) -> str:
        """The CSV text: a header, then one row a sample."""
        cols = np.column_stack([getattr(self, c) for c in self.COLUMNS])
        lines = [",".join(self.COLUMNS)]
        lines += [",".join(f"{v:.10g}" for v in row) for row in cols]
        return "\n".join(lines) + "\n"


def _pace_default(pace: Pacer | None, ts: float) -> Pacer:
    return pace if pace is not None else WallClock(ts)


def _check_duration(duration: float, ts: float) -> int:
    if not isinstance(duration, (int, float)) or not math.isfinite(duration) or duration <= 0:
        raise InputError(f"duration must be a positive number of seconds, got {duration!r}")
    if not isinstance(ts, (int, float)) or not math.isfinite(ts) or not 0 < ts <= 1:
        raise InputError(f"sample time must be in (0, 1] s, got {ts!r}")
    n = round(duration / ts)
    if n < 50:
        raise InputError(f"duration {duration} s gives {n} samples at {ts} s; need at least 50")
    return n


def position_safe(
    ref: FloatArray, ts: float, gain: float, limit: float, start: float = 0.0
) -> FloatArray:
    """Flip the sign of the rest of ``ref`` whenever its expected position leaves ``±limit``.

    The expected position integrates ``gain·ref`` (``gain``: the servo's DC gain); the signal
    is fixed before the run (open loop), binary signals stay binary, and the shaft stays in
    the 300° the potentiometer reads.
    """
    out = np.asarray(ref, dtype=float).copy()
    p = start
    sign = 1.0
    for k in range(out.size):
        nxt = p + gain * sign * out[k] * ts
        if abs(nxt) > limit and (nxt - p) * np.sign(nxt) > 0:
            sign = -sign
        out[k] *= sign
        p += gain * out[k] * ts
    return out


def _read_position(bus: Bus, ident: int) -> float:
    return units.ticks_to_rad(bus.read_raw(ident, "present_position"))


def _wheel(bus: Bus, ident: int, units_cmd: float) -> None:
    u = int(max(-units.MAGNITUDE_MASK, min(units.MAGNITUDE_MASK, round(units_cmd))))
    bus.write_raw(ident, "moving_speed", units.encode_signed(u))


def _centre(bus: Bus, ident: int, pace: Pacer, ts: float, goal: float = 0.0) -> None:
    """Joint mode, go to ``goal``, wait up to 3 s for it, then wheel mode at rest."""
    bus.write_raw(ident, "cw_angle_limit", 0)
    bus.write_raw(ident, "ccw_angle_limit", units.POSITION_MAX_TICK)
    bus.write_raw(ident, "moving_speed", 0)
    bus.write_raw(ident, "goal_position", units.rad_to_ticks(goal))
    bus.write_raw(ident, "torque_enable", 1)
    settle = max(1, round(3.0 / ts))
    for k in range(settle):
        pace(k)
        if k % 10 == 9 and abs(_read_position(bus, ident) - goal) < 0.05:
            break
    bus.write_raw(ident, "ccw_angle_limit", 0)  # CW = CCW = 0: wheel mode (§2.2.1)
    _wheel(bus, ident, 0)


def _stop(bus: Bus, ident: int) -> None:
    """Wheel speed 0, joint-mode limits back."""
    _wheel(bus, ident, 0)
    bus.write_raw(ident, "ccw_angle_limit", units.POSITION_MAX_TICK)


@contextlib.contextmanager
def _stopping(bus: Bus, ident: int) -> Iterator[None]:
    """Stop the servo after the block; if the block failed, its error wins over the stop's."""
    try:
        yield
    except BaseException:
        with contextlib.suppress(BioloidError):
            _stop(bus, ident)
        raise
    _stop(bus, ident)


def servo_id_experiment(
    bus: Bus,
    ident: int,
    *,
    signal: str = "prbs",
    duration: float = 30.0,
    ts: float = 0.01,
    amplitude: float = 0.4,
    seed: int = 0,
    pace: Pacer | None = None,
    cutoff_hz: float = 10.0,
) -> ExperimentData:
    """Drive servo ``ident`` in wheel mode with ``signal`` and log it (thesis Fig. 3.15).

    Parameters
    ----------
    bus
        The bus the servo is on.
    ident
        Servo id.
    signal
        ``prbs``, ``steps`` or ``chirp`` (:func:`~bioloid.identification.signals.make_signal`).
    duration
        Seconds of excitation.
    ts
        Sample time (s); 0.01 as the thesis.
    amplitude
        Wheel command amplitude as a fraction of 1023 (above the 10 % dead zone).
    seed
        PRBS seed.
    pace
        The pacer (default: the wall clock).
    cutoff_hz
        Cut-off of the online velocity filter.

    Returns
    -------
    ExperimentData
    """
    n = _check_duration(duration, ts)
    if not isinstance(amplitude, (int, float)) or not 0 < amplitude <= 1:
        raise InputError(f"amplitude must be a fraction in (0, 1], got {amplitude!r}")
    p = load_parameters()
    full = units.MAGNITUDE_MASK * units.RADS_PER_SPEED_UNIT
    frac = make_signal(signal, n, ts, amplitude, seed=seed)
    frac = position_safe(frac, ts, p.tf_dc_gain * full, limit=1.6)
    cmd = np.round(frac * units.MAGNITUDE_MASK)
    pacer = _pace_default(pace, ts)
    filt = OnlineVelocityFilter(ts, cutoff_hz)
    t = np.zeros(n)
    pos = np.zeros(n)
    vf = np.zeros(n)
    _centre(bus, ident, pacer, ts)
    t0 = time.monotonic()
    with _stopping(bus, ident):
        for k in range(n):
            pacer(k)
            t[k] = time.monotonic() - t0 if pace is None else k * ts
            pos[k] = _read_position(bus, ident)
            vf[k] = filt.update(pos[k])
            _wheel(bus, ident, cmd[k])
    periods = np.diff(t)
    late = float(np.mean(periods > 1.5 * ts))
    return ExperimentData(
        t=t,
        u=cmd * units.RADS_PER_SPEED_UNIT,
        y=difference_velocity(pos, ts),
        position=pos,
        velocity_filtered=vf,
        command_units=cmd,
        meta={
            "servo_id": ident,
            "signal": signal,
            "ts": ts,
            "amplitude": amplitude,
            "seed": seed,
            "paced": "wall" if pace is None else "external",
            "late_fraction": late,
            "max_period": float(periods.max()),
        },
    )


@dataclass(frozen=True)
class DeadzoneResult:
    """The stiction sweep (Fig. 3.11).

    Attributes
    ----------
    command
        Wheel command of each step (fraction of 1023, +A down to −A).
    speed
        Mean Present Speed over the second half of each step (rad/s).
    lower, upper
        The dead zone's edges: halfway between the outermost command levels with no motion and
        their neighbours that move (fractions of 1023).
    """

    command: FloatArray
    speed: FloatArray
    lower: float
    upper: float

    @property
    def width(self) -> float:
        """Half-width of the dead zone as a fraction of the range ((upper − lower)/2)."""
        return (self.upper - self.lower) / 2.0

    def to_csv_text(self) -> str:
        """``command,speed`` rows with a header."""
        rows = [f"{c:.10g},{s:.10g}" for c, s in zip(self.command, self.speed, strict=True)]
        return "command,speed\n" + "\n".join(rows) + "\n"


def deadzone_experiment(
    bus: Bus,
    ident: int,
    *,
    amplitude: float = 0.3,
    steps: int = 61,
    hold: float = 0.3,
    ts: float = 0.01,
    pace: Pacer | None = None,
) -> DeadzoneResult:
    """Slow the wheel from ``+amplitude`` through 0 to ``−amplitude`` (Fig. 3.11).

    The speed is Present Speed (not position differences: over a long sweep the shaft passes
    the potentiometer's 60° blind sector).
    """
    if not isinstance(steps, int) or steps < 3:
        raise InputError(f"steps must be an integer >= 3, got {steps!r}")
    if not 0 < amplitude <= 1:
        raise InputError(f"amplitude must be a fraction in (0, 1], got {amplitude!r}")
    per = _check_duration(hold * 50, ts) // 50 if hold > 0 else 0
    if per < 4:
        raise InputError(f"hold must be at least 4 samples ({4 * ts} s), got {hold!r}")
    levels = np.linspace(amplitude, -amplitude, steps)
    pacer = _pace_default(pace, ts)
    speeds = np.zeros(steps)
    _centre(bus, ident, pacer, ts)
    k = 0
    with _stopping(bus, ident):
        for i, lv in enumerate(levels):
            _wheel(bus, ident, lv * units.MAGNITUDE_MASK)
            acc: list[float] = []
            for j in range(per):
                k += 1
                pacer(k)
                if j >= per // 2:
                    acc.append(units.speed_to_rads(bus.read_raw(ident, "present_speed")))
            speeds[i] = float(np.mean(acc))
    still = np.abs(speeds) <= 1.5 * units.RADS_PER_SPEED_UNIT
    if not still.any():
        lower = upper = 0.0
    else:
        # each edge halfway between the last level with no motion and the first with motion
        idx = np.flatnonzero(still)
        first, last = int(idx[0]), int(idx[-1])
        upper = float(levels[first] + levels[first - 1]) / 2 if first > 0 else float(levels[0])
        lower = (
            float(levels[last] + levels[last + 1]) / 2 if last < steps - 1 else float(levels[-1])
        )
    return DeadzoneResult(command=levels, speed=speeds, lower=lower, upper=upper)


@dataclass(frozen=True)
class TorqueSpeedResult:
    """The torque–speed experiment (Table 3.1).

    Attributes
    ----------
    command_units
        Wheel commands (speed units).
    angle
        The angle the pendulum settled at, from where it hung (rad).
    torque
        ``m·g·L_CG·sin(angle)`` (eq. 3.2, N·m).
    fit
        Eq. 3.3 fitted to the non-zero rows.
    mgl
        The pendulum's ``m·g·L_CG`` (N·m).
    """

    command_units: FloatArray
    angle: FloatArray
    torque: FloatArray
    fit: TorqueSpeedFit | None
    mgl: float

    def to_csv_text(self) -> str:
        """``command_units,angle_deg,torque`` rows (Table 3.1's columns)."""
        rows = [
            f"{c:.10g},{math.degrees(a):.10g},{tq:.10g}"
            for c, a, tq in zip(self.command_units, self.angle, self.torque, strict=True)
        ]
        return "command_units,angle_deg,torque\n" + "\n".join(rows) + "\n"


def torque_speed_experiment(
    bus: Bus,
    ident: int,
    mgl: float,
    *,
    commands: Sequence[float] = (0, 40, 80, 100, 150, 200, 250, 300),
    settle: float = 3.0,
    ts: float = 0.01,
    pace: Pacer | None = None,
) -> TorqueSpeedResult:
    """Lift a pendulum of known ``m·g·L_CG`` at each wheel command; Table 3.1 and eq. 3.3.

    The servo starts with the pendulum hanging (position 0, torque off) and, for each
    command, turns until gravity balances it; the settled angle gives the torque (eq. 3.2).

    Raises
    ------
    RunFailed
        If the shaft does not come to rest (no load on it, or a command past the pendulum's
        maximum torque).
    """
    if not isinstance(mgl, (int, float)) or not math.isfinite(mgl) or mgl <= 0:
        raise InputError(f"m·g·L_CG must be a positive torque (N·m), got {mgl!r}")
    if not settle > 0:
        raise InputError(f"settle must be a positive number of seconds, got {settle!r}")
    pacer = _pace_default(pace, ts)
    n_settle = max(10, round(settle / ts))
    cmd = np.asarray(commands, dtype=float)
    if cmd.size == 0 or np.any(np.abs(cmd) > units.MAGNITUDE_MASK):
        raise InputError(f"commands must be speed units in -1023..1023, got {list(commands)!r}")
    hang = _read_position(bus, ident)
    angles = np.zeros(cmd.size)
    bus.write_raw(ident, "cw_angle_limit", 0)
    bus.write_raw(ident, "ccw_angle_limit", 0)
    bus.write_raw(ident, "torque_enable", 1)
    k = 0
    with _stopping(bus, ident):
        for i, c in enumerate(cmd):
            _wheel(bus, ident, c)
            last = None
            for j in range(n_settle):
                k += 1
                pacer(k)
                if j == n_settle - 10:
                    last = _read_position(bus, ident)
            now = _read_position(bus, ident)
            if last is None or abs(now - last) > 2 * units.RAD_PER_TICK:
                raise RunFailed(
                    f"servo {ident} did not settle at command {c:g} units "
                    f"(moved {abs(now - (last or now)):.3f} rad in the last 0.1 s): "
                    "is a known load on it?"
                )
            angles[i] = now - hang
    torque = mgl * np.sin(np.abs(angles)) * np.sign(cmd)
    torque[np.abs(torque) < 1e-12] = 0.0
    rows = np.column_stack([np.abs(cmd), np.degrees(np.abs(angles)), np.abs(torque)])
    fit = fit_torque_speed(rows) if np.count_nonzero(rows[:, 2]) >= 2 else None
    return TorqueSpeedResult(command_units=cmd, angle=angles, torque=torque, fit=fit, mgl=mgl)


def leg_mgl(g: float = 9.81) -> float:
    """``m·g·L_CG`` of one gymnast leg: half the legs link of the robot data (Table 4.1).

    Table 3.1's torques over ``sin`` of their angles give 0.328 N·m: one leg (288.2 g at
    116.3 mm) gives 0.3289 N·m, the pair twice that.
    """
    from bioloid.robots import load_chain_robot

    legs = load_chain_robot("gymnast").links[-1]
    return 0.5 * legs.mass * g * legs.com_distance
