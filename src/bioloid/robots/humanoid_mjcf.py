"""The walking humanoid as MJCF, generated from ``robots/data/humanoid.toml``.

* One free body (the torso) and one hinge per servo, named after its block, right-handed about
  the block's axis of Table 4.3 (q = 0 is Table 4.3's posture); the hinge's range is the
  servo's 300° mapped through its zero and direction.
* Each hinge has a ``motor`` actuator (N·m, ±1 N·m): the servo model of
  :mod:`bioloid.servo.bank` computes its torque every physics step
  (:class:`bioloid.simulation.humanoid.HumanoidPlant`); nothing here is a position servo. The
  hinge's ``armature`` is the servo's reflected rotor inertia implied by eq. 3.5 (see
  :func:`bioloid.servo.bank.reflected_inertia`), and ``frictionloss`` the gear train's.
* Geometry: each block is a box of its kit size (``box``) at its CoG, except the feet: a box
  of the sole's size with the sole's friction (the foot's box lies inside the sole's
  outline). Every block collides with the floor and with every other block except its
  neighbours (blocks at most two joints apart, excluded pair by pair), so that a fall looks
  like a fall.
* A ``imu`` site on the torso carries a gyro, an accelerometer and a frame quaternion.
* Keyframes: ``stand`` (the ready pose, both soles flat on the floor), ``zero`` (q = 0, on
  its feet), ``prone`` and ``supine`` (lying face down / up with the arms along the body).

Frames as in :mod:`bioloid.robots.mjcf`: the data frame (y up) sits in the world rotated +90°
about x, so the robot faces world +x with its left side towards world +y.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from itertools import combinations

import numpy as np
from numpy.typing import ArrayLike

from bioloid.errors import InputError
from bioloid.robots.humanoid import HumanoidBlock, HumanoidRobot, load_humanoid
from bioloid.robots.mjcf import FRAME_QUAT, _f, _full_inertia, _header, _to_xml, _visual_assets
from bioloid.servo.bank import GEAR_FRICTION, reflected_inertia
from bioloid.units import RAD_PER_TICK, FloatArray

BLOCK_FRICTION = 0.6
"""Coulomb friction of the blocks' plastic (our estimate)."""
CONTACT_TIMECONST = 0.004
"""Contact stiffness as MuJoCo's time constant (s; at least two steps): stiffer than
MuJoCo's 0.02 s default, so that a falling block does not sink a centimetre into the floor."""
FLOOR_FRICTION = 0.5
"""The floor's, below both: MuJoCo takes the larger of a pair, so the sole's and the blocks'
own frictions are the ones that act."""

_FRAME = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
"""Data frame → world: data x → world x, data y → world z, data z → world −y."""


def _rot(axis: tuple[float, float, float], angle: float) -> FloatArray:
    a = np.asarray(axis, dtype=float)
    k = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    out: FloatArray = np.eye(3) + math.sin(angle) * k + (1.0 - math.cos(angle)) * (k @ k)
    return out


def _quat(r: FloatArray) -> tuple[float, float, float, float]:
    """Unit quaternion (w, x, y, z) of a rotation matrix."""
    w = math.sqrt(max(0.0, 1.0 + r[0, 0] + r[1, 1] + r[2, 2])) / 2.0
    x = math.copysign(
        math.sqrt(max(0.0, 1.0 + r[0, 0] - r[1, 1] - r[2, 2])) / 2.0, r[2, 1] - r[1, 2]
    )
    y = math.copysign(
        math.sqrt(max(0.0, 1.0 - r[0, 0] + r[1, 1] - r[2, 2])) / 2.0, r[0, 2] - r[2, 0]
    )
    z = math.copysign(
        math.sqrt(max(0.0, 1.0 - r[0, 0] - r[1, 1] + r[2, 2])) / 2.0, r[1, 0] - r[0, 1]
    )
    n = math.sqrt(w * w + x * x + y * y + z * z)
    return (w / n, x / n, y / n, z / n)


@dataclass(frozen=True)
class Pose:
    """Every block's rotation and origin in the torso frame for joint angles ``q`` (id order)."""

    rotation: dict[str, FloatArray]
    origin: dict[str, FloatArray]


def forward_kinematics(robot: HumanoidRobot, q: ArrayLike) -> Pose:
    """The blocks' frames in the torso frame for joint angles ``q`` (rad, servo-id order)."""
    qa = np.asarray(q, dtype=float)
    ids = robot.servo_ids
    if qa.shape != (len(ids),):
        raise InputError(f"q must have {len(ids)} entries (ids in order), got shape {qa.shape}")
    angle = {robot.by_id(i).name: float(v) for i, v in zip(ids, qa, strict=True)}
    rot: dict[str, FloatArray] = {}
    org: dict[str, FloatArray] = {}
    for b in robot.blocks:
        if b.parent is None:
            rot[b.name], org[b.name] = np.eye(3), b.position.copy()
            continue
        par = robot.block(b.parent)
        assert b.axis is not None
        org[b.name] = org[par.name] + rot[par.name] @ (b.position - par.position)
        rot[b.name] = rot[par.name] @ _rot(b.axis, angle.get(b.name, 0.0))
    return Pose(rot, org)


