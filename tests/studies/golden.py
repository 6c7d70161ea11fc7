"""The figures the package layout must not change: recomputed by the tests, stored once.

``python tests/studies/golden.py`` (with ``PYTHONPATH=src``) writes ``data/golden.json``
from the current code; ``test_golden.py`` recomputes the same figures and compares them
exactly. The copy in the repository was taken on the layout before issue 26's moves, so
the test shows the moves changed no result.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from bioloid.studies.draws import MonteCarloConfig
from bioloid.studies.montecarlo import run_montecarlo
from bioloid.studies.report import compare, report_markdown, run_suite

DATA = Path(__file__).parent / "data" / "golden.json"

#: The Monte Carlo of the golden copy: seed 0, 8 draws of 3 s, three controllers.
CONFIG = MonteCarloConfig(samples=8, seed=0, duration=3.0)
CONTROLLERS = ("identified", "robust", "dlqr")


def montecarlo_outcomes() -> dict[str, list[dict[str, Any]]]:
    """Per controller, each draw's outcome: success, fell_at, reason, peak torques, draw."""
    res = run_montecarlo(CONTROLLERS, CONFIG)
    return {
        name: [
            {
                "index": r.index,
                "success": r.success,
                "fell_at": r.fell_at,
                "reason": r.reason,
                "peak_torque": list(r.peak_torque),
                "lean": r.lean,
                "friction": r.friction,
                "deadzone": r.deadzone,
            }
            for r in rs
        ]
        for name, rs in res.results.items()
    }


def report_figures() -> dict[str, Any]:
    """Every figure of the chapter-6 report: each scenario's outcome, agreement and note,
    each claim, and the Markdown page itself (without plots)."""
    results = run_suite()
    rows, claims = compare(results)
    return {
        "rows": {
            r.scenario.name: {**r.result.outcome.to_dict(), "agrees": r.agrees, "note": r.note}
            for r in rows
        },
        "claims": [{"text": c.text, "ours": c.ours, "holds": bool(c.holds)} for c in claims],
        "markdown": report_markdown(rows, claims, {}),
    }


if __name__ == "__main__":
    DATA.write_text(
        json.dumps({"montecarlo": montecarlo_outcomes(), "report": report_figures()}, indent=1)
        + "\n",
        encoding="utf-8",
    )
