"""The simulator's trajectory plot: what Figs. 6.2-6.7 of the thesis show.

Three panels against time: joint angles (the hands as q1 − π/2, so that all three read as
deviations from the handstand), joint rates, and the actuated joints' torques (delivered,
solid; requested, dotted) with the ±2 N·m servo limit.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from bioloid.simulation.trajectory import Trajectory
from bioloid.viz.figure import new_figure, save_figure

if TYPE_CHECKING:
    from matplotlib.figure import Figure


def plot_trajectory(
    traj: Trajectory,
    path: str | Path | None = None,
    *,
    title: str | None = None,
    torque_limit: float | None = 2.0,
) -> Figure:
    """Plot angles, rates and torques of ``traj`` against time.

    Parameters
    ----------
    traj
        The trajectory.
    path
        Save the figure there as well (``.png``, ``.pdf``, ``.svg``; atomic).
    title
        The figure title; default names the scenario and the thesis figure from ``traj.meta``.
    torque_limit
        Draw ± this torque (N·m) on the torque panel; ``None`` for none.
    """
    fig = new_figure(8.0, 7.5)
    ax_q, ax_qd, ax_u = fig.subplots(3, 1, sharex=True)
    t = traj.t
    q = traj.q.copy()
    labels = list(traj.joint_names)
    if traj.robot == "gymnast" or labels[:1] == ["hands"]:
        q[:, 0] -= math.pi / 2
        labels[0] = f"{labels[0]} (q1 − π/2)"
    for j, name in enumerate(labels):
        ax_q.plot(t, q[:, j], label=name)
        ax_qd.plot(t, traj.qd[:, j], label=traj.joint_names[j])
    ax_q.set_ylabel("angle (rad)")
    ax_qd.set_ylabel("rate (rad/s)")
    act = [nm for nm, a in zip(traj.joint_names, traj.actuated, strict=True) if a]
    for j, name in enumerate(act):
        (line,) = ax_u.plot(t, traj.u[:, j], label=f"{name} delivered")
        ax_u.plot(t, traj.u_cmd[:, j], ":", color=line.get_color(), label=f"{name} requested")
    if torque_limit is not None:
        for s in (-1, 1):
            ax_u.axhline(s * torque_limit, color="0.5", lw=0.8, ls="--")
        lim = max(torque_limit * 1.15, float(np.abs(traj.u).max(initial=0.0)) * 1.05)
        ax_u.set_ylim(-lim, lim)
    ax_u.set_ylabel("torque (N·m)")
    ax_u.set_xlabel("time (s)")
    for ax in (ax_q, ax_qd, ax_u):
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=7, ncol=2)
    if title is None:
        sc = traj.meta.get("scenario", "")
        figno = traj.meta.get("figure", "")
        head = f"{sc}" + (f" (thesis Fig. {figno})" if figno else "")
        title = head or f"{traj.robot} trajectory"
        reason = traj.meta.get("reason")
        if reason:
            title += f": {reason}"
    fig.suptitle(title, fontsize=10)
    if path is not None:
        save_figure(fig, path)
    return fig
