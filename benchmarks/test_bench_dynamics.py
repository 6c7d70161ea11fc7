"""Forward dynamics for n = 3 and n = 20: one state and a batch of 10,000 states.

Baselines in the same process: (a) the same batch as a Python loop of single-state calls, and
(b) one ``numpy.linalg.solve`` of an n×n system (the irreducible core of forward dynamics).
"""

from __future__ import annotations

import numpy as np
import pytest

from benchmarks.conftest import best_time
from bioloid.dynamics import ChainParameters, PlanarChain

BATCH = 10_000


def chain(n: int) -> PlanarChain:
    rng = np.random.default_rng(n)
    return PlanarChain(
        ChainParameters(
            length=rng.uniform(0.1, 0.3, n),
            com_along=rng.uniform(0.05, 0.15, n),
            com_across=rng.uniform(-0.02, 0.02, n),
            mass=rng.uniform(0.2, 1.0, n),
            inertia=rng.uniform(1e-3, 5e-3, n),
            friction=np.full(n, 0.1),
            actuated=np.arange(n) > 0,
        )
    )


@pytest.mark.parametrize("n", [3, 20])
def test_forward_dynamics_single(benchmark, n: int) -> None:  # type: ignore[no-untyped-def]
    c = chain(n)
    rng = np.random.default_rng(1)
    q, qd = rng.uniform(-1, 1, (2, n))
    u = rng.uniform(-1, 1, n - 1)
    qdd = benchmark(c.forward_dynamics, q, qd, u)
    assert np.all(np.isfinite(qdd))
    m = rng.normal(size=(n, n)) + n * np.eye(n)
    b = rng.normal(size=n)
    solve = best_time(lambda: np.linalg.solve(m, b), number=200)
    per_call = benchmark.stats.stats.median
    benchmark.extra_info.update(
        n=n, seconds_per_state=per_call, ratio_vs_one_linalg_solve=per_call / solve
    )


@pytest.mark.parametrize("n", [3, 20])
def test_forward_dynamics_batch(benchmark, n: int) -> None:  # type: ignore[no-untyped-def]
    c = chain(n)
    rng = np.random.default_rng(2)
    q, qd = rng.uniform(-1, 1, (2, BATCH, n))
    u = rng.uniform(-1, 1, (BATCH, n - 1))
    qdd = benchmark.pedantic(c.forward_dynamics, args=(q, qd, u), rounds=3, iterations=1)
    assert qdd.shape == (BATCH, n)
    # baseline: a Python loop over single states (1,000 of them, scaled to the batch)
    k = 1000
    loop = best_time(lambda: [c.forward_dynamics(q[i], qd[i], u[i]) for i in range(k)], repeat=2)
    loop_per_state = loop / k
    batch_per_state = benchmark.stats.stats.median / BATCH
    np.testing.assert_allclose(qdd[:5], [c.forward_dynamics(q[i], qd[i], u[i]) for i in range(5)])
    benchmark.extra_info.update(
        n=n,
        batch=BATCH,
        seconds_per_state=batch_per_state,
        states_per_second=1 / batch_per_state,
        ratio_loop_over_batch=loop_per_state / batch_per_state,
    )
