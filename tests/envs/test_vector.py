"""The vector environment: the batched NumPy kernel, the sub-environments, autoreset."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from bioloid.envs import HandstandEnv, HandstandVectorEnv, SwingupVectorEnv
from bioloid.envs.vector import compiled_rk4, numpy_rk4, sequential
from bioloid.errors import InputError
from bioloid.robots import load_chain_robot
from bioloid.simulation.plants import PlanarPlant
from bioloid.studies.draws import MonteCarloConfig, draw_sample, perturbed_robot


def test_the_numpy_kernel_integrates_each_plants_equations() -> None:
    # five different bodies (Monte Carlo draws), random torques, 1 s: PlanarPlant to round-off
    rng = np.random.default_rng(0)
    nominal = load_chain_robot("gymnast")
    cfg = MonteCarloConfig(spread=0.2, friction=(0.0, 0.5))
    plants = [PlanarPlant(perturbed_robot(nominal, draw_sample(cfg, i))) for i in range(5)]
    x = np.c_[np.pi / 2 + rng.uniform(-0.3, 0.3, (5, 3)), rng.uniform(-1, 1, (5, 3))]
    for p, xi in zip(plants, x, strict=True):
        p.reset(xi[:3], xi[3:])
    err = 0.0
    for k in range(100):
        u = rng.uniform(-2.5, 2.5, (5, 2)) if k < 5 else np.zeros((5, 2))  # beyond ±2 N·m: clamped
        x = numpy_rk4(x, u, plants, 0.01)
        ref = sequential(np.zeros_like(x), u, plants, 0.01)
        err = max(err, float(np.abs(x - ref).max()))
        x = ref  # the same start for the next period: one period's error each time
    assert err < 1e-12
    assert np.abs(x - np.c_[np.pi / 2 * np.ones((5, 1)), np.zeros((5, 5))]).max() > 0.5


def test_the_compiled_kernel_is_each_plants_step_bit_for_bit() -> None:
    # five different bodies, random torques (some beyond the clamp), 1 s from one start
    rng = np.random.default_rng(3)
    nominal = load_chain_robot("gymnast")
    cfg = MonteCarloConfig(spread=0.2, friction=(0.0, 0.5))
    plants = [PlanarPlant(perturbed_robot(nominal, draw_sample(cfg, i))) for i in range(5)]
    x = np.c_[np.pi / 2 + rng.uniform(-0.3, 0.3, (5, 3)), rng.uniform(-1, 1, (5, 3))]
    for p, xi in zip(plants, x, strict=True):
        p.reset(xi[:3], xi[3:])
    for k in range(100):
        u = rng.uniform(-2.5, 2.5, (5, 2)) if k < 5 else np.zeros((5, 2))
        x = compiled_rk4(x, u, plants, 0.01)
        np.testing.assert_array_equal(x, sequential(np.zeros_like(x), u, plants, 0.01))
    assert np.abs(x[:, :3] - np.pi / 2).max() > 0.5  # they moved: a test that can fail


@pytest.mark.parametrize("kernel", ["sequential", "compiled"])
@pytest.mark.parametrize(
    "opts",
    [
        {"randomize": True, "duration": 0.3, "gyro_noise": 0.01},  # each its own servos
        {"scenario": "deadzone", "lean": 0.02, "duration": 0.3},  # alike servos: one call
    ],
)
def test_sub_environments_are_the_single_environments(kernel: str, opts: dict) -> None:
    vec = HandstandVectorEnv(3, kernel=kernel, **opts)
    singles = [HandstandEnv(**opts) for _ in range(3)]
    obs, _ = vec.reset(seed=10)
    for i, env in enumerate(singles):
        np.testing.assert_array_equal(obs[i], env.reset(seed=10 + i)[0])
    acts = np.random.default_rng(1).uniform(-0.3, 0.3, (30, 3, 2))
    ended = np.zeros(3, dtype=bool)
    for a in acts:
        o, r, term, trunc, _ = vec.step(a)
        for i, env in enumerate(singles):
            if ended[i]:
                continue
            oi, ri, ti, tri, _ = env.step(a[i])
            np.testing.assert_array_equal(o[i], oi)
            assert (r[i], term[i], trunc[i]) == (ri, ti, tri)
            ended[i] = ti or tri


def test_numpy_kernel_env_agrees_with_the_sequential_one() -> None:
    opts = {"scenario": "dlqr-10ms", "randomize": True, "duration": 0.2}
    a = HandstandVectorEnv(4, kernel="numpy", **opts)
    b = HandstandVectorEnv(4, kernel="sequential", **opts)
    assert a.kernel is numpy_rk4
    assert HandstandVectorEnv(1, duration=0.1).kernel is compiled_rk4  # the planar default
    np.testing.assert_array_equal(a.reset(seed=0)[0], b.reset(seed=0)[0])
    acts = np.random.default_rng(2).uniform(-0.2, 0.2, (15, 4, 2))
    for act in acts:
        ra, rb = a.step(act), b.step(act)
        np.testing.assert_allclose(ra[0], rb[0], atol=1e-11)
        np.testing.assert_allclose(ra[1], rb[1], atol=1e-11)
        np.testing.assert_array_equal(ra[2], rb[2])


def test_autoreset_on_the_next_step() -> None:
    vec = SwingupVectorEnv(2, duration=0.03, scenario="dlqr-10ms")
    vec.reset(seed=0)
    for _ in range(2):
        _, _, term, trunc, _ = vec.step(np.zeros((2, 2)))
        assert not (term.any() or trunc.any())
    _, _, term, trunc, info = vec.step(np.zeros((2, 2)))
    assert trunc.all() and info["_reason"].all()
    assert list(info["reason"]) == ["did not reach the handstand"] * 2
    obs, rew, term, trunc, _ = vec.step(np.ones((2, 2)))  # reset: the action is ignored
    np.testing.assert_array_equal(rew, 0.0)
    np.testing.assert_array_equal(obs[:, 3:], 0.0)  # at rest again
    assert vec.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP


def test_make_vec_builds_the_batched_env() -> None:
    import bioloid.envs  # noqa: F401  (registers)

    vec = gym.make_vec(
        "bioloid/Handstand-v0", num_envs=3, vectorization_mode="vector_entry_point", duration=0.1
    )
    obs, _ = vec.reset(seed=0)
    assert obs.shape == (3, 7) and obs in vec.observation_space
    obs, rew, *_ = vec.step(vec.action_space.sample())
    assert rew.shape == (3,)
    vec.close()


def test_bad_vector_options() -> None:
    with pytest.raises(InputError, match="num_envs"):
        HandstandVectorEnv(0)
    with pytest.raises(InputError, match="kernel"):
        HandstandVectorEnv(2, kernel="cuda")
    with pytest.raises(InputError, match="planar"):
        HandstandVectorEnv(2, kernel="numpy", plant="mujoco")
    with pytest.raises(InputError, match="planar"):
        HandstandVectorEnv(2, kernel="compiled", plant="mujoco")
    vec = HandstandVectorEnv(2)
    vec.reset(seed=0)
    with pytest.raises(InputError, match="shape"):
        vec.step(np.zeros(2))
