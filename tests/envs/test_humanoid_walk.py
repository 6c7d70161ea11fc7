"""bioloid/HumanoidWalk-v0: the walk's command in the observation, its fall rule, and the
closed-loop WalkController through the environment equal to run_pose_loop (issue 30)."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import bioloid.envs
from bioloid.envs import HumanoidWalkEnv, PosePolicy
from bioloid.errors import InputError
from bioloid.locomotion.footsteps import VelocityCommand
from bioloid.locomotion.walker import WalkController
from bioloid.simulation.bodyloop import run_pose_loop
from bioloid.simulation.humanoid import HumanoidPlant
from bioloid.simulation.humanoid_sensors import TorsoSensors
from bioloid.simulation.walk import FALL_HEIGHT


def walker(vx: float, duration: float) -> WalkController:
    return WalkController.planned(VelocityCommand(vx), duration=duration)


def test_registered_with_the_command_in_the_observation() -> None:
    assert "bioloid/HumanoidWalk-v0" in bioloid.envs.ENVS
    env = gym.make("bioloid/HumanoidWalk-v0", command=(0.1, 0.0, 0.2), duration=0.2)
    assert isinstance(env.unwrapped, HumanoidWalkEnv)
    assert env.observation_space.shape == (26,) and env.action_space.shape == (18,)
    obs, _ = env.reset(seed=0)
    assert obs in env.observation_space
    np.testing.assert_array_equal(obs[23:], [0.1, 0.0, 0.2])
    obs, _ = env.reset(seed=0, options={"command": (0.0, 0.05, 0.0)})
    np.testing.assert_array_equal(obs[23:], [0.0, 0.05, 0.0])
    env.close()


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"command": (0.2, 0.0)}, "three finite numbers"),
        ({"command": (0.5, 0.0, 0.0)}, r"vx 0.5 is beyond ±0.3"),
        ({"command": (0.0, 0.0, math.nan)}, "three finite numbers"),
    ],
)
def test_a_bad_command_is_refused(kwargs: dict[str, object], match: str) -> None:
    with pytest.raises(InputError, match=match):
        HumanoidWalkEnv(**kwargs)  # type: ignore[arg-type]


def test_the_walk_controller_through_the_env_is_run_pose_loop() -> None:
    """PosePolicy(WalkController) steps the environment exactly as run_pose_loop steps a
    plant built the same way (the same noise seed, the walk's compliance): bit for bit."""
    duration = 3.0
    env = HumanoidWalkEnv(command=(0.2, 0.0, 0.0), duration=duration)
    policy = PosePolicy(walker(0.2, duration), env)
    obs, _ = env.reset(seed=7)
    policy.reset()
    rows, rewards = [], []
    while True:
        obs, reward, term, trunc, info = env.step(policy(obs))
        assert env.plant is not None
        rows.append(env.plant.data.qpos.copy())
        rewards.append(reward)
        if term or trunc:
            break
    assert trunc and not term and info["is_success"]
    # the direct loop, on a plant made as the environment makes its own
    robot = env.nominal
    plant = HumanoidPlant(robot, h=env.plant_step)
    plant.set_compliance(margin=env.margin, slope=env.slope[0], punch=env.punch)
    plant.sensors = TorsoSensors(robot, seed=env.draw["sensor_seed"], noise=True)
    ref = run_pose_loop(plant, walker(0.2, duration), duration)
    nq = plant.model.nq
    direct = np.vstack([ref.state[1:, 1 : 1 + nq], ref.final_state[1 : 1 + nq]])
    np.testing.assert_array_equal(np.array(rows), direct)
    # and it walked forward (3 s: the stance, a half-speed first step, then 0.2 m/s)
    assert rows[-1][0] - rows[0][0] > 0.2


def _second_half_reward(command: tuple[float, float, float], walk: bool) -> float:
    env = HumanoidWalkEnv(command=command, duration=3.0)
    obs, _ = env.reset(seed=1)
    policy = PosePolicy(walker(command[0], 3.0), env)
    policy.reset()
    rewards = []
    for _ in range(env.steps):
        obs, r, term, _, _ = env.step(policy(obs) if walk else env.ready_action)
        rewards.append(r)
        assert not term
    return float(np.mean(rewards[len(rewards) // 2 :]))


def test_the_reward_prefers_doing_what_the_command_says() -> None:
    walking = _second_half_reward((0.2, 0.0, 0.0), walk=True)
    standing = _second_half_reward((0.2, 0.0, 0.0), walk=False)
    asked_to_stand = _second_half_reward((0.0, 0.0, 0.0), walk=False)
    assert walking > standing + 0.1  # measured 0.85 against 0.63 (4 s, seed 7)
    assert asked_to_stand > standing + 0.5  # standing still is what a zero command asks


def test_the_fall_rule_is_the_walks() -> None:
    env = HumanoidWalkEnv(duration=3.0, torque_limit=0.0)  # limp: it sinks and falls
    env.reset(seed=0)
    while True:
        _, _, term, trunc, info = env.step(env.ready_action)
        if term or trunc:
            break
    assert term and info["fell_at"] is not None and not info["is_success"]
    assert info["height"] < FALL_HEIGHT or info["tilt"] > math.radians(45)
    assert "fell at" in info["reason"]
