"""Recovery bounds of the Monte Carlo's draws: how far each draw's joints must swing, at
least, to cancel its unstable modes (:func:`bioloid.control.recovery.recovery_excursion`)."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from bioloid.control.recovery import recovery_excursion
from bioloid.dynamics import PlanarChain
from bioloid.errors import InputError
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
    chunk_size: int | None = None,
    done: Mapping[int, float] | None = None,
    on_chunk: Callable[[list[tuple[int, float]]], None] | None = None,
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
    chunk_size
        At most this many samples per work unit: the grain of ``on_chunk``.
    done
        Excursions of an earlier, stopped run of the same draws and ``duration``, by sample
        index: not computed again, returned in their places.
    on_chunk
        Called in this process with each finished work unit's ``(index, excursion)`` pairs,
        as they finish (in any order): the hook for writing a checkpoint.
    """
    check_pool(workers, engine)
    if chunk_size is not None and not (isinstance(chunk_size, int) and chunk_size >= 1):
        raise InputError(f"chunk_size must be a positive integer or None, got {chunk_size!r}")
    have = dict(done or {})
    bad = [i for i in have if not 0 <= i < config.samples]
    if bad:
        raise InputError(f"done: sample {bad[0]} is outside 0…{config.samples - 1}")
    todo = [i for i in range(config.samples) if i not in have]
    jobs = (
        [(config, idx, duration) for idx in chunks(todo, workers * 4, chunk_size)] if todo else []
    )
    out = np.empty(config.samples)
    for i, v in have.items():
        out[i] = v
    for pairs in map_jobs(_recovery_chunk, jobs, workers, engine, client, on_chunk):
        for i, v in pairs:
            out[i] = v
    return out
