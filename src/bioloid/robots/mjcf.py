"""MJCF (MuJoCo XML) models generated from the robot data, never retyped.

Frames. MuJoCo's world is z-up. Each robot is built in its own data frame (the thesis's:
y up, z along the bar for the gymnast, z lateral for the humanoid) inside a body rotated by
+90° about x, so that data x → world x, data y → world z, data z → world −y. Gravity is
the world's −z, i.e. the data frame's −y, as in the thesis.

The gymnast's hinge angles are the thesis's joint coordinates exactly: ``qpos[0] = q1``
(the arms' absolute angle from +x), ``qpos[1] = q2``, ``qpos[2] = q3``; at ``qpos = 0`` the
chain lies along +x, the handstand is ``qpos = (π/2, 0, 0)`` (the ``handstand`` keyframe).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from typing import Literal

import numpy as np

from bioloid.errors import InputError
from bioloid.robots.humanoid import HumanoidRobot
from bioloid.robots.model import ChainRobot, load_chain_robot
from bioloid.units import FloatArray

ComPlacement = Literal["real", "axis"]

#: Stall torque of one AX-12 used by the models (N·m); §6.4: "maximum allowed torque 1.0 N·m".
AX12_MAX_TORQUE = 1.0
#: Rotation of the data frame in the world: +90° about x (data y up → world z up).
FRAME_QUAT = (math.cos(math.pi / 4), math.sin(math.pi / 4), 0.0, 0.0)
#: Block frame of Table 4.2 (y along the link, z along the bar) → link frame (x along the link).
_BLOCK_TO_LINK = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])


def _f(*values: float) -> str:
    return " ".join(f"{v:.15g}" for v in values)


def _z_cylinder(parent: ET.Element, name: str, half: float, size: str, material: str) -> None:
    """A cylinder geom of radius ``size`` along the body's z axis, from −``half`` to ``half``."""
    ET.SubElement(
        parent,
        "geom",
        name=name,
        type="cylinder",
        fromto=_f(0, 0, -half, 0, 0, half),
        size=size,
        material=material,
    )


def _full_inertia(t: FloatArray) -> str:
    return _f(t[0, 0], t[1, 1], t[2, 2], t[0, 1], t[0, 2], t[1, 2])


def link_inertia(robot: ChainRobot, i: int) -> FloatArray:
    """Link ``i``'s inertia tensor about its CoG in the link frame (x along the link), kg·m².

    Table 4.2 gives it in the block frame (y along the link in the handstand, z along the
    bar); the rotation about z keeps the planar moment ``inertia[2, 2]``.
    """
    return np.asarray(_BLOCK_TO_LINK @ robot.links[i].inertia @ _BLOCK_TO_LINK.T)


def _com_offsets(robot: ChainRobot, com: ComPlacement) -> list[tuple[float, float]]:
    if com not in ("real", "axis"):
        raise InputError(f"com must be 'real' or 'axis', got {com!r}")
    if com == "real":
        return [(lk.com_along, lk.com_across) for lk in robot.links]
    return [(lk.com_distance, 0.0) for lk in robot.links]


def _header(model: str, timestep: float, integrator: str) -> ET.Element:
    if not (math.isfinite(timestep) and timestep > 0):
        raise InputError(f"timestep must be a positive number of seconds, got {timestep!r}")
    if integrator not in ("RK4", "Euler", "implicit", "implicitfast"):
        raise InputError(
            f"integrator must be RK4, Euler, implicit or implicitfast, got {integrator!r}"
        )
    root = ET.Element("mujoco", model=model)
    ET.SubElement(root, "compiler", angle="radian", autolimits="true")
    return root


#: The scene's textures and materials, in the order they are written (tag, attributes).
_ASSETS: tuple[tuple[str, dict[str, str]], ...] = (
    ("texture", {"name": "grid", "type": "2d", "builtin": "checker", "width": "512",
                 "height": "512", "rgb1": "0.85 0.87 0.9", "rgb2": "0.72 0.75 0.8"}),
    ("material", {"name": "grid", "texture": "grid", "texrepeat": "8 8", "reflectance": "0.1"}),
    ("texture", {"name": "sky", "type": "skybox", "builtin": "gradient",
                 "rgb1": "0.95 0.96 0.98", "rgb2": "0.6 0.7 0.8", "width": "256",
                 "height": "256"}),
    ("material", {"name": "servo", "rgba": "0.15 0.15 0.17 1"}),
    ("material", {"name": "body", "rgba": "0.85 0.55 0.15 1"}),
    ("material", {"name": "bar", "rgba": "0.7 0.7 0.72 1", "reflectance": "0.3"}),
    ("material", {"name": "com", "rgba": "0.1 0.4 0.9 1"}),
)  # fmt: skip


