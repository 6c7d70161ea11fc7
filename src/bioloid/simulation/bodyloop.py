"""The humanoid's sampled-data loop: any :class:`~bioloid.control.body.PoseController` on
:class:`~bioloid.simulation.humanoid.HumanoidPlant`, as the bus carries it.

Each sample ``k`` (every ``controller.ts`` seconds):

1. the measurement, as the bus reads it: the 18 Present Positions (ticks) turned into joint
   angles by the robot data (``HumanoidRobot.ticks_to_q``), the torso's IMU counts
   (``plant.read_imu()``) into rad/s and m/s² (:func:`body_measurement`);
2. ``controller.compute(k·ts, measurement)``;
3. the command, as the registers take it: Torque Enable, the compliance slopes rounded to
   the register's ticks (:func:`slope_ticks`), the goals rounded to ticks
   (:func:`goal_ticks`);
4. ``ts`` of physics, the servos holding those registers.

The bus runner (:mod:`bioloid.run.body`) makes the same conversions with the same
functions, so on a lockstep bus its run equals this one bit for bit
(tests/run/test_body_bus.py).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from bioloid.control.body import N_SERVOS, BodyMeasurement, PoseCommand, PoseController
from bioloid.errors import InputError
from bioloid.robots.humanoid import HumanoidRobot
from bioloid.simulation.humanoid import HumanoidPlant
from bioloid.units import POSITION_MAX_TICK, RAD_PER_TICK, FloatArray

IntArray = NDArray[np.int64]

_AXES = {"x": 0, "y": 1, "z": 2}
SLOPE_MIN, SLOPE_MAX = 1, 254
"""The compliance-slope register's range (ticks)."""


def goal_ticks(robot: HumanoidRobot, goal: ArrayLike) -> IntArray:
    """The Goal Position registers (ticks, id order) for joint angles ``goal`` (rad): the
    nearest tick, within 0..1023."""
    t = np.rint(robot.q_to_ticks(goal))
    out: IntArray = np.clip(t, 0, POSITION_MAX_TICK).astype(np.int64)
    return out


def slope_ticks(slope: ArrayLike) -> IntArray:
    """The compliance-slope registers (ticks, 1..254) for slopes in rad."""
    t = np.rint(np.asarray(slope, dtype=float) / RAD_PER_TICK)
    out: IntArray = np.clip(t, SLOPE_MIN, SLOPE_MAX).astype(np.int64)
    return out


def body_measurement(
    robot: HumanoidRobot,
    t: float,
    ticks: Sequence[int] | IntArray,
    gyro_counts: Sequence[int] | IntArray,
    accel_counts: Sequence[int] | IntArray,
) -> BodyMeasurement:
    """The measurement from what the bus reads.

    Parameters
    ----------
    robot
        The humanoid data (zeros, directions, the sensors' axes and resolutions).
    t
        Sample time (s).
    ticks
        Present Position of the 18 servos (id order).
    gyro_counts
        The gyroscopes' counts, one per axis of ``robot.gyro.axes`` (roll about x, pitch
        about z on the kit).
    accel_counts
        The accelerometer's counts, one per axis of ``robot.accel.axes``.
    """
    q = robot.ticks_to_q(np.asarray(ticks, dtype=float))
    gyro = np.zeros(3)
    gc = np.asarray(gyro_counts, dtype=np.int64)
    ac = np.asarray(accel_counts, dtype=np.int64)
    if gc.shape != (len(robot.gyro.axes),) or ac.shape != (len(robot.accel.axes),):
        raise InputError(
            f"expected {len(robot.gyro.axes)} gyro and {len(robot.accel.axes)} accelerometer "
            f"counts, got {gc.shape} and {ac.shape}"
        )
    for axis, c in zip(robot.gyro.axes, gc, strict=True):
        gyro[_AXES[axis]] = float(c) * robot.gyro.resolution
    accel = np.zeros(3)
    for axis, c in zip(robot.accel.axes, ac, strict=True):
        accel[_AXES[axis]] = float(c) * robot.accel.resolution
    return BodyMeasurement(t=float(t), q=q, gyro=gyro, accel=accel)


def measure(plant: HumanoidPlant, t: float) -> tuple[BodyMeasurement, IntArray]:
    """The plant's measurement now (one draw of the IMU's noise), and the ticks it read."""
    present = plant.present_ticks()
    ticks = np.array([present[i] for i in plant.ids], dtype=np.int64)
    imu = plant.read_imu()
    return body_measurement(plant.robot, t, ticks, imu.gyro_counts, imu.accel_counts), ticks


def apply_command(plant: HumanoidPlant, command: PoseCommand) -> IntArray:
    """Write ``command`` to the plant's registers as the bus does; returns the goal ticks."""
    goals = goal_ticks(plant.robot, command.goal)
    plant.set_torque_enabled(bool(command.torque))
    if command.slope is not None:
        s = slope_ticks(command.slope) * RAD_PER_TICK
        plant.servos.cw_slope[:] = s
        plant.servos.ccw_slope[:] = s
    plant.set_goal_ticks([int(g) for g in goals])
    return goals


