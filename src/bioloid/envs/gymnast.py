"""The gymnast on the bar as Gymnasium environments: ``bioloid/Handstand-v0`` and ``Swingup-v0``.

One ``step`` is one control period of :func:`bioloid.simulation.loop.simulate`, with the
same primitives in the same order: the action (the two joint torques, normalised) goes
through the servo model (:class:`~bioloid.simulation.actuators.ServoActuator`: eq. 3.3's
torque–speed slope, command rounding, dead zone, 1 N·m per servo), the plant holds the
delivered torques for ``ts``, the fall rule is checked on the new state, and the sensors
(:class:`~bioloid.simulation.sensors.Sensors`) turn it into the observation. A controller run
through :class:`~bioloid.envs.wrappers.ControllerPolicy` therefore gives the trajectory and
the outcome of ``simulate`` itself (tests/envs/test_equivalence.py).

Observation (7 floats, SI, what the robot senses; :func:`observation`):

====  ===========================================================  =====================
 0    q1, the hands (no encoder: the simulated angle, quantised      rad, wrapped to ±π
      at the encoder step when the encoders are)
 1-2  q2, q3: shoulder and hip encoders (0.293°)                     rad, wrapped to ±π
 3    q̇1 estimated as gyro − q̇2 (the true rate without the gyro)    rad/s, clipped ±60
 4-5  q̇2, q̇3: the servos' Present Speed (0.111 rpm)                 rad/s, clipped ±60
 6    the torso gyroscope θ̇ = q̇1 + q̇2 (10 °/s steps)                rad/s, clipped ±60
====  ===========================================================  =====================

Action (2 floats in [−1, 1]): the shoulder and hip torque requests as fractions of
``servos × max_torque`` (2 N·m). Values outside the box are not refused: the servo model
saturates them, as the robot does.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np

from bioloid.control.base import Measurement
from bioloid.dynamics import PlanarChain
from bioloid.envs._checks import checked_action
from bioloid.envs.options import DEFAULT_SCENARIO, GymnastOptions, resolve_options
from bioloid.envs.render import Viewer
from bioloid.errors import InputError
from bioloid.robots import ChainRobot, load_chain_robot
from bioloid.simulation.actuators import ServoActuator
from bioloid.simulation.plants import Plant, make_plant
from bioloid.simulation.sensors import Sensors
from bioloid.simulation.task import Handstand, HandstandRun
from bioloid.studies.draws import SampleDraw, perturbed_robot, start_state
from bioloid.units import FloatArray

#: Bound of the rates in the observation (rad/s); larger readings are clipped.
RATE_BOUND = 60.0
#: The swing-up's handstand region: CoG within this angle of the vertical (rad) …
REACH_ANGLE = math.radians(5.0)
#: … with every joint rate under this (rad/s); the same as ``bioloid simulate swingup``.
REACH_RATE = 0.5

_OBS_HIGH = np.array([math.pi] * 3 + [RATE_BOUND] * 4)


def _wrap(x: float) -> float:
    """``x`` in [−π, π], unchanged (bit for bit) when it already is."""
    if -math.pi <= x <= math.pi:
        return x
    return (x + math.pi) % (2 * math.pi) - math.pi


def observation(meas: Measurement) -> FloatArray:
    """The observation vector of a :class:`~bioloid.control.base.Measurement` (see the module)."""
    # Python floats: for seven numbers NumPy's per-call overhead would be most of the cost
    qd = meas.qd.tolist()
    gyro = meas.gyro if meas.gyro is not None else qd[0] + qd[1]
    out = [_wrap(v) for v in meas.q.tolist()]
    out += [min(max(v, -RATE_BOUND), RATE_BOUND) for v in (*qd, gyro)]
    obs = np.array(out, dtype=np.float64)
    if not all(math.isfinite(v) for v in out):
        obs = np.nan_to_num(obs, nan=0.0, posinf=math.pi, neginf=-math.pi)
    return obs


def measurement(obs: FloatArray, t: float) -> Measurement:
    """The :class:`~bioloid.control.base.Measurement` an observation stands for, at ``t``."""
    o = np.asarray(obs, dtype=np.float64).reshape(-1)
    if o.size != 7:
        raise InputError(f"a gymnast observation has 7 entries, got {o.size}")
    return Measurement(
        t=float(t), q=o[:3].copy(), qd=o[3:6].copy(), encoders=o[1:3].copy(), gyro=float(o[6])
    )


class GymnastEnv(gym.Env[FloatArray, FloatArray]):
    """The gymnast on the bar, as the robot senses and moves it (base of both tasks).

    Parameters
    ----------
    scenario
        The chapter-6 scenario whose non-idealities are the defaults (default
        ``all-nonidealities``).
    randomize
        Domain randomisation: every draw option left unset takes the Monte Carlo's range.
    render_mode
        ``None``, ``"rgb_array"`` (MuJoCo offscreen, ``MUJOCO_GL=egl``) or ``"human"``
        (``mujoco.viewer``; needs a display).
    width, height
        Size of the ``rgb_array`` frames (pixels).
    robot
        The nominal robot data (default the gymnast).
    **options
        Every option of :func:`~bioloid.envs.options.resolve_options`: ``plant``,
        ``plant_step``, ``ts``, ``duration``, ``encoder``, ``gyro``, the sensor resolutions
        and noises, ``deadzone``, ``friction``, ``spread``, ``lean``, ``joint_offset``,
        ``x0``, ``fall_angle``, ``check_limits``, ``max_torque``, ``torque_cost``.

    Notes
    -----
    ``reset(options=...)`` takes ``"draw"`` (a Monte Carlo
    :class:`~bioloid.studies.draws.SampleDraw` to use instead of a new one) and
    ``"x0"`` (a start for this episode). ``info`` carries the true state (``q``, ``qd``),
    the time ``t``, the torques requested (``u_cmd``) and delivered (``u``), the CoG angle,
    and, when the episode ends, ``reason``, ``fell_at`` and ``is_success``.
    """

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 30}  # noqa: RUF012
    task = "handstand"
    default_x0: tuple[float, ...] | None = None

    def __init__(
        self,
        scenario: str = DEFAULT_SCENARIO,
        *,
        randomize: bool = False,
        render_mode: str | None = None,
        width: int = 480,
        height: int = 360,
        robot: ChainRobot | None = None,
        **options: Any,
    ) -> None:
        self.nominal = robot if robot is not None else load_chain_robot("gymnast")
        self.options: GymnastOptions = resolve_options(
            scenario,
            randomize=randomize,
            robot=self.nominal,
            default_x0=self._default_x0(),
            **options,
        )
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise InputError(
                f"render_mode must be one of {self.metadata['render_modes']} or None, "
                f"got {render_mode!r}"
            )
        self.render_mode = render_mode
        self._viewer = Viewer(render_mode, width, height) if render_mode else None
        self._act = np.array([j.actuated for j in self.nominal.joints])
        n_act = int(self._act.sum())
        self.torque_scale = np.array(
            [max(j.servos, 1) * self.options.max_torque for j in self.nominal.joints if j.actuated]
        )
        self.action_space = gym.spaces.Box(-1.0, 1.0, (n_act,), dtype=np.float64)
        self.observation_space = gym.spaces.Box(-_OBS_HIGH, _OBS_HIGH, dtype=np.float64)
        # the control period as simulate() counts it: whole plant steps
        self._dt = round(self.options.ts / self.options.plant_step) * self.options.plant_step
        self._key: tuple[Any, ...] | None = None
        self.plant: Plant | None = None
        self.draw: SampleDraw | None = None
        self._k = 0
        self._phi: float | None = None
        self._done = True

    # ------------------------------------------------------------------ the episode

    def _default_x0(self) -> tuple[float, ...] | None:
        return self.default_x0

    def _tasks(self) -> list[Handstand]:
        """The task objects of the fall rule (:meth:`_rule` picks the one in force)."""
        return [Handstand(self.options.fall_angle, self.options.check_limits)]

    def _rule(self) -> HandstandRun:
        """The task run whose fall rule applies now."""
        return self._runs[0]

    def _build(self, draw: SampleDraw) -> None:
        """The plant, servos and sensors of a draw (the plant kept while the body is the same)."""
        o = self.options
        key = (draw.mass, draw.inertia, draw.length, draw.friction)
        if key != self._key or self.plant is None:
            self.real = perturbed_robot(self.nominal, draw)
            self.plant = make_plant(o.plant, self.real, com="real", friction=True, h=o.plant_step)
            self._cog = PlanarChain(self.real.view("real", friction=False))
            self._key = key
            self._runs = [t.start(self.plant, None) for t in self._tasks()]
        self.actuator = ServoActuator(self.real, deadzone=draw.deadzone, max_torque=o.max_torque)
        self.limit = self.actuator.limit

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[FloatArray, dict[str, Any]]:
        """Start an episode: a new draw (or ``options["draw"]``), the start, the first reading."""
        super().reset(seed=seed)
        opts = dict(options or {})
        bad = sorted(set(opts) - {"draw", "x0"})
        if bad:
            raise InputError(f"unknown reset option(s) {bad}; expected 'draw' or 'x0'")
        o = self.options
        draw = opts.get("draw")
        if draw is None:
            draw = o.draw(self.np_random, self.nominal)
        elif not isinstance(draw, SampleDraw):
            raise InputError(f"reset option 'draw' must be a SampleDraw, got {type(draw).__name__}")
        self.draw = draw
        self._build(draw)
        x0 = opts.get("x0", o.x0)
        if x0 is None:
            q0, qd0 = start_state(self.real, draw), np.zeros(self.nominal.n)
        else:
            x = np.asarray(x0, dtype=float).reshape(-1)
            if x.size != 2 * self.nominal.n or not np.all(np.isfinite(x)):
                raise InputError(f"x0 must be {2 * self.nominal.n} finite numbers, got {x0!r}")
            q0, qd0 = x[: self.nominal.n].copy(), x[self.nominal.n :].copy()
            q0[0] += math.pi / 2
            q0[0] += draw.lean
            q0[1:] += np.asarray(draw.joint_offset)
        sensor_seed = int(self.np_random.integers(0, 2**63 - 1))
        self.sensors = Sensors(
            o.sensors, self._act, self.real.gyro_link, self.real.gyro_resolution, sensor_seed
        )
        assert self.plant is not None
        self.plant.reset(q0, qd0)
        self.sensors.reset(sensor_seed)
        self._k = 0
        self._q, self._qd = self.plant.q, self.plant.qd
        self._phi = None
        self._u_cmd = np.zeros(self.torque_scale.size)
        self._u = np.zeros(self.torque_scale.size)
        self._saturated = 0
        self._done = False
        self._start_task()
        reason = self._status(0.0)
        if reason is not None:
            raise InputError(f"the episode would end at its start: {reason}; choose another x0")
        obs = observation(self.sensors.measure(0.0, self._q, self._qd))
        if self.render_mode == "human":
            self.render()
        return obs, self._info(0.0)

    def step(self, action: Any) -> tuple[FloatArray, float, bool, bool, dict[str, Any]]:
        """Hold the action's torques through the servos for one control period."""
        u = self.actuate(action)
        assert self.plant is not None
        self.plant.step(u, self._dt)
        self.set_state(self.plant.q, self.plant.qd)
        return self.transition()

    # The two halves of a step, for the vector environment, which steps the plants itself.

    def actuate(self, action: Any) -> FloatArray:
        """The delivered torques (N·m) for ``action`` through the servo model."""
        u_cmd = self.command(action)
        u = np.asarray(self.actuator(u_cmd), dtype=float)
        self.deliver(u_cmd, u)
        return u

    def command(self, action: Any) -> FloatArray:
        """The torque request (N·m) of ``action``, checked."""
        if self._done:
            raise InputError("the episode has ended: call reset() before step()")
        a = checked_action(action, self.torque_scale.size, "entries")
        u_cmd: FloatArray = a * self.torque_scale
        return u_cmd

    def deliver(self, u_cmd: FloatArray, u: FloatArray) -> None:
        """Record the request and what the servos delivered for it (the saturation count)."""
        self._u_cmd, self._u = u_cmd, u
        if np.any(np.abs(u_cmd) > self.limit + 1e-12):
            self._saturated += 1

    def set_state(self, q: FloatArray, qd: FloatArray, cog: FloatArray | None = None) -> None:
        """The state after one control period (from the plant); ``cog``, when given, is the
        whole CoG's position at ``q`` (``PlanarChain.com``, computed for a batch)."""
        self._k += 1
        self._q, self._qd = np.asarray(q, dtype=float), np.asarray(qd, dtype=float)
        self._phi = None if cog is None else math.atan2(float(cog[0]), float(cog[1]))

    def transition(self) -> tuple[FloatArray, float, bool, bool, dict[str, Any]]:
        """Fall rule, reward and reading of the state :meth:`set_state` gave."""
        t = self._k * self._dt
        reason = self._status(t)
        terminated = reason is not None
        finite = bool(np.all(np.isfinite(self._q)) and np.all(np.isfinite(self._qd)))
        if finite:
            obs = observation(self.sensors.measure(t, self._q, self._qd))
            reward = self._reward()
        else:
            obs, reward = np.zeros(_OBS_HIGH.size), -1.0
        truncated = not terminated and self._k >= self.options.steps
        info = self._info(t)
        if terminated or truncated:
            self._done = True
            info["reason"] = reason if reason is not None else self._end_reason(t)
            info["fell_at"] = t if terminated else None
            info["is_success"] = self._success(terminated)
            info["saturation"] = self._saturated / max(1, self._k)
        if self.render_mode == "human":
            self.render()
        return obs, float(reward), terminated, truncated, info

    def _info(self, t: float) -> dict[str, Any]:
        return {
            "t": t,
            "q": self._q.copy(),
            "qd": self._qd.copy(),
            "u_cmd": self._u_cmd.copy(),
            "u": self._u.copy(),
            "cog_angle": self.cog_angle(),
        }

    # ------------------------------------------------------------------ the rules

    def cog_angle(self) -> float:
        """The whole CoG's angle from the vertical through the bar (rad)."""
        if self._phi is None:
            if not np.all(np.isfinite(self._q)):
                self._phi = math.nan
            else:
                cog = self._cog.com(self._q)
                self._phi = math.atan2(float(cog[0]), float(cog[1]))
        return self._phi

    def _status(self, t: float) -> str | None:
        """Why the episode ends at ``t``, or ``None``: ``simulate``'s rule (a non-finite state,
        then the task's failure: the CoG past ``fall_angle``, a joint past its limit)."""
        if not (np.all(np.isfinite(self._q)) and np.all(np.isfinite(self._qd))):
            return f"diverged at {t:.3f} s: non-finite state"
        self._observe_task(t)
        return self._rule().failure(t, self._q, self._qd)

    def _observe_task(self, t: float) -> None:
        """The task's own bookkeeping before the rule is asked (the swing-up's region)."""

    def _torque_term(self) -> float:
        return self.options.torque_cost * float(np.mean((self._u / self.torque_scale) ** 2))

    def _start_task(self) -> None:
        """Reset the task's own state (the swing-up's region)."""

    def _reward(self) -> float:
        phi = self.cog_angle()
        return 1.0 - (phi / self.options.fall_angle) ** 2 - self._torque_term()

    def _end_reason(self, t: float) -> str:
        return f"balanced for {t:g} s"

    def _success(self, terminated: bool) -> bool:
        return not terminated

    # ------------------------------------------------------------------ rendering

    def render(self) -> Any:
        """An RGB frame (``rgb_array``), or the viewer updated (``human``)."""
        if self._viewer is None:
            return None
        if self.plant is None:
            raise InputError("call reset() before render()")
        return self._viewer.show(self.real, self._q, self._k * self._dt)

    def close(self) -> None:
        """Close the renderer or the viewer."""
        if self._viewer is not None:
            self._viewer.close()


