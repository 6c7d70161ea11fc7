"""The walking humanoid standing on the floor, as Gymnasium's ``bioloid/HumanoidStand-v0``.

The body is :class:`~bioloid.simulation.humanoid.HumanoidPlant`: the kit's 18 joints on
MuJoCo, each driven every physics step by an AX-12 servo model (compliance margin and slope,
punch, the encoder step, Torque Limit, the motor's torque–speed line). One ``step`` writes
the 18 Goal Positions and lets the servos and the physics run for ``ts``, as a PC on the
bus does with one SYNC WRITE a cycle.

Observation (23 floats, SI, what the robot senses):

======  ============================================================  ==================
 0-1    the torso gyroscopes (KRG-3), roll rate (torso x) and pitch     rad/s, 10 °/s steps
        rate (torso z), noisy and quantised as the robot data says     (±278 counts)
 2-4    the accelerometer, specific force along the torso's x, y, z     m/s², 4 g / 1024
        (+g along y upright at rest), noisy and quantised               (±2 g)
 5-22   the 18 servos' Present Position as joint angles (id order,      rad, 0.293° steps
        the robot data's zeros and directions), whole encoder ticks     within each servo's
                                                                        300°
======  ============================================================  ==================

Action (18 floats): the Goal Positions as joint angles (rad, servo-id order, the robot data's
conventions: ``q = direction·(θ − zero)``), bounded by each servo's 300° (ticks 0–1023). A
goal is written to the register as whole ticks (rounded), as the bus carries it; goals outside
the box are clipped to the register's range, as the servo clips them. The ready pose is
:attr:`HumanoidStandEnv.ready_action`.

Reward per step, on the true state after it (tilt the torso's angle from the vertical, ω its
angular rate, τ the 18 motor torques)::

    r = 1 − (tilt / 60°)² − rate_cost · |ω|² − torque_cost · mean((τ / 1 N·m)²)

Ends (``terminated``) on a fall as the motion player counts one
(:mod:`bioloid.simulation.motionplay`): the torso tilted over ``FALL_TILT`` (60°) after the
robot was upright (tilt under 30° with the torso origin over 0.18 m), or a diverged
simulation; ``truncated`` after ``duration`` s; ``info["is_success"]``: standing to the end.
"""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np

from bioloid.envs._checks import Range, checked_action, value_range
from bioloid.envs.render import Frames, check_frame_size, mujoco_module
from bioloid.errors import InputError
from bioloid.robots.humanoid import HumanoidRobot, load_humanoid
from bioloid.simulation.humanoid_sensors import TorsoSensors
from bioloid.simulation.motionplay import FALL_TILT, UPRIGHT_HEIGHT, UPRIGHT_TILT
from bioloid.units import POSITION_MAX_TICK, RAD_PER_TICK, FloatArray

if TYPE_CHECKING:
    from bioloid.simulation.humanoid import HumanoidPlant


#: The AX-12's factory compliance slope (32 ticks), rad.
DEFAULT_SLOPE = 32 * RAD_PER_TICK
#: ``randomize=True``'s ranges (our choice, docs/envs.md): the gymnast Monte Carlo's ±10 % on
#: the masses and inertias, the soles' friction ±25 % about the data's, and the compliance
#: slopes RoboPlus pages use between 16 and 64 ticks.
RANDOM_SPREAD = 0.10
RANDOM_FRICTION = 0.25
RANDOM_SLOPE = (16 * RAD_PER_TICK, 64 * RAD_PER_TICK)


def _number(name: str, value: Any, low: float, high: float = math.inf) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"{name} must be a number in [{low:g}, {high:g}], got {value!r}")
    if not (math.isfinite(value) and low <= value <= high):
        raise InputError(f"{name} must be a number in [{low:g}, {high:g}], got {value!r}")
    return float(value)


def perturbed_humanoid(
    robot: HumanoidRobot, mass_scale: FloatArray, friction: float
) -> HumanoidRobot:
    """``robot`` with block k's mass and inertia × ``mass_scale[k]`` and the soles' friction."""
    blocks = tuple(
        dataclasses.replace(b, mass=b.mass * float(s), inertia=b.inertia * float(s))
        for b, s in zip(robot.blocks, mass_scale, strict=True)
    )
    sole = dataclasses.replace(robot.sole, friction=float(friction))
    return dataclasses.replace(robot, blocks=blocks, sole=sole)


