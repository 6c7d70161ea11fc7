"""A 10 s closed-loop handstand (scenario ``compensated-all``) on each plant, as real-time factor.

Real-time factor = simulated seconds per wall second. Baseline in the same process: the same
plant stepped open-loop for 10 s at the same steps (no sensors, controller or servos), so
``ratio_loop_overhead`` = closed-loop time / open-loop time says what the loop costs.
"""

from __future__ import annotations

import math

import pytest

from benchmarks.conftest import best_time
from bioloid.simulation.plants import make_plant
from bioloid.studies.scenarios import get_scenario, run_scenario

DURATION = 10.0


@pytest.mark.parametrize("plant", ["planar", "mujoco"])
def test_closed_loop_real_time_factor(benchmark, plant: str) -> None:  # type: ignore[no-untyped-def]
    sc = get_scenario("compensated-all").replace(duration=DURATION, plant=plant)
    p = make_plant(plant)  # type: ignore[arg-type]

    def open_loop() -> None:
        p.reset([math.pi / 2 + 0.05, 0.0, 0.0])
        for _ in range(int(DURATION / 0.01)):
            p.step([0.0, 0.0], 0.01)

    base = best_time(open_loop, repeat=2)
    result = benchmark.pedantic(run_scenario, args=(sc,), rounds=3, iterations=1)
    assert result.outcome.balanced
    wall = benchmark.stats.stats.min
    benchmark.extra_info["real_time_factor"] = DURATION / wall
    benchmark.extra_info["open_loop_real_time_factor"] = DURATION / base
    benchmark.extra_info["ratio_loop_overhead"] = wall / base
