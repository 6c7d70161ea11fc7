"""The Monte Carlo's linear state-feedback draws on the compiled, batched loop.

``run_montecarlo(batched=True)`` sends the controllers of :data:`BATCHED` on the planar plant
here: one work unit is one call of :func:`bioloid.simulation.batch.simulate_batch` over its
draws, with the plants, servos and starts of :func:`~bioloid.studies.montecarlo.build_sample`
and the controller (designed from the nominal data, the same for every draw) built once. The
outcome of every draw is :func:`~bioloid.studies.montecarlo.run_sample`'s
(``tests/simulation/test_batch.py``).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from bioloid.control.controllers import StateFeedback
from bioloid.control.registry import make_controller
from bioloid.errors import InputError
from bioloid.robots import ChainRobot
from bioloid.simulation.actuators import ServoActuator
from bioloid.simulation.batch import simulate_batch
from bioloid.simulation.plants import PlanarPlant
from bioloid.simulation.sensors import SensorConfig
from bioloid.studies.draws import MonteCarloConfig, draw_sample, perturbed_robot, start_state
from bioloid.studies.montecarlo import SampleResult

#: Controllers ``run_montecarlo(batched=True)`` runs on the compiled, batched loop
#: (:mod:`bioloid.simulation.batch`: linear state feedback on the planar plant).
BATCHED = frozenset({"lqr", "dlqr"})


def batchable(controllers: tuple[str, ...], config: MonteCarloConfig) -> tuple[str, ...]:
    """Those of ``controllers`` that the batched loop runs for ``config``."""
    return tuple(c for c in controllers if c in BATCHED and config.plant == "planar")


def run_batched(
    controller: str,
    config: MonteCarloConfig,
    indices: tuple[int, ...],
    options: dict[str, Any] | None,
    robot: ChainRobot,
) -> list[SampleResult]:
    """The samples ``indices`` of ``controller`` in one compiled batch, on this thread."""
    if config.gyro_resolution is not None:  # as build_sample does
        robot = dataclasses.replace(robot, gyro_resolution=config.gyro_resolution)
    draws = [draw_sample(config, i, robot.n) for i in indices]
    reals = [perturbed_robot(robot, d) for d in draws]
    ctrl = make_controller(controller, robot, ts=config.ts, **(options or {}))
    if not isinstance(ctrl, StateFeedback):  # pragma: no cover - BATCHED is state feedback
        raise InputError(f"controller {controller!r} is not linear state feedback")
    pairs = list(zip(reals, draws, strict=True))
    res = simulate_batch(
        [PlanarPlant(r, com="real", friction=True, h=config.plant_step) for r in reals],
        ctrl,
        duration=config.duration,
        q0=np.stack([start_state(r, d) for r, d in pairs]),
        sensors=SensorConfig(
            encoder=config.encoders,
            gyro=config.gyro,
            encoder_resolution=config.encoder_resolution,
        ),
        actuators=[ServoActuator(r, deadzone=d.deadzone) for r, d in pairs],
        seeds=[config.seed + i for i in indices],
        threads=1,
    )
    return [
        SampleResult.of(i, controller, o, d)
        for i, d, o in zip(indices, draws, res.outcomes, strict=True)
    ]
