"""Closed-form kinematics of the kit's 6-DOF leg: hip yaw, hip roll, hip pitch, knee, ankle
pitch, ankle roll.

Everything is read from the robot data (``robots/data/humanoid.toml``, Table 4.3): the joint
origins at q = 0, the axes, and the sole (its underside ``drop`` below the ankle axes,
``x_offset`` forward). The joint angles are the data's (the MuJoCo hinges'): right-handed
about the block's axis, 0 in Table 4.3's posture; the servo's ticks follow from
:meth:`bioloid.robots.humanoid.HumanoidRobot.q_to_ticks`, which carries the kit's ±45° hip-yaw
mounting (``zero_deg`` of the groins) and every direction sign. Nothing here depends on them.

Frames. The *body frame* is the torso's, turned z-up: x forward, y to the robot's left, z up
(data x → x, data y → z, data z → −y, as the MJCF places the torso in the world). A foot's pose
is that of its *sole point* (the centre of the sole's underside) and its frame (x forward along
the sole, z up out of it, identity when the sole is flat and faces forward), relative to the
leg's *hip origin*: the fixed point where the hip-yaw axis meets the hip-roll axis.

The chain's structure makes the inverse closed-form (checked when the data are read): the
yaw axis meets the roll axis, the roll axis meets the pitch axis ``a`` metres ahead of the yaw
axis (17 mm on the kit), the three pitch axes are parallel with the hip, knee and ankle in one
plane, and the ankle's roll axis meets its pitch axis. The pitch axis ``n`` is then orthogonal
to the hip's roll axis ``u``, to the foot's roll axis and to the vector from the ankle to the
hip origin ``d``; ``u`` is horizontal in the torso, so ``u · (d × foot x) = 0`` gives the hip
yaw in closed form, and the rest follows from ``n`` and a planar two-link leg (thigh and shank
of 77.0 mm each on the kit, whose q = 0 has the knee 22.5° behind the straight leg).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from bioloid.errors import InputError, ModelError
from bioloid.robots.humanoid import HumanoidBlock, HumanoidRobot, load_humanoid
from bioloid.units import RAD_PER_TICK, FloatArray

Side = Literal["left", "right"]
Knee = Literal["forward", "backward"]

LEG_JOINTS = ("hip_yaw", "hip_roll", "hip_pitch", "knee", "ankle_pitch", "ankle_roll")
"""The leg's joints in chain order (the order of every six-vector here)."""

_BLOCKS = ("groin", "hip", "upper_leg", "lower_leg", "ankle", "foot")
_AXES = ((0.0, 1.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, 1.0), (0.0, 0.0, 1.0), (0.0, 0.0, 1.0),
         (1.0, 0.0, 0.0))  # fmt: skip
_DATA_TO_BODY = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
"""Data frame (y up, z right) → body frame (z up, y left)."""
_TOL = 1e-9


def _rot(axis: tuple[float, float, float], angle: float) -> FloatArray:
    c, s = math.cos(angle), math.sin(angle)
    if axis[0]:
        return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
    if axis[1]:
        return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rpy_matrix(roll: float, pitch: float, yaw: float) -> FloatArray:
    """Rotation ``Rz(yaw)·Ry(pitch)·Rx(roll)`` (rad) in a z-up frame."""
    z, y, x = (0.0, 0.0, 1.0), (0.0, 1.0, 0.0), (1.0, 0.0, 0.0)
    out: FloatArray = _rot(z, yaw) @ _rot(y, pitch) @ _rot(x, roll)
    return out


