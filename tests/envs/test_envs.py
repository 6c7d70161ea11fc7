"""The gymnast environments: Gymnasium's checker, seeding, options, rewards, rendering."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.utils.passive_env_checker import env_render_passive_checker

import bioloid.envs
from bioloid.envs import HandstandEnv, SwingupEnv
from bioloid.envs.gymnast import REACH_ANGLE, REACH_RATE
from bioloid.errors import InputError
from bioloid.studies.draws import MonteCarloConfig, draw_sample
from bioloid.studies.scenarios import get_scenario
from bioloid.units import RAD_PER_TICK


def rollout(env: gym.Env, seed: int, steps: int, actions: np.ndarray) -> np.ndarray:
    obs, info = env.reset(seed=seed)
    rows = [np.r_[obs, info["q"], info["qd"], 0.0]]
    for k in range(steps):
        obs, r, term, trunc, info = env.step(actions[k])
        rows.append(np.r_[obs, info["q"], info["qd"], r])
        if term or trunc:
            break
    return np.array(rows)


@pytest.mark.parametrize("env_id", sorted(bioloid.envs.ENVS))
def test_check_env_passes(env_id: str) -> None:
    # render modes are checked below: "human" needs a display this machine has not
    env = gym.make(env_id, duration=0.5, randomize=True, render_mode="rgb_array")
    if env_id.startswith("bioloid/Humanoid"):
        # its actions are goal angles in rad (docs/envs.md), which the checker warns about
        with pytest.warns(UserWarning, match="symmetric and normalized"):
            check_env(env.unwrapped, skip_render_check=True)
    else:
        check_env(env.unwrapped, skip_render_check=True)
    env.reset(seed=3)
    frame = env_render_passive_checker(env.unwrapped)
    assert frame.shape == (360, 480, 3) and frame.dtype == np.uint8
    assert frame.std() > 10  # a scene, not a blank frame
    env.close()


@pytest.mark.parametrize("cls", [HandstandEnv, SwingupEnv])
def test_seeded_resets_give_identical_trajectories(cls: type) -> None:
    acts = np.random.default_rng(5).uniform(-1, 1, (40, 2))
    opts = {"randomize": True, "angle_noise": 1e-3, "gyro_noise": 0.02, "duration": 0.4}
    a = rollout(cls(**opts), 11, 40, acts)
    b = rollout(cls(**opts), 11, 40, acts)
    c = rollout(cls(**opts), 12, 40, acts)
    np.testing.assert_array_equal(a, b)
    assert a.shape != c.shape or np.abs(a - c).max() > 1e-6  # another seed, another draw
    # an unseeded reset after a seeded one goes on with the generator: still reproducible
    e1, e2 = cls(**opts), cls(**opts)
    e1.reset(seed=4)
    e2.reset(seed=4)
    np.testing.assert_array_equal(e1.reset()[0], e2.reset()[0])


def test_the_observation_is_what_the_robot_senses() -> None:
    env = HandstandEnv("gyro-quantized", duration=0.3)
    obs, info = env.reset(seed=0)
    for _ in range(8):
        obs, _, term, _, info = env.step([0.0, 0.0])
    assert not term
    ticks = obs[:3] / RAD_PER_TICK
    np.testing.assert_allclose(ticks, np.round(ticks), atol=1e-9)  # encoder steps
    gyro_step = math.radians(10.0)
    assert obs[6] / gyro_step == pytest.approx(round(obs[6] / gyro_step), abs=1e-9)
    true_gyro = info["qd"][0] + info["qd"][1]
    assert abs(obs[6] - true_gyro) <= gyro_step / 2 + 1e-12
    assert obs[3] == pytest.approx(obs[6] - obs[4], abs=1e-12)  # q̇1 = gyro − q̇2
    ideal = HandstandEnv("dlqr-10ms", duration=0.3)
    obs, info = ideal.reset(seed=0)
    np.testing.assert_array_equal(obs[:6], np.r_[info["q"], info["qd"]])


def test_the_action_goes_through_the_servo_dead_zone() -> None:
    # 10 % dead zone: nothing under 0.21 N·m per joint, at most 1.888 N·m (docs/simulation.md)
    env = HandstandEnv("deadzone", duration=0.1)
    env.reset(seed=0)
    _, _, _, _, info = env.step([0.1 / 2.0, 0.3 / 2.0])
    assert info["u"][0] == 0.0 and 0.0 < info["u"][1] < 0.3
    _, _, _, _, info = env.step([3.0, -3.0])  # beyond the box: the servos saturate
    np.testing.assert_allclose(info["u"], [1.888, -1.888], atol=2e-3)
    np.testing.assert_array_equal(info["u_cmd"], [6.0, -6.0])


def test_reward_is_the_documented_one() -> None:
    env = HandstandEnv(torque_cost=0.1, duration=0.2)
    env.reset(seed=0)
    _, r, _, _, info = env.step([0.5, -0.25])
    phi = info["cog_angle"]
    want = 1 - (phi / math.radians(30)) ** 2 - 0.1 * np.mean((info["u"] / 2.0) ** 2)
    assert r == pytest.approx(want, rel=1e-12)
    sw = SwingupEnv(torque_cost=0.0, duration=0.2)
    sw.reset(seed=0)
    _, r, _, _, info = sw.step([0.0, 0.0])
    assert r == pytest.approx(0.5 * (1 + math.cos(info["cog_angle"])), rel=1e-12)
    assert r < 0.01  # hanging: the CoG under the bar


def test_options_fix_or_draw_each_parameter() -> None:
    env = HandstandEnv(randomize=True, deadzone=0.08, friction=(0.1, 0.2), spread=0.0)
    draws = []
    for s in range(5):
        env.reset(seed=s)
        assert env.draw is not None
        draws.append(env.draw)
        assert env.actuator.deadzone == 0.08
        assert 0.1 <= env.real.joints[0].friction <= 0.2
        for real, nominal in zip(env.real.links, env.nominal.links, strict=True):
            assert (real.mass, real.length) == (nominal.mass, nominal.length)  # spread 0
    assert len({d.friction for d in draws}) == 5
    assert len({d.lean for d in draws}) == 5 and all(abs(d.lean) <= 0.01 for d in draws)
    # defaults: the scenario's values, no draw
    env = HandstandEnv("dlqr-10ms")
    env.reset(seed=1)
    assert env.actuator.deadzone == 0.0 and env.real.joints[0].friction == 0.0
    np.testing.assert_array_equal(env._q, [math.pi / 2 + 0.05, 0.0, 0.0])
    assert env.options.ts == 0.01 and env.options.duration == get_scenario("dlqr-10ms").duration
    full = HandstandEnv()  # all non-idealities: the robot as it is
    assert full.options.sensors.encoder and full.options.sensors.gyro
    assert full.options.deadzone == (0.1, 0.1) and full.options.friction == (0.3, 0.3)


def test_a_reset_replays_a_monte_carlo_sample() -> None:
    cfg = MonteCarloConfig(seed=7)
    d = draw_sample(cfg, 3)
    env = HandstandEnv(randomize=True)
    env.reset(seed=0, options={"draw": d})
    assert env.draw == d and env.actuator.deadzone == d.deadzone
    assert env.real.joints[0].friction == d.friction
    assert env.real.links[1].mass == pytest.approx(env.nominal.links[1].mass * d.mass[1])


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"deadzone": 1.5}, "deadzone"),
        ({"friction": (0.3, 0.1)}, "friction"),
        ({"plant": "bullet"}, "plant"),
        ({"ts": 0.0105}, "multiple"),
        ({"x0": (1, 2)}, "x0"),
        ({"randomize": "yes"}, "randomize"),
        ({"render_mode": "ansi"}, "render_mode"),
        ({"scenario": "nope"}, "scenario"),
    ],
)
def test_bad_options_are_refused_in_one_line(kwargs: dict, match: str) -> None:
    with pytest.raises(InputError, match=match) as exc:
        HandstandEnv(**kwargs)
    assert "\n" not in str(exc.value)


def test_human_rendering_needs_a_display(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(InputError, match="needs a display"):
        gym.make("bioloid/Handstand-v0", render_mode="human")


def test_step_after_the_end_and_bad_actions_are_refused() -> None:
    env = HandstandEnv(duration=0.02)
    env.reset(seed=0)
    with pytest.raises(InputError, match="finite"):
        env.step([math.nan, 0.0])
    with pytest.raises(InputError, match="2 entries"):
        env.step([0.0])
    env.step([0.0, 0.0])
    _, _, term, trunc, info = env.step([0.0, 0.0])
    assert trunc and not term and info["is_success"] and info["reason"] == "balanced for 0.02 s"
    with pytest.raises(InputError, match="reset"):
        env.step([0.0, 0.0])


def test_swingup_success_is_reaching_and_holding_the_region() -> None:
    from bioloid.control.registry import make_controller
    from bioloid.envs import ControllerPolicy

    assert (REACH_ANGLE, REACH_RATE) == (math.radians(5.0), 0.5)  # as `simulate swingup`
    # started in the handstand region, the DLQR holds it: success after `hold` s
    env = SwingupEnv("dlqr-10ms", x0=(0.0543, 0, 0, 0, 0, 0), hold=0.5, duration=1.0)
    pol = ControllerPolicy(make_controller("dlqr", ts=0.01, compensation="hands"))
    obs, info = env.reset(seed=0)
    pol.reset()
    success_t = None
    while True:
        obs, r, term, trunc, info = env.step(pol(obs))
        if info["is_success"] and success_t is None:
            success_t = info["t"]
        if term or trunc:
            break
    assert trunc and info["is_success"] and info["reached_at"] is not None
    assert success_t == pytest.approx(info["reached_at"] + 0.5)
    assert r > 0.99
    # hanging with no torque: never reached, never a fall (the fall rule waits for the region)
    env = SwingupEnv("dlqr-10ms", duration=0.5)
    env.reset(seed=0)
    for _ in range(50):
        _, _, term, trunc, info = env.step([0.0, 0.0])
    assert trunc and not term and not info["is_success"]
    assert info["reason"] == "did not reach the handstand"


def test_registration_and_the_entry_point() -> None:
    import importlib
    import tomllib
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    meta = tomllib.loads((root / "pyproject.toml").read_text(encoding="utf-8"))
    assert any(d.startswith("gymnasium") for d in meta["project"]["dependencies"])
    target = meta["project"]["entry-points"]["gymnasium.envs"]["bioloid"]
    module, func = target.split(":")
    fn = getattr(importlib.import_module(module), func)
    for env_id in bioloid.envs.ENVS:
        gym.registry.pop(env_id, None)
    fn()
    fn()  # twice is harmless
    assert set(bioloid.envs.ENVS) <= set(gym.registry)
    # Gymnasium 1.x's way to a third-party id: "module:id" imports the module first
    env = gym.make("bioloid.envs:bioloid/Handstand-v0", duration=0.1)
    assert isinstance(env.unwrapped, HandstandEnv)
    env.close()


def test_a_start_past_the_fall_rule_is_refused() -> None:
    env = HandstandEnv(x0=(0.7, 0, 0, 0, 0, 0))  # 40° of lean: already fallen
    with pytest.raises(InputError, match=r"would end at its start: fell at 0\.00 s"):
        env.reset(seed=0)
