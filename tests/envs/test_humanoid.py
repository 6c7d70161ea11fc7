"""bioloid/HumanoidStand-v0: the humanoid on its 18 AX-12 models, standing, pushed, limp."""

from __future__ import annotations

import math

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import bioloid.envs
from bioloid.envs import HumanoidStandEnv
from bioloid.envs.humanoid import RANDOM_SLOPE
from bioloid.errors import InputError
from bioloid.simulation.motionplay import FALL_TILT
from bioloid.units import POSITION_CENTER_TICK, RAD_PER_TICK


def rollout(env: HumanoidStandEnv, seed: int, actions: np.ndarray) -> np.ndarray:
    obs, info = env.reset(seed=seed)
    rows = [np.r_[obs, info["q"], 0.0]]
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        rows.append(np.r_[obs, info["q"], r])
        if term or trunc:
            break
    return np.array(rows)


def test_registered_with_its_spaces() -> None:
    # check_env and the rgb_array frames: tests/envs/test_envs.py, for every registered id
    assert "bioloid/HumanoidStand-v0" in bioloid.envs.ENVS
    env = gym.make("bioloid.envs:bioloid/HumanoidStand-v0", duration=0.3)
    assert isinstance(env.unwrapped, HumanoidStandEnv)
    assert env.observation_space.shape == (23,) and env.action_space.shape == (18,)
    np.testing.assert_allclose(env.unwrapped.ready_action, env.unwrapped.nominal.ready_q)
    assert env.unwrapped.ready_action in env.action_space
    env.close()


def test_seeded_resets_give_identical_trajectories() -> None:
    env = HumanoidStandEnv(randomize=True, duration=0.3)
    noise = np.random.default_rng(0).normal(0.0, 0.05, (30, 18))
    acts = env.ready_action + noise
    a = rollout(env, 7, acts)
    b = rollout(HumanoidStandEnv(randomize=True, duration=0.3), 7, acts)
    c = rollout(env, 8, acts)
    np.testing.assert_array_equal(a, b)
    assert np.abs(a - c).max() > 1e-6  # another seed: another body, slope and noise


def test_the_ready_pose_stands_for_two_seconds() -> None:
    env = HumanoidStandEnv(duration=2.0)
    _, info = env.reset(seed=0)
    tilt0 = info["tilt"]
    total, steps = 0.0, 0
    while True:
        _, r, term, trunc, info = env.step(env.ready_action)
        total, steps = total + r, steps + 1
        if term or trunc:
            break
    assert trunc and not term and info["is_success"] and steps == 200
    assert info["reason"] == "stood for 2 s"
    assert abs(info["tilt"] - tilt0) < math.radians(5.0) and info["height"] > 0.25
    assert 0.9 * steps < total < steps  # upright and still: nearly 1 a step


def test_the_observation_is_what_the_robot_senses() -> None:
    env = HumanoidStandEnv(duration=0.5)
    env.reset(seed=1)
    for _ in range(20):
        obs, *_ = env.step(env.ready_action)
    r = env.nominal
    gyro, accel, q = obs[:2], obs[2:5], obs[5:]
    np.testing.assert_allclose(gyro / r.gyro.resolution, np.rint(gyro / r.gyro.resolution))
    np.testing.assert_allclose(accel / r.accel.resolution, np.rint(accel / r.accel.resolution))
    assert 0.8 * 9.81 < accel[1] < 1.2 * 9.81  # standing: about g along the torso's up
    ticks = r.q_to_ticks(q)
    np.testing.assert_allclose(ticks, np.rint(ticks), atol=1e-9)  # whole encoder ticks
    assert np.abs(q - env.plant.q).max() <= RAD_PER_TICK  # within a tick of the truth
    assert obs in env.observation_space


