"""The humanoid standing 10 s with its 18 AX-12 servo models on MuJoCo, as real-time factor.

Real-time factor = simulated seconds per wall second. Baseline in the same process: a bare
``mj_step`` loop of the same MuJoCo model for the same 10 s at the same step, from the same
standing start, with no servo model (the motors' controls held at zero, so the robot
collapses: the contacts it meets cost more than standing). ``ratio_servo_overhead`` = the
plant's wall time / the bare loop's: what the 18 servo models cost each step.
"""

from __future__ import annotations

import math

import mujoco

from benchmarks.conftest import best_time
from bioloid.simulation.humanoid import HumanoidPlant

DURATION = 10.0


def test_humanoid_real_time_factor(benchmark) -> None:  # type: ignore[no-untyped-def]
    plant = HumanoidPlant()
    model, data = plant.model, plant.data
    key = model.key("stand").id
    n = round(DURATION / plant.h)

    def bare() -> None:
        mujoco.mj_resetDataKeyframe(model, data, key)
        for _ in range(n):
            mujoco.mj_step(model, data)

    def standing() -> None:
        plant.reset("standing")
        plant.step(DURATION)

    base = best_time(bare, repeat=2)
    benchmark.pedantic(standing, rounds=3, iterations=1)
    assert math.degrees(plant.torso_tilt()) < 15.0  # it stood
    wall = benchmark.stats.stats.min
    benchmark.extra_info["real_time_factor"] = DURATION / wall
    benchmark.extra_info["bare_mj_step_real_time_factor"] = DURATION / base
    benchmark.extra_info["ratio_servo_overhead"] = wall / base
