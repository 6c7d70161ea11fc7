"""The recovery linear program: closed forms, the model it is given, f*, and bad input."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from bioloid.cli.main import main
from bioloid.control.recovery import recovery_excursion, recovery_lp, unstable_left_modes
from bioloid.control.uncertainty import hand_friction, uncontrollable_friction
from bioloid.dynamics import PlanarChain, upright_equilibrium
from bioloid.errors import InputError
from bioloid.robots import load_chain_robot
from bioloid.studies.draws import MonteCarloConfig, draw_sample
from bioloid.studies.recovery import recovery_excursions, sample_recovery


@pytest.mark.parametrize(("a", "b", "n"), [(1.05, 0.2, 30), (1.3, -0.5, 8), (1.01, 1.0, 100)])
def test_scalar_peak_torque_matches_the_closed_form(a: float, b: float, n: int) -> None:
    # x⁺ = a·x + b·u, x_N = 0 with the least peak |u|: every u_j at the same bound, so
    # |u| = |x0|·aᴺ·(a − 1) / (|b|·(aᴺ − 1))
    x0 = 0.7
    res = recovery_lp([[a]], [[b]], [x0], horizon=n, objective="torque")
    expect = x0 * a**n * (a - 1) / (abs(b) * (a**n - 1))
    assert res.feasible
    assert res.value == pytest.approx(expect, rel=1e-6)
    assert abs(res.x[-1, 0]) < 1e-8


@pytest.mark.parametrize(("a", "c", "n"), [(1.1, 0.3, 20), (1.5, -2.0, 6)])
def test_peak_excursion_matches_the_closed_form(a: float, c: float, n: int) -> None:
    # z⁺ = a·z + c·y, y⁺ = u (y is watched, starts at 0). The unstable mode's left
    # eigenvector is (1, c/a), so the program cancels z_N + (c/a)·y_N; the least peak |y|
    # is |z0|·a^(N+1)·(a − 1) / (|c|·(aᴺ − 1))
    z0 = -0.4
    am = [[a, c], [0.0, 0.0]]
    res = recovery_lp(am, [[0.0], [1.0]], [z0, 0.0], horizon=n, watched=[1])
    expect = abs(z0) * a ** (n + 1) * (a - 1) / (abs(c) * (a**n - 1))
    assert res.value == pytest.approx(expect, rel=1e-6)
    w = unstable_left_modes(am)
    assert w.shape == (1, 2)
    assert_allclose(w[0] / w[0, 0], [1.0, c / a], rtol=1e-12)


def test_the_inputs_it_returns_do_what_it_says() -> None:
    # an unstable oscillation (a complex pair, |λ| = 1.08) and a stable mode: simulate the
    # returned inputs on the model and check the predicted states, the unstable part
    # cancelled at N and the bounds
    rho, th = 1.08, 0.4
    am = np.zeros((3, 3))
    am[:2, :2] = rho * np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
    am[2, 2] = 0.5
    am[2, 0] = 0.3
    bm = np.array([[0.1], [0.02], [0.05]])
    x0 = np.array([0.2, -0.1, 0.05])
    res = recovery_lp(am, bm, x0, horizon=25, watched=[0, 1], u_lower=-3.0, u_upper=3.0)
    assert res.feasible
    x = x0.copy()
    for k in range(25):
        assert np.all(np.abs(res.u[k]) <= 3.0 + 1e-9)
        x = am @ x + bm @ res.u[k]
        assert_allclose(res.x[k + 1], x, atol=1e-9)
        assert np.max(np.abs(x[:2])) <= res.value + 1e-9
    assert_allclose(unstable_left_modes(am) @ x, 0.0, atol=1e-9)
    assert unstable_left_modes(am).shape == (2, 3)  # the pair: real and imaginary rows
    # too little torque to cancel the oscillation in time: infeasible, said so
    tight = recovery_lp(am, bm, x0, horizon=5, watched=[0], u_lower=-0.01, u_upper=0.01)
    assert not tight.feasible and tight.value == math.inf and tight.status == 2


def _chain(friction: float) -> PlanarChain:
    robot = load_chain_robot("gymnast")
    view = robot.view("real", friction=True)
    import dataclasses

    return PlanarChain(dataclasses.replace(view, friction=hand_friction(view, friction)))


def test_the_excursion_grows_where_the_hands_friction_nears_f_star() -> None:
    # the PBH margin vanishes at f*, so the same start needs a far larger swing there
    robot = load_chain_robot("gymnast")
    f_star, _ = uncontrollable_friction(_chain(0.3), (0.0, 0.0))
    lean = np.array([0.01, 0.0, 0.0])
    far, near = (
        recovery_excursion(
            ch,
            upright_equilibrium(ch, (0.0, 0.0)) + lean,
            lower=robot.lower,
            upper=robot.upper,
        )
        for ch in (_chain(0.45), _chain(f_star))
    )
    assert far.feasible and near.feasible
    assert near.value > 5 * far.value  # measured 8.7×: 0.50 against 0.058 rad
    # a linear program of a linear model: without a torque bound (and off the joint
    # limits), half the lean needs exactly half the swing
    ch = _chain(0.45)
    q_eq = upright_equilibrium(ch, (0.0, 0.0))
    whole, half = (recovery_excursion(ch, q_eq + s * lean, torque_limit=1e3) for s in (1, 0.5))
    assert half.value == pytest.approx(whole.value / 2, rel=1e-6)
    assert whole.value < far.value  # the 2 N·m bound costs swing


def test_a_solver_stopped_by_its_time_limit_answers_nan_not_a_guess() -> None:
    am = np.array([[1.2, 0.1], [0.0, 0.9]])
    res = recovery_lp(am, [[0.0], [1.0]], [0.3, 0.0], horizon=400, watched=[1], time_limit=1e-9)
    assert res.status == 1 and not res.feasible and math.isnan(res.value)
    with pytest.raises(InputError, match="time_limit must be a positive"):
        recovery_lp(am, [[0.0], [1.0]], [0.3, 0.0], horizon=4, watched=[1], time_limit=0.0)


def test_bad_input_is_named() -> None:
    with pytest.raises(InputError, match="horizon must be a whole number"):
        recovery_lp([[1.1]], [[1.0]], [0.1], horizon=0, objective="torque")
    with pytest.raises(InputError, match="objective must be"):
        recovery_lp([[1.1]], [[1.0]], [0.1], horizon=3, objective="energy")  # type: ignore[arg-type]
    with pytest.raises(InputError, match="needs the watched"):
        recovery_lp([[1.1]], [[1.0]], [0.1], horizon=3)
    with pytest.raises(InputError, match=r"x0 \(2,\)"):
        recovery_lp([[1.1]], [[1.0]], [0.1, 0.2], horizon=3, objective="torque")
    with pytest.raises(InputError, match="torque_limit must be > 0"):
        recovery_excursion(_chain(0.3), [1.6, 0.0, 0.0], torque_limit=0.0)
    with pytest.raises(InputError, match="duration >= ts"):
        recovery_excursion(_chain(0.3), [1.6, 0.0, 0.0], duration=0.001)


def _outcomes(path: Path, seed: int, ok: list[bool]) -> None:
    cfg = MonteCarloConfig(samples=len(ok), seed=seed)
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["index", "controller", "success", "friction"])
        for i, s in enumerate(ok):
            w.writerow([i, "identified", s, draw_sample(cfg, i).friction])


def test_recovery_cli_sets_the_bound_beside_a_runs_outcomes(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    outcomes, per = tmp_path / "out.csv", tmp_path / "exc.csv"
    ok = [True, False, True, False]
    _outcomes(outcomes, 5, ok)
    argv = ["recovery", "--samples", "4", "--seed", "5", "--json"]
    assert main([*argv, "--outcomes", str(outcomes), "--samples-csv", str(per)]) == 0
    out = json.loads(capsys.readouterr().out)
    with per.open() as fh:
        rows = list(csv.DictReader(fh))
    exc = np.array([float(r["recovery_excursion"]) for r in rows])
    assert np.all(exc > 0) and out["balanced"] == 2
    for row in out["thresholds"]:
        above = exc > row["threshold"]
        assert row["draws_above"] == int(above.sum())
        assert row["balanced_above"] == int(np.array(ok)[above].sum())
    # a file from another seed is refused, naming the mismatch
    assert main([*argv[:-1], "--seed", "6", "--outcomes", str(outcomes)]) == 2
    assert "comes from another run" in capsys.readouterr().err
    assert main(["recovery", "--samples", "2", "--outcomes", str(tmp_path / "no.csv")]) == 2
    assert "no such file" in capsys.readouterr().err


def test_recovery_excursions_are_the_same_on_two_processes_as_in_one() -> None:
    cfg = MonteCarloConfig(samples=5)
    one = recovery_excursions(cfg, workers=1)
    assert np.array_equal(one, recovery_excursions(cfg, workers=2))  # index order kept
    assert one[3] == sample_recovery(cfg, 3)  # each entry is its own sample's bound
    # on Dask's LocalCluster: the same bounds, in the same order
    assert np.array_equal(one, recovery_excursions(cfg, workers=2, engine="dask"))
    with pytest.raises(InputError, match="engine must be 'local' or 'dask', got 'ray'"):
        recovery_excursions(cfg, engine="ray")  # type: ignore[arg-type]
    with pytest.raises(InputError, match="workers must be a positive integer, got 0"):
        recovery_excursions(cfg, workers=0)