@dataclass(frozen=True)
class PoseLoopResult:
    """What :func:`run_pose_loop` logged, one row a sample.

    Attributes
    ----------
    t
        Sample times (s), shape (n,).
    ticks
        Present Positions read (ticks, id order), (n, 18).
    q
        The measured joint angles (rad), (n, 18).
    gyro, accel
        The measured torso rates (rad/s) and specific forces (m/s²), (n, 3).
    goal
        The goals written (ticks), (n, 18).
    torque
        Torque Enable written, (n,).
    state
        The plant's true ``(t, qpos, qvel)`` at each sample, before its command, (n, 1+nq+nv).
    final_state
        The true ``(t, qpos, qvel)`` at the end, ``n·ts``.
    """

    t: FloatArray
    ticks: IntArray
    q: FloatArray
    gyro: FloatArray
    accel: FloatArray
    goal: IntArray
    torque: NDArray[np.bool_]
    state: FloatArray
    final_state: FloatArray


def _state(plant: HumanoidPlant) -> list[float]:
    d = plant.data
    return [plant.t, *d.qpos.tolist(), *d.qvel.tolist()]


def run_pose_loop(
    plant: HumanoidPlant,
    controller: PoseController,
    duration: float,
    on_sample: Callable[[int, BodyMeasurement, PoseCommand], bool | None] | None = None,
    on_physics: Callable[[HumanoidPlant], None] | None = None,
) -> PoseLoopResult:
    """Run ``controller`` on ``plant`` for ``round(duration / ts)`` samples (module docstring).

    Parameters
    ----------
    plant
        The humanoid, where it starts (it is not reset).
    controller
        Any :class:`PoseController`; it is reset first. Its ``ts`` must be a whole number of
        plant steps.
    duration
        Seconds to run (the last sample's command is held until ``n·ts``).
    on_sample
        Called with ``(k, measurement, command)`` after each command; returning ``True``
        stops the loop there (a fall, a goal reached: the log ends with that sample).
    on_physics
        Called with the plant before every physics step ``h`` (an applied force, a torque
        record); the sample's ``ts`` is then stepped one ``h`` at a time (the same motion).

    Raises
    ------
    InputError
        A bad duration, or a controller ``ts`` that is not a whole number of plant steps.
    """
    ts = float(controller.ts)
    if not (math.isfinite(ts) and ts > 0):
        raise InputError(f"controller ts must be a positive number of seconds, got {ts!r}")
    if not (isinstance(duration, (int, float)) and math.isfinite(duration) and duration > 0):
        raise InputError(f"duration must be a positive number of seconds, got {duration!r}")
    n = max(1, round(duration / ts))
    controller.reset()
    rows: dict[str, list[object]] = {k: [] for k in ("t", "ticks", "q", "g", "a", "goal", "tq")}
    state = []
    for k in range(n):
        t = k * ts
        meas, ticks = measure(plant, t)
        cmd = controller.compute(t, meas)
        if not isinstance(cmd, PoseCommand):
            raise InputError(f"controller.compute must return a PoseCommand, got {cmd!r}")
        state.append(_state(plant))
        goals = apply_command(plant, cmd)
        for key, v in zip(
            rows, (t, ticks, meas.q, meas.gyro, meas.accel, goals, cmd.torque), strict=True
        ):
            rows[key].append(v)
        if on_sample is not None and on_sample(k, meas, cmd):
            n = k + 1
            break
        if on_physics is None:
            plant.step(ts)
            continue
        n_h = round(ts / plant.h)
        if n_h < 1 or abs(n_h * plant.h - ts) > 1e-9 * max(ts, 1.0):
            raise InputError(
                f"controller ts = {ts!r} s must be a whole multiple of h = {plant.h!r} s"
            )
        for _ in range(n_h):
            on_physics(plant)
            plant.step()
    return PoseLoopResult(
        t=np.array(rows["t"], dtype=float),
        ticks=np.array(rows["ticks"], dtype=np.int64).reshape(n, N_SERVOS),
        q=np.array(rows["q"], dtype=float),
        gyro=np.array(rows["g"], dtype=float),
        accel=np.array(rows["a"], dtype=float),
        goal=np.array(rows["goal"], dtype=np.int64),
        torque=np.array(rows["tq"], dtype=bool),
        state=np.array(state, dtype=float),
        final_state=np.array(_state(plant), dtype=float),
    )


__all__ = [
    "SLOPE_MAX",
    "SLOPE_MIN",
    "PoseLoopResult",
    "apply_command",
    "body_measurement",
    "goal_ticks",
    "measure",
    "run_pose_loop",
]
