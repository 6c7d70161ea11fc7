"""The command line of issue 2: model show, linearize, lqr; JSON keys and bad input."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from bioloid.cli.main import main
from tests.dynamics.test_thesis_numbers import A_527, K_65, K_68, POLES_528


def run_json(capsys: pytest.CaptureFixture[str], *argv: str) -> dict:  # type: ignore[type-arg]
    assert main([*argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_model_show_json_has_units(capsys: pytest.CaptureFixture[str]) -> None:
    data = run_json(capsys, "model", "show", "gymnast")
    arms = data["links"][0]
    assert arms["mass"] == {"value": pytest.approx(0.3676), "unit": "kg"}
    assert arms["length"]["unit"] == "m"
    hum = run_json(capsys, "model", "show", "humanoid")
    assert len(hum["blocks"]) == 19


def test_linearize_json(capsys: pytest.CaptureFixture[str]) -> None:
    data = run_json(capsys, "linearize", "gymnast", "--ts", "0.01")
    assert {"A", "B", "poles", "Ad", "Bd", "reachability_rank", "observability_rank"} <= set(data)
    np.testing.assert_array_equal(np.round(np.array(data["A"])[3:, :3], 4), A_527)
    np.testing.assert_array_equal(np.round(np.sort(data["poles"]), 4), POLES_528)
    assert data["reachability_rank"] == data["observability_rank"] == 6


def test_lqr_json(capsys: pytest.CaptureFixture[str]) -> None:
    cont = run_json(capsys, "lqr", "gymnast")
    np.testing.assert_array_equal(np.round(cont["K"], 4), K_65)
    disc = run_json(capsys, "lqr", "gymnast", "--ts", "0.01", "--q", "100", "--r", "1")
    np.testing.assert_array_equal(np.round(disc["K"], 4), K_68)
    assert len(disc["closed_loop_poles"]) == 6


def test_user_chain_stands_where_gymnast_does(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A TOML copy of the gymnast's Table 5.1 gives the thesis's K."""
    f = tmp_path / "copy.toml"
    f.write_text(
        "\n".join(
            f"[[links]]\nname = '{n}'\nlength = {ln}\ncom_distance = {c}\n"
            f"mass = {m}\ninertia = {i}\n"
            for n, ln, c, m, i in [
                ("arms", 0.1436, 0.0687, 0.3676, 7.8907e-4),
                ("torso", 0.1158, 0.0575, 0.9815, 3.28986e-3),
                ("legs", 0.184, 0.1163, 0.5764, 1.1328e-3),
            ]
        )
    )
    data = run_json(capsys, "lqr", str(f))
    np.testing.assert_array_equal(np.round(data["K"], 4), K_65)


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["lqr", "gymnast", "--ts", "0"], "sample time Ts must be a positive"),
        (["lqr", "gymnast", "--ts", "-0.01"], "got -0.01"),
        (["lqr", "gymnast", "--q", "-1"], "Q must be positive semi-definite"),
        (["lqr", "gymnast", "--r", "0"], "R must be positive definite"),
        (["model", "show", "robbie"], "unknown robot 'robbie'"),
        (["linearize", "robbie"], "unknown robot 'robbie'"),
    ],
)
def test_bad_input_one_line_exit_2(
    argv: list[str], needle: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err
    assert len(err.splitlines()) == 1 and "Traceback" not in err


def test_bad_toml_through_the_real_entry_point(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text(
        "[[links]]\nname = 'a'\nlength = 0.2\ncom_distance = 0.1\nmass = -1\ninertia = 0.01\n"
    )
    proc = subprocess.run(
        [sys.executable, "-m", "bioloid.cli.main", "linearize", str(bad)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        f"error: robot {bad}, link 'a': mass must be positive, got -1"
    ]
    malformed = tmp_path / "malformed.toml"
    malformed.write_text("[[links]\n")
    proc = subprocess.run(
        [sys.executable, "-m", "bioloid.cli.main", "lqr", str(malformed)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert (
        proc.returncode == 2 and "not valid TOML" in proc.stderr and "Traceback" not in proc.stderr
    )
