"""Results are written with the configuration, the package version and the seed beside them,
so the run can be made again from the record alone (issue 6)."""

from __future__ import annotations

import json
import os
import stat
from pathlib import Path

import pytest

import bioloid
from bioloid.cli.main import main
from bioloid.config import read_run_record


def test_simulate_out_writes_a_record_that_remakes_the_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run.csv"
    argv = ["simulate", "handstand", "--scenario", "encoder-quantized", "--duration", "1.5",
            "--seed", "3", "--out", str(out), "--json"]  # fmt: skip
    assert main(argv) == 0
    printed = json.loads(capsys.readouterr().out)
    record = read_run_record(tmp_path / "run.record.json")
    assert record["versions"]["bioloid"] == bioloid.__version__
    assert record["seed"] == 3
    assert record["results"]["peak_torque"] == printed["peak_torque"]
    # the record's configuration alone makes the same run again
    cfg = record["config"]
    again = ["simulate", "handstand", "--scenario", cfg["scenario"], "--duration",
             str(cfg["duration"]), "--seed", str(record["seed"]), "--json"]  # fmt: skip
    assert main(again) == 0
    assert json.loads(capsys.readouterr().out)["peak_torque"] == printed["peak_torque"]
    # results are shareable files: the mode open() would give, not mkstemp's 0600
    umask = os.umask(0)
    os.umask(umask)
    for f in (out, tmp_path / "run.record.json"):
        assert stat.S_IMODE(f.stat().st_mode) == 0o666 & ~umask
