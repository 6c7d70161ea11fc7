"""The board's playback against closed forms: endpoints exact, durations = times / speed rate,
the trapezoid's shape, repeats, links, the exit page and the compliance at a page's start."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bioloid.motions.mtn import SLOTS, MotionFile, Page, Step
from bioloid.motions.playback import (
    BOARD_TICK,
    Board,
    MotionPlayer,
    board_ticks,
    chain,
    page_duration,
    profile,
    servo_angles,
)
from bioloid.units import RAD_PER_TICK

START = tuple([512] * SLOTS)


def _pose(delta: int) -> tuple[int, ...]:
    return tuple(512 + delta * (1 if i % 2 else -1) + i for i in range(SLOTS))


STEPS = (Step(_pose(100), 0.0, 0.496), Step(_pose(-60), 0.104, 0.2), Step(_pose(20), 0.0, 1.0))


def _file(speed: int = 32, inertial: int = 32, repeat: int = 1) -> MotionFile:
    return MotionFile.from_pages(
        {
            1: Page(
                "A",
                (4,) * SLOTS,
                next=2,
                exit=3,
                repeat=repeat,
                speed=speed,
                inertial_force=inertial,
                steps=STEPS,
            ),
            2: Page("B", (6,) * SLOTS, steps=STEPS[:1]),
            3: Page("Exit", steps=STEPS[2:]),
            4: Page("Loop", next=5, steps=STEPS[:1]),
            5: Page("Loop2", next=4, steps=STEPS[1:2]),
        }
    )


@pytest.mark.parametrize(("speed", "repeat"), [(32, 1), (16, 2), (64, 3), (48, 1)])
def test_the_duration_is_the_sum_of_times_and_pauses_over_the_speed_rate(
    speed: int, repeat: int
) -> None:
    motion = _file(speed=speed, repeat=repeat)
    ticks = list(board_ticks(motion, 1, START))
    page_b = STEPS[0].time
    exact = repeat * sum(s.time + s.pause for s in STEPS) / (speed / 32) + page_b
    # each move and pause is a whole number of ticks: the nearest one (halves up)
    items = [s.time_units for s in STEPS] + [s.pause_units for s in STEPS if s.pause_units]
    rounded = repeat * sum(math.floor(u * 32 / speed + 0.5) for u in items)
    assert len(ticks) == rounded + STEPS[0].time_units
    assert abs(len(ticks) * BOARD_TICK - exact) <= repeat * len(items) * BOARD_TICK / 2 + 1e-12
    if speed in (16, 32):  # every item a whole number of ticks: exact
        assert len(ticks) * BOARD_TICK == pytest.approx(exact, abs=1e-9)
    assert page_duration(motion.page(1)) + page_b == pytest.approx(len(ticks) * BOARD_TICK)
    assert chain(motion, 1).duration == pytest.approx(len(ticks) * BOARD_TICK, abs=1e-9)
    assert chain(motion, 1).pages == (1, 2) and chain(motion, 1).loops_to is None
    assert [t.index for t in ticks] == list(range(1, len(ticks) + 1))


@pytest.mark.parametrize("inertial", [0, 5, 32, 255])
def test_every_step_ends_exactly_on_its_goals(inertial: int) -> None:
    ticks = list(board_ticks(_file(inertial=inertial), 1, START))
    enabled = np.array(_file().enable, dtype=bool)
    ends = {}
    for prev, tick in zip(ticks, [*ticks[1:], None], strict=True):
        if tick is None or (tick.page, tick.step) != (prev.page, prev.step):
            ends[(prev.page, prev.step)] = prev.goals
    for (page, step), goals in ends.items():
        want = np.array(_file().page(page).steps[step].positions)
        assert np.array_equal(np.array(goals)[enabled], want[enabled])
        assert np.array_equal(np.array(goals)[~enabled], np.array(START)[~enabled])


def test_no_inertial_force_is_a_straight_line_from_the_present_pose() -> None:
    start = _pose(-200)
    ticks = list(board_ticks(_file(inertial=0), 1, start))[:62]
    target = np.array(STEPS[0].positions, dtype=float)
    for tick in ticks:
        k = tick.index
        want = np.floor(np.array(start) + (target - np.array(start)) * k / 62 + 0.5)
        assert np.array_equal(np.array(tick.goals)[:18], want[:18])


def test_the_trapezoid_closed_form() -> None:
    n, ramp = 62, 20
    s = np.array([profile(k, n, ramp) for k in range(n + 1)])
    assert s[0] == 0.0 and s[n] == 1.0
    assert np.all(np.diff(s) > 0)
    np.testing.assert_allclose(s + s[::-1], 1.0, atol=1e-12)  # symmetric move
    # constant speed 1 / (n - ramp) ticks^-1 between the ramps, zero speed at both ends
    np.testing.assert_allclose(np.diff(s)[ramp + 1 : n - ramp - 1], 1.0 / (n - ramp), rtol=1e-12)
    assert np.diff(s)[0] == pytest.approx(0.5 / (ramp * (n - ramp)), rel=1e-12)
    # the ramp is clipped at half the move: a triangle reaching half way at mid-move
    assert profile(31, 62, 31) == pytest.approx(0.5, abs=1e-12)


def test_compliance_is_written_at_each_page_start_and_links_are_followed() -> None:
    ticks = list(board_ticks(_file(repeat=2), 1, START))
    starts = [(t.index, t.page, t.compliance) for t in ticks if t.compliance is not None]
    assert [(i, p) for i, p, _ in starts] == [(1, 1), (len(ticks) - 61, 2)]
    assert starts[0][2] == (16,) * SLOTS and starts[1][2] == (64,) * SLOTS
    pages = [t.page for t in ticks]
    assert pages.count(1) == 2 * (62 + 25 + 13 + 125) and pages.count(2) == 62


def test_stop_goes_to_the_exit_page_after_the_current_play() -> None:
    board = Board(_file(repeat=3), 1, START)
    first = [next(board) for _ in range(10)]
    board.stop()
    rest = list(board)
    assert {t.page for t in first} == {1}
    assert [p for p in dict.fromkeys(t.page for t in rest)] == [1, 3]
    assert sum(t.page == 1 for t in first + rest) == 62 + 25 + 13 + 125  # one play, not three
    assert rest[-1].goals[:18] == STEPS[2].positions[:18]


def test_a_loop_never_ends_and_chain_says_so() -> None:
    motion = _file()
    assert chain(motion, 4).loops_to == 4 and chain(motion, 4).duration is None
    it = board_ticks(motion, 4, START)
    assert len([next(it) for _ in range(1000)]) == 1000


def test_the_player_gives_goal_angles_every_board_tick() -> None:
    player = MotionPlayer(_file(), "A", ids=range(1, 19))
    player.start_from([512] * 18)
    assert player.ts == BOARD_TICK
    np.testing.assert_allclose(player.compute(0.0), 0.0)
    assert player.compute(BOARD_TICK).shape == (18,)
    assert player.compliance == {i: 16 for i in range(1, 19)}
    q = player.compute(62 * BOARD_TICK)
    assert player.compliance is None
    np.testing.assert_allclose(q, (np.array(STEPS[0].positions[:18]) - 512) * RAD_PER_TICK)
    np.testing.assert_allclose(servo_angles(player.goal_ticks), q)
    player.compute(100.0)
    assert player.finished and player.pages_played == [1, 2]
    np.testing.assert_allclose(
        player.compute(200.0), (np.array(STEPS[0].positions[:18]) - 512) * RAD_PER_TICK
    )


def test_the_humanoid_player_gives_joint_angles_through_the_robot_data() -> None:
    from bioloid.motions.stock import READY, load_stock
    from bioloid.robots import load_humanoid

    robot = load_humanoid()
    player = MotionPlayer.for_humanoid(load_stock(), "Bow")
    player.start_from(list(READY))
    np.testing.assert_allclose(player.compute(0.0), robot.ready_q, atol=1e-12)
    bowed = player.compute(125 * BOARD_TICK)  # the bow's first step: 1.0 s
    hips = np.degrees(bowed - robot.ready_q)[10:12]
    np.testing.assert_allclose(hips, 45.0, atol=0.2)  # both hips flex 45°, q the same way
    player.compute(100.0)
    np.testing.assert_allclose(player.compute(100.0), robot.ready_q, atol=1e-12)
