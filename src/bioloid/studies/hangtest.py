"""The hanging experiment: identify the gymnast on the bar before the handstand.

The gymnast hangs from the bar at rest (every swing-up starts there). Its shoulders and hips
follow a multisine posture reference through a PD torque loop while the hands swing freely;
the controller's own sensors (quantised encoders, the torso gyroscope) and its torque
commands are logged, and :func:`bioloid.identification.chain.identify_chain` estimates the
chain's base parameters, the hand–bar friction and the servos' dead zones. The
``identified`` balance controller (:func:`bioloid.control.robust.identified_controller`,
built here by :func:`plant_controller`) is then designed on that estimate instead of the
nominal data: it knows of the robot only what this experiment measured.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from bioloid.control.base import Controller, Measurement
from bioloid.control.registry import controller_spec, make_controller
from bioloid.errors import InputError
from bioloid.identification.chain import ChainIdentification, identify_chain
from bioloid.robots import ChainRobot
from bioloid.simulation.actuators import Actuator
from bioloid.simulation.loop import simulate
from bioloid.simulation.plants import Plant
from bioloid.simulation.sensors import SensorConfig
from bioloid.units import FloatArray


@dataclass(frozen=True)
class HangingExperiment:
    """The excitation of the hanging experiment.

    Attributes
    ----------
    duration
        Length of the run (s).
    ts
        Control and logging period (s).
    centre
        Posture the multisine moves about (shoulders, hips; rad). The hips stay clear of
        their −11.7° stop.
    amplitude
        Peak deviation of each joint's reference from ``centre`` (rad).
    frequencies
        Frequencies of the multisine (Hz); each joint gets them all with its own phases.
    ramp
        Time over which the excitation fades in (s).
    kp, kd
        PD gains of the posture loop (N·m/rad, N·m·s/rad).
    torque_limit
        Clip of the PD torque (N·m).
    seed
        Seed of the multisine phases.
    """

    duration: float = 10.0
    ts: float = 0.01
    centre: tuple[float, ...] = (0.0, 0.5)
    amplitude: tuple[float, ...] = (0.6, 0.4)
    frequencies: tuple[float, ...] = (0.3, 0.55, 0.9, 1.4, 2.1)
    ramp: float = 1.0
    kp: float = 6.0
    kd: float = 0.25
    torque_limit: float = 1.8
    seed: int = 0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.duration) and self.duration > 0):
            raise InputError(
                f"duration must be a positive number of seconds, got {self.duration!r}"
            )
        if not (math.isfinite(self.ts) and self.ts > 0):
            raise InputError(f"ts must be a positive number of seconds, got {self.ts!r}")
        if len(self.centre) != len(self.amplitude):
            raise InputError(
                f"centre and amplitude need one entry per actuated joint, got "
                f"{len(self.centre)} and {len(self.amplitude)}"
            )
        if not self.frequencies or any(not (f > 0) for f in self.frequencies):
            raise InputError(f"frequencies must be positive (Hz), got {self.frequencies!r}")

    @functools.cached_property
    def _phases(self) -> FloatArray:
        """The multisine's phases, one row per joint (drawn once from ``seed``)."""
        rng = np.random.default_rng(self.seed)
        return rng.uniform(0, 2 * math.pi, (len(self.centre), len(self.frequencies)))

    def reference(self, t: float) -> FloatArray:
        """The posture reference at ``t`` (rad), one angle per actuated joint."""
        freqs = np.asarray(self.frequencies)
        phases = self._phases
        fade = min(1.0, t / self.ramp) if self.ramp > 0 else 1.0
        wave = np.sin(2 * math.pi * freqs * t + phases).sum(axis=1) / math.sqrt(freqs.size)
        wave = np.clip(wave / 1.6, -1.0, 1.0)
        ref: FloatArray = np.asarray(self.centre) + fade * np.asarray(self.amplitude) * wave
        return ref


