"""Monte Carlo robustness of a balance, on local processes or on Dask.

Each sample draws a perturbed robot and a start (:mod:`bioloid.studies.draws`), builds the
plant from the perturbed data and the controller from the *nominal* data (the controller
never knows the sample), and runs the closed loop of :func:`bioloid.simulation.simulate`
with every non-ideality on: quantised encoders and gyroscope, the servos' dead zone and
2 N·m saturation, hand–bar friction, 10 ms sampling and the real CoG offsets. The robot is
``MonteCarloConfig.robot`` (the gymnast by default); the jobs go to an engine of
:mod:`bioloid.studies.engine`. The basin sweeps are in :mod:`bioloid.studies.basin`, the
recovery bounds in :mod:`bioloid.studies.recovery`.
"""

from __future__ import annotations

import dataclasses
import math
import multiprocessing
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from bioloid.control.base import Controller
from bioloid.control.registry import check_controller
from bioloid.errors import InputError
from bioloid.robots import ChainRobot, load_chain_robot
from bioloid.simulation.actuators import ServoActuator
from bioloid.simulation.loop import Outcome, SimResult, simulate
from bioloid.simulation.plants import Plant, make_plant
from bioloid.simulation.sensors import SensorConfig
from bioloid.simulation.task import FALL_ANGLE
from bioloid.studies.draws import (
    MonteCarloConfig,
    SampleDraw,
    draw_sample,
    perturbed_robot,
    start_state,
)
from bioloid.studies.engine import (
    Engine,
    check_pool,
    chunks,
    map_jobs,
    single_threaded_blas,
)
from bioloid.studies.hangtest import plant_controller
from bioloid.units import FloatArray


@dataclass(frozen=True)
class SampleResult:
    """One controller's outcome on one sample (the fields ``plot_montecarlo`` reads)."""

    index: int
    controller: str
    success: bool
    fell_at: float | None
    peak_torque: tuple[float, ...]
    reason: str
    lean: float
    friction: float
    deadzone: float

    @classmethod
    def of(cls, index: int, controller: str, outcome: Outcome, draw: SampleDraw) -> SampleResult:
        """The result of ``controller`` on sample ``index``: its ``outcome`` and its ``draw``."""
        return cls(
            index=index,
            controller=controller,
            success=bool(outcome.balanced),
            fell_at=outcome.fell_at,
            peak_torque=tuple(outcome.peak_torque),
            reason=outcome.reason,
            lean=draw.lean,
            friction=draw.friction,
            deadzone=draw.deadzone,
        )


@dataclass(frozen=True)
class ControllerSummary:
    """Aggregate of one controller over a run.

    Attributes
    ----------
    success_rate
        Fraction of samples balanced for the whole duration.
    peak_torque
        Largest delivered torque over the samples, per actuated joint (N·m).
    peak_torque_p95
        95th percentile of each sample's largest torque (N·m).
    median_fell_at
        Median time of the falls (s), ``None`` without falls.
    """

    controller: str
    samples: int
    successes: int
    success_rate: float
    peak_torque: tuple[float, ...]
    peak_torque_p95: float
    median_fell_at: float | None


