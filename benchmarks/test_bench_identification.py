"""Identification and the servo model, as ratios to baselines measured in the same process.

* Box–Jenkins on 2,000 samples of eq. 3.5 with coloured noise: our estimator against
  sippy-unipi's BJ on the same data (``ratio_sippy_over_ours``), and against one ARX least
  squares (``ratio_vs_arx``, the irreducible linear-regression core).
* The AX-12 model: 100 Hz steps of :class:`AX12Model` against the bus's first-order
  :class:`SimpleServo` (``ratio_vs_simple``), and the virtual-bus experiment loop.

Run: ``.venv/bin/pytest benchmarks/test_bench_identification.py -q`` (figures in extra_info).
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal

from benchmarks.conftest import best_time
from bioloid.identification import estimate, prbs
from bioloid.servo.ax12 import AX12Model
from bioloid.servo.interface import ServoCommand
from bioloid.servo.simple import SimpleServo

B, F = [0.0, 0.06217], [1.0, -1.469, 0.5544]


def data(n: int = 2000) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(5)
    u = prbs(n, 1.0, clock=3, order=11, seed=5)
    e = 0.01 * rng.standard_normal(n)
    y = scipy.signal.lfilter(B, F, u) + scipy.signal.lfilter([1, 0.5], [1, -0.9], e)
    return u, y


def test_bj_estimate(benchmark) -> None:  # type: ignore[no-untyped-def]
    u, y = data()
    m = benchmark(lambda: estimate(y, u, "bj", nb=1, nc=1, nd=1, nf=2, nk=1, ts=0.01))
    np.testing.assert_allclose(m.F, F, rtol=0.02)
    ours = benchmark.stats.stats.median
    arx = best_time(lambda: estimate(y, u, "arx", na=2, nb=1, nk=1), number=20)
    info: dict[str, float] = {"seconds": ours, "ratio_vs_arx": ours / arx}
    try:
        import sippy_unipi
    except ImportError:  # pragma: no cover - sippy is in the test extra
        pytest.fail("sippy-unipi (the reference BJ) is not installed: pip install -e .[test]")
    t_sippy = best_time(
        lambda: sippy_unipi.system_identification(y, u, "BJ", BJ_orders=[1, 1, 1, 2, 0]),
        repeat=1,
    )
    info["ratio_sippy_over_ours"] = t_sippy / ours
    benchmark.extra_info.update(info)


def test_ax12_model_step(benchmark) -> None:  # type: ignore[no-untyped-def]
    cmd = ServoCommand(torque_enabled=True, wheel_mode=True, moving_speed=0.4)
    model = AX12Model()

    def run_model() -> float:
        for _ in range(1000):
            model.step(0.01, cmd)
        return model.true_position

    benchmark(run_model)
    simple = SimpleServo()

    def run_simple() -> None:
        for _ in range(1000):
            simple.step(0.01, cmd)

    base = best_time(run_simple, repeat=3)
    per = benchmark.stats.stats.median
    benchmark.extra_info.update(steps_per_second=1000 / per, ratio_vs_simple=per / base)
