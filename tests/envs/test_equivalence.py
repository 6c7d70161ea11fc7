"""The DLQR through the environment gives `bioloid simulate handstand`'s run, bit for bit.

`simulate handstand --scenario S --seed N` is :func:`run_scenario` (cli/simulate_cmd.py);
the environment made from the same scenario, stepped by the scenario's controller through
:class:`ControllerPolicy`, must give the same outcome (balanced or the same fall, at the
same time, for the same reason) and the same trajectory (angles, rates, torques).
"""

from __future__ import annotations

import numpy as np
import pytest

from bioloid.control.registry import make_controller
from bioloid.envs import ControllerPolicy, HandstandEnv
from bioloid.studies.scenarios import get_scenario, run_scenario


def env_run(env: HandstandEnv, policy: ControllerPolicy, seed: int) -> tuple[dict, np.ndarray]:
    obs, info = env.reset(seed=seed)
    policy.reset()
    policy.check(env)
    rows = [np.r_[info["q"], info["qd"]]]
    while True:
        obs, _, term, trunc, info = env.step(policy(obs))
        rows.append(np.r_[info["q"], info["qd"], info["u_cmd"], info["u"]])
        if term or trunc:
            return info, np.array(rows, dtype=object)


@pytest.mark.parametrize(
    ("name", "duration", "balanced"),
    [
        ("gyro-quantized", 1.5, True),  # encoders and gyro quantised
        ("bar-friction", 1.0, False),  # falls at 0.16 s (docs/simulation.md)
        ("deadzone", 4.0, False),  # dead zone, quantisation: fails after seconds
    ],
)
def test_dlqr_through_the_env_is_simulate_handstand(
    name: str, duration: float, balanced: bool
) -> None:
    sc = get_scenario(name).replace(duration=duration)
    seed = 3
    res = run_scenario(sc, seed=seed)
    env = HandstandEnv(sc)
    ctrl = make_controller(sc.controller, None, ts=sc.ts, compensation=sc.compensation)
    info, rows = env_run(env, ControllerPolicy(ctrl), seed)
    out, tr = res.outcome, res.trajectory
    assert out.balanced is balanced
    assert info["is_success"] is out.balanced
    assert info["fell_at"] == out.fell_at
    assert info["reason"] == out.reason
    if not balanced:  # simulate counts the samples up to the fall, the env the steps
        assert info["saturation"] == pytest.approx(out.saturation * len(tr) / (len(tr) - 1))
    q = np.array([r[:6] for r in rows], dtype=float)
    assert q.shape == (len(tr), 6)
    np.testing.assert_array_equal(q[:, :3], tr.q)
    np.testing.assert_array_equal(q[:, 3:], tr.qd)
    u_cmd = np.array([r[6:8] for r in rows[1:]], dtype=float)
    u = np.array([r[8:10] for r in rows[1:]], dtype=float)
    np.testing.assert_array_equal(u_cmd, tr.u_cmd[: len(u_cmd)])
    np.testing.assert_array_equal(u, tr.u[: len(u)])


def test_the_same_on_the_mujoco_plant() -> None:
    sc = get_scenario("bar-friction").replace(duration=0.5, plant="mujoco")
    res = run_scenario(sc, seed=0)
    env = HandstandEnv(sc)
    assert env.options.plant == "mujoco"
    ctrl = make_controller(sc.controller, None, ts=sc.ts, compensation=sc.compensation)
    info, rows = env_run(env, ControllerPolicy(ctrl), 0)
    assert (info["fell_at"], info["reason"]) == (res.outcome.fell_at, res.outcome.reason)
    q = np.array([r[:3] for r in rows], dtype=float)
    np.testing.assert_array_equal(q, res.trajectory.q)


def test_a_replayed_monte_carlo_sample_is_the_monte_carlos_run() -> None:
    # the environment's draw is the Monte Carlo's: sample i replayed through the env with the
    # DLQR ends as run_sample's (perturbed body, friction, dead zone, start)
    from bioloid.studies.draws import MonteCarloConfig, draw_sample
    from bioloid.studies.montecarlo import run_sample

    cfg = MonteCarloConfig(samples=3, duration=1.0, seed=2)
    env = HandstandEnv(randomize=True, plant_step=cfg.plant_step, duration=cfg.duration)
    outcomes = set()
    for i in range(3):
        mc = run_sample("dlqr", cfg, i)
        obs, _ = env.reset(seed=0, options={"draw": draw_sample(cfg, i)})
        policy = ControllerPolicy(make_controller("dlqr", ts=0.01))
        while True:
            obs, _, term, trunc, info = env.step(policy(obs))
            if term or trunc:
                break
        assert (info["is_success"], info["fell_at"], info["reason"]) == (
            mc.success,
            mc.fell_at,
            mc.reason,
        )
        outcomes.add(mc.reason)
    assert len(outcomes) == 3  # three different runs, not one outcome thrice
