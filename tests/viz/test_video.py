"""Videos rendered headless with MuJoCo: frames change as the robot moves, time is stamped,
bad input is refused without leaving files."""

from __future__ import annotations

import itertools
import math
import os
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from bioloid.dynamics import PlanarChain
from bioloid.errors import InputError
from bioloid.robots import load_chain_robot
from bioloid.simulation.trajectory import Trajectory
from bioloid.viz.video import frame_times, load_model, qpos_of, render_frames, render_video

from .conftest import make_traj


def _body_mask(frame: np.ndarray) -> np.ndarray:
    """Pixels of the gymnast's links (the MJCF's orange 'body' material, lit)."""
    r, g, b = (frame[..., i].astype(int) for i in range(3))
    return (r > 150) & (g > 90) & (b < 110) & (r - b > 90)


def _decode(path: Path) -> tuple[np.ndarray, dict]:
    """Decode a video with the ffmpeg of imageio-ffmpeg: frames and (fps, codec, size)."""
    import re
    import subprocess

    import imageio_ffmpeg

    run = subprocess.run(
        [
            imageio_ffmpeg.get_ffmpeg_exe(),
            "-hide_banner",
            "-i",
            str(path),
            "-f",
            "rawvideo",
            "-pix_fmt",
            "rgb24",
            "-",
        ],
        capture_output=True,
        check=True,
        timeout=60,
    )
    info = run.stderr.decode()
    m = re.search(r"Video: (\w+).*?, (\d+)x(\d+).*?, ([\d.]+) fps", info)
    assert m, info
    w, h = int(m.group(2)), int(m.group(3))
    frames = np.frombuffer(run.stdout, dtype=np.uint8).reshape(-1, h, w, 3)
    return frames, {"codec": m.group(1), "size": (w, h), "fps": float(m.group(4))}


def _project_origin(width: int, height: int) -> tuple[float, float]:
    """Image column of the bar (world origin) seen by the gymnast's ``side`` camera, and the
    world-x component of the camera's right axis (pinhole model of MuJoCo's cameras)."""
    import mujoco

    model = load_model("gymnast")
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    cam = model.camera("side").id
    rot = data.cam_xmat[cam].reshape(3, 3)  # columns: camera x (right), y (up), -view
    p = rot.T @ (np.zeros(3) - data.cam_xpos[cam])
    f = (height / 2) / math.tan(math.radians(model.cam_fovy[cam]) / 2)
    return width / 2 + f * p[0] / -p[2], float(rot[0, 0])


def test_frame_times_hold_the_latest_sample() -> None:
    t = np.array([0.0, 0.1, 0.2, 0.35, 0.5])
    times, idx = frame_times(t, fps=10)
    assert_allclose(times, [0.0, 0.1, 0.2, 0.3, 0.4, 0.5])
    assert idx.tolist() == [0, 1, 2, 2, 3, 4]


