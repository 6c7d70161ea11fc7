"""Shared helpers of the command line: JSON output, progress, number lists, controller names,
option groups.

(Atomic files: :mod:`bioloid.io`.)
"""

from __future__ import annotations

import dataclasses
import functools
import inspect
import json
import math
import os
import sys
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any, TypeVar, get_type_hints

import numpy as np
from rich.console import Console
from rich.table import Table

from bioloid.errors import InputError

_F = TypeVar("_F", bound=Callable[..., Any])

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


def option_groups(command: _F) -> _F:
    """Let ``command`` take options declared once, in a dataclass, as one argument.

    A parameter of ``command`` annotated with a dataclass (an *option group*: each field a
    typer option, ``Annotated`` or with a ``typer.Option`` default) stands, for typer, for
    the group's fields in its place; the command is called with one instance of the group
    built from them. So options that several commands share (a bus link, an output file)
    are written once, with their defaults and checks, and read as ``link.port``.

    Parameters
    ----------
    command
        A typer command function; its parameter names and the groups' field names must
        all differ.

    Returns
    -------
    callable
        The command, with the signature typer reads (every option keyword-only).
    """
    own = inspect.signature(command, eval_str=True)
    keyword = inspect.Parameter.KEYWORD_ONLY
    groups: dict[str, Any] = {}
    params: list[inspect.Parameter] = []
    for p in own.parameters.values():
        if not (dataclasses.is_dataclass(p.annotation) and isinstance(p.annotation, type)):
            params.append(p.replace(kind=keyword))
            continue
        groups[p.name] = p.annotation
        hints = get_type_hints(p.annotation, include_extras=True)
        for f in dataclasses.fields(p.annotation):
            default = inspect.Parameter.empty if f.default is dataclasses.MISSING else f.default
            params.append(inspect.Parameter(f.name, keyword, default=default))
            params[-1] = params[-1].replace(annotation=hints[f.name])

    @functools.wraps(command)
    def run(**given: Any) -> Any:
        for name, group in groups.items():
            fields = [f.name for f in dataclasses.fields(group)]
            given[name] = group(**{f: given.pop(f) for f in fields})
        return command(**given)

    run.__signature__ = own.replace(parameters=params)  # type: ignore[attr-defined]
    return run  # type: ignore[return-value]
