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


def test_truncated_moments_match_scipys_truncnorm(rng: np.random.Generator) -> None:
    """Against scipy.stats.truncnorm (an independent implementation), cells near the mean
    and far in either tail, to 1e-3 of the cell's width."""
    from scipy.stats import truncnorm

    from bioloid.control.estimators import truncated_moments

    worst = 0.0
    for _ in range(1500):
        mean, std = rng.normal(0, 3), rng.uniform(0.05, 3)
        lo = rng.normal(0, 3)
        hi = lo + rng.uniform(0.01, 3)
        a, b = (lo - mean) / std, (hi - mean) / std
        if min(abs(a), abs(b)) > 30:
            continue
        m, v = truncated_moments(mean, std, lo, hi)
        ref = truncnorm(a, b, loc=mean, scale=std)
        worst = max(worst, abs(m - ref.mean()) / (hi - lo), abs(np.sqrt(v) - ref.std()) / (hi - lo))
    assert worst < 1e-3
    with pytest.raises(InputError, match="upper > lower"):
        truncated_moments(0.0, 1.0, 1.0, 1.0)


def test_cell_filter_stays_in_the_set_the_cells_allow_and_beats_white_noise() -> None:
    """A point moving at constant speed, its position rounded to steps of 0.01, no process
    noise. The readings' cells bound the speed by linear programming (an independent
    computation of what the data allow); the cell filter's speed must lie in that set, and
    be closer to the truth than the white-noise (Δ²/12) Kalman filter's."""
    from scipy.optimize import linprog

    from bioloid.control.estimators import CellKalmanFilter

    ts, step, v_true, x0 = 0.01, 0.01, 0.0137, 0.0031
    a = np.array([[1.0, ts], [0.0, 1.0]])
    b = np.zeros((2, 1))
    h = np.array([[1.0, 0.0]])
    p0 = np.diag([step**2, 0.05**2])
    qn = np.diag([1e-14, 1e-14])
    cells = CellKalmanFilter(a, b, h, [step], qn, p0)
    white = KalmanFilter(a, b, h, kalman_gain(a, h, np.diag([1e-10, 1e-8]), [[step**2 / 12]]).L)
    ks = np.arange(300)
    y = np.round((x0 + v_true * ks * ts) / step) * step
    cells.reset([y[0], 0.0])
    white.reset([y[0], 0.0])
    for yk in y:
        est_c = cells.update([yk], [0.0])
        est_w = white.update([yk], [0.0])
    # feasible (x_last, v): |x_last − v·(K−k)·ts − y_k| ≤ Δ/2 for every k
    back = (ks[-1] - ks) * ts
    a_ub = np.vstack(
        [
            np.column_stack([np.ones_like(back), -back]),
            -np.column_stack([np.ones_like(back), -back]),
        ]
    )
    b_ub = np.concatenate([y + step / 2, -(y - step / 2)])
    v_lo = linprog([0, 1], A_ub=a_ub, b_ub=b_ub, bounds=[(None, None)] * 2).fun
    v_hi = -linprog([0, -1], A_ub=a_ub, b_ub=b_ub, bounds=[(None, None)] * 2).fun
    assert v_lo <= v_true <= v_hi
    width = v_hi - v_lo
    assert v_lo - 0.1 * width <= est_c[1] <= v_hi + 0.1 * width
    assert abs(est_c[1] - v_true) < abs(est_w[1] - v_true)


def test_cell_filter_refuses_a_cell_of_no_width_and_a_negative_qn() -> None:
    from bioloid.control.estimators import CellKalmanFilter

    with pytest.raises(InputError, match="must be positive"):
        CellKalmanFilter(np.eye(2), np.zeros((2, 1)), [[1.0, 0.0]], [0.0], np.eye(2), np.eye(2))
    with pytest.raises(InputError, match=r"Qn must be a covariance .* got h Qn h = \[-1.0\]"):
        CellKalmanFilter(np.eye(2), np.zeros((2, 1)), [[1.0, 0.0]], [0.1], -np.eye(2), np.eye(2))
