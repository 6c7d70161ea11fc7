"""The humanoid's direct loop: what the controller is shown, and what the servos are given."""

from __future__ import annotations

import numpy as np
import pytest

from bioloid.control.body import BodyMeasurement, PoseCommand
from bioloid.errors import InputError
from bioloid.simulation.bodyloop import goal_ticks, run_pose_loop, slope_ticks
from bioloid.simulation.humanoid import HumanoidPlant
from bioloid.units import RAD_PER_TICK


class Hold:
    """Hold the ready pose, bend the left elbow (id 5) from 0.1 s, record what is seen."""

    def __init__(self, plant: HumanoidPlant) -> None:
        self.ts = 0.01
        self.plant = plant
        self.ready = plant.robot.ready_q
        self.seen: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []

    def reset(self) -> None:
        self.seen.clear()

    def compute(self, t: float, meas: BodyMeasurement) -> PoseCommand:
        p = self.plant
        self.seen.append((meas.q, p.q.copy(), meas.gyro, p.gyro()))
        goal = self.ready.copy()
        if t >= 0.1:
            goal[4] += 0.5
        return PoseCommand(goal=goal, slope=np.full(18, 0.1))


def test_the_measurement_is_the_encoders_and_the_imu_and_the_goals_reach_the_servos() -> None:
    plant = HumanoidPlant(seed=0)
    ctrl = Hold(plant)
    res = run_pose_loop(plant, ctrl, 0.5)
    assert res.t.shape == (50,) and res.state.shape == (50, 1 + plant.model.nq + plant.model.nv)
    for q_meas, q_true, g_meas, g_true in ctrl.seen:
        # a shaft angle read to the nearest tick: within half a tick of the joint angle
        assert np.max(np.abs(q_meas - q_true)) <= RAD_PER_TICK / 2 + 1e-12
        # the gyros' axes only (x roll, z pitch), 10 °/s counts with 2 °/s noise
        assert g_meas[1] == 0.0
        assert np.max(np.abs(g_meas - g_true * [1, 0, 1])) < np.radians(10 / 2 + 4 * 2)
    # the elbow went to its goal (within the compliance slope) and the slopes were written
    k = plant.ids.index(5)
    assert abs(plant.q[k] - (plant.robot.ready_q[k] + 0.5)) < 0.1
    assert plant.servos.cw_slope[k] == slope_ticks(0.1) * RAD_PER_TICK == 20 * RAD_PER_TICK
    assert res.goal[-1, k] == goal_ticks(plant.robot, ctrl.ready + 0.5 * (np.arange(18) == k))[k]
    assert res.final_state[0] == pytest.approx(0.5)


def test_goal_ticks_round_to_the_nearest_tick_within_the_range() -> None:
    robot = HumanoidPlant().robot
    q = robot.ready_q + np.linspace(-0.3, 0.3, 18)
    back = robot.ticks_to_q(goal_ticks(robot, q).astype(float))
    assert np.max(np.abs(back - q)) <= RAD_PER_TICK / 2 + 1e-12
    assert set(goal_ticks(robot, np.full(18, 50.0)).tolist()) <= {0, 1023}
    assert slope_ticks([0.0, 10.0]).tolist() == [1, 254]


def test_a_bad_duration_or_command_is_refused() -> None:
    plant = HumanoidPlant()
    ctrl = Hold(plant)
    with pytest.raises(InputError, match="duration must be a positive number of seconds"):
        run_pose_loop(plant, ctrl, 0.0)

    class Torques(Hold):
        def compute(self, t: float, meas: BodyMeasurement) -> PoseCommand:
            return np.zeros(18)  # type: ignore[return-value]

    with pytest.raises(InputError, match="must return a PoseCommand"):
        run_pose_loop(plant, Torques(plant), 0.1)
