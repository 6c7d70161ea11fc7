"""Experiment files (TOML) and run records (JSON with version and seed)."""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

import numpy as np
import pytest
import tomli_w

import bioloid
from bioloid.config import RECORD_FORMAT, load_config, read_run_record, write_run_record
from bioloid.errors import ConfigError, InputError

ALLOWED = {"scenario", "duration", "seed", "x0", "encoder", "plant", "ts"}


def _write(tmp_path: Path, text: str, name: str = "exp.toml") -> Path:
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def test_every_option_round_trips_through_toml(tmp_path: Path) -> None:
    options = {
        "scenario": "compensated-all",
        "duration": 10.0,
        "seed": 7,
        "x0": [0.05, 0.0, 0.0, 0.0, 0.0, 0.0],
        "encoder": False,
        "plant": "mujoco",
        "ts": 0.01,
    }
    p = tmp_path / "exp.toml"
    p.write_text(tomli_w.dumps(options), encoding="utf-8")  # an independent TOML writer
    assert load_config(p, ALLOWED) == options


def test_dashes_and_underscores_are_the_same_option(tmp_path: Path) -> None:
    p = _write(tmp_path, "dead-zone = 0.1\nbar_friction = 0.3\n")
    assert load_config(p, {"dead_zone", "bar-friction"}) == {"dead_zone": 0.1, "bar-friction": 0.3}


def test_unknown_option_is_named_with_the_allowed_ones(tmp_path: Path) -> None:
    p = _write(tmp_path, 'scenario = "dlqr-10ms"\nduraton = 3\n')
    with pytest.raises(ConfigError) as err:
        load_config(p, ALLOWED)
    msg = str(err.value)
    assert "unknown option 'duraton'" in msg
    assert "allowed options: duration, encoder, plant, scenario, seed, ts, x0" in msg
    assert str(p) in msg and "\n" not in msg
    assert isinstance(err.value, InputError)  # exit code 2 on the command line


def test_malformed_toml_gives_the_line(tmp_path: Path) -> None:
    p = _write(tmp_path, 'scenario = "dlqr-10ms"\nduration 3\n')
    with pytest.raises(ConfigError, match=r"exp\.toml is not valid TOML: .*line 2"):
        load_config(p, ALLOWED)


def test_sections(tmp_path: Path) -> None:
    p = _write(tmp_path, '[handstand]\nscenario = "deadzone"\n[swingup]\nplant = "planar"\n')
    assert load_config(p, ALLOWED, section="handstand") == {"scenario": "deadzone"}
    assert load_config(p, ALLOWED, section="swingup") == {"plant": "planar"}
    with pytest.raises(ConfigError, match="unknown option 'handstand'"):
        load_config(p, ALLOWED)  # a table is not an option
    flat = _write(tmp_path, "seed = 3\n", "flat.toml")
    assert load_config(flat, ALLOWED, section="handstand") == {"seed": 3}


@pytest.mark.parametrize(
    ("setup", "match"),
    [
        (lambda d: d / "missing.toml", r"missing\.toml does not exist"),
        (lambda d: d, "is a folder"),
    ],
)
def test_unreadable_files(tmp_path: Path, setup, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        load_config(setup(tmp_path), ALLOWED)


@dataclass(frozen=True)
class _Outcome:
    balanced: bool
    peak_torque: np.ndarray
    fell_at: float


def test_run_record_holds_config_version_seed_results(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setattr("sys.argv", ["bioloid", "simulate", "handstand", "--seed", "7"])
    config = {"scenario": "compensated-all", "duration": 10.0}
    results = _Outcome(True, np.array([0.8, 0.3]), math.nan)
    out = write_run_record(tmp_path / "run.json", config, 7, results)
    raw = json.loads(out.read_text(encoding="utf-8"))  # plain JSON, no NaN tokens
    rec = read_run_record(out)
    assert rec == raw
    assert rec["format"] == RECORD_FORMAT
    assert rec["versions"]["bioloid"] == metadata.version("bioloid") == bioloid.__version__
    assert rec["versions"]["numpy"] == np.__version__
    assert rec["seed"] == 7
    assert rec["config"] == config
    assert rec["results"] == {"balanced": True, "peak_torque": [0.8, 0.3], "fell_at": None}
    assert rec["command"] == ["bioloid", "simulate", "handstand", "--seed", "7"]
    # the configuration can be written back as an experiment file and read again
    exp = tmp_path / "again.toml"
    exp.write_text(tomli_w.dumps(rec["config"]), encoding="utf-8")
    assert load_config(exp, ALLOWED) == config


def test_run_record_failures_leave_nothing(tmp_path: Path) -> None:
    target = tmp_path / "run.json"
    target.write_text("old", encoding="utf-8")
    with pytest.raises(ConfigError, match="cannot store a value of type object"):
        write_run_record(target, {"a": object()}, 1, {})
    assert target.read_text(encoding="utf-8") == "old"
    with pytest.raises(InputError, match=r"cannot write .*run\.json: folder .*nope"):
        write_run_record(tmp_path / "nope" / "run.json", {}, 1, {})
    assert sorted(os.listdir(tmp_path)) == ["run.json"]


def test_read_run_record_rejects_other_json(tmp_path: Path) -> None:
    p = _write(tmp_path, '{"a": 1}', "other.json")
    with pytest.raises(ConfigError, match="not a bioloid run record"):
        read_run_record(p)
