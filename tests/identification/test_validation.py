"""Residual tests and order selection."""

from __future__ import annotations

import numpy as np
import pytest

from bioloid.errors import InputError
from bioloid.identification import aic, estimate, fpe, residual_test, select_order

from .conftest import TS


def test_residuals_of_the_true_structure_are_white_and_independent(
    bj_data: tuple[np.ndarray, np.ndarray],
) -> None:
    u, y = bj_data
    bj = estimate(y, u, "bj", nb=1, nc=1, nd=1, nf=2, nk=1, ts=TS)
    r = residual_test(bj, y, u)
    assert r.white and r.independent
    assert r.auto_bound == pytest.approx(2.5758 / np.sqrt(len(y)), rel=1e-4)
    # OE leaves the coloured noise in its residuals: not white, but still independent of u
    oe = estimate(y, u, "oe", nb=1, nf=2, nk=1, ts=TS)
    r_oe = residual_test(oe, y, u)
    assert not r_oe.white
    assert r_oe.autocorr[0] > 0.5
    # a too-small model leaves input dynamics in the residuals
    small = estimate(y, u, "oe", nb=1, nf=1, nk=1, ts=TS)
    assert not residual_test(small, y, u).independent


def test_aic_and_fpe_formulas(bj_data: tuple[np.ndarray, np.ndarray]) -> None:
    u, y = bj_data
    m = estimate(y, u, "oe", nb=1, nf=2, nk=1)
    n, d = len(y), 3
    e = m.residuals(y, u)
    v = float(e @ e) / n
    assert aic(m) == pytest.approx(n * np.log(v) + 2 * d + n * (np.log(2 * np.pi) + 1))
    assert fpe(m) == pytest.approx(v * (1 + d / n) / (1 - d / n))


@pytest.mark.parametrize("criterion", ["aic", "fpe"])
def test_order_selection_finds_the_true_orders(
    bj_data: tuple[np.ndarray, np.ndarray], criterion: str
) -> None:
    u, y = bj_data
    grid = [{"nb": nb, "nc": 1, "nd": 1, "nf": nf, "nk": 1} for nb in (1, 2) for nf in (1, 2, 3)]
    sel = select_order(y, u, "bj", grid, criterion=criterion, ts=TS)
    assert sel.best.orders.nf == 2
    assert sel.candidates[0][0] == sel.best.orders
    worst = dict((o.nf, v) for o, v in sel.candidates if o.nb == 1)
    assert worst[1] > worst[2]


def test_validation_bad_input(bj_data: tuple[np.ndarray, np.ndarray]) -> None:
    u, y = bj_data
    m = estimate(y[:500], u[:500], "oe", nb=1, nf=2)
    with pytest.raises(InputError, match="max_lag"):
        residual_test(m, y[:500], u[:500], max_lag=0)
    with pytest.raises(InputError, match="criterion"):
        select_order(y, u, "oe", [{"nb": 1, "nf": 1}], criterion="bic")
