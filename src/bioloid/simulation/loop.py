"""The sampled-data closed loop: sensors → controller (ZOH at its ts) → actuators → plant.

``simulate`` is a pure function of its inputs: the plant is reset to ``q0``/``qd0``, the
controller reset, the sensor noise reseeded from ``seed``. It never raises on divergence:
a non-finite state, or the task's failure (:mod:`bioloid.simulation.task`: for the
handstand a fall or a joint past its limit), ends the run with an :class:`Outcome`.

The task says what the run is for; the default is :class:`~bioloid.simulation.task.Handstand`
(documented in docs/simulation.md): the whole CoG more than ``fall_angle`` (default 30°)
from the vertical through the bar, as seen from the bar, is a fall.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from bioloid.control.base import Controller, controller_name
from bioloid.errors import InputError
from bioloid.simulation.actuators import Actuator, IdealActuator
from bioloid.simulation.plants import Plant
from bioloid.simulation.sensors import SensorConfig, Sensors
from bioloid.simulation.task import FALL_ANGLE, Handstand, Task
from bioloid.simulation.trajectory import Trajectory


@dataclass(frozen=True)
class Outcome:
    """How a closed-loop run ended.

    Attributes
    ----------
    balanced
        True if the robot stayed up (no fall, no limit, finite state) for the whole run.
    fell_at
        Time of the fall (s), or ``None``.
    peak_torque, rms_torque
        Per actuated joint, of the delivered torque (N·m).
    final_error
        The task's distance of the final angles from its set point (rad; the handstand:
        the Euclidean norm of q − q_ref, q_ref the controller's set point
        (:class:`~bioloid.control.base.HasSetPoint`) if it has one, else the handstand).
    final_cog_angle
        The task's final angle (rad; the handstand: the CoG's angle from the vertical).
    saturation
        Fraction of the samples at which some joint's request exceeded what it can deliver.
    reason
        One line: "balanced for 10 s", "fell at 3.42 s: CoG 30° from vertical", …
    duration
        Simulated time (s).
    """

    balanced: bool
    fell_at: float | None
    peak_torque: tuple[float, ...]
    rms_torque: tuple[float, ...]
    final_error: float
    final_cog_angle: float
    saturation: float
    reason: str
    duration: float

    def to_dict(self) -> dict[str, Any]:
        """The outcome as JSON-ready values (keys as in the CLI's ``--json``)."""
        return {
            "balanced": self.balanced,
            "fell_at": self.fell_at,
            "peak_torque": list(self.peak_torque),
            "rms_torque": list(self.rms_torque),
            "final_error": self.final_error,
            "final_cog_angle": self.final_cog_angle,
            "saturation": self.saturation,
            "reason": self.reason,
            "duration": self.duration,
        }


@dataclass(frozen=True)
class SimResult:
    """A run's trajectory and its outcome."""

    trajectory: Trajectory
    outcome: Outcome
    meta: dict[str, Any] = field(default_factory=dict)


def control_substeps(ts: float, h: float) -> int:
    """Plant steps of ``h`` in one control period ``ts``; an error unless ``ts`` is a whole
    multiple of ``h``."""
    k = round(ts / h)
    if k < 1 or abs(k * h - ts) > 1e-9 * max(ts, 1.0):
        raise InputError(
            f"controller ts = {ts!r} s must be a whole multiple of the plant step h = {h!r} s"
        )
    return int(k)


MAX_LOG_BYTES = 1 << 30
"""The most memory (bytes) the logs of one :func:`simulate` run may take: 1 GiB."""


def check_log_memory(duration: float, ts: float, n: int, n_inputs: int) -> int:
    """The bytes the logs of a run take; refuse a run whose logs exceed :data:`MAX_LOG_BYTES`.

    Parameters
    ----------
    duration, ts
        Simulated time and controller sample time (s).
    n, n_inputs
        Number of joints and of actuated joints.

    Raises
    ------
    InputError
        Naming the duration, the memory it would take, the limit and the longest duration
        that fits.
    """
    per_sample = 8 * (1 + 2 * n + 2 * n_inputs)
    samples = math.floor(duration / ts + 1e-9) + 1
    need = samples * per_sample
    if need > MAX_LOG_BYTES:
        longest = (MAX_LOG_BYTES // per_sample - 1) * ts
        raise InputError(
            f"duration {duration:g} s at Ts = {ts:g} s is {samples:,} samples: its logs would "
            f"take {need / 2**30:.3g} GiB, above the limit of {MAX_LOG_BYTES / 2**30:g} GiB; "
            f"expected a duration of at most {longest:.4g} s"
        )
    return need


def simulate(
    plant: Plant,
    controller: Controller,
    *,
    duration: float,
    q0: ArrayLike,
    qd0: ArrayLike | None = None,
    sensors: SensorConfig | None = None,
    actuator: Actuator | None = None,
    seed: int = 0,
    task: Task | None = None,
    fall_angle: float = FALL_ANGLE,
    check_limits: bool = True,
    meta: dict[str, Any] | None = None,
) -> SimResult:
    """Run ``controller`` on ``plant`` for ``duration`` seconds.

    Parameters
    ----------
    plant
        A :class:`~bioloid.simulation.plants.Plant` (planar or MuJoCo).
    controller
        A :class:`~bioloid.control.base.Controller`; its ``ts`` must be a multiple of the
        plant's step ``h``. Its output is held (ZOH) for ``ts``.
    duration
        Simulated time (s).
    q0, qd0
        Initial joint angles (rad, q1 absolute) and rates (default rest).
    sensors
        Sensor non-idealities (default: ideal).
    actuator
        Torque request → delivered torque (default: saturation at servos × 1 N·m).
    seed
        Seed of the sensor noise.
    task
        What the run is for: its set point and what ends it as a failure (default
        ``Handstand(fall_angle, check_limits)``).
    fall_angle, check_limits
        The default handstand's: the CoG angle from the vertical that counts as a fall
        (rad), and whether an actuated joint past its limit (§4.1) ends the run. Not used
        with a ``task``.
    meta
        Extra metadata stored in the trajectory.

    Returns
    -------
    SimResult
        The trajectory (sampled at the controller's instants) and the outcome.
    """
    if not (isinstance(duration, (int, float)) and math.isfinite(duration) and duration > 0):
        raise InputError(f"duration must be a positive number of seconds, got {duration!r}")
    if task is None:
        task = Handstand(fall_angle, check_limits)
    robot = plant.robot
    n = robot.n
    ts = float(controller.ts)
    k_sub = control_substeps(ts, plant.h)
    if not (isinstance(seed, (int, np.integer)) and not isinstance(seed, bool) and seed >= 0):
        raise InputError(f"seed must be an integer >= 0, got {seed!r}")
    n_samples = math.floor(duration / ts + 1e-9)
    if n_samples < 1:
        raise InputError(f"duration {duration!r} s is shorter than the sample time {ts!r} s")
    act_mask = np.array([j.actuated for j in robot.joints])
    check_log_memory(duration, ts, n, int(act_mask.sum()))
    if actuator is None:
        actuator = IdealActuator([max(j.servos, 1) * 1.0 for j in robot.joints if j.actuated])
    limit = np.asarray(actuator.limit)
    sens = Sensors(
        sensors or SensorConfig(), act_mask, robot.gyro_link, robot.gyro_resolution, seed
    )

    plant.reset(q0, qd0)
    controller.reset()
    sens.reset(seed)
    run = task.start(plant, controller)

    l_in = int(act_mask.sum())
    t_log = np.zeros(n_samples + 1)
    q_log = np.zeros((n_samples + 1, n))
    qd_log = np.zeros((n_samples + 1, n))
    u_log = np.zeros((n_samples + 1, l_in))
    uc_log = np.zeros((n_samples + 1, l_in))
    fell_at: float | None = None
    reason = ""
    saturated = 0
    last = n_samples
    dt = k_sub * plant.h
    for k in range(n_samples + 1):
        t = k * dt
        q, qd = plant.q, plant.qd
        t_log[k], q_log[k], qd_log[k] = t, q, qd
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))):
            fell_at, reason, last = t, f"diverged at {t:.3f} s: non-finite state", k
            break
        failed = run.failure(t, q, qd)
        if failed is not None:
            fell_at, reason, last = t, failed, k
            break
        meas = sens.measure(t, q, qd)
        u_cmd = np.asarray(controller.compute(t, meas), dtype=float).reshape(-1)
        if not np.all(np.isfinite(u_cmd)):
            fell_at, reason, last = t, f"diverged at {t:.3f} s: controller output not finite", k
            break
        u = np.asarray(actuator(u_cmd), dtype=float)
        uc_log[k], u_log[k] = u_cmd, u
        if np.any(np.abs(u_cmd) > limit + 1e-12):
            saturated += 1
        if k == n_samples:
            break
        plant.step(u, dt)
    sl = slice(0, last + 1)
    if fell_at is not None and last > 0:
        # the sample that ended the run has no control action of its own
        u_log[last], uc_log[last] = u_log[last - 1], uc_log[last - 1]
    u_run = u_log[sl]
    peak = tuple(float(v) for v in np.abs(u_run).max(axis=0))
    rms = tuple(float(v) for v in np.sqrt(np.mean(u_run**2, axis=0)))
    q_end = q_log[last]
    balanced = fell_at is None
    if balanced:
        reason = f"balanced for {n_samples * dt:g} s"
    outcome = Outcome(
        balanced=balanced,
        fell_at=fell_at,
        peak_torque=peak,
        rms_torque=rms,
        final_error=run.final_error(q_end),
        final_cog_angle=run.final_angle(q_end),
        saturation=saturated / max(1, last + 1),
        reason=reason,
        duration=float(t_log[last]),
    )
    info = {
        "ts": ts,
        "plant_h": plant.h,
        "plant": type(plant).__name__,
        "controller": controller_name(controller),
        "seed": seed,
        "balanced": balanced,
        "reason": reason,
        **(meta or {}),
    }
    traj = Trajectory(
        t=t_log[sl],
        q=q_log[sl],
        qd=qd_log[sl],
        u=u_log[sl],
        u_cmd=uc_log[sl],
        joint_names=tuple(j.name for j in robot.joints),
        actuated=tuple(bool(a) for a in act_mask),
        qpos=q_log[sl].copy(),
        robot=robot.name,
        meta=info,
    )
    return SimResult(trajectory=traj, outcome=outcome, meta=info)
