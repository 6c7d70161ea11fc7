"""A page played through the bus, as the CM-5/CM-510 board plays it to its servos.

One SYNC WRITE a board tick (8 ms): the goal positions of the 18 servos. On a page's first
tick the same packet starts two registers lower and carries the page's compliance first:
CW and CCW Compliance Slope (addresses 28, 29, both ``2**level``) then Goal Position (30-31),
four bytes a servo, so the compliance is written before the goals and the bus still carries
one SYNC WRITE a tick (a lockstep server, which advances its clock on each SYNC WRITE, then
keeps the board's 8 ms). Before the first tick the board turns the servos' torque on (one
broadcast WRITE of Torque Enable: an AX-12 powers up limp) and reads their Present Position,
once, as the start pose.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from bioloid.bus.client import Bus
from bioloid.errors import InputError
from bioloid.motions.mtn import SLOTS, MotionFile
from bioloid.motions.playback import BOARD_TICK, Board, chain
from bioloid.protocol.table import register

SLOPE = register("cw_compliance_slope")
GOAL = register("goal_position")
if GOAL.address != SLOPE.address + 2:  # pragma: no cover - the control table is data
    raise AssertionError("the compliance slopes must sit just below Goal Position")


@dataclass(frozen=True)
class BusPlay:
    """What :func:`play_on_bus` sent.

    Attributes
    ----------
    page, pages_played
        The page asked for and the pages the board entered.
    sync_writes
        SYNC WRITE packets sent (one a tick).
    compliance_writes
        Of which carried the compliance (one a page entered).
    ticks
        Board ticks played.
    duration
        Seconds of board time (``ticks`` × 8 ms).
    late_ticks, max_late
        With a wall clock: ticks sent more than one tick late, and the largest delay (s).
    final_goals
        The last goal positions (ticks) by id.
    """

    page: int
    pages_played: list[int]
    sync_writes: int
    compliance_writes: int
    ticks: int
    duration: float
    late_ticks: int
    max_late: float
    final_goals: dict[int, int]


def play_on_bus(
    bus: Bus,
    motion: MotionFile,
    page: int | str,
    *,
    ids: Sequence[int] = tuple(range(1, 19)),
    duration: float | None = None,
    realtime: bool = True,
    clock: Callable[[], float] = time.monotonic,
    sleep: Callable[[float], None] = time.sleep,
) -> BusPlay:
    """Play ``page`` (and its links) on the servos of ``bus``.

    Parameters
    ----------
    bus
        An open bus.
    motion, page
        The file and the page (number or name).
    ids
        The servos driven (their slots of the page).
    duration
        Stop after this many seconds (default: when the chain ends; required for a loop).
    realtime
        Pace the ticks on ``clock`` (False: send them back to back, for a lockstep server).
    clock, sleep
        The time source and the wait (for tests).
    """
    number = motion.find(page)
    if duration is None:
        links = chain(motion, number)
        if links.duration is None:
            raise InputError(
                f"page {number} links back to page {links.loops_to} and plays forever; "
                "give --duration"
            )
    elif not (isinstance(duration, (int, float)) and duration > 0):
        raise InputError(f"--duration must be a positive number of seconds, got {duration!r}")
    ids = tuple(ids)
    if not all(isinstance(i, int) and 1 <= i <= SLOTS for i in ids):
        raise InputError(f"servo ids must be in 1..{SLOTS}, got {list(ids)}")
    bus.broadcast_write("torque_enable", 1, raw=True)
    start = list(motion.page(number).steps[0].positions)
    for i in ids:
        start[i - 1] = bus.read_raw(i, "present_position")
    board = Board(motion, number, start)
    limit = None if duration is None else round(duration / BOARD_TICK)
    pages: list[int] = []
    writes = comp = late = 0
    max_late = 0.0
    goals: dict[int, int] = {i: start[i - 1] for i in ids}
    t0 = clock()
    for tick in board:
        if limit is not None and tick.index > limit:
            break
        if realtime:
            due = t0 + tick.index * BOARD_TICK
            wait = due - clock()
            if wait > 0:
                sleep(wait)
            else:
                max_late = max(max_late, -wait)
                late += int(-wait > BOARD_TICK)
        goals = {i: tick.goals[i - 1] for i in ids}
        if tick.compliance is not None:
            pages.append(tick.page)
            data = {
                i: bytes([tick.compliance[i - 1], tick.compliance[i - 1]])
                + goals[i].to_bytes(2, "little")
                for i in ids
            }
            bus.sync_write_bytes(SLOPE.address, 4, data)
            comp += 1
        else:
            bus.sync_write(GOAL, goals, raw=True)
        writes += 1
    ticks = writes
    return BusPlay(
        page=number,
        pages_played=pages,
        sync_writes=writes,
        compliance_writes=comp,
        ticks=ticks,
        duration=ticks * BOARD_TICK,
        late_ticks=late,
        max_late=max_late,
        final_goals=goals,
    )
