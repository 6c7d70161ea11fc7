"""What a Monte Carlo sample draws: the perturbed robot and its start.

What a sample draws (uniform, independently per link; :class:`MonteCarloConfig`):

* mass, planar inertia, length of each link: ×(1 ± ``spread``) (the CoG distance scales
  with the length, so the CoG stays at the same fraction of the link);
* hand–bar friction in [0, 0.5] N·m·s/rad and servo dead zone in [0, 12 %];
* the initial lean: q1 is the sample's own upright equilibrium (CoG over the bar) plus a
  lean in ±``lean``; the other joints start at ±``joint_offset``.

Sample ``i`` of a run with seed ``s`` uses ``numpy.random.default_rng([s, i])``: the draws
do not depend on the engine, the number of workers or the chunking, so a run is
reproducible and the same samples go to every controller.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from bioloid.dynamics import PlanarChain, upright_equilibrium
from bioloid.errors import InputError, check_fraction
from bioloid.robots import ChainRobot, load_chain_robot
from bioloid.units import RAD_PER_TICK, FloatArray


@functools.lru_cache(maxsize=16)
def robot_links(robot: str) -> int:
    """The number of links of the chain robot ``robot`` (a name or a TOML file)."""
    return load_chain_robot(robot).n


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
    robot
        The nominal robot (a package robot's name or a TOML file): the data every
        sample perturbs and every controller is designed on.
    encoder_resolution
        The encoders' step (rad; default the AX-12's 0.293°) of the sensors.
    gyro_resolution
        The gyroscope's step (rad/s) in place of the robot data's (``None``: the data's,
        10 °/s): the nominal robot is given it, so the plant's gyroscope and the controller
        both use it.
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
    robot: str = "gymnast"
    encoder_resolution: float = RAD_PER_TICK
    gyro_resolution: float | None = None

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
        check_fraction("spread", self.spread)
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
        if not (isinstance(self.robot, str) and self.robot):
            raise InputError(f"robot must be a robot's name or a TOML file, got {self.robot!r}")
        for name in ("encoder_resolution", "gyro_resolution"):
            v = getattr(self, name)
            if v is not None and not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise InputError(f"{name} must be a positive step, got {v!r}")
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


def draw_sample(config: MonteCarloConfig, index: int, n: int | None = None) -> SampleDraw:
    """The perturbation of sample ``index`` (independent of engine and chunking) for a
    chain of ``n`` links (default: ``config.robot``'s)."""
    if n is None:
        n = robot_links(config.robot)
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

    chain = PlanarChain(robot.view("real", friction=False))
    return float(upright_equilibrium(chain, posture)[0])


def start_state(real: ChainRobot, draw: SampleDraw) -> FloatArray:
    """A sample's initial angles (rad): its joint offsets, and q1 at the real robot's own
    upright equilibrium for them plus the drawn lean."""
    q0 = np.zeros(real.n)
    q0[1:] = draw.joint_offset
    q0[0] = upright_q1(real, draw.joint_offset) + draw.lean
    return q0


def nominal_draw(robot: ChainRobot, index: int, lean: float, deadzone: float) -> SampleDraw:
    """The unperturbed robot (its own hand friction) at ``lean`` from its upright
    equilibrium, the other joints at zero: a point of a basin sweep."""
    return SampleDraw(
        index,
        (1.0,) * robot.n,
        (1.0,) * robot.n,
        (1.0,) * robot.n,
        robot.joints[0].friction,
        deadzone,
        float(lean),
        (0.0,) * (robot.n - 1),
    )