def _cross(a: FloatArray, b: FloatArray) -> FloatArray:
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@dataclass(frozen=True)
class FootPose:
    """A foot's sole point and frame relative to its leg's hip origin, in body axes.

    Attributes
    ----------
    position
        The sole point (centre of the sole's underside) minus the hip origin (m, x forward,
        y left, z up).
    rotation
        The foot frame in body axes (identity: sole flat, toes forward).
    """

    position: FloatArray
    rotation: FloatArray

    @classmethod
    def from_rpy(
        cls, position: ArrayLike, yaw: float = 0.0, pitch: float = 0.0, roll: float = 0.0
    ) -> FootPose:
        """The pose: sole point ``position`` (m), orientation ``Rz(yaw)·Ry(pitch)·Rx(roll)``."""
        p = np.asarray(position, dtype=float)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise InputError(f"foot position must be 3 finite numbers (m), got {p.tolist()!r}")
        for name, v in (("yaw", yaw), ("pitch", pitch), ("roll", roll)):
            if not math.isfinite(v):
                raise InputError(f"foot {name} must be finite (rad), got {v!r}")
        return cls(p.copy(), rpy_matrix(roll, pitch, yaw))

    @property
    def rpy(self) -> tuple[float, float, float]:
        """(roll, pitch, yaw) of ``rotation`` (rad), the inverse of :meth:`from_rpy`."""
        r = self.rotation
        pitch = math.asin(max(-1.0, min(1.0, -r[2, 0])))
        return (math.atan2(r[2, 1], r[2, 2]), pitch, math.atan2(r[1, 0], r[0, 0]))


