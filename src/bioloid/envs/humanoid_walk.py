"""The humanoid walking on the floor, as Gymnasium's ``bioloid/HumanoidWalk-v0``.

The body, the servos, the action and the first 23 observation entries are those of
``bioloid/HumanoidStand-v0`` (:class:`~bioloid.envs.humanoid.HumanoidStandEnv`): 18 Goal
Positions as joint angles, written as whole ticks, one SYNC WRITE a step of ``ts``; the torso's
quantised gyroscopes and accelerometer and the 18 Present Positions. Three entries follow:
the velocity command, in the robot's axes (forward m/s, leftward m/s, turn rate rad/s, to the
left positive), as ``bioloid simulate walk`` takes it (``--vx``, ``--vy``, ``--yaw-rate``).

Reward per step, on the true state after it (v the torso's horizontal velocity in its heading
frame, ω_z its turn rate, c the command, tilt from the vertical, τ the 18 motor torques)::

    r = exp(−|v − c_xy|² / σ_v²) + ½·exp(−(ω_z − c_ω)² / σ_ω²)
        − tilt_cost · (tilt / FALL_TILT)² − torque_cost · mean((τ / 1 N·m)²)

with σ_v = 0.15 m/s and σ_ω = 0.5 rad/s (velocity tracking as legged-robot RL commonly
rewards it; σ_v the size of the torso's velocity swing within a step). Ends (``terminated``)
on the walk's own fall rule (:data:`bioloid.simulation.walk.FALL_TILT`,
:data:`~bioloid.simulation.walk.FALL_HEIGHT`: the torso over 45° from the vertical or its
origin under 0.18 m); ``truncated`` after ``duration``; ``info["is_success"]``: no fall. The
servos' compliance slope defaults to the walk's
(:class:`~bioloid.locomotion.stabilizer.StabilizerGains`, 16 ticks), so :class:`PosePolicy`
(any :class:`~bioloid.control.body.PoseController`, the closed-loop
:class:`~bioloid.locomotion.walker.WalkController` among them) steps the environment as
``run_pose_loop`` steps the plant (tested bit for bit).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np

from bioloid.control.body import BodyMeasurement, PoseController
from bioloid.envs.humanoid import HumanoidStandEnv
from bioloid.errors import InputError
from bioloid.locomotion.stabilizer import StabilizerGains
from bioloid.simulation.walk import FALL_HEIGHT, FALL_TILT
from bioloid.units import FloatArray

SIGMA_V = 0.15
"""Velocity tracking width (m/s): the torso's velocity swings by about ±0.15 m/s within a
step of the 0.2 m/s walk (its sway and the surge of each step), so a narrower width scores
the walk little above standing still."""
SIGMA_W = 0.5
"""Turn-rate tracking width (rad/s)."""
COMMAND_LIMIT = (0.3, 0.15, 1.0)
"""The largest command magnitudes the environment takes (m/s, m/s, rad/s)."""
_AXES = {"x": 0, "y": 1, "z": 2}


def _command(value: Any) -> FloatArray:
    try:
        c = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        c = np.zeros(0)
    if c.shape != (3,) or not np.all(np.isfinite(c)):
        raise InputError(
            f"command must be (vx m/s, vy m/s, yaw rate rad/s), three finite numbers, got {value!r}"
        )
    for v, lim, name in zip(c, COMMAND_LIMIT, ("vx", "vy", "yaw rate"), strict=True):
        if abs(v) > lim:
            raise InputError(f"command {name} {v:g} is beyond ±{lim:g}")
    return c


class HumanoidWalkEnv(HumanoidStandEnv):
    """``bioloid/HumanoidWalk-v0``: walk a velocity command on the AX-12 servo models.

    Parameters
    ----------
    command
        The velocity command (vx m/s, vy m/s, yaw rate rad/s), robot axes; a reset option
        ``{"command": (...)}`` changes it for one episode.
    duration
        Episode length (s).
    slope
        The servos' compliance slope (rad), a value or a (low, high) range; default the walk's.
    tilt_cost, torque_cost
        The reward's weights (see the module).
    **options
        Every other option of :class:`~bioloid.envs.humanoid.HumanoidStandEnv` (``randomize``,
        ``spread``, ``friction``, ``ts``, ``render_mode``, …).
    """

    def __init__(
        self,
        *,
        command: Sequence[float] = (0.2, 0.0, 0.0),
        duration: float = 10.0,
        slope: float | tuple[float, float] | None = None,
        tilt_cost: float = 1.0,
        torque_cost: float = 0.05,
        **options: Any,
    ) -> None:
        walk_slope = StabilizerGains().slope
        randomize = bool(options.get("randomize", False))
        if slope is None and not randomize:
            slope = walk_slope
        super().__init__(
            duration=duration, slope=slope, tilt_cost=tilt_cost, torque_cost=torque_cost, **options
        )
        self.command = _command(command)
        stand = self.observation_space
        assert isinstance(stand, gym.spaces.Box)
        lim = np.array(COMMAND_LIMIT)
        space: Any = gym.spaces.Box(
            np.r_[stand.low, -lim], np.r_[stand.high, lim], dtype=np.float64
        )
        self.observation_space = space
        self._obs_size = self._obs_size + 3
        self._episode_command = self.command

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[FloatArray, dict[str, Any]]:
        """Start an episode standing in the ready pose (option ``command``: this episode's)."""
        opts = dict(options or {})
        command = _command(opts.pop("command")) if "command" in opts else self.command
        if opts:
            raise InputError(f"unknown reset option(s) {sorted(opts)}; this env takes 'command'")
        self._episode_command = command
        return super().reset(seed=seed)

    def _observe(self) -> FloatArray:
        return np.concatenate([super()._observe(), self._episode_command])

    def _velocity(self) -> tuple[FloatArray, float]:
        """The torso's horizontal velocity in its heading frame (m/s) and turn rate (rad/s)."""
        assert self.plant is not None
        p = self.plant
        qvel = p.data.qvel
        psi = p.heading()
        c, s = math.cos(psi), math.sin(psi)
        v = np.array([c * qvel[0] + s * qvel[1], -s * qvel[0] + c * qvel[1]])
        omega_world = p.torso_rotation() @ np.asarray(qvel[3:6], dtype=float)
        return v, float(omega_world[2])

    def _info(self) -> dict[str, Any]:
        info = super()._info()
        v, w = self._velocity()
        info.update(velocity=v, yaw_rate=w, command=self._episode_command.copy())
        return info

    def _reward(self, tilt: float) -> float:
        assert self.plant is not None
        v, w = self._velocity()
        c = self._episode_command
        tau = self.plant.servos.torque
        return float(
            math.exp(-float(np.sum((v - c[:2]) ** 2)) / SIGMA_V**2)
            + 0.5 * math.exp(-((w - c[2]) ** 2) / SIGMA_W**2)
            - self.tilt_cost * (tilt / FALL_TILT) ** 2
            - self.torque_cost * float(np.mean(tau**2))
        )

    def _fell(self, tilt: float, height: float) -> bool:
        return tilt > FALL_TILT or height < FALL_HEIGHT

    def _fall_reason(self, t: float, tilt: float, height: float) -> str:
        return (
            f"fell at {t:.2f} s: torso tilted {math.degrees(tilt):.0f}° "
            f"(limit {math.degrees(FALL_TILT):.0f}°), its origin {height:.3f} m up "
            f"(limit {FALL_HEIGHT:g} m)"
        )


class PosePolicy:
    """A :class:`~bioloid.control.body.PoseController` as a policy of ``HumanoidWalk-v0`` or
    ``HumanoidStand-v0``: observation → the 18 goal angles.

    The observation's IMU entries go back into a :class:`~bioloid.control.body.BodyMeasurement`
    on the robot data's axes, its Present Positions as they are; the time is the step count
    times ``ts``. The command's compliance slope and torque enable are not actions of the
    environment: build the environment with the controller's slope (the walk's is its
    default). Call :meth:`reset` with the environment's.

    Parameters
    ----------
    controller
        The controller (its ``ts`` must be the environment's).
    env
        The environment (its robot data: the sensors' axes).
    """

    def __init__(self, controller: PoseController, env: gym.Env[Any, Any]) -> None:
        base = env.unwrapped
        if not isinstance(base, HumanoidStandEnv):
            raise InputError(f"PosePolicy needs a humanoid environment, got {type(base).__name__}")
        if abs(controller.ts - base.ts) > 1e-12:
            raise InputError(
                f"the controller's ts {controller.ts:g} s differs from the environment's "
                f"{base.ts:g} s"
            )
        self.controller = controller
        self.env = base
        self._k = 0

    def reset(self) -> None:
        """Reset the controller and the clock."""
        self.controller.reset()
        self._k = 0

    def __call__(self, obs: Any) -> FloatArray:
        """The goals for ``obs``."""
        r = self.env.nominal
        o = np.asarray(obs, dtype=float).reshape(-1)
        ng, na = len(r.gyro.axes), len(r.accel.axes)
        gyro, accel = np.zeros(3), np.zeros(3)
        for i, axis in enumerate(r.gyro.axes):
            gyro[_AXES[axis]] = o[i]
        for i, axis in enumerate(r.accel.axes):
            accel[_AXES[axis]] = o[ng + i]
        q = o[ng + na : ng + na + 18]
        meas = BodyMeasurement(t=self._k * self.controller.ts, q=q, gyro=gyro, accel=accel)
        self._k += 1
        goal: FloatArray = np.asarray(self.controller.compute(meas.t, meas).goal, dtype=float)
        return goal