class HandstandEnv(GymnastEnv):
    """``bioloid/Handstand-v0``: keep the handstand from a lean.

    The episode starts from the scenario's lean (x0 = (0.05, 0, 0, 0, 0, 0) in the chapter-6
    scenarios) or, randomised, from the Monte Carlo's start. It ends (``terminated``) on the
    fall rule of :func:`~bioloid.simulation.loop.simulate`: the whole CoG more than
    ``fall_angle`` (30°) from the vertical through the bar, a shoulder or hip past its limit
    (§4.1), or a non-finite state; it is ``truncated`` after ``duration`` s.

    Reward per step, on the true state after the step::

        r = 1 − (φ / fall_angle)² − torque_cost · mean((u / 2 N·m)²)

    φ the CoG's angle from the vertical, u the delivered torques: 1 per step upright and
    still, less as the CoG leans or the servos work, below 0 past the fall angle (the step
    that ends the episode). ``info["is_success"]`` at the end: balanced to the end.

    Parameters are those of :class:`GymnastEnv`.
    """

    task = "handstand"


class SwingupEnv(GymnastEnv):
    """``bioloid/Swingup-v0``: from hanging at rest to the handstand, and hold it.

    Starts hanging at rest, x0 = (−π, 0, 0, 0, 0, 0) (q = (−π/2, 0, 0)), plus the drawn lean
    and joint offsets when randomised. The handstand *region* is the CoG within 5° of the
    vertical over the bar with every joint rate under 0.5 rad/s (the criterion of
    ``bioloid simulate swingup``). Ends (``terminated``) when a shoulder or hip passes its
    limit, the state is not finite, or, once the region has been reached, on the fall rule
    (the CoG more than ``fall_angle`` from the vertical: the handstand lost); truncated after
    ``duration`` s (default 15).

    Reward per step::

        r = (1 + cos φ) / 2 − torque_cost · mean((u / 2 N·m)²)

    0 hanging, 1 upright. Success (``info["is_success"]``, from the step it happens on):
    the region reached and the CoG kept within ``fall_angle`` for ``hold`` s (default 1)
    after that.

    Parameters
    ----------
    hold
        Seconds to hold after reaching the region for success.
    **kwargs
        As :class:`GymnastEnv`; ``duration`` defaults to 15 s.
    """

    task = "swingup"
    default_x0 = (-math.pi, 0.0, 0.0, 0.0, 0.0, 0.0)

    def __init__(self, scenario: str = DEFAULT_SCENARIO, *, hold: float = 1.0, **kwargs: Any):
        if not (isinstance(hold, (int, float)) and math.isfinite(hold) and hold >= 0):
            raise InputError(f"hold must be a number of seconds >= 0, got {hold!r}")
        self.hold = float(hold)
        kwargs.setdefault("duration", 15.0)
        super().__init__(scenario, **kwargs)
        self.reached_at: float | None = None
        self.succeeded_at: float | None = None

    def _start_task(self) -> None:
        self.reached_at = None
        self.succeeded_at = None

    def _tasks(self) -> list[Handstand]:
        # before the region: the joint limits only (simulate swingup's fall_angle = π)
        o = self.options
        return [Handstand(math.pi, o.check_limits), Handstand(o.fall_angle, o.check_limits)]

    def _rule(self) -> HandstandRun:
        return self._runs[0 if self.reached_at is None else 1]

    def _observe_task(self, t: float) -> None:
        phi = self.cog_angle()
        if self.reached_at is None:
            if abs(phi) < REACH_ANGLE and float(np.max(np.abs(self._qd))) < REACH_RATE:
                self.reached_at = t
            return
        if (
            self.succeeded_at is None
            and abs(phi) <= self.options.fall_angle
            and t - self.reached_at >= self.hold - 1e-9
        ):
            self.succeeded_at = t

    def _reward(self) -> float:
        return 0.5 * (1.0 + math.cos(self.cog_angle())) - self._torque_term()

    def _info(self, t: float) -> dict[str, Any]:
        info = super()._info(t)
        info["reached_at"] = self.reached_at
        info["is_success"] = self.succeeded_at is not None
        return info

    def _end_reason(self, t: float) -> str:
        if self.succeeded_at is not None:
            return f"reached the handstand at {self.reached_at:.2f} s and held it to {t:.2f} s"
        if self.reached_at is not None:
            return (
                f"reached the handstand at {self.reached_at:.2f} s, held less than {self.hold:g} s"
            )
        return "did not reach the handstand"

    def _success(self, terminated: bool) -> bool:
        return self.succeeded_at is not None
