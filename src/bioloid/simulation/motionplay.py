"""A RoboPlus page played on the simulated humanoid, as the CM-5/CM-510 plays it.

Every board tick (8 ms, :data:`bioloid.motions.playback.BOARD_TICK`) the
:class:`~bioloid.motions.playback.MotionPlayer` gives the 18 goal positions; on a page's first
tick it first writes the page's compliance slopes; the
:class:`~bioloid.simulation.humanoid.HumanoidPlant` then runs its servo models and physics
until the next tick. The outcome is what ``bioloid motion play --json`` prints.

Tick k's goals (and, on a page's first tick, its compliance) act over the k-th 8 ms, as on a
lockstep bus where the servos integrate one period after each SYNC WRITE: playing through
``bioloid bus serve --robot humanoid --physics mujoco --clock lockstep --period 0.008`` gives
the same motion (tests/motions/test_busplay.py).

A fall: the torso's tilt from upright goes over :data:`FALL_TILT` after the robot was upright
(tilt under :data:`UPRIGHT_TILT` with the torso over :data:`UPRIGHT_HEIGHT`: on its feet, not
sitting on the floor); a robot that starts lying has not fallen until it has stood.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from bioloid.errors import InputError
from bioloid.motions.mtn import MotionFile
from bioloid.motions.playback import BOARD_TICK, MotionPlayer, chain
from bioloid.units import RAD_PER_TICK, FloatArray

FALL_TILT = math.radians(60.0)
"""A torso tilt over this (from upright) after being upright is a fall."""
UPRIGHT_TILT = math.radians(30.0)
"""Under this tilt the robot counts as upright (standing or crouching)."""
UPRIGHT_HEIGHT = 0.18
"""...and the torso origin over this height (m): the kit stands at 0.28 m, squats (our Sit
down page) at 0.22 m and sits on the floor at about 0.15 m."""
SETTLE = 1.0
"""Seconds simulated after the page chain ends, by default."""
STARTS = ("standing", "prone", "supine")


@dataclass(frozen=True)
class PlayOutcome:
    """What playing a page did to the robot (the ``--json`` keys of ``motion play``).

    Attributes
    ----------
    page
        The page played (its number).
    pages_played
        The pages the board entered, in order (links followed).
    fell, fell_at
        Whether the robot fell, and when (s), see the module docstring.
    torso_tilt_max_deg, final_tilt_deg
        The torso's largest and final tilt from upright (deg).
    displacement
        The torso's horizontal move [x, y] (m) in the frame the robot faced at the start
        (+x forward, +y to its left).
    heading_change_deg
        The change of the torso's heading (deg, counter-clockwise seen from above).
    final_height
        The torso origin's final height over the floor (m).
    peak_torque
        The largest |torque| of each servo's motor (N·m), by servo id.
    duration
        Simulated seconds.
    """

    page: int
    pages_played: list[int]
    fell: bool
    fell_at: float | None
    torso_tilt_max_deg: float
    final_tilt_deg: float
    displacement: list[float]
    heading_change_deg: float
    final_height: float
    peak_torque: dict[int, float]
    duration: float
    stood_at: float | None = field(default=None, compare=False)

    def to_json(self) -> dict[str, Any]:
        """The outcome as the command's JSON object (the documented keys)."""
        return {
            "page": self.page,
            "pages_played": self.pages_played,
            "fell": self.fell,
            "fell_at": self.fell_at,
            "torso_tilt_max_deg": self.torso_tilt_max_deg,
            "final_tilt_deg": self.final_tilt_deg,
            "displacement": self.displacement,
            "heading_change_deg": self.heading_change_deg,
            "final_height": self.final_height,
            "peak_torque": {str(k): v for k, v in self.peak_torque.items()},
            "duration": self.duration,
        }


def facing(plant: Any) -> float:
    """The direction the torso faces on the floor (rad, CCW from world +x), from its lateral
    axis, which stays level standing, prone and supine alike (its forward axis does not)."""
    right = plant.torso_rotation()[:, 2]
    return float(math.atan2(right[1], right[0]) + math.pi / 2)


def default_duration(motion: MotionFile, page: int) -> float:
    """The page chain's play time plus :data:`SETTLE`; refused for a chain that loops."""
    links = chain(motion, page)
    if links.duration is None:
        raise InputError(
            f"page {page} links back to page {links.loops_to} and plays forever; give --duration"
        )
    return links.duration + SETTLE


