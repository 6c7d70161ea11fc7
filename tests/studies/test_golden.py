"""The Monte Carlo's per-draw outcomes for seed 0 and every figure of the chapter-6 report
are those stored before the package's rooms were rearranged (issue 26): exactly."""

from __future__ import annotations

import json
from typing import Any

import pytest

from tests.studies import golden

pytestmark = pytest.mark.slow


def _stored() -> dict[str, Any]:
    data: dict[str, Any] = json.loads(golden.DATA.read_text(encoding="utf-8"))
    return data


def test_montecarlo_per_draw_outcomes_are_the_stored_ones() -> None:
    want = _stored()["montecarlo"]
    got = golden.montecarlo_outcomes()
    assert list(got) == list(want)
    for name in want:
        assert len(got[name]) == golden.CONFIG.samples
        for g, w in zip(got[name], want[name], strict=True):
            assert g == w, f"{name}, draw {w['index']}"
    # the stored copy is not degenerate: some draws fall, some balance
    outcomes = {d["success"] for rs in want.values() for d in rs}
    assert outcomes == {True, False}


def test_every_figure_of_the_chapter6_report_is_the_stored_one() -> None:
    want = _stored()["report"]
    got = json.loads(json.dumps(golden.report_figures()))
    assert list(got["rows"]) == list(want["rows"])
    for name, row in want["rows"].items():
        assert got["rows"][name] == row, name
    assert got["claims"] == want["claims"]
    assert got["markdown"] == want["markdown"]
