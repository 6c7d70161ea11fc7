"""Excitation signals for identification: PRBS, steps and chirp (all seeded or deterministic)."""

from __future__ import annotations

import math

import numpy as np
import scipy.signal
from numpy.typing import ArrayLike

from bioloid.errors import InputError
from bioloid.units import FloatArray

__all__ = ["SIGNALS", "chirp", "make_signal", "prbs", "steps"]

SIGNALS = ("prbs", "steps", "chirp")


def _positive_int(name: str, value: int) -> int:
    if not isinstance(value, int) or isinstance(value, bool) or value < 1:
        raise InputError(f"{name} must be a positive integer, got {value!r}")
    return value


def _finite(name: str, value: float) -> float:
    if not isinstance(value, (int, float)) or not math.isfinite(value):
        raise InputError(f"{name} must be a finite number, got {value!r}")
    return float(value)


def prbs(
    n: int,
    amplitude: float = 1.0,
    *,
    clock: int = 1,
    order: int = 10,
    offset: float = 0.0,
    seed: int = 0,
) -> FloatArray:
    """A maximum-length pseudo-random binary sequence of ``n`` samples.

    Parameters
    ----------
    n
        Number of samples.
    amplitude
        The signal takes ``offset ± amplitude``.
    clock
        Samples each bit is held (the sequence's bandwidth is about ``1/(clock·Ts)``).
    order
        Bits of the shift register: the sequence repeats every ``2**order − 1`` bits.
    offset
        Mean level.
    seed
        Picks the initial register state (deterministic).
    """
    _positive_int("n", n)
    _positive_int("clock", clock)
    if not isinstance(order, int) or not 2 <= order <= 32:
        raise InputError(f"PRBS order must be an integer in 2..32, got {order!r}")
    rng = np.random.default_rng(seed)
    state = rng.integers(0, 2, size=order)
    if not state.any():
        state[0] = 1
    bits_needed = -(-n // clock)
    period = 2**order - 1
    seq, _ = scipy.signal.max_len_seq(order, state=state, length=min(bits_needed, period))
    if bits_needed > period:
        seq = np.resize(seq, bits_needed)
    held = np.repeat(2.0 * seq.astype(float) - 1.0, clock)[:n]
    return offset + _finite("amplitude", amplitude) * held


def steps(n: int, levels: ArrayLike, hold: int) -> FloatArray:
    """Piecewise-constant steps cycling through ``levels``, each held ``hold`` samples."""
    _positive_int("n", n)
    _positive_int("hold", hold)
    lv = np.asarray(levels, dtype=float).ravel()
    if lv.size == 0 or not np.all(np.isfinite(lv)):
        raise InputError(f"step levels must be a non-empty list of finite numbers, got {levels!r}")
    idx = (np.arange(n) // hold) % lv.size
    out: FloatArray = lv[idx]
    return out


def chirp(
    n: int,
    ts: float,
    f0: float,
    f1: float,
    amplitude: float = 1.0,
    *,
    method: str = "logarithmic",
) -> FloatArray:
    """A swept sine from ``f0`` to ``f1`` Hz over ``n`` samples of ``ts`` seconds."""
    _positive_int("n", n)
    if not (_finite("ts", ts) > 0 and _finite("f0", f0) > 0 and _finite("f1", f1) > 0):
        raise InputError(f"chirp needs ts, f0, f1 > 0, got ts={ts}, f0={f0}, f1={f1}")
    if max(f0, f1) >= 0.5 / ts:
        raise InputError(
            f"chirp frequencies must stay below Nyquist {0.5 / ts:g} Hz, got {f0}, {f1}"
        )
    if method not in ("linear", "logarithmic"):
        raise InputError(f"chirp method must be linear or logarithmic, got {method!r}")
    t = np.arange(n) * ts
    t1 = max(t[-1], ts)
    out: FloatArray = _finite("amplitude", amplitude) * scipy.signal.chirp(
        t, f0=f0, t1=t1, f1=f1, method=method
    )
    return out


def make_signal(kind: str, n: int, ts: float, amplitude: float, *, seed: int = 0) -> FloatArray:
    """The named excitation with the defaults the servo experiment uses.

    ``prbs``: clock 3 samples (bandwidth ≈ 33 Hz at 10 ms); ``steps``: ±amplitude and
    ±amplitude/2 held 0.5 s; ``chirp``: 0.1 Hz to 10 Hz, logarithmic.
    """
    if kind == "prbs":
        return prbs(n, amplitude, clock=3, order=10, seed=seed)
    if kind == "steps":
        hold = max(1, round(0.5 / ts))
        return steps(n, [amplitude, -amplitude / 2, amplitude / 2, -amplitude], hold)
    if kind == "chirp":
        return chirp(n, ts, 0.1, min(10.0, 0.4 / ts), amplitude)
    raise InputError(f"signal must be one of {', '.join(SIGNALS)}, got {kind!r}")