def play_on_humanoid(
    motion: MotionFile,
    page: int | str,
    *,
    start: str = "standing",
    duration: float | None = None,
    plant: Any = None,
    qpos: list[FloatArray] | None = None,
    frame_every: int = 4,
    reset: bool = True,
) -> PlayOutcome:
    """Play ``page`` (and the pages it links to) on the simulated humanoid.

    Parameters
    ----------
    motion
        The motion file.
    page
        The page's number or name.
    start
        ``standing`` (the ready pose), ``prone`` (face down) or ``supine`` (face up).
    duration
        Simulated seconds (default: the chain's play time plus 1 s).
    plant
        A :class:`~bioloid.simulation.humanoid.HumanoidPlant` (default: a new one).
    qpos
        When a list, MuJoCo's ``qpos`` is appended to it every ``frame_every`` board ticks
        (for a video).
    frame_every
        Board ticks between recorded frames.
    reset
        With a ``plant``: lay it at ``start`` first (False: play from where it is, e.g. after
        another page).
    """
    from bioloid.simulation.humanoid import HumanoidPlant

    if start not in STARTS:
        raise InputError(f"--from must be one of {', '.join(STARTS)}, got {start!r}")
    number = motion.find(page)
    total = default_duration(motion, number) if duration is None else duration
    if not (isinstance(total, (int, float)) and math.isfinite(total) and total > 0):
        raise InputError(f"--duration must be a positive number of seconds, got {duration!r}")
    p = plant if plant is not None else HumanoidPlant(start=start)  # type: ignore[arg-type]
    if plant is not None and reset:
        p.reset(start)  # type: ignore[arg-type]
    ids = tuple(p.ids)
    player = MotionPlayer(motion, number, ids=ids)
    present = p.present_ticks()
    player.start_from([present[i] for i in ids])
    n_ticks = max(1, round(total / BOARD_TICK))
    sub = round(BOARD_TICK / p.h)
    if abs(sub * p.h - BOARD_TICK) > 1e-12:
        raise InputError(f"the plant step {p.h} s must divide the board tick {BOARD_TICK} s")
    pos0 = p.torso_position()
    heading0 = facing(p)
    heading = heading0
    turned = 0.0
    upright = p.torso_tilt() < UPRIGHT_TILT and p.torso_height() > UPRIGHT_HEIGHT
    stood_at = 0.0 if upright else None
    fell_at: float | None = None
    tilt_max = p.torso_tilt()
    peak = np.zeros(len(ids))
    for k in range(1, n_ticks + 1):
        player.advance(k * BOARD_TICK)  # tick k's goals act over the k-th 8 ms
        if player.compliance is not None:
            for slope in sorted(set(player.compliance.values())):
                which = [i for i, s in player.compliance.items() if s == slope]
                p.set_compliance(which, slope=slope * RAD_PER_TICK)
        p.set_goal_ticks(dict(zip(ids, player.goal_ticks, strict=True)))
        for _ in range(sub):
            p.step()
            np.maximum(peak, np.abs(p.servos.torque), out=peak)
        t = k * BOARD_TICK
        tilt = p.torso_tilt()
        tilt_max = max(tilt_max, tilt)
        if not upright and tilt < UPRIGHT_TILT and p.torso_height() > UPRIGHT_HEIGHT:
            upright, stood_at = True, t
        if upright and fell_at is None and tilt > FALL_TILT:
            fell_at = t
        h = facing(p)
        turned += (h - heading + math.pi) % (2 * math.pi) - math.pi
        heading = h
        if qpos is not None and k % frame_every == 0:
            qpos.append(np.array(p.data.qpos, dtype=float))
    move = p.torso_position()[:2] - pos0[:2]
    c, s = math.cos(heading0), math.sin(heading0)
    local = [float(c * move[0] + s * move[1]), float(-s * move[0] + c * move[1])]
    return PlayOutcome(
        page=number,
        pages_played=list(player.pages_played),
        fell=fell_at is not None,
        fell_at=fell_at,
        torso_tilt_max_deg=math.degrees(tilt_max),
        final_tilt_deg=math.degrees(p.torso_tilt()),
        displacement=local,
        heading_change_deg=math.degrees(turned),
        final_height=p.torso_height(),
        peak_torque={int(i): float(v) for i, v in zip(ids, peak, strict=True)},
        duration=n_ticks * BOARD_TICK,
        stood_at=stood_at,
    )
