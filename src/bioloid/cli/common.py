"""Shared helpers of the command line: JSON output, progress, number lists, controller names.

(Atomic files: :mod:`bioloid.io`.)
"""

from __future__ import annotations

import json
import math
import os
import sys
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console
from rich.table import Table

from bioloid.errors import InputError

console = Console()
err_console = Console(stderr=True)


def to_jsonable(obj: Any) -> Any:
    """Convert numpy arrays, complex numbers and dataclass-like values to JSON types.

    Complex numbers with a zero imaginary part become floats; others become
    ``{"real": re, "imag": im}``. Non-finite floats become ``null``.
    """
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, (np.bool_, bool)):
        return bool(obj)
    if isinstance(obj, (np.integer, int)):
        return int(obj)
    if isinstance(obj, (complex, np.complexfloating)):
        c = complex(obj)
        if abs(c.imag) <= 1e-12 * max(1.0, abs(c.real)):
            return to_jsonable(c.real)
        return {"real": c.real, "imag": c.imag}
    if isinstance(obj, (float, np.floating)):
        f = float(obj)
        return f if math.isfinite(f) else None
    if isinstance(obj, Path):
        return str(obj)
    return obj


def emit_json(obj: Any) -> None:
    """Print ``obj`` as JSON on standard output."""
    sys.stdout.write(json.dumps(to_jsonable(obj), indent=2) + "\n")
    sys.stdout.flush()


def new_table(title: str, columns: Iterable[str], **options: Any) -> Table:
    """A rich table titled ``title`` with ``columns`` (``options`` for each, e.g. ``justify``)."""
    t = Table(title=title)
    for col in columns:
        t.add_column(col, **options)
    return t


def progress_enabled() -> bool:
    """Progress bars only on an interactive terminal, never in a pipe or under CI."""
    return sys.stderr.isatty() and not os.environ.get("CI")


def floats(text: str, n: int, what: str) -> tuple[float, ...]:
    """Parse ``n`` comma-separated finite numbers (``what`` names the option in the error)."""
    try:
        vals = tuple(float(v) for v in str(text).replace(" ", "").split(","))
    except ValueError:
        raise InputError(f"{what} must be {n} comma-separated numbers, got {text!r}") from None
    if len(vals) != n or not all(math.isfinite(v) for v in vals):
        raise InputError(f"{what} must be {n} comma-separated finite numbers, got {text!r}")
    return vals


def check_controller_name(
    name: str, message: str = "--controller {name!r}: expected one of {names}"
) -> str:
    """Return ``name`` if the controller registry knows it, else raise.

    Parameters
    ----------
    name
        The controller name given on the command line.
    message
        The error, formatted with ``name`` and ``names`` (the registry's names, sorted).

    Raises
    ------
    InputError
        ``message`` when ``name`` is not a registered controller.
    """
    from bioloid.control.registry import controller_names

    names = controller_names()
    if name not in names:
        raise InputError(message.format(name=name, names=names))
    return name
