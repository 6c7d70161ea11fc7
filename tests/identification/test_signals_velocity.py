"""Excitation signals and velocity estimates (eq. 3.4, online filter)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal
from numpy.testing import assert_allclose

from bioloid.errors import InputError
from bioloid.identification import (
    OnlineVelocityFilter,
    chirp,
    difference_velocity,
    filtered_velocity,
    make_signal,
    prbs,
    steps,
)


def test_prbs_is_a_maximum_length_sequence() -> None:
    order = 7
    period = 2**order - 1
    x = prbs(period, 2.0, order=order, seed=3)
    assert set(np.unique(x)) == {-2.0, 2.0}
    # an m-sequence has one more +1 than -1 and a two-level circular autocorrelation
    assert x.sum() == pytest.approx(2.0)
    s = x / 2.0
    r = np.array([s @ np.roll(s, k) for k in range(1, period)])
    assert_allclose(r, -1.0)


def test_prbs_clock_offset_and_determinism() -> None:
    x = prbs(100, 1.0, clock=4, offset=0.5, seed=9)
    assert x.size == 100 and set(np.unique(x)) == {-0.5, 1.5}
    blocks = x[:96].reshape(-1, 4)
    assert np.all(blocks == blocks[:, :1])
    assert_allclose(x, prbs(100, 1.0, clock=4, offset=0.5, seed=9))
    assert not np.array_equal(x, prbs(100, 1.0, clock=4, offset=0.5, seed=10))
    assert prbs(5000, order=4).size == 5000  # longer than one period: repeats


def test_steps_and_chirp() -> None:
    s = steps(10, [1.0, -1.0], 3)
    assert s.tolist() == [1, 1, 1, -1, -1, -1, 1, 1, 1, -1]
    ts = 0.01
    c = chirp(1000, ts, 1.0, 1.0, 2.0, method="linear")
    assert_allclose(c, 2.0 * np.cos(2 * np.pi * np.arange(1000) * ts), atol=1e-9)
    with pytest.raises(InputError, match="Nyquist"):
        chirp(100, ts, 1.0, 80.0)
    with pytest.raises(InputError, match="signal must be one of"):
        make_signal("noise", 10, ts, 1.0)
    for kind in ("prbs", "steps", "chirp"):
        x = make_signal(kind, 500, ts, 0.4)
        assert x.shape == (500,) and np.max(np.abs(x)) <= 0.4 + 1e-12


def test_difference_velocity_is_eq_3_4() -> None:
    ts = 0.01
    t = np.arange(200) * ts
    theta = 0.3 * t**2
    v = difference_velocity(theta, ts)
    # backward difference of a parabola is exact at the interval midpoint: 0.6 (t - ts/2)
    assert_allclose(v[1:], 0.6 * (t[1:] - ts / 2), atol=1e-12)
    assert v[0] == 0.0


def test_online_filter_equals_batch_and_has_its_frequency_response() -> None:
    ts, fc = 0.01, 5.0
    t = np.arange(3000) * ts
    f = 1.0
    theta = np.sin(2 * np.pi * f * t)
    filt = OnlineVelocityFilter(ts, fc)
    online = np.array([filt.update(x) for x in theta])
    assert_allclose(online, filtered_velocity(theta, ts, fc), atol=1e-10)
    # steady state: gain of H(z) = (1-a)(1 - z^-1)/Ts / (1 - a z^-1) at 1 Hz
    a = np.exp(-2 * np.pi * fc * ts)
    _, h = scipy.signal.freqz([(1 - a) / ts, -(1 - a) / ts], [1, -a], worN=[f], fs=1 / ts)
    tail = slice(2000, None)
    amp = np.sqrt(2 * np.mean(online[tail] ** 2))
    assert amp == pytest.approx(abs(h[0]), rel=1e-3)
    # and it approximates the true derivative 2π·cos within the filter's lag
    assert abs(h[0]) == pytest.approx(2 * np.pi, rel=0.05)
    filt.reset()
    assert filt.update(1.0) == 0.0 and filt.value == 0.0


def test_velocity_bad_input() -> None:
    with pytest.raises(InputError, match="sample time"):
        difference_velocity([0.0, 1.0], 0.0)
    with pytest.raises(InputError, match="cutoff"):
        OnlineVelocityFilter(0.01, 60.0)
    with pytest.raises(InputError, match="finite"):
        OnlineVelocityFilter(0.01).update(float("nan"))