@dataclass(frozen=True)
class MonteCarloResult:
    """A Monte Carlo run: configuration, every sample's outcome, and summaries."""

    config: MonteCarloConfig
    engine: str
    workers: int
    wall_time: float
    results: dict[str, tuple[SampleResult, ...]]
    summary: dict[str, ControllerSummary]
    meta: dict[str, Any] = field(default_factory=dict)
    resumed: int = 0

    @property
    def rollouts_per_second(self) -> float:
        """Closed-loop rollouts (samples × controllers) run by this call per wall-clock
        second (the ``resumed`` ones, given to it as ``done``, are not counted)."""
        total = sum(len(v) for v in self.results.values()) - self.resumed
        return total / self.wall_time if self.wall_time > 0 else math.inf

    def columns(self, controller: str) -> dict[str, FloatArray]:
        """One controller's samples as columns (``lean``, ``success``, ``peak_torque``, …)."""
        rs = self.results[controller]
        return {
            "lean": np.array([r.lean for r in rs]),
            "success": np.array([r.success for r in rs], dtype=float),
            "peak_torque": np.array([max(r.peak_torque) for r in rs]),
            "friction": np.array([r.friction for r in rs]),
            "deadzone": np.array([r.deadzone for r in rs]),
        }

    def rows(self) -> list[dict[str, Any]]:
        """Every sample's outcome, one row per sample and controller (for a CSV file).

        See :func:`sample_rows`; :func:`results_from_rows` reads them back.
        """
        return sample_rows(self.config, [r for rs in self.results.values() for r in rs])

    def to_dict(self) -> dict[str, Any]:
        """Summaries and configuration as JSON-ready values."""
        return {
            "config": dataclasses.asdict(self.config),
            "engine": self.engine,
            "workers": self.workers,
            "wall_time": self.wall_time,
            "rollouts_per_second": self.rollouts_per_second,
            "controllers": {k: dataclasses.asdict(v) for k, v in self.summary.items()},
            "resumed": self.resumed,
            **self.meta,
        }


def peak_columns(robot: ChainRobot) -> tuple[str, ...]:
    """The CSV columns of the actuated joints' peak torques: ``peak_torque_q<j>``."""
    return tuple(f"peak_torque_q{j + 1}" for j, jt in enumerate(robot.joints) if jt.actuated)


#: The run's settings each CSV row carries, so a file is only resumed by the same run.
ROW_CONFIG = ("seed", "duration", "plant", "encoders", "gyro")


def sample_rows(config: MonteCarloConfig, results: Iterable[SampleResult]) -> list[dict[str, Any]]:
    """Samples' outcomes as flat rows (one per sample and controller, for a CSV file).

    Each row holds the :class:`SampleResult` fields, with ``peak_torque`` the largest
    joint's and ``peak_torque_q<j>`` each actuated joint j's own (numbered from 1, as q;
    the gymnast's are q2 and q3: joint 1, the hands, is passive), and the run's settings
    :data:`ROW_CONFIG`.
    """
    columns = peak_columns(load_chain_robot(config.robot))
    out = []
    for r in results:
        row = {**dataclasses.asdict(r), "peak_torque": max(r.peak_torque)}
        row.update(dict(zip(columns, r.peak_torque, strict=True)))
        row.update({k: getattr(config, k) for k in ROW_CONFIG})
        out.append(row)
    return out


def results_from_rows(
    config: MonteCarloConfig, rows: Iterable[Mapping[str, str]], source: str = "rows"
) -> list[SampleResult]:
    """Read back :func:`sample_rows`' rows (as a CSV file gives them: strings).

    Raises
    ------
    InputError
        If a column is missing, a value does not parse, or a row's settings
        (:data:`ROW_CONFIG`) differ from ``config``'s, naming the row and the value.
    """
    out = []
    for k, row in enumerate(rows):
        where = f"{source}, row {k + 1}"
        try:
            for name in ROW_CONFIG:
                want = getattr(config, name)
                got = row[name]
                if isinstance(want, bool):
                    same = got == str(want)
                elif isinstance(want, str):
                    same = got == want
                else:
                    same = float(got) == want
                if not same:
                    raise InputError(
                        f"{where}: {name} is {got!r}, but this run has {name} = {want!r}: "
                        "the file comes from another run"
                    )
            peaks = sorted(
                (int(c[len("peak_torque_q") :]), float(v))
                for c, v in row.items()
                if c.startswith("peak_torque_q")
            )
            if not peaks:
                raise InputError(
                    f"{where}: no peak_torque_q2 … columns (a file from before --resume)"
                )
            if row["success"] not in ("True", "False"):
                raise InputError(f"{where}: success must be True or False, got {row['success']!r}")
            out.append(
                SampleResult(
                    index=int(row["index"]),
                    controller=row["controller"],
                    success=row["success"] == "True",
                    fell_at=float(row["fell_at"]) if row["fell_at"] else None,
                    peak_torque=tuple(v for _, v in peaks),
                    reason=row["reason"],
                    lean=float(row["lean"]),
                    friction=float(row["friction"]),
                    deadzone=float(row["deadzone"]),
                )
            )
        except InputError:
            raise
        except KeyError as e:
            raise InputError(f"{where}: no column {e.args[0]!r}") from None
        except ValueError as e:
            raise InputError(f"{where}: {e}") from None
    return out


