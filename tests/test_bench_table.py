"""``make bench``'s table (benchmarks/table.py): each figure beside its baseline and ratio."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from benchmarks.table import main, rows, table

DATA = {
    "machine_info": {"cpu": {"brand_raw": "Test CPU", "count": 2}, "python_version": "3.11"},
    "datetime": "2026-12-17",
    "benchmarks": [
        {
            "name": "test_rtf",
            "stats": {"mean": 0.01},
            "extra_info": {"figure": "rtf", "value": 1000.0, "baseline": 9.0, "ratio": 111.1},
        },
        {  # the older convention: figure, then (baseline, ratio_*) pairs
            "name": "test_sdk",
            "stats": {"mean": 0.5},
            "extra_info": {
                "transactions_per_s": 6000.0,
                "sdk_baseline_per_s": 3000.0,
                "ratio_to_sdk": 2.0,
                "memory_baseline_per_s": 12000.0,
                "ratio_to_memory": 0.5,
            },
        },
        {  # a ratio with no baseline of its own, an int entry skipped
            "name": "test_fd",
            "stats": {"mean": 1e-5},
            "extra_info": {"n": 3, "seconds_per_state": 1e-5, "ratio_vs_solve": 4.0},
        },
        {"name": "test_plain", "stats": {"mean": 0.25}, "extra_info": {}},
    ],
}


def test_rows_give_each_ratio_its_own_row() -> None:
    got = rows(DATA)
    assert got[0] == ("test_rtf", "rtf", 1000.0, "baseline", 9.0, 111.1)
    assert got[1] == ("test_sdk", "transactions_per_s", 6000.0, "ratio_to_sdk", None, 2.0)
    assert got[2][3:] == ("ratio_to_memory", None, 0.5)
    assert got[3] == ("test_fd", "seconds_per_state", 1e-5, "ratio_vs_solve", None, 4.0)
    assert got[4] == ("test_plain", "mean time (s)", 0.25, "", None, None)


def test_table_and_cli(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    text = table(DATA)
    assert text.startswith("machine: Test CPU, 2 cores")
    assert "| test_rtf | rtf | 1,000 | baseline | 9 | 111.1 |" in text
    f = tmp_path / "b.json"
    f.write_text(json.dumps(DATA), encoding="utf-8")
    assert main([str(f)]) == 0
    assert "test_sdk" in capsys.readouterr().out
    assert main([str(tmp_path / "missing.json")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: cannot read benchmark JSON") and err.count("\n") == 1
