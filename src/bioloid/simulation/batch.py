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
from bioloid.control.robust import RobustBalance
from bioloid.errors import InputError
from bioloid.simulation import _batch_kernel as _k
from bioloid.simulation._batch_arrays import LoopArrays, _each, law_arrays, loop_arrays, run_law
from bioloid.simulation._robust_kernel import LINEAR
from bioloid.simulation.loop import Outcome, SimResult
from bioloid.simulation.plants import MujocoPlant, PlanarPlant
from bioloid.simulation.sensors import SensorConfig
from bioloid.simulation.task import FALL_ANGLE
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


def simulate_batch(
    plants: Sequence[PlanarPlant | MujocoPlant],
    controllers: StateFeedback | Sequence[StateFeedback] | Sequence[RobustBalance],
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
        sample (the same ``ts``); or one :class:`~bioloid.control.robust.RobustBalance` per
        sample, on planar plants (:func:`~bioloid.simulation.batch_robust.simulate_batch_robust`).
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
    ctrls = _each(controllers, len(plants), "controllers") if plants else []
    stateful = bool(ctrls) and type(ctrls[0]) is RobustBalance
    for c in ctrls:
        if (type(c) is not RobustBalance) if stateful else not isinstance(c, StateFeedback):
            raise InputError(
                "the batched loop runs linear state feedback (StateFeedback: lqr, dlqr) or "
                f"RobustBalance (robust, identified), all of one kind, got {type(c).__name__}"
            )
    if stateful and not all(isinstance(p, PlanarPlant) for p in plants):
        raise InputError("the batched loop with a stateful controller runs PlanarPlants")
    lp = loop_arrays(
        plants, ctrls, duration=duration, q0=q0, qd0=qd0, sensors=sensors,
        actuators=actuators, seeds=seeds, fall_angle=fall_angle, check_limits=check_limits,
        record=record, threads=threads,
    )  # fmt: skip
    if stateful:  # batch_robust imports this module
        from bioloid.simulation.batch_robust import _run_robust

        return _run_robust(lp, ctrls, threads)
    nl, n = lp.nl, lp.n
    neg_k = np.ascontiguousarray(np.stack([-c.K for c in ctrls]), dtype=float)
    if neg_k.shape[1:] != (nl, 2 * n):
        raise InputError(f"controller gain must be {nl} × {2 * n}, got {neg_k.shape[1:]}")
    x_ref = np.stack([c.x_ref for c in ctrls]).astype(float)
    if lp.mujoco:
        wall = _run_mujoco(plants, lp, neg_k, x_ref)  # type: ignore[arg-type]
    else:
        arrays = law_arrays(len(plants), nl, 2 * n)
        arrays["kgain"] = neg_k
        arrays["vecs"][:, 0] = x_ref
        wall = run_law(LINEAR, lp, arrays, threads)
    return lp.result(ctrls, wall, threads)


def _run_mujoco(
    plants: Sequence[MujocoPlant], lp: LoopArrays, neg_k: FloatArray, x_ref: FloatArray
) -> float:
    """Each sample's loop with MuJoCo stepping the plant and the control instants compiled
    (:func:`_batch_kernel.mujoco_instant`): no per-step allocation, the model, data and
    arrays looked up once, the state copied into a preallocated array; returns the wall
    time."""
    import mujoco

    x0, plant_g, fall, sensing = lp.plant_args()
    acts, outs = lp.out_args()
    n_samples, k_sub = plant_g[0], plant_g[1]
    status, last, phi_end, saturated, x_end, x_log = outs
    instant, balanced, step, views = _k.mujoco_instant, _k.BALANCED, mujoco.mj_step, _k.sample_views
    n = x0.shape[1] // 2
    nl = neg_k.shape[1]
    t0 = time.perf_counter()
    for i, plant in enumerate(plants):
        plant.reset(x0[i, :n], x0[i, n:])
        model, data = plant.model, plant.data
        qpos, qvel, ctrl = data.qpos, data.qvel, data.ctrl
        x = np.empty(2 * n)
        work = (np.empty(2 * n), np.empty(nl), np.zeros(nl), np.empty(2 * n))
        u = work[2]
        _, fall_i, sense_i, acts_i = views(i, plant_g, fall, sensing, acts)
        sample, law, xl_i = (fall_i, sense_i, acts_i), (neg_k[i], x_ref[i]), x_log[i]
        st, lst, sat = balanced, n_samples, 0
        for k in range(n_samples + 1):
            st, detail, over = instant(k, qpos, qvel, ctrl, x, xl_i, sample, law, work)
            if st != balanced:
                lst = k
                phi_end[i] = detail
                break
            sat += over
            if k == n_samples:
                break
            step(model, data, k_sub)
        _k.finish(st, lst, u, acts_i)  # as run_sample: the last instant has no action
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
