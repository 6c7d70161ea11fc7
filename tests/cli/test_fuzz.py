"""Issue 29: a fuzz test of the command line (hypothesis).

Hypothesis-generated robot files, experiment files, and every command given random option
values, in-process through ``bioloid.cli.main.main``: no exception escapes (a traceback),
the exit code is 0, 1 or 2, and a failure ends with one ``error: ...`` line (click's usage
errors: ``Error: ...``).

Cheap by default: ``BIOLOID_FUZZ_EXAMPLES`` examples a test (default 60); for a longer
run, ``BIOLOID_FUZZ_EXAMPLES=2000 pytest tests/cli/test_fuzz.py``. The options that set how
long a command works (durations, sample counts, cycles) are drawn from small or invalid
values only, so that no example runs long.

Not fuzzed, with the reason: ``bus serve`` (a server that runs until stopped; the bus
engineer's fault tests drive it), ``simulate swingup`` (a collocation solve of tens of
seconds whatever its options) and the interactive window of ``view`` (``--info`` is
always given).
"""

from __future__ import annotations

import contextlib
import io
import math
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import tomli_w
import typer
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bioloid.cli.main import app, main
from bioloid.robots.model import _builtin_text

EXAMPLES = int(os.environ.get("BIOLOID_FUZZ_EXAMPLES", "60"))
FUZZ = settings(
    max_examples=EXAMPLES,
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)

SKIP = {("bus", "serve"), ("simulate", "swingup")}

WORK = Path(tempfile.mkdtemp(prefix="bioloid-fuzz-"))  # every file a command may write


@pytest.fixture(scope="module", autouse=True)
def _remove_work() -> Iterator[None]:
    yield
    shutil.rmtree(WORK, ignore_errors=True)


# ---------------------------------------------------------------------------- values

ODD_FLOATS = st.sampled_from([math.nan, math.inf, -math.inf, -1.0, 0.0, 1e300, -1e-300, 1e9])
FLOATS = ODD_FLOATS | st.floats(-10, 10, allow_nan=False)
INTS = st.integers(-3, 12) | st.sampled_from([-1, 0, 2**31, 10**12])
# no "/", and never "." or "..": a text value that is taken as a path stays in WORK
TEXT = st.text(
    st.characters(blacklist_categories=("Cs", "Cc"), blacklist_characters="\x00/\\"),
    max_size=10,
).filter(lambda t: t.strip() not in (".", ".."))
# options that decide how long a command works: small or invalid only
SHORT_FLOATS = st.sampled_from([-1.0, 0.0, math.nan, math.inf, 0.02, 0.05, 0.1])
SHORT_INTS = st.sampled_from([-1, 0, 1, 2, 3])
SHORT = {"duration", "horizon", "hold", "settle", "hands_start"}
FEW = {"samples", "cycles", "steps", "servos", "workers", "retries", "pipeline"}

CHOICES: dict[str, list[str]] = {
    "controller": ["dlqr", "lqr", "identified", "robust", "nope"],
    "baseline": ["dlqr", "lqr", "nope"],
    "plant": ["planar", "mujoco", "moon"],
    "scenario": ["dlqr-10ms", "deadzone", "all-nonidealities", "nope"],
    "structure": ["arx", "armax", "oe", "bj", "xyz"],
    "engine": ["local", "xyz"],  # not dask: a LocalCluster a run costs seconds
    "view": ["controller", "real", "xyz"],
    "fmt": ["mjcf", "urdf", "stl"],
    "com": ["real", "axis", "mid"],
    "compensation": ["none", "hands", "table", "0.1,0.2,0.3", "0.1,x"],
    "x0": ["0.05,0,0,0,0,0", "1e300,0,0,0,0,0", "0,0", "a,b,c,d,e,f"],
    "signal": ["prbs", "steps", "chirp", "noise"],
    "exchange": ["sync", "read", "bulk", "nope"],
    "ids": ["1,2", "1-3", "x", "300"],
    "reg": ["goal_position", "present_position", "torque_enable", "nope"],
    "input_name": ["u", "y", "t", "x"],
    "output_name": ["u", "y", "t", "x"],
    "hands": ["passive", "nope"],
    "commands": ["100,200", "x"],
}
SUFFIXES = ["", ".csv", ".json", ".png", ".svg", ".txt", ".html", ".xml", ".gif", ".toml"]
FILES = {
    "out",
    "plot",
    "video",
    "html",
    "log",
    "save",
    "samples_csv",
    "outcomes",
    "record",
    "state",
    "identification",
    "validate",
    "data",
    "config",
    "port",
    "scheduler",
    "tcp",
    "pty",
}


