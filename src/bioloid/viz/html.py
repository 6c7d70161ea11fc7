"""One self-contained web page playing a trajectory in 3D beside its plots.

The page is drawn by plotly (its JavaScript, from the installed ``plotly`` package, is
embedded in the file): a 3D scene of the chain on the bar (orbit and zoom with the mouse,
play/pause buttons, a time slider) beside plots of the joint angles, rates and torques with a
cursor at the shown time. It opens from disk with no server and no network.

The geometry is the planar chain's (:meth:`bioloid.dynamics.PlanarChain.joint_positions` of
the robot's ``"real"`` view), drawn in the thesis's frame: x horizontal, y up (plotly's
vertical axis), the bar along z. Each link is a flat frame as wide as the robot (so the 3D
view reads when orbited), the servos are dots at the joints and the CoGs small dots.

A frame can be picked in the address: ``page.html#frame=40`` or ``page.html#t=1.5``.
"""

from __future__ import annotations

import html as _html
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from bioloid.errors import InputError
from bioloid.io import atomic_write_text, check_writable
from bioloid.units import FloatArray
from bioloid.viz.figure import check_format

if TYPE_CHECKING:
    from bioloid.simulation.trajectory import Trajectory

__all__ = ["chain_geometry", "check_html_path", "figure", "write_html"]


_LINK_COLOURS = ("#d62728", "#ff7f0e", "#1f77b4", "#2ca02c", "#9467bd", "#8c564b")
_JOINT_COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b")
_HALF_WIDTH = 0.045  # m, half the robot's width across the chain plane (drawing only)
_BAR_HALF = 0.18  # m, half the bar's drawn length

_POST_SCRIPT = """
(function () {
  var gd = document.getElementById('{plot_id}');
  function seek() {
    var m = /(frame|t)=([0-9.eE+-]+)/.exec(window.location.hash || '');
    if (!m || !gd._transitionData || !gd._transitionData._frames) { return; }
    var frames = gd._transitionData._frames, k = 0;
    if (m[1] === 'frame') { k = Math.round(parseFloat(m[2])); }
    else {
      var t = parseFloat(m[2]);
      for (var i = 0; i < frames.length; i++) { if (parseFloat(frames[i].name) <= t) { k = i; } }
    }
    k = Math.max(0, Math.min(frames.length - 1, k));
    Plotly.animate(gd, [frames[k].name], {mode: 'immediate', frame: {duration: 0, redraw: true},
                                         transition: {duration: 0}});
    Plotly.relayout(gd, {'sliders[0].active': k});
  }
  window.addEventListener('hashchange', seek);
  seek();
})();
"""


def chain_geometry(traj: Trajectory) -> tuple[FloatArray, FloatArray, Any]:
    """Joint and CoG positions of every sample, in the chain plane (m).

    Parameters
    ----------
    traj
        A trajectory of a planar chain robot (``traj.robot``: ``"gymnast"`` or a chain TOML).

    Returns
    -------
    joints, cogs, robot
        ``joints`` of shape (N, n + 1, 2) (the bar joint first, the chain's tip last),
        ``cogs`` of shape (N, n, 2), and the :class:`~bioloid.robots.ChainRobot`.

    Raises
    ------
    InputError
        If ``traj.robot`` is not a planar chain robot, or its joint count differs.
    """
    from bioloid.dynamics import PlanarChain
    from bioloid.robots import load_chain_robot

    if traj.robot == "humanoid" or traj.robot.lower().endswith((".xml", ".mjcf")):
        raise InputError(
            f"the 3D page draws planar chain robots (gymnast or a chain TOML), got {traj.robot!r}"
        )
    robot = load_chain_robot(traj.robot)
    if robot.n != traj.n:
        raise InputError(
            f"trajectory has {traj.n} joints but robot {robot.name!r} has {robot.n} links"
        )
    chain = PlanarChain(robot.view("real"))
    return chain.joint_positions(traj.q), chain.com_positions(traj.q), robot


def _frame_name(t: float) -> str:
    return f"{t:.6f}"


def _pick_frames(t: FloatArray, max_frames: int) -> NDArray[np.intp]:
    """At most ``max_frames`` samples evenly spaced in time, with distinct frame names."""
    if t.size <= max_frames:
        idx = np.arange(t.size)
    else:
        times = np.linspace(t[0], t[-1], max_frames)
        idx = np.unique(np.clip(np.searchsorted(t, times, side="left"), 0, t.size - 1))
    _, first = np.unique([_frame_name(float(v)) for v in t[idx]], return_index=True)
    return np.asarray(idx[np.sort(first)], dtype=np.intp)


