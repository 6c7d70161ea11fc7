"""The sampled-data closed loop: sensors → controller (ZOH at its ts) → actuators → plant.

``simulate`` is a pure function of its inputs: the plant is reset to ``q0``/``qd0``, the
controller reset, the sensor noise reseeded from ``seed``. It never raises on divergence:
a non-finite state, a joint past its limit or a fall ends the run with an :class:`Outcome`.

Fall criterion (documented in docs/simulation.md): the whole CoG more than ``fall_angle``
(default 30°) from the vertical through the bar, as seen from the bar.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from bioloid.control.base import Controller
from bioloid.dynamics import PlanarChain
from bioloid.errors import InputError
from bioloid.robots.model import ChainView
from bioloid.simulation.actuators import Actuator, IdealActuator
from bioloid.simulation.plants import Plant
from bioloid.simulation.sensors import SensorConfig, Sensors
from bioloid.simulation.trajectory import Trajectory

FloatArray = NDArray[np.float64]

#: Default fall criterion: CoG angle from the vertical through the bar (rad).
FALL_ANGLE = math.radians(30.0)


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
        Euclidean norm of q − q_ref at the end of the run (rad); q_ref is the controller's
        set point (``controller.q_ref`` if it has one, else the handstand).
    final_cog_angle
        The CoG's angle from the vertical at the end (rad).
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


def _steps(ts: float, h: float) -> int:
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
    fall_angle
        CoG angle from the vertical that counts as a fall (rad).
    check_limits
        End the run when an actuated joint passes its limit (§4.1).
    meta
        Extra metadata stored in the trajectory.

    Returns
    -------
    SimResult
        The trajectory (sampled at the controller's instants) and the outcome.
    """
    if not (isinstance(duration, (int, float)) and math.isfinite(duration) and duration > 0):
        raise InputError(f"duration must be a positive number of seconds, got {duration!r}")
    if not (math.isfinite(fall_angle) and 0 < fall_angle <= math.pi):
        raise InputError(f"fall_angle must be in (0, π] rad, got {fall_angle!r}")
    robot = plant.robot
    n = robot.n
    ts = float(controller.ts)
    k_sub = _steps(ts, plant.h)
    if not (isinstance(seed, (int, np.integer)) and not isinstance(seed, bool) and seed >= 0):
        raise InputError(f"seed must be an integer >= 0, got {seed!r}")
    n_samples = math.floor(duration / ts + 1e-9)
    if n_samples < 1:
        raise InputError(f"duration {duration!r} s is shorter than the sample time {ts!r} s")
    act_mask = np.array([j.actuated for j in robot.joints])
    check_log_memory(duration, ts, n, int(act_mask.sum()))
    if actuator is None:
        actuator = IdealActuator([max(j.servos, 1) * 1.0 for j in robot.joints if j.actuated])
    limit = np.asarray(getattr(actuator, "limit", np.full(int(act_mask.sum()), np.inf)))
    sens = Sensors(
        sensors or SensorConfig(), act_mask, robot.gyro_link, robot.gyro_resolution, seed
    )
    com_view: ChainView = "real" if getattr(plant, "com", "real") == "real" else "controller"
    cog_chain = PlanarChain(robot.view(com_view, friction=False))
    lower, upper = robot.lower, robot.upper

    plant.reset(q0, qd0)
    controller.reset()
    sens.reset(seed)
    ref = getattr(controller, "q_ref", None)
    q_ref = np.r_[math.pi / 2, np.zeros(n - 1)] if ref is None else np.asarray(ref, dtype=float)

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
        cog = cog_chain.com(q)
        phi = math.atan2(float(cog[0]), float(cog[1]))
        if abs(phi) > fall_angle:
            fell_at, last = t, k
            reason = (
                f"fell at {t:.2f} s: CoG {math.degrees(phi):+.0f}° from the vertical "
                f"(limit {math.degrees(fall_angle):.0f}°)"
            )
            break
        if check_limits:
            bad = np.flatnonzero(act_mask & ((q < lower) | (q > upper)))
            if bad.size:
                j = int(bad[0])
                fell_at, last = t, k
                reason = (
                    f"{robot.joints[j].name} past its limit at {t:.2f} s "
                    f"({math.degrees(q[j]):.1f}° outside {math.degrees(lower[j]):.1f}°"
                    f"…{math.degrees(upper[j]):.1f}°)"
                )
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
    err = float(np.linalg.norm(q_end - q_ref)) if np.all(np.isfinite(q_end)) else math.inf
    cog_end = cog_chain.com(q_end) if np.all(np.isfinite(q_end)) else np.array([np.nan, np.nan])
    balanced = fell_at is None
    if balanced:
        reason = f"balanced for {n_samples * dt:g} s"
    outcome = Outcome(
        balanced=balanced,
        fell_at=fell_at,
        peak_torque=peak,
        rms_torque=rms,
        final_error=err,
        final_cog_angle=float(math.atan2(float(cog_end[0]), float(cog_end[1]))),
        saturation=saturated / max(1, last + 1),
        reason=reason,
        duration=float(t_log[last]),
    )
    info = {
        "ts": ts,
        "plant_h": plant.h,
        "plant": type(plant).__name__,
        "controller": getattr(controller, "name", type(controller).__name__),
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
