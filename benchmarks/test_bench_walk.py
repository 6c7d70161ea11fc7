"""The closed-loop walk (issue 28): the controller's cost per cycle, the walk's real-time factor.

Baseline in the same process: a bare ``mj_step`` loop of the same MuJoCo model (the humanoid
on its floor, 1 ms steps) for the same simulated time, from the standing keyframe, with no
servo model and no controller. ``ratio_walk_vs_bare`` = the walk's wall time / the bare
loop's: what the 18 servo models, the sensors, the measures and the controller cost.
``controller_us_per_cycle`` = the wall time of ``WalkController.compute`` per call (µs).
"""

from __future__ import annotations

import time

import mujoco

from benchmarks.conftest import best_time
from bioloid.locomotion.footsteps import VelocityCommand
from bioloid.locomotion.walker import WalkController
from bioloid.simulation.bodyloop import run_pose_loop
from bioloid.simulation.humanoid import HumanoidPlant

STEPS = 8


def test_walk_real_time_factor_and_controller_cost(benchmark) -> None:  # type: ignore[no-untyped-def]
    ctrl = WalkController(VelocityCommand(vx=0.2), STEPS)
    plant = HumanoidPlant(seed=0)
    model, data = plant.model, plant.data
    key = model.key("stand").id
    duration = ctrl.duration
    n = round(duration / plant.h)
    spent = [0.0, 0]
    compute = ctrl.compute

    def timed(t, meas):  # type: ignore[no-untyped-def]
        t0 = time.perf_counter()
        out = compute(t, meas)
        spent[0] += time.perf_counter() - t0
        spent[1] += 1
        return out

    ctrl.compute = timed  # type: ignore[method-assign]

    def bare() -> None:
        mujoco.mj_resetDataKeyframe(model, data, key)
        for _ in range(n):
            mujoco.mj_step(model, data)

    def walk() -> None:
        plant.reset("standing")
        ctrl.reset()
        spent[0], spent[1] = 0.0, 0
        run_pose_loop(plant, ctrl, duration)

    base = best_time(bare, repeat=2)
    benchmark.pedantic(walk, rounds=2, iterations=1)
    assert plant.torso_height() > 0.2  # it walked and stood
    wall = benchmark.stats.stats.min
    benchmark.extra_info["real_time_factor"] = duration / wall
    benchmark.extra_info["bare_mj_step_real_time_factor"] = duration / base
    benchmark.extra_info["ratio_walk_vs_bare"] = wall / base
    benchmark.extra_info["controller_us_per_cycle"] = 1e6 * spent[0] / max(spent[1], 1)
