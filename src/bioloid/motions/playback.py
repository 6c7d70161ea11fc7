"""How the CM-5/CM-510 board plays a page, one interpolation tick at a time.

The board's motion engine (our reading, docs/motions.md gives the evidence):

* It runs every :data:`BOARD_TICK` = 8 ms: the unit of the page's times (the tool shows a
  step's time as a multiple of 0.008 s), so a step written as 0.496 s at speed 1.0x takes
  62 ticks, 0.496 s. The CM-5's 7.8125 ms (1/128 s) timer would make every page 2.4 %
  shorter; we keep the file's seconds.
* A step moves every enabled servo from the pose the previous step reached (the present
  pose for the first step) to the step's goals in ``n = round(units * 32 / speed)`` ticks
  (at least 1), then holds them for ``round(pause_units * 32 / speed)`` ticks.
* The move's velocity profile is a trapezoid whose ramps last the page's inertial force in
  ticks (at most half the move): 0 gives a straight line, a large value a triangle. Each
  step starts and ends at rest, and the goal is reached exactly on its last tick.
* At each page's start, the page's compliance is written to every enabled servo (CW and CCW
  compliance slope ``2**level``).
* A page plays ``repeat`` times, then its ``next`` page (0: playback ends). A stop request
  takes effect at the end of the page's current play: the board goes to its ``exit`` page
  (0: playback ends), which plays and links on as any page.

:func:`board_ticks` is the pure form (an iterator of :class:`BoardTick`);
:class:`MotionPlayer` wraps it as a controller giving the servos' goal angles (rad).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from bioloid.errors import InputError, MotionFileError
from bioloid.motions.mtn import SLOTS, SPEED_ONE, MotionFile, Page
from bioloid.units import POSITION_CENTER_TICK, RAD_PER_TICK, FloatArray

if TYPE_CHECKING:
    from bioloid.robots.humanoid import HumanoidRobot


BOARD_TICK = 0.008
"""The board's interpolation period (s)."""


def scaled_ticks(units: int, speed: int) -> int:
    """Board ticks of ``units`` 8 ms units at speed rate ``speed`` (32 = 1.0x), rounded half up."""
    return (2 * units * SPEED_ONE + speed) // (2 * speed)


def move_ticks(units: int, speed: int) -> int:
    """Board ticks of a step's move (at least one)."""
    return max(1, scaled_ticks(units, speed))


