"""Chapter 5-6 numbers of the thesis, reproduced to the printed digits from Table 5.1."""

from __future__ import annotations

import numpy as np
import pytest

from bioloid.control.lqr import dlqr, lqr
from bioloid.dynamics import PlanarChain, linearize
from bioloid.robots import load_chain_robot

# Eq. 5.27 as printed
A_527 = np.array(
    [
        [74.2389, -117.8764, 0.0028],
        [-81.5857, 348.7777, -76.0776],
        [7.3471, -230.9113, 215.8591],
    ]
)
B_527 = np.array([[-176.2065, 97.5517], [527.7831, -467.2635], [-467.2635, 697.9566]])
POLES_528 = np.array([-21.2157, -12.5086, -5.6837, 5.6837, 12.5086, 21.2157])
# Eq. 5.36, the second matrix (printed "A_d"; it is B_d, ERRATA)
BD_536 = np.array(
    [
        [-0.0088, 0.0049],
        [0.0265, -0.0235],
        [-0.0235, 0.035],
        [-1.7746, 0.9859],
        [5.3169, -4.7101],
        [-4.7101, 7.0229],
    ]
)
# Eq. 5.36 A_d rows 1-4 as printed (rows 5-6 carry five misprints, see ERRATA)
AD_536_TOP = np.array(
    [
        [1.0037, -0.0059, 0, 0.01, 0, 0],
        [-0.0041, 1.0175, -0.0038, 0, 0.0101, 0],
        [0.0004, -0.0116, 1.0108, 0, 0, 0.01],
        [0.7449, -1.1871, 0.0015, 1.0037, -0.0059, 0],
    ]
)
K_65 = np.array(
    [
        [-146.7206, -63.3382, -23.2078, -25.2863, -11.8534, -5.0644],
        [-92.6369, -41.0629, -13.3245, -15.8651, -8.1298, -2.2096],
    ]
)
K_68 = np.array(  # second row's second entry: -26.9283 (sign lost in print, ERRATA)
    [
        [-75.7584, -32.1872, -11.4543, -13.0048, -6.2134, -2.3442],
        [-62.057, -26.9283, -9.0351, -10.6539, -5.1619, -1.8225],
    ]
)
K_69 = np.array(
    [
        [-37.8516, -15.5385, -5.5276, -6.4685, -3.0698, -1.154],
        [-31.0699, -13.2839, -4.2395, -5.3157, -2.5617, -0.8983],
    ]
)


def printed_digits(value: np.ndarray, printed: np.ndarray) -> None:
    """Assert ``value`` rounds to ``printed`` at the printed number of decimals (4)."""
    np.testing.assert_array_equal(np.round(value, 4), np.round(printed, 4))


@pytest.fixture(scope="module")
def model():  # type: ignore[no-untyped-def]
    return linearize(PlanarChain(load_chain_robot("gymnast").view("controller")))


def test_a_and_b_eq_5_27(model) -> None:  # type: ignore[no-untyped-def]
    np.testing.assert_array_equal(model.A[:3, :3], 0)
    np.testing.assert_array_equal(model.A[:3, 3:], np.eye(3))
    np.testing.assert_array_equal(model.A[3:, 3:], 0)
    printed_digits(model.A[3:, :3], A_527)
    np.testing.assert_array_equal(model.B[:3], 0)
    printed_digits(model.B[3:], B_527)


def test_poles_eq_5_28(model) -> None:  # type: ignore[no-untyped-def]
    poles = model.poles()
    np.testing.assert_allclose(poles.imag, 0, atol=1e-9)
    printed_digits(np.sort(poles.real), POLES_528)


def test_zoh_eq_5_36(model) -> None:  # type: ignore[no-untyped-def]
    d = model.discretize(0.01)
    printed_digits(d.B, BD_536)
    printed_digits(d.A[:4], AD_536_TOP)


def test_ranks_section_5_4_2(model) -> None:  # type: ignore[no-untyped-def]
    for ts in (0.01, 0.02):
        d = model.discretize(ts)
        assert d.reachability_rank() == 6
        assert d.observability_rank() == 6


def test_lqr_eq_6_5(model) -> None:  # type: ignore[no-untyped-def]
    res = lqr(model.A, model.B, np.eye(6), np.eye(2))
    printed_digits(res.K, K_65)
    assert np.all(res.closed_loop_poles.real < 0)


@pytest.mark.parametrize(("ts", "printed"), [(0.01, K_68), (0.02, K_69)])
def test_dlqr_eqs_6_8_and_6_9(model, ts: float, printed: np.ndarray) -> None:  # type: ignore[no-untyped-def]
    d = model.discretize(ts)
    res = dlqr(d.A, d.B, 100 * np.eye(6), np.eye(2), ts=ts)
    printed_digits(res.K, printed)
    assert np.all(np.abs(res.closed_loop_poles) < 1)


def test_gravity_981_is_the_one_that_reproduces(model) -> None:  # type: ignore[no-untyped-def]
    """ERRATA: g = 9.8 does not reproduce eq. 5.27 at the printed digits."""
    import dataclasses

    p = load_chain_robot("gymnast").view("controller")
    other = linearize(PlanarChain(dataclasses.replace(p, gravity=9.8)))
    assert not np.array_equal(np.round(other.A[3:, :3], 4), np.round(A_527, 4))