def _sole_centre(robot: HumanoidRobot, foot: str) -> FloatArray:
    s = robot.sole
    out: FloatArray = robot.block(foot).position + np.array(
        [s.x_offset, -s.drop + s.thickness / 2, 0.0]
    )
    return out


def _box_centre(b: HumanoidBlock) -> FloatArray:
    return b.com if b.box_centre is None else b.box_centre


def _corners(centre: FloatArray, half: FloatArray) -> FloatArray:
    signs = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], dtype=float)
    return np.asarray(centre + signs * half)


def _geom_points(robot: HumanoidRobot, pose: Pose) -> FloatArray:
    """Corners of every collision box (torso frame)."""
    pts = []
    for b in robot.blocks:
        if not b.name.endswith("foot"):
            local = _corners(_box_centre(b) - b.position, b.box / 2)
            pts.append(pose.origin[b.name] + local @ pose.rotation[b.name].T)
        else:
            s = robot.sole
            half = np.array([s.length / 2, s.thickness / 2, s.width / 2])
            local = _corners(_sole_centre(robot, b.name) - b.position, half)
            pts.append(pose.origin[b.name] + local @ pose.rotation[b.name].T)
    return np.vstack(pts)


def _project_so3(m: FloatArray) -> FloatArray:
    u, _, vt = np.linalg.svd(m)
    r = u @ vt
    if np.linalg.det(r) < 0:
        u[:, -1] *= -1
        r = u @ vt
    return np.asarray(r)


def placement(
    robot: HumanoidRobot, q: ArrayLike, lying: str | None = None, clearance: float = 0.0
) -> FloatArray:
    """``qpos`` (free joint and hinges) of the robot at ``q`` resting on the floor.

    ``lying=None``: on its feet, the torso turned so that the mean sole is level and the
    soles' lowest corner touches the floor (+ ``clearance``), the feet's midpoint over the
    world origin. ``"prone"`` / ``"supine"``: the torso pitched ±90° (face down / up), its
    lowest point at ``clearance`` over the floor.
    """
    qa = np.asarray(q, dtype=float)
    pose = forward_kinematics(robot, qa)
    if lying is None:
        soles = [pose.rotation[f] for f in ("left_foot", "right_foot")]
        r_body = _project_so3(0.5 * (soles[0] + soles[1])).T  # torso in a level-sole frame
        pts = []
        for f in ("left_foot", "right_foot"):
            s = robot.sole
            half = np.array([s.length / 2, s.thickness / 2, s.width / 2])
            local = _corners(_sole_centre(robot, f) - robot.block(f).position, half)
            pts.append(pose.origin[f] + local @ pose.rotation[f].T)
        pts_a = np.vstack(pts)
        mid = 0.5 * (pose.origin["left_foot"] + pose.origin["right_foot"])
    elif lying in ("prone", "supine"):
        r_body = _rot((0.0, 0.0, 1.0), -math.pi / 2 if lying == "prone" else math.pi / 2)
        pts_a = _geom_points(robot, pose)
        mid = pose.origin["torso"] + np.array([0.0, -0.12, 0.0])
    else:
        raise InputError(f"lying must be None, 'prone' or 'supine', got {lying!r}")
    r_world = _FRAME @ r_body
    w = pts_a @ r_world.T
    m = r_world @ mid
    pos = np.array([-m[0], -m[1], -float(w[:, 2].min()) + clearance])
    return np.concatenate([pos, _quat(r_world), qa[hinge_order(robot)]])


def hinge_order(robot: HumanoidRobot) -> list[int]:
    """Index into id-ordered arrays for each hinge of the MJCF, in the model's (tree) order."""
    ids = robot.servo_ids
    return [ids.index(int(b.servo_id or 0)) for b in robot.blocks if b.parent is not None]


def _excluded_pairs(robot: HumanoidRobot) -> list[tuple[str, str]]:
    """Blocks at most two joints apart (parent, grandparent, sibling)."""
    up = {b.name: b.parent for b in robot.blocks}

    def ancestors(n: str) -> list[str]:
        out = [n]
        while up[out[-1]] is not None:
            out.append(str(up[out[-1]]))
        return out

    pairs = []
    for a, b in combinations([bl.name for bl in robot.blocks], 2):
        pa, pb = ancestors(a), ancestors(b)
        common = next(x for x in pa if x in pb)
        if pa.index(common) + pb.index(common) <= 2:
            pairs.append((a, b))
    return pairs


def _lying_q(robot: HumanoidRobot) -> FloatArray:
    """q = 0 with the arms of the ready pose (along the body)."""
    q = np.zeros(len(robot.servo_ids))
    ready = robot.ready_q
    for k, sid in enumerate(robot.servo_ids):
        if "arm" in robot.by_id(sid).name or "shoulder" in robot.by_id(sid).name:
            q[k] = ready[k]
    return q


