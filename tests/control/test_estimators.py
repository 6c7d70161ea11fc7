"""The steady-state Kalman filter against python-control and a closed form."""

from __future__ import annotations

import control
import numpy as np
import pytest
from numpy.testing import assert_allclose

from bioloid.control.estimators import (
    KalmanFilter,
    kalman_gain,
    quantization_variance,
)
from bioloid.errors import InputError


def test_quantization_variance_is_that_of_uniform_rounding(rng: np.random.Generator) -> None:
    step = 0.0051
    x = rng.uniform(-10, 10, 200_000)
    err = np.round(x / step) * step - x
    assert_allclose(np.var(err), quantization_variance(step), rtol=0.02)


def test_gain_matches_python_control_dlqe() -> None:
    a = np.array([[1.0, 0.01], [0.3, 0.99]])
    c = np.array([[1.0, 0.0]])
    qn = np.diag([1e-6, 1e-3])
    rn = np.array([[2e-6]])
    ours = kalman_gain(a, c, qn, rn)
    # dlqe returns the one-step predictor's gain A·P·Cᵀ(CPCᵀ + R)⁻¹; ours is the corrector's
    ref_l, ref_p, _ = control.dlqe(a, np.eye(2), c, qn, rn)
    assert_allclose(a @ ours.L, ref_l, rtol=1e-8)
    assert_allclose(ours.P, ref_p, rtol=1e-8)


def test_scalar_random_walk_gain_closed_form() -> None:
    # x⁺ = x + w, y = x + v: P = (q + sqrt(q² + 4qr))/2, L = P/(P + r)
    q, r = 0.3, 1.7
    g = kalman_gain([[1.0]], [[1.0]], [[q]], [[r]])
    p = (q + np.sqrt(q * q + 4 * q * r)) / 2
    assert_allclose(g.P[0, 0], p, rtol=1e-12)
    assert_allclose(g.L[0, 0], p / (p + r), rtol=1e-12)


def test_filter_reduces_the_error_of_noisy_measurements(rng: np.random.Generator) -> None:
    a = np.array([[1.0, 0.01], [-0.1, 0.995]])
    b = np.array([[0.0], [0.01]])
    c = np.eye(2)
    qn, rn = np.diag([1e-8, 1e-6]), np.diag([1e-4, 1e-2])
    kf = KalmanFilter(a, b, c, kalman_gain(a, c, qn, rn).L)
    x = np.array([1.0, 0.0])
    kf.reset(x)
    err_meas, err_est = [], []
    for _ in range(2000):
        u = np.array([np.sin(len(err_meas) * 0.01)])
        y = x + rng.normal(0, np.sqrt(np.diag(rn)))
        est = kf.update(y, u)
        err_meas.append(y - x)
        err_est.append(est - x)
        x = a @ x + b @ u + rng.normal(0, np.sqrt(np.diag(qn)))
    # the velocity (noisy) is estimated much better than it is measured
    assert np.std(np.array(err_est)[:, 1]) < 0.3 * np.std(np.array(err_meas)[:, 1])


def test_bad_shapes_and_noise_are_refused() -> None:
    with pytest.raises(InputError, match="do not fit"):
        kalman_gain(np.eye(2), np.eye(3), np.eye(2), np.eye(3))
    with pytest.raises(InputError, match="Rn must be positive"):
        kalman_gain(np.eye(1), np.eye(1), np.eye(1), np.zeros((1, 1)))
    with pytest.raises(InputError, match="quantiser step"):
        quantization_variance(-1.0)