class ExcitationController:
    """PD tracking of :meth:`HangingExperiment.reference`; logs what it saw and commanded."""

    def __init__(self, experiment: HangingExperiment, actuated: NDArray[np.bool_]) -> None:
        self.experiment = experiment
        self.ts = experiment.ts
        self.name = "hanging-excitation"
        self._act = np.flatnonzero(actuated)
        self.log_t: list[float] = []
        self.log_q: list[FloatArray] = []
        self.log_u: list[FloatArray] = []

    @classmethod
    def for_robot(cls, experiment: HangingExperiment, robot: ChainRobot) -> ExcitationController:
        """The excitation of ``robot``'s actuated joints.

        Raises
        ------
        InputError
            If the experiment moves another number of joints than the robot actuates.
        """
        act = np.array([j.actuated for j in robot.joints])
        if len(experiment.centre) != int(act.sum()):
            raise InputError(
                f"the experiment moves {len(experiment.centre)} joints, the robot has "
                f"{int(act.sum())} actuated"
            )
        return cls(experiment, act)

    def reset(self) -> None:
        """Forget the log."""
        self.log_t, self.log_q, self.log_u = [], [], []

    def compute(self, t: float, meas: Measurement) -> FloatArray:
        """PD torque towards the reference (N·m)."""
        e = self.experiment
        q = meas.q[self._act]
        qd = meas.qd[self._act]
        u = np.clip(e.kp * (e.reference(t) - q) - e.kd * qd, -e.torque_limit, e.torque_limit)
        self.log_t.append(t)
        self.log_q.append(meas.q.copy())
        self.log_u.append(u.copy())
        return np.asarray(u)


@dataclass(frozen=True)
class HangingRecord:
    """What the hanging experiment logged, and the estimate made from it."""

    t: FloatArray
    q: FloatArray
    u: FloatArray
    identification: ChainIdentification
    meta: dict[str, Any] = field(default_factory=dict)


def hanging_rest(plant: Plant, posture: FloatArray) -> FloatArray:
    """The plant's hanging rest state with the actuated joints at ``posture`` (rad)."""
    from bioloid.dynamics import PlanarChain, hanging_equilibrium

    view = "real" if plant.com == "real" else "controller"
    chain = PlanarChain(plant.robot.view(view, friction=False))  # type: ignore[arg-type]
    return hanging_equilibrium(chain, posture)


def run_hanging_experiment(
    plant: Plant,
    *,
    experiment: HangingExperiment | None = None,
    sensors: SensorConfig | None = None,
    actuator: Actuator | None = None,
    seed: int = 0,
) -> HangingRecord:
    """Run the hanging experiment on ``plant`` and identify the chain from its log.

    The plant starts at rest, hanging, with the joints at the excitation's centre; the
    log holds the *measured* angles (``sensors``) and the *commanded* torques, which is all
    a real robot would have.

    Parameters
    ----------
    plant
        The robot as it is (planar or MuJoCo plant).
    experiment
        The excitation (default :class:`HangingExperiment`).
    sensors
        Sensor non-idealities (default: quantised encoders and gyroscope).
    actuator
        Torque request → delivered torque (the servos' dead zone and saturation).
    seed
        Seed of the sensor noise.

    Returns
    -------
    HangingRecord
        The log and :func:`bioloid.identification.chain.identify_chain`'s estimate.

    Raises
    ------
    InputError
        If the experiment does not fit the robot or ends early (a joint limit).
    """
    exp = experiment if experiment is not None else HangingExperiment()
    ctrl = ExcitationController.for_robot(exp, plant.robot)
    q0 = hanging_rest(plant, np.asarray(exp.centre, dtype=float))
    res = simulate(
        plant,
        ctrl,
        duration=exp.duration,
        q0=q0,
        sensors=sensors if sensors is not None else SensorConfig(encoder=True, gyro=True),
        actuator=actuator,
        seed=seed,
        fall_angle=math.pi,
    )
    if not res.outcome.balanced:  # here: the run ended early (a joint limit)
        raise InputError(f"the hanging experiment did not complete: {res.outcome.reason}")
    return excitation_record(ctrl, plant.robot, reason=res.outcome.reason)


