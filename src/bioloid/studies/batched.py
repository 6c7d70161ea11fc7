"""The Monte Carlo's linear state-feedback draws on the compiled, batched loop.

``run_montecarlo(batched=True)`` sends the controllers of :data:`BATCHED` on the planar plant
here: one work unit is one call of :func:`bioloid.simulation.batch.simulate_batch` over its
draws, with the plants, servos and starts of :func:`~bioloid.studies.montecarlo.build_sample`
and the controller (designed from the nominal data, the same for every draw) built once. The
outcome of every draw is :func:`~bioloid.studies.montecarlo.run_sample`'s
(``tests/simulation/test_batch.py``, ``tests/simulation/test_batch_robust.py``). ``robust``
and ``identified`` are built per draw (``identified`` on its draw's hanging experiment).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from bioloid.control.controllers import StateFeedback
from bioloid.control.registry import controller_spec, make_controller
from bioloid.errors import InputError
from bioloid.robots import ChainRobot
from bioloid.simulation.actuators import ServoActuator
from bioloid.simulation.batch import simulate_batch
from bioloid.simulation.batch_robust import simulate_batch_excitation, simulate_batch_robust
from bioloid.simulation.plants import PlanarPlant
from bioloid.simulation.sensors import SensorConfig
from bioloid.studies.draws import (
    MonteCarloConfig,
    SampleDraw,
    draw_sample,
    perturbed_robot,
    start_state,
)
from bioloid.studies.hangtest import (
    ExcitationController,
    HangingExperiment,
    controller_options,
    excitation_record,
    hanging_rest,
)
from bioloid.studies.montecarlo import SampleResult

#: Controllers ``run_montecarlo(batched=True)`` runs on the compiled, batched loop
#: (:mod:`bioloid.simulation.batch`: linear state feedback on the planar plant;
#: :mod:`bioloid.simulation.batch_robust`: ``robust`` and ``identified``, the latter after
#: its hanging experiment, batched too, and the identification of each draw).
BATCHED = frozenset({"lqr", "dlqr", "robust", "identified"})

#: Of :data:`BATCHED`, the controllers built per draw (:class:`RobustBalance`).
STATEFUL = frozenset({"robust", "identified"})


def batchable(controllers: tuple[str, ...], config: MonteCarloConfig) -> tuple[str, ...]:
    """Those of ``controllers`` that the batched loop runs for ``config``."""
    return tuple(c for c in controllers if c in BATCHED and config.plant == "planar")


def run_batched(
    controller: str,
    config: MonteCarloConfig,
    indices: tuple[int, ...],
    options: dict[str, Any] | None,
    robot: ChainRobot,
    draws: list[SampleDraw] | None = None,
) -> list[SampleResult]:
    """The samples ``indices`` of ``controller`` in one compiled batch, on this thread:
    each with its draw (``draws``, default :func:`~bioloid.studies.draws.draw_sample`'s),
    seed ``config.seed + index`` and, for ``identified``, its own hanging experiment."""
    if config.gyro_resolution is not None:  # as build_sample does
        robot = dataclasses.replace(robot, gyro_resolution=config.gyro_resolution)
    if draws is None:
        draws = [draw_sample(config, i, robot.n) for i in indices]
    reals = [perturbed_robot(robot, d) for d in draws]
    pairs = list(zip(reals, draws, strict=True))
    plants = [PlanarPlant(r, com="real", friction=True, h=config.plant_step) for r in reals]
    acts = [ServoActuator(r, deadzone=d.deadzone) for r, d in pairs]
    sensors = SensorConfig(
        encoder=config.encoders, gyro=config.gyro, encoder_resolution=config.encoder_resolution
    )
    run = dict(
        duration=config.duration,
        q0=np.stack([start_state(r, d) for r, d in pairs]),
        sensors=sensors,
        actuators=acts,
        seeds=[config.seed + i for i in indices],
        threads=1,
    )
    opts = dict(options or {})
    if controller not in STATEFUL:
        ctrl = make_controller(controller, robot, ts=config.ts, **opts)
        if not isinstance(ctrl, StateFeedback):  # pragma: no cover - BATCHED is state feedback
            raise InputError(f"controller {controller!r} is not linear state feedback")
        res = simulate_batch(plants, ctrl, **run)  # type: ignore[arg-type]
    else:
        found = [opts] * len(plants)
        if controller_spec(controller).needs_identification:
            seeds = [config.seed + i + 7919 for i in indices]
            found = [
                {**f, **opts} for f in hanging_batch(plants, acts, sensors, seeds, ts=config.ts)
            ]
        ctrls = [make_controller(controller, robot, ts=config.ts, **f) for f in found]
        res = simulate_batch_robust(plants, ctrls, **run)  # type: ignore[arg-type]
    return [
        SampleResult.of(i, controller, o, d)
        for i, d, o in zip(indices, draws, res.outcomes, strict=True)
    ]


def hanging_batch(
    plants: list[PlanarPlant],
    actuators: list[ServoActuator],
    sensors: SensorConfig,
    seeds: list[int],
    *,
    ts: float,
    experiment: HangingExperiment | None = None,
) -> list[dict[str, Any]]:
    """The hanging experiment of :func:`~bioloid.studies.hangtest.identification_options`
    on each plant, batched (:func:`~bioloid.simulation.batch_robust.simulate_batch_excitation`),
    and each draw's estimate: the ``identified`` controller's options, one per plant.

    Raises
    ------
    InputError
        If an experiment ends early (a joint limit), as ``run_hanging_experiment``.
    """
    exp = experiment if experiment is not None else HangingExperiment(ts=ts)
    robot = plants[0].robot
    excitation = ExcitationController.for_robot(exp, robot)
    k_sub = round(exp.ts / plants[0].h)
    n_samples = math.floor(exp.duration / exp.ts + 1e-9)
    times = [k * (k_sub * plants[0].h) for k in range(n_samples + 1)]
    ref = np.stack([exp.reference(t) for t in times])
    q0 = np.stack([hanging_rest(p, np.asarray(exp.centre, dtype=float)) for p in plants])
    run = simulate_batch_excitation(
        plants, ref, kp=exp.kp, kd=exp.kd, torque_limit=exp.torque_limit, ts=exp.ts,
        duration=exp.duration, q0=q0, sensors=sensors, actuators=actuators, seeds=seeds,
        fall_angle=math.pi,
    )  # fmt: skip
    out = []
    for k, (p, o) in enumerate(zip(plants, run.result.outcomes, strict=True)):
        if not o.balanced:
            raise InputError(f"the hanging experiment did not complete: {o.reason}")
        excitation.log_t = list(times)
        excitation.log_q = list(run.q[k])
        excitation.log_u = list(run.u[k])
        rec = excitation_record(excitation, p.robot, reason=o.reason)
        out.append(controller_options(rec.identification, p.robot))
    return out