@dataclass(frozen=True)
class SampleSetup:
    """One sample's closed loop, built and not yet run (:func:`build_sample`).

    Attributes
    ----------
    draw
        The sample's perturbation.
    real
        The perturbed robot the plant simulates.
    plant
        The plant, built from ``real`` with its real CoG offsets and the hand friction.
    controller
        The controller, designed from the nominal data (and, for a controller that needs
        it, the hanging experiment run first on ``plant``).
    sensors, actuator
        The run's sensors and servos (the sample's dead zone).
    q0
        The start (:func:`start_state`).
    seed
        The sensors' noise seed (``config.seed + index``).
    """

    draw: SampleDraw
    real: ChainRobot
    plant: Plant
    controller: Controller
    sensors: SensorConfig
    actuator: ServoActuator
    q0: FloatArray
    seed: int

    def simulate(self, duration: float, controller: Controller | None = None) -> SimResult:
        """Run the loop for ``duration`` s with the Monte Carlo's fall criteria;
        ``controller`` (default the sample's own) may wrap it, e.g. to log its estimate."""
        return simulate(
            self.plant,
            controller if controller is not None else self.controller,
            duration=duration,
            q0=self.q0,
            sensors=self.sensors,
            actuator=self.actuator,
            seed=self.seed,
            fall_angle=FALL_ANGLE,
        )


def build_sample(
    controller: str,
    config: MonteCarloConfig,
    index: int,
    options: dict[str, Any] | None = None,
    robot: ChainRobot | None = None,
    draw: SampleDraw | None = None,
) -> SampleSetup:
    """Build sample ``index`` of ``config`` for ``controller`` (a registry name), unrun.

    ``options`` go to the controller's factory; ``robot`` is the nominal data (default
    ``config.robot``); ``draw`` replaces the sample's own draw (studies that change its start).
    """
    nominal = robot if robot is not None else load_chain_robot(config.robot)
    if config.gyro_resolution is not None:
        nominal = dataclasses.replace(nominal, gyro_resolution=config.gyro_resolution)
    d = draw if draw is not None else draw_sample(config, index, nominal.n)
    real = perturbed_robot(nominal, d)
    plant = make_plant(
        "mujoco" if config.plant == "mujoco" else "planar",
        real,
        com="real",
        friction=True,
        h=config.plant_step,
    )
    sensors = SensorConfig(
        encoder=config.encoders, gyro=config.gyro, encoder_resolution=config.encoder_resolution
    )
    actuator = ServoActuator(real, deadzone=d.deadzone)
    ctrl = plant_controller(
        controller,
        nominal,
        plant,
        ts=config.ts,
        sensors=sensors,
        actuator=actuator,
        seed=config.seed + index,
        **(options or {}),
    )
    return SampleSetup(
        draw=d,
        real=real,
        plant=plant,
        controller=ctrl,
        sensors=sensors,
        actuator=actuator,
        q0=start_state(real, d),
        seed=config.seed + index,
    )


def run_sample(
    controller: str,
    config: MonteCarloConfig,
    index: int,
    options: dict[str, Any] | None = None,
    robot: ChainRobot | None = None,
    draw: SampleDraw | None = None,
) -> SampleResult:
    """Run ``controller`` (a registry name) on sample ``index`` of ``config``
    (:func:`build_sample`, then ``config.duration`` s of the loop)."""
    setup = build_sample(controller, config, index, options, robot, draw)
    return SampleResult.of(index, controller, setup.simulate(config.duration).outcome, setup.draw)


