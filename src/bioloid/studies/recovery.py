"""Recovery bounds of the Monte Carlo's draws: how far each draw's joints must swing, at
least, to cancel its unstable modes (:func:`bioloid.control.recovery.recovery_excursion`)."""

from __future__ import annotations

from typing import Any

import numpy as np

from bioloid.control.recovery import recovery_excursion
from bioloid.dynamics import PlanarChain
from bioloid.robots import ChainRobot, load_chain_robot
from bioloid.simulation.actuators import ServoActuator
from bioloid.studies.draws import MonteCarloConfig, draw_sample, perturbed_robot, start_state
from bioloid.studies.engine import Engine, check_pool, chunks, map_jobs
from bioloid.units import FloatArray

#: Horizon (s) of :func:`sample_recovery`: four e-foldings of the slow unstable mode
#: (λ ≈ 5.3 rad/s about f*).
RECOVERY_HORIZON = 0.8


def sample_recovery(
    config: MonteCarloConfig,
    index: int,
    robot: ChainRobot | None = None,
    *,
    duration: float = RECOVERY_HORIZON,
) -> float:
    """Sample ``index``'s recovery excursion (rad): how far its joints must swing at least.

    :func:`bioloid.control.recovery.recovery_excursion` on the sample's *real* chain (its
    masses, lengths, CoG offsets and hand friction, known exactly), from its start
    (:func:`start_state`), with the servos' full torque (no dead zone) and the joint limits:
    the smallest peak swing of the shoulders and hips from the balance posture with which
    the linearised plant's unstable modes can be cancelled within ``duration`` seconds.
    ``inf`` when no input within the torque bound can do it.
    """
    nominal = robot if robot is not None else load_chain_robot(config.robot)
    d = draw_sample(config, index, nominal.n)
    real = perturbed_robot(nominal, d)
    bound = recovery_excursion(
        PlanarChain(real.view("real", friction=True)),
        start_state(real, d),
        ts=config.ts,
        duration=duration,
        torque_limit=ServoActuator(real, deadzone=0.0).limit,
        lower=real.lower,
        upper=real.upper,
    )
    return bound.value


def _recovery_chunk(
    config: MonteCarloConfig, indices: tuple[int, ...], duration: float
) -> list[tuple[int, float]]:
    robot = load_chain_robot(config.robot)
    return [(i, sample_recovery(config, i, robot, duration=duration)) for i in indices]


def recovery_excursions(
    config: MonteCarloConfig,
    *,
    workers: int = 1,
    duration: float = RECOVERY_HORIZON,
    engine: Engine = "local",
    client: Any = None,
) -> FloatArray:
    """:func:`sample_recovery` of every sample of ``config``, in index order.

    Parameters
    ----------
    config
        The Monte Carlo draws (``samples`` and ``seed`` as the run whose draws they bound).
    workers
        Local processes, or the ``LocalCluster``'s workers when ``engine="dask"`` starts one.
    duration
        Seconds within which the unstable modes must be cancelled.
    engine
        ``"local"`` (processes) or ``"dask"``, as :func:`run_montecarlo`.
    client
        For ``"dask"``: a ``distributed.Client``, a scheduler address or ``None``
        (:func:`dask_client`).
    """
    check_pool(workers, engine)
    jobs = [(config, idx, duration) for idx in chunks(range(config.samples), workers * 4)]
    out = np.empty(config.samples)
    for pairs in map_jobs(_recovery_chunk, jobs, workers, engine, client):
        for i, v in pairs:
            out[i] = v
    return out