def humanoid_mjcf(robot: HumanoidRobot | str | None = None, *, timestep: float = 1e-3) -> str:
    """The 19-block walking humanoid on a floor, as MJCF (see the module docstring).

    Parameters
    ----------
    robot
        The humanoid (default: the built-in ``"humanoid"``), or a TOML path.
    timestep
        MuJoCo's time step (s).

    Returns
    -------
    str
        The MJCF document: free joint ``root`` on ``torso``, hinges and motors named after the
        blocks (servo-id order), site ``imu`` with sensors ``gyro``, ``accel`` and ``quat``,
        camera ``front``, keyframes ``stand``, ``zero``, ``prone``, ``supine``.
    """
    if robot is None or isinstance(robot, str):
        robot = load_humanoid(robot or "humanoid")
    root = _header(f"bioloid-{robot.name}", timestep, "implicitfast")
    ET.SubElement(
        root,
        "option",
        timestep=_f(timestep),
        integrator="implicitfast",
        gravity=_f(0.0, 0.0, -robot.gravity),
    )
    _visual_assets(root)
    default = ET.SubElement(root, "default")
    ET.SubElement(
        default,
        "geom",
        contype="1",
        conaffinity="1",
        density="0",
        condim="3",
        friction=_f(BLOCK_FRICTION, 0.005, 0.0001),
        solref=_f(max(CONTACT_TIMECONST, 2.0 * timestep), 1.0),
    )
    arm = reflected_inertia()
    ET.SubElement(default, "joint", armature=_f(arm), frictionloss=_f(GEAR_FRICTION))
    world = ET.SubElement(root, "worldbody")
    ET.SubElement(world, "light", name="key", pos="0.5 -1.5 2", dir="-0.3 1 -1", directional="true")
    ET.SubElement(
        world, "geom", name="floor", type="plane", size="3 3 0.05", material="grid",
        friction=_f(FLOOR_FRICTION, 0.005, 0.0001),
    )  # fmt: skip
    ET.SubElement(
        world, "camera", name="front", pos="0.9 -0.9 0.35", xyaxes="0.707 0.707 0 -0.2 0.2 0.96"
    )
    lo, hi = -512 * RAD_PER_TICK, 511 * RAD_PER_TICK
    bodies: dict[str, ET.Element] = {}
    for b in robot.blocks:
        if b.parent is None:
            el = ET.SubElement(world, "body", name=b.name, pos="0 0 0.3", quat=_f(*FRAME_QUAT))
            ET.SubElement(el, "freejoint", name="root")
            ET.SubElement(el, "site", name="imu", pos="-0.01 0.02 0", size="0.01")
        else:
            par = robot.block(b.parent)
            el = ET.SubElement(
                bodies[b.parent], "body", name=b.name, pos=_f(*(b.position - par.position))
            )
            assert b.axis is not None
            ends = sorted(b.direction * (v - b.zero) for v in (lo, hi))
            ET.SubElement(el, "joint", name=b.name, type="hinge", axis=_f(*b.axis), range=_f(*ends))
        if not b.name.endswith("foot"):
            mat = "body" if b.servo_id is None else "servo"
            centre = _box_centre(b) - b.position
            ET.SubElement(
                el, "geom", name=f"{b.name}_box", type="box", pos=_f(*centre),
                size=_f(*(b.box / 2)), material=mat,
            )  # fmt: skip
        else:
            s = robot.sole
            ET.SubElement(
                el, "geom", name=f"{b.name}_sole", type="box",
                pos=_f(*(_sole_centre(robot, b.name) - b.position)),
                size=_f(s.length / 2, s.thickness / 2, s.width / 2),
                friction=_f(s.friction, 0.005, 0.0001), material="body",
            )  # fmt: skip
        ET.SubElement(
            el, "inertial", pos=_f(*(b.com - b.position)), mass=_f(b.mass),
            fullinertia=_full_inertia(b.inertia),
        )  # fmt: skip
        bodies[b.name] = el
    contact = ET.SubElement(root, "contact")
    for a, c in _excluded_pairs(robot):
        ET.SubElement(contact, "exclude", body1=a, body2=c)
    act = ET.SubElement(root, "actuator")
    for b in robot.servo_blocks:
        ET.SubElement(
            act, "motor", name=b.name, joint=b.name, gear="1", ctrlrange="-1 1",
            ctrllimited="true",
        )  # fmt: skip
    sensor = ET.SubElement(root, "sensor")
    ET.SubElement(sensor, "gyro", name="gyro", site="imu")
    ET.SubElement(sensor, "accelerometer", name="accel", site="imu")
    ET.SubElement(sensor, "framequat", name="quat", objtype="site", objname="imu")
    key = ET.SubElement(root, "keyframe")
    keys = {
        "stand": placement(robot, robot.ready_q),
        "zero": placement(robot, np.zeros(len(robot.servo_ids))),
        "prone": placement(robot, _lying_q(robot), "prone", 0.001),
        "supine": placement(robot, _lying_q(robot), "supine", 0.001),
    }
    for name, qpos in keys.items():
        ET.SubElement(key, "key", name=name, qpos=_f(*qpos))
    return _to_xml(root)