def _ladder(p0: FloatArray, p1: FloatArray) -> tuple[list[float | None], ...]:
    """A flat frame from joint p0 to joint p1 (chain plane x-y → plotly x, z; bar → plotly y)."""
    w = _HALF_WIDTH
    xs: list[float | None] = []
    ys: list[float | None] = []
    zs: list[float | None] = []
    for a, b, ya, yb in (
        (p0, p1, -w, -w),
        (p0, p1, w, w),
        (p0, p0, -w, w),
        (p1, p1, -w, w),
    ):
        xs += [float(a[0]), float(b[0]), None]
        ys += [ya, yb, None]
        zs += [float(a[1]), float(b[1]), None]
    return xs, ys, zs


def figure(traj: Trajectory, *, max_frames: int = 200) -> Any:
    """The plotly figure of the page (3D scene with animation frames, and the 2D plots).

    Parameters
    ----------
    traj
        The run to show.
    max_frames
        At most this many animation frames, evenly spaced in time (the plots keep every
        sample).

    Returns
    -------
    plotly.graph_objects.Figure
        The figure; ``figure(traj).frames`` are named by their time in seconds.
    """
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots

    if len(traj) == 0:
        raise InputError("the trajectory has no samples to show")
    if not (isinstance(max_frames, int) and max_frames >= 1):
        raise InputError(f"max_frames must be a positive integer, got {max_frames!r}")
    joints, cogs, robot = chain_geometry(traj)
    n = traj.n
    t = traj.t
    names = list(traj.joint_names)
    act_names = [nm for nm, a in zip(names, traj.actuated, strict=True) if a]
    reach = float(sum(lk.length for lk in robot.links))
    lim = 1.08 * reach

    fig = make_subplots(
        rows=3,
        cols=2,
        column_widths=[0.55, 0.45],
        horizontal_spacing=0.06,
        vertical_spacing=0.08,
        specs=[
            [{"type": "scene", "rowspan": 3}, {"type": "xy"}],
            [None, {"type": "xy"}],
            [None, {"type": "xy"}],
        ],
        subplot_titles=("", "joint angles", "joint rates", "torques at the actuated joints"),
    )

    # --- static 3D: the bar and its posts
    fig.add_trace(
        go.Scatter3d(
            x=[0, 0, None, 0, 0, None, 0, 0],
            y=[-_BAR_HALF, _BAR_HALF, None, -_BAR_HALF, -_BAR_HALF, None, _BAR_HALF, _BAR_HALF],
            z=[0, 0, None, 0, -lim, None, 0, -lim],
            mode="lines",
            line={"color": "#7f7f7f", "width": 9},
            name="high bar",
            hoverinfo="name",
        ),
        row=1,
        col=1,
    )

    def robot_traces(k: int) -> list[Any]:
        out = []
        for i in range(n):
            xs, ys, zs = _ladder(joints[k, i], joints[k, i + 1])
            out.append(
                go.Scatter3d(
                    x=xs,
                    y=ys,
                    z=zs,
                    mode="lines",
                    name=robot.links[i].name,
                    line={"color": _LINK_COLOURS[i % len(_LINK_COLOURS)], "width": 12},
                    hoverinfo="name",
                )
            )
        jx = joints[k, :n, 0]
        jz = joints[k, :n, 1]
        out.append(
            go.Scatter3d(
                x=np.concatenate([jx, jx]),
                y=[-_HALF_WIDTH] * n + [_HALF_WIDTH] * n,
                z=np.concatenate([jz, jz]),
                mode="markers",
                name="joints (servos)",
                marker={"size": 6, "color": "#222222"},
                hoverinfo="name",
            )
        )
        out.append(
            go.Scatter3d(
                x=cogs[k, :, 0],
                y=[0.0] * n,
                z=cogs[k, :, 1],
                mode="markers",
                name="CoGs",
                marker={"size": 4, "color": "#17becf", "symbol": "diamond"},
                hoverinfo="name",
            )
        )
        return out

    first_robot = len(fig.data)
    for tr in robot_traces(0):
        fig.add_trace(tr, row=1, col=1)
    n_robot = len(fig.data) - first_robot

    # --- 2D plots
    def line(
        y: FloatArray, name: str, group: str, row: int, style: dict[str, Any], legend: bool = True
    ) -> None:
        shown: dict[str, Any] = {} if legend else {"showlegend": False}
        fig.add_trace(
            go.Scatter(x=t, y=y, name=name, legendgroup=group, line=style, **shown),
            row=row,
            col=2,
        )

    for i, nm in enumerate(names):
        c = _JOINT_COLOURS[i % len(_JOINT_COLOURS)]
        line(traj.q[:, i], f"q{i + 1} {nm}", "q", 1, {"color": c, "width": 1.5})
        line(traj.qd[:, i], f"q̇{i + 1} {nm}", "qd", 2, {"color": c, "width": 1.2}, False)
    for j, nm in enumerate(act_names):
        c = _JOINT_COLOURS[names.index(nm) % len(_JOINT_COLOURS)]
        line(traj.u[:, j], f"u {nm} (applied)", "u", 3, {"color": c, "width": 1.5})
        style = {"color": c, "width": 1, "dash": "dot"}
        line(traj.u_cmd[:, j], f"u {nm} (commanded)", "u", 3, style)

    def span(a: FloatArray) -> tuple[float, float]:
        if a.size == 0 or not np.isfinite(a).any():
            return (-1.0, 1.0)
        lo, hi = float(np.nanmin(a)), float(np.nanmax(a))
        pad = 0.05 * (hi - lo) if hi > lo else 0.5
        return lo - pad, hi + pad

    spans = [span(traj.q), span(traj.qd), span(np.concatenate([traj.u, traj.u_cmd], axis=1))]
    first_cursor = len(fig.data)
    for r, (lo, hi) in enumerate(spans, start=1):
        fig.add_trace(
            go.Scatter(
                x=[t[0], t[0]],
                y=[lo, hi],
                mode="lines",
                showlegend=False,
                line={"color": "black", "width": 1, "dash": "dash"},
                hoverinfo="skip",
                name="now",
            ),
            row=r,
            col=2,
        )
        fig.update_yaxes(range=[lo, hi], row=r, col=2)
    fig.update_yaxes(title_text="angle (rad)", row=1, col=2)
    fig.update_yaxes(title_text="rate (rad/s)", row=2, col=2)
    fig.update_yaxes(title_text="torque (N·m)", row=3, col=2)
    for r in (1, 2, 3):
        fig.update_xaxes(
            range=[float(t[0]), float(t[-1]) if t[-1] > t[0] else float(t[0]) + 1],
            row=r,
            col=2,
            title_text="time (s)" if r == 3 else None,
        )

    # --- animation frames, play/pause, slider
    pick = _pick_frames(t, max_frames)
    trace_ids = list(range(first_robot, first_robot + n_robot))
    trace_ids += [first_cursor + r for r in range(3)]
    frames = []
    for k in pick:
        cursors = [go.Scatter(x=[t[k], t[k]], y=[lo, hi]) for lo, hi in spans]
        frames.append(
            go.Frame(
                name=_frame_name(float(t[k])), data=robot_traces(int(k)) + cursors, traces=trace_ids
            )
        )
    fig.frames = frames
    step_ms = 1000.0 * float(t[pick[-1]] - t[pick[0]]) / max(len(pick) - 1, 1) or 50.0
    play = {
        "frame": {"duration": step_ms, "redraw": True},
        "fromcurrent": True,
        "transition": {"duration": 0},
        "mode": "immediate",
    }
    pause = {
        "frame": {"duration": 0, "redraw": False},
        "mode": "immediate",
        "transition": {"duration": 0},
    }
    seek = {
        "mode": "immediate",
        "transition": {"duration": 0},
        "frame": {"duration": 0, "redraw": True},
    }
    # enough decimals in the slider's labels to tell the frames apart (at least 2)
    gap = float(np.min(np.diff(t[pick]))) if len(pick) > 1 else 1.0
    decimals = min(6, max(2, math.ceil(-math.log10(gap)) if gap > 0 else 6))
    fig.update_layout(
        updatemenus=[
            {
                "type": "buttons",
                "direction": "left",
                "x": 0.0,
                "y": -0.02,
                "xanchor": "left",
                "yanchor": "top",
                "pad": {"r": 8, "t": 8},
                "showactive": False,
                "buttons": [
                    {"label": "▶ play", "method": "animate", "args": [None, play]},
                    {"label": "❚❚ pause", "method": "animate", "args": [[None], pause]},
                ],
            }
        ],
        sliders=[
            {
                "active": 0,
                "x": 0.17,
                "y": -0.02,
                "len": 0.38,
                "xanchor": "left",
                "yanchor": "top",
                "currentvalue": {
                    "prefix": "t = ",
                    "suffix": " s",
                    "visible": True,
                    "font": {"color": "#222222", "size": 14},
                },
                "font": {"color": "rgba(0,0,0,0)"},
                "ticklen": 0,
                "minorticklen": 0,
                "pad": {"t": 8},
                "steps": [
                    {
                        "label": f"{t[k]:.{decimals}f}",
                        "method": "animate",
                        "args": [[_frame_name(float(t[k]))], seek],
                    }
                    for k in pick
                ],
            }
        ],
    )
    axis = {"range": [-lim, lim], "showbackground": True, "backgroundcolor": "#f2f4f7"}
    fig.update_scenes(
        xaxis={**axis, "title": "x (m)"},
        yaxis={**axis, "range": [-lim / 2, lim / 2], "title": "along the bar (m)"},
        zaxis={**axis, "title": "height (m)"},
        aspectmode="manual",
        aspectratio={"x": 1, "y": 0.5, "z": 1},
        camera={"eye": {"x": 0.9, "y": -1.6, "z": 0.45}, "up": {"x": 0, "y": 0, "z": 1}},
        uirevision="keep",
    )
    scenario = traj.meta.get("scenario")
    title = f"{robot.name}" + (f": {scenario}" if scenario else "")
    reason = traj.meta.get("reason")
    if isinstance(reason, str) and reason:
        title += f" ({reason})"
    elif "balanced" in traj.meta:
        title += " (balanced)" if traj.meta["balanced"] else " (fell)"
    fig.update_layout(
        title={"text": _html.escape(title) + " — drag to orbit, scroll to zoom", "x": 0.01},
        height=720,
        margin={"l": 10, "r": 10, "t": 60, "b": 80},
        template="plotly_white",
        legend={
            "orientation": "v",
            "y": 1.0,
            "x": 1.01,
            "xanchor": "left",
            "yanchor": "top",
            "font": {"size": 11},
        },
        uirevision="keep",
    )
    return fig