def _io_csv() -> Path:
    path = WORK / "io.csv"
    if not path.exists():
        u = np.sign(np.sin(0.3 * np.arange(200)))
        y = np.convolve(u, [0.0, 0.5, 0.2])[:200]
        rows = (
            f"{k * 0.01:.10g},{a:.10g},{b:.10g}\n"
            for k, (a, b) in enumerate(zip(u, y, strict=True))
        )
        path.write_text("t,u,y\n" + "".join(rows))
    return path


def file_values(name: str) -> st.SearchStrategy[str]:
    """A file name in the fuzz folder (with some suffix), a missing folder, or text."""
    named = st.builds(
        lambda stem, suffix: str(WORK / f"{name}-{stem}{suffix}"),
        st.sampled_from(["a", "b"]),
        st.sampled_from(SUFFIXES),
    )
    fixed = [str(WORK / "missing" / "x.csv"), str(_io_csv()), str(WORK), ""]
    return named | st.sampled_from(fixed) | TEXT  # TEXT: relative to WORK


def robot_values() -> st.SearchStrategy[str]:
    return st.sampled_from(["gymnast", "humanoid", "nope", str(WORK / "none.toml")]) | TEXT


def values_for(name: str, kind: Any) -> st.SearchStrategy[Any]:
    if name in SHORT:
        return SHORT_FLOATS
    if name in FEW:
        return SHORT_INTS
    if name in CHOICES:
        return st.sampled_from(CHOICES[name]) | TEXT
    if name in FILES:
        return file_values(name)
    if name == "robot":
        return robot_values()
    if kind is int:
        return INTS
    if kind is float:
        return FLOATS
    return TEXT


def _kind(param: Any) -> Any:
    desc = getattr(param, "type_descriptor", None)
    return getattr(desc, "annotation", None)


def commands() -> list[tuple[tuple[str, ...], Any]]:
    out: list[tuple[tuple[str, ...], Any]] = []

    def walk(cmd: Any, path: tuple[str, ...]) -> None:
        if hasattr(cmd, "commands"):
            for name, sub in sorted(cmd.commands.items()):
                walk(sub, (*path, name))
        elif path not in SKIP:
            out.append((path, cmd))

    walk(typer.main.get_command(app), ())
    return out


COMMANDS = commands()


@st.composite
def argv_for(draw: st.DrawFn, path: tuple[str, ...], cmd: Any) -> list[str]:
    argv = list(path)
    tail: list[str] = []
    for p in cmd.params:
        if p.name in ("help",):
            continue
        kind = _kind(p)
        if getattr(p, "param_type_name", "") == "argument":
            value = draw(values_for(p.name, kind))
            if p.name == "value" or kind is float:
                value = draw(FLOATS)
            tail.append(str(value))
            continue
        if path == ("view",) and p.name == "info":
            argv.append("--info")
            continue
        if path == ("robustness",) and p.name == "basin":
            argv.append("--no-basin")  # 13 leans × 2 controllers: too long for a fuzz
            continue
        # options that set how long the command works are always given (their defaults
        # run for minutes), required ones always (else only the usage error is fuzzed)
        always = p.name in SHORT or p.name in FEW or getattr(p, "required", False)
        if not always and not draw(st.booleans()):
            continue
        if p.is_flag:
            opts = [*p.opts, *getattr(p, "secondary_opts", [])]
            argv.append(draw(st.sampled_from(opts)))
            continue
        argv += [p.opts[0], str(draw(values_for(p.name, kind)))]
    return argv + (["--"] if tail and any(t.startswith("-") for t in tail) else []) + tail