def _run_chunk(
    controllers: tuple[str, ...],
    config: MonteCarloConfig,
    indices: tuple[int, ...],
    options: dict[str, dict[str, Any]],
    batched: bool = False,
) -> list[SampleResult]:
    if multiprocessing.parent_process() is not None:  # an engine's worker process
        single_threaded_blas()
    robot = load_chain_robot(config.robot)
    out: list[SampleResult] = []
    fast: tuple[str, ...] = ()
    if batched:
        from bioloid.studies.batched import batchable, run_batched

        fast = batchable(controllers, config)
        for c in fast:
            out += run_batched(c, config, indices, options.get(c), robot)
    for i in indices:
        d = draw_sample(config, i, robot.n)
        for c in controllers:
            if c not in fast:
                out.append(run_sample(c, config, i, options.get(c), robot, d))
    return out


def check_done(
    controllers: Iterable[str],
    config: MonteCarloConfig,
    done: Iterable[SampleResult],
    source: str = "done",
) -> dict[tuple[int, str], SampleResult]:
    """Earlier results (``run_montecarlo``'s ``done``) by (index, controller), each checked
    to be a sample of this run.

    Raises
    ------
    InputError
        Naming ``source`` and the result: a controller the run does not run (resuming
        would drop it), an index outside ``0 … samples − 1``, a pair given twice, or a
        friction, dead zone or lean that is not the draw of its index under ``config``.
    """
    names = tuple(controllers)
    out: dict[tuple[int, str], SampleResult] = {}
    draws: dict[int, SampleDraw] = {}
    for r in done:
        if r.controller not in names:
            raise InputError(
                f"{source}: a result of controller {r.controller!r}, which this run does not "
                f"run (it runs {list(names)}); resuming would drop it"
            )
        if not (0 <= r.index < config.samples):
            raise InputError(
                f"{source}: sample {r.index} of {r.controller!r} is outside this run's "
                f"0…{config.samples - 1} (samples = {config.samples})"
            )
        if (r.index, r.controller) in out:
            raise InputError(f"{source}: sample {r.index} of {r.controller!r} appears twice")
        d = draws.setdefault(r.index, draw_sample(config, r.index))
        for what in ("friction", "deadzone", "lean"):
            if abs(getattr(r, what) - getattr(d, what)) > 1e-12:
                raise InputError(
                    f"{source}: sample {r.index} has {what} {getattr(r, what)!r}, but seed "
                    f"{config.seed} draws {getattr(d, what)!r}: it comes from another run"
                )
        out[(r.index, r.controller)] = r
    return out


def _summary(name: str, rs: Sequence[SampleResult]) -> ControllerSummary:
    ok = sum(r.success for r in rs)
    peaks = np.array([r.peak_torque for r in rs])
    falls = [r.fell_at for r in rs if r.fell_at is not None]
    return ControllerSummary(
        controller=name,
        samples=len(rs),
        successes=ok,
        success_rate=ok / len(rs),
        peak_torque=tuple(float(v) for v in peaks.max(axis=0)),
        peak_torque_p95=float(np.percentile(peaks.max(axis=1), 95)),
        median_fell_at=float(np.median(falls)) if falls else None,
    )