def check_html_path(path: str | Path) -> Path:
    """Fail early, before a long simulation, on a page path :func:`write_html` would refuse.

    Parameters
    ----------
    path
        The page the command will write.

    Returns
    -------
    Path
        ``path``, an ``.html`` (or ``.htm``) name in a writable folder.

    Raises
    ------
    InputError
        For any other suffix, or a folder that is missing or read-only.
    """
    return check_writable(check_format(path, (".html", ".htm"), "page", ".html"))


def write_html(traj: Trajectory, path: str | Path, *, max_frames: int = 200) -> Path:
    """Write one self-contained HTML page playing ``traj`` in 3D beside its plots.

    Parameters
    ----------
    traj
        The run to show (a planar chain robot: ``traj.robot`` is ``"gymnast"`` or a chain
        TOML file).
    path
        The page (``.html``/``.htm``).
    max_frames
        At most this many animation frames (evenly spaced in time).

    Returns
    -------
    Path
        ``path``, once the page is written in full.

    Raises
    ------
    InputError
        For another suffix, an unwritable folder, or a robot that is not a planar chain. The
        file is written atomically: on failure no partial file is left behind.

    Examples
    --------
    >>> write_html(traj, "handstand.html")  # doctest: +SKIP
    PosixPath('handstand.html')
    """
    import plotly.io as pio

    path = check_html_path(path)
    fig = figure(traj, max_frames=max_frames)
    page = pio.to_html(
        fig,
        include_plotlyjs=True,
        full_html=True,
        auto_play=False,
        post_script=_POST_SCRIPT,
        config={"displaylogo": False, "responsive": True},
        default_height="720px",
        div_id="bioloid-view",
    )
    page = page.replace("<head>", f"<head><title>{_html.escape(_page_title(traj))}</title>", 1)
    return atomic_write_text(path, page)


def _page_title(traj: Trajectory) -> str:
    scen = traj.meta.get("scenario")
    dur = float(traj.t[-1] - traj.t[0]) if len(traj) else math.nan
    return f"bioloid {traj.robot}" + (f" {scen}" if scen else "") + f" ({dur:.2f} s)"
