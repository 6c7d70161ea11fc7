"""What it must show (2): in real time at 100 Hz, a 10 s handstand holds through the virtual
bus (a real pseudo-terminal, bytes paced at 1 Mbps, physics paced by the wall clock), and the
log gives the achieved rate, period jitter (p50/p99) and round-trip latency."""

from __future__ import annotations

import json
import math
import subprocess
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from bioloid.dynamics import PlanarChain
from bioloid.robots import load_chain_robot
from bioloid.simulation.busloop import loop_report, read_log

from .conftest import BIOLOID, ENV, Proc


def _sleep_jitter(seconds: float = 2.0) -> tuple[float, float]:
    """p99 and max of |period − 10 ms| of a bare 100 Hz sleep loop on this machine (s)."""
    t0 = time.monotonic()
    starts = []
    for k in range(round(seconds * 100)):
        while (left := t0 + 0.01 * k - time.monotonic()) > 0:
            time.sleep(left - 0.0005 if left > 0.001 else 0)
        starts.append(time.monotonic())
    dev = np.abs(np.diff(starts) - 0.01)
    return float(np.percentile(dev, 99)), float(dev.max())


@pytest.mark.slow
def test_realtime_100hz_handstand_holds_for_10s(
    gymnast: Callable[..., Proc], tmp_path: Path
) -> None:
    # The quantised-gyro handstand survives a few ms of delay and jitter, but not the
    # 20-100 ms stalls of an overloaded machine (the torques are held all the while); see
    # docs/run.md. A machine that cannot keep a bare sleep loop on time cannot test this.
    p99, worst = _sleep_jitter()
    if p99 > 0.002 or worst > 0.01:
        pytest.skip(
            f"this machine cannot keep a 10 ms period: a bare 100 Hz sleep loop is late by "
            f"{1e3 * p99:.1f} ms at p99 and {1e3 * worst:.1f} ms at worst (an overloaded or "
            "throttled CPU); the real-time handstand needs one that can"
        )
    rec, log = tmp_path / "true.csv", tmp_path / "run.csv"
    srv = gymnast("--physics", "mujoco", "--clock", "realtime", "--realtime", "--record", str(rec))
    run = subprocess.run(
        [*BIOLOID, "run", "handstand", "--port", srv.address, "--rate", "100",
         "--duration", "10", "--log", str(log), "--json"],
        capture_output=True, text=True, env=ENV, timeout=120,
    )  # fmt: skip
    assert srv.stop() == 0
    srv.output()
    rep = json.loads(run.stdout)
    lp = rep["loop"]
    print(
        f"\nreal time through the pty: {lp['cycles']} cycles, {lp['rate']:.2f} Hz; period p50 "
        f"{1e3 * lp['period_p50']:.3f} ms p99 {1e3 * lp['period_p99']:.3f} ms; jitter p50 "
        f"{1e3 * lp['jitter_p50']:.3f} ms p99 {1e3 * lp['jitter_p99']:.3f} ms; round trip p50 "
        f"{1e3 * lp['latency_p50']:.3f} ms p99 {1e3 * lp['latency_p99']:.3f} ms; "
        f"overruns {lp['overruns']}"
    )
    assert run.returncode == 0, f"{run.stderr.strip()} (loop: {lp})"
    assert rep["ok"] and rep["cycles"] == lp["cycles"] == 1001
    assert 1.0 / lp["period_p50"] == pytest.approx(100.0, rel=0.01)
    assert lp["rate"] == pytest.approx(100.0, rel=0.02)
    assert lp["latency_p50"] < 0.01  # a cycle's reads and write fit in its period
    # the log has every cycle, and its timing columns give the report's numbers
    cols, stop = read_log(log)
    assert len(cols["cycle"]) == 1001 and stop.startswith("completed")
    again = loop_report(cols["wall"], cols["latency"], 100.0)
    assert again.jitter_p99 == pytest.approx(lp["jitter_p99"], rel=1e-6)
    # the true gymnast (the server's record) stayed up: CoG within 30° of the vertical
    true = np.loadtxt(rec, delimiter=",", skiprows=1)
    assert true[-1, 0] >= 9.9
    chain = PlanarChain(load_chain_robot("gymnast").view("real", friction=False))
    x, y = chain.com(true[:, 1:4]).T
    assert np.max(np.abs(np.arctan2(x, y))) < math.radians(30.0)
