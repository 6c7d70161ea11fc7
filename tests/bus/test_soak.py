"""The soak of docs/studies/bus_soak.py, short: 1,000 TCP connections of mixed traffic for a
few seconds; every valid request answered and checked, the extra connection refused, the
server's memory flat (the 10-minute figures are in docs/bus.md)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

import pytest

#: times real I/O or the wall clock: `make test` runs it alone, after the parallel pass
pytestmark = [pytest.mark.serial, pytest.mark.slow]

SCRIPT = Path(__file__).parents[2] / "docs" / "studies" / "bus_soak.py"


def _study() -> ModuleType:
    spec = importlib.util.spec_from_file_location("bus_soak", SCRIPT)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules["bus_soak"] = mod  # its dataclasses look their module up
    spec.loader.exec_module(mod)
    return mod


def test_1000_connections_of_mixed_traffic_all_answered_memory_flat() -> None:
    rep = _study().soak(4.0, 1000)
    assert rep.failures == []
    assert rep.expected > 5000 and rep.answers == rep.expected  # the last ones included
    assert set(rep.answered) == set(rep.sent) - {"sync_write"}  # every kind was exercised
    assert rep.refusals_tried >= 1 and rep.refused == rep.refusals_tried
    assert rep.server_exit == 0
    assert rep.rss_kb_end - rep.rss_kb_start < 2048  # no growth with the requests served