def excitation_record(
    ctrl: ExcitationController, robot: ChainRobot, *, reason: str = ""
) -> HangingRecord:
    """Identify the chain from what ``ctrl`` logged during a completed hanging experiment.

    Shared by the simulator (:func:`run_hanging_experiment`) and the bus
    (:func:`bioloid.run.runner.run_hanging_experiment_bus`): the estimate uses the
    log only, with ``robot``'s nominal kinematics as the template.
    """
    t = np.asarray(ctrl.log_t)
    q = np.asarray(ctrl.log_q)
    u = np.asarray(ctrl.log_u)
    ident = identify_chain(t, q, u, robot.view("controller", friction=False))
    return HangingRecord(t=t, q=q, u=u, identification=ident, meta={"reason": reason})


def controller_options(ident: ChainIdentification, robot: ChainRobot) -> dict[str, Any]:
    """The ``identified`` controller's options from an estimate.

    Returns
    -------
    dict
        ``{"chain": the identified PlanarChain (``robot``'s nominal kinematics), "deadzone_torque":
        its dead zones clipped at 0 (N·m)}``.
    """
    return {
        "chain": ident.chain(robot.view("controller", friction=False)),
        "deadzone_torque": np.clip(ident.deadzone_torque, 0.0, None),
    }


def hanging_x0(plant: Plant, experiment: HangingExperiment | None = None) -> FloatArray:
    """Where the hanging experiment starts, as a scenario's ``x0``: [q1 − π/2, q2, …, rates].

    At rest below the bar with the actuated joints at the excitation's centre (what
    ``bioloid bus serve --physics … --x0 hanging`` serves).
    """
    exp = experiment if experiment is not None else HangingExperiment()
    q = hanging_rest(plant, np.asarray(exp.centre, dtype=float))
    q[0] -= math.pi / 2
    return np.concatenate([q, np.zeros_like(q)])


def identification_options(
    plant: Plant,
    *,
    ts: float = 0.01,
    sensors: SensorConfig | None = None,
    actuator: Actuator | None = None,
    seed: int = 0,
    experiment: HangingExperiment | None = None,
) -> dict[str, Any]:
    """Run the hanging experiment on ``plant`` and return the ``identified`` controller's options.

    Parameters
    ----------
    plant
        The robot as it is.
    ts
        Controller period of the experiment (s).
    sensors, actuator, seed
        As :func:`run_hanging_experiment`.
    experiment
        The excitation (default :class:`HangingExperiment` at ``ts``).

    Returns
    -------
    dict
        ``{"chain": the identified PlanarChain, "deadzone_torque": its dead zones (N·m)}``.
    """
    exp = experiment if experiment is not None else HangingExperiment(ts=ts)
    rec = run_hanging_experiment(
        plant, experiment=exp, sensors=sensors, actuator=actuator, seed=seed
    )
    return controller_options(rec.identification, plant.robot)


def plant_controller(
    name: str,
    nominal: ChainRobot,
    plant: Plant,
    *,
    ts: float = 0.01,
    sensors: SensorConfig | None = None,
    actuator: Actuator | None = None,
    seed: int = 0,
    **options: Any,
) -> Controller:
    """Build controller ``name`` for a run on ``plant``.

    A controller whose :class:`~bioloid.control.registry.ControllerSpec` needs the
    identification is designed on the hanging experiment run first on ``plant`` with the
    same sensors and actuator; any other comes from the registry with ``nominal``. The
    plant's own data serve the experiment's physics only; the controller sees the
    experiment's log.

    Parameters
    ----------
    name
        Registry name (:data:`bioloid.control.registry.CONTROLLERS`).
    nominal
        The robot data the controller is given.
    plant
        The robot as it is (only the experiment touches it).
    ts
        Controller period (s).
    sensors, actuator
        What the run will use; the experiment uses the same.
    seed
        Seed of the run; the experiment's sensor noise uses ``seed + 7919``.
    **options
        Options of the controller's factory.

    Returns
    -------
    Controller
    """
    if controller_spec(name).needs_identification:
        options = {
            **identification_options(
                plant, ts=ts, sensors=sensors, actuator=actuator, seed=seed + 7919
            ),
            **options,
        }
    return make_controller(name, nominal, ts=ts, **options)
