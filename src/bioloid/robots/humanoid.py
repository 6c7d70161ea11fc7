"""The walking humanoid's data: 19 blocks, 18 AX-12 with their ids, zeros and directions.

The data live once, in ``robots/data/humanoid.toml`` (SI). :func:`load_humanoid` validates
them (positive masses, symmetric positive-definite tensors obeying the triangle inequality,
parents before children, unique servo ids, directions ±1) and gives a :class:`HumanoidRobot`.

Servo angles and joint angles. A servo's shaft angle is ``θ = (ticks − 512)·RAD_PER_TICK``
(:mod:`bioloid.units`); the model's joint angle (the MuJoCo hinge, right-handed about the
block's axis of Table 4.3, 0 in the posture of Table 4.3) is
``q = direction·(θ − zero)``. :meth:`HumanoidRobot.ticks_to_q` and
:meth:`HumanoidRobot.q_to_ticks` convert, for the servos in id order.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from bioloid.errors import InputError, ModelError
from bioloid.robots._checks import _inertia, _number, _positive
from bioloid.robots.model import _BUILTIN_HUMANOIDS, RobotData, _builtin_text, _read_toml
from bioloid.units import POSITION_CENTER_TICK, POSITION_MAX_TICK, RAD_PER_TICK, FloatArray

_AXES = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}


@dataclass(frozen=True)
class HumanoidBlock:
    """One of the 19 blocks of the walking humanoid (Table 4.3, Appendix C).

    Attributes
    ----------
    name, parent
        The block and its parent (``None`` for the torso).
    axis
        The joint axis in the torso frame (Table 4.3), ``None`` for the torso.
    servo_id
        The kit's id of the servo that moves the block.
    position
        The block's origin (its joint) in the torso frame at q = 0 (m).
    mass, inertia
        Mass (kg) and tensor about the CoG in the torso-aligned frame (kg·m²).
    com
        The CoG in the torso frame (m), given in the data or halfway to the first child.
    box
        The block's size (x, y, z) from the kit's parts (m), for the mass-property check and
        as its collision box.
    box_centre
        The collision box's centre in the torso frame (m): given in the data (``box_centre``)
        where the kit's parts do not sit around the CoG, else the CoG.
    zero
        The servo's shaft angle at q = 0 (rad about tick 512).
    direction
        +1 or −1: ``q = direction·(θ − zero)``.
    """

    name: str
    parent: str | None
    axis: tuple[float, float, float] | None
    servo_id: int | None
    position: FloatArray
    mass: float
    inertia: FloatArray
    com: FloatArray
    box: FloatArray
    zero: float = 0.0
    direction: int = 1
    box_centre: FloatArray | None = None


@dataclass(frozen=True)
class Sole:
    """The foot plate: length (x), width (z), thickness, drop of its underside below the ankle
    axes, forward offset of its centre (m), and Coulomb friction."""

    length: float
    width: float
    thickness: float
    drop: float
    x_offset: float
    friction: float


@dataclass(frozen=True)
class TorsoSensorData:
    """A sensor on the torso that reads in counts: its axes of the torso frame, the value of
    one count, and the noise std (in the sensor's unit)."""

    axes: tuple[str, ...]
    resolution: float
    noise: float


@dataclass(frozen=True)
class GyroData(TorsoSensorData):
    """The torso's gyroscopes (KRG-3): a count in rad/s, the number of steps of the output."""

    steps: int


@dataclass(frozen=True)
class AccelData(TorsoSensorData):
    """The torso's accelerometer: a count and the noise in m/s², the range ± ``range`` m/s²."""

    range: float


@dataclass(frozen=True)
class HumanoidRobot(RobotData):
    """The walking humanoid: blocks in parent-before-child order (Fig. 4.6), feet, sensors."""

    blocks: tuple[HumanoidBlock, ...]
    sole: Sole
    gyro: GyroData
    accel: AccelData
    ready_ticks: tuple[int, ...]

    def block(self, name: str) -> HumanoidBlock:
        """The block called ``name``."""
        for b in self.blocks:
            if b.name == name:
                return b
        raise ModelError(
            f"humanoid has no block {name!r}; blocks are {[b.name for b in self.blocks]}"
        )

    def children(self, name: str) -> list[HumanoidBlock]:
        """The blocks whose parent is ``name``."""
        return [b for b in self.blocks if b.parent == name]

    def com_position(self, name: str) -> FloatArray:
        """The block's CoG in the torso frame (m)."""
        return self.block(name).com.copy()

    @property
    def total_mass(self) -> float:
        """Sum of the block masses (kg)."""
        return float(sum(b.mass for b in self.blocks))

    @property
    def servo_ids(self) -> list[int]:
        """The ids of the 18 servos, sorted."""
        return sorted(b.servo_id for b in self.blocks if b.servo_id is not None)

    @property
    def servo_blocks(self) -> list[HumanoidBlock]:
        """The blocks moved by a servo, in servo-id order."""
        blocks = [b for b in self.blocks if b.servo_id is not None]
        return sorted(blocks, key=lambda b: int(b.servo_id or 0))

    def by_id(self, servo_id: int) -> HumanoidBlock:
        """The block that servo ``servo_id`` moves."""
        for b in self.blocks:
            if b.servo_id == servo_id:
                return b
        raise InputError(f"servo id {servo_id!r} is not one of the humanoid's {self.servo_ids}")

    @property
    def zeros(self) -> FloatArray:
        """Shaft angle at q = 0 (rad) of each servo, in id order."""
        return np.array([b.zero for b in self.servo_blocks])

    @property
    def directions(self) -> FloatArray:
        """Direction sign of each servo, in id order."""
        return np.array([float(b.direction) for b in self.servo_blocks])

    def ticks_to_q(self, ticks: ArrayLike) -> FloatArray:
        """Joint angles (rad) for the servos' ticks, both in id order (18 values)."""
        t = np.asarray(ticks, dtype=float)
        n = len(self.servo_ids)
        if t.shape != (n,) or not np.all(np.isfinite(t)):
            raise InputError(f"expected {n} finite ticks (ids in order), got {t.tolist()!r}")
        if np.any(t < 0) or np.any(t > POSITION_MAX_TICK):
            raise InputError(f"ticks must lie in 0..{POSITION_MAX_TICK}, got {t.tolist()!r}")
        theta = (t - POSITION_CENTER_TICK) * RAD_PER_TICK
        out: FloatArray = self.directions * (theta - self.zeros)
        return out

    def q_to_ticks(self, q: ArrayLike) -> FloatArray:
        """Servo ticks (unrounded) for joint angles ``q`` (rad), both in id order."""
        qa = np.asarray(q, dtype=float)
        theta = self.zeros + self.directions * qa
        out: FloatArray = theta / RAD_PER_TICK + POSITION_CENTER_TICK
        return out

    @property
    def ready_q(self) -> FloatArray:
        """Joint angles (rad, id order) of the standard ready pose."""
        return self.ticks_to_q(self.ready_ticks)


def _vec3(where: str, name: str, value: Any) -> FloatArray:
    arr = np.asarray(value, dtype=float) if isinstance(value, list) else np.zeros(0)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ModelError(f"{where}: {name} must be 3 finite numbers, got {value!r}")
    return arr


def _block(raw: dict[str, Any], label: str, seen: set[str], ids: set[int]) -> HumanoidBlock:
    name = str(raw.get("name"))
    where = f"humanoid {label}, block {name!r}"
    parent = raw.get("parent")
    if parent is not None and parent not in seen:
        raise ModelError(f"{where}: parent {parent!r} must be listed before its children")
    axis_name = raw.get("axis")
    if parent is not None and axis_name not in _AXES:
        raise ModelError(f"{where}: axis must be one of x, y, z, got {axis_name!r}")
    sid = raw.get("servo_id")
    if sid is not None:
        if not isinstance(sid, int) or not 0 <= sid <= 253 or sid in ids:
            raise ModelError(f"{where}: servo_id must be a unique id 0..253, got {sid!r}")
        ids.add(sid)
    direction = raw.get("direction", 1)
    if direction not in (1, -1) or isinstance(direction, bool):
        raise ModelError(f"{where}: direction must be 1 or -1, got {direction!r}")
    zero = math.radians(_number(where, "zero_deg", raw.get("zero_deg", 0.0)))
    if abs(zero) > math.radians(150.0):
        raise ModelError(f"{where}: zero_deg must lie within ±150°, got {raw.get('zero_deg')!r}")
    pos = _vec3(where, "position", raw.get("position", [0.0, 0.0, 0.0]))
    box = _vec3(where, "box", raw.get("box", [0.0, 0.0, 0.0]))
    if np.any(box < 0):
        raise ModelError(f"{where}: box sizes must be >= 0, got {box.tolist()}")
    com_raw = raw.get("com")
    com = _vec3(where, "com", com_raw) if com_raw is not None else np.full(3, np.nan)
    bc_raw = raw.get("box_centre")
    box_centre = _vec3(where, "box_centre", bc_raw) if bc_raw is not None else None
    return HumanoidBlock(
        name=name,
        parent=parent,
        axis=_AXES[str(axis_name)] if parent is not None else None,
        servo_id=sid,
        position=pos,
        mass=_positive(where, "mass", raw.get("mass")),
        inertia=_inertia(where, raw.get("inertia")),
        com=com,
        box=box,
        zero=zero,
        direction=int(direction),
        box_centre=box_centre,
    )


def _with_coms(blocks: list[HumanoidBlock]) -> tuple[HumanoidBlock, ...]:
    out = []
    for b in blocks:
        if not np.all(np.isfinite(b.com)):
            kids = [k for k in blocks if k.parent == b.name]
            com = 0.5 * (b.position + kids[0].position) if kids else b.position.copy()
            b = dataclasses.replace(b, com=np.asarray(com))
        if b.box_centre is None:
            b = dataclasses.replace(b, box_centre=b.com.copy())
        out.append(b)
    return tuple(out)


def _table(data: dict[str, Any], key: str, label: str) -> dict[str, Any]:
    t = data.get(key)
    if not isinstance(t, dict):
        raise ModelError(f"humanoid {label}: needs a [{key}] table")
    return t


def _axes(where: str, value: Any) -> tuple[str, ...]:
    if not isinstance(value, list) or not value or any(v not in _AXES for v in value):
        raise ModelError(f"{where}: axes must be a list of x, y, z, got {value!r}")
    return tuple(str(v) for v in value)


def _sensors(data: dict[str, Any], label: str) -> tuple[Sole, GyroData, AccelData]:
    s, g, a = (_table(data, k, label) for k in ("sole", "gyro", "accelerometer"))
    w = f"humanoid {label}"
    sole = Sole(
        length=_positive(f"{w} [sole]", "length", s.get("length")),
        width=_positive(f"{w} [sole]", "width", s.get("width")),
        thickness=_positive(f"{w} [sole]", "thickness", s.get("thickness")),
        drop=_positive(f"{w} [sole]", "drop", s.get("drop")),
        x_offset=_number(f"{w} [sole]", "x_offset", s.get("x_offset", 0.0)),
        friction=_positive(f"{w} [sole]", "friction", s.get("friction")),
    )
    steps = g.get("steps")
    if not isinstance(steps, int) or steps < 2:
        raise ModelError(f"{w} [gyro]: steps must be an integer >= 2, got {steps!r}")
    gyro = GyroData(
        axes=_axes(f"{w} [gyro]", g.get("axes")),
        resolution=math.radians(
            _positive(f"{w} [gyro]", "resolution_deg_s", g.get("resolution_deg_s"))
        ),
        steps=steps,
        noise=math.radians(_number(f"{w} [gyro]", "noise_deg_s", g.get("noise_deg_s", 0.0))),
    )
    bits = a.get("bits")
    if not isinstance(bits, int) or not 2 <= bits <= 24:
        raise ModelError(f"{w} [accelerometer]: bits must be an integer 2..24, got {bits!r}")
    rng = _positive(f"{w} [accelerometer]", "range_g", a.get("range_g")) * 9.80665
    accel = AccelData(
        axes=_axes(f"{w} [accelerometer]", a.get("axes")),
        range=rng,
        resolution=2.0 * rng / 2**bits,
        noise=_number(f"{w} [accelerometer]", "noise", a.get("noise", 0.0)),
    )
    if gyro.noise < 0 or accel.noise < 0:
        raise ModelError(f"{w}: sensor noise must be >= 0")
    return sole, gyro, accel


def load_humanoid(name_or_path: str | Path = "humanoid") -> HumanoidRobot:
    """Load the walking humanoid (or a humanoid TOML file with the same schema).

    Raises
    ------
    ModelError
        Data that are not physical or not consistent (see the module docstring).
    ConfigError
        A file that does not exist or is not valid TOML.
    """
    label = str(name_or_path)
    if label in _BUILTIN_HUMANOIDS:
        data = _read_toml(None, _builtin_text(label), label)
    elif label.endswith(".toml"):
        data = _read_toml(Path(label), None, label)
    else:
        raise ModelError(f"unknown humanoid {label!r}; expected {list(_BUILTIN_HUMANOIDS)}")
    raw_blocks = data.get("blocks")
    if not isinstance(raw_blocks, list) or not raw_blocks:
        raise ModelError(f"humanoid {label}: needs [[blocks]] tables")
    blocks: list[HumanoidBlock] = []
    seen: set[str] = set()
    ids: set[int] = set()
    for raw in raw_blocks:
        blocks.append(_block(raw, label, seen, ids))
        seen.add(blocks[-1].name)
    sole, gyro, accel = _sensors(data, label)
    ready = _table(data, "ready_pose", label).get("ticks")
    if (
        not isinstance(ready, list)
        or len(ready) != len(ids)
        or not all(isinstance(t, int) and 0 <= t <= POSITION_MAX_TICK for t in ready)
    ):
        raise ModelError(
            f"humanoid {label} [ready_pose]: ticks must be {len(ids)} integers 0..1023, "
            f"got {ready!r}"
        )
    return HumanoidRobot(
        name=str(data.get("name", label)),
        description=str(data.get("description", "")),
        gravity=_number(label, "gravity", data.get("gravity", 9.81)),
        blocks=_with_coms(blocks),
        sole=sole,
        gyro=gyro,
        accel=accel,
        ready_ticks=tuple(ready),
    )