def test_qpos_poses_mujoco_like_the_planar_chain(swing: Trajectory) -> None:
    """The MuJoCo model drawn from traj.q has its joints and CoGs where the chain has them."""
    import mujoco

    model = load_model("gymnast")
    qpos = qpos_of(swing, model)
    chain = PlanarChain(load_chain_robot("gymnast").view("real"))
    data = mujoco.MjData(model)
    for k in (0, len(swing) // 3, len(swing) - 1):
        data.qpos[:] = qpos[k]
        mujoco.mj_kinematics(model, data)
        # the chain's plane (x, y up) is the world's (x, z); the bar is along world y
        anchors = data.xanchor[[model.joint(n).id for n in swing.joint_names]]
        assert_allclose(anchors[:, [0, 2]], chain.joint_positions(swing.q[k])[:3], atol=1e-9)
        assert_allclose(anchors[:, 1], 0.0, atol=1e-12)
        cogs = data.xipos[[model.body(n).id for n in ("arms", "torso", "legs")]]
        assert_allclose(cogs[:, [0, 2]], chain.com_positions(swing.q[k]), atol=1e-9)


def test_gymnast_video_headless_frames_change(tmp_path: Path) -> None:
    traj = make_traj(duration=0.6, lean0=0.5, lean1=-0.5)
    out = render_video(traj, tmp_path / "swing.mp4", fps=10, width=320, height=240)
    assert os.listdir(tmp_path) == ["swing.mp4"]
    frames, meta = _decode(out)  # decoded again by ffmpeg
    assert frames.shape == (7, 240, 320, 3)
    assert meta["fps"] == pytest.approx(10.0)
    assert meta["codec"].startswith("h264")
    masks = [_body_mask(f) for f in frames]
    assert all(m.sum() > 80 for m in masks), [int(m.sum()) for m in masks]
    # every frame differs from the one before (the robot moves on every frame)
    for a, b in itertools.pairwise(frames):
        assert (np.abs(a.astype(int) - b.astype(int)).max(axis=-1) > 40).mean() > 0.002
    # leaning towards -x first, +x last: the links sit on either side of the bar on screen
    cx = [np.nonzero(m)[1].mean() for m in masks]
    bar_col, right_x = _project_origin(320, 240)
    if right_x > 0:  # the camera's right has a +x component
        assert cx[0] < bar_col - 10 < bar_col + 10 < cx[-1], (cx, bar_col)
    else:
        assert cx[0] > bar_col + 10 > bar_col - 10 > cx[-1], (cx, bar_col)


def test_time_is_stamped_on_every_frame() -> None:
    """A robot at rest: consecutive frames differ only in the time stamp, top left."""
    t = np.arange(0.0, 0.31, 0.01)
    q = np.tile([math.pi / 2, 0.2, 0.1], (t.size, 1))
    z = np.zeros((t.size, 2))
    traj = Trajectory(
        t=t,
        q=q,
        qd=np.zeros_like(q),
        u=z,
        u_cmd=z,
        joint_names=("hands", "shoulders", "hips"),
        actuated=(False, True, True),
    )
    frames = list(render_frames(traj, fps=10, width=320, height=240))
    assert len(frames) == 4
    for a, b in itertools.pairwise(frames):
        diff = np.abs(a.astype(int) - b.astype(int)).max(axis=-1) > 0
        rows, cols = np.nonzero(diff)
        assert rows.size > 20  # the digits changed
        assert rows.max() < 240 // 6 and cols.max() < 320 // 2  # ... and nothing else did


def test_gif(tmp_path: Path) -> None:
    from PIL import Image

    traj = make_traj(duration=0.4)
    out = render_video(traj, tmp_path / "swing.gif", fps=5, width=160, height=120)
    with Image.open(out) as img:
        assert img.format == "GIF"
        assert img.n_frames == 3
        assert img.info["duration"] == 200
        assert img.size == (160, 120)


def test_humanoid_from_recorded_qpos(tmp_path: Path) -> None:
    import mujoco

    model = load_model("humanoid")
    key = model.key("stand").id
    qpos = np.tile(model.key_qpos[key], (3, 1))
    qpos[:, 2] += np.array([0.0, 0.05, 0.10])  # lifted 5 cm per frame
    z = np.zeros((3, 0))
    traj = Trajectory(
        t=np.array([0.0, 0.1, 0.2]),
        q=z,
        qd=z,
        u=z,
        u_cmd=z,
        joint_names=(),
        actuated=(),
        qpos=qpos,
        robot="humanoid",
    )
    frames = list(render_frames(traj, fps=10, width=160, height=120))
    assert len(frames) == 3
    assert not np.array_equal(frames[0][40:], frames[2][40:])
    assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, "front") >= 0


