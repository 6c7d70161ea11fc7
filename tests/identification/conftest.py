"""Shared synthetic data: eq. 3.5 driven by a PRBS, with coloured (ARMA) noise."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal

from bioloid.identification import prbs

B_TRUE = np.array([0.0, 0.06217])
F_TRUE = np.array([1.0, -1.469, 0.5544])
C_TRUE = np.array([1.0, 0.5])
D_TRUE = np.array([1.0, -0.9])
TS = 0.01


def simulate_bj(n: int, seed: int, noise_std: float = 0.01) -> tuple[np.ndarray, np.ndarray]:
    """(u, y): y = B/F u + C/D e, u a PRBS of amplitude 1 held 3 samples."""
    rng = np.random.default_rng(seed)
    u = prbs(n, 1.0, clock=3, order=11, seed=seed)
    e = noise_std * rng.standard_normal(n)
    y = scipy.signal.lfilter(B_TRUE, F_TRUE, u) + scipy.signal.lfilter(C_TRUE, D_TRUE, e)
    return u, y


@pytest.fixture(scope="session")
def bj_data() -> tuple[np.ndarray, np.ndarray]:
    return simulate_bj(4000, seed=7)


@pytest.fixture(scope="session")
def bj_validation() -> tuple[np.ndarray, np.ndarray]:
    return simulate_bj(2000, seed=8)