def _visual_assets(root: ET.Element) -> None:
    vis = ET.SubElement(root, "visual")
    ET.SubElement(vis, "headlight", ambient="0.4 0.4 0.4", diffuse="0.6 0.6 0.6")
    ET.SubElement(vis, "global", offwidth="1280", offheight="720")
    asset = ET.SubElement(root, "asset")
    for tag, attrs in _ASSETS:
        ET.SubElement(asset, tag, attrs)


def _look_at(
    height: float, distance: float, azimuth: float = 25.0, elevation: float = 12.0
) -> dict[str, str]:
    """Camera attributes looking at (0, 0, height) from ``distance`` m, angles in degrees.

    Azimuth 0 looks along +y (the bar seen end-on, the thesis's side view of Fig. 4.2).
    """
    az, el = math.radians(azimuth), math.radians(elevation)
    fwd = np.array([-math.sin(az) * math.cos(el), math.cos(az) * math.cos(el), -math.sin(el)])
    pos = np.array([0.0, 0.0, height]) - distance * fwd
    right = np.cross(fwd, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    return {"pos": _f(*pos), "xyaxes": _f(*right, *up), "fovy": "45"}


def _to_xml(root: ET.Element) -> str:
    ET.indent(root)
    return ET.tostring(root, encoding="unicode") + "\n"


def gymnast_mjcf(
    robot: ChainRobot | str | None = None,
    *,
    com: ComPlacement = "real",
    friction: bool = True,
    limits: bool = True,
    timestep: float = 1e-3,
    integrator: str = "RK4",
) -> str:
    """The gymnast on the high bar as MJCF.

    Parameters
    ----------
    robot
        The chain robot (default: the built-in ``"gymnast"``), or a name/path for
        :func:`bioloid.robots.load_chain_robot`.
    com
        ``"real"``: CoGs with the γ offsets of Table 4.1 (the simulator of chapter 4);
        ``"axis"``: CoGs on the link axes at ``com_distance`` (the model of chapter 5).
    friction
        Viscous friction of each joint from the data (the hand-bar 0.3 N·m·s/rad of §4.2) as
        MuJoCo joint damping; ``False`` sets every damping to zero.
    limits
        Joint limits of §4.1 (shoulders ±150°, hips −11.7°…150°); the hands are unlimited.
    timestep, integrator
        MuJoCo's ``option`` values (RK4 keeps the joint damping explicit, like the planar chain).

    Returns
    -------
    str
        The MJCF document: bodies ``arms``, ``torso``, ``legs``; hinges ``hands`` (passive),
        ``shoulders``, ``hips``; motors of the actuated joints with ``ctrlrange`` ± servos ×
        1 N·m; a ``gyro`` site and sensor on the torso; cameras ``side`` (fixed) and
        ``track``; keyframe ``handstand``.
    """
    if robot is None or isinstance(robot, str):
        robot = load_chain_robot(robot or "gymnast")
    offsets = _com_offsets(robot, com)
    root = _header(f"bioloid-{robot.name}", timestep, integrator)
    ET.SubElement(
        root,
        "option",
        timestep=_f(timestep),
        integrator=integrator,
        gravity=_f(0.0, 0.0, -robot.gravity),
    )
    _visual_assets(root)
    default = ET.SubElement(root, "default")
    ET.SubElement(default, "geom", contype="0", conaffinity="0", density="0")
    world = ET.SubElement(root, "worldbody")
    ET.SubElement(world, "light", name="key", pos="0.5 -1.5 2", dir="-0.3 1 -1", directional="true")
    reach = float(sum(lk.length for lk in robot.links))
    ET.SubElement(
        world,
        "geom",
        name="floor",
        type="plane",
        size=_f(2, 2, 0.05),
        pos=_f(0, 0, -reach - 0.15),
        material="grid",
    )
    ET.SubElement(world, "camera", name="side", attrib=_look_at(0.0, 3.0 * reach + 0.1))
    frame = ET.SubElement(world, "body", name="bar_frame", pos=_f(0, 0, 0), quat=_f(*FRAME_QUAT))
    half = 0.18
    _z_cylinder(frame, "bar", half, _f(robot.bar_radius), "bar")
    for side in (-1.0, 1.0):
        ET.SubElement(
            frame,
            "geom",
            name=f"post_{'l' if side < 0 else 'r'}",
            type="cylinder",
            fromto=_f(0, 0, side * half, 0, -reach - 0.15, side * half),
            size="0.008",
            material="bar",
        )
    parent = frame
    width = 0.04
    for i, (lk, jt) in enumerate(zip(robot.links, robot.joints, strict=True)):
        pos = (0.0, 0.0, 0.0) if i == 0 else (robot.links[i - 1].length, 0.0, 0.0)
        body = ET.SubElement(parent, "body", name=lk.name, pos=_f(*pos))
        jattr = {
            "name": jt.name,
            "type": "hinge",
            "axis": "0 0 1",
            "damping": _f(jt.friction if friction else 0.0),
        }
        bounded = limits and (jt.lower > -2 * math.pi or jt.upper < 2 * math.pi)
        if bounded:
            jattr["range"] = _f(jt.lower, jt.upper)
            jattr["limited"] = "true"
        else:
            jattr["limited"] = "false"
        ET.SubElement(body, "joint", attrib=jattr)
        along, across = offsets[i]
        ET.SubElement(
            body,
            "inertial",
            pos=_f(along, across, 0.0),
            mass=_f(lk.mass),
            fullinertia=_full_inertia(link_inertia(robot, i)),
        )
        if i == 0:
            _z_cylinder(body, "hands_grip", width, "0.012", "servo")
        ET.SubElement(
            body,
            "geom",
            name=f"{lk.name}_link",
            type="box",
            pos=_f(lk.length / 2, 0, 0),
            size=_f(lk.length / 2, 0.018, width),
            material="body",
            rgba="0.85 0.55 0.15 0.85",
        )
        ET.SubElement(
            body,
            "geom",
            name=f"{lk.name}_com",
            type="sphere",
            pos=_f(along, across, width + 0.006),
            size="0.008",
            material="com",
        )
        if i > 0:
            ET.SubElement(
                body,
                "geom",
                name=f"{jt.name}_servo",
                type="cylinder",
                fromto=_f(0, 0, -width - 0.01, 0, 0, width + 0.01),
                size="0.016",
                material="servo",
            )
        if robot.gyro_body == lk.name:
            ET.SubElement(body, "site", name="gyro", pos=_f(along, across, 0), size="0.01")
        if i == 0:
            ET.SubElement(
                body,
                "camera",
                name="track",
                mode="trackcom",
                pos=_f(0.1, 0, 2.6 * reach + 0.3),
                xyaxes="1 0 0 0 1 0",
            )
        parent = body
    act = ET.SubElement(root, "actuator")
    for jt in robot.joints:
        if jt.actuated:
            limit = max(jt.servos, 1) * AX12_MAX_TORQUE
            ET.SubElement(
                act,
                "motor",
                name=jt.name,
                joint=jt.name,
                gear="1",
                ctrlrange=_f(-limit, limit),
                ctrllimited="true",
            )
    sensor = ET.SubElement(root, "sensor")
    for jt in robot.joints:
        ET.SubElement(sensor, "jointpos", name=f"{jt.name}_pos", joint=jt.name)
    if robot.gyro_body is not None:
        ET.SubElement(sensor, "gyro", name="gyro", site="gyro")
    key = ET.SubElement(root, "keyframe")
    hand = np.zeros(robot.n)
    hand[0] = math.pi / 2
    ET.SubElement(key, "key", name="handstand", qpos=_f(*hand))
    return _to_xml(root)


def humanoid_mjcf(robot: HumanoidRobot | str | None = None, *, timestep: float = 1e-3) -> str:
    """The 19-block walking humanoid standing on a floor, as MJCF.

    See :func:`bioloid.robots.humanoid_mjcf.humanoid_mjcf` (motors driven by the servo
    model, feet, contacts, keyframes ``stand``, ``zero``, ``prone``, ``supine``).
    """
    from bioloid.robots import humanoid_mjcf as generator

    return generator.humanoid_mjcf(robot, timestep=timestep)