def test_goals_are_written_as_whole_ticks_within_the_servo_range() -> None:
    env = HumanoidStandEnv(duration=0.5)
    env.reset(seed=0)
    a = env.ready_action + 0.3 * RAD_PER_TICK  # rounds back to the ready ticks
    a[0] = 10.0  # beyond the servo's range: clipped to the register's
    env.step(a)
    goal_ticks = env.plant.servos.goal_position / RAD_PER_TICK + POSITION_CENTER_TICK
    np.testing.assert_allclose(goal_ticks[1:], env.nominal.ready_ticks[1:], atol=1e-9)
    assert round(goal_ticks[0]) in (0, 1023)
    with pytest.raises(InputError, match="18 goal angles"):
        env.step(np.zeros(3))
    with pytest.raises(InputError, match="finite"):
        env.step(np.full(18, np.nan))


def test_a_push_makes_it_fall_and_ends_the_episode() -> None:
    env = HumanoidStandEnv(duration=3.0)
    env.reset(seed=0)
    d = env.plant.data
    torso = mujoco.mj_name2id(env.plant.model, mujoco.mjtObj.mjOBJ_BODY, "torso")
    d.xfrc_applied[torso, 0] = 6.0  # 6 N forward for 0.15 s
    for k in range(300):
        if k == 15:
            d.xfrc_applied[torso, 0] = 0.0
        _, r, term, trunc, info = env.step(env.ready_action)
        if term or trunc:
            break
    assert term and not trunc and not info["is_success"]
    assert info["tilt"] > FALL_TILT and r < 0.0 and info["fell_at"] < 1.5
    assert info["reason"].startswith(f"fell at {info['fell_at']:.2f} s: torso tilted")
    with pytest.raises(InputError, match="reset"):
        env.step(env.ready_action)


def test_without_torque_it_collapses_and_ends() -> None:
    env = HumanoidStandEnv(torque_limit=0.0, duration=3.0)
    env.reset(seed=0)
    for _ in range(300):
        _, _, term, trunc, info = env.step(env.ready_action)
        if term or trunc:
            break
    assert term and info["fell_at"] < 1.5
    assert np.all(info["torque"] == 0.0)


def test_options_fix_or_draw_the_body_and_servos() -> None:
    env = HumanoidStandEnv(randomize=True, duration=0.1)
    draws = []
    for seed in range(3):
        env.reset(seed=seed)
        draws.append(env.draw)
        assert np.all(np.abs(env.draw["mass_scale"] - 1.0) <= 0.10)
        assert RANDOM_SLOPE[0] <= env.draw["slope"] <= RANDOM_SLOPE[1]
        np.testing.assert_allclose(env.plant.servos.cw_slope, env.draw["slope"])
        masses = env.plant.model.body_mass[1:]
        assert math.isclose(masses.sum(), env.real.total_mass, rel_tol=1e-9)
    assert len({d["slope"] for d in draws}) == 3
    fixed = HumanoidStandEnv(randomize=True, spread=0.0, friction=0.5, slope=0.2)
    fixed.reset(seed=0)
    assert fixed.draw["slope"] == 0.2 and fixed.draw["friction"] == 0.5
    assert math.isclose(fixed.real.total_mass, fixed.nominal.total_mass)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"ts": 0.0105}, "whole multiple"),
        ({"spread": 1.5}, "spread"),
        ({"slope": (0.3, 0.1)}, "slope"),
        ({"torque_limit": 2.0}, "torque_limit"),
        ({"render_mode": "ascii"}, "render_mode"),
        ({"randomize": "yes"}, "randomize"),
    ],
)
def test_bad_options_are_refused_in_one_line(kwargs: dict[str, object], match: str) -> None:
    with pytest.raises(InputError, match=match) as exc:
        HumanoidStandEnv(**kwargs)  # type: ignore[arg-type]
    assert "\n" not in str(exc.value)


def test_human_rendering_needs_a_display(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(InputError, match="needs a display"):
        gym.make("bioloid/HumanoidStand-v0", render_mode="human")
