"""Benchmarks report ratios against a baseline measured in the same process.

Each benchmark stores its figures in ``benchmark.extra_info`` (visible with
``--benchmark-json`` or ``--benchmark-columns``); ``ratio_*`` entries are dimensionless.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

import pytest

_HERE = Path(__file__).parent


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Every benchmark times the wall clock: mark it ``serial`` (run alone by ``make test``)."""
    for item in items:
        if _HERE in item.path.parents:
            item.add_marker(pytest.mark.serial)


def best_time(fn: Callable[[], object], repeat: int = 5, number: int = 1) -> float:
    """Best wall time of ``number`` calls of ``fn`` over ``repeat`` tries (s per call)."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        best = min(best, (time.perf_counter() - t0) / number)
    return best
