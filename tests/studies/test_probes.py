"""The study options of the balance (the cell filter, the dither): moved from
tests/control/test_robust.py with the options themselves (issue 26), assertions unchanged."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from bioloid.control.base import Measurement
from bioloid.control.robust import RobustBalance
from bioloid.dynamics import PlanarChain
from bioloid.errors import InputError
from bioloid.robots import load_chain_robot
from bioloid.studies.probes import ProbedBalance, probed_controller, register_probed

register_probed()  # identified-probed, for build_sample by name


def test_a_bad_cell_margin_is_refused_by_name() -> None:
    robot = load_chain_robot("gymnast")
    chain = PlanarChain(robot.view("controller", friction=True))
    with pytest.raises(InputError, match="cell_margin must be a finite number >= 0, got -1"):
        probed_controller("identified", robot, chain=chain, cells=True, cell_margin=-1)


def test_without_study_options_it_is_the_balance_itself() -> None:
    robot = load_chain_robot("gymnast")
    opts = dict(posture=(0.0, 0.0), kalman=False, deadzone=0.0, setpoint="model")
    from bioloid.control.robust import robust_controller

    plain = robust_controller(robot, **opts)  # type: ignore[arg-type]
    probed = probed_controller("robust", robot, **opts)
    assert isinstance(probed, ProbedBalance)
    x = np.concatenate([plain.q_star + np.array([2e-5, -1e-5, 1e-5]), np.zeros(3)])
    meas = Measurement(t=0.0, q=x[:3], qd=x[3:], encoders=x[1:3])
    assert np.array_equal(plain.compute(0.0, meas), probed.compute(0.0, meas))


def test_dither_is_the_documented_sinusoid_added_to_the_request() -> None:
    robot = load_chain_robot("gymnast")
    opts = dict(ts=0.01, posture=(0.0, 0.0), kalman=False, deadzone=0.0, setpoint="model")
    plain = probed_controller("robust", robot, **opts)
    dithered = probed_controller("robust", robot, dither=[0.1, 0.05], dither_hz=13.7, **opts)
    x = np.concatenate([plain.q_star + np.array([2e-5, -1e-5, 1e-5]), np.zeros(3)])
    for t in (0.0, 0.03, 0.57):
        meas = Measurement(t=t, q=x[:3], qd=x[3:], encoders=x[1:3])
        u0 = plain.compute(t, meas)
        assert np.all(np.abs(u0) < 1.0)  # far from the 2 N·m clip
        diff = dithered.compute(t, meas) - u0
        w = 2 * math.pi * 13.7 * t
        assert_allclose(diff, [0.1 * math.sin(w), 0.05 * math.sin(w + math.pi / 2)], atol=1e-12)
    for bad, match in (
        ({"dither": -0.1}, r"dither must be finite amplitudes >= 0 N·m, got -0.1"),
        (
            {"dither": [0.1, 0.1, 0.1]},
            r"dither must be one amplitude or 2 .* got \[0.1, 0.1, 0.1",
        ),
        ({"dither_hz": 50.0}, r"dither_hz must lie below the Nyquist rate 50 Hz, got 50.0"),
        ({"dither_hz": 0.0}, r"dither_hz must be a positive number, got 0.0"),
    ):
        with pytest.raises(InputError, match=match):
            probed_controller("robust", robot, **opts, **bad)  # type: ignore[arg-type]


class _Logged:
    """A controller that records the state its filter estimated at each sample."""

    def __init__(self, ctrl: RobustBalance) -> None:
        self.ctrl = ctrl
        self.ts = ctrl.ts
        self.t: list[float] = []
        self.states: list[np.ndarray] = []

    def reset(self) -> None:
        self.ctrl.reset()

    def compute(self, t: float, meas: Measurement) -> np.ndarray:
        u = self.ctrl.compute(t, meas)
        self.t.append(t)
        self.states.append(np.array(self.ctrl.estimate))
        return u


def _estimate_errors(index: int, duration: float, **options: object) -> tuple[float, float]:
    """Run ``identified`` with ``options`` (and the study options: ``identified-probed``) on
    Monte Carlo draw ``index`` (seed 0, the issue's quantised sensors and the draw's dead
    zone, planar plant) for ``duration`` s; return the rms errors of its estimated q₁ (rad)
    and q̇₁ (rad/s) against the simulated truth."""
    from bioloid.studies.draws import MonteCarloConfig
    from bioloid.studies.montecarlo import build_sample

    setup = build_sample("identified-probed", MonteCarloConfig(samples=1), index, dict(options))
    ctrl = setup.controller
    assert isinstance(ctrl, RobustBalance)
    logged = _Logged(ctrl)
    res = setup.simulate(duration, logged)
    assert res.outcome.balanced, (options, res.outcome.reason)
    t = np.array(logged.t)
    true_q1 = np.interp(t, res.trajectory.t, res.trajectory.q[:, 0])
    true_rate = np.interp(t, res.trajectory.t, res.trajectory.qd[:, 0])
    est = np.array(logged.states)
    return (
        float(np.sqrt(np.mean((est[:, 0] - true_q1) ** 2))),
        float(np.sqrt(np.mean((est[:, ctrl.n] - true_rate) ** 2))),
    )


def test_the_momentum_filter_tracks_the_hands_rate_through_the_10_deg_s_gyro() -> None:
    """Monte Carlo sample 6 (friction 0.043, 0.1 below its f*; both balance): each filter's
    q̇₁ against the simulated hands' true rate over 2 s, with the issue's quantised sensors."""
    errors = {
        kind: _estimate_errors(
            6,
            2.0,
            estimator="momentum" if kind == "cells" else kind,
            cells=kind == "cells",
        )[1]
        for kind in ("momentum", "rates", "cells")
    }
    # a gyro step is 0.17 rad/s, its rounding error uniform, rms 0.05 rad/s: the rates filter
    # passes it on (measured 0.049 rad/s), the momentum filter a tenth of it (0.0049 rad/s)
    assert errors["rates"] > 0.03
    assert errors["momentum"] < 0.25 * errors["rates"]
    # the cell filter (the momentum filter's process noise, each reading as its cell):
    # measured 0.0044 rad/s over 3 s, the steady momentum filter 0.0045
    assert errors["cells"] < 0.25 * errors["rates"]


def test_a_torque_dither_decorrelates_the_rounding_near_fstar() -> None:
    """Monte Carlo sample 71 (0.0035 above its f*), the stiffer law (angle weights x10) with
    the momentum filter, 10 s: a 0.1 N·m, 13.7 Hz shoulder/hip dither makes the 10 °/s gyro
    and the 0.293° encoders change cell often, so their rounding errors stop repeating and
    the filter averages them away. The estimate's errors against the simulated truth drop.

    This loop sits 0.0035 from f*, where the last bits of the arithmetic change the path, so
    the errors differ between CPUs (docs/control.md, "A torque dither"). Measured: q₁
    0.00087 → 0.00050 rad and q̇₁ 0.0076 → 0.0054 rad/s on the VM of the study; 0.00082 →
    0.00055 rad and 0.0069 → 0.0057 rad/s (ratios 0.68, 0.82) on an AMD EPYC VM (AVX2). Far
    from f* (sample 6) the dither changes q̇₁'s error by 2 %, which these bounds refuse."""
    stiffer = np.diag([100.0, 1000.0, 1000.0, 100.0, 100.0, 100.0])
    # the law of the dither study (docs/control.md): hips straight, hard MPC limits
    law = dict(estimator="momentum", Q=stiffer, posture=(0.0, 0.0), mpc_soft=0.0)
    plain = _estimate_errors(71, 10.0, **law)
    dithered = _estimate_errors(71, 10.0, **law, dither=0.1)
    assert dithered[0] < 0.8 * plain[0]
    assert dithered[1] < 0.9 * plain[1]
