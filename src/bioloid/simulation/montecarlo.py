"""Monte Carlo robustness of the handstand balance, on local processes or on Dask.

Each sample draws a perturbed gymnast and a start, builds the plant from the perturbed data
and the controller from the *nominal* data (the controller never knows the sample), and
runs the closed loop of :func:`bioloid.simulation.loop.simulate` with every non-ideality on:
quantised encoders and gyroscope, the servos' dead zone and 2 N·m saturation, hand–bar
friction, 10 ms sampling and the real CoG offsets.

What a sample draws (uniform, independently per link; :class:`MonteCarloConfig`):

* mass, planar inertia, length of each link: ×(1 ± ``spread``) (the CoG distance scales
  with the length, so the CoG stays at the same fraction of the link);
* hand–bar friction in [0, 0.5] N·m·s/rad and servo dead zone in [0, 12 %];
* the initial lean: q1 is the sample's own upright equilibrium (CoG over the bar) plus a
  lean in ±``lean``; shoulders and hips start at ±``joint_offset``.

Sample ``i`` of a run with seed ``s`` uses ``numpy.random.default_rng([s, i])``: the draws
do not depend on the engine, the number of workers or the chunking, so a run is
reproducible and the same samples go to every controller.

Engines: ``"local"`` (``concurrent.futures.ProcessPoolExecutor``, the default; one worker
runs in-process) and ``"dask"`` (``dask.distributed``: a given ``Client``, a scheduler
address, or a ``LocalCluster`` started for the run). Dask rather than Ray: it is a pure
Python dependency already in ``pyproject`` (``dask[distributed]``), its ``LocalCluster``
runs the tests on the same machine and the same futures API scales to a cluster
(``dask-jobqueue`` / ``dask-kubernetes``), while Ray needs its own heavy runtime.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any, Literal, TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from bioloid.control.base import Controller
from bioloid.control.registry import check_controller
from bioloid.errors import InputError
from bioloid.robots import ChainRobot, load_chain_robot
from bioloid.simulation.actuators import ServoActuator
from bioloid.simulation.hangtest import plant_controller
from bioloid.simulation.loop import FALL_ANGLE, SimResult, simulate
from bioloid.simulation.plants import Plant, make_plant
from bioloid.simulation.sensors import SensorConfig
from bioloid.simulation.workers import map_jobs, stop_on_signals

FloatArray = NDArray[np.float64]
Engine = Literal["local", "dask"]

#: Horizon (s) of :func:`sample_recovery`: four e-foldings of the slow unstable mode
#: (λ ≈ 5.3 rad/s about f*).
RECOVERY_HORIZON = 0.8


@dataclass(frozen=True)
class MonteCarloConfig:
    """What a Monte Carlo run perturbs and how long each sample runs.

    Attributes
    ----------
    samples
        Number of samples.
    seed
        Seed of the draws (sample i uses ``default_rng([seed, i])``).
    duration
        Simulated time per sample (s).
    spread
        Relative spread of masses, inertias and lengths (0.10: ±10 %).
    friction
        Range of the hand–bar friction (N·m·s/rad).
    deadzone
        Range of the servo dead zone (fraction of the speed range).
    lean
        Half-range of the initial lean about the sample's upright equilibrium (rad).
    joint_offset
        Half-range of the initial shoulder and hip angles (rad).
    ts
        Controller sample time (s).
    plant_step
        RK4 step of the planar plant (s).
    plant
        ``"planar"`` or ``"mujoco"``.
    encoders, gyro
        Quantise the encoders (0.293°, and the servos' speed readings) and the gyroscope
        (10 °/s), in the hanging experiment and in the balance; ``False`` gives that sensor
        the true value, for studies of what each quantiser costs.
    """

    samples: int = 100
    seed: int = 0
    duration: float = 5.0
    spread: float = 0.10
    friction: tuple[float, float] = (0.0, 0.5)
    deadzone: tuple[float, float] = (0.0, 0.12)
    lean: float = 0.01
    joint_offset: float = 0.01
    ts: float = 0.01
    plant_step: float = 2e-3
    plant: str = "planar"
    encoders: bool = True
    gyro: bool = True

    def __post_init__(self) -> None:
        for name in ("encoders", "gyro"):
            if not isinstance(getattr(self, name), bool):
                raise InputError(f"{name} must be True or False, got {getattr(self, name)!r}")
        if not (isinstance(self.samples, int) and self.samples >= 1):
            raise InputError(f"samples must be a positive integer, got {self.samples!r}")
        if not (math.isfinite(self.duration) and self.duration > 0):
            raise InputError(
                f"duration must be a positive number of seconds, got {self.duration!r}"
            )
        if not (0 <= self.spread < 1):
            raise InputError(f"spread must be a fraction in [0, 1), got {self.spread!r}")
        lo, hi = self.friction
        if not (0 <= lo <= hi):
            raise InputError(f"friction range must satisfy 0 <= low <= high, got {self.friction!r}")
        lo, hi = self.deadzone
        if not (0 <= lo <= hi < 1):
            raise InputError(f"deadzone range must lie in [0, 1), got {self.deadzone!r}")
        if not (self.lean >= 0 and self.joint_offset >= 0):
            raise InputError(
                f"lean and joint_offset must be >= 0 rad, got {self.lean!r}, {self.joint_offset!r}"
            )
        if self.plant not in ("planar", "mujoco"):
            raise InputError(f"plant must be 'planar' or 'mujoco', got {self.plant!r}")


@dataclass(frozen=True)
class SampleDraw:
    """The perturbation of one sample."""

    index: int
    mass: tuple[float, ...]
    inertia: tuple[float, ...]
    length: tuple[float, ...]
    friction: float
    deadzone: float
    lean: float
    joint_offset: tuple[float, ...]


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


#: The run's settings each CSV row carries, so a file is only resumed by the same run.
ROW_CONFIG = ("seed", "duration", "plant", "encoders", "gyro")


def sample_rows(config: MonteCarloConfig, results: Iterable[SampleResult]) -> list[dict[str, Any]]:
    """Samples' outcomes as flat rows (one per sample and controller, for a CSV file).

    Each row holds the :class:`SampleResult` fields, with ``peak_torque`` the largest
    joint's and ``peak_torque_q2`` … the actuated joints' own (joint 1, the hands, is
    passive), and the run's settings :data:`ROW_CONFIG`.
    """
    out = []
    for r in results:
        row = {**dataclasses.asdict(r), "peak_torque": max(r.peak_torque)}
        row.update({f"peak_torque_q{j + 2}": v for j, v in enumerate(r.peak_torque)})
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


# --------------------------------------------------------------------------- draws


def draw_sample(config: MonteCarloConfig, index: int, n: int = 3) -> SampleDraw:
    """The perturbation of sample ``index`` (independent of engine and chunking)."""
    rng = np.random.default_rng([config.seed, index])
    s = config.spread

    def scale() -> tuple[float, ...]:
        return tuple(float(v) for v in rng.uniform(1 - s, 1 + s, n))

    mass, inertia, length = scale(), scale(), scale()
    friction = float(rng.uniform(*config.friction))
    deadzone = float(rng.uniform(*config.deadzone))
    lean = float(rng.uniform(-config.lean, config.lean))
    offs = tuple(float(v) for v in rng.uniform(-config.joint_offset, config.joint_offset, n - 1))
    return SampleDraw(index, mass, inertia, length, friction, deadzone, lean, offs)


def perturbed_robot(robot: ChainRobot, draw: SampleDraw) -> ChainRobot:
    """The robot with the sample's masses, inertias, lengths and hand–bar friction."""
    links = tuple(
        dataclasses.replace(
            lk,
            mass=lk.mass * m,
            inertia=lk.inertia * i,
            length=lk.length * ln,
            com_distance=lk.com_distance * ln,
        )
        for lk, m, i, ln in zip(robot.links, draw.mass, draw.inertia, draw.length, strict=True)
    )
    joints = tuple(
        j if j.actuated else dataclasses.replace(j, friction=draw.friction) for j in robot.joints
    )
    return dataclasses.replace(robot, links=links, joints=joints)


def upright_q1(robot: ChainRobot, posture: Sequence[float]) -> float:
    """q1 that puts the robot's real CoG over the bar with the other joints at ``posture``."""
    from bioloid.control.swingup import upright_equilibrium
    from bioloid.dynamics import PlanarChain

    chain = PlanarChain(robot.view("real", friction=False))
    return float(upright_equilibrium(chain, posture)[0])


# --------------------------------------------------------------------------- one sample


def start_state(real: ChainRobot, draw: SampleDraw) -> FloatArray:
    """A sample's initial angles (rad): its joint offsets, and q1 at the real robot's own
    upright equilibrium for them plus the drawn lean."""
    q0 = np.zeros(real.n)
    q0[1:] = draw.joint_offset
    q0[0] = upright_q1(real, draw.joint_offset) + draw.lean
    return q0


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

    ``options`` go to the controller's factory; ``robot`` is the nominal data (default the
    gymnast); ``draw`` replaces the sample's own draw (studies that change its start).
    """
    nominal = robot if robot is not None else load_chain_robot("gymnast")
    d = draw if draw is not None else draw_sample(config, index, nominal.n)
    real = perturbed_robot(nominal, d)
    plant = make_plant(
        "mujoco" if config.plant == "mujoco" else "planar",
        real,
        com="real",
        friction=True,
        h=config.plant_step,
    )
    sensors = SensorConfig(encoder=config.encoders, gyro=config.gyro)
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
    out = setup.simulate(config.duration).outcome
    d = setup.draw
    return SampleResult(
        index=index,
        controller=controller,
        success=bool(out.balanced),
        fell_at=out.fell_at,
        peak_torque=tuple(out.peak_torque),
        reason=out.reason,
        lean=d.lean,
        friction=d.friction,
        deadzone=d.deadzone,
    )


def _run_chunk(
    controllers: tuple[str, ...],
    config: MonteCarloConfig,
    indices: tuple[int, ...],
    options: dict[str, dict[str, Any]],
) -> list[SampleResult]:
    robot = load_chain_robot("gymnast")
    out: list[SampleResult] = []
    for i in indices:
        d = draw_sample(config, i, robot.n)
        for c in controllers:
            out.append(run_sample(c, config, i, options.get(c), robot, d))
    return out


def _chunks(indices: Sequence[int], parts: int, size: int | None = None) -> list[tuple[int, ...]]:
    """``indices`` dealt round-robin into ``parts`` work units, more if a unit would hold
    more than ``size`` samples."""
    n = len(indices)
    if size is not None:
        parts = max(parts, -(-n // size))
    parts = max(1, min(n, parts))
    return [tuple(indices[k::parts]) for k in range(parts)]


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


_T = TypeVar("_T")


def _map_local(
    fn: Callable[..., _T],
    jobs: Sequence[tuple[Any, ...]],
    workers: int,
    each: Callable[[_T], None] | None = None,
) -> list[_T]:
    """``fn(*job)`` for every job, returned in the jobs' order: in this process for one
    worker, else on worker processes; ``each(result)`` is called in this process as each
    job finishes (in any order). Ctrl-C and SIGTERM stop it within a second, keeping what
    ``each`` was given (:func:`bioloid.simulation.workers.map_jobs`)."""
    return map_jobs(fn, jobs, workers, each)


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
    _check_pool(workers, engine)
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
        (need, config, idx, opts)
        for need, indices in todo.items()
        for idx in _chunks(indices, workers * max(1, chunks_per_worker), chunk_size)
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
        flat += [r for rs in _map(_run_chunk, jobs, workers, engine, client, each) for r in rs]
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
        resumed=len(have),
    )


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


def _map_dask(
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


def _check_engine(engine: str) -> None:
    if engine not in ("local", "dask"):
        raise InputError(f"engine must be 'local' or 'dask', got {engine!r}")


def _check_pool(workers: int, engine: str) -> None:
    """Refuse a worker count that is not a positive integer, and an unknown engine."""
    if not (isinstance(workers, int) and workers >= 1):
        raise InputError(f"workers must be a positive integer, got {workers!r}")
    _check_engine(engine)


def _map(
    fn: Callable[..., _T],
    jobs: Sequence[tuple[Any, ...]],
    workers: int,
    engine: Engine,
    client: Any = None,
    each: Callable[[_T], None] | None = None,
) -> list[_T]:
    """``fn(*job)`` for every job on ``engine``, in the jobs' order."""
    if engine == "dask":
        return _map_dask(fn, jobs, workers, client, each)
    return _map_local(fn, jobs, workers, each)


