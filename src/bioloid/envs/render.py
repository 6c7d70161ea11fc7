"""Frames of the environments: MuJoCo offscreen (``rgb_array``) or its viewer (``human``).

The scene is the one ``bioloid simulate handstand --video`` draws (:mod:`bioloid.viz.video`):
the gymnast's MJCF (:func:`bioloid.robots.mjcf.gymnast_mjcf`) of the episode's robot, posed
with ``qpos = q`` (the MJCF's hinges are the thesis's coordinates) and seen from its ``side``
camera. The viz layer sits above the environments, so this module drives ``mujoco.Renderer``
itself rather than importing the video writer; it sets ``MUJOCO_GL=egl`` when unset, as the
video writer does, so frames render headless.

The humanoid's environment renders its own plant's model (:func:`offscreen_renderer`, the
model's ``front`` camera).

``human`` opens ``mujoco.viewer`` (passive) and needs a display: without ``DISPLAY`` or
``WAYLAND_DISPLAY`` the environment refuses it when it is made, in one line.
"""

from __future__ import annotations

import os
import sys
from typing import Any

import numpy as np
from numpy.typing import NDArray

from bioloid.errors import InputError, SimulationError
from bioloid.robots import ChainRobot
from bioloid.units import FloatArray


def has_display() -> bool:
    """Whether a window can be opened (an X or Wayland display is set)."""
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def mujoco_module(offscreen: bool) -> Any:
    """``mujoco``, imported with ``MUJOCO_GL=egl`` set when unset for offscreen frames."""
    if offscreen and "mujoco" not in sys.modules:
        os.environ.setdefault("MUJOCO_GL", "egl")
    import mujoco

    return mujoco


_mujoco = mujoco_module


def offscreen_renderer(model: Any, width: int, height: int) -> Any:
    """A ``mujoco.Renderer`` of ``width`` × ``height`` for ``model`` (its offscreen buffer
    enlarged to fit), or a one-line :class:`SimulationError` naming ``MUJOCO_GL``."""
    mujoco = mujoco_module(True)
    model.vis.global_.offwidth = max(int(model.vis.global_.offwidth), width)
    model.vis.global_.offheight = max(int(model.vis.global_.offheight), height)
    try:
        return mujoco.Renderer(model, height=height, width=width)
    except Exception as exc:  # the GL back-ends raise assorted types
        msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise SimulationError(
            f"cannot render offscreen (MUJOCO_GL={os.environ.get('MUJOCO_GL')!r}): "
            f"{msg}; set MUJOCO_GL=egl (or osmesa) before starting"
        ) from None


def check_frame_size(width: Any, height: Any) -> None:
    """Refuse a frame size that is not a whole number of pixels in 16…4096."""
    for name, v in (("width", width), ("height", height)):
        if isinstance(v, bool) or not isinstance(v, int) or not 16 <= v <= 4096:
            raise InputError(
                f"render {name} must be a whole number of pixels in 16…4096, got {v!r}"
            )


class Frames:
    """Frames of a MuJoCo model's data: an offscreen renderer, or a passive viewer window.

    Parameters
    ----------
    mode
        ``"rgb_array"`` or ``"human"``.
    width, height
        Frame size (pixels), for ``rgb_array``.

    Raises
    ------
    InputError
        A bad frame size, or ``human`` without a display.
    """

    def __init__(self, mode: str, width: int = 480, height: int = 360) -> None:
        check_frame_size(width, height)
        if mode == "human" and not has_display():
            raise InputError(
                "render_mode='human' needs a display (neither DISPLAY nor WAYLAND_DISPLAY is "
                "set); use render_mode='rgb_array' for frames"
            )
        self.mode = mode
        self.width, self.height = width, height
        self._renderer: Any = None
        self._window: Any = None

    def draw(self, model: Any, data: Any, camera: str) -> NDArray[np.uint8] | None:
        """The frame of ``data`` from ``camera`` (``rgb_array``), or the window updated and
        ``None`` (``human``); the renderer or the window opens on the first call."""
        if self.mode == "human":
            if self._window is None:
                from mujoco import viewer

                self._window = viewer.launch_passive(model, data)
            self._window.sync()
            return None
        if self._renderer is None:
            self._renderer = offscreen_renderer(model, self.width, self.height)
        self._renderer.update_scene(data, camera=camera)
        frame: NDArray[np.uint8] = np.asarray(self._renderer.render(), dtype=np.uint8)
        return frame.copy()

    def close(self) -> None:
        """Release the renderer or close the window (safe to call twice)."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._window is not None:
            self._window.close()
            self._window = None


class Viewer(Frames):
    """Shows a chain robot's posture: offscreen frames or a live viewer window (the
    parameters are :class:`Frames`'s), from the MJCF of the robot it is shown."""

    def __init__(self, mode: str, width: int = 480, height: int = 360) -> None:
        super().__init__(mode, width, height)
        self._robot: ChainRobot | None = None
        self._model: Any = None
        self._data: Any = None

    def _load(self, robot: ChainRobot) -> None:
        from bioloid.robots.mjcf import gymnast_mjcf

        mujoco = _mujoco(self.mode == "rgb_array")
        self.close()
        model = mujoco.MjModel.from_xml_string(gymnast_mjcf(robot))
        self._model, self._data = model, mujoco.MjData(model)
        self._robot = robot

    def show(self, robot: ChainRobot, q: FloatArray, t: float) -> NDArray[np.uint8] | None:
        """Pose ``robot`` at ``q``: the frame (``rgb_array``) or ``None`` (``human``)."""
        mujoco = _mujoco(self.mode == "rgb_array")
        if robot is not self._robot:
            self._load(robot)
        q_arr = np.asarray(q, dtype=float)
        self._data.qpos[: q_arr.size] = np.nan_to_num(q_arr)
        self._data.time = t
        mujoco.mj_forward(self._model, self._data)
        return self.draw(self._model, self._data, "side")

    def close(self) -> None:
        """Release the renderer or close the window (safe to call twice)."""
        super().close()
        self._robot = None
