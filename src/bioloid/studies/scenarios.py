"""The chapter-6 handstand suite: one frozen configuration per figure of the thesis.

Each scenario names the controller, its sample time, the angle compensation, the sensor and
actuator non-idealities and the hand-bar friction, with the outcome the thesis reports.
The thesis adds the non-idealities in turn (§6.4); we read the order as

    dlqr-10ms → compensated-all → encoder-quantized → gyro-quantized → deadzone,
    gyro-quantized + hand-bar friction → bar-friction.

so ``deadzone`` and ``bar-friction`` each add one thing to ``gyro-quantized`` (the friction
run without the dead zone, which already fails on its own).

Initial condition (all scenarios): a lean of the arms, q = (π/2 + 0.05 rad, 0, 0), at rest.
The thesis's figures start from a small lean and print no value. 0.05 rad is close to the
posture that puts the real CoG over the bar (α = 0.054 rad); the shoulders and hips start
0.05 rad from the Table 6.1 set point. With it the thesis's "2 N·m is never reached" (§6.4)
holds; the basin of the balancing scenarios under our fall criterion is about 0.05-0.10 rad
of lean (docs/simulation.md).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from bioloid.control.controllers import Compensation
from bioloid.errors import InputError, check_fraction
from bioloid.robots import ChainRobot, load_chain_robot
from bioloid.simulation.actuators import ServoActuator
from bioloid.simulation.loop import SimResult, simulate
from bioloid.simulation.plants import make_plant
from bioloid.simulation.sensors import SensorConfig
from bioloid.simulation.task import FALL_ANGLE
from bioloid.studies.hangtest import plant_controller

#: The state x0 = [q1 − π/2, q2, q3, q̇1, q̇2, q̇3] every scenario starts from.
DEFAULT_X0 = (0.05, 0.0, 0.0, 0.0, 0.0, 0.0)

MAX_TS = 1.0
"""The longest controller sample time a scenario accepts (s)."""

MAX_X0_RATE = 100.0
"""The largest initial joint rate a scenario accepts (rad/s); the AX-12 turns at most ~12."""


def _is_real(v: object) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _real(name: str, v: object) -> None:
    if not _is_real(v):
        raise InputError(f"{name} must be a number, got {v!r}")


@dataclass(frozen=True)
class Scenario:
    """One closed-loop experiment of chapter 6.

    Attributes
    ----------
    name, figure, title
        Identifier, the thesis's figure, a one-line description.
    controller
        A name of :data:`bioloid.control.registry.CONTROLLERS`.
    ts
        Controller sample time (s); the continuous LQR runs at the plant's step.
    compensation
        ``"none"``, ``"hands"``, ``"table"`` or three angles (rad), see
        :mod:`bioloid.control.controllers`.
    encoder, gyro
        Quantised encoders (Fig. 6.5b) and the quantised gyroscope (Fig. 6.6c).
    deadzone
        Servo dead zone as a fraction of the speed range (Fig. 6.6d: 0.10).
    friction
        Hand-bar viscous friction on (0.3 N·m·s/rad, Fig. 6.7).
    bar_friction
        The hand-bar friction coefficient (N·m·s/rad) when ``friction`` is on; ``None``: the
        robot data's (0.3, §4.2).
    plant
        ``"planar"`` or ``"mujoco"``.
    x0
        Initial state relative to the handstand, [q1 − π/2, q2, q3, q̇1, q̇2, q̇3].
    duration
        Simulated time (s).
    thesis_balanced, thesis_outcome
        What the thesis reports.
    """

    name: str
    figure: str
    title: str
    controller: str = "dlqr"
    ts: float = 0.01
    compensation: Compensation = "hands"
    encoder: bool = False
    gyro: bool = False
    deadzone: float = 0.0
    friction: bool = False
    bar_friction: float | None = None
    plant: str = "planar"
    x0: tuple[float, ...] = DEFAULT_X0
    duration: float = 10.0
    thesis_balanced: bool = True
    thesis_outcome: str = ""

    def __post_init__(self) -> None:
        for name in ("ts", "duration", "deadzone"):
            _real(name, getattr(self, name))
        for name in ("encoder", "gyro", "friction"):
            if not isinstance(getattr(self, name), bool):
                raise InputError(f"{name} must be true or false, got {getattr(self, name)!r}")
        if not (math.isfinite(self.ts) and 0 < self.ts <= MAX_TS):
            raise InputError(
                f"ts must be a sample time in (0, {MAX_TS:g}] s, got {self.ts!r} "
                "(a balance loop sampled slower than once a second is not a controller)"
            )
        if not (math.isfinite(self.duration) and self.duration > 0):
            raise InputError(
                f"duration must be a positive number of seconds, got {self.duration!r}"
            )
        check_fraction("deadzone", self.deadzone)
        if self.bar_friction is not None and not (
            math.isfinite(self.bar_friction) and self.bar_friction >= 0
        ):
            raise InputError(f"bar_friction must be >= 0 N·m·s/rad, got {self.bar_friction!r}")
        if self.plant not in ("planar", "mujoco"):
            raise InputError(f"plant must be 'planar' or 'mujoco', got {self.plant!r}")
        if self.bar_friction is not None:
            _real("bar_friction", self.bar_friction)
        x0 = tuple(self.x0) if isinstance(self.x0, (list, tuple)) else ()
        if len(x0) != 6 or not all(_is_real(v) and math.isfinite(v) for v in x0):
            raise InputError(
                f"x0 must be 6 finite numbers [q1-π/2, q2, q3, q̇1, q̇2, q̇3], got {self.x0!r}"
            )
        x0 = tuple(float(v) for v in x0)
        if max(abs(v) for v in x0[:3]) > math.pi or max(abs(v) for v in x0[3:]) > MAX_X0_RATE:
            raise InputError(
                f"x0 must hold angles within ±π rad and rates within ±{MAX_X0_RATE:g} rad/s, "
                f"got {list(x0)}"
            )
        object.__setattr__(self, "x0", x0)
        if not isinstance(self.compensation, str):
            object.__setattr__(self, "compensation", tuple(float(v) for v in self.compensation))

    def replace(self, **changes: Any) -> Scenario:
        """A copy with some fields changed (``None`` values are ignored)."""
        fields = {f.name for f in dataclasses.fields(self)}
        bad = sorted(set(changes) - fields)
        if bad:
            raise InputError(f"unknown scenario option(s) {bad}; expected some of {sorted(fields)}")
        return dataclasses.replace(self, **{k: v for k, v in changes.items() if v is not None})

    def to_dict(self) -> dict[str, Any]:
        """The configuration as JSON-ready values."""
        d = dataclasses.asdict(self)
        d["x0"] = list(self.x0)
        if not isinstance(self.compensation, str):
            d["compensation"] = list(self.compensation)
        return d


_T61 = "Table 6.1 compensation (hands 0.04, shoulders 0.05, hips −0.05 rad)"


def _variant(
    base: Scenario, name: str, figure: str, title: str, outcome: str, **changes: Any
) -> Scenario:
    """``base`` with ``changes``: the scenario the thesis describes as "as ``base``, …"."""
    return dataclasses.replace(
        base, name=name, figure=figure, title=title, thesis_outcome=outcome, **changes
    )


_LQR = Scenario(
    "lqr-uncompensated",
    "6.2a",
    "continuous LQR (eq. 6.5), no angle compensation",
    controller="lqr",
    ts=1e-3,
    compensation="none",
    thesis_balanced=False,
    thesis_outcome="cannot be stabilised: the model ignores the real CoG positions",
)
_DLQR = Scenario(
    "dlqr-10ms",
    "6.4a",
    "DLQR Ts = 0.01 s (eq. 6.8), hands compensated",
    thesis_outcome="balances; torque below 2 N·m, angles within the limits",
)
_TABLE = Scenario(
    "compensated-all",
    "6.5a",
    f"DLQR 10 ms, {_T61}",
    compensation="table",
    thesis_outcome="balances with smaller torques and a straighter final posture",
)
_ENCODER = _variant(
    _TABLE,
    "encoder-quantized",
    "6.5b",
    "as compensated-all, encoders quantised at 0.293°",
    "some chattering, still balances",
    encoder=True,
)
_GYRO = _variant(
    _ENCODER,
    "gyro-quantized",
    "6.6c",
    "as encoder-quantized, gyro quantised at 10 °/s",
    "larger control actions, still balances",
    gyro=True,
)

SCENARIOS: Mapping[str, Scenario] = {
    s.name: s
    for s in (
        _LQR,
        _variant(
            _LQR,
            "lqr-compensated",
            "6.2b",
            "continuous LQR, hands compensated by the CoG angle α",
            "stabilised once q1 is compensated by α (Fig. 6.1)",
            compensation="hands",
            thesis_balanced=True,
        ),
        _DLQR,
        _variant(
            _DLQR,
            "dlqr-20ms",
            "6.4b",
            "DLQR Ts = 0.02 s (eq. 6.9), hands compensated",
            _DLQR.thesis_outcome,
            ts=0.02,
        ),
        _TABLE,
        _ENCODER,
        _GYRO,
        _variant(
            _GYRO,
            "deadzone",
            "6.6d",
            "as gyro-quantized, servo dead zone 10 % of the speed range",
            "not stabilised; the torques saturate at 2 N·m",
            deadzone=0.10,
            thesis_balanced=False,
        ),
        _variant(
            _GYRO,
            "bar-friction",
            "6.7",
            "as gyro-quantized, hand-bar friction 0.3 N·m·s/rad",
            "destabilises completely in less than 6 s",
            friction=True,
            thesis_balanced=False,
        ),
        _variant(
            _GYRO,
            "all-nonidealities",
            "-",
            "every non-ideality at once: encoders, gyro, 10 % dead zone, friction (issue 7)",
            "not run in the thesis; its DLQR fails each part (Figs. 6.6d, 6.7)",
            deadzone=0.10,
            friction=True,
            duration=30.0,
            thesis_balanced=False,
        ),
    )
}


def get_scenario(name: str) -> Scenario:
    """The scenario called ``name``."""
    try:
        return SCENARIOS[name]
    except KeyError:
        raise InputError(f"unknown scenario {name!r}; expected one of {list(SCENARIOS)}") from None


def run_scenario(
    scenario: Scenario | str,
    *,
    seed: int = 0,
    robot: ChainRobot | None = None,
    plant_step: float = 1e-3,
    fall_angle: float = FALL_ANGLE,
) -> SimResult:
    """Build the plant, controller, sensors and servos of ``scenario`` and run it.

    Parameters
    ----------
    scenario
        A :class:`Scenario` or the name of one in :data:`SCENARIOS`.
    seed
        Seed of the sensor noise (the built-in scenarios have none: the result is the same
        for every seed).
    robot
        Robot data (default: the gymnast).
    plant_step
        The plant's integration step (s); the controller's ``ts`` must be a multiple of it.
    fall_angle
        CoG angle from the vertical that counts as a fall (rad).
    """
    sc = get_scenario(scenario) if isinstance(scenario, str) else scenario
    robot = robot if robot is not None else load_chain_robot("gymnast")
    if sc.friction and sc.bar_friction is not None:
        hands = dataclasses.replace(robot.joints[0], friction=float(sc.bar_friction))
        robot = dataclasses.replace(robot, joints=(hands, *robot.joints[1:]))
    plant = make_plant(
        "mujoco" if sc.plant == "mujoco" else "planar",
        robot,
        com="real",
        friction=sc.friction,
        h=plant_step,
    )
    sensors = SensorConfig(encoder=sc.encoder, gyro=sc.gyro)
    actuator = ServoActuator(robot, deadzone=sc.deadzone)
    controller = plant_controller(
        sc.controller,
        robot,
        plant,
        ts=sc.ts,
        sensors=sensors,
        actuator=actuator,
        seed=seed,
        compensation=sc.compensation,
    )
    x0 = np.asarray(sc.x0)
    q0 = x0[:3].copy()
    q0[0] += math.pi / 2
    return simulate(
        plant,
        controller,
        duration=sc.duration,
        q0=q0,
        qd0=x0[3:],
        sensors=sensors,
        actuator=actuator,
        seed=seed,
        fall_angle=fall_angle,
        meta={"scenario": sc.name, "figure": sc.figure, "config": sc.to_dict()},
    )
