"""Experiment files and run records: any run can be written down, and any figure made again.

An experiment is a TOML file holding the options a command's flags take, under the flags'
names (``--duration 10`` is ``duration = 10``; ``--no-encoder`` is ``encoder = false``; dashes
and underscores are interchangeable)::

    # exp.toml, for `bioloid simulate handstand --config exp.toml`
    scenario = "compensated-all"
    duration = 10.0
    seed = 7

A run record is a JSON file written beside a run's results: the configuration, the seed, the
package version (and those of the libraries that decide the numbers), the command line, and
the results, so that the run can be repeated.
"""

from __future__ import annotations

import dataclasses
import json
import math
import platform
import sys
import tomllib
from collections.abc import Iterable, Mapping
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from bioloid.errors import ConfigError
from bioloid.io import atomic_write_text

__all__ = ["RECORD_FORMAT", "load_config", "read_run_record", "write_run_record"]

RECORD_FORMAT = "bioloid-run-record/1"
"""The ``format`` field of the run records this version writes."""

_LIBRARIES = ("numpy", "scipy", "mujoco", "control")


def _norm(key: str) -> str:
    return key.strip().replace("-", "_")


OptionType = str
"""The kind of value an option takes in an experiment file: ``"float"`` (a number),
``"int"`` (an integer), ``"bool"`` (``true``/``false``), ``"str"`` (a string) or
``"numbers"`` (a string of comma-separated numbers, or a TOML array of numbers)."""

_KINDS: dict[str, str] = {
    "float": "a number",
    "int": "an integer",
    "bool": "true or false (a TOML boolean, not a string)",
    "str": "a string",
    "numbers": "a TOML array of numbers or a string of comma-separated numbers",
}


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _check_type(where: str, key: str, value: Any, kind: str) -> Any:
    ok = {
        "float": _is_number(value),
        "int": isinstance(value, int) and not isinstance(value, bool),
        "bool": isinstance(value, bool),
        "str": isinstance(value, str),
        "numbers": isinstance(value, str)
        or (isinstance(value, list) and all(_is_number(v) for v in value)),
    }.get(kind, True)
    if not ok:
        raise ConfigError(f"{where}: option {key!r} must be {_KINDS[kind]}, got {value!r}")
    return float(value) if kind == "float" else value


def load_config(
    path: str | Path,
    allowed: Iterable[str],
    section: str | None = None,
    *,
    types: Mapping[str, OptionType] | None = None,
) -> dict[str, Any]:
    """Read the options of an experiment file.

    Parameters
    ----------
    path
        The TOML file.
    allowed
        The option names the command accepts (its flags' names, with dashes or underscores).
    section
        Read the options from the table ``[section]`` when the file has one (one file can
        then hold the options of several commands); otherwise from the top level.
    types
        The kind of value each option takes (:data:`OptionType`, by the name spelled as in
        ``allowed``); a value of another type is refused, naming the option, the value and
        the kind expected. Options not listed are not checked.

    Returns
    -------
    dict
        Option name (spelled as in ``allowed``) to value, only the options the file sets.

    Raises
    ------
    ConfigError
        (an :class:`~bioloid.errors.InputError`) if the file does not exist or cannot be
        read, is not valid TOML (the message gives the line), sets an option that is not
        in ``allowed`` (the message names it and lists the allowed ones), or one of the wrong
        type (``types``).

    Examples
    --------
    >>> import pathlib, tempfile
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "exp.toml"
    >>> _ = p.write_text('scenario = "dlqr-10ms"\\nduration = 2.0\\n')
    >>> load_config(p, {"scenario", "duration", "seed"})
    {'scenario': 'dlqr-10ms', 'duration': 2.0}
    """
    path = Path(path)
    spelled = {_norm(a): a for a in allowed}
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(f"config file {path} does not exist") from None
    except IsADirectoryError:
        raise ConfigError(f"config file {path} is a folder, expected a TOML file") from None
    except UnicodeDecodeError:
        raise ConfigError(f"config file {path} is not UTF-8 text") from None
    except OSError as exc:
        raise ConfigError(f"config file {path} cannot be read: {exc.strerror}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"config file {path} is not valid TOML: {exc}") from None
    where = str(path)
    if section is not None and isinstance(data.get(section), dict):
        data = data[section]
        where = f"{path} [{section}]"
    out: dict[str, Any] = {}
    for key, value in data.items():
        name = spelled.get(_norm(key))
        if name is None:
            choices = ", ".join(sorted(spelled.values())) or "(none)"
            raise ConfigError(f"{where}: unknown option {key!r}; allowed options: {choices}")
        if name in out:
            raise ConfigError(f"{where}: option {key!r} is set twice")
        kind = (types or {}).get(name)
        out[name] = value if kind is None else _check_type(where, key, value, kind)
    return out


def _jsonable(obj: Any) -> Any:
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return _jsonable(dataclasses.asdict(obj))
    if isinstance(obj, Mapping):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple, set, frozenset)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        f = float(obj)
        return f if math.isfinite(f) else None
    if isinstance(obj, (complex, np.complexfloating)):
        c = complex(obj)
        return {"real": c.real, "imag": c.imag}
    if obj is None or isinstance(obj, str):
        return obj
    if isinstance(obj, Path):
        return str(obj)
    raise ConfigError(f"run record: cannot store a value of type {type(obj).__name__}: {obj!r}")