class LegKinematics:
    """Forward and closed-form inverse kinematics of one leg, from the robot data.

    Parameters
    ----------
    side
        ``"left"`` or ``"right"``.
    robot
        The humanoid (default: the built-in one).

    Raises
    ------
    ModelError
        A leg whose axes do not meet as the closed form needs (see the module docstring).
    """

    def __init__(self, side: Side, robot: HumanoidRobot | None = None) -> None:
        if side not in ("left", "right"):
            raise InputError(f"side must be 'left' or 'right', got {side!r}")
        self.side: Side = side
        self.robot = robot if robot is not None else load_humanoid()
        blocks = [self.robot.block(f"{side}_{b}") for b in _BLOCKS]
        for b, axis in zip(blocks, _AXES, strict=True):
            if b.axis != axis:
                raise ModelError(f"{b.name}: the leg IK needs axis {axis}, the data give {b.axis}")
        self._blocks = blocks
        self._root = self.robot.block(str(blocks[0].parent)).position.copy()
        self.servo_ids: tuple[int, ...] = tuple(int(b.servo_id or 0) for b in blocks)
        """The servo ids of the six joints, in chain order."""
        groin, hip, upper, lower, ankle, foot = (b.position for b in blocks)
        self._check(abs(hip[2] - groin[2]), "the hip-roll axis must meet the hip-yaw axis")
        self._check(abs(upper[1] - hip[1]) + abs(upper[2] - hip[2]), "hip roll ∩ hip pitch")
        self._check(abs(lower[2] - upper[2]) + abs(ankle[2] - upper[2]), "a planar pitch chain")
        self._check(abs(foot[1] - ankle[1]) + abs(foot[2] - ankle[2]), "ankle roll ∩ pitch")
        self._origin = np.array([groin[0], hip[1], groin[2]])  # data frame
        self._a = float(upper[0] - groin[0])
        self._thigh = (lower - upper)[:2].copy()
        self._shank = (ankle - lower)[:2].copy()
        sole = self.robot.sole
        self._sole = np.array([sole.x_offset, -sole.drop, 0.0])  # in the foot frame (data)
        self._ankle_in_foot = ankle - foot  # along the foot's x
        t, s = self._thigh, self._shank
        self._alpha = float(t @ s)
        self._beta = float(t[0] * s[1] - t[1] * s[0])
        lt, ls = float(np.hypot(*t)), float(np.hypot(*s))
        self.thigh_length, self.shank_length = lt, ls
        self.reach: tuple[float, float] = (abs(lt - ls), lt + ls)
        """Shortest and longest hip-pitch-to-ankle distance (m)."""
        self.straight_knee = -math.atan2(self._beta, self._alpha)
        """The knee angle (rad) at which the leg is straight (−22.5° on the kit)."""
        lo, hi = -512 * RAD_PER_TICK, 511 * RAD_PER_TICK
        self.limits = np.array(
            [sorted(b.direction * (v - b.zero) for v in (lo, hi)) for b in blocks]
        )
        """Each joint's range (rad, rows in chain order): the servo's 300° through its zero."""

    @property
    def blocks(self) -> tuple[HumanoidBlock, ...]:
        """The leg's six blocks (groin, hip, upper leg, lower leg, ankle, foot)."""
        return tuple(self._blocks)

    @staticmethod
    def _check(err: float, what: str) -> None:
        if err > 1e-12:
            raise ModelError(f"the leg's closed-form IK needs {what} (off by {err:.3g} m)")

    @property
    def hip_origin(self) -> FloatArray:
        """The hip origin (where hip yaw meets hip roll) in the body frame from the torso (m)."""
        out: FloatArray = _DATA_TO_BODY @ self._origin
        return out

    def _chain(self, q: FloatArray) -> list[tuple[FloatArray, FloatArray]]:
        """(rotation, origin) of the six blocks in the data frame."""
        out: list[tuple[FloatArray, FloatArray]] = []
        rot, org, prev = np.eye(3), self._root.copy(), self._root
        for b, axis, angle in zip(self._blocks, _AXES, q, strict=True):
            org = org + rot @ (b.position - prev)
            rot = rot @ _rot(axis, float(angle))
            prev = b.position
            out.append((rot, org))
        return out

    def forward(self, q: ArrayLike) -> FootPose:
        """The foot's pose for the leg's six joint angles ``q`` (rad, chain order)."""
        qa = np.asarray(q, dtype=float)
        if qa.shape != (6,) or not np.all(np.isfinite(qa)):
            raise InputError(f"q must be 6 finite joint angles (rad), got {qa.tolist()!r}")
        rot, org = self._chain(qa)[-1]
        sole = org + rot @ self._sole - self._origin
        return FootPose(_DATA_TO_BODY @ sole, _DATA_TO_BODY @ rot @ _DATA_TO_BODY.T)

    def block_frames(self, q: ArrayLike) -> dict[str, tuple[FloatArray, FloatArray]]:
        """Each leg block's (rotation, origin) in the body frame from the torso origin (m)."""
        qa = np.asarray(q, dtype=float)
        frames = self._chain(qa)
        c = _DATA_TO_BODY
        return {
            b.name: (c @ r @ c.T, c @ o) for b, (r, o) in zip(self._blocks, frames, strict=True)
        }

    def inverse(
        self, pose: FootPose, *, knee: Knee = "forward", check_limits: bool = True
    ) -> FloatArray:
        """The six joint angles (rad, chain order) that put the foot at ``pose``.

        Parameters
        ----------
        pose
            The foot's pose relative to the hip origin (:class:`FootPose`).
        knee
            ``"forward"``: the knee bent forward of the hip–ankle line (the walking branch, the
            ready pose's); ``"backward"``: the other branch (q = 0 of Table 4.3 is on it).
        check_limits
            Raise when a joint would leave its servo's range.

        Raises
        ------
        InputError
            An unreachable pose (naming the hip–ankle distance and the leg's reach), a
            degenerate one (the leg horizontal), or a joint out of its range.
        """
        if knee not in ("forward", "backward"):
            raise InputError(f"knee must be 'forward' or 'backward', got {knee!r}")
        c = _DATA_TO_BODY
        rf = c.T @ np.asarray(pose.rotation, dtype=float) @ c
        if float(np.abs(rf.T @ rf - np.eye(3)).max()) > 1e-9 or np.linalg.det(rf) < 0:
            raise InputError("foot rotation must be a rotation matrix")
        sole = c.T @ np.asarray(pose.position, dtype=float) + self._origin
        ankle = sole - rf @ self._sole + rf @ self._ankle_in_foot
        fx = rf[:, 0]
        d = self._origin - ankle
        w = _cross(d, fx)
        if math.hypot(w[0], w[2]) < _TOL * max(1.0, float(np.linalg.norm(d))):
            raise InputError(
                f"foot pose is degenerate for the leg (the ankle-to-hip line {d.tolist()} lies "
                "along the foot's roll axis)"
            )
        yaw = math.atan2(w[0], w[2])
        if math.cos(yaw) < 0:  # the branch with |hip yaw| <= 90°
            yaw = _wrap(yaw + math.pi)
        u = np.array([math.cos(yaw), 0.0, -math.sin(yaw)])
        r_yaw = _rot(_AXES[0], yaw)
        hip = self._origin + self._a * u
        v_world = ankle - hip
        dist = float(np.linalg.norm(v_world))
        lo, hi = self.reach
        if not lo - _TOL <= dist <= hi + _TOL:
            raise InputError(
                f"foot pose out of reach: the ankle is {dist:.4f} m from the hip pitch axis, "
                f"the {self.side} leg reaches {lo:.4f}..{hi:.4f} m"
            )
        n = _cross(u, d)
        n /= np.linalg.norm(n)
        if n @ (r_yaw @ np.array([0.0, 0.0, 1.0])) < 0:
            n = -n
        nl = r_yaw.T @ n
        roll = math.atan2(-nl[1], nl[2])
        nf = rf.T @ n
        ankle_roll = math.atan2(nf[1], nf[2])
        r1 = r_yaw @ _rot(_AXES[1], roll)
        m = r1.T @ rf @ _rot(_AXES[5], -ankle_roll)
        theta = math.atan2(m[1, 0], m[0, 0])
        v = r1.T @ v_world
        ls2 = float(self._thigh @ self._thigh + self._shank @ self._shank)
        cosine = (dist * dist - ls2) / 2.0 / math.hypot(self._alpha, self._beta)
        spread = math.acos(max(-1.0, min(1.0, cosine)))
        gamma = math.atan2(self._beta, self._alpha)
        knee_q = -gamma - spread if knee == "forward" else -gamma + spread
        shank = _rot(_AXES[3], knee_q)[:2, :2] @ self._shank
        leg = self._thigh + shank
        pitch = math.atan2(v[1], v[0]) - math.atan2(leg[1], leg[0])
        q = np.array([yaw, roll, _wrap(pitch), _wrap(knee_q), 0.0, ankle_roll])
        q[4] = _wrap(theta - q[2] - q[3])
        if check_limits:
            for k, name in enumerate(LEG_JOINTS):
                a, b = self.limits[k]
                if not a - _TOL <= q[k] <= b + _TOL:
                    raise InputError(
                        f"{self.side} {name} would be {math.degrees(q[k]):.1f}°, outside its "
                        f"servo's range {math.degrees(a):.1f}..{math.degrees(b):.1f}°"
                    )
        return q


