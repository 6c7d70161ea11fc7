"""Pictures of a walk (:class:`~bioloid.simulation.walk.WalkRecord`): a plot, video markers.

* :func:`walk_figure`: the floor seen from above (the plan's footprints, the soles' paths,
  the torso's path, the measured centre of pressure and the plan's ZMP), and over time the
  ZMP's x and y against the plan's and the torso's heading;
* :func:`walk_video`: the MuJoCo video (:func:`bioloid.viz.video.render_video`) with the
  footprints and the ZMP (measured: red, plan: green) drawn on the floor, the camera
  following the torso.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from bioloid.viz.figure import new_figure, save_figure

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from bioloid.simulation.walk import WalkRecord

__all__ = ["walk_figure", "walk_video", "write_walk_plot"]

_SOLE = (0.100, 0.060)
"""The sole's length and width (m), as drawn."""


def _sole_outline(x: float, y: float, yaw: float) -> tuple[list[float], list[float]]:
    c, s = math.cos(yaw), math.sin(yaw)
    hx, hy = _SOLE[0] / 2, _SOLE[1] / 2
    pts = [(-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy), (-hx, -hy)]
    return [x + c * px - s * py for px, py in pts], [y + s * px + c * py for px, py in pts]


def walk_figure(record: WalkRecord, title: str = "") -> Figure:
    """The walk from above and the ZMP over time (see the module docstring)."""
    fig = new_figure(10.0, 6.0)
    grid = fig.add_gridspec(2, 2, width_ratios=(1.4, 1.0))
    top = fig.add_subplot(grid[:, 0])
    for (x, y, yaw), side in zip(record.footsteps, record.footstep_sides, strict=True):
        xs, ys = _sole_outline(float(x), float(y), float(yaw))
        top.plot(xs, ys, color="tab:blue" if side == "left" else "tab:orange", lw=0.8)
    for side, color in (("left", "tab:blue"), ("right", "tab:orange")):
        f = record.feet[side]
        top.plot(f[:, 0], f[:, 1], color=color, lw=0.5, alpha=0.5, label=f"{side} sole")
    top.plot(record.torso[:, 0], record.torso[:, 1], "k-", lw=1.0, label="torso")
    top.plot(record.zmp[:, 0], record.zmp[:, 1], "r.", ms=1.5, label="ZMP (measured)")
    top.plot(record.zmp_reference[:, 0], record.zmp_reference[:, 1], "g-", lw=0.8, label="ZMP plan")
    top.set_aspect("equal")
    top.set_xlabel("x (m)")
    top.set_ylabel("y (m)")
    # below the axes: the walk fills its narrow strip of floor, a legend inside would hide it
    top.legend(loc="upper center", bbox_to_anchor=(0.5, -0.45), ncol=5, fontsize=7)
    top.set_title(title or "walk, from above")
    zx = fig.add_subplot(grid[0, 1])
    for i, (axis, color) in enumerate((("x", "tab:red"), ("y", "tab:purple"))):
        zx.plot(record.t, record.zmp[:, i], color=color, lw=0.6, label=f"ZMP {axis}")
        zx.plot(record.t, record.zmp_reference[:, i], color=color, lw=1.0, ls="--")
    zx.set_ylabel("ZMP (m); dashed: plan")
    zx.legend(fontsize=7)
    hd = fig.add_subplot(grid[1, 1], sharex=zx)
    hd.plot(record.t, np.degrees(np.unwrap(record.heading)), "k-", lw=0.8)
    hd.set_ylabel("heading (deg)")
    hd.set_xlabel("t (s)")
    return fig


def write_walk_plot(record: WalkRecord, path: str | Path, title: str = "") -> Path:
    """Save :func:`walk_figure` to ``path`` (.png, .pdf, .svg)."""
    return save_figure(walk_figure(record, title), path)


def walk_video(record: WalkRecord, path: str | Path, *, title: str = "", fps: int = 30) -> Path:
    """Render the walk to ``path`` (.mp4/.gif) with footprints and ZMP on the floor."""
    from bioloid.simulation.trajectory import Trajectory
    from bioloid.viz.video import _mujoco, render_video

    mujoco = _mujoco()
    n = record.t.size
    zeros = np.zeros((n, 1))
    traj = Trajectory(
        t=record.t, q=zeros, qd=zeros, u=zeros, u_cmd=zeros, joint_names=("root",),
        actuated=(False,), qpos=record.qpos, robot="humanoid", meta={"scenario": title},
    )  # fmt: skip

    def camera(cam: Any, k: int) -> None:
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.lookat[:] = [record.torso[k, 0], record.torso[k, 1], 0.12]
        cam.distance, cam.azimuth, cam.elevation = 0.9, 135.0, -25.0

    def marker(scene: Any, pos: Any, size: Any, rgba: Any, mat: Any) -> None:
        if scene.ngeom >= scene.maxgeom:
            return
        mujoco.mjv_initGeom(
            scene.geoms[scene.ngeom], mujoco.mjtGeom.mjGEOM_BOX, np.asarray(size, float),
            np.asarray(pos, float), np.asarray(mat, float).ravel(), np.asarray(rgba, np.float32),
        )  # fmt: skip
        scene.ngeom += 1

    def overlay(scene: Any, k: int) -> None:
        for (x, y, yaw), side in zip(record.footsteps, record.footstep_sides, strict=True):
            c, s = math.cos(yaw), math.sin(yaw)
            mat = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
            rgba = (0.2, 0.4, 1.0, 0.35) if side == "left" else (1.0, 0.6, 0.1, 0.35)
            marker(scene, (x, y, 0.0005), (_SOLE[0] / 2, _SOLE[1] / 2, 0.0005), rgba, mat)
        eye = np.eye(3)
        ref = record.zmp_reference[k]
        marker(scene, (ref[0], ref[1], 0.002), (0.006, 0.006, 0.002), (0.1, 0.8, 0.1, 1.0), eye)
        if np.all(np.isfinite(record.zmp[k])):
            p = record.zmp[k]
            marker(scene, (p[0], p[1], 0.003), (0.005, 0.005, 0.003), (0.9, 0.1, 0.1, 1.0), eye)

    return render_video(traj, path, fps=fps, mjcf=record.mjcf, before=camera, overlay=overlay)
