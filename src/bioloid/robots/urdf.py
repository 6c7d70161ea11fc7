"""URDF models generated from the robot data (the same bodies as :mod:`bioloid.robots.mjcf`).

URDF has no world options: gravity is the loader's (−z). The robot sits in the same
z-up world as the MJCF: a fixed joint rotates the data frame (y up) by +90° about x.
The gymnast's root link is ``world`` with the ``bar`` fixed to it; the humanoid's root link
is ``torso`` (URDF has no free joint: a floating base is the loader's choice).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np

from bioloid.robots.humanoid import HumanoidRobot, load_humanoid
from bioloid.robots.mjcf import (
    AX12_MAX_TORQUE,
    ComPlacement,
    _com_offsets,
    link_inertia,
)
from bioloid.robots.model import ChainRobot, load_chain_robot
from bioloid.units import RAD_PER_TICK, FloatArray

#: Joint velocity limit written to URDF (rad/s): AX-12 no-load speed ≈ 114 rpm.
AX12_MAX_SPEED = 114 * 2 * math.pi / 60


def _f(*values: float) -> str:
    return " ".join(f"{v:.15g}" for v in values)


def _inertial(
    link: ET.Element, mass: float, com: tuple[float, float, float], t: FloatArray
) -> None:
    inertial = ET.SubElement(link, "inertial")
    ET.SubElement(inertial, "origin", xyz=_f(*com), rpy="0 0 0")
    ET.SubElement(inertial, "mass", value=_f(mass))
    ET.SubElement(
        inertial,
        "inertia",
        ixx=_f(t[0, 0]),
        ixy=_f(t[0, 1]),
        ixz=_f(t[0, 2]),
        iyy=_f(t[1, 1]),
        iyz=_f(t[1, 2]),
        izz=_f(t[2, 2]),
    )


def _geom(
    link: ET.Element,
    kind: str,
    xyz: tuple[float, float, float],
    rpy: tuple[float, float, float],
    **size: str,
) -> None:
    for tag in ("visual", "collision"):
        el = ET.SubElement(link, tag)
        ET.SubElement(el, "origin", xyz=_f(*xyz), rpy=_f(*rpy))
        geo = ET.SubElement(el, "geometry")
        ET.SubElement(geo, kind, attrib=dict(size))


def _to_xml(root: ET.Element) -> str:
    ET.indent(root)
    return '<?xml version="1.0"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def gymnast_urdf(
    robot: ChainRobot | str | None = None, *, com: ComPlacement = "real", friction: bool = True
) -> str:
    """The gymnast on the bar as URDF (links ``world``, ``bar``, ``arms``, ``torso``, ``legs``).

    Parameters
    ----------
    robot
        The chain robot (default: the built-in ``"gymnast"``) or a name/path.
    com
        ``"real"`` (Table 4.1 offsets) or ``"axis"`` (CoGs on the link axes).
    friction
        Write each joint's viscous friction as ``<dynamics damping>``.

    Returns
    -------
    str
        The URDF document. Joint angles are the thesis's coordinates (as in the MJCF).
    """
    if robot is None or isinstance(robot, str):
        robot = load_chain_robot(robot or "gymnast")
    offsets = _com_offsets(robot, com)
    root = ET.Element("robot", name=f"bioloid-{robot.name}")
    ET.SubElement(root, "link", name="world")
    bar = ET.SubElement(root, "link", name="bar")
    _geom(bar, "cylinder", (0, 0, 0), (0, 0, 0), radius=_f(robot.bar_radius), length="0.36")
    fixed = ET.SubElement(root, "joint", name="bar_mount", type="fixed")
    ET.SubElement(fixed, "parent", link="world")
    ET.SubElement(fixed, "child", link="bar")
    ET.SubElement(fixed, "origin", xyz="0 0 0", rpy=_f(math.pi / 2, 0, 0))
    parent = "bar"
    for i, (lk, jt) in enumerate(zip(robot.links, robot.joints, strict=True)):
        link = ET.SubElement(root, "link", name=lk.name)
        along, across = offsets[i]
        _inertial(link, lk.mass, (along, across, 0.0), link_inertia(robot, i))
        _geom(link, "box", (lk.length / 2, 0, 0), (0, 0, 0), size=_f(lk.length, 0.036, 0.08))
        bounded = jt.lower > -2 * math.pi or jt.upper < 2 * math.pi
        joint = ET.SubElement(
            root, "joint", name=jt.name, type="revolute" if bounded else "continuous"
        )
        ET.SubElement(joint, "parent", link=parent)
        ET.SubElement(joint, "child", link=lk.name)
        xyz = (0.0, 0.0, 0.0) if i == 0 else (robot.links[i - 1].length, 0.0, 0.0)
        ET.SubElement(joint, "origin", xyz=_f(*xyz), rpy="0 0 0")
        ET.SubElement(joint, "axis", xyz="0 0 1")
        effort = max(jt.servos, 1) * AX12_MAX_TORQUE if jt.actuated else 0.0
        lim = {"effort": _f(effort), "velocity": _f(AX12_MAX_SPEED)}
        if bounded:
            lim.update(lower=_f(jt.lower), upper=_f(jt.upper))
        ET.SubElement(joint, "limit", attrib=lim)
        ET.SubElement(joint, "dynamics", damping=_f(jt.friction if friction else 0.0), friction="0")
        parent = lk.name
    return _to_xml(root)


def humanoid_urdf(robot: HumanoidRobot | str | None = None) -> str:
    """The 19-block walking humanoid as URDF (root link ``torso``, one revolute joint a servo).

    Joint names are the block names; each joint's origin is the block's position relative to
    its parent (Table 4.3), its axis the table's rotation axis, its limits the servo's 300°
    through its zero and direction (as the MJCF's), its effort 1 N·m.
    """
    if robot is None or isinstance(robot, str):
        robot = load_humanoid(robot or "humanoid")
    root = ET.Element("robot", name=f"bioloid-{robot.name}")
    for b in robot.blocks:
        link = ET.SubElement(root, "link", name=b.name)
        com = robot.com_position(b.name) - b.position
        _inertial(link, b.mass, (float(com[0]), float(com[1]), float(com[2])), b.inertia)
        kids = robot.children(b.name)
        tip = (kids[0].position - b.position) if kids else np.zeros(3)
        length = float(np.linalg.norm(tip))
        if length > 1e-6:
            mid = tuple(float(v) for v in 0.5 * tip)
            d = tip / length
            # rotate the cylinder's z onto the segment
            pitch = math.acos(max(-1.0, min(1.0, float(d[2]))))
            yaw = math.atan2(float(d[1]), float(d[0]))
            _geom(link, "cylinder", mid, (0.0, pitch, yaw), radius="0.012", length=_f(length))  # type: ignore[arg-type]
        else:
            _geom(link, "sphere", (0, 0, 0), (0, 0, 0), radius="0.015")
        if b.parent is None:
            continue
        par = robot.block(b.parent)
        assert b.axis is not None
        joint = ET.SubElement(root, "joint", name=b.name, type="revolute")
        ET.SubElement(joint, "parent", link=b.parent)
        ET.SubElement(joint, "child", link=b.name)
        ET.SubElement(joint, "origin", xyz=_f(*(b.position - par.position)), rpy="0 0 0")
        ET.SubElement(joint, "axis", xyz=_f(*b.axis))
        # the servo's 300° (ticks 0..1023) through its zero and direction
        ends = sorted(b.direction * (t * RAD_PER_TICK - b.zero) for t in (-512, 511))
        ET.SubElement(
            joint,
            "limit",
            lower=_f(ends[0]),
            upper=_f(ends[1]),
            effort=_f(AX12_MAX_TORQUE),
            velocity=_f(AX12_MAX_SPEED),
        )
    return _to_xml(root)
