"""The arrays of a batch of :mod:`bioloid.simulation.batch`'s closed loops, shared by its
kernels (the linear law, the robust controller, the excitation of the hanging test): the
plants' coefficients, starts, fall rule, sensors, servos and noise, the outputs, and each
sample's :class:`~bioloid.simulation.loop.Outcome` and trajectory, worded as ``simulate``
words them."""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numba
import numpy as np
from numpy.typing import ArrayLike

from bioloid.dynamics import ChainView, PlanarChain
from bioloid.dynamics.compiled import ChainCoefficients
from bioloid.errors import InputError
from bioloid.simulation import _batch_kernel as _k
from bioloid.simulation.actuators import IdealActuator, ServoActuator
from bioloid.simulation.loop import Outcome, SimResult, control_substeps
from bioloid.simulation.plants import MujocoPlant, PlanarPlant
from bioloid.simulation.sensors import SensorConfig
from bioloid.simulation.trajectory import Trajectory
from bioloid.units import FloatArray

if TYPE_CHECKING:
    from bioloid.simulation.batch import BatchResult


def _each(value: Any, n: int, name: str) -> list[Any]:
    if isinstance(value, (list, tuple)):
        if len(value) != n:
            raise InputError(f"{name}: give one per sample ({n}), got {len(value)}")
        return list(value)
    return [value] * n


def _cog_view(plant: Any) -> ChainView:
    return "real" if plant.com == "real" else "controller"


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


@dataclass
class LoopArrays:
    """What a batch's compiled loop reads and writes, besides the controller's arrays: the
    plants' coefficients, starts, fall rule, sensors, servos and noise, and the outputs
    (built by :func:`loop_arrays`; the kernels' argument order is the law, :meth:`plant_args`,
    the controller's groups, :meth:`out_args`)."""

    plants: Sequence[Any]
    robots: list[Any]
    cog_chains: list[PlanarChain]
    seeds: list[int]
    n: int
    nl: int
    n_samples: int
    k_sub: int
    h: float
    ts: float
    fall_angle: float
    check_limits: bool
    record: bool
    mujoco: bool
    x0: FloatArray
    coef: ChainCoefficients
    tmat: FloatArray
    tlim: FloatArray
    cog: FloatArray
    act: Any
    lower: FloatArray
    upper: FloatArray
    sens: FloatArray
    gyro_link: int
    noise: FloatArray
    servo: FloatArray
    outputs: dict[str, Any]

    @property
    def dt(self) -> float:
        """The control period as the loop steps it (k_sub · h)."""
        return self.k_sub * self.h

    def plant_args(self) -> tuple[Any, ...]:
        """The kernels' leading arguments: the starts, and the plant, fall and sensing
        groups (:mod:`bioloid.simulation._batch_kernel`)."""
        c = self.coef
        return (
            self.x0,
            (self.n_samples, self.k_sub, self.h, c.P, c.Q, c.inertia, c.h, c.v, c.friction,
             c.s_inv_t, self.tmat, self.tlim),
            (self.cog, float(self.fall_angle), bool(self.check_limits), self.act, self.lower,
             self.upper),
            (self.sens, int(self.gyro_link), self.noise),
        )  # fmt: skip

    def out_args(self) -> tuple[Any, ...]:
        """The kernels' trailing arguments: the acts group (the servos, the torques' peaks,
        Σu² and logs) and what each sample ends with, with the state's log."""
        o = self.outputs
        return (
            (self.servo, o["peak"], o["sumsq"], bool(self.record), o["u_log"], o["uc_log"]),
            (o["status"], o["last"], o["phi_end"], o["saturated"], o["x_end"], o["x_log"]),
        )  # fmt: skip

    def result(self, controllers: Sequence[Any], wall: float, threads: int | None) -> BatchResult:
        """The :class:`~bioloid.simulation.batch.BatchResult` of the filled outputs (each
        sample's outcome worded as ``simulate`` words it; ``controllers`` give the set point
        and the metadata)."""
        from bioloid.simulation.batch import BatchResult

        o = self.outputs
        last, n_samples, dt = o["last"], self.n_samples, self.dt
        steps = int(np.minimum(last, n_samples).sum()) * self.k_sub
        outcomes = []
        results = []
        cogs = _coms(self.cog_chains, o["x_end"][:, : self.n])
        for i in range(len(self.plants)):
            out = _outcome(
                int(o["status"][i]), int(last[i]), float(o["phi_end"][i]), o["x_end"][i],
                n_samples, dt, o["peak"][i], o["sumsq"][i], int(o["saturated"][i]),
                controllers[i], cogs[i], self.robots[i], self.fall_angle,
            )  # fmt: skip
            outcomes.append(out)
            if self.record:
                results.append(
                    _result(
                        out,
                        int(last[i]),
                        dt,
                        o["x_log"][i],
                        o["u_log"][i],
                        o["uc_log"][i],
                        self.plants[i],
                        controllers[i],
                        int(self.seeds[i]),
                    )
                )
        return BatchResult(
            outcomes=tuple(outcomes),
            results=tuple(results) if self.record else None,
            plant_steps=steps,
            wall_time=wall,
            meta={
                "samples": len(self.plants),
                "threads": threads,
                "ts": self.ts,
                "plant_h": self.h,
            },
        )