def ramp_ticks(inertial_force: int, n: int) -> int:
    """The ramp of an ``n``-tick move under ``inertial_force``: at most half the move."""
    return min(inertial_force, n // 2)


def profile(k: int, n: int, ramp: int) -> float:
    """The fraction of a move done after tick ``k`` of ``n`` with ``ramp``-tick ramps.

    The trapezoidal velocity profile's closed form: 0 at ``k = 0``, exactly 1 at ``k = n``,
    a straight line when ``ramp = 0``.
    """
    if k >= n:
        return 1.0
    u = k / n
    r = ramp / n
    if r <= 0.0:
        return u
    v = 1.0 / (1.0 - r)
    if u < r:
        return v * u * u / (2.0 * r)
    if u <= 1.0 - r:
        return v * (u - r / 2.0)
    return 1.0 - v * (1.0 - u) ** 2 / (2.0 * r)


def page_ticks(page: Page) -> int:
    """Board ticks of one play of ``page`` (moves and pauses; not its repeats)."""
    return sum(
        move_ticks(s.time_units, page.speed)
        + (scaled_ticks(s.pause_units, page.speed) if s.pause_units else 0)
        for s in page.steps
    )


def page_duration(page: Page) -> float:
    """Seconds the page plays, its repeats included."""
    return page.repeat * page_ticks(page) * BOARD_TICK


@dataclass(frozen=True)
class Chain:
    """The pages a page plays through its ``next`` links.

    Attributes
    ----------
    pages
        The page numbers in order, each once (repeats are the pages' own).
    loops_to
        The page the last one links back to (playback never ends), or ``None``.
    duration
        Seconds until playback ends, or ``None`` when it loops.
    """

    pages: tuple[int, ...]
    loops_to: int | None
    duration: float | None


def chain(motion: MotionFile, first: int) -> Chain:
    """Follow ``next`` links from page ``first`` until one is 0 or a page comes back."""
    seen: list[int] = []
    number = first
    while number and number not in seen:
        seen.append(number)
        number = motion.page(number).next
    if number:
        return Chain(tuple(seen), number, None)
    total = sum(page_duration(motion.page(p)) for p in seen)
    return Chain(tuple(seen), None, total)


@dataclass(frozen=True)
class BoardTick:
    """What the board commands at one interpolation tick.

    Attributes
    ----------
    index
        The tick (1, 2, ...): it is sent at ``index * BOARD_TICK`` s after playback starts.
    page
        The page playing.
    step
        The step being moved to or held (0-based).
    goals
        The 26 goal positions (ticks); the disabled slots keep the start pose's values.
    compliance
        The page's 26 compliance slopes (``2**level``) on a page's first tick, else ``None``.
    """

    index: int
    page: int
    step: int
    goals: tuple[int, ...]
    compliance: tuple[int, ...] | None


def _check_pose(start: Sequence[int]) -> tuple[int, ...]:
    pose = tuple(int(v) for v in start)
    if len(pose) != SLOTS or not all(0 <= v <= 1023 for v in pose):
        raise InputError(
            f"the start pose must be {SLOTS} positions in ticks 0..1023, got {start!r}"
        )
    return pose


class Board:
    """The board's motion engine: play page ``first`` of ``motion`` from the pose ``start``.

    Iterate it for one :class:`BoardTick` a tick; :meth:`stop` asks for the exit page.

    Parameters
    ----------
    motion
        The motion file.
    first
        The page to play (its number).
    start
        The 26 present positions (ticks) the first move starts from.
    """

    def __init__(self, motion: MotionFile, first: int, start: Sequence[int]) -> None:
        if motion.page(first).empty:
            raise MotionFileError(f"page {first} has no steps: it plays nothing")
        self.motion = motion
        self.first = first
        self.start = _check_pose(start)
        self._stop = False
        self._ticks = self._run()

    def stop(self) -> None:
        """Go to the exit page at the end of the current page's play."""
        self._stop = True

    def __iter__(self) -> Iterator[BoardTick]:
        return self

    def __next__(self) -> BoardTick:
        return next(self._ticks)

    def _run(self) -> Iterator[BoardTick]:
        enabled = np.array(self.motion.enable, dtype=bool)
        pose = np.array(self.start, dtype=float)
        index = 0
        number = self.first
        while number:
            page = self.motion.page(number)
            slopes: tuple[int, ...] | None = tuple(2**c for c in page.compliance)
            after = page.next
            for _ in range(page.repeat):
                for i, step in enumerate(page.steps):
                    target = np.where(enabled, np.array(step.positions, dtype=float), pose)
                    n = move_ticks(step.time_units, page.speed)
                    ramp = ramp_ticks(page.inertial_force, n)
                    for k in range(1, n + 1):
                        index += 1
                        goals = target if k == n else pose + (target - pose) * profile(k, n, ramp)
                        yield BoardTick(index, number, i, _ticks(goals), slopes)
                        slopes = None
                    pose = target
                    held = _ticks(pose)
                    for _ in range(
                        scaled_ticks(step.pause_units, page.speed) if step.pause_units else 0
                    ):
                        index += 1
                        yield BoardTick(index, number, i, held, None)
                if self._stop:
                    self._stop = False
                    after = page.exit
                    break
            number = after


def _ticks(goals: FloatArray) -> tuple[int, ...]:
    return tuple(int(v) for v in np.floor(goals + 0.5))


def board_ticks(motion: MotionFile, first: int, start: Sequence[int]) -> Iterator[BoardTick]:
    """The goal positions the board sends at each tick when it plays page ``first``.

    The pure form of :class:`Board` (no stop): it ends when the page chain does, and never
    for a chain that loops.
    """
    return iter(Board(motion, first, start))


def servo_angles(ticks: Sequence[int]) -> FloatArray:
    """Servo-frame angles (rad, 512 ticks = 0, counter-clockwise positive) of goal ticks."""
    return (np.asarray(ticks, dtype=float) - POSITION_CENTER_TICK) * RAD_PER_TICK


class MotionPlayer:
    """A controller that plays a page: every :attr:`ts` it gives the servos' goal angles.

    It does what the board does (:class:`Board`), in SI: ``compute`` returns the goal
    angles (rad) of :attr:`ids`, converted by ``to_angles`` from the board's goal ticks
    (by default the servos' own frame, 512 ticks = 0; the humanoid's joint zeros and
    directions come from its robot data). :attr:`compliance` holds the slopes the runner
    must write before the tick's goals, on the tick a page starts.

    Parameters
    ----------
    motion
        The motion file.
    page
        The page to play: its number or its name.
    ids
        The servo ids driven (slot ``id - 1`` of a page), in the order of the output.
    to_angles
        Goal ticks of ``ids`` → goal angles (rad), same order.
    """

    ts: float = BOARD_TICK

    def __init__(
        self,
        motion: MotionFile,
        page: int | str,
        *,
        ids: Sequence[int] = tuple(range(1, 19)),
        to_angles: Callable[[Sequence[int]], FloatArray] = servo_angles,
    ) -> None:
        self.motion = motion
        self.page = motion.find(page)
        self.ids = tuple(ids)
        if not all(1 <= i <= SLOTS for i in self.ids):
            raise InputError(f"servo ids must be in 1..{SLOTS}, got {self.ids!r}")
        self.to_angles = to_angles
        self._start: tuple[int, ...] = tuple(motion.page(self.page).steps[0].positions)
        self.reset()

    @classmethod
    def for_humanoid(
        cls, motion: MotionFile, page: int | str, robot: HumanoidRobot | None = None
    ) -> MotionPlayer:
        """A player whose goals are the humanoid's joint angles ``q`` (rad, ids 1-18), through
        the robot data's zeros and directions (default: the built-in humanoid)."""
        from bioloid.robots import load_humanoid

        body = load_humanoid() if robot is None else robot
        return cls(motion, page, ids=tuple(body.servo_ids), to_angles=body.ticks_to_q)

    def start_from(self, present: Sequence[int]) -> None:
        """Play from the present pose: ``present`` ticks of :attr:`ids` (others stay at the
        first step's goals, which the board would not move)."""
        pose = list(self.motion.page(self.page).steps[0].positions)
        if len(present) != len(self.ids):
            raise InputError(f"expected {len(self.ids)} present positions, got {len(present)}")
        for i, v in zip(self.ids, present, strict=True):
            pose[i - 1] = int(v)
        self._start = _check_pose(pose)
        self.reset()

    def reset(self) -> None:
        """Start the page again from the start pose."""
        self._board = Board(self.motion, self.page, self._start)
        self._tick = BoardTick(0, self.page, 0, self._start, None)
        self.compliance: dict[int, int] | None = None
        self.finished = False
        self.pages_played: list[int] = []

    def stop(self) -> None:
        """Ask the board for the exit page at the end of the current page."""
        self._board.stop()

    @property
    def goal_ticks(self) -> tuple[int, ...]:
        """The goal positions (ticks) of :attr:`ids` now: the protocol edge."""
        return tuple(self._tick.goals[i - 1] for i in self.ids)

    def advance(self, t: float) -> BoardTick:
        """Run the board up to the tick due at ``t`` (s after the start); the last tick."""
        due = math.floor(t / self.ts + 1e-9)
        self.compliance = None
        while self._tick.index < due and not self.finished:
            try:
                tick = next(self._board)
            except StopIteration:
                self.finished = True
                break
            self._tick = tick
            if tick.compliance is not None:
                self.compliance = {i: tick.compliance[i - 1] for i in self.ids}
                self.pages_played.append(tick.page)
        return self._tick

    def compute(self, t: float, meas: object = None) -> FloatArray:
        """The goal angles (rad) of :attr:`ids` at ``t``; the board holds the last goals
        once playback ends."""
        self.advance(t)
        return np.asarray(self.to_angles(self.goal_ticks), dtype=float)