def run(argv: list[str]) -> tuple[int, str, str]:
    """``main(argv)`` in WORK (a relative output lands there), its output captured."""
    out, err = io.StringIO(), io.StringIO()
    with (
        contextlib.chdir(WORK),
        contextlib.redirect_stdout(out),
        contextlib.redirect_stderr(err),
    ):
        rc = main(argv)
    return rc, out.getvalue(), err.getvalue()


def check(argv: list[str]) -> int:
    """Run ``argv``; an exception escaping ``main`` fails the test with its traceback."""
    rc, _, err = run(argv)
    assert rc in (0, 1, 2), (argv, rc, err)
    assert "Traceback" not in err, (argv, err)
    if rc:
        last = err.strip().splitlines()[-1] if err.strip() else ""
        assert last.startswith(("error: ", "Error: ")), (argv, rc, err)
    return rc


# ---------------------------------------------------------------------------- robot files

NUMBERISH = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(2**63), 2**63 - 1),
    st.sampled_from([0.1, 0.05, 0.3, 1e-3]),
)
ANY_VALUE = st.one_of(NUMBERISH, st.booleans(), TEXT, st.lists(NUMBERISH, max_size=4))


def link(i: int) -> st.SearchStrategy[dict[str, Any]]:
    good = {
        "name": f"l{i}",
        "length": 0.1,
        "com_distance": 0.05,
        "mass": 0.3,
        "inertia": 0.001,
    }
    return st.dictionaries(
        st.sampled_from([*good, "gamma_deg", "epsilon_deg", "joint"]), ANY_VALUE, max_size=3
    ).map(lambda bad: {**good, **bad})


def joint(i: int) -> st.SearchStrategy[dict[str, Any]]:
    good: dict[str, Any] = {"name": f"j{i}", "actuated": i > 0}
    keys = ["actuated", "lower_deg", "upper_deg", "friction", "servos", "servo_ids", "name"]
    ids = st.lists(st.integers(-2, 300), max_size=3)
    return st.dictionaries(st.sampled_from(keys), ANY_VALUE | ids, max_size=3).map(
        lambda bad: {**good, **bad}
    )


@st.composite
def robot_documents(draw: st.DrawFn) -> dict[str, Any]:
    n = draw(st.integers(0, 4))
    doc: dict[str, Any] = {"name": "fuzz"}
    if n:
        doc["links"] = [draw(link(i)) for i in range(n)]
    if draw(st.booleans()):
        doc["joints"] = [draw(joint(i)) for i in range(draw(st.integers(0, n + 1)))]
    tables = {
        "bar": ["position", "friction", "radius"],
        "gyro": ["body", "resolution_deg_s", "steps"],
    }
    for table, keys in tables.items():
        if draw(st.booleans()):
            doc[table] = draw(st.dictionaries(st.sampled_from(keys), ANY_VALUE, max_size=3))
    for key in ("gravity", "description"):
        if draw(st.booleans()):
            doc[key] = draw(ANY_VALUE)
    if draw(st.integers(0, 4)) == 0:  # now and then a table that is not one
        doc[draw(st.sampled_from(["links", "joints", "bar", "gyro"]))] = draw(ANY_VALUE)
    return doc


def _toml(doc: dict[str, Any]) -> bytes:
    def clean(v: Any) -> Any:  # TOML has no integers beyond 64 bits, and no None
        if isinstance(v, dict):
            return {k: clean(x) for k, x in v.items()}
        if isinstance(v, list):
            return [clean(x) for x in v]
        return v

    return tomli_w.dumps(clean(doc)).encode()