#: The controller's arrays of :mod:`bioloid.simulation._robust_kernel`'s ``ctrl`` and
#: ``mpc`` groups, in their order (``counts`` is the kernel's output).
CTRL_KEYS = ("flags", "vecs", "mats", "kgain", "act_idx", "ts", "ref", "qm_log")
MPC_KEYS = (
    "cl_in", "cl_st", "lims", "f", "sphi", "g_slack", "n_open", "rows", "lbz", "ubz", "j0",
    "ufall", "jm", "rr", "active", "info", "counts", "max_iter", "refresh",
)  # fmt: skip


def law_arrays(nb: int, nl: int, width: int) -> dict[str, Any]:
    """The controller's arrays of a batch of ``nb`` samples, ``nl`` inputs, the vectors
    ``width`` long, zero (and one-entry placeholders for the MPC's: the law fills in those
    it uses)."""
    two = np.zeros((nb, 1, 1))
    one = np.zeros((nb, 1))
    return {
        "flags": np.zeros((nb, 4), dtype=np.int64), "vecs": np.zeros((nb, 6, width)),
        "mats": np.zeros((nb, 4, 1, 1)), "kgain": two, "act_idx": np.zeros(nl, dtype=np.int64),
        "ts": 0.0, "ref": np.zeros((nb, 1, 1)), "qm_log": np.zeros((nb, 1, 1)),
        "cl_in": two, "cl_st": two, "lims": np.zeros((nb, 4, 1)), "f": two, "sphi": two,
        "g_slack": one, "n_open": 0, "rows": two, "lbz": one, "ubz": one, "j0": two,
        "ufall": np.zeros((nb, 2, nl)), "jm": two, "rr": two,
        "active": np.zeros((nb, 1), dtype=np.int64), "info": np.zeros((nb, 4), dtype=np.int64),
        "counts": np.zeros((nb, 2), dtype=np.int64), "max_iter": 1, "refresh": 0,
    }  # fmt: skip


def run_law(law: int, lp: LoopArrays, arrays: dict[str, Any], threads: int | None) -> float:
    """Run the batch's loop (:mod:`bioloid.simulation._robust_kernel`) under ``law`` with
    the controller's ``arrays`` (:func:`law_arrays`'s keys); returns its wall time."""
    from bioloid.simulation import _robust_kernel as _rk

    x0, *groups = lp.plant_args()
    groups += [tuple(arrays[k] for k in CTRL_KEYS), tuple(arrays[k] for k in MPC_KEYS)]
    groups += lp.out_args()
    args = (x0, *(a for g in groups for a in g))
    return run_kernel(*_rk.LOOPS[law], args, threads)


