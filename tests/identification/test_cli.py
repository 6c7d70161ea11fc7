"""``bioloid identify`` and ``bioloid experiment``: JSON, plots, one-line errors, the real pty."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from bioloid.cli.main import main

from .conftest import B_TRUE, F_TRUE, TS, simulate_bj


def write_csv(path: Path, cols: dict[str, np.ndarray]) -> Path:
    names = list(cols)
    rows = np.column_stack([cols[n] for n in names])
    path.write_text(
        ",".join(names) + "\n" + "\n".join(",".join(f"{v:.12g}" for v in r) for r in rows)
    )
    return path


@pytest.fixture(scope="module")
def bj_csv(tmp_path_factory: pytest.TempPathFactory) -> Path:
    u, y = simulate_bj(3000, seed=21)
    return write_csv(
        tmp_path_factory.mktemp("id") / "bj.csv", {"t": np.arange(u.size) * TS, "u": u, "y": y}
    )


def run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    rc = main(argv)
    out, err = capsys.readouterr()
    return rc, out, err


def test_identify_json_has_the_polynomials(
    bj_csv: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    fig = tmp_path / "fig316.png"
    rc, out, _ = run(
        [
            "identify",
            str(bj_csv),
            "--structure",
            "bj",
            "--nb",
            "1",
            "--nc",
            "1",
            "--nd",
            "1",
            "--nf",
            "2",
            "--nk",
            "1",
            "--json",
            "--plot",
            str(fig),
        ],
        capsys,
    )
    assert rc == 0
    res = json.loads(out)
    assert {"B", "C", "D", "F", "fit_percent", "noise_variance"} <= set(res)
    assert "A" not in res
    assert_allclose(res["F"], F_TRUE, rtol=0.02)
    assert_allclose(res["B"], B_TRUE, rtol=0.02)
    assert res["ts"] == pytest.approx(TS)
    assert res["fit_percent"] > 90.0
    assert fig.stat().st_size > 10_000 and fig.read_bytes()[:4] == b"\x89PNG"


def test_identify_arx_reports_a_and_validation_fit(
    bj_csv: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    u, y = simulate_bj(1500, seed=22)
    val = write_csv(tmp_path / "val.csv", {"u": u, "y": y})
    rc, out, _ = run(
        [
            "identify",
            str(bj_csv),
            "--structure",
            "arx",
            "--na",
            "2",
            "--nb",
            "1",
            "--json",
            "--validate",
            str(val),
        ],
        capsys,
    )
    assert rc == 0
    res = json.loads(out)
    assert len(res["A"]) == 3 and res["fit_on"] == "validation"
    rc, out, _ = run(
        ["identify", str(val), "--structure", "oe", "--nf", "2", "--ts", "0.01"], capsys
    )
    assert rc == 0 and "fit" in out and "F = [1" in out


@pytest.mark.parametrize(
    ("cols", "args", "message"),
    [
        ({"t": np.arange(100) * TS, "x": np.ones(100)}, [], "no column 'u'"),
        (
            {"u": np.r_[np.nan, np.ones(99)], "y": np.ones(100)},
            ["--ts", "0.01"],
            "column 'u' has 1 missing",
        ),
        (
            {"u": np.sign(np.sin(np.arange(6))), "y": np.arange(6.0)},
            ["--ts", "0.01"],
            "too few samples",
        ),
        ({"u": np.ones(100), "y": np.ones(100)}, [], "no 't' column"),
        (
            {"u": np.ones(100), "y": np.ones(100)},
            ["--ts", "0.01", "--nf", "-1"],
            "order nf must be a non-negative",
        ),
        (
            {"u": np.ones(100), "y": np.ones(100)},
            ["--ts", "0.01", "--plot", "x.txt"],
            "expected a .png",
        ),
    ],
)
def test_identify_bad_input_is_one_line(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    cols: dict[str, np.ndarray],
    args: list[str],
    message: str,
) -> None:
    path = write_csv(tmp_path / "bad.csv", cols)
    rc, _, err = run(["identify", str(path), "--structure", "bj", "--nf", "2", *args], capsys)
    assert rc == 2
    assert err.startswith("error: ") and message in err
    assert err.count("\n") == 1 and "Traceback" not in err


def test_identify_rejects_bad_cells_and_missing_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    p = tmp_path / "cells.csv"
    p.write_text("t,u,y\n0,1,2\n0.01,abc,3\n")
    rc, _, err = run(["identify", str(p), "--structure", "oe", "--nf", "1"], capsys)
    assert rc == 2 and "row 3, column 'u': 'abc' is not a number" in err
    rc, _, err = run(["identify", str(tmp_path / "none.csv"), "--structure", "oe"], capsys)
    assert rc == 2 and "no such file" in err


def test_experiment_rejects_bad_output_before_touching_the_bus(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rc, _, err = run(
        [
            "experiment",
            "servo-id",
            "--port",
            "/nonexistent",
            "--id",
            "1",
            "-o",
            str(tmp_path / "d.txt"),
        ],
        capsys,
    )
    assert rc == 2 and "expected a .csv" in err
    rc, _, err = run(
        ["experiment", "servo-id", "--port", "/x", "--id", "1", "--signal", "noise", "-o", "d.csv"],
        capsys,
    )
    assert rc == 2 and "--signal 'noise'" in err


@pytest.mark.slow
@pytest.mark.serial
def test_servo_id_through_bus_serve_on_a_pty(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The same command a user runs, against ``bioloid bus serve`` (wall clock, a real pty)."""
    pty = tmp_path / "bus"
    exe = Path(sys.executable).parent / "bioloid"
    log = tmp_path / "serve.err"
    with (
        log.open("w") as errf,
        subprocess.Popen(
            [str(exe), "bus", "serve", "--pty", str(pty), "--ids", "1", "--servo-model", "ax12"],
            stdout=subprocess.PIPE,
            stderr=errf,
            text=True,
            env={**os.environ, "CI": "1"},
        ) as proc,
    ):
        try:
            assert proc.stdout is not None
            line = proc.stdout.readline().strip()
            assert line == str(pty), log.read_text()
            deadline = time.monotonic() + 10
            while not pty.exists() and time.monotonic() < deadline:
                time.sleep(0.05)
            csv = tmp_path / "servo.csv"
            rc, out, err = run(
                [
                    "experiment",
                    "servo-id",
                    "--port",
                    str(pty),
                    "--id",
                    "1",
                    "--duration",
                    "2",
                    "--latency",
                    "0.5",
                    "-o",
                    str(csv),
                    "--json",
                ],
                capsys,
            )
            assert rc == 0, err
            res = json.loads(out)
            assert res["samples"] == 200
            assert (
                csv.read_text().splitlines()[0] == "t,u,y,position,velocity_filtered,command_units"
            )
            assert Path(res["plot"]).stat().st_size > 10_000
            data = np.genfromtxt(csv, delimiter=",", names=True)
            # the wheel turned, and y is eq. 3.4 of the logged positions
            assert np.ptp(data["position"]) > 0.05
            assert_allclose(data["y"][1:], np.diff(data["position"]) / TS, atol=1e-6)
            assert res["rate_hz"] > 20 and "late_fraction" in res
        finally:
            proc.terminate()
            proc.wait(timeout=10)
