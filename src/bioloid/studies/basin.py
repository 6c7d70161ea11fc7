"""The basin of attraction of a balance: the initial lean swept on the nominal robot, every
non-ideality on; the radius every lean inside of which recovered."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from bioloid.errors import InputError
from bioloid.robots import load_chain_robot
from bioloid.studies.batched import batchable
from bioloid.studies.draws import MonteCarloConfig, nominal_draw
from bioloid.studies.engine import Engine, check_engine, map_jobs
from bioloid.studies.montecarlo import run_sample
from bioloid.units import FloatArray


@dataclass(frozen=True)
class BasinResult:
    """Recovery against the initial lean, nominal robot, every non-ideality on.

    Attributes
    ----------
    leans
        The initial leans tried (rad, about the upright equilibrium).
    success
        Whether each recovered.
    radius
        The largest ``r`` such that every lean with ``|lean| <= r`` recovered.
    """

    controller: str
    leans: FloatArray
    success: NDArray[np.bool_]
    radius: float


def basin_radius(leans: ArrayLike, success: ArrayLike) -> float:
    """The largest initial offset the controller is shown to recover from.

    The radius r such that every sample with ``|lean| <= r`` succeeded: the largest
    successful ``|lean|`` below the smallest failing ``|lean|``. ``0.0`` when the sample
    closest to the equilibrium failed; ``max |lean|`` when none failed.

    Parameters
    ----------
    leans
        The initial offset of each sample from the equilibrium (e.g. the lean, rad).
    success
        Whether each sample succeeded.

    Returns
    -------
    float
        The radius, in the unit of ``leans``.
    """
    a = np.abs(np.asarray(leans, dtype=float).reshape(-1))
    s = np.asarray(success, dtype=bool).reshape(-1)
    if a.size != s.size or a.size == 0:
        raise InputError(
            f"basin radius: offsets and successes must have the same non-zero length, "
            f"got {a.size} and {s.size}"
        )
    if s.all():
        return float(a.max())
    first_fail = float(a[~s].min())
    ok = a[s & (a < first_fail)]
    return float(ok.max()) if ok.size else 0.0


def _sweep_job(
    controller: str,
    config: MonteCarloConfig,
    ks: tuple[int, ...],
    leans: tuple[float, ...],
    deadzone: float,
    options: dict[str, Any] | None,
) -> list[bool]:
    """Points ``ks`` (at ``leans``) of a sweep: in one compiled batch for a controller the
    compiled loop runs (:func:`~bioloid.studies.batched.run_batched`: the same rollouts),
    else one by one (:func:`_basin_point`)."""
    if batchable((controller,), config):
        from bioloid.studies.batched import run_batched

        robot = load_chain_robot(config.robot)
        draws = [nominal_draw(robot, k, v, deadzone) for k, v in zip(ks, leans, strict=True)]
        return [r.success for r in run_batched(controller, config, ks, options, robot, draws)]
    pairs = zip(ks, leans, strict=True)
    return [_basin_point(controller, config, k, v, deadzone, options) for k, v in pairs]


def _basin_point(
    controller: str,
    config: MonteCarloConfig,
    k: int,
    lean: float,
    deadzone: float,
    options: dict[str, Any] | None,
) -> bool:
    """Whether ``controller`` recovers from ``lean`` on the nominal robot (one sweep point)."""
    robot = load_chain_robot(config.robot)
    d = nominal_draw(robot, k, lean, deadzone)
    return run_sample(controller, config, k, options, robot, d).success


def basin_sweeps(
    controllers: Sequence[str],
    leans: Sequence[float],
    *,
    duration: float = 5.0,
    deadzone: float = 0.10,
    options: dict[str, dict[str, Any]] | None = None,
    plant_step: float = 2e-3,
    encoders: bool = True,
    gyro: bool = True,
    workers: int = 1,
    engine: Engine = "local",
    client: Any = None,
) -> dict[str, BasinResult]:
    """:func:`basin_of_attraction` for each of ``controllers``, every point of every sweep
    a job on ``engine``: a pool of ``workers`` local processes (in this process for one),
    or Dask (``client`` as in :func:`run_montecarlo`).

    Point ``k`` of a sweep is the same rollout whatever the engine and the workers (its
    seed is ``k``).
    """
    if not (isinstance(workers, int) and workers >= 1):
        raise InputError(f"workers must be an integer >= 1, got {workers!r}")
    check_engine(engine)
    lv = np.asarray(leans, dtype=float)
    cfg = MonteCarloConfig(
        samples=1,
        duration=duration,
        spread=0.0,
        plant_step=plant_step,
        encoders=encoders,
        gyro=gyro,
    )
    opts = options or {}
    # a controller the compiled loop runs: its sweep in one batch per worker, else a job
    # per point
    fast = set(batchable(tuple(controllers), cfg))
    parts = max(1, min(workers, lv.size))
    jobs: list[tuple[Any, ...]] = []
    for c in controllers:
        ks = tuple(range(lv.size))
        split = [ks[p::parts] for p in range(parts)] if c in fast else [(k,) for k in ks]
        jobs += [(c, cfg, part, tuple(lv[list(part)]), deadzone, opts.get(c)) for part in split]
    done = map_jobs(_sweep_job, jobs, min(workers, len(jobs)), engine, client)
    ok = np.zeros(len(controllers) * lv.size, dtype=bool)
    for job, got in zip(jobs, done, strict=True):
        ok[list(controllers).index(job[0]) * lv.size + np.asarray(job[2], dtype=int)] = got
    out = {}
    for j, c in enumerate(controllers):
        s = ok[j * lv.size : (j + 1) * lv.size]
        out[c] = BasinResult(c, lv, s, basin_radius(lv, s))
    return out


def basin_of_attraction(
    controller: str,
    leans: Sequence[float],
    *,
    duration: float = 5.0,
    deadzone: float = 0.10,
    options: dict[str, Any] | None = None,
    plant_step: float = 2e-3,
    encoders: bool = True,
    gyro: bool = True,
    workers: int = 1,
) -> BasinResult:
    """Sweep the initial lean on the nominal robot with all non-idealities (10 % dead zone).

    ``encoders`` and ``gyro`` as in :class:`MonteCarloConfig`; ``workers`` local processes
    share the sweep (:func:`basin_sweeps`).
    """
    return basin_sweeps(
        (controller,),
        leans,
        duration=duration,
        deadzone=deadzone,
        options={controller: options} if options is not None else None,
        plant_step=plant_step,
        encoders=encoders,
        gyro=gyro,
        workers=workers,
    )[controller]
