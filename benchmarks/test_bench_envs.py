"""Environment steps per second, single and vectorised, against the bare simulation loop.

All three run the same closed loop: scenario ``gyro-quantized`` (quantised encoders and
gyroscope, servos, planar plant at h = 1 ms, 10 ms control period), the DLQR of eq. 6.8
with Table 6.1's compensation, from the scenario's lean, 1 s (100 control periods), and it
balances. Baseline in the same process: :func:`~bioloid.simulation.loop.simulate` (the
loop behind ``bioloid simulate handstand``) on the same plant, servos, sensors and
controller, built once, as control periods per wall second.

* single: ``HandstandEnv`` stepped by the DLQR through ``ControllerPolicy``;
* vector: ``HandstandVectorEnv`` of ``N`` gymnasts on the compiled kernel (the batched RK4
  of :mod:`bioloid.dynamics.compiled`, the default), the DLQR applied to the whole batch in
  one matrix product (``a = −K(obs − x_ref)/2``), env-steps = N × steps;
* vector, NumPy kernel: the same on the ``"numpy"`` kernel.

``extra_info``: the four rates (steps/s) and ``ratio_single_vs_loop``,
``ratio_vector_vs_loop``, ``ratio_vector_numpy_vs_loop``, ``ratio_vector_vs_single``,
``ratio_compiled_vs_numpy_env``; and the two kernels alone (one control period of the N
plants, ``kernel_*_period_s``) with ``ratio_kernel_compiled_vs_numpy``.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from benchmarks.conftest import best_time
from bioloid.control.registry import make_controller
from bioloid.envs import ControllerPolicy, HandstandEnv, HandstandVectorEnv
from bioloid.envs.vector import compiled_rk4, numpy_rk4
from bioloid.robots import load_chain_robot
from bioloid.simulation.actuators import ServoActuator
from bioloid.simulation.loop import simulate
from bioloid.simulation.plants import PlanarPlant, make_plant
from bioloid.simulation.sensors import SensorConfig
from bioloid.studies.scenarios import get_scenario

DURATION = 1.0
STEPS = 100


@pytest.mark.parametrize("num_envs", [64])
def test_env_steps_per_second(benchmark, num_envs: int) -> None:  # type: ignore[no-untyped-def]
    sc = get_scenario("gyro-quantized").replace(duration=DURATION)
    ctrl = make_controller("dlqr", ts=0.01, compensation="table")

    robot = load_chain_robot("gymnast")
    plant = make_plant("planar", robot, com="real", friction=False)
    sensors = SensorConfig(encoder=True, gyro=True)
    servos = ServoActuator(robot)
    q0 = [math.pi / 2 + sc.x0[0], 0.0, 0.0]

    def loop() -> None:
        res = simulate(plant, ctrl, duration=DURATION, q0=q0, sensors=sensors, actuator=servos)
        assert res.outcome.balanced

    env = HandstandEnv(sc)
    policy = ControllerPolicy(ctrl)

    def single() -> None:
        obs, _ = env.reset(seed=0)
        policy.reset()
        for _ in range(STEPS):
            obs, _, term, trunc, _ = env.step(policy(obs))
        assert trunc and not term

    gain = ctrl.K / 2.0  # type: ignore[attr-defined]
    ref = np.r_[ctrl.x_ref, ctrl.x_ref[1]]  # type: ignore[attr-defined]  # obs: q, q̇, gyro

    def vector_on(kernel: str) -> Callable[[], None]:
        vec = HandstandVectorEnv(num_envs, scenario=sc, kernel=kernel)

        def run() -> None:
            obs, _ = vec.reset(seed=0)
            for _ in range(STEPS):
                obs, _, term, trunc, _ = vec.step(-(obs - ref)[:, :6] @ gain.T)
            assert trunc.all() and not term.any()

        return run

    vector, vector_numpy = vector_on("compiled"), vector_on("numpy")
    # the kernels alone: one control period of the N plants, from the same states
    plants = [PlanarPlant(robot) for _ in range(num_envs)]
    x0 = np.tile(np.r_[q0, 0.0, 0.0, 0.0], (num_envs, 1))
    u0 = np.full((num_envs, 2), 0.1)

    def kernel_on(kernel: Callable[..., object]) -> Callable[[], None]:
        def run() -> None:
            for _ in range(20):
                kernel(x0, u0, plants, 0.01)

        return run

    compiled_rk4(x0, u0, plants, 0.01)
    t_k_numpy = best_time(kernel_on(numpy_rk4), repeat=5) / 20
    t_k_compiled = best_time(kernel_on(compiled_rk4), repeat=5) / 20
    vector()  # the compiled kernel's first call loads (or compiles) it
    t_loop = best_time(loop, repeat=3)
    t_single = best_time(single, repeat=3)
    t_numpy = best_time(vector_numpy, repeat=2)
    benchmark.pedantic(vector, rounds=2, iterations=1)
    t_vec = benchmark.stats.stats.min
    loop_rate = (STEPS + 1) / t_loop
    single_rate = STEPS / t_single
    vec_rate = num_envs * STEPS / t_vec
    numpy_rate = num_envs * STEPS / t_numpy
    benchmark.extra_info.update(
        {
            "num_envs": num_envs,
            "loop_steps_per_s": loop_rate,
            "single_env_steps_per_s": single_rate,
            "vector_env_steps_per_s": vec_rate,
            "vector_env_numpy_steps_per_s": numpy_rate,
            "ratio_single_vs_loop": single_rate / loop_rate,
            "ratio_vector_vs_loop": vec_rate / loop_rate,
            "ratio_vector_numpy_vs_loop": numpy_rate / loop_rate,
            "ratio_vector_vs_single": vec_rate / single_rate,
            "ratio_compiled_vs_numpy_env": vec_rate / numpy_rate,
            "kernel_numpy_period_s": t_k_numpy,
            "kernel_compiled_period_s": t_k_compiled,
            "ratio_kernel_compiled_vs_numpy": t_k_numpy / t_k_compiled,
        }
    )


def test_humanoid_env_steps_per_second(benchmark) -> None:  # type: ignore[no-untyped-def]
    """``HumanoidStandEnv`` holding the ready pose for 1 s (100 steps of 10 ms) against the
    bare loop on the same plant: the 18 goals written and the servos and physics stepped
    10 ms, without the observation, reward and fall rule (the sensor reads and conversions).

    ``extra_info``: both rates (control periods per wall second) and
    ``ratio_env_vs_loop``."""
    from bioloid.envs import HumanoidStandEnv

    env = HumanoidStandEnv(duration=1.0)
    ready = env.ready_action
    n_steps = 100

    def episode() -> None:
        env.reset(seed=0)
        for _ in range(n_steps):
            _, _, term, trunc, _ = env.step(ready)
        assert trunc and not term

    env.reset(seed=0)
    plant = env.plant
    assert plant is not None
    ticks = env.nominal.ready_ticks

    def bare() -> None:
        plant.reset("standing")
        for _ in range(n_steps):
            plant.set_goal_ticks(ticks)
            plant.step(0.01)
        assert plant.torso_height() > 0.25

    t_bare = best_time(bare, repeat=3)
    benchmark.pedantic(episode, rounds=3, iterations=1)
    t_env = benchmark.stats.stats.min
    benchmark.extra_info.update(
        {
            "loop_steps_per_s": n_steps / t_bare,
            "env_steps_per_s": n_steps / t_env,
            "ratio_env_vs_loop": t_bare / t_env,
        }
    )
