"""The walk with a get-up: fall, go limp, get up with the stock page, walk on.

:class:`WalkWithGetUp` is a :class:`~bioloid.control.body.PoseController` made of three:

1. a :class:`~bioloid.locomotion.walker.WalkController` walking the command, until its fall
   detector fires (then it holds the safe pose: the servos limp where they are);
2. after :attr:`rest` seconds limp, if the accelerometer says the robot lies face down (its
   torso's forward axis within 45° of straight down), the stock "F getup" page
   (:mod:`bioloid.motions.stock`, played as the CM-5 plays it:
   :class:`~bioloid.motions.playback.MotionPlayer`, from the present pose, at its page's
   compliance slope of 32 ticks); lying face up or on its side it stays limp (the kit has no
   working "B getup" yet, docs/motions.md);
3. when the page has ended and :attr:`stand` seconds more have passed, a fresh
   ``WalkController`` of the same command and steps, starting from the pose it stands in.

It reads only the :class:`~bioloid.control.body.BodyMeasurement`. It lives in ``simulation``
because it joins ``locomotion`` and ``motions``, two packages of one layer.
"""

from __future__ import annotations

import math

import numpy as np

from bioloid.control.body import N_SERVOS, BodyMeasurement, PoseCommand
from bioloid.locomotion.stabilizer import body_vector
from bioloid.locomotion.walker import WalkController
from bioloid.motions.playback import MotionPlayer
from bioloid.motions.stock import stock_motion
from bioloid.units import RAD_PER_TICK, FloatArray

__all__ = ["GETUP_PAGE", "WalkWithGetUp"]

GETUP_PAGE = "F getup"
"""The stock page that stands the kit up from face down."""
_GETUP_SLOPE = 32 * RAD_PER_TICK
"""The page's compliance (level 5: slope 32 ticks)."""


class WalkWithGetUp:
    """Walk, fall, get up, walk again (see the module docstring).

    Parameters
    ----------
    walk
        The walk (:class:`~bioloid.locomotion.walker.WalkController`); each walk, the first
        and those after a get-up, is a fresh one of it (:meth:`WalkController.again`).
    rest
        Seconds limp after the fall detector fires, before getting up.
    stand
        Seconds standing after the page ends, before walking again.

    Attributes
    ----------
    phase
        ``"walk"``, ``"limp"``, ``"getup"`` or ``"walk again"``.
    events
        (time, phase entered) pairs, in order.
    """

    def __init__(self, walk: WalkController, *, rest: float = 1.0, stand: float = 0.5) -> None:
        self.walker = walk.again()
        self.ts = self.walker.ts
        self.robot = self.walker.robot
        self.rest = float(rest)
        self.stand = float(stand)
        self._motion = stock_motion()
        self.reset()

    def reset(self) -> None:
        """Start walking again from the beginning."""
        self.walker = self.walker.again() if self.walker.fell_at is not None else self.walker
        self.walker.reset()
        self.phase = "walk"
        self.events: list[tuple[float, str]] = [(0.0, "walk")]
        self._since = 0.0
        self._player: MotionPlayer | None = None
        self._ended: float | None = None

    def _enter(self, t: float, phase: str) -> None:
        self.phase = phase
        self._since = t
        self.events.append((t, phase))

    @staticmethod
    def face_down(accel: FloatArray) -> bool:
        """Lying face down: the torso's forward axis within 45° of straight down."""
        a = body_vector(accel)
        norm = float(np.linalg.norm(a))
        return norm > 0 and -a[0] / norm > math.cos(math.radians(45.0))

    def compute(self, t: float, meas: BodyMeasurement) -> PoseCommand:
        """The walk's command, the limp pose, the page's goals, or the new walk's."""
        if self.phase in ("walk", "walk again"):
            cmd = self.walker.compute(t - self._since, meas)
            if self.walker.fell_at is not None:
                self._enter(t, "limp")
            return cmd
        if self.phase == "limp":
            if t - self._since >= self.rest and self.face_down(meas.accel):
                ticks = np.rint(self.robot.q_to_ticks(meas.q)).astype(int)
                self._player = MotionPlayer.for_humanoid(self._motion, GETUP_PAGE, self.robot)
                self._player.start_from([int(v) for v in np.clip(ticks, 0, 1023)])
                self._enter(t, "getup")
            else:
                return self.walker.compute(t - self._since, meas)
        assert self._player is not None
        self._player.advance(t - self._since + self.ts)
        goal = self.robot.ticks_to_q(list(self._player.goal_ticks))
        if self._player.finished and self._ended is None:
            self._ended = t
        if self._ended is not None and t - self._ended >= self.stand:
            self.walker = self.walker.again()
            self._enter(t, "walk again")
            return self.walker.compute(0.0, meas)
        return PoseCommand(goal=goal, slope=np.full(N_SERVOS, _GETUP_SLOPE))
