"""The whole-body loop: a :class:`~bioloid.control.body.PoseController` on the humanoid twin.

Each sample, every ``controller.ts`` seconds: the measurement from the plant (the servos'
Present Positions as joint angles, the torso's quantised IMU: :func:`measure`), the
controller's command, the command written to the servos (goals, compliance slope, torque
enable: :func:`apply`), then ``ts`` of physics. This is the loop the bus runner mirrors
(``run walk``): one SYNC READ, ``compute``, one SYNC WRITE, a period.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from bioloid.control.body import N_SERVOS, BodyMeasurement, PoseCommand, PoseController
from bioloid.errors import InputError
from bioloid.simulation.humanoid import HumanoidPlant

__all__ = ["apply", "measure", "run_pose_loop"]

_AXIS = {"x": 0, "y": 1, "z": 2}


def measure(plant: HumanoidPlant) -> BodyMeasurement:
    """What the servos and the torso's sensors report now (SI, servo-id order)."""
    ticks = plant.present_ticks()
    q = plant.robot.ticks_to_q([ticks[i] for i in plant.ids])
    imu = plant.read_imu()
    gyro = np.zeros(3)
    gyro[[_AXIS[a] for a in plant.robot.gyro.axes]] = imu.gyro
    accel = np.zeros(3)
    accel[[_AXIS[a] for a in plant.robot.accel.axes]] = imu.accel
    return BodyMeasurement(t=plant.t, q=q, gyro=gyro, accel=accel)


def apply(plant: HumanoidPlant, command: PoseCommand) -> None:
    """Write a command to the servos: goals, the slope where given, torque enable."""
    plant.set_goal_q(np.asarray(command.goal, dtype=float))
    if command.slope is not None:
        slope = np.asarray(command.slope, dtype=float)
        plant.servos.cw_slope[:] = slope
        plant.servos.ccw_slope[:] = slope
    plant.servos.torque_enabled[:] = bool(command.torque)


def run_pose_loop(
    plant: HumanoidPlant,
    controller: PoseController,
    duration: float,
    on_sample: Callable[[BodyMeasurement, PoseCommand], bool | None] | None = None,
    on_physics: Callable[[HumanoidPlant], None] | None = None,
) -> int:
    """Run ``controller`` on ``plant`` for ``duration`` seconds from the plant's clock.

    Parameters
    ----------
    plant
        The humanoid (its clock and state as they are).
    controller
        The whole-body controller (not reset here).
    duration
        Simulated time (s).
    on_sample
        Called after each sample's command is written, with the measurement and the
        command; returning ``True`` stops the loop (a fall, a goal reached).
    on_physics
        Called before every physics step ``h`` (an applied force, a torque record); the
        sample's ``ts`` is then stepped one ``h`` at a time (the same motion).

    Returns
    -------
    int
        The number of samples run.
    """
    ts = float(controller.ts)
    if not ts > 0:
        raise InputError(f"controller.ts must be > 0 s, got {ts!r}")
    if not duration >= 0:
        raise InputError(f"duration must be >= 0 s, got {duration!r}")
    n = round(duration / ts)
    n_h = round(ts / plant.h)
    if n_h < 1 or abs(n_h * plant.h - ts) > 1e-9 * max(ts, 1.0):
        raise InputError(f"controller.ts = {ts!r} s must be a whole multiple of h = {plant.h!r} s")
    t0 = plant.t
    for k in range(n):
        meas = measure(plant)
        cmd = controller.compute(meas.t - t0, meas)
        if np.shape(cmd.goal) != (N_SERVOS,):
            raise InputError(f"the controller returned {np.shape(cmd.goal)} goals, expected 18")
        apply(plant, cmd)
        if on_sample is not None and on_sample(meas, cmd):
            return k + 1
        if on_physics is None:
            plant.step(ts)
            continue
        for _ in range(n_h):
            on_physics(plant)
            plant.step()
    return n
