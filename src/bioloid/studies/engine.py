"""The engines a study runs its jobs on: local processes or Dask. Generic: a job is any
picklable function and its arguments, whatever robot or task it simulates.

``"local"`` (``concurrent.futures.ProcessPoolExecutor``, the default; one worker runs
in-process) and ``"dask"`` (``dask.distributed``: a given ``Client``, a scheduler address,
or a ``LocalCluster`` started for the run). Dask rather than Ray: it is a pure Python
dependency already in ``pyproject`` (``dask[distributed]``), its ``LocalCluster`` runs the
tests on the same machine and the same futures API scales to a cluster (``dask-jobqueue`` /
``dask-kubernetes``), while Ray needs its own heavy runtime.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from typing import Any, Literal, TypeVar

from bioloid.errors import InputError
from bioloid.simulation.workers import map_jobs as map_worker_jobs
from bioloid.simulation.workers import stop_on_signals

Engine = Literal["local", "dask"]

_T = TypeVar("_T")


def chunks(indices: Sequence[int], parts: int, size: int | None = None) -> list[tuple[int, ...]]:
    """``indices`` dealt round-robin into ``parts`` work units, more if a unit would hold
    more than ``size`` samples."""
    n = len(indices)
    if size is not None:
        parts = max(parts, -(-n // size))
    parts = max(1, min(n, parts))
    return [tuple(indices[k::parts]) for k in range(parts)]


#: ``fn(*job)`` for every job, in the jobs' order, on local processes (one worker: in this
#: process); Ctrl-C and SIGTERM stop it within a second: the simulator's
#: :func:`bioloid.simulation.workers.map_jobs` itself, the ``"local"`` engine.
map_local = map_worker_jobs


def local_cluster(workers: int) -> Any:
    """A ``distributed.LocalCluster`` of ``workers`` single-threaded worker processes.

    No dashboard, and the scheduler's HTTP server on a free port (``":0"``), so that two
    runs on one machine do not compete for port 8787.
    """
    from distributed import LocalCluster

    return LocalCluster(  # type: ignore[no-untyped-call]
        n_workers=workers,
        threads_per_worker=1,
        processes=True,
        dashboard_address=":0",
        scheduler_kwargs={"dashboard": False},
    )


@contextmanager
def dask_client(workers: int, client: Any = None) -> Iterator[Any]:
    """The ``distributed.Client`` a Dask run submits to, closed afterwards if opened here.

    Parameters
    ----------
    workers
        Workers of the ``LocalCluster`` started when ``client`` is ``None``.
    client
        A ``distributed.Client`` (used as it is, left open), a scheduler address
        (``"tcp://host:8786"``: connected, then closed) or ``None`` (a
        :func:`local_cluster` of ``workers`` for the block).
    """
    from distributed import Client

    if client is not None and not isinstance(client, str):
        yield client
        return
    cluster = None
    try:
        if client is None:
            cluster = local_cluster(workers)
        cl = Client(cluster if cluster is not None else client)  # type: ignore[no-untyped-call]
        try:
            yield cl
        finally:
            cl.close()  # type: ignore[no-untyped-call]
    finally:  # the cluster goes even when the client could not connect
        if cluster is not None:
            cluster.close()


def map_dask(
    fn: Callable[..., _T],
    jobs: Sequence[tuple[Any, ...]],
    workers: int,
    client: Any,
    each: Callable[[_T], None] | None = None,
) -> list[_T]:
    """``fn(*job)`` for every job on Dask (:func:`dask_client`), in the jobs' order;
    ``each(result)`` is called in this process as each job finishes (in any order)."""
    from distributed import as_completed as dask_completed

    with dask_client(workers, client) as cl, stop_on_signals() as guard:
        futs = [cl.submit(fn, *job, pure=False) for job in jobs]
        where = {f.key: k for k, f in enumerate(futs)}
        got: dict[int, _T] = {}
        try:
            for fut in dask_completed(futs):  # type: ignore[no-untyped-call]
                got[where[fut.key]] = fut.result()
                if each:
                    with guard.protect():
                        each(got[where[fut.key]])
        except BaseException:
            guard.hold()  # cancel what is queued or running; the client and cluster close
            cl.cancel(futs)
            raise
    return [got[k] for k in range(len(jobs))]


#: The thread-count setters of the OpenBLAS builds NumPy and SciPy ship (and plain OpenBLAS).
_BLAS_SETTERS = (
    "scipy_openblas_set_num_threads64_",
    "scipy_openblas_set_num_threads",
    "openblas_set_num_threads64_",
    "openblas_set_num_threads",
)


def single_threaded_blas() -> int:
    """Run the OpenBLAS libraries loaded in this process (NumPy's, SciPy's: Numba's
    ``np.dot`` uses the latter) on one thread; returns how many were set.

    A worker process of the engine calls this (``studies.montecarlo``): its parallelism is
    the processes', and OpenBLAS's own threads on small matrices only fight the other
    workers for the cores (on the shared 2-core VM a controller design took 0.30 s with
    them, 0.053 s without). The results are the same: OpenBLAS splits a product's output
    among its threads, not the sums. Reads ``/proc/self/maps``, so Linux only; elsewhere
    it sets none and returns 0.
    """
    import ctypes

    try:
        with open("/proc/self/maps", encoding="utf-8") as fh:
            paths = {ln.split()[-1] for ln in fh if "openblas" in ln.lower() and ".so" in ln}
    except OSError:
        return 0
    done = 0
    for path in sorted(paths):
        lib = ctypes.CDLL(path)
        for name in _BLAS_SETTERS:
            if hasattr(lib, name):
                getattr(lib, name)(1)
                done += 1
                break
    return done


def check_engine(engine: str) -> None:
    if engine not in ("local", "dask"):
        raise InputError(f"engine must be 'local' or 'dask', got {engine!r}")


def check_pool(workers: int, engine: str) -> None:
    """Refuse a worker count that is not a positive integer, and an unknown engine."""
    if not (isinstance(workers, int) and workers >= 1):
        raise InputError(f"workers must be a positive integer, got {workers!r}")
    check_engine(engine)


def map_jobs(
    fn: Callable[..., _T],
    jobs: Sequence[tuple[Any, ...]],
    workers: int,
    engine: Engine,
    client: Any = None,
    each: Callable[[_T], None] | None = None,
) -> list[_T]:
    """``fn(*job)`` for every job on ``engine`` (``"local"``: :func:`map_local`, ``"dask"``:
    :func:`map_dask`), in the jobs' order."""
    if engine == "dask":
        return map_dask(fn, jobs, workers, client, each)
    return map_local(fn, jobs, workers, each)