@pytest.mark.parametrize("name", ["swing.avi", "swing.webm", "swing"])
def test_unsupported_format_is_named(tmp_path: Path, swing: Trajectory, name: str) -> None:
    with pytest.raises(InputError, match=r"unsupported video format .*one of \.mp4, \.gif"):
        render_video(swing, tmp_path / name)
    assert os.listdir(tmp_path) == []


def test_unwritable_folder_is_named(tmp_path: Path, swing: Trajectory) -> None:
    with pytest.raises(InputError, match=r"cannot write .*swing\.mp4: folder .*nowhere"):
        render_video(swing, tmp_path / "nowhere" / "swing.mp4")


def test_failure_mid_render_keeps_the_old_file(tmp_path: Path, swing: Trajectory) -> None:
    out = tmp_path / "swing.mp4"
    out.write_bytes(b"old video")
    bad = Trajectory(
        t=swing.t,
        q=swing.q,
        qd=swing.qd,
        u=swing.u,
        u_cmd=swing.u_cmd,
        joint_names=swing.joint_names,
        actuated=swing.actuated,
        qpos=np.zeros((len(swing), 7)),
    )
    with pytest.raises(InputError, match=r"qpos has shape \(101, 7\), expected \(101, 3\)"):
        render_video(bad, out)
    assert out.read_bytes() == b"old video"
    assert os.listdir(tmp_path) == ["swing.mp4"]


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"width": 321}, "video width must be an even number"),
        ({"height": 8}, "video height must be an even number"),
        ({"fps": 0}, "video fps must be in"),
        ({"camera": "nope"}, "camera 'nope' is not in the model"),
    ],
)
def test_bad_settings(tmp_path: Path, swing: Trajectory, kw: dict, match: str) -> None:
    with pytest.raises(InputError, match=match):
        render_video(swing, tmp_path / "swing.mp4", **kw)
    assert os.listdir(tmp_path) == []


def _fresh_python(code: str) -> str:
    """Run ``code`` in a new interpreter without MUJOCO_GL or a display; its stdout."""
    import subprocess
    import sys

    env = {
        k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "DISPLAY", "WAYLAND_DISPLAY")
    }
    run = subprocess.run(
        [sys.executable, "-W", "ignore", "-c", code],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    )
    return run.stdout.strip()


def test_the_command_line_renders_headless_by_default() -> None:
    """`bioloid` sets MUJOCO_GL=egl before any subsystem imports MuJoCo."""
    assert _fresh_python("import os, bioloid.cli.main; print(os.environ['MUJOCO_GL'])") == "egl"


def test_mujoco_imported_first_without_a_back_end_is_explained() -> None:
    out = _fresh_python(
        "import mujoco, numpy as np\n"
        "from bioloid.simulation.trajectory import Trajectory\n"
        "from bioloid.viz.video import render_frames\n"
        "z = np.zeros((2, 2)); q = np.full((2, 3), 1.5)\n"
        "tr = Trajectory(t=np.array([0.0, 0.1]), q=q, qd=q, u=z, u_cmd=z,\n"
        "    joint_names=('hands', 'shoulders', 'hips'), actuated=(False, True, True))\n"
        "try:\n    list(render_frames(tr, width=32, height=32))\n"
        "except Exception as e:\n    print(type(e).__name__, e)\n"
    )
    assert out.startswith("SimulationError cannot render offscreen with MUJOCO_GL unset"), out
    assert out.endswith("set MUJOCO_GL=egl (or osmesa) in the environment before starting")


def test_a_terminal_sees_the_frames_counted(tmp_path: Path, monkeypatch) -> None:
    import io
    import sys

    class _Tty(io.StringIO):
        def isatty(self) -> bool:
            return True

    tty = _Tty()
    monkeypatch.setattr(sys, "stderr", tty)
    monkeypatch.delenv("CI", raising=False)
    render_video(make_traj(duration=0.2), tmp_path / "s.gif", fps=10, width=64, height=48)
    assert "rendering s.gif" in tty.getvalue() and "3/3" in tty.getvalue()