class HumanoidStandEnv(gym.Env[FloatArray, FloatArray]):
    """``bioloid/HumanoidStand-v0``: stand in the ready pose on the AX-12 servo models.

    Parameters
    ----------
    randomize
        Domain randomisation: each option left unset among ``spread``, ``friction`` and
        ``slope`` takes the range of :data:`RANDOM_SPREAD`, :data:`RANDOM_FRICTION`,
        :data:`RANDOM_SLOPE`, drawn at each reset.
    ts
        Control period (s): one step holds the goals for ``ts``.
    duration
        Episode length (s).
    plant_step
        The physics step h (s), a divisor of ``ts``.
    sensor_noise
        The torso sensors' white noise (the robot data's); off: quantisation only.
    spread
        Relative spread of each block's mass and inertia (drawn per block, uniform in
        ±spread); a change rebuilds the MuJoCo model (about 0.2 s).
    friction
        The soles' Coulomb friction: a value or a (low, high) range (default the data's 0.8).
    slope, margin, punch
        The servos' compliance slope and margin (rad, both directions) and punch (fraction);
        ``slope`` may be a (low, high) range, drawn per reset for all 18 servos together.
        Defaults: the AX-12's factory values (32 ticks, 1 tick, 32/1023).
    torque_limit
        Torque Limit (fraction of 1 N·m) of every servo; 0 makes the robot limp.
    deadzone
        The servos' wheel-mode stiction (``AX12Bank``; joint mode does not use it).
    tilt_cost, rate_cost, torque_cost
        The reward's weights (see the module).
    render_mode, width, height
        ``None``, ``"rgb_array"`` (MuJoCo offscreen frames of ``width`` × ``height``, the
        model's ``front`` camera) or ``"human"`` (``mujoco.viewer``, updated every step;
        needs a display).
    robot
        The nominal humanoid (default the built-in one).

    Notes
    -----
    ``info`` carries the true state: ``t``, ``tilt`` (rad), ``height`` (m), ``torso_rate``
    (rad/s, torso frame), ``q``, ``qd``, ``torque`` (the motors', N·m), and at the end
    ``reason``, ``fell_at`` and ``is_success``. ``env.plant`` is the
    :class:`~bioloid.simulation.humanoid.HumanoidPlant` (to push it, say).
    """

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 30}  # noqa: RUF012

    def __init__(
        self,
        *,
        randomize: bool = False,
        ts: float = 0.01,
        duration: float = 5.0,
        plant_step: float = 1e-3,
        sensor_noise: bool = True,
        spread: float | None = None,
        friction: float | Range | None = None,
        slope: float | Range | None = None,
        margin: float = RAD_PER_TICK,
        punch: float = 32 / 1023,
        torque_limit: float = 1.0,
        deadzone: float | None = None,
        tilt_cost: float = 1.0,
        rate_cost: float = 0.05,
        torque_cost: float = 0.1,
        render_mode: str | None = None,
        width: int = 480,
        height: int = 360,
        robot: HumanoidRobot | None = None,
    ) -> None:
        if not isinstance(randomize, (bool, np.bool_)):
            raise InputError(f"randomize must be True or False, got {randomize!r}")
        if not isinstance(sensor_noise, (bool, np.bool_)):
            raise InputError(f"sensor_noise must be True or False, got {sensor_noise!r}")
        self.nominal = robot if robot is not None else load_humanoid()
        self.ts = _number("ts", ts, 1e-6)
        self.plant_step = _number("plant_step", plant_step, 1e-6)
        k = round(self.ts / self.plant_step)
        if k < 1 or abs(k * self.plant_step - self.ts) > 1e-9 * max(self.ts, 1.0):
            raise InputError(
                f"ts = {ts!r} s must be a whole multiple of plant_step = {plant_step!r} s"
            )
        self.duration = _number("duration", duration, self.ts)
        self.steps = max(1, math.floor(self.duration / self.ts + 1e-9))
        self.sensor_noise = bool(sensor_noise)
        rnd = bool(randomize)
        sp = (RANDOM_SPREAD if rnd else 0.0) if spread is None else _number("spread", spread, 0.0)
        if sp >= 1.0:
            raise InputError(f"spread must be a fraction in [0, 1), got {spread!r}")
        self.spread = sp
        mu = self.nominal.sole.friction
        if friction is None:
            self.friction = (
                (mu * (1 - RANDOM_FRICTION), mu * (1 + RANDOM_FRICTION)) if rnd else (mu, mu)
            )
        else:
            self.friction = value_range("friction", friction, 0.0, 10.0, closed=True)
        if slope is None:
            self.slope = RANDOM_SLOPE if rnd else (DEFAULT_SLOPE, DEFAULT_SLOPE)
        else:
            self.slope = value_range("slope", slope, 0.0, math.pi, closed=True)
        self.margin = _number("margin", margin, 0.0, math.pi)
        self.punch = _number("punch", punch, 0.0, 1.0)
        self.torque_limit = _number("torque_limit", torque_limit, 0.0, 1.0)
        self.deadzone = None if deadzone is None else _number("deadzone", deadzone, 0.0, 0.999)
        self.tilt_cost = _number("tilt_cost", tilt_cost, 0.0)
        self.rate_cost = _number("rate_cost", rate_cost, 0.0)
        self.torque_cost = _number("torque_cost", torque_cost, 0.0)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise InputError(
                f"render_mode must be one of {self.metadata['render_modes']} or None, "
                f"got {render_mode!r}"
            )
        check_frame_size(width, height)
        self.render_mode = render_mode
        self.width, self.height = width, height
        self._frames = Frames(render_mode, width, height) if render_mode else None

        r = self.nominal
        n = len(r.servo_ids)
        lo = r.ticks_to_q(np.zeros(n))
        hi = r.ticks_to_q(np.full(n, float(POSITION_MAX_TICK)))
        self.q_low, self.q_high = np.minimum(lo, hi), np.maximum(lo, hi)
        self.ready_action: FloatArray = r.ready_q.copy()
        self.action_space = gym.spaces.Box(self.q_low, self.q_high, dtype=np.float64)
        g_max = (r.gyro.steps // 2) * r.gyro.resolution
        a_counts = round(r.accel.range / r.accel.resolution)
        g_lo, g_hi = np.full(len(r.gyro.axes), -g_max), np.full(len(r.gyro.axes), g_max)
        a_lo = np.full(len(r.accel.axes), -a_counts * r.accel.resolution)
        a_hi = np.full(len(r.accel.axes), (a_counts - 1) * r.accel.resolution)
        self.observation_space = gym.spaces.Box(
            np.r_[g_lo, a_lo, self.q_low], np.r_[g_hi, a_hi, self.q_high], dtype=np.float64
        )
        self._obs_size = int(self.observation_space.shape[0])
        self.plant: HumanoidPlant | None = None
        self._key: tuple[Any, ...] | None = None
        self.real = self.nominal
        self._done = True
        self._k = 0

    # ------------------------------------------------------------------ the episode

    def _build(self, mass_scale: FloatArray, friction: float) -> HumanoidPlant:
        """The plant for a body (rebuilt only when the body changes)."""
        from bioloid.simulation.humanoid import HumanoidPlant

        key = (tuple(mass_scale.tolist()), friction)
        if self.plant is None or key != self._key:
            mujoco_module(self.render_mode == "rgb_array")  # MUJOCO_GL before the first import
            if self.spread == 0.0 and friction == self.nominal.sole.friction:
                self.real = self.nominal
            else:
                self.real = perturbed_humanoid(self.nominal, mass_scale, friction)
            self.plant = HumanoidPlant(self.real, h=self.plant_step, deadzone=self.deadzone)
            self._key = key
            self._close_renderer()
        return self.plant

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[FloatArray, dict[str, Any]]:
        """Start an episode: a new body and servo draw, standing in the ready pose."""
        super().reset(seed=seed)
        if options:
            raise InputError(f"unknown reset option(s) {sorted(options)}; this env takes none")
        rng = self.np_random
        nb = len(self.nominal.blocks)
        scale = 1.0 + rng.uniform(-self.spread, self.spread, nb) if self.spread else np.ones(nb)
        friction = (
            float(rng.uniform(*self.friction))
            if self.friction[0] < self.friction[1]
            else self.friction[0]
        )
        slope = float(rng.uniform(*self.slope)) if self.slope[0] < self.slope[1] else self.slope[0]
        sensor_seed = int(rng.integers(0, 2**63 - 1))
        p = self._build(scale, friction)
        p.reset("standing")
        p.set_compliance(margin=self.margin, slope=slope, punch=self.punch)
        p.set_torque_limit(self.torque_limit)
        p.sensors = TorsoSensors(self.real, seed=sensor_seed, noise=self.sensor_noise)
        self.draw = {
            "mass_scale": scale,
            "friction": friction,
            "slope": slope,
            "sensor_seed": sensor_seed,
        }
        self._k = 0
        self._done = False
        self._upright = p.torso_tilt() < UPRIGHT_TILT and p.torso_height() > UPRIGHT_HEIGHT
        self._fell_at: float | None = None
        if self.render_mode == "human":
            self.render()
        return self._observe(), self._info()

    def step(self, action: Any) -> tuple[FloatArray, float, bool, bool, dict[str, Any]]:
        """Write the 18 goals (whole ticks) and run the servos and physics for ``ts``."""
        if self._done or self.plant is None:
            raise InputError("the episode has ended: call reset() before step()")
        a = checked_action(action, self.q_low.size, "goal angles")
        p = self.plant
        ticks = np.clip(np.rint(self.real.q_to_ticks(a)), 0, POSITION_MAX_TICK).astype(int)
        p.set_goal_ticks(ticks.tolist())
        reason: str | None = None
        try:
            p.step(self.ts)
        except InputError as exc:  # the plant's divergence
            reason = str(exc)
        self._k += 1
        t = self._k * self.ts
        if reason is not None:
            self._done = True
            info = {"t": t, "reason": reason, "fell_at": t, "is_success": False}
            return np.zeros(self._obs_size), -1.0, True, False, info
        tilt, height = p.torso_tilt(), p.torso_height()
        if not self._upright and tilt < UPRIGHT_TILT and height > UPRIGHT_HEIGHT:
            self._upright = True
        terminated = self._fell(tilt, height)
        truncated = not terminated and self._k >= self.steps
        obs = self._observe()
        info = self._info()
        if terminated or truncated:
            self._done = True
            info["fell_at"] = t if terminated else None
            info["is_success"] = not terminated
            info["reason"] = (
                self._fall_reason(t, tilt, height) if terminated else f"stood for {t:g} s"
            )
        if self.render_mode == "human":
            self.render()
        return obs, self._reward(tilt), bool(terminated), bool(truncated), info

    def _fell(self, tilt: float, height: float) -> bool:
        """The fall rule: tilted over ``FALL_TILT`` after having been upright."""
        return self._upright and tilt > FALL_TILT

    def _fall_reason(self, t: float, tilt: float, height: float) -> str:
        return (
            f"fell at {t:.2f} s: torso tilted {math.degrees(tilt):.0f}° "
            f"(limit {math.degrees(FALL_TILT):.0f}°)"
        )

    # ------------------------------------------------------------------ what it senses

    def _observe(self) -> FloatArray:
        assert self.plant is not None
        p = self.plant
        imu = p.read_imu()
        present = p.present_ticks()
        q = self.real.ticks_to_q(np.array([present[i] for i in p.ids], dtype=float))
        return np.concatenate([imu.gyro, imu.accel, q]).astype(np.float64)

    def _info(self) -> dict[str, Any]:
        assert self.plant is not None
        p = self.plant
        return {
            "t": self._k * self.ts,
            "tilt": p.torso_tilt(),
            "height": p.torso_height(),
            "torso_rate": p.gyro(),
            "q": p.q.copy(),
            "qd": p.qd.copy(),
            "torque": p.servos.torque.copy(),
        }

    def _reward(self, tilt: float) -> float:
        assert self.plant is not None
        w = self.plant.gyro()
        tau = self.plant.servos.torque
        return float(
            1.0
            - self.tilt_cost * (tilt / FALL_TILT) ** 2
            - self.rate_cost * float(w @ w)
            - self.torque_cost * float(np.mean(tau**2))
        )

    # ------------------------------------------------------------------ rendering

    def render(self) -> Any:
        """An RGB frame of the robot (``rgb_array``; the model's ``front`` camera), or the
        viewer window updated (``human``)."""
        if self._frames is None:
            return None
        if self.plant is None:
            raise InputError("call reset() before render()")
        return self._frames.draw(self.plant.model, self.plant.data, "front")

    def _close_renderer(self) -> None:
        if self._frames is not None:
            self._frames.close()

    def close(self) -> None:
        """Release the renderer or close the viewer."""
        self._close_renderer()
