"""Swing-up: the collocation model, the plan's physics, and the closed loop on both plants."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from bioloid.cli.main import main
from bioloid.control.swingup import _casadi_dynamics, plan_swingup
from bioloid.dynamics import PlanarChain, upright_equilibrium
from bioloid.errors import InputError
from bioloid.robots import load_chain_robot


@pytest.fixture(scope="module")
def chain() -> PlanarChain:
    return PlanarChain(load_chain_robot("gymnast").view("real", friction=True))


def test_collocation_dynamics_equal_the_chain(chain: PlanarChain, rng: np.random.Generator) -> None:
    f = _casadi_dynamics(chain)
    for _ in range(20):
        x = rng.uniform(-3, 3, 6)
        u = rng.uniform(-2, 2, 2)
        assert_allclose(
            np.asarray(f(x, u)).ravel(), chain.state_derivative(x, u), rtol=1e-10, atol=1e-10
        )


def test_upright_equilibrium_puts_the_cog_over_the_bar(chain: PlanarChain) -> None:
    for posture in ((0.0, 0.0), (0.05, -0.05), (0.0, 0.3)):
        q = upright_equilibrium(chain, posture)
        assert abs(float(chain.com(q)[0])) < 1e-12
        assert float(chain.com(q)[1]) > 0  # up, not hanging
        assert_allclose(q[1:], posture)


def test_bad_plan_options_are_refused() -> None:
    with pytest.raises(InputError, match="u_max must be a positive"):
        plan_swingup(u_max=-1.0)
    with pytest.raises(InputError, match="nodes must be an integer"):
        plan_swingup(nodes=3)


@pytest.mark.slow
def test_plan_obeys_torque_limits_and_physics(chain: PlanarChain) -> None:
    robot = load_chain_robot("gymnast")
    plan = plan_swingup(robot)
    assert np.abs(plan.u).max() <= plan.u_max + 1e-6
    for i, j in enumerate(robot.joints):
        if j.actuated:
            assert plan.x[:, i].min() >= j.lower - 1e-9
            assert plan.x[:, i].max() <= j.upper + 1e-9
    assert_allclose(plan.x[0], [-math.pi / 2, 0, 0, 0, 0, 0], atol=1e-9)
    assert_allclose(plan.x[-1], plan.x_goal, atol=1e-9)
    # energy balance: work of the motors − friction loss = ΔE, integrated along the
    # collocation's cubic (Hermite) state between nodes, the input linear between them
    f = _casadi_dynamics(chain)
    fd = np.array([np.asarray(f(x, u)).ravel() for x, u in zip(plan.x, plan.u, strict=True)])
    r = np.linspace(0.0, 1.0, 41)[:, None]
    work = 0.0
    for i in range(plan.t.size - 1):
        h = plan.t[i + 1] - plan.t[i]
        x = (
            (2 * r**3 - 3 * r**2 + 1) * plan.x[i]
            + (r**3 - 2 * r**2 + r) * h * fd[i]
            + (-2 * r**3 + 3 * r**2) * plan.x[i + 1]
            + (r**3 - r**2) * h * fd[i + 1]
        )
        u = (1 - r) * plan.u[i] + r * plan.u[i + 1]
        qd_s = x[:, 3:]
        power = (u * qd_s[:, 1:]).sum(axis=1) - chain.params.friction[0] * qd_s[:, 0] ** 2
        work += float(np.trapezoid(power, r[:, 0] * h))
    e = chain.energy(plan.x[:, :3], plan.x[:, 3:]).total
    assert_allclose(e[-1] - e[0], work, rtol=0.02)
    # the handstand is 2·(height of the CoG)·m·g above hanging
    assert e[-1] - e[0] > 8.0


@pytest.mark.slow
@pytest.mark.parametrize("plant", ["planar", "mujoco"])
def test_swingup_reaches_and_holds_on_both_plants(
    plant: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["simulate", "swingup", "--plant", plant, "--hold", "4", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["held"] is True, out["reason"]
    assert out["reached_at"] is not None and out["reached_at"] <= out["plan_duration"] + 1.0
    assert max(out["peak_torque"]) <= 2.0 + 1e-9
    assert out["switched_at"] is not None


@pytest.mark.slow
def test_swingup_hands_over_to_the_identified_controller(
    capsys: pytest.CaptureFixture[str],
) -> None:
    """The chosen balance controller: the hanging experiment first (the robot starts there),
    then the swing-up, then `identified` designed on the experiment's estimate."""
    argv = ["simulate", "swingup", "--plant", "mujoco", "--controller", "identified"]
    assert main([*argv, "--hold", "4", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["held"] is True, out["reason"]
    assert out["controller"] == "identified"
    assert out["reached_at"] is not None and out["reached_at"] <= out["plan_duration"] + 1.0
    assert max(out["peak_torque"]) <= 2.0 + 1e-9


def test_swingup_cli_refuses_a_bad_plant(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["simulate", "swingup", "--plant", "moon"]) == 2
    err = capsys.readouterr().err
    assert "moon" in err and len(err.strip().splitlines()) == 1
