"""Our own pages for the humanoid, in the ``.mtn`` format: ready, bow, sit down, stand up,
get up from prone (``F getup``). Built here from the ready pose; ``data/bioloid.mtn`` is their text.

Poses are the ready pose plus symmetric joint moves in degrees, in the kit's senses
(:data:`SENSES`): which way each servo's ticks go for a flexion, read from the ready pose
itself (a crouch: the right servos' ticks go down where the left's go up). The body's robot
data (zeros and directions, ``robots/``) must agree with them, which a test checks.

The pages' numbers and names are :data:`PAGES`; ``python -m bioloid.motions.stock`` writes
the data file again.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from bioloid.errors import InputError
from bioloid.motions.mtn import SLOTS, MotionFile, Page, Step, format_mtn, read_mtn, write_mtn
from bioloid.units import RAD_PER_TICK

READY = (235, 788, 279, 744, 462, 561, 358, 666, 507, 516, 341, 682, 240, 783, 647, 376, 507, 516)
"""The standard Bioloid ready pose, ticks of ids 1-18."""

TICKS_PER_DEG = 1.0 / (RAD_PER_TICK * 180.0 / 3.141592653589793)

#: For each symmetric move, the (right id, left id) and the sign of a tick step for a positive
#: move on the right servo (the left one's is the opposite: the servos are mirrored).
SENSES: dict[str, tuple[int, int, int]] = {
    "shoulder_forward": (1, 2, +1),  # the arm swings forward (ready: arms down)
    "arm_raise": (3, 4, +1),  # the arm rises sideways
    "elbow_flex": (5, 6, -1),
    "hip_flex": (11, 12, -1),  # the thigh comes forward, toward the chest
    "knee_flex": (13, 14, -1),
    "ankle_dorsiflex": (15, 16, +1),  # the shin leans forward over the foot
}

BUILTIN = "bioloid"
"""The name of the packaged file (``bioloid motion show bioloid``)."""


def pose(**moves: float) -> tuple[int, ...]:
    """The 26 ticks of the ready pose plus symmetric ``moves`` (degrees, by :data:`SENSES`).

    Slots 19-26 (no servo) are 512.
    """
    ticks = list(READY) + [512] * (SLOTS - len(READY))
    for name, deg in moves.items():
        if name not in SENSES:
            raise InputError(f"unknown move {name!r}; expected one of {sorted(SENSES)}")
        right, left, sign = SENSES[name]
        step = round(deg * TICKS_PER_DEG)
        ticks[right - 1] += sign * step
        ticks[left - 1] -= sign * step
    for i, t in enumerate(ticks):
        if not 0 <= t <= 1023:
            raise InputError(f"the pose {moves} puts id {i + 1} at {t} ticks, outside 0..1023")
    return tuple(ticks)


@dataclass(frozen=True)
class Pose:
    """A named pose of a page: moves from ready (degrees) and the time to reach it (s)."""

    time: float
    pause: float = 0.0
    moves: tuple[tuple[str, float], ...] = ()

    def step(self) -> Step:
        """The page step of this pose."""
        return Step(pose(**dict(self.moves)), self.pause, self.time)


def _p(time: float, pause: float = 0.0, **moves: float) -> Pose:
    return Pose(time, pause, tuple(moves.items()))


BOW_DOWN = _p(1.0, 0.504, hip_flex=45, knee_flex=12, ankle_dorsiflex=-3, shoulder_forward=25)
SQUAT = _p(1.504, 0.0, hip_flex=40, knee_flex=60, ankle_dorsiflex=22, shoulder_forward=30)
READY_POSE = _p(1.0)

#: From prone (lying face down, legs straight): the legs as they lie, as moves from ready.
_LYING_LEGS = {"hip_flex": -50.0, "knee_flex": -80.0, "ankle_dorsiflex": -40.0}
#: The fold: hips 140°, knees 150°, ankles 70° of flexion (the soles flat under the hips).
_FOLD = {"hip_flex": 90.0, "knee_flex": 70.0, "ankle_dorsiflex": 30.0}
F_GETUP = (
    _p(0.504, arm_raise=80, **_LYING_LEGS),  # the arms out sideways on the floor
    _p(0.504, arm_raise=80, shoulder_forward=90, **_LYING_LEGS),  # turned to push
    _p(0.504, arm_raise=0, shoulder_forward=90, **_LYING_LEGS),  # push-up: the chest rises
    _p(0.8, shoulder_forward=90, **_FOLD),  # the legs fold under: on hands and feet
    _p(0.6, shoulder_forward=40, **_FOLD),  # the hands push the CoM back over the soles
    _p(1.0, **dict(SQUAT.moves)),  # up into the squat of "Sit down"
    READY_POSE,
)

#: number -> (name, compliance level, poses, next page)
PAGES: dict[int, tuple[str, int, tuple[Pose, ...], int]] = {
    1: ("Ready", 5, (READY_POSE,), 0),
    2: ("Bow", 5, (BOW_DOWN, READY_POSE), 0),
    3: ("Sit down", 5, (_p(0.8, **{k: v / 2 for k, v in SQUAT.moves}), SQUAT), 0),
    4: ("Stand up", 5, (_p(0.8, **{k: v / 2 for k, v in SQUAT.moves}), _p(0.8)), 0),
    5: ("F getup", 5, F_GETUP, 0),
}


def stock_motion() -> MotionFile:
    """The packaged file's pages as a :class:`MotionFile` (all 255 pages, the rest empty)."""
    pages = {
        n: Page(
            name,
            (level,) * SLOTS,
            next=nxt,
            inertial_force=32,
            steps=tuple(p.step() for p in poses),
        )
        for n, (name, level, poses, nxt) in PAGES.items()
    }
    return MotionFile.from_pages(pages)


def builtin_path(name: str = BUILTIN) -> Path:
    """The path of a packaged ``.mtn`` file."""
    path = Path(str(resources.files("bioloid.motions") / "data" / f"{name}.mtn"))
    if not path.exists():
        raise InputError(f"no packaged motion file {name!r}; expected {BUILTIN!r}")
    return path


def resolve(file: str) -> Path:
    """A ``.mtn`` path, or the packaged file for its name (``bioloid``)."""
    if file == BUILTIN and not Path(file).exists():
        return builtin_path(file)
    return Path(file)


def load_stock() -> MotionFile:
    """The packaged file, parsed."""
    return read_mtn(builtin_path())


def main(argv: list[str] | None = None) -> int:
    """Write ``data/bioloid.mtn`` from :func:`stock_motion` (``--check``: compare only)."""
    args = sys.argv[1:] if argv is None else argv
    path = Path(__file__).parent / "data" / f"{BUILTIN}.mtn"
    motion = stock_motion()
    if "--check" in args:
        same = path.exists() and path.read_text(encoding="ascii") == format_mtn(motion)
        print("up to date" if same else f"{path} is stale")
        return 0 if same else 1
    write_mtn(motion, path)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
