"""The cost of one handstand cycle through the bus, as a ratio to one cycle of the direct
simulation (same controller, sensors, servo torque law and MuJoCo plant) timed in the same
process: in memory (protocol + virtual devices) and over a real pty (plus the OS).

Run: ``.venv/bin/pytest benchmarks/test_bench_busloop.py -q`` (figures in ``extra_info``).
"""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from bioloid.bus import Bus, MemoryTransport
from bioloid.control.registry import make_controller
from bioloid.robots import load_chain_robot
from bioloid.run import HandstandRunner, virtual_gymnast
from bioloid.studies.scenarios import get_scenario, run_scenario

from .conftest import best_time

SECONDS = 2.0
CYCLES = round(SECONDS * 100) + 1
ROBOT = load_chain_robot("gymnast")


def _direct() -> float:
    sc = get_scenario("gyro-quantized").replace(plant="mujoco", duration=SECONDS)
    return best_time(lambda: run_scenario(sc), repeat=3) / CYCLES


def _run(bus: Bus) -> None:
    ctrl = make_controller("dlqr", ROBOT, ts=0.01, compensation="table")
    rep = HandstandRunner(bus, ctrl, ROBOT, pace=False).run(SECONDS)
    assert rep.ok, rep.reason


@pytest.fixture(scope="module")
def lockstep_pty(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    path = tmp_path_factory.mktemp("bench") / "gymnast"
    proc = subprocess.Popen(
        [sys.executable, "-m", "bioloid.cli.main", "bus", "serve", "--robot", "gymnast",
         "--physics", "mujoco", "--clock", "lockstep", "--pty", str(path)],
        stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
        env=dict(os.environ, PYTHONUNBUFFERED="1"),
    )  # fmt: skip
    assert proc.stdout is not None
    line = proc.stdout.readline().strip()
    assert Path(line).is_symlink()
    yield line
    proc.terminate()
    proc.wait(10)
    proc.stdout.close()


def test_bench_busloop_in_memory(benchmark: pytest.FixtureRequest) -> None:
    base = _direct()

    def once() -> None:
        _run(Bus(MemoryTransport(virtual_gymnast("mujoco").endpoint()), retries=0))

    benchmark.pedantic(once, rounds=3, iterations=1)  # type: ignore[attr-defined]
    cycle = benchmark.stats.stats.min / CYCLES  # type: ignore[attr-defined]
    benchmark.extra_info.update(  # type: ignore[attr-defined]
        cycle_s=cycle, direct_cycle_s=base, ratio_to_direct=cycle / base
    )


def test_bench_busloop_over_pty(benchmark: pytest.FixtureRequest, lockstep_pty: str) -> None:
    base = _direct()
    # each round continues the same (lockstep) gymnast; setup re-arms the servos
    with Bus.open(lockstep_pty, latency=0.5) as bus:
        benchmark.pedantic(lambda: _run(bus), rounds=1, iterations=1)  # type: ignore[attr-defined]
    cycle = benchmark.stats.stats.min / CYCLES  # type: ignore[attr-defined]
    benchmark.extra_info.update(  # type: ignore[attr-defined]
        cycle_s=cycle, direct_cycle_s=base, ratio_to_direct=cycle / base, max_rate_hz=1 / cycle
    )