# --------------------------------------------------------------------------- basin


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


def _basin_point(
    controller: str,
    config: MonteCarloConfig,
    k: int,
    lean: float,
    deadzone: float,
    options: dict[str, Any] | None,
) -> bool:
    """Whether ``controller`` recovers from ``lean`` on the nominal robot (one sweep point)."""
    robot = load_chain_robot("gymnast")
    d = SampleDraw(
        k,
        (1.0,) * 3,
        (1.0,) * 3,
        (1.0,) * 3,
        robot.joints[0].friction,
        deadzone,
        float(lean),
        (0.0,) * (robot.n - 1),
    )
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
    _check_engine(engine)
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
    jobs = [
        (c, cfg, k, float(lean), deadzone, opts.get(c))
        for c in controllers
        for k, lean in enumerate(lv)
    ]
    ok = np.array(_map(_basin_point, jobs, min(workers, len(jobs)), engine, client), dtype=bool)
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
    from bioloid.control.recovery import recovery_excursion
    from bioloid.dynamics import PlanarChain

    nominal = robot if robot is not None else load_chain_robot("gymnast")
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
    robot = load_chain_robot("gymnast")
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
    _check_pool(workers, engine)
    jobs = [(config, idx, duration) for idx in _chunks(range(config.samples), workers * 4)]
    out = np.empty(config.samples)
    for pairs in _map(_recovery_chunk, jobs, workers, engine, client):
        for i, v in pairs:
            out[i] = v
    return out
