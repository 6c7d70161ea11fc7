"""Loading and validating robot data; the planar-chain views generated from it.

The data live once, in ``robots/data/*.toml`` (SI units). Every model the package uses (the
planar chain of the controller, the "real" chain with CoG offsets, MJCF, URDF) is generated
from these objects, never retyped.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, fields
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from bioloid.dynamics.parameters import ChainParameters, ChainView
from bioloid.errors import ConfigError, ModelError
from bioloid.robots._checks import _inertia, _nonnegative, _number, _positive, _table, _vector3
from bioloid.units import FloatArray

_BUILTIN_CHAINS = ("gymnast",)
_BUILTIN_HUMANOIDS = ("humanoid",)


def robot_names() -> tuple[str, ...]:
    """Names of the robots shipped as package data."""
    return _BUILTIN_CHAINS + _BUILTIN_HUMANOIDS


# --------------------------------------------------------------------------- validation


def _read_toml(path: Path | None, text: str | None, label: str) -> dict[str, Any]:
    try:
        if text is None:
            assert path is not None
            text = path.read_text(encoding="utf-8")
        return tomllib.loads(text)
    except FileNotFoundError:
        raise ConfigError(f"robot file {label!s} does not exist") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"robot file {label!s} is not valid TOML: {exc}") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(
            f"robot file {label!s} is not UTF-8 text (byte {exc.object[exc.start]:#04x} "
            f"at offset {exc.start}); expected a UTF-8 TOML file"
        ) from None
    except OSError as exc:
        raise ConfigError(f"robot file {label!s} cannot be read: {exc.strerror}") from None


# --------------------------------------------------------------------------- chain robots


@dataclass(frozen=True)
class LinkData:
    """One rigid link of a planar chain robot, as measured (SI).

    Attributes
    ----------
    name, joint
        The link's name and the name of the joint at its proximal end.
    length
        Distance from this link's joint to the next joint (m).
    com_distance
        Distance from the joint to the link's centre of gravity (m).
    gamma
        Angle between the link axis and the joint-to-CoG line (rad), towards the robot's
        back (clockwise in the chain plane).
    epsilon
        Angle of the joint-to-joint line in the servo-centred reference posture (rad).
    mass
        Mass (kg).
    inertia
        Inertia tensor about the CoG (kg·m²); ``inertia[2, 2]`` is the planar moment.
    """

    name: str
    joint: str
    length: float
    com_distance: float
    gamma: float
    epsilon: float
    mass: float
    inertia: FloatArray

    @property
    def com_along(self) -> float:
        """CoG offset along the link axis in the real view (m)."""
        return self.com_distance * math.cos(self.gamma)

    @property
    def com_across(self) -> float:
        """CoG offset across the link axis, counter-clockwise positive (m)."""
        return -self.com_distance * math.sin(self.gamma)


@dataclass(frozen=True)
class JointData:
    """One joint of a chain robot: limits (rad), viscous friction (N·m·s/rad), servos."""

    name: str
    actuated: bool
    lower: float
    upper: float
    friction: float
    servos: int
    servo_ids: tuple[int, ...]


@dataclass(frozen=True)
class RobotData:
    """What every robot file states first: its name, a description, and gravity (m/s²)."""

    name: str
    description: str
    gravity: float


@dataclass(frozen=True)
class ChainRobot(RobotData):
    """A planar chain robot (the gymnast, or a user's chain from a TOML file)."""

    links: tuple[LinkData, ...]
    joints: tuple[JointData, ...]
    bar_position: FloatArray = field(default_factory=lambda: np.zeros(3))
    bar_radius: float = 0.005
    gyro_body: str | None = None
    gyro_resolution: float = math.radians(10.0)
    source: str = ""

    @property
    def n(self) -> int:
        """Number of links."""
        return len(self.links)

    @property
    def gyro_link(self) -> int:
        """Index of the link whose absolute rate the gyroscope reads.

        The link named ``gyro_body``; a chain that names none carries the gyroscope on its
        second link (the gymnast's torso), or on its only one.

        Raises
        ------
        ModelError
            ``gyro_body`` names a body that is not one of the links.
        """
        names = [lk.name for lk in self.links]
        if self.gyro_body is None:
            return min(1, self.n - 1)
        if self.gyro_body not in names:
            raise ModelError(f"gyro body {self.gyro_body!r} is not a link of {self.name}: {names}")
        return names.index(self.gyro_body)

    def view(
        self, kind: ChainView = "controller", *, friction: bool | None = None
    ) -> ChainParameters:
        """Generate a planar chain from the data.

        Parameters
        ----------
        kind
            ``"controller"``: CoGs on the link axes at ``com_distance`` (Table 5.1, the model
            of chapter 5). ``"real"``: CoG offsets from γ (Table 4.1, the simulator plant).
        friction
            Include the joints' viscous friction (the hand-bar friction of §4.2). Default:
            off for the controller view (the thesis's model of chapter 5 has none), on for
            the real view.
        """
        if kind not in ("controller", "real"):
            raise ModelError(f"unknown chain view {kind!r}; expected 'controller' or 'real'")
        real = kind == "real"
        if friction is None:
            friction = real
        return ChainParameters(
            length=np.array([lk.length for lk in self.links]),
            com_along=np.array([lk.com_along if real else lk.com_distance for lk in self.links]),
            com_across=np.array([lk.com_across if real else 0.0 for lk in self.links]),
            mass=np.array([lk.mass for lk in self.links]),
            inertia=np.array([lk.inertia[2, 2] for lk in self.links]),
            friction=np.array([j.friction if friction else 0.0 for j in self.joints]),
            actuated=np.array([j.actuated for j in self.joints]),
            gravity=self.gravity,
            names=tuple(lk.name for lk in self.links),
        )

    @property
    def lower(self) -> FloatArray:
        """Lower joint limits (rad)."""
        return np.array([j.lower for j in self.joints])

    @property
    def upper(self) -> FloatArray:
        """Upper joint limits (rad)."""
        return np.array([j.upper for j in self.joints])

    def to_dict(self) -> dict[str, Any]:
        """The parameters with their units, for display and JSON."""
        return {
            "name": self.name,
            "description": self.description,
            "gravity": {"value": self.gravity, "unit": "m/s^2"},
            "links": [_with_units(lk, _LINK_UNITS) for lk in self.links],
            "joints": [_with_units(j, _JOINT_UNITS) for j in self.joints],
        }


#: The unit of each dimensioned field of a link and of a joint, as ``to_dict`` writes them.
_LINK_UNITS = {
    "length": "m",
    "com_distance": "m",
    "gamma": "rad",
    "epsilon": "rad",
    "mass": "kg",
    "inertia": "kg*m^2",
}
_JOINT_UNITS = {"lower": "rad", "upper": "rad", "friction": "N*m*s/rad"}


def _with_units(data: LinkData | JointData, units: dict[str, str]) -> dict[str, Any]:
    """``data``'s fields as JSON values, in field order; a dimensioned one as value and unit."""
    out: dict[str, Any] = {}
    for f in fields(data):
        v = getattr(data, f.name)
        v = v.tolist() if isinstance(v, np.ndarray) else list(v) if isinstance(v, tuple) else v
        out[f.name] = {"value": v, "unit": units[f.name]} if f.name in units else v
    return out


def _parse_chain(data: dict[str, Any], label: str) -> ChainRobot:
    where = f"robot {label}"
    links_raw = data.get("links")
    if links_raw is not None and not isinstance(links_raw, list):
        raise ModelError(f"{where}: links must be [[links]] tables, got {links_raw!r}")
    if not links_raw:
        raise ModelError(f"{where}: needs at least one [[links]] table (n >= 1), got n = 0")
    links: list[LinkData] = []
    for i, raw in enumerate(links_raw):
        if not isinstance(raw, dict):
            raise ModelError(f"{where}: links[{i}] must be a table")
        name = str(raw.get("name", f"link{i + 1}"))
        lw = f"{where}, link {name!r}"
        for key in ("length", "com_distance", "mass", "inertia"):
            if key not in raw:
                raise ModelError(f"{lw}: missing key {key!r}")
        inertia_raw = raw["inertia"]
        if isinstance(inertia_raw, (int, float)) and not isinstance(inertia_raw, bool):
            izz = _positive(lw, "inertia", inertia_raw)
            inertia = np.diag([izz, izz, izz])
        else:
            inertia = _inertia(lw, inertia_raw)
        links.append(
            LinkData(
                name=name,
                joint=str(raw.get("joint", f"joint{i + 1}")),
                length=_positive(lw, "length", raw["length"]),
                com_distance=_number(lw, "com_distance", raw["com_distance"]),
                gamma=math.radians(_number(lw, "gamma_deg", raw.get("gamma_deg", 0.0))),
                epsilon=math.radians(_number(lw, "epsilon_deg", raw.get("epsilon_deg", 0.0))),
                mass=_positive(lw, "mass", raw["mass"]),
                inertia=inertia,
            )
        )
    joints_raw = data.get("joints")
    if joints_raw is None:
        joints_raw = [{"name": lk.joint, "actuated": i > 0} for i, lk in enumerate(links)]
    if not isinstance(joints_raw, list) or len(joints_raw) != len(links):
        n_j = len(joints_raw) if isinstance(joints_raw, list) else joints_raw
        raise ModelError(f"{where}: needs one [[joints]] table per link ({len(links)}), got {n_j}")
    joints: list[JointData] = []
    seen_ids: dict[int, str] = {}
    for i, raw in enumerate(joints_raw):
        if not isinstance(raw, dict):
            raise ModelError(f"{where}: joints[{i}] must be a table, got {raw!r}")
        name = str(raw.get("name", links[i].joint))
        jw = f"{where}, joint {name!r}"
        lower = math.radians(_number(jw, "lower_deg", raw.get("lower_deg", -360.0)))
        upper = math.radians(_number(jw, "upper_deg", raw.get("upper_deg", 360.0)))
        if lower >= upper:
            raise ModelError(f"{jw}: lower_deg must be below upper_deg, got {lower} >= {upper}")
        friction = _number(jw, "friction", raw.get("friction", 0.0))
        if friction < 0:
            raise ModelError(f"{jw}: friction must be non-negative, got {friction!r}")
        servos = raw.get("servos", 0)
        if not isinstance(servos, int) or isinstance(servos, bool) or servos < 0:
            raise ModelError(f"{jw}: servos must be a non-negative integer, got {servos!r}")
        ids = raw.get("servo_ids", [])
        if not isinstance(ids, list) or not all(
            isinstance(v, int) and not isinstance(v, bool) and 0 <= v <= 253 for v in ids
        ):
            raise ModelError(f"{jw}: servo_ids must be a list of ids 0..253, got {ids!r}")
        for sid in ids:
            if sid in seen_ids:
                raise ModelError(
                    f"{jw}: servo id {sid} is already used by joint {seen_ids[sid]!r}; "
                    "expected every servo id once"
                )
            seen_ids[sid] = name
        actuated = raw.get("actuated", i > 0)
        if not isinstance(actuated, bool):
            raise ModelError(f"{jw}: actuated must be true or false, got {actuated!r}")
        joints.append(
            JointData(
                name=name,
                actuated=actuated,
                lower=lower,
                upper=upper,
                friction=friction,
                servos=servos,
                servo_ids=tuple(ids),
            )
        )
    gravity = _number(where, "gravity", data.get("gravity", 9.81))
    if gravity < 0:
        raise ModelError(f"{where}: gravity must be >= 0, got {gravity!r}")
    bar, gyro = _table(where, data, "bar"), _table(where, data, "gyro")
    bar_position = _vector3(f"{where}, [bar]", "position", bar.get("position", [0.0, 0.0, 0.0]))
    if "friction" in bar:  # documentation of the hands' joint friction; must still be physical
        _nonnegative(f"{where}, [bar]", "friction", bar["friction"], " N·m·s/rad")
    gyro_body = gyro.get("body")
    names = [lk.name for lk in links]
    if gyro_body is not None and gyro_body not in names:
        raise ModelError(
            f"{where}, [gyro]: body {gyro_body!r} is not a link of the robot; expected one of "
            f"{names}"
        )
    resolution = _positive(f"{where}, [gyro]", "resolution_deg_s", gyro.get("resolution_deg_s", 10))
    return ChainRobot(
        name=str(data.get("name", label)),
        description=str(data.get("description", "")),
        gravity=gravity,
        links=tuple(links),
        joints=tuple(joints),
        bar_position=bar_position,
        bar_radius=_positive(f"{where}, [bar]", "radius", bar.get("radius", 0.005)),
        gyro_body=gyro_body,
        gyro_resolution=math.radians(resolution),
        source=label,
    )


def _builtin_text(name: str) -> str:
    return resources.files("bioloid.robots").joinpath(f"data/{name}.toml").read_text("utf-8")


def load_chain_robot(name_or_path: str | Path = "gymnast") -> ChainRobot:
    """Load a planar chain robot: a built-in name (``"gymnast"``) or a TOML file's path.

    Raises
    ------
    ModelError
        Unknown robot name, or data that is not physical (negative mass, bad inertia, n = 0).
    ConfigError
        A file that does not exist or is not valid TOML.
    """
    label = str(name_or_path)
    if isinstance(name_or_path, str) and name_or_path in _BUILTIN_CHAINS:
        data = _read_toml(None, _builtin_text(name_or_path), label)
    elif isinstance(name_or_path, Path) or label.endswith(".toml") or "/" in label:
        data = _read_toml(Path(label), None, label)
    else:
        raise ModelError(
            f"unknown robot {label!r}; expected one of {list(_BUILTIN_CHAINS)} "
            "or the path of a chain TOML file"
        )
    return _parse_chain(data, label)
