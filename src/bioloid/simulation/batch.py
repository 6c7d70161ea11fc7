"""The sampled-data closed loop of :func:`bioloid.simulation.loop.simulate`, compiled and
batched: N samples (each its own plant, start, servos and noise seed) in one call.

What runs compiled (Numba, :mod:`bioloid.dynamics.compiled`), per sample, the samples in
parallel on threads: the planar plant's RK4 (:class:`~bioloid.simulation.plants.PlanarPlant`),
the fall rule (non-finite state, CoG past ``fall_angle``, an actuated joint past its limit,
a non-finite controller output: checked at each control instant, in ``simulate``'s order),
the sensors (:class:`~bioloid.simulation.sensors.Sensors`: encoder, speed and gyro
quantisation, white noise), the linear state feedback ``u = −K·(x̂ − x_ref)`` of
:class:`~bioloid.control.controllers.StateFeedback` (the LQR and DLQR of chapter 6), and the
actuators (:class:`~bioloid.simulation.actuators.IdealActuator` saturation or
:class:`~bioloid.simulation.actuators.ServoActuator`: eq. 3.3's slope, command rounding,
dead zone, 1 N·m per servo), then the plant's torque clamp and ZOH over ``ts``.

Each sample gives the :class:`~bioloid.simulation.loop.Outcome` (and, with ``record``, the
:class:`~bioloid.simulation.trajectory.Trajectory`) that ``simulate`` gives for it: the same
operations in the same order. The sensor noise of sample i is drawn from
``numpy.random.default_rng(seeds[i])`` in ``Sensors``'s order (angles, rates, gyro at each
instant), before the run. A sample that falls stops (its state freezes, it costs nothing
more); the others go on. Other plants (MuJoCo) or controllers (with a state: the Kalman
filter, the identified controller, the MPC) are refused with an :class:`InputError`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numba
import numpy as np
from numpy.typing import ArrayLike

from bioloid.control.controllers import StateFeedback
from bioloid.dynamics import ChainView, PlanarChain
from bioloid.dynamics.compiled import ChainCoefficients
from bioloid.errors import InputError
from bioloid.simulation import _batch_kernel as _k
from bioloid.simulation.actuators import IdealActuator, ServoActuator
from bioloid.simulation.loop import Outcome, SimResult, control_substeps
from bioloid.simulation.plants import MujocoPlant, PlanarPlant
from bioloid.simulation.sensors import SensorConfig
from bioloid.simulation.task import FALL_ANGLE
from bioloid.simulation.trajectory import Trajectory
from bioloid.units import FloatArray


@dataclass(frozen=True)
class BatchResult:
    """N closed-loop runs.

    Attributes
    ----------
    outcomes
        Each sample's outcome, as :func:`~bioloid.simulation.loop.simulate` gives it.
    results
        Each sample's :class:`~bioloid.simulation.loop.SimResult` (trajectory and outcome)
        when run with ``record=True``, else ``None``.
    plant_steps
        RK4 steps integrated over the batch (a sample that falls stops counting).
    wall_time
        Seconds of the compiled loop (not the set-up).
    """

    outcomes: tuple[Outcome, ...]
    results: tuple[SimResult, ...] | None
    plant_steps: int
    wall_time: float
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def steps_per_second(self) -> float:
        """Plant steps per wall-clock second of the loop."""
        return self.plant_steps / self.wall_time if self.wall_time > 0 else math.inf


def max_threads() -> int:
    """The most threads the batched loop can use (Numba's ``NUMBA_NUM_THREADS``)."""
    return int(numba.config.NUMBA_NUM_THREADS)  # type: ignore[attr-defined]


def _each(value: Any, n: int, name: str) -> list[Any]:
    if isinstance(value, (list, tuple)):
        if len(value) != n:
            raise InputError(f"{name}: give one per sample ({n}), got {len(value)}")
        return list(value)
    return [value] * n


def _servo_rows(actuator: Any, nl: int, robot_limit: FloatArray) -> FloatArray:
    """The kernel's (9, l) actuator description of one sample."""
    rows = np.zeros((9, nl))
    if actuator is None:
        actuator = IdealActuator(robot_limit)
    if isinstance(actuator, ServoActuator):
        if len(actuator.joints) != nl:
            raise InputError(f"the servo actuator has {len(actuator.joints)} joints, expected {nl}")
        for r, jnt in enumerate(actuator.joints):
            rows[:7, r] = (
                1.0,
                jnt.servos,
                jnt.slope,
                jnt.full_scale,
                jnt.deadzone_units,
                jnt.max_torque,
                float(jnt.quantize),
            )
        rows[8] = actuator.limit
    elif isinstance(actuator, IdealActuator):
        rows[7] = np.broadcast_to(actuator.limit, (nl,))
        rows[8] = rows[7]
    else:
        raise InputError(
            f"the batched loop runs IdealActuator or ServoActuator, got {type(actuator).__name__}"
        )
    return rows


def simulate_batch(
    plants: Sequence[PlanarPlant | MujocoPlant],
    controllers: StateFeedback | Sequence[StateFeedback],
    *,
    duration: float,
    q0: ArrayLike,
    qd0: ArrayLike | None = None,
    sensors: SensorConfig | None = None,
    actuators: Any = None,
    seeds: int | Sequence[int] = 0,
    fall_angle: float = FALL_ANGLE,
    check_limits: bool = True,
    record: bool = False,
    threads: int | None = None,
) -> BatchResult:
    """Run N samples of :func:`~bioloid.simulation.loop.simulate` at once, compiled.

    Parameters
    ----------
    plants
        One :class:`~bioloid.simulation.plants.PlanarPlant` per sample (its robot, CoG view,
        friction and torque limit; all with the same step ``h``). They are read, not stepped.
    controllers
        A :class:`~bioloid.control.controllers.StateFeedback` for all samples or one per
        sample (the same ``ts``).
    duration
        Simulated time (s).
    q0, qd0
        Starts, shape (N, n) or (n,) for all (rates default rest).
    sensors
        The sensor options of every sample (default ideal).
    actuators
        ``None`` (saturation at servos × 1 N·m), an ``IdealActuator`` or ``ServoActuator``
        for all samples, or one per sample.
    seeds
        The noise seed of each sample (or one for all), as ``simulate``'s ``seed``.
    fall_angle, check_limits
        As ``simulate``.
    record
        Keep every sample's trajectory (memory N × samples × (2n + 2l) floats).
    threads
        Numba threads for the samples (default: Numba's, the machine's cores); 1 runs them
        on this thread without starting Numba's thread pool (safe in a forked process).

    Returns
    -------
    BatchResult
    """
    if not plants:
        raise InputError("simulate_batch: give at least one plant")
    nb = len(plants)
    mujoco = isinstance(plants[0], MujocoPlant)
    for p in plants:
        if not isinstance(p, MujocoPlant if mujoco else PlanarPlant):
            raise InputError(
                "the batched loop runs PlanarPlants or MujocoPlants (all of one kind), got "
                f"{type(p).__name__}"
            )
    if not (isinstance(duration, (int, float)) and math.isfinite(duration) and duration > 0):
        raise InputError(f"duration must be a positive number of seconds, got {duration!r}")
    if not (math.isfinite(fall_angle) and 0 < fall_angle <= math.pi):
        raise InputError(f"fall_angle must be in (0, π] rad, got {fall_angle!r}")
    ctrls = _each(controllers, nb, "controllers")
    for c in ctrls:
        if not isinstance(c, StateFeedback):
            raise InputError(
                "the batched loop runs linear state feedback (StateFeedback: lqr, dlqr), got "
                f"{type(c).__name__}"
            )
    h = plants[0].h
    if any(p.h != h for p in plants):
        raise InputError("every plant of a batch must have the same step h")
    ts = float(ctrls[0].ts)
    if any(float(c.ts) != ts for c in ctrls):
        raise InputError("every controller of a batch must have the same ts")
    k_sub = control_substeps(ts, h)
    n_samples = math.floor(duration / ts + 1e-9)
    if n_samples < 1:
        raise InputError(f"duration {duration!r} s is shorter than the sample time {ts!r} s")
    robots = [p.robot for p in plants]
    n = robots[0].n
    if any(r.n != n for r in robots):
        raise InputError("every plant of a batch must have the same number of joints")
    act = np.array([j.actuated for j in robots[0].joints])
    nl = int(act.sum())
    q0a = np.broadcast_to(np.asarray(q0, dtype=float), (nb, n))
    qd0a = np.zeros((nb, n)) if qd0 is None else np.broadcast_to(np.asarray(qd0), (nb, n))
    x0 = np.ascontiguousarray(np.concatenate([q0a, qd0a], axis=1), dtype=float)

    if mujoco:  # MuJoCo steps the plant (and clamps at its ctrlrange)
        coef = ChainCoefficients.from_chains([PlanarChain(r.view("real")) for r in robots[:1]])
        tmat = np.zeros((n, nl))
        tlim = np.zeros((nb, nl))
    else:
        planar = [p for p in plants if isinstance(p, PlanarPlant)]
        coef = ChainCoefficients.from_chains([p.chain for p in planar])
        tmat = np.ascontiguousarray(planar[0]._T, dtype=float)
        tlim = np.stack([np.broadcast_to(p.torque_limit, (nl,)) for p in planar]).astype(float)
    cog_chains = []
    for p, r in zip(plants, robots, strict=True):
        view: ChainView = "real" if p.com == "real" else "controller"
        cog_chains.append(PlanarChain(r.view(view, friction=False)))
    cog = np.stack(
        [
            np.stack([c.params.length, c.params.com_along, c.params.com_across, c.params.mass])
            for c in cog_chains
        ]
    )
    lower = np.stack([r.lower for r in robots])
    upper = np.stack([r.upper for r in robots])
    cfg = sensors or SensorConfig()
    gyro_links = {r.gyro_link for r in robots}
    if len(gyro_links) != 1:
        raise InputError("every robot of a batch must carry its gyro on the same link")
    gyro_link = gyro_links.pop()
    sens = np.array(
        [
            [
                float(cfg.encoder),
                float(cfg.gyro),
                cfg.encoder_resolution,
                cfg.speed_resolution,
                r.gyro_resolution if cfg.gyro_resolution is None else cfg.gyro_resolution,
                cfg.angle_noise,
                cfg.rate_noise,
                cfg.gyro_noise,
            ]
            for r in robots
        ]
    )
    seed_list = _each(seeds, nb, "seeds")
    cols = (n if cfg.angle_noise else 0) + (n if cfg.rate_noise else 0)
    cols += 1 if (cfg.gyro and cfg.gyro_noise) else 0
    if cols:
        # Sensors draws normal(0, std) = std·standard_normal from default_rng(seed), in turn
        noise = np.stack(
            [np.random.default_rng(s).standard_normal((n_samples + 1, cols)) for s in seed_list]
        )
    else:
        noise = np.zeros((nb, 1, 1))
    neg_k = np.ascontiguousarray(np.stack([-c.K for c in ctrls]), dtype=float)
    if neg_k.shape[1:] != (nl, 2 * n):
        raise InputError(f"controller gain must be {nl} × {2 * n}, got {neg_k.shape[1:]}")
    x_ref = np.stack([c.x_ref for c in ctrls]).astype(float)
    acts = _each(actuators, nb, "actuators")
    servo = np.stack(
        [
            _servo_rows(a, nl, np.array([max(j.servos, 1) * 1.0 for j in r.joints if j.actuated]))
            for a, r in zip(acts, robots, strict=True)
        ]
    )

    status = np.zeros(nb, dtype=np.int64)
    last = np.zeros(nb, dtype=np.int64)
    phi_end = np.zeros(nb)
    saturated = np.zeros(nb, dtype=np.int64)
    x_end = np.zeros((nb, 2 * n))
    peak = np.zeros((nb, nl))
    sumsq = np.zeros((nb, nl))
    rec_n = nb if record else 1
    rec_k = n_samples + 1 if record else 1
    x_log = np.zeros((rec_n, rec_k, 2 * n))
    u_log = np.zeros((rec_n, rec_k, nl))
    uc_log = np.zeros((rec_n, rec_k, nl))
    dt = k_sub * h
    if threads is not None:
        top = max_threads()
        if not (isinstance(threads, int) and 1 <= threads <= top):
            raise InputError(f"threads must be an integer in 1…{top}, got {threads!r}")
    args = (
        x0, n_samples, k_sub, dt, h,
        coef.P, coef.Q, coef.inertia, coef.h, coef.v, coef.friction, coef.s_inv_t,
        tmat, tlim, cog, float(fall_angle), bool(check_limits), act, lower, upper,
        sens, int(gyro_link), noise, neg_k, x_ref, servo,
        status, last, phi_end, saturated, x_end, peak, sumsq,
        bool(record), x_log, u_log, uc_log,
    )  # fmt: skip
    if mujoco:
        wall = _run_mujoco(plants, args)  # type: ignore[arg-type]
    elif threads == 1:
        # on this thread, without starting Numba's thread pool: GNU OpenMP's does not
        # survive a fork, and the Monte Carlo's worker processes are forked
        t0 = time.perf_counter()
        _k.closed_loop_serial(*args)
        wall = time.perf_counter() - t0
    else:
        old = numba.get_num_threads()
        if threads is not None:
            numba.set_num_threads(threads)
        # samples end at different times (falls): hand them out a few at a time
        old_chunk = numba.set_parallel_chunksize(4)
        t0 = time.perf_counter()
        try:
            _k.closed_loop(*args)
        finally:
            wall = time.perf_counter() - t0
            numba.set_num_threads(old)
            numba.set_parallel_chunksize(old_chunk)
    steps = int(np.minimum(last, n_samples).sum()) * k_sub
    outcomes = []
    results = []
    for i in range(nb):
        out = _outcome(
            int(status[i]), int(last[i]), float(phi_end[i]), x_end[i], n_samples, dt,
            peak[i], sumsq[i], int(saturated[i]), ctrls[i], cog_chains[i], robots[i], fall_angle,
        )  # fmt: skip
        outcomes.append(out)
        if record:
            results.append(
                _result(
                    out,
                    int(last[i]),
                    dt,
                    x_log[i],
                    u_log[i],
                    uc_log[i],
                    plants[i],
                    ctrls[i],
                    int(seed_list[i]),
                )
            )
    return BatchResult(
        outcomes=tuple(outcomes),
        results=tuple(results) if record else None,
        plant_steps=steps,
        wall_time=wall,
        meta={"samples": nb, "threads": threads, "ts": ts, "plant_h": h},
    )


def _run_mujoco(plants: Sequence[MujocoPlant], args: tuple[Any, ...]) -> float:
    """Each sample's loop with MuJoCo stepping the plant and the control instants compiled
    (:func:`_batch_kernel.instant`): no per-step allocation, the model, data and arrays
    looked up once, the state copied into a preallocated array; returns the wall time."""
    import mujoco

    (x0, n_samples, k_sub, _dt, _h, *_, cog, fall_angle, check, act, lower, upper, sens,
     gyro_link, noise, neg_k, x_ref, servo, status, last, phi_end, saturated, x_end, peak,
     sumsq, record, x_log, u_log, uc_log) = args  # fmt: skip
    instant, balanced, step = _k.mujoco_instant, _k.BALANCED, mujoco.mj_step
    n = x0.shape[1] // 2
    nl = neg_k.shape[1]
    t0 = time.perf_counter()
    for i, plant in enumerate(plants):
        plant.reset(x0[i, :n], x0[i, n:])
        model, data = plant.model, plant.data
        qpos, qvel, ctrl = data.qpos, data.qvel, data.ctrl
        x = np.empty(2 * n)
        qm, ucmd, u = np.empty(2 * n), np.empty(nl), np.zeros(nl)
        cog_i, lo_i, up_i, sens_i, noise_i = cog[i], lower[i], upper[i], sens[i], noise[i]
        k_i, ref_i, servo_i, peak_i, sq_i = neg_k[i], x_ref[i], servo[i], peak[i], sumsq[i]
        ul_i, ucl_i, xl_i = u_log[i], uc_log[i], x_log[i]
        st, lst, sat = balanced, n_samples, 0
        for k in range(n_samples + 1):
            st, detail, over = instant(
                k, qpos, qvel, ctrl, x, xl_i, cog_i, fall_angle, check, act, lo_i, up_i,
                sens_i, gyro_link, noise_i, k_i, ref_i, servo_i, qm, ucmd, u, peak_i, sq_i,
                record, ul_i, ucl_i,
            )  # fmt: skip
            if st != balanced:
                lst = k
                phi_end[i] = detail
                break
            sat += over
            if k == n_samples:
                break
            step(model, data, k_sub)
        if st != balanced and lst > 0:  # as run_sample: the last instant has no action
            sq_i += u * u
            if record:
                ul_i[lst], ucl_i[lst] = ul_i[lst - 1], ucl_i[lst - 1]
        status[i], last[i], saturated[i] = st, lst, sat
        x_end[i] = x
    return time.perf_counter() - t0


def simulate_compiled(
    plant: PlanarPlant | MujocoPlant,
    controller: StateFeedback,
    *,
    duration: float,
    q0: ArrayLike,
    qd0: ArrayLike | None = None,
    sensors: SensorConfig | None = None,
    actuator: Any = None,
    seed: int = 0,
    fall_angle: float = FALL_ANGLE,
    check_limits: bool = True,
    threads: int | None = 1,
) -> SimResult:
    """:func:`~bioloid.simulation.loop.simulate` for one run, compiled: the same arguments
    and the same :class:`SimResult` (a batch of one, recorded, on one thread)."""
    res = simulate_batch(
        [plant],
        controller,
        duration=duration,
        q0=np.asarray(q0, dtype=float)[None],
        qd0=None if qd0 is None else np.asarray(qd0, dtype=float)[None],
        sensors=sensors,
        actuators=actuator,
        seeds=seed,
        fall_angle=fall_angle,
        check_limits=check_limits,
        record=True,
        threads=threads,
    )
    assert res.results is not None
    return res.results[0]


def _outcome(
    status: int,
    last: int,
    phi: float,
    x_end: FloatArray,
    n_samples: int,
    dt: float,
    peak: FloatArray,
    sumsq: FloatArray,
    saturated: int,
    controller: StateFeedback,
    cog_chain: PlanarChain,
    robot: Any,
    fall_angle: float,
) -> Outcome:
    """One sample's :class:`Outcome`, worded as ``simulate`` words it."""
    n = robot.n
    t = last * dt
    q_end = x_end[:n]
    if status == _k.NONFINITE:
        reason = f"diverged at {t:.3f} s: non-finite state"
    elif status == _k.COG:
        reason = (
            f"fell at {t:.2f} s: CoG {math.degrees(phi):+.0f}° from the vertical "
            f"(limit {math.degrees(fall_angle):.0f}°)"
        )
    elif status == _k.LIMIT:
        j = int(phi)
        lo, hi = robot.lower[j], robot.upper[j]
        reason = (
            f"{robot.joints[j].name} past its limit at {t:.2f} s "
            f"({math.degrees(q_end[j]):.1f}° outside {math.degrees(lo):.1f}°"
            f"…{math.degrees(hi):.1f}°)"
        )
    elif status == _k.UNBOUNDED:
        reason = f"diverged at {t:.3f} s: controller output not finite"
    else:
        reason = f"balanced for {n_samples * dt:g} s"
    finite = bool(np.all(np.isfinite(q_end)))
    err = float(np.linalg.norm(q_end - controller.q_ref)) if finite else math.inf
    cog_end = cog_chain.com(q_end) if finite else np.array([np.nan, np.nan])
    return Outcome(
        balanced=status == _k.BALANCED,
        fell_at=None if status == _k.BALANCED else t,
        peak_torque=tuple(float(v) for v in peak),
        rms_torque=tuple(float(v) for v in np.sqrt(sumsq / (last + 1))),
        final_error=err,
        final_cog_angle=float(math.atan2(float(cog_end[0]), float(cog_end[1]))),
        saturation=saturated / max(1, last + 1),
        reason=reason,
        duration=float(t),
    )


def _result(
    out: Outcome,
    last: int,
    dt: float,
    x_log: FloatArray,
    u_log: FloatArray,
    uc_log: FloatArray,
    plant: PlanarPlant | MujocoPlant,
    controller: StateFeedback,
    seed: int,
) -> SimResult:
    """One sample's :class:`SimResult` with the trajectory and metadata ``simulate`` gives."""
    robot = plant.robot
    n = robot.n
    sl = slice(0, last + 1)
    info = {
        "ts": float(controller.ts),
        "plant_h": plant.h,
        "plant": type(plant).__name__,
        "controller": getattr(controller, "name", type(controller).__name__),
        "seed": seed,
        "balanced": out.balanced,
        "reason": out.reason,
    }
    q = x_log[sl, :n].copy()
    traj = Trajectory(
        t=np.arange(last + 1, dtype=np.float64) * dt,
        q=q,
        qd=x_log[sl, n:].copy(),
        u=u_log[sl].copy(),
        u_cmd=uc_log[sl].copy(),
        joint_names=tuple(j.name for j in robot.joints),
        actuated=tuple(bool(j.actuated) for j in robot.joints),
        qpos=q.copy(),
        robot=robot.name,
        meta=info,
    )
    return SimResult(trajectory=traj, outcome=out, meta=info)
