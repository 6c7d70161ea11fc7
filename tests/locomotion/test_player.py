"""The open-loop baseline: the walk pattern played as goals."""

from __future__ import annotations

import numpy as np
import pytest

from bioloid.control.body import BodyMeasurement, PoseController
from bioloid.errors import InputError
from bioloid.locomotion import GaitParams, VelocityCommand, WalkPattern, plan_footsteps
from bioloid.locomotion.player import PatternPlayer

MEAS = BodyMeasurement(t=0.0, q=np.zeros(18), gyro=np.zeros(3), accel=np.zeros(3))


def test_the_player_sends_the_pattern_and_holds_its_last_pose() -> None:
    pattern = WalkPattern(plan_footsteps(GaitParams(), VelocityCommand(0.1), 2))
    player = PatternPlayer(pattern, ts=0.02)
    assert isinstance(player, PoseController)
    for t in (0.0, 0.37, pattern.duration):
        cmd = player.compute(t, MEAS)
        np.testing.assert_array_equal(cmd.goal, pattern.at(t).q)
        assert cmd.slope is None and cmd.torque
    np.testing.assert_array_equal(
        player.compute(pattern.duration + 5.0, MEAS).goal, pattern.at(pattern.duration).q
    )


def test_from_command_fits_the_walk_in_the_run() -> None:
    p = GaitParams()
    player = PatternPlayer.from_command(VelocityCommand(0.2), 4.0, ts=0.01)
    assert player.pattern.duration <= 4.0
    # the plan's steps are the commanded ones and the closing one: one more would not fit
    longer = plan_footsteps(p, VelocityCommand(0.2), len(player.pattern.plan.steps))
    assert longer.duration > 4.0
    # a run shorter than one step's plan gets that one step (cut short by the run)
    assert len(PatternPlayer.from_command(VelocityCommand(0.2), 1.0).pattern.plan.steps) == 2
    with pytest.raises(InputError, match="ts must be a positive number of seconds, got 0"):
        PatternPlayer.from_command(VelocityCommand(0.2), 2.0, ts=0)
