"""RoboPlus Motion (``.mtn``) pages: the format, the CM-5/CM-510 board's playback, a player.

* :mod:`bioloid.motions.mtn`: parse, validate and write ``.mtn`` files (:class:`MotionFile`,
  :class:`Page`, :class:`Step`).
* :mod:`bioloid.motions.playback`: the board's interpolation, tick by tick (:class:`Board`,
  :func:`board_ticks`) and :class:`MotionPlayer`, a controller that gives goal angles.
* :mod:`bioloid.motions.busplay`: a page through the bus, one SYNC WRITE a tick.
* :mod:`bioloid.motions.record`: a trajectory written as pages.
* :mod:`bioloid.motions.stock`: our pages (ready, bow, sit down, stand up), packaged data.

docs/motions.md gives the readings of the format and of the board, with their evidence.
"""

from __future__ import annotations

from bioloid.motions.mtn import (
    MotionFile,
    Page,
    Step,
    format_mtn,
    parse_mtn,
    read_mtn,
    write_mtn,
)
from bioloid.motions.playback import (
    BOARD_TICK,
    Board,
    BoardTick,
    MotionPlayer,
    board_ticks,
    chain,
    page_duration,
)

__all__ = [
    "BOARD_TICK",
    "Board",
    "BoardTick",
    "MotionFile",
    "MotionPlayer",
    "Page",
    "Step",
    "board_ticks",
    "chain",
    "format_mtn",
    "page_duration",
    "parse_mtn",
    "read_mtn",
    "write_mtn",
]
