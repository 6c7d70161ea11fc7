"""Prediction-error estimation against known parameters, closed forms and sippy-unipi."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal
from numpy.testing import assert_allclose

from bioloid.errors import InputError
from bioloid.identification import estimate, fit_percent, prbs

from .conftest import B_TRUE, C_TRUE, D_TRUE, F_TRUE, TS, simulate_bj


def test_bj_recovers_eq_3_5_within_2_percent_and_fits_validation(
    bj_data: tuple[np.ndarray, np.ndarray], bj_validation: tuple[np.ndarray, np.ndarray]
) -> None:
    u, y = bj_data
    m = estimate(y, u, "bj", nb=1, nc=1, nd=1, nf=2, nk=1, ts=TS)
    assert m.B[0] == 0.0  # nk = 1 leading zero
    assert_allclose(m.B[1], B_TRUE[1], rtol=0.02)
    assert_allclose(m.F, F_TRUE, rtol=0.02)
    assert_allclose(m.C, C_TRUE, atol=0.1)
    assert_allclose(m.D, D_TRUE, atol=0.05)
    uv, yv = bj_validation
    assert m.fit_percent(yv, uv) > 90.0
    # and as good as eq. 3.5 itself: the noise, not the model, limits the fit
    ceiling = fit_percent(yv, scipy.signal.lfilter(B_TRUE, F_TRUE, uv))
    assert m.fit_percent(yv, uv) >= ceiling - 0.1
    assert m.dc_gain == pytest.approx(0.06217 / (1 - 1.469 + 0.5544), rel=0.02)
    # innovations variance: the noise std was 0.01
    assert m.noise_variance == pytest.approx(1e-4, rel=0.1)


def test_bj_agrees_with_sippy_on_the_same_data(bj_data: tuple[np.ndarray, np.ndarray]) -> None:
    import sippy_unipi as sippy  # the reference BJ estimator (test extra)

    u, y = bj_data
    n = 2000  # sippy's NLP grows with N: the first 2000 samples
    ours = estimate(y[:n], u[:n], "bj", nb=1, nc=1, nd=1, nf=2, nk=1, ts=TS)
    # sippy's delay counts beyond the one-sample delay it always has: theta = nk - 1
    ref = sippy.system_identification(y[:n], u[:n], "BJ", BJ_orders=[1, 1, 1, 2, 0], tsample=TS)
    num = np.ravel(ref.NUMERATOR[0][0])
    den = np.ravel(ref.DENOMINATOR[0][0])
    # sippy returns G in powers of z: b1 z / (z^2 + f1 z + f2) is b1 q^-1 / (1 + f1 q^-1 + f2 q^-2)
    f_sippy = den / den[0]
    b_sippy = np.array([0.0, num[0] / den[0]])
    assert_allclose(f_sippy, ours.F, rtol=0.015)
    assert_allclose(b_sippy, ours.B, rtol=0.015)
    # both near eq. 3.5, and our G simulates the data at least as well as sippy's
    assert_allclose(f_sippy, F_TRUE, rtol=0.02)
    fit_sippy = fit_percent(y[:n], scipy.signal.lfilter(b_sippy, f_sippy, u[:n]))
    assert ours.fit_percent(y[:n], u[:n]) >= fit_sippy - 0.05
    # (sippy's noise model C/D is not compared: on this data its C has a root at -99.9)


def test_arx_is_the_least_squares_solution() -> None:
    rng = np.random.default_rng(3)
    n = 800
    u = rng.standard_normal(n)
    y = scipy.signal.lfilter([0, 0, 0.5, 0.2], [1, -0.7, 0.1], u) + 0.05 * rng.standard_normal(n)
    m = estimate(y, u, "arx", na=2, nb=2, nk=2)
    # independent regression: y(t) = -a1 y(t-1) - a2 y(t-2) + b1 u(t-2) + b2 u(t-3)
    t = np.arange(3, n)
    phi = np.column_stack([-y[t - 1], -y[t - 2], u[t - 2], u[t - 3]])
    theta = np.linalg.lstsq(phi, y[t], rcond=None)[0]
    assert_allclose(m.A[1:], theta[:2], rtol=1e-10)
    assert_allclose(m.B, [0.0, 0.0, *theta[2:]], rtol=1e-10)
    assert m.to_dict()["A"] == list(m.A)


def test_armax_recovers_known_parameters() -> None:
    rng = np.random.default_rng(4)
    n = 4000
    u = prbs(n, 1.0, clock=2, seed=4)
    e = 0.05 * rng.standard_normal(n)
    a, b, c = [1, -1.5, 0.7], [0, 1.0, 0.5], [1, -0.3]
    y = scipy.signal.lfilter(b, a, u) + scipy.signal.lfilter(c, a, e)
    m = estimate(y, u, "armax", na=2, nb=2, nc=1, nk=1)
    assert_allclose(m.A, a, atol=0.01)
    assert_allclose(m.B, b, atol=0.02)
    assert_allclose(m.C, c, atol=0.05)


def test_oe_noise_free_is_exact() -> None:
    u = prbs(600, 1.0, clock=2, seed=1)
    y = scipy.signal.lfilter(B_TRUE, F_TRUE, u)
    m = estimate(y, u, "oe", nb=1, nf=2, nk=1, ts=TS)
    assert_allclose(m.F, F_TRUE, atol=1e-8)
    assert_allclose(m.B, B_TRUE, atol=1e-9)
    assert m.fit_percent(y, u) == pytest.approx(100.0, abs=1e-6)


def test_oe_is_unbiased_under_coloured_noise_where_arx_is_not() -> None:
    u, y = simulate_bj(4000, seed=11, noise_std=0.03)
    oe = estimate(y, u, "oe", nb=1, nf=2, nk=1)
    arx = estimate(y, u, "arx", na=2, nb=1, nk=1)
    err_oe = np.max(np.abs(np.asarray(oe.F) - F_TRUE))
    err_arx = np.max(np.abs(np.asarray(arx.A) - F_TRUE))
    assert err_oe < 0.02
    assert err_arx > 2 * err_oe


def test_fit_percent_matches_compare_formula() -> None:
    y = np.array([1.0, 2.0, 3.0, 4.0])
    yh = np.array([1.0, 2.5, 2.5, 4.0])
    expected = 100 * (1 - np.sqrt(0.5) / np.sqrt(5.0))
    assert fit_percent(y, yh) == pytest.approx(expected)
    assert fit_percent(y, y) == 100.0
    assert fit_percent(y, np.full(4, y.mean())) == pytest.approx(0.0)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"structure": "bj", "nb": -1}, "nb must be a non-negative"),
        ({"structure": "oe", "na": 2}, "has no na"),
        ({"structure": "xyz"}, "structure must be one of"),
        ({"structure": "bj", "nb": 0}, "nb must be at least 1"),
        ({"structure": "bj", "nb": 1, "nf": 2, "nc": 1, "nd": 1, "ts": -1.0}, "sample time"),
    ],
)
def test_bad_orders_are_named(kwargs: dict[str, object], match: str) -> None:
    u, y = simulate_bj(300, seed=0)
    with pytest.raises(InputError, match=match):
        estimate(y, u, **kwargs)  # type: ignore[arg-type]


def test_bad_data_is_named() -> None:
    u, y = simulate_bj(300, seed=0)
    with pytest.raises(InputError, match="too few samples"):
        estimate(y[:10], u[:10], "bj", nb=1, nc=1, nd=1, nf=2, nk=1)
    y2 = y.copy()
    y2[5] = np.nan
    with pytest.raises(InputError, match="output has 1 non-finite values"):
        estimate(y2, u, "oe", nb=1, nf=2)
    with pytest.raises(InputError, match="same length"):
        estimate(y[:-1], u, "oe", nb=1, nf=2)
    with pytest.raises(InputError, match="constant"):
        estimate(y, np.ones_like(u), "oe", nb=1, nf=2)