@FUZZ
@given(
    doc=robot_documents(),
    raw=st.none() | st.binary(max_size=40),
    command=st.sampled_from(["lqr", "linearize", "show", "export"]),
)
def test_fuzz_robot_files(doc: dict[str, Any], raw: bytes | None, command: str) -> None:
    path = WORK / "robot.toml"
    path.write_bytes(raw if raw is not None else _toml(doc))
    argv = {
        "lqr": ["lqr", str(path), "--json"],
        "linearize": ["linearize", str(path), "--ts", "0.01", "--json"],
        "show": ["model", "show", str(path), "--json"],
        "export": ["model", "export", str(path), "-o", str(WORK / "robot.xml")],
    }[command]
    check(argv)


def test_the_gymnast_copy_passes_the_fuzz_check() -> None:
    """The fuzz harness itself: a valid robot file goes through with exit code 0."""
    path = WORK / "gymnast.toml"
    path.write_text(_builtin_text("gymnast"))
    assert check(["lqr", str(path), "--json"]) == 0


# ---------------------------------------------------------------------------- configs

CONFIG_KEYS = {
    "scenario": st.sampled_from(CHOICES["scenario"]) | ANY_VALUE,
    "duration": ANY_VALUE,
    "seed": ANY_VALUE,
    "controller": st.sampled_from(CHOICES["controller"]) | ANY_VALUE,
    "ts": ANY_VALUE,
    "compensation": st.sampled_from(CHOICES["compensation"]) | ANY_VALUE,
    "deadzone": ANY_VALUE,
    "friction": st.booleans() | ANY_VALUE,
    "bar_friction": ANY_VALUE,
    "encoder": st.booleans() | ANY_VALUE,
    "gyro": st.booleans() | ANY_VALUE,
    "plant": st.sampled_from(["planar", "moon"]) | ANY_VALUE,
    "x0": st.lists(NUMBERISH, min_size=5, max_size=7) | ANY_VALUE,
    "out": file_values("out") | ANY_VALUE,
    "plot": file_values("plot") | ANY_VALUE,
    "html": file_values("html") | ANY_VALUE,
    "no-such-option": ANY_VALUE,
}


@FUZZ
@given(
    options=st.dictionaries(st.sampled_from(sorted(CONFIG_KEYS)), st.none(), max_size=6).flatmap(
        lambda keys: st.fixed_dictionaries({k: CONFIG_KEYS[k] for k in keys})
    ),
    section=st.booleans(),
)
def test_fuzz_experiment_files(options: dict[str, Any], section: bool) -> None:
    exp = WORK / "exp.toml"
    exp.write_bytes(_toml({"simulate": options} if section else options))
    # the flag wins over the file's duration (whose type is still checked): short runs
    check(["simulate", "handstand", "--config", str(exp), "--duration", "0.05", "--json"])


# ---------------------------------------------------------------------------- commands


@FUZZ
@given(data=st.data(), which=st.sampled_from(range(len(COMMANDS))))
def test_fuzz_every_command(data: st.DataObject, which: int) -> None:
    path, cmd = COMMANDS[which]
    check(data.draw(argv_for(path, cmd), label=" ".join(path)))


def test_the_fuzz_writes_only_in_its_folder() -> None:
    """A relative output (``report thesis --out x``) lands in WORK, not in the checkout."""
    check(["model", "export", "gymnast", "-o", "fuzz-export.xml"])
    assert (WORK / "fuzz-export.xml").is_file()
    assert not Path("fuzz-export.xml").exists()


def test_the_fuzz_reaches_every_command_but_the_skipped() -> None:
    names = {" ".join(p) for p, _ in COMMANDS}
    assert {"lqr", "identify", "robustness", "recovery", "simulate handstand"} <= names
    assert len(names) >= 20 and not names & {" ".join(p) for p in SKIP}
