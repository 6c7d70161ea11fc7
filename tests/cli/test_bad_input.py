"""Issue 29, "Bad input, everywhere": every case through the real CLI (``bioloid.cli.main``).

Each one exits 2 with one line ``error: ...`` that names the bad value and what was expected,
no traceback, no Python warning (recorded, not only filtered), and no output file. One
subprocess test checks the same on the real standard error of the ``bioloid`` process.
"""

from __future__ import annotations

import os
import subprocess
import sys
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from bioloid.cli.main import main
from bioloid.robots.model import _builtin_text

GYMNAST = _builtin_text("gymnast")

ONE_PASSIVE_LINK = """name = "one"
[[links]]
name = "a"
length = 0.1
com_distance = 0.05
mass = 0.3
inertia = 0.001
[[joints]]
name = "j"
actuated = false
"""


def _edit(old: str, new: str, count: int = 1) -> Callable[[], bytes]:
    def make() -> bytes:
        assert old in GYMNAST, old
        return GYMNAST.replace(old, new, count).encode()

    return make


def _no_joints() -> bytes:
    head = GYMNAST.split("[[joints]]")[0]
    return head.replace("gravity = 9.81", "gravity = 9.81\njoints = []", 1).encode()


BAR = "position = [0.0065, 0.144, 0.0]"
BAR_FRICTION = "friction = 0.3          # N"

# (robot file, the words of the one-line message)
ROBOTS: dict[str, tuple[Callable[[], bytes], list[str]]] = {
    "not utf-8": (
        lambda: b'name = "\xff\xfe"\n' + GYMNAST.encode(),
        ["is not UTF-8 text", "byte 0xff", "expected a UTF-8 TOML file"],
    ),
    "bar position a string": (
        _edit(BAR, 'position = "here"'),
        ["[bar]: position must be 3 finite numbers", "got 'here'"],
    ),
    "bar position of 2": (
        _edit(BAR, "position = [1.0, 2.0]"),
        ["[bar]: position must be 3 finite numbers", "got [1.0, 2.0]"],
    ),
    "bar friction nan": (
        _edit(BAR_FRICTION, "friction = nan # N"),
        ["[bar]: friction must be a finite number", "got nan"],
    ),
    "bar friction negative": (
        _edit(BAR_FRICTION, "friction = -1 # N"),
        ["[bar]: friction must be >= 0 N·m·s/rad", "got -1"],
    ),
    "joint friction nan": (
        _edit("friction = 0.3\nservos = 0", "friction = nan\nservos = 0"),
        ["joint 'hands': friction must be a finite number", "got nan"],
    ),
    "gyro resolution 0": (
        _edit("resolution_deg_s = 10.0", "resolution_deg_s = 0"),
        ["[gyro]: resolution_deg_s must be positive", "got 0"],
    ),
    "gyro on no body": (
        _edit('body = "torso"', 'body = "head"'),
        ["[gyro]: body 'head' is not a link", "['arms', 'torso', 'legs']"],
    ),
    "two joints on the same servo": (
        _edit("servo_ids = [11, 12]", "servo_ids = [1, 2]"),
        ["joint 'hips': servo id 1 is already used by joint 'shoulders'", "every servo id once"],
    ),
    "actuated a string": (
        _edit("actuated = true", 'actuated = "yes"'),
        ["joint 'shoulders': actuated must be true or false", "got 'yes'"],
    ),
    "a link of 5e14 m": (  # found by tests/cli/test_fuzz.py: numpy's LinAlgError before
        lambda: (
            GYMNAST.replace("length = 0.1158", "length = 4.9e14")
            .replace("gravity = 9.81", "gravity = 0.0")
            .encode()
        ),
        ["mass matrix at the equilibrium is singular", "lengths 0.144 to 4.9e+14 m"],
    ),
    "no joints": (_no_joints, ["needs one [[joints]] table per link (3), got 0"]),
    "no links": (
        lambda: GYMNAST.split("[[links]]")[0].encode(),
        ["needs at least one [[links]] table (n >= 1), got n = 0"],
    ),
}


def run(
    argv: list[str], capsys: pytest.CaptureFixture[str]
) -> tuple[int, str, str, list[warnings.WarningMessage]]:
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        rc = main(argv)
    out, err = capsys.readouterr()
    return rc, out, err, list(seen)