@dataclass(frozen=True)
class Legs:
    """Both legs' kinematics and the map from their six-vectors to the servo-id order."""

    left: LegKinematics
    right: LegKinematics

    @classmethod
    def of(cls, robot: HumanoidRobot | None = None) -> Legs:
        """Both legs of ``robot`` (default: the built-in humanoid)."""
        r = robot if robot is not None else load_humanoid()
        return cls(LegKinematics("left", r), LegKinematics("right", r))

    def leg(self, side: Side) -> LegKinematics:
        """The ``"left"`` or ``"right"`` leg."""
        if side not in ("left", "right"):
            raise InputError(f"side must be 'left' or 'right', got {side!r}")
        return self.left if side == "left" else self.right

    def joint_vector(self, base: ArrayLike, left: ArrayLike, right: ArrayLike) -> FloatArray:
        """``base`` (18 joint angles, servo-id order) with the legs' angles put in."""
        out = np.array(base, dtype=float)
        ids = self.left.robot.servo_ids
        if out.shape != (len(ids),):
            raise InputError(f"base must have {len(ids)} joint angles, got shape {out.shape}")
        for leg, q in ((self.left, left), (self.right, right)):
            qa = np.asarray(q, dtype=float)
            for sid, v in zip(leg.servo_ids, qa, strict=True):
                out[ids.index(sid)] = v
        return out
