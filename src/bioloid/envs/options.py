"""The gymnast environments' options: one frozen configuration, resolved from a scenario.

Every non-ideality of the simulator and every parameter the Monte Carlo draws is an option.
A value fixes the quantity; a ``(low, high)`` pair draws it uniformly at each reset from the
environment's seeded generator; ``randomize=True`` makes every option left unset a draw over
the Monte Carlo's range (:class:`bioloid.studies.draws.MonteCarloConfig`). Options
left unset otherwise take the chapter-6 scenario's value (``scenario``, default
``all-nonidealities``: the robot as it is).

The draw of a reset is the Monte Carlo's own (:func:`~bioloid.studies.draws.draw_sample`
with a seed taken from the environment's generator), so a reset can also replay sample ``i``
of a Monte Carlo run exactly (``env.reset(options={"draw": draw_sample(config, i)})``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from bioloid.envs._checks import Range, value_range
from bioloid.errors import InputError, check_nonnegative, check_positive
from bioloid.robots import ChainRobot
from bioloid.simulation.sensors import SensorConfig
from bioloid.simulation.task import FALL_ANGLE
from bioloid.studies.draws import MonteCarloConfig, SampleDraw, draw_sample
from bioloid.studies.scenarios import Scenario, get_scenario

#: The scenario whose non-idealities the environments default to: encoders, gyroscope,
#: 10 % servo dead zone, hand–bar friction, 10 ms control period, planar plant.
DEFAULT_SCENARIO = "all-nonidealities"

_MC = MonteCarloConfig()


def _range(name: str, value: Any, low: float = 0.0, high: float = math.inf) -> Range:
    """A fixed value or a (low, high) pair as a range, checked to lie in [low, high)."""
    return value_range(name, value, low, high, closed=False)


def _flag(name: str, value: Any) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise InputError(f"{name} must be True or False, got {value!r}")
    return bool(value)


@dataclass(frozen=True)
class GymnastOptions:
    """The resolved options of a gymnast environment (see :func:`resolve_options`).

    Attributes
    ----------
    plant
        ``"planar"`` (our RK4 chain) or ``"mujoco"``.
    plant_step
        The plant's integration step h (s).
    ts
        Control period (s): one ``step`` holds the action for ``ts``.
    duration
        Episode length (s): ``truncated`` after ``round(duration / ts)`` steps.
    sensors
        Encoder and gyroscope quantisation and noise.
    deadzone
        Servo dead zone range (fraction of the speed range).
    friction
        Hand–bar viscous friction range (N·m·s/rad).
    spread
        Relative spread of the links' masses, inertias and lengths (0.10: ±10 %).
    lean
        Half-range of the start's lean (rad).
    joint_offset
        Half-range of the start's shoulder and hip angles (rad).
    x0
        The start [q1 − π/2, q2, q3, q̇1, q̇2, q̇3], or ``None``: the Monte Carlo's start
        (the body's own upright equilibrium for the drawn joint offsets, plus the lean).
    fall_angle
        CoG angle from the vertical that ends an episode (rad).
    check_limits
        End an episode when a shoulder or hip passes its limit (§4.1).
    max_torque
        Saturation of one servo (N·m).
    torque_cost
        Weight of the torque term of the reward.
    """

    plant: Literal["planar", "mujoco"]
    plant_step: float
    ts: float
    duration: float
    sensors: SensorConfig
    deadzone: Range
    friction: Range
    spread: float
    lean: float
    joint_offset: float
    x0: tuple[float, ...] | None
    fall_angle: float
    check_limits: bool
    max_torque: float
    torque_cost: float

    @property
    def steps(self) -> int:
        """Steps of a full episode."""
        return max(1, math.floor(self.duration / self.ts + 1e-9))

    def montecarlo(self, seed: int) -> MonteCarloConfig:
        """The Monte Carlo configuration whose draws these options make (seed ``seed``)."""
        return MonteCarloConfig(
            samples=1,
            seed=seed,
            duration=self.duration,
            spread=self.spread,
            friction=self.friction,
            deadzone=self.deadzone,
            lean=self.lean,
            joint_offset=self.joint_offset,
            ts=self.ts,
            plant_step=self.plant_step,
            plant=self.plant,
            encoders=self.sensors.encoder,
            gyro=self.sensors.gyro,
        )

    def draw(self, rng: np.random.Generator, robot: ChainRobot) -> SampleDraw:
        """One reset's draw, with the Monte Carlo's :func:`draw_sample` (seed from ``rng``)."""
        seed = int(rng.integers(0, 2**63 - 1))
        return draw_sample(self.montecarlo(seed), 0, robot.n)


def resolve_options(
    scenario: str | Scenario = DEFAULT_SCENARIO,
    *,
    randomize: bool = False,
    plant: str | None = None,
    plant_step: float | None = None,
    ts: float | None = None,
    duration: float | None = None,
    encoder: bool | None = None,
    gyro: bool | None = None,
    encoder_resolution: float | None = None,
    speed_resolution: float | None = None,
    gyro_resolution: float | None = None,
    angle_noise: float = 0.0,
    rate_noise: float = 0.0,
    gyro_noise: float = 0.0,
    deadzone: float | Range | None = None,
    friction: bool | float | Range | None = None,
    spread: float | None = None,
    lean: float | None = None,
    joint_offset: float | None = None,
    x0: tuple[float, ...] | list[float] | None = None,
    fall_angle: float = FALL_ANGLE,
    check_limits: bool = True,
    max_torque: float = 1.0,
    torque_cost: float = 0.1,
    robot: ChainRobot | None = None,
    default_x0: tuple[float, ...] | None = None,
) -> GymnastOptions:
    """Resolve an environment's keyword options against ``scenario``.

    Parameters
    ----------
    scenario
        A chapter-6 scenario (name or :class:`~bioloid.studies.scenarios.Scenario`): the
        defaults of ``plant``, ``ts``, ``duration``, ``encoder``, ``gyro``, ``deadzone``,
        ``friction`` and ``x0``. Its controller and angle compensation are not the
        environment's business (the policy is).
    randomize
        Options left ``None`` among ``deadzone``, ``friction``, ``spread``, ``lean``,
        ``joint_offset`` and ``x0`` take the Monte Carlo's ranges and start instead of the
        scenario's values.
    deadzone, friction
        A value or a ``(low, high)`` range; ``friction`` also takes ``True`` (the robot
        data's 0.3 N·m·s/rad) or ``False`` (none).
    x0
        The start relative to the handstand; ``default_x0`` replaces the scenario's (the
        swing-up starts hanging).
    Other parameters
        As :class:`GymnastOptions` and :class:`~bioloid.simulation.sensors.SensorConfig`.

    Raises
    ------
    InputError
        Naming the option and the value expected.
    """
    sc = get_scenario(scenario) if isinstance(scenario, str) else scenario
    if not isinstance(sc, Scenario):
        raise InputError(f"scenario must be a scenario name or a Scenario, got {scenario!r}")
    rand = _flag("randomize", randomize)
    kind = sc.plant if plant is None else plant
    if kind not in ("planar", "mujoco"):
        raise InputError(f"plant must be 'planar' or 'mujoco', got {kind!r}")
    sens_kw: dict[str, Any] = {
        "encoder": _flag("encoder", sc.encoder if encoder is None else encoder),
        "gyro": _flag("gyro", sc.gyro if gyro is None else gyro),
        "gyro_resolution": gyro_resolution,
        "angle_noise": angle_noise,
        "rate_noise": rate_noise,
        "gyro_noise": gyro_noise,
    }
    if encoder_resolution is not None:
        sens_kw["encoder_resolution"] = encoder_resolution
    if speed_resolution is not None:
        sens_kw["speed_resolution"] = speed_resolution
    sensors = SensorConfig(**sens_kw)
    if deadzone is None:
        dz = _MC.deadzone if rand else (sc.deadzone, sc.deadzone)
    else:
        dz = _range("deadzone", deadzone, 0.0, 1.0)
    if friction is None and rand:
        fr = _MC.friction
    elif friction is None or isinstance(friction, bool):
        on = sc.friction if friction is None else friction
        nominal = 0.3 if robot is None else float(robot.joints[0].friction)
        value = (sc.bar_friction if sc.bar_friction is not None else nominal) if on else 0.0
        fr = (value, value)
    else:
        fr = _range("friction", friction)
    spread_v = (
        (_MC.spread if rand else 0.0)
        if spread is None
        else check_nonnegative("spread", spread, what="a number")
    )
    if spread_v >= 1:
        raise InputError(f"spread must be a fraction in [0, 1), got {spread!r}")
    lean_v = (
        (_MC.lean if rand else 0.0)
        if lean is None
        else check_nonnegative("lean", lean, what="a number")
    )
    offs_v = (
        (_MC.joint_offset if rand else 0.0)
        if joint_offset is None
        else check_nonnegative("joint_offset", joint_offset, what="a number")
    )
    start: tuple[float, ...] | None
    if x0 is not None:
        start = tuple(float(v) for v in x0)
    elif default_x0 is not None:
        start = default_x0
    else:
        start = None if rand else sc.x0
    if start is not None and (len(start) != 6 or not all(math.isfinite(v) for v in start)):
        raise InputError(f"x0 must be 6 finite numbers [q1-π/2, q2, q3, q̇1, q̇2, q̇3], got {x0!r}")
    if not (isinstance(fall_angle, (int, float)) and 0 < fall_angle <= math.pi):
        raise InputError(f"fall_angle must be in (0, π] rad, got {fall_angle!r}")
    opts = GymnastOptions(
        plant=kind,  # type: ignore[arg-type]
        plant_step=check_positive("plant_step", sc_or(plant_step, 1e-3)),
        ts=check_positive("ts", sc_or(ts, sc.ts)),
        duration=check_positive("duration", sc_or(duration, sc.duration)),
        sensors=sensors,
        deadzone=dz,
        friction=fr,
        spread=spread_v,
        lean=lean_v,
        joint_offset=offs_v,
        x0=start,
        fall_angle=float(fall_angle),
        check_limits=_flag("check_limits", check_limits),
        max_torque=check_positive("max_torque", max_torque),
        torque_cost=check_nonnegative("torque_cost", torque_cost, what="a number"),
    )
    k = round(opts.ts / opts.plant_step)
    if k < 1 or abs(k * opts.plant_step - opts.ts) > 1e-9 * max(opts.ts, 1.0):
        raise InputError(
            f"ts = {opts.ts!r} s must be a whole multiple of plant_step = {opts.plant_step!r} s"
        )
    opts.montecarlo(0)  # the Monte Carlo's own checks of the ranges
    return opts


def sc_or(value: float | None, default: float) -> float:
    """``value``, or ``default`` when it is ``None``."""
    return default if value is None else value
