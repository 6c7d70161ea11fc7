"""A self-contained 3D web page of a humanoid run: its blocks as a stick figure, animated.

The planar page of :mod:`bioloid.viz.html` draws chains in their plane; the humanoid moves in
3D, so this page draws, for every frame, a segment from each block's joint to its parent's
(MuJoCo's body frames, from the recorded ``qpos``), the soles as rectangles, and the floor's
origin, with a play button and a time slider (plotly, no server).
"""

from __future__ import annotations

import html as _html
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from bioloid.errors import InputError
from bioloid.io import atomic_write_text
from bioloid.units import FloatArray
from bioloid.viz.html import check_html_path


def _polylines(lines: Sequence[Sequence[Any]]) -> tuple[list[float | None], ...]:
    """x, y, z of the points of each polyline, a None between two polylines (plotly's gap)."""
    xs: list[float | None] = []
    ys: list[float | None] = []
    zs: list[float | None] = []
    for line in lines:
        for p in line:
            xs.append(float(p[0]))
            ys.append(float(p[1]))
            zs.append(float(p[2]))
        xs.append(None)
        ys.append(None)
        zs.append(None)
    return xs, ys, zs


def _segments(model: Any, data: Any) -> tuple[list[float | None], ...]:
    """x, y, z of the parent → child segments of every body (None between segments)."""
    # 0 is the world, 1 the torso (the free body)
    return _polylines(
        [(data.xpos[int(model.body_parentid[b])], data.xpos[b]) for b in range(2, model.nbody)]
    )


def _soles(model: Any, data: Any) -> tuple[list[float | None], ...]:
    import mujoco

    soles = []
    for g in range(model.ngeom):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or ""
        if not name.endswith("_sole"):
            continue
        c = data.geom_xpos[g]
        r = data.geom_xmat[g].reshape(3, 3)
        sx, _, sz = model.geom_size[g]
        corners = [(-sx, -sz), (sx, -sz), (sx, sz), (-sx, sz), (-sx, -sz)]
        soles.append([c + r @ np.array([a, -model.geom_size[g][1], b]) for a, b in corners])
    return _polylines(soles)


def humanoid_figure(
    model: Any,
    qpos: Sequence[FloatArray],
    t: Sequence[float],
    *,
    title: str = "",
    max_frames: int = 200,
) -> Any:
    """The plotly figure: one frame per sample (at most ``max_frames``, evenly spaced).

    Parameters
    ----------
    model
        The ``mujoco.MjModel`` the ``qpos`` belong to.
    qpos
        MuJoCo's ``qpos`` per sample.
    t
        The samples' times (s).
    title
        The figure's title.
    max_frames
        At most this many animation frames.
    """
    import mujoco
    import plotly.graph_objects as go

    if len(qpos) == 0 or len(qpos) != len(t):
        raise InputError(
            f"expected as many qpos as times (at least one), got {len(qpos)} and {len(t)}"
        )
    pick = np.unique(np.linspace(0, len(qpos) - 1, min(max_frames, len(qpos))).round().astype(int))
    data = mujoco.MjData(model)
    frames = []
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    for k in pick:
        data.qpos[:] = qpos[k]
        mujoco.mj_kinematics(model, data)
        seg = _segments(model, data)
        sole = _soles(model, data)
        pts = np.asarray(data.xpos[1:], dtype=float)
        lo, hi = np.minimum(lo, pts.min(axis=0)), np.maximum(hi, pts.max(axis=0))
        frames.append(
            go.Frame(
                name=f"{t[k]:.3f}",
                data=[
                    go.Scatter3d(x=seg[0], y=seg[1], z=seg[2], mode="lines+markers",
                                 line={"width": 6, "color": "#333"}, marker={"size": 3}),
                    go.Scatter3d(x=sole[0], y=sole[1], z=sole[2], mode="lines",
                                 line={"width": 4, "color": "#e69500"}),
                ],
            )
        )  # fmt: skip
    span = float(max(hi - lo)) / 2 + 0.1
    mid = (hi + lo) / 2
    axes = {
        "xaxis": {"range": [mid[0] - span, mid[0] + span], "title": "x (m)"},
        "yaxis": {"range": [mid[1] - span, mid[1] + span], "title": "y (m)"},
        "zaxis": {"range": [0.0, 2 * span], "title": "z (m)"},
        "aspectmode": "cube",
    }
    jump = {"mode": "immediate", "frame": {"duration": 0, "redraw": True}}
    steps = [{"method": "animate", "label": f.name, "args": [[f.name], jump]} for f in frames]
    play = {"frame": {"duration": 33, "redraw": True}, "fromcurrent": True}
    button = {"label": "play", "method": "animate", "args": [None, play]}
    fig = go.Figure(data=frames[0].data, frames=frames)
    fig.update_layout(
        title=title,
        scene=axes,
        showlegend=False,
        updatemenus=[{"type": "buttons", "buttons": [button]}],
        sliders=[{"steps": steps, "currentvalue": {"prefix": "t = ", "suffix": " s"}}],
    )  # fmt: skip
    return fig


def write_humanoid_html(
    model: Any, qpos: Sequence[FloatArray], t: Sequence[float], path: str | Path, *, title: str = ""
) -> Path:
    """Write the page of :func:`humanoid_figure` to ``path`` (``.html``), atomically.

    Parameters
    ----------
    model, qpos, t, title
        As for :func:`humanoid_figure`.
    path
        The page.
    """
    import plotly.io as pio

    path = check_html_path(path)
    fig = humanoid_figure(model, qpos, t, title=title)
    config = {"displaylogo": False, "responsive": True}
    page = pio.to_html(
        fig, include_plotlyjs=True, full_html=True, auto_play=False, config=config,
        default_height="720px",
    )  # fmt: skip
    page = page.replace(
        "<head>", f"<head><title>{_html.escape(title or 'bioloid humanoid')}</title>", 1
    )
    return atomic_write_text(path, page)