def run_montecarlo(
    controllers: Iterable[str],
    config: MonteCarloConfig,
    *,
    workers: int = 1,
    engine: Engine = "local",
    client: Any = None,
    options: dict[str, dict[str, Any]] | None = None,
    chunks_per_worker: int = 4,
    chunk_size: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    done: Iterable[SampleResult] = (),
    on_chunk: Callable[[list[SampleResult]], None] | None = None,
    batched: bool = False,
) -> MonteCarloResult:
    """Run every controller on the same ``config.samples`` samples.

    Parameters
    ----------
    controllers
        Registry names (:data:`bioloid.control.registry.CONTROLLERS`), e.g.
        ``("robust", "dlqr")``.
    config
        The perturbations and the horizon.
    workers
        Processes (local) or, for Dask without a ``client``, LocalCluster workers.
    engine
        ``"local"`` or ``"dask"``.
    client
        For Dask: a ``distributed.Client`` or a scheduler address (``"tcp://host:8786"``);
        ``None`` starts a ``LocalCluster(n_workers=workers, processes=True)`` for the run.
    options
        Per controller name, keyword options of its factory.
    chunks_per_worker
        Work units per worker (load balancing).
    chunk_size
        At most this many samples per work unit (more units if needed): the grain of
        ``on_chunk``, so of what an interrupted run keeps.
    progress
        Called with (chunks done, chunks total).
    done
        Results of an earlier, interrupted run of the same configuration (e.g.
        :func:`results_from_rows` of its CSV file): those (sample, controller) pairs are
        not run again, and the result holds them beside the new ones (``resumed`` counts
        them). Each is checked against this run's draw of its index.
    on_chunk
        Called in this process with each finished work unit's results, as they finish
        (in any order): the hook for writing a checkpoint.
    batched
        Run the linear state-feedback controllers (``lqr``, ``dlqr``) on the planar plant
        through the compiled, batched loop (:mod:`bioloid.studies.batched`), a work unit per
        batch: the same outcome for every draw, much faster. The other controllers (and runs
        with finer sensor resolutions) run per sample as always; ``meta["batched"]`` lists
        the controllers that were batched.

    Raises
    ------
    InputError
        For an unknown controller or option, bad ``workers``/``engine``, or a ``done``
        result that is not this run's (another controller, index, or draw).
    """
    names = tuple(controllers)
    if not names:
        raise InputError("run_montecarlo: give at least one controller")
    for nm in names:  # fail early, in this process, on an unknown name or option
        check_controller(nm, ts=config.ts, **((options or {}).get(nm) or {}))
    check_pool(workers, engine)
    if chunk_size is not None and not (isinstance(chunk_size, int) and chunk_size >= 1):
        raise InputError(f"chunk_size must be a positive integer or None, got {chunk_size!r}")
    opts = dict(options or {})
    have = check_done(names, config, done)
    todo: dict[tuple[str, ...], list[int]] = {}  # controllers still to run -> samples
    for i in range(config.samples):
        need = tuple(c for c in names if (i, c) not in have)
        if need:
            todo.setdefault(need, []).append(i)
    jobs = [
        (need, config, idx, opts, batched)
        for need, indices in todo.items()
        for idx in chunks(indices, workers * max(1, chunks_per_worker), chunk_size)
    ]
    t0 = time.perf_counter()
    flat: list[SampleResult] = list(have.values())
    finished = 0

    def each(rs: list[SampleResult]) -> None:
        nonlocal finished
        finished += 1
        if on_chunk:
            on_chunk(rs)
        if progress:
            progress(finished, len(jobs))

    if jobs:
        flat += [r for rs in map_jobs(_run_chunk, jobs, workers, engine, client, each) for r in rs]
    wall = time.perf_counter() - t0
    results = {
        nm: tuple(sorted((r for r in flat if r.controller == nm), key=lambda r: r.index))
        for nm in names
    }
    return MonteCarloResult(
        config=config,
        engine=engine,
        workers=workers,
        wall_time=wall,
        results=results,
        summary={nm: _summary(nm, rs) for nm, rs in results.items()},
        meta={"batched": list(_batchable(tuple(names), config))} if batched else {},
        resumed=len(have),
    )


def _batchable(controllers: tuple[str, ...], config: MonteCarloConfig) -> tuple[str, ...]:
    from bioloid.studies.batched import batchable

    return batchable(controllers, config)


__all__ = [
    "ROW_CONFIG",
    "ControllerSummary",
    "MonteCarloResult",
    "SampleResult",
    "SampleSetup",
    "build_sample",
    "check_done",
    "peak_columns",
    "results_from_rows",
    "run_montecarlo",
    "run_sample",
    "sample_rows",
]
