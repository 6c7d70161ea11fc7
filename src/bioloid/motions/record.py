"""A trajectory (poses with times) written as ``.mtn`` pages that RoboPlus and the board play.

The board moves from pose to pose, so a sampled trajectory becomes one step a sample: step
``k`` reaches pose ``k`` at its time. The decisions (docs/motions.md):

* Times are rounded to the board's 8 ms unit cumulatively (each pose's arrival within 4 ms
  of its time, no drift); two poses closer than one unit are refused.
* The first pose is reached ``lead`` seconds after the page starts, from wherever the robot
  stands.
* A gap longer than a step's 2.040 s is split into equal steps with poses interpolated on the
  straight line, which the board plays as the same motion (inertial force 0, no ramps).
* A page holds 7 steps: a longer trajectory fills consecutive pages linked by ``next``.
* Servos the trajectory does not give hold their ready-pose ticks (slots 19-26: 512).
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from bioloid.errors import InputError, MotionFileError
from bioloid.motions.mtn import (
    MAX_NAME,
    MAX_PAGES,
    MAX_STEPS,
    MAX_UNITS,
    SLOTS,
    TIME_UNIT,
    MotionFile,
    Page,
    Step,
)
from bioloid.motions.stock import READY
from bioloid.units import FloatArray


@dataclass(frozen=True)
class Trajectory:
    """Poses with times, as read from a file.

    Attributes
    ----------
    t
        Times (s), strictly increasing, shape (N,).
    ids
        The servo ids of the columns.
    values
        The poses, shape (N, len(ids)): joint angles (rad) or ticks, by ``units``.
    units
        ``"rad"`` or ``"ticks"``.
    """

    t: FloatArray
    ids: tuple[int, ...]
    values: FloatArray
    units: str


def _check_ids(ids: Sequence[int]) -> tuple[int, ...]:
    out = tuple(ids)
    if not out or len(set(out)) != len(out) or not all(1 <= i <= SLOTS for i in out):
        raise InputError(f"servo ids must be distinct ids in 1..{SLOTS}, got {list(out)}")
    return out


def read_trajectory(path: str | Path, units: str = "rad") -> Trajectory:
    """Read a trajectory: a CSV with a header ``t,1,2,...`` (servo ids) or a JSON object
    ``{"t": [...], "ids": [...], "poses": [[...], ...]}``.

    Parameters
    ----------
    path
        The file (``.csv`` or ``.json``).
    units
        ``"rad"`` (the humanoid's joint angles) or ``"ticks"``.
    """
    if units not in ("rad", "ticks"):
        raise InputError(f"--units must be 'rad' or 'ticks', got {units!r}")
    p = Path(path)
    if p.suffix.lower() == ".json":
        data = json.loads(p.read_text(encoding="utf-8"))
        if not isinstance(data, dict) or not {"t", "poses"} <= set(data):
            raise InputError(f"{p}: expected a JSON object with 't' and 'poses' (and 'ids')")
        t = data["t"]
        rows = data["poses"]
        ids = data.get("ids", list(range(1, len(rows[0]) + 1) if rows else []))
    elif p.suffix.lower() == ".csv":
        with p.open(newline="", encoding="utf-8") as fh:
            table = [r for r in csv.reader(fh) if r]
        if not table or table[0][0].strip() != "t":
            raise InputError(f"{p}: expected a header 't,ID,ID,...' (servo ids), got {table[:1]}")
        try:
            ids = [int(c) for c in table[0][1:]]
            t = [float(r[0]) for r in table[1:]]
            rows = [[float(v) for v in r[1:]] for r in table[1:]]
        except ValueError as exc:
            raise InputError(f"{p}: expected numbers and integer ids: {exc}") from None
    else:
        raise InputError(f"{p}: expected a .csv or .json trajectory, got {p.suffix!r}")
    return make_trajectory(t, rows, ids=ids, units=units)


def make_trajectory(
    t: ArrayLike, poses: ArrayLike, *, ids: Sequence[int] = tuple(range(1, 19)), units: str = "rad"
) -> Trajectory:
    """A checked :class:`Trajectory` from times, poses (N × len(ids)) and ids."""
    ids_ = _check_ids(ids)
    times = np.asarray(t, dtype=float)
    values = np.asarray(poses, dtype=float)
    if times.ndim != 1 or times.size == 0 or values.shape != (times.size, len(ids_)):
        raise InputError(
            f"expected N times and N poses of {len(ids_)} values, got times {times.shape} "
            f"and poses {values.shape}"
        )
    if not (np.all(np.isfinite(times)) and np.all(np.isfinite(values))):
        raise InputError("the trajectory holds a value that is not finite")
    if np.any(np.diff(times) <= 0):
        k = int(np.argmax(np.diff(times) <= 0))
        raise InputError(
            f"times must increase: pose {k + 2} at {times[k + 1]} s after {times[k]} s"
        )
    return Trajectory(times, ids_, values, units)


def _to_ticks(
    traj: Trajectory, q_to_ticks: Callable[[FloatArray], FloatArray] | None
) -> NDArray[np.int64]:
    """The poses as 26 ticks each (missing ids: ready pose, slots 19-26: 512)."""
    full = np.array(list(READY) + [512] * (SLOTS - len(READY)), dtype=float)
    out = np.tile(full, (len(traj.t), 1))
    cols = [i - 1 for i in traj.ids]
    if traj.units == "ticks":
        out[:, cols] = traj.values
    else:
        if q_to_ticks is None:
            raise InputError("poses in rad need the robot's joint data (q_to_ticks)")
        if any(i > len(READY) for i in traj.ids):
            raise InputError(f"joint angles (rad) exist for ids 1-{len(READY)}, got {traj.ids}")
        for k in range(len(traj.t)):
            q = np.zeros(len(READY))  # the servos not given keep their ready ticks
            q[cols] = traj.values[k]
            out[k, cols] = np.asarray(q_to_ticks(q), dtype=float)[cols]
    rounded = np.floor(out + 0.5)
    bad = np.argwhere((rounded < 0) | (rounded > 1023))
    if bad.size:
        k, slot = bad[0]
        raise InputError(
            f"pose {k + 1} (t = {traj.t[k]:g} s) puts id {slot + 1} at {out[k, slot]:.1f} ticks, "
            "outside 0..1023"
        )
    return rounded.astype(np.int64)


@dataclass(frozen=True)
class Recording:
    """What :func:`record_pages` wrote.

    Attributes
    ----------
    motion
        The motion file with the new pages.
    pages
        Their numbers, in play order.
    steps
        Steps written (more than the poses where long gaps were split).
    duration
        The pages' play time (s), the lead included.
    max_time_error
        The largest gap between a pose's time and its arrival on the board (s), ≤ 0.004.
    """

    motion: MotionFile
    pages: tuple[int, ...]
    steps: int
    duration: float
    max_time_error: float


def record_pages(
    traj: Trajectory,
    *,
    into: MotionFile | None = None,
    first: int = 1,
    name: str = "Recorded",
    lead: float = 1.0,
    compliance: int = 5,
    q_to_ticks: Callable[[FloatArray], FloatArray] | None = None,
) -> Recording:
    """Write ``traj`` as pages ``first``, ``first + 1``, ... of ``into`` (or of a new file).

    Parameters
    ----------
    traj
        The poses and times.
    into
        The file to add the pages to (its other pages are kept); a new 255-page file if None.
    first
        The first page's number.
    name
        The first page's name (the next ones add `` 2``, `` 3``, ...), at most 13 characters.
    lead
        Seconds to reach the first pose from the robot's pose when the page starts.
    compliance
        The compliance level 1-7 of every servo.
    q_to_ticks
        Joint angles (rad, ids 1-18 in order) → ticks, for a trajectory in rad.
    """
    ticks = _to_ticks(traj, q_to_ticks)
    if not (math.isfinite(lead) and lead > 0):
        raise InputError(f"--lead must be a positive number of seconds, got {lead!r}")
    arrival = np.concatenate([[lead], lead + traj.t - traj.t[0]])[1:]
    marks = np.floor(arrival / TIME_UNIT + 0.5).astype(np.int64)
    gaps = np.diff(np.concatenate([[0], marks]))
    if gaps[0] < 1:
        raise InputError(f"--lead must be at least {TIME_UNIT} s (the board's unit), got {lead!r}")
    if np.any(gaps < 1):
        k = int(np.argmax(gaps < 1))
        raise InputError(
            f"poses {k} and {k + 1} are {traj.t[k] - traj.t[k - 1]:.4f} s apart; the board's "
            f"time unit is {TIME_UNIT} s"
        )
    steps: list[Step] = []
    prev = ticks[0].astype(float)
    for k in range(len(traj.t)):
        n_split = math.ceil(gaps[k] / MAX_UNITS)
        units = [gaps[k] // n_split + (1 if j < gaps[k] % n_split else 0) for j in range(n_split)]
        done = 0
        for u in units:
            done += u
            frac = done / gaps[k]
            target = (
                ticks[k] if done == gaps[k] else np.floor(prev + (ticks[k] - prev) * frac + 0.5)
            )
            steps.append(Step(tuple(int(v) for v in target), 0.0, u * TIME_UNIT))
        prev = ticks[k].astype(float)
    chunks = [steps[i : i + MAX_STEPS] for i in range(0, len(steps), MAX_STEPS)]
    numbers = list(range(first, first + len(chunks)))
    if first < 1 or numbers[-1] > MAX_PAGES:
        raise InputError(
            f"{len(chunks)} pages from page {first} do not fit in pages 1..{MAX_PAGES}"
        )
    base = into if into is not None else MotionFile()
    pages = list(base.pages) + [Page()] * (numbers[-1] - len(base.pages))
    for j, (number, chunk) in enumerate(zip(numbers, chunks, strict=True)):
        label = name if j == 0 else f"{name[: MAX_NAME - len(str(j + 1)) - 1]} {j + 1}"
        nxt = number + 1 if j + 1 < len(chunks) else 0
        try:
            pages[number - 1] = Page(
                label, (compliance,) * SLOTS, next=nxt, inertial_force=0, steps=tuple(chunk)
            )
        except MotionFileError as exc:
            raise InputError(exc.message) from None
    motion = MotionFile(tuple(pages), base.enable, base.motor_type, base.version, base.newline)
    error = float(np.max(np.abs(marks * TIME_UNIT - arrival)))
    return Recording(motion, tuple(numbers), len(steps), float(marks[-1] * TIME_UNIT), error)


def recording_summary(rec: Recording, out: Path) -> dict[str, Any]:
    """The ``--json`` of ``motion record``."""
    return {
        "out": str(out),
        "pages": list(rec.pages),
        "names": [rec.motion.page(n).name for n in rec.pages],
        "steps": rec.steps,
        "duration": rec.duration,
        "max_time_error": rec.max_time_error,
    }