def run_kernel(parallel: Any, serial: Any, args: tuple[Any, ...], threads: int | None) -> float:
    """Run a batch kernel (``serial`` on this thread for ``threads=1``, else ``parallel`` on
    Numba's threads, handed out 4 samples at a time); returns its wall time."""
    if threads == 1:
        # on this thread, without starting Numba's thread pool: GNU OpenMP's does not
        # survive a fork, and the Monte Carlo's worker processes are forked
        t0 = time.perf_counter()
        serial(*args)
        return time.perf_counter() - t0
    old = numba.get_num_threads()
    if threads is not None:
        numba.set_num_threads(threads)
    # samples end at different times (falls): hand them out a few at a time
    old_chunk = numba.set_parallel_chunksize(4)
    t0 = time.perf_counter()
    try:
        parallel(*args)
    finally:
        wall = time.perf_counter() - t0
        numba.set_num_threads(old)
        numba.set_parallel_chunksize(old_chunk)
    return wall


def loop_arrays(
    plants: Sequence[PlanarPlant | MujocoPlant],
    controllers: Sequence[Any],
    *,
    duration: float,
    q0: ArrayLike,
    qd0: ArrayLike | None,
    sensors: SensorConfig | None,
    actuators: Any,
    seeds: int | Sequence[int],
    fall_angle: float,
    check_limits: bool,
    record: bool,
    threads: int | None,
) -> LoopArrays:
    """Check a batch's arguments (those of :func:`simulate_batch`; ``controllers`` one per
    plant, each with ``ts``) and build its :class:`LoopArrays`."""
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
    ctrls = list(controllers)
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
    # the fall rule's chain: a planar plant's own (its friction plays no part in the CoG)
    cog_chains = [
        p.chain if isinstance(p, PlanarPlant) else PlanarChain(r.view(_cog_view(p), friction=False))
        for p, r in zip(plants, robots, strict=True)
    ]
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
    if threads is not None:
        top = int(numba.config.NUMBA_NUM_THREADS)  # type: ignore[attr-defined]
        if not (isinstance(threads, int) and 1 <= threads <= top):
            raise InputError(f"threads must be an integer in 1…{top}, got {threads!r}")
    return LoopArrays(
        plants=plants, robots=robots, cog_chains=cog_chains, seeds=[int(v) for v in seed_list],
        n=n, nl=nl, n_samples=n_samples, k_sub=k_sub, h=h, ts=ts, fall_angle=fall_angle,
        check_limits=check_limits, record=record, mujoco=mujoco, x0=x0, coef=coef, tmat=tmat,
        tlim=tlim, cog=cog, act=act, lower=lower, upper=upper, sens=sens,
        gyro_link=gyro_link, noise=noise, servo=servo,
        outputs={
            "status": status, "last": last, "phi_end": phi_end, "saturated": saturated,
            "x_end": x_end, "peak": peak, "sumsq": sumsq, "x_log": x_log, "u_log": u_log,
            "uc_log": uc_log,
        },
    )  # fmt: skip


def _coms(chains: Sequence[PlanarChain], q: FloatArray) -> FloatArray:
    """Each chain's CoG (:meth:`PlanarChain.com`) at its row of ``q`` (N, n), as one
    array expression: :meth:`~PlanarChain.com`'s operations, row by row the same
    (``tests/simulation/test_batch.py`` compares every outcome's final CoG angle)."""
    length, along, across, mass = (
        np.stack([getattr(c.params, f) for c in chains])
        for f in ("length", "com_along", "com_across", "mass")
    )
    th = np.cumsum(q, axis=-1)
    cos, sin = np.cos(th), np.sin(th)
    seg = length[:, None, :] * np.stack([cos, sin], axis=-1).swapaxes(-1, -2)
    pts = np.cumsum(seg, axis=-1)
    zero = np.zeros((*pts.shape[:-1], 1))
    joints = np.concatenate([zero, pts], axis=-1).swapaxes(-1, -2)[..., :-1, :]
    pos = joints + np.stack([along * cos - across * sin, along * sin + across * cos], axis=-1)
    return np.asarray(np.einsum("...ik,...i->...k", pos, mass) / mass.sum(axis=-1)[:, None])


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
    controller: Any,
    cog_end: FloatArray,
    robot: Any,
    fall_angle: float,
) -> Outcome:
    """One sample's :class:`Outcome`, worded as ``simulate`` words it (``cog_end``: the
    fall rule's chain's CoG at the end, :func:`_coms`)."""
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
    if not finite:
        cog_end = np.array([np.nan, np.nan])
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
    controller: Any,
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
