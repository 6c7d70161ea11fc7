"""Terrain for the walking humanoid: the MJCF of :func:`humanoid_mjcf` with ground added.

A terrain is named by a string (``bioloid simulate walk --terrain``):

* ``flat``: the floor plane;
* ``slope:DEG``: a uniform slope of DEG degrees along the robot's starting direction (+x),
  positive uphill. It is made by turning gravity, not the floor: on a plane of slope α a
  body feels gravity at α from the plane's normal, which is all the slope does to a robot
  that stands and walks on it (the floor stays the world's xy plane, x runs along the slope,
  and the robot starts on the slope, upright for the floor); the IMU sees gravity turned by α;
* ``step:M``: a step of height M (m) across the way, its edge :data:`STEP_AHEAD` ahead of the
  start, flat beyond;
* ``rough:M``: a height field of random heights in [0, M] (m, seeded, linear between its
  grid points :data:`ROUGH_CELL` apart) from :data:`ROUGH_AHEAD` ahead of the start, over
  :data:`ROUGH_LENGTH` × :data:`ROUGH_WIDTH`.

A push is a force on the torso in the world frame; :class:`Push` parses ``T:FX,FY,FZ:DT``.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np

from bioloid.errors import InputError

__all__ = [
    "ROUGH_AHEAD",
    "ROUGH_CELL",
    "ROUGH_LENGTH",
    "ROUGH_WIDTH",
    "STEP_AHEAD",
    "Push",
    "Terrain",
    "parse_terrain",
    "terrain_mjcf",
]

STEP_AHEAD = 0.15
"""The step's edge ahead of the start (m): about two strides at 0.2 m/s."""
ROUGH_AHEAD = 0.10
"""Where the rough ground begins ahead of the start (m)."""
ROUGH_CELL = 0.02
"""The height field's grid spacing (m): a fifth of the sole's length."""
ROUGH_LENGTH = 3.0
"""The rough patch's length along x (m)."""
ROUGH_WIDTH = 0.8
"""... and across (m)."""
_KINDS = ("flat", "slope", "step", "rough")


@dataclass(frozen=True)
class Terrain:
    """A terrain: ``kind`` (flat, slope, step, rough) and its size (deg for a slope, m)."""

    kind: str = "flat"
    size: float = 0.0

    @property
    def spec(self) -> str:
        """The terrain as the command line names it."""
        return "flat" if self.kind == "flat" else f"{self.kind}:{self.size:g}"


def parse_terrain(spec: str) -> Terrain:
    """``flat``, ``slope:DEG``, ``step:M`` or ``rough:M`` → :class:`Terrain`."""
    if not isinstance(spec, str):
        raise InputError(f"terrain must be a string such as slope:5, got {spec!r}")
    kind, _, value = spec.strip().partition(":")
    if kind not in _KINDS:
        raise InputError(f"terrain must be flat, slope:DEG, step:M or rough:M, got {spec!r}")
    if kind == "flat":
        if value:
            raise InputError(f"terrain flat takes no size, got {spec!r}")
        return Terrain()
    try:
        size = float(value)
    except ValueError:
        raise InputError(f"terrain {kind} needs a number after ':', got {spec!r}") from None
    if not math.isfinite(size):
        raise InputError(f"terrain size must be finite, got {spec!r}")
    if kind == "slope" and not abs(size) < 45:
        raise InputError(f"a slope must lie within ±45°, got {spec!r}")
    if kind in ("step", "rough") and not 0 < size <= 0.1:
        raise InputError(f"a {kind} height must lie in (0, 0.1] m, got {spec!r}")
    return Terrain(kind, size)


def terrain_mjcf(xml: str, terrain: Terrain | str, *, seed: int = 0) -> str:
    """The MJCF ``xml`` (the humanoid on its floor) with ``terrain`` added."""
    ter = parse_terrain(terrain) if isinstance(terrain, str) else terrain
    if ter.kind == "flat":
        return xml
    root = ET.fromstring(xml)
    world = root.find("worldbody")
    option = root.find("option")
    if world is None or option is None:
        raise InputError("the MJCF has no worldbody or option element to add terrain to")
    if ter.kind == "slope":
        g = np.fromstring(option.get("gravity", "0 0 -9.81"), sep=" ")
        mag = float(np.linalg.norm(g))
        a = math.radians(ter.size)
        option.set("gravity", f"{-mag * math.sin(a):.9g} 0 {-mag * math.cos(a):.9g}")
    elif ter.kind == "step":
        half = 1.5
        ET.SubElement(
            world, "geom", name="terrain_step", type="box", material="grid",
            pos=f"{STEP_AHEAD + half:.6g} 0 {ter.size / 2:.6g}",
            size=f"{half:.6g} 1.5 {ter.size / 2:.6g}",
        )  # fmt: skip
    else:
        rng = np.random.default_rng(seed)
        nx = round(ROUGH_LENGTH / ROUGH_CELL) + 1
        ny = round(ROUGH_WIDTH / ROUGH_CELL) + 1
        h = rng.uniform(0.0, 1.0, size=(ny, nx))
        h[:, 0] = 0.0  # the edge at the start meets the floor
        asset = root.find("asset")
        if asset is None:
            asset = ET.SubElement(root, "asset")
        ET.SubElement(
            asset, "hfield", name="rough", nrow=str(ny), ncol=str(nx),
            size=f"{ROUGH_LENGTH / 2:.6g} {ROUGH_WIDTH / 2:.6g} {ter.size:.6g} 0.005",
            elevation=" ".join(f"{v:.4f}" for v in h.ravel()),
        )  # fmt: skip
        ET.SubElement(
            world, "geom", name="terrain_rough", type="hfield", hfield="rough",
            material="grid", pos=f"{ROUGH_AHEAD + ROUGH_LENGTH / 2:.6g} 0 0",
        )  # fmt: skip
    return ET.tostring(root, encoding="unicode")


@dataclass(frozen=True)
class Push:
    """A force on the torso: ``force`` (N, world frame) from ``t`` for ``dt`` seconds."""

    t: float
    force: tuple[float, float, float]
    dt: float

    @classmethod
    def parse(cls, spec: str) -> Push:
        """``T:FX,FY,FZ:DT`` (s, N, s)."""
        parts = spec.split(":")
        try:
            if len(parts) != 3:
                raise ValueError
            force = tuple(float(v) for v in parts[1].split(","))
            if len(force) != 3:
                raise ValueError
            push = cls(float(parts[0]), (force[0], force[1], force[2]), float(parts[2]))
        except ValueError:
            raise InputError(f"a push is T:FX,FY,FZ:DT (s, N, s), got {spec!r}") from None
        if not (math.isfinite(push.t) and push.t >= 0 and math.isfinite(push.dt) and push.dt > 0):
            raise InputError(f"a push needs T >= 0 and DT > 0 seconds, got {spec!r}")
        if not all(math.isfinite(f) for f in push.force):
            raise InputError(f"a push's force must be finite, got {spec!r}")
        return push

    @property
    def impulse(self) -> float:
        """|F|·DT (N·s)."""
        return float(np.linalg.norm(self.force)) * self.dt