def _versions() -> dict[str, str]:
    out = {"bioloid": _version("bioloid"), "python": platform.python_version()}
    for lib in _LIBRARIES:
        out[lib] = _version(lib)
    return out


def _version(dist: str) -> str:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return "not installed"


def write_run_record(
    path: str | Path,
    config: Mapping[str, Any],
    seed: int | None,
    results: Any,
) -> Path:
    """Write a run's results with everything needed to repeat it, as JSON (atomically).

    Parameters
    ----------
    path
        The record's file (``.json`` by convention, e.g. ``run.json`` beside ``run.csv``).
    config
        The options the run used (what :func:`load_config` returns, merged with the flags).
    seed
        The seed of the run's randomness (``None`` for a deterministic run).
    results
        The results: numbers, arrays, mappings, lists or frozen dataclasses of those.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    InputError
        If the folder of ``path`` does not exist or is not writable, or a value cannot be
        stored; nothing is written then.

    Notes
    -----
    The record holds ``format``, ``created`` (UTC, ISO 8601), ``command`` (the command line),
    ``versions`` (bioloid, Python, numpy, scipy, mujoco, control), ``seed``, ``config`` and
    ``results``. Non-finite floats are stored as ``null``.
    """
    record = {
        "format": RECORD_FORMAT,
        "created": datetime.now(UTC).isoformat(timespec="seconds"),
        "command": [Path(sys.argv[0]).name, *sys.argv[1:]] if sys.argv else [],
        "versions": _versions(),
        "seed": None if seed is None else int(seed),
        "config": _jsonable(dict(config)),
        "results": _jsonable(results),
    }
    text = json.dumps(record, indent=2, allow_nan=False) + "\n"
    return atomic_write_text(path, text)


def read_run_record(path: str | Path) -> dict[str, Any]:
    """Read a record written by :func:`write_run_record`.

    Parameters
    ----------
    path
        The record's JSON file.

    Returns
    -------
    dict
        The record: ``format``, ``created``, ``command``, ``versions``, ``seed``, ``config``,
        ``results``.

    Raises
    ------
    ConfigError
        If the file does not exist, is not JSON, or is not a bioloid run record.
    """
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(f"run record {path} does not exist") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"run record {path} is not valid JSON: {exc}") from None
    if not isinstance(data, dict) or data.get("format") != RECORD_FORMAT:
        raise ConfigError(f"{path} is not a bioloid run record (format {RECORD_FORMAT!r})")
    return data
