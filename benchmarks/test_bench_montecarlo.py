"""Monte Carlo throughput: rollouts per second on 2 workers, local processes and Dask.

Baseline in the same process: the same samples run serially in this process (one worker,
no pool), so ``ratio_speedup`` = serial time / parallel time says what the engine gives on
2 cores (ideal 2; process start and pickling take their share). Each rollout is one
controller on one sample: 2 s of the all-non-idealities handstand on the planar plant; an
``identified`` rollout also runs its 10 s hanging experiment and the identification first.
"""

from __future__ import annotations

import pytest

from benchmarks.conftest import best_time
from bioloid.studies.draws import MonteCarloConfig
from bioloid.studies.engine import local_cluster
from bioloid.studies.montecarlo import run_montecarlo

CONFIG = MonteCarloConfig(samples=8, seed=0, duration=2.0)
CONTROLLERS = ("identified", "dlqr")


@pytest.fixture(scope="module")
def serial_time() -> float:
    """The baseline: the same rollouts in this process, one worker (measured once, shared)."""
    return best_time(lambda: run_montecarlo(CONTROLLERS, CONFIG, workers=1), repeat=1)


@pytest.mark.parametrize("engine", ["local", "dask"])
def test_montecarlo_throughput(benchmark, engine: str, serial_time: float) -> None:  # type: ignore[no-untyped-def]
    base = serial_time
    if engine == "dask":
        from distributed import Client

        with local_cluster(2) as cluster, Client(cluster) as client:
            client.run(lambda: __import__("bioloid.studies.montecarlo"))  # warm imports
            result = benchmark.pedantic(
                run_montecarlo,
                args=(CONTROLLERS, CONFIG),
                kwargs={"workers": 2, "engine": "dask", "client": client},
                rounds=1,
                iterations=1,
            )
    else:
        result = benchmark.pedantic(
            run_montecarlo,
            args=(CONTROLLERS, CONFIG),
            kwargs={"workers": 2},
            rounds=1,
            iterations=1,
        )
    rollouts = CONFIG.samples * len(CONTROLLERS)
    assert sum(len(v) for v in result.results.values()) == rollouts
    wall = benchmark.stats.stats.min
    benchmark.extra_info["rollouts_per_second"] = rollouts / wall
    benchmark.extra_info["serial_rollouts_per_second"] = rollouts / base
    benchmark.extra_info["ratio_speedup"] = base / wall
