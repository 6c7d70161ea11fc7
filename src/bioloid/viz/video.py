"""Videos of a trajectory: MuJoCo offscreen rendering to ``.mp4`` or ``.gif``.

The model is the trajectory's robot as MJCF (:func:`bioloid.robots.mjcf.gymnast_mjcf` for
the gymnast, :func:`~bioloid.robots.mjcf.humanoid_mjcf` for the humanoid, or an MJCF file),
posed from ``traj.qpos`` when the simulator recorded it, else from the joint angles
``traj.q`` set on the model's hinges of the same names (the gymnast's MJCF uses the thesis's
joint coordinates as its hinge angles, so ``qpos = q``). The camera is the model's ``side``
camera (fixed, framing the robot and the bar) or ``front`` (the humanoid), else a free camera
framing the whole model. The simulated time is drawn on every frame.

Rendering is headless with ``MUJOCO_GL=egl`` (set when unset, before MuJoCo is imported).
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from bioloid.errors import InputError, SimulationError
from bioloid.io import atomic_path, check_writable
from bioloid.viz.figure import check_format

if TYPE_CHECKING:
    from bioloid.simulation.trajectory import Trajectory

__all__ = [
    "VIDEO_FORMATS",
    "check_video_path",
    "frame_times",
    "load_model",
    "qpos_of",
    "render_frames",
    "render_video",
]

VIDEO_FORMATS = (".mp4", ".gif")
"""The file suffixes :func:`render_video` writes."""

_CAMERAS = ("side", "front")


_GL_AT_IMPORT: list[str | None] = []  # MUJOCO_GL when MuJoCo was first imported, if known


def _mujoco() -> Any:
    if "mujoco" not in sys.modules:
        os.environ.setdefault("MUJOCO_GL", "egl")
        _GL_AT_IMPORT.append(os.environ["MUJOCO_GL"])
    elif not _GL_AT_IMPORT:
        # imported elsewhere first: the back-end is what MUJOCO_GL said then (unset: GLFW)
        _GL_AT_IMPORT.append(os.environ.get("MUJOCO_GL"))
        os.environ.setdefault("MUJOCO_GL", "egl")
    import mujoco

    return mujoco


def load_model(robot: str, mjcf: str | Path | None = None) -> Any:
    """The MuJoCo model that draws ``robot``.

    Parameters
    ----------
    robot
        ``"gymnast"``, ``"humanoid"``, the path of an MJCF file (``.xml``/``.mjcf``), or the
        path of a chain robot TOML file (drawn as a gymnast).
    mjcf
        An MJCF document (text) or file to use instead.

    Raises
    ------
    InputError
        If the model cannot be found or MuJoCo cannot compile it.
    """
    mujoco = _mujoco()
    xml: str
    if mjcf is not None and str(mjcf).lstrip().startswith("<"):
        xml = str(mjcf)
    elif mjcf is not None or robot.lower().endswith((".xml", ".mjcf")):
        return _load_mjcf_file(mujoco, Path(str(mjcf if mjcf is not None else robot)))
    elif robot == "humanoid":
        from bioloid.robots.mjcf import humanoid_mjcf

        xml = humanoid_mjcf()
    else:
        from bioloid.robots.mjcf import gymnast_mjcf

        xml = gymnast_mjcf(None if robot == "gymnast" else robot)
    try:
        return mujoco.MjModel.from_xml_string(xml)
    except ValueError as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else "invalid MJCF"
        raise InputError(f"MuJoCo cannot load the model of {robot!r}: {first}") from None


def _load_mjcf_file(mujoco: Any, path: Path) -> Any:
    """Compile an MJCF file from its path (so its includes and meshes resolve beside it)."""
    if not path.is_file():
        raise InputError(f"MJCF file {path} does not exist")
    try:
        return mujoco.MjModel.from_xml_path(str(path))
    except ValueError as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else "invalid MJCF"
        raise InputError(f"MuJoCo cannot load {path}: {first}") from None


def qpos_of(traj: Trajectory, model: Any) -> NDArray[np.float64]:
    """The MuJoCo ``qpos`` of every sample of ``traj``, shape (N, model.nq).

    ``traj.qpos`` when recorded; otherwise ``model.qpos0`` with each of the trajectory's
    joints (by name) set to its angle ``traj.q[:, i]``.

    Parameters
    ----------
    traj
        The trajectory.
    model
        The ``mujoco.MjModel`` that draws it (:func:`load_model`).

    Raises
    ------
    InputError
        If ``traj.qpos`` has the wrong width, or a joint of the trajectory is not a hinge or
        slide joint of the model.
    """
    mujoco = _mujoco()
    if traj.qpos is not None:
        qpos = np.asarray(traj.qpos, dtype=float)
        if qpos.ndim != 2 or qpos.shape != (len(traj), model.nq):
            raise InputError(
                f"trajectory qpos has shape {qpos.shape}, expected ({len(traj)}, {model.nq}) "
                f"for the model of {traj.robot!r}"
            )
        return qpos
    qpos = np.tile(np.asarray(model.qpos0, dtype=float), (len(traj), 1))
    for i, name in enumerate(traj.joint_names):
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if jid < 0:
            names = [model.joint(j).name for j in range(model.njnt)]
            raise InputError(
                f"joint {name!r} of the trajectory is not in the model of {traj.robot!r} "
                f"(its joints: {', '.join(names)}); record qpos or pass mjcf="
            )
        kinds = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
        if int(model.jnt_type[jid]) not in kinds:
            raise InputError(f"joint {name!r} of the model is not a hinge or slide joint")
        qpos[:, model.jnt_qposadr[jid]] = traj.q[:, i]
    return qpos


def frame_times(t: NDArray[np.float64], fps: float) -> tuple[NDArray[np.float64], NDArray[np.intp]]:
    """Video frame times at ``fps`` over ``t`` and the sample shown in each frame.

    Each frame shows the latest sample at or before its time (zero-order hold).

    Parameters
    ----------
    t
        Sample times (s), increasing.
    fps
        Frames per second of simulated time.

    Returns
    -------
    times, index
        The frame times ``t[0] + k/fps`` up to ``t[-1]``, and the sample shown in each.
    """
    t = np.asarray(t, dtype=float)
    n = int(np.floor((t[-1] - t[0]) * fps + 1e-9)) + 1
    times = t[0] + np.arange(n) / fps
    idx = np.clip(np.searchsorted(t, times + 1e-12, side="right") - 1, 0, t.size - 1)
    return times, idx


def _camera(mujoco: Any, model: Any, camera: str | None) -> Any:
    if camera is not None:
        cid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        if cid < 0:
            names = [model.camera(c).name for c in range(model.ncam)]
            raise InputError(
                f"camera {camera!r} is not in the model (its cameras: {', '.join(names) or 'none'})"
            )
        return camera
    for name in _CAMERAS:
        if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, name) >= 0:
            return name
    cam = mujoco.MjvCamera()
    mujoco.mjv_defaultFreeCamera(model, cam)
    cam.distance = 2.0 * model.stat.extent
    cam.azimuth, cam.elevation = 90.0, -10.0
    return cam


def _font(height: int) -> Any:
    from PIL import ImageFont

    return ImageFont.load_default(size=max(12, height // 22))


def _stamp(pixels: NDArray[np.uint8], text: str, font: Any) -> NDArray[np.uint8]:
    """Draw ``text`` in the top-left corner, dark on a light box (readable on any scene)."""
    from PIL import Image, ImageDraw

    img = Image.fromarray(pixels)
    draw = ImageDraw.Draw(img)
    x0, y0 = 10, 8
    box = draw.textbbox((x0, y0), text, font=font)
    draw.rectangle((box[0] - 6, box[1] - 4, box[2] + 6, box[3] + 4), fill=(255, 255, 255))
    draw.text((x0, y0), text, fill=(20, 20, 20), font=font)
    return np.asarray(img)


def render_frames(
    traj: Trajectory,
    *,
    fps: float = 30,
    width: int = 640,
    height: int = 480,
    camera: str | None = None,
    mjcf: str | Path | None = None,
    before: Callable[[Any, int], None] | None = None,
    overlay: Callable[[Any, int], None] | None = None,
) -> Iterator[NDArray[np.uint8]]:
    """Render ``traj`` frame by frame: RGB arrays of shape (height, width, 3).

    Parameters are those of :func:`render_video`.

    Raises
    ------
    SimulationError
        If no offscreen OpenGL context can be made (set ``MUJOCO_GL=egl`` or ``osmesa``).
    """
    if len(traj) == 0:
        raise InputError("the trajectory has no samples to render")
    mujoco = _mujoco()
    model = load_model(traj.robot, mjcf)
    qpos = qpos_of(traj, model)
    model.vis.global_.offwidth = max(int(model.vis.global_.offwidth), width)
    model.vis.global_.offheight = max(int(model.vis.global_.offheight), height)
    cam = _camera(mujoco, model, camera) if before is None else mujoco.MjvCamera()
    data = mujoco.MjData(model)
    try:
        renderer = mujoco.Renderer(model, height=height, width=width)
    except Exception as exc:  # the GL back-ends raise assorted types
        gl = _GL_AT_IMPORT[0] if _GL_AT_IMPORT else os.environ.get("MUJOCO_GL")
        used = f"MUJOCO_GL={gl!r}" if gl else "MUJOCO_GL unset when MuJoCo was imported (GLFW)"
        msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise SimulationError(
            f"cannot render offscreen with {used}: {msg}; set MUJOCO_GL=egl (or osmesa) in "
            "the environment before starting"
        ) from None
    font = _font(height)
    label = str(traj.meta.get("scenario", "") or "")
    times, idx = frame_times(traj.t, fps)
    try:
        for tk, k in zip(times, idx, strict=True):
            data.qpos[:] = qpos[k]
            mujoco.mj_forward(model, data)
            if before is not None:
                before(cam, int(k))
            renderer.update_scene(data, camera=cam)
            if overlay is not None:
                overlay(renderer.scene, int(k))
            text = f"t = {tk:6.2f} s" + (f"   {label}" if label else "")
            yield _stamp(renderer.render(), text, font)
    finally:
        renderer.close()


def check_video_path(path: str | Path) -> Path:
    """Fail early, before a long simulation, on a video path :func:`render_video` would refuse.

    Parameters
    ----------
    path
        The video file the command will write.

    Returns
    -------
    Path
        ``path``, named with one of :data:`VIDEO_FORMATS`, in a writable folder.

    Raises
    ------
    InputError
        For another suffix, or a folder that is missing or read-only.
    """
    return check_writable(check_format(path, VIDEO_FORMATS, "video"))


def render_video(
    traj: Trajectory,
    path: str | Path,
    *,
    fps: int = 30,
    width: int = 640,
    height: int = 480,
    camera: str | None = None,
    mjcf: str | Path | None = None,
    before: Callable[[Any, int], None] | None = None,
    overlay: Callable[[Any, int], None] | None = None,
) -> Path:
    """Render a trajectory to a video file with MuJoCo, headless.

    Parameters
    ----------
    traj
        The run to show (``traj.robot`` picks the model; ``traj.meta["scenario"]``, when
        set, is written beside the time).
    path
        The video file: ``.mp4`` (H.264 through imageio-ffmpeg) or ``.gif``.
    fps
        Frames per second of simulated time (the video plays in real time).
    width, height
        Frame size in pixels (even numbers; ``.mp4`` needs them so).
    camera
        A camera of the model by name; default ``side`` (gymnast), ``front`` (humanoid), else
        a free camera framing the model.
    mjcf
        An MJCF document (text) or file to draw instead of ``traj.robot``'s.
    before, overlay
        Called for each frame with (a free camera, the sample index) before the scene is
        made (a camera that follows the robot; ``camera`` is then ignored), and with (the
        scene, the sample index) after (markers added with ``mjv_initGeom``).

    Returns
    -------
    Path
        ``path``, once the last frame is written.

    Raises
    ------
    InputError
        For an unsupported suffix, an unwritable folder, a bad size or frame rate. The file
        is written atomically: on any failure no partial file is left and an earlier file at
        ``path`` is kept.
    SimulationError
        If no offscreen OpenGL context can be made.

    Notes
    -----
    On a terminal a progress bar counts the frames (:func:`bioloid.viz.progress.progress`);
    in a pipe nothing is printed.

    Examples
    --------
    >>> render_video(traj, "handstand.mp4")  # doctest: +SKIP
    PosixPath('handstand.mp4')
    """
    path = check_video_path(path)
    suffix = path.suffix.lower()
    for name, v in (("width", width), ("height", height)):
        if not isinstance(v, int) or v < 16 or v > 4096 or v % 2:
            raise InputError(f"video {name} must be an even number of pixels in 16…4096, got {v!r}")
    if not (isinstance(fps, (int, float)) and 1 <= fps <= 240):
        raise InputError(f"video fps must be in 1…240, got {fps!r}")
    from bioloid.viz.progress import progress

    frames = progress(
        render_frames(
            traj,
            fps=fps,
            width=width,
            height=height,
            camera=camera,
            mjcf=mjcf,
            before=before,
            overlay=overlay,
        ),
        f"rendering {path.name}",
        total=len(frame_times(traj.t, fps)[0]) if len(traj) else None,
    )
    with atomic_path(path) as tmp:
        if suffix == ".mp4":
            _write_mp4(tmp, frames, fps)
        else:
            _write_gif(tmp, frames, fps)
    return path


def _write_mp4(tmp: Path, frames: Iterator[NDArray[np.uint8]], fps: float) -> None:
    import imageio_ffmpeg  # type: ignore[import-untyped]

    writer = None
    try:
        for frame in frames:
            if writer is None:
                h, w = frame.shape[:2]
                writer = imageio_ffmpeg.write_frames(
                    str(tmp),
                    (w, h),
                    fps=fps,
                    codec="libx264",
                    pix_fmt_in="rgb24",
                    pix_fmt_out="yuv420p",
                    quality=7,
                    macro_block_size=2,
                    output_params=["-movflags", "+faststart"],
                    ffmpeg_log_level="error",
                )
                writer.send(None)
            writer.send(np.ascontiguousarray(frame))
    finally:
        if writer is not None:
            writer.close()


def _write_gif(tmp: Path, frames: Iterator[NDArray[np.uint8]], fps: float) -> None:
    from PIL import Image

    images = [Image.fromarray(f).quantize(colors=128, dither=Image.Dither.NONE) for f in frames]
    images[0].save(
        tmp,
        format="GIF",
        save_all=True,
        append_images=images[1:],
        duration=round(1000 / fps),
        loop=0,
        optimize=False,
    )
