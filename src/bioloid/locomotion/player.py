"""The open-loop baseline: a :class:`~bioloid.locomotion.pattern.WalkPattern` played as goals.

:class:`PatternPlayer` is a :class:`~bioloid.control.body.PoseController` that ignores its
measurement and sends ``pattern.at(t).q`` as the 18 goals (holding the last pose after the
pattern's end): stock Bioloid walking, pose playback, with the ZMP-planned pattern. It is
the baseline the closed-loop walk is measured against, and what ``bioloid run walk`` plays
until that walk is in.
"""

from __future__ import annotations

import math

from bioloid.control.body import BodyMeasurement, PoseCommand
from bioloid.errors import InputError
from bioloid.locomotion.footsteps import VelocityCommand, plan_footsteps
from bioloid.locomotion.params import GaitParams
from bioloid.locomotion.pattern import WalkPattern
from bioloid.robots.humanoid import HumanoidRobot


class PatternPlayer:
    """Play a walk pattern open loop (see the module docstring).

    Parameters
    ----------
    pattern
        The pattern.
    ts
        Sample time (s).

    Attributes
    ----------
    name
        ``"open-loop pattern"``.
    """

    name = "open-loop pattern"

    def __init__(self, pattern: WalkPattern, ts: float = 0.01) -> None:
        if not (isinstance(ts, (int, float)) and math.isfinite(ts) and ts > 0):
            raise InputError(f"ts must be a positive number of seconds, got {ts!r}")
        self.pattern = pattern
        self.ts = float(ts)

    @classmethod
    def from_command(
        cls,
        command: VelocityCommand,
        duration: float,
        ts: float = 0.01,
        params: GaitParams | None = None,
        robot: HumanoidRobot | None = None,
    ) -> PatternPlayer:
        """The player of ``command`` for a run of ``duration`` seconds: as many steps as fit
        in it (at least one), then the pattern's closing step and its stand."""
        if not (isinstance(duration, (int, float)) and math.isfinite(duration) and duration > 0):
            raise InputError(f"duration must be a positive number of seconds, got {duration!r}")
        p = params or GaitParams()
        n = max(1, math.floor(duration / p.step_period))
        plan = plan_footsteps(p, command, n)
        while n > 1 and plan.duration > duration:
            n -= 1
            plan = plan_footsteps(p, command, n)
        return cls(WalkPattern(plan, robot), ts)

    def reset(self) -> None:
        """No state: the pattern is a function of time."""

    def compute(self, t: float, meas: BodyMeasurement) -> PoseCommand:
        """The pattern's joint angles at ``t`` (its last pose after its end)."""
        return PoseCommand(goal=self.pattern.at(min(max(t, 0.0), self.pattern.duration)).q)


__all__ = ["PatternPlayer"]
