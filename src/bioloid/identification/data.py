"""Reading identification data: a CSV with a header row, one column a signal."""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bioloid.errors import InputError
from bioloid.units import FloatArray

__all__ = ["IOData", "read_csv_columns", "read_io_data"]


def read_csv_columns(path: str | Path) -> dict[str, FloatArray]:
    """All columns of a CSV file with a header row, as float arrays (by column name).

    Raises
    ------
    InputError
        If the file is empty, has no header, rows of the wrong width, or a cell that is not
        a number (the message names the row and column). Empty cells and ``nan`` are read as
        NaN (checked by the caller).
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"{p}: no such file") from None
    except UnicodeDecodeError:
        raise InputError(f"{p}: not a text CSV file") from None
    rows = list(csv.reader(line for line in text.splitlines() if line.strip()))
    if not rows:
        raise InputError(f"{p}: empty file (expected a header row and data)")
    header = [h.strip() for h in rows[0]]
    if len(set(header)) != len(header) or any(not h for h in header):
        raise InputError(f"{p}: the header must name every column once, got {rows[0]!r}")
    data = np.full((len(rows) - 1, len(header)), np.nan)
    for i, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise InputError(f"{p}: row {i} has {len(row)} fields, the header has {len(header)}")
        for j, cell in enumerate(row):
            c = cell.strip()
            if c == "":
                continue
            try:
                data[i - 2, j] = float(c)
            except ValueError:
                raise InputError(
                    f"{p}: row {i}, column {header[j]!r}: {cell!r} is not a number"
                ) from None
    return {h: data[:, j].copy() for j, h in enumerate(header)}


@dataclass(frozen=True)
class IOData:
    """One input and one output signal with their sample time."""

    u: FloatArray
    y: FloatArray
    ts: float
    input_name: str
    output_name: str
    t: FloatArray | None = None


STEP_TOLERANCE = 0.1
"""The largest deviation of one step of a ``t`` column from its median, as a fraction of it,
that :func:`read_io_data` takes as evenly sampled (logged wall-clock times jitter)."""


def read_io_data(
    path: str | Path, input_name: str = "u", output_name: str = "y", ts: float | None = None
) -> IOData:
    """Input and output columns of a CSV; the sample time from ``ts`` or a ``t`` column.

    Raises
    ------
    InputError
        The same column as input and output, a missing column (the message lists those
        present), NaNs (first row named), no sample time, or a ``t`` column that is not
        evenly increasing (a step more than :data:`STEP_TOLERANCE` off the median: the
        message names the row and the deviation).
    """
    if input_name == output_name:
        raise InputError(
            f"the input and output columns are both {input_name!r}; expected two different "
            "columns (--input and --output)"
        )
    cols = read_csv_columns(path)
    for name in (input_name, output_name):
        if name not in cols:
            raise InputError(
                f"{path}: no column {name!r} (columns: {', '.join(cols)}); "
                "choose with --input/--output"
            )
    u, y = cols[input_name], cols[output_name]
    for name, arr in ((input_name, u), (output_name, y)):
        bad = np.flatnonzero(~np.isfinite(arr))
        if bad.size:
            raise InputError(
                f"{path}: column {name!r} has {bad.size} missing or non-finite values "
                f"(first at data row {bad[0] + 1})"
            )
    t = cols.get("t")
    if ts is not None:
        if not (isinstance(ts, (int, float)) and math.isfinite(ts) and ts > 0):
            raise InputError(f"--ts must be a positive number of seconds, got {ts!r}")
        step = float(ts)
    elif t is not None:
        if t.size < 2 or not np.all(np.isfinite(t)):
            raise InputError(f"{path}: column 't' must hold at least 2 finite times")
        d = np.diff(t)
        step = float(f"{float(np.median(d)):.9g}")  # the logged times carry rounding
        if not step > 0 or np.any(d <= 0):
            raise InputError(f"{path}: column 't' must increase strictly")
        dev = np.abs(d - step)
        worst = int(np.argmax(dev))
        if dev[worst] > STEP_TOLERANCE * step:
            raise InputError(
                f"{path}: column 't' is not evenly sampled: the step before data row {worst + 2} "
                f"is {d[worst]:.6g} s, {dev[worst]:.3g} s off the median step {step:.6g} s "
                f"(more than {STEP_TOLERANCE:.0%}); expected evenly spaced times: resample the "
                "data, or give --ts to take the rows as evenly spaced"
            )
    else:
        raise InputError(f"{path}: no 't' column; give the sample time with --ts")
    return IOData(u=u, y=y, ts=step, input_name=input_name, output_name=output_name, t=t)