def assert_refused(
    argv: list[str],
    words: list[str],
    capsys: pytest.CaptureFixture[str],
    outputs: tuple[Path, ...] = (),
) -> None:
    rc, out, err, seen = run(argv, capsys)
    assert rc == 2, (rc, err)
    assert err.startswith("error: ") and err.count("\n") == 1, err
    for w in words:
        assert w in err, (w, err)
    assert "Traceback" not in err and out == ""
    assert not seen, [str(w.message) for w in seen]
    for path in outputs:
        assert not path.exists(), path
        assert not list(path.parent.glob(f"{path.name}*")), list(path.parent.iterdir())


@pytest.mark.parametrize("case", sorted(ROBOTS))
def test_a_bad_robot_file_is_one_line(
    case: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    make, words = ROBOTS[case]
    robot = tmp_path / "robot.toml"
    robot.write_bytes(make())
    loader = case != "a link of 5e14 m"  # the loader's messages name the file
    assert_refused(["lqr", str(robot)], [str(robot), *words] if loader else words, capsys)
    if loader:  # (the export does not invert the mass matrix)
        xml = tmp_path / "robot.xml"
        assert_refused(["model", "export", str(robot), "-o", str(xml)], words, capsys, (xml,))


def test_lqr_of_a_robot_with_nothing_actuated(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    robot = tmp_path / "one.toml"
    robot.write_text(ONE_PASSIVE_LINK)
    words = ["no actuated joint", "an LQR needs at least one input"]
    assert_refused(["lqr", str(robot)], words, capsys)
    assert_refused(["lqr", str(robot), "--ts", "0.01"], words, capsys)


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["lqr", "--q", "inf"], ["Q must be finite, got inf"]),
        (["lqr", "--q", "1e300"], ["Q = 1e+300 is too large", "at most 1e+12"]),
        (["lqr", "--r", "nan"], ["R must be finite, got nan"]),
        (["lqr", "--ts", "0.01", "--q", "1e300"], ["Q = 1e+300 is too large"]),
        (["lqr", "--r", "1e-300"], ["no stabilising LQR solution", "R = 1e-300"]),
        (["lqr", "--view", "xyz"], ["--view 'xyz': expected 'controller' or 'real'"]),
        (["linearize", "--view", "xyz"], ["--view 'xyz': expected 'controller' or 'real'"]),
        (["lqr", "--ts", "1e9"], ["Ts = 1e+09 s", "overflows", "expected Ts below 33 s"]),
        (["linearize", "--ts", "1e9"], ["Ts = 1e+09 s", "expected Ts below 33 s"]),
    ],
)
def test_lqr_and_linearize_options(
    argv: list[str], words: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    assert_refused(argv, words, capsys)


def test_lqr_refuses_a_chain_above_the_stated_size(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from bioloid.dynamics.linear import MAX_ANALYSIS_LINKS

    robot = tmp_path / "chain.toml"
    links = "".join(
        f'[[links]]\nname = "l{i}"\nlength = 0.1\ncom_distance = 0.05\nmass = 0.3\n'
        "inertia = 0.001\n"
        for i in range(500)
    )
    robot.write_text(f'name = "chain500"\n{links}')
    words = ["has 500 links", f"at most {MAX_ANALYSIS_LINKS}"]
    assert_refused(["lqr", str(robot)], words, capsys)
    assert_refused(["linearize", str(robot)], words, capsys)


@pytest.mark.parametrize(
    ("options", "words"),
    [
        (
            ["--duration", "1e9"],
            ["duration 1e+09 s", "8.2e+03 GiB", "limit of 1 GiB", "at most 1.22e+05 s"],
        ),
        (["--seed", "-1"], ["seed must be an integer >= 0, got -1"]),
        (["--x0", "1e300,0,0,0,0,0"], ["x0 must hold angles within ±π rad", "1e+300"]),
        (["--x0", "0,0,0,1e300,0,0"], ["rates within ±100 rad/s"]),
        (["--ts", "1e9"], ["ts must be a sample time in (0, 1] s", "got 1000000000.0"]),
    ],
)
def test_simulate_options(
    options: list[str], words: list[str], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run.csv"
    argv = ["simulate", "handstand", "--duration", "0.1", "--out", str(out), *options]
    assert_refused(argv, words, capsys, (out, tmp_path / "run.record.json"))


@pytest.mark.parametrize(
    ("line", "words"),
    [
        ('duration = "long"', ["option 'duration' must be a number, got 'long'"]),
        ("duration = [1, 2]", ["option 'duration' must be a number, got [1, 2]"]),
        ("seed = 1.5", ["option 'seed' must be an integer, got 1.5"]),
        ('encoder = "false"', ["option 'encoder' must be true or false", "got 'false'"]),
        ("x0 = [0.05, 0, 0]", ["x0 must be 6 finite numbers", "got (0.05, 0, 0)"]),
        ('x0 = ["a", 0, 0, 0, 0, 0]', ["option 'x0' must be a TOML array of numbers"]),
        ("plot = 5", ["option 'plot' must be a string, got 5"]),
    ],
)
def test_a_config_value_of_the_wrong_type(
    line: str, words: list[str], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    exp = tmp_path / "exp.toml"
    exp.write_text(f"{line}\n")
    out = tmp_path / "run.csv"
    argv = ["simulate", "handstand", "--duration", "0.1", "--config", str(exp), "--out", str(out)]
    assert_refused(argv, words, capsys, (out, tmp_path / "run.record.json"))


def test_a_config_takes_booleans_and_arrays(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The types that are right still go through: encoder = true is recorded as True."""
    import json

    exp = tmp_path / "exp.toml"
    exp.write_text("encoder = true\nseed = 3\nx0 = [0.05, 0, 0, 0, 0, 0]\nduration = 0.2\n")
    rc, out, err, _ = run(["simulate", "handstand", "--config", str(exp), "--json"], capsys)
    assert rc == 0, err
    data = json.loads(out)
    assert data["config"]["encoder"] is True and data["seed"] == 3


def _io_csv(path: Path, t: np.ndarray) -> Path:
    u = np.sign(np.sin(0.3 * np.arange(t.size)))
    y = np.convolve(u, [0.0, 0.5, 0.2])[: t.size]
    path.write_text(
        "t,u,y\n"
        + "".join(f"{a:.10g},{b:.10g},{c:.10g}\n" for a, b, c in zip(t, u, y, strict=True))
    )
    return path


def test_identify_input_and_output_the_same_column(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = _io_csv(tmp_path / "io.csv", np.arange(200) * 0.01)
    plot = tmp_path / "fit.png"
    argv = ["identify", str(data), "--structure", "arx", "--na", "1", "--plot", str(plot)]
    assert_refused(
        [*argv, "--input", "y", "--output", "y"],
        ["input and output columns are both 'y'", "two different columns"],
        capsys,
        (plot,),
    )


def test_identify_uneven_time_column_names_the_worst_step(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    t = np.arange(200) * 0.01
    t[120:] += 0.002  # one step of 12 ms among 10 ms ones: 20 % off
    data = _io_csv(tmp_path / "io.csv", t)
    plot = tmp_path / "fit.png"
    argv = ["identify", str(data), "--structure", "arx", "--na", "1", "--plot", str(plot)]
    assert_refused(
        argv,
        ["not evenly sampled", "before data row 121", "0.002 s off the median step 0.01 s"],
        capsys,
        (plot,),
    )
    # within the tolerance (5 %), and with --ts, the rows are taken as evenly spaced
    t[120:] -= 0.0015
    _io_csv(data, t)
    rc, _, err, _ = run(argv[:-2], capsys)
    assert rc == 0, err
    t[120:] += 0.0015
    _io_csv(data, t)
    rc, _, err, _ = run([*argv[:-2], "--ts", "0.01"], capsys)
    assert rc == 0, err


def test_the_real_process_prints_one_line() -> None:
    """No warning text (scipy's overflow warnings, before), no traceback on the real
    standard error of ``bioloid``."""
    r = subprocess.run(
        [sys.executable, "-m", "bioloid.cli.main", "lqr", "--q", "1e300"],
        capture_output=True,
        text=True,
        env={**os.environ, "CI": "1"},
        timeout=120,
    )
    assert r.returncode == 2, r.stderr
    assert r.stderr == (
        "error: Q = 1e+300 is too large; expected weights of at most 1e+12 (the "
        "Riccati equation overflows double precision beyond)\n"
    )
    assert r.stdout == ""
