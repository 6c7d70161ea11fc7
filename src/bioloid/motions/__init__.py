"""RoboPlus Motion (``.mtn``) pages: the format, the CM-5/CM-510 board's playback, a player.

* :mod:`bioloid.motions.mtn`: parse, validate and write ``.mtn`` files (:class:`MotionFile`,
  :class:`Page`, :class:`Step`).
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

__all__ = [
    "MotionFile",
    "Page",
    "Step",
    "format_mtn",
    "parse_mtn",
    "read_mtn",
    "write_mtn",
]
