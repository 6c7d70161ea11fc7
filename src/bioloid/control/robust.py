"""A handstand balance controller that survives the real servos (issue 7).

The thesis's DLQR (§6.3) fails once the servo dead zone and the hand–bar friction are on
(Figs. 6.6d, 6.7). :class:`RobustBalance` keeps its linear-quadratic core and adds what the
thesis found missing, each part switchable so that its worth can be measured:

* **a model with the hand–bar friction** (§4.2, 0.3 N·m·s/rad): the linearised chain of
  eq. 5.27 with the viscous term −M⁻¹D of ``linearize``;
* **a Kalman filter fusing encoders and gyroscope** (:mod:`bioloid.control.estimators`): the
  measurement noise is the quantisation variance step²/12 of the 0.293° encoders, of the
  servos' speed reading and of the 10 °/s gyroscope that gives q̇1;
* **integral action for the CoG offsets** (LQI): integrators of the shoulder and hip angle
  errors join the state of the DLQR design. The real CoG offsets (Table 4.1) that the
  controller model (Table 5.1) does not know leave the plain DLQR with a torque bias and a
  bent posture; the integrators remove the bias on the actuated joints, and with their
  angles held the only equilibrium of the passive hands is the one with the real CoG over
  the bar: the thesis's "angle compensation" (Table 6.1) found by the loop, not by trial;
* **dead-zone compensation**: the AX-12 pair delivers ``sign(τ)·max(0, |τ| − τ_dz)``
  (``bioloid.servo.ax12.JointActuator``); the controller adds ``τ_dz·sat(τ/ε)`` to its
  request, the smoothed inverse of that dead zone;
* **saturation awareness**: the request is clipped at what the joint can deliver with the
  dead zone in the way, and the filter predicts with the clipped torque.

The control law is ``u = u* − K·[x̂ − x*; ξ]`` with the DLQR gain of the friction model
augmented with the integrators ξ (conditional integration: ξ holds while a joint saturates).
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from bioloid.control.base import Measurement
from bioloid.control.controllers import Compensation, compensation_angles
from bioloid.control.estimators import (
    CellKalmanFilter,
    KalmanFilter,
    kalman_gain,
    quantization_variance,
)
from bioloid.control.lqr import LQRResult, dlqr
from bioloid.control.mpc import ConstrainedLQR
from bioloid.control.uncertainty import (
    minimax_gain,
    plant_family,
    uncontrollable_friction,
)
from bioloid.dynamics import PlanarChain, linearize
from bioloid.errors import InputError, check_fraction, check_nonnegative, check_positive
from bioloid.robots import ChainRobot, load_chain_robot
from bioloid.servo.ax12 import JointActuator
from bioloid.units import RAD_PER_TICK, RADS_PER_SPEED_UNIT, FloatArray

#: Isotropic Kalman process noise of :class:`RobustBalance` (rad/s per sample).
PROCESS_NOISE = 0.5

#: Robust gains already designed in this process (the search takes seconds).
_GAINS: dict[tuple[object, ...], FloatArray] = {}

#: Default posture of the shoulders and hips in the handstand (rad): hips bent 0.1 rad
#: forward keeps a margin from their −11.7° stop (§4.1).
DEFAULT_POSTURE = (0.0, 0.1)


@dataclass(frozen=True)
class RobustOptions:
    """How a :class:`RobustBalance` is designed (every field has the default the package uses).

    Attributes
    ----------
    Q, R
        DLQR weights on x = [q − q*, q̇] and u.
    Qi
        Weight of the integrators of the actuated joints' angle errors.
    posture
        Shoulder and hip angles to hold (rad); the model is linearised where the controller
        model balances with them.
    friction
        Put the hand–bar friction of the robot data into the model.
    kalman
        Estimate the state with the Kalman filter (else use the measurement as it comes).
    integral
        Integral action on the actuated joints' angles; else a fixed set point with the
        ``compensation`` of the thesis.
    deadzone
        Dead zone to compensate, as a fraction of the servo's speed range (the thesis's
        0.10); 0 turns the compensation off.
    smoothing
        Width ε (N·m) of the compensation's transition through zero torque.
    compensation
        Angle compensation of the set point (names of
        :func:`bioloid.control.controllers.compensation_angles`): all three angles when
        ``integral`` is off; with it on only the hands' α1 (the integrators hold the posture).
    process_noise
        Kalman process noise: standard deviation per sample of the rates' model error (rad/s).
    torque_noise
        Standard deviation (N·m) of a torque disturbance on each actuated joint in the Kalman
        model, entering through the input matrix: the model error the servos make (dead zone,
        rounding, saturation). It leaves the hands' angular momentum about the bar, which no
        servo torque changes, to the model; 0 (default) for the isotropic noise alone.
    gain
        ``"lqr"``: the DLQR gain; ``"minimax"``: the static gain of :func:`minimax_gain` over
        :func:`plant_family` (needs ``integral=False``).
    model
        The view of the data the controller's model uses: ``"controller"`` (CoGs on the link
        axes, the default) or ``"real"`` (the measured offsets).
    setpoint
        ``"compensation"``: the set point of ``compensation`` about the handstand;
        ``"model"``: the model's own equilibrium with the posture held.
    mpc_horizon
        Horizon (samples) of the :class:`~bioloid.control.mpc.ConstrainedLQR` that enforces
        the torque and joint limits where the DLQR's predicted path breaks them; 0 (default)
        for the clipped DLQR alone.
    mpc_box
        Half-widths (rad) of the actuated joints' boxes about the set point, inside which
        the MPC keeps them (besides the joint limits).
    mpc_margin
        Distance (rad) the MPC keeps from the joint limits.
    mpc_soft
        Price of the MPC's soft joint limits (``soft`` of
        :class:`~bioloid.control.mpc.ConstrainedLQR`); 0 (default) keeps them hard.
    encoder_resolution
        The encoders' step (rad) the filter's quantisation variance assumes (default the
        AX-12's 0.293°); the gyroscope's step is the robot data's ``gyro_resolution``.
    """

    Q: float | ArrayLike = 100.0
    R: float | ArrayLike = 10.0
    Qi: float = 100.0
    posture: Sequence[float] = DEFAULT_POSTURE
    friction: bool = True
    kalman: bool = True
    integral: bool = False
    deadzone: float = 0.10
    smoothing: float = 0.05
    compensation: Compensation = "hands"
    process_noise: float = PROCESS_NOISE
    torque_noise: float = 0.0
    gain: str = "lqr"
    model: str = "controller"
    setpoint: str = "compensation"
    mpc_horizon: int = 0
    mpc_box: Sequence[float] = (0.6, 0.8)
    mpc_margin: float = 0.05
    mpc_soft: float = 0.0
    encoder_resolution: float = RAD_PER_TICK


class RobustBalance:
    """Kalman filter + integral action (LQI) + dead-zone compensation, on a DLQR core.

    A :class:`~bioloid.control.base.Controller`. Build it with :func:`robust_controller`
    or :func:`identified_controller`, or directly from a :class:`RobustOptions`.

    Parameters
    ----------
    robot
        The robot data; the controller uses its *controller* view (CoGs on the link axes,
        Table 5.1), never the real offsets.
    options
        The design (:class:`RobustOptions`).
    ts
        Sample time (s).
    chain
        The model's chain, in place of the robot data's view (an identified chain).
    deadzone_torque
        The dead zone to compensate as a torque per actuated joint (N·m; an identified one),
        in place of ``options.deadzone``.
    name
        The controller's name in logs and reports.
    estimator
        The name of the process-noise model (:data:`ESTIMATORS`, or ``"custom"``).
    """

    def __init__(
        self,
        robot: ChainRobot,
        options: RobustOptions | None = None,
        *,
        ts: float = 0.01,
        chain: PlanarChain | None = None,
        deadzone_torque: ArrayLike | None = None,
        name: str = "robust",
        estimator: str = "custom",
    ) -> None:
        from bioloid.dynamics import upright_equilibrium

        o = options if options is not None else RobustOptions()
        self.options = o
        Q, R, Qi, posture, friction = o.Q, o.R, o.Qi, o.posture, o.friction
        kalman, integral, deadzone, smoothing = o.kalman, o.integral, o.deadzone, o.smoothing
        compensation, process_noise, gain, model = o.compensation, o.process_noise, o.gain, o.model
        setpoint, torque_noise = o.setpoint, o.torque_noise
        mpc_horizon, mpc_box = o.mpc_horizon, o.mpc_box
        mpc_margin, mpc_soft = o.mpc_margin, o.mpc_soft
        self.ts = check_positive("ts", ts)
        self.name = name
        #: The process-noise model's name (:data:`ESTIMATORS`, or ``"custom"``).
        self.estimator = estimator
        n = robot.n
        post = np.asarray(posture, dtype=float).reshape(-1)
        if post.size != n - 1 or not np.all(np.isfinite(post)):
            raise InputError(
                f"posture must have {n - 1} finite angles (rad), got {list(posture)!r}"
            )
        if not (math.isfinite(Qi) and Qi >= 0):
            raise InputError(f"Qi must be a finite weight >= 0, got {Qi!r}")
        self.kalman = bool(kalman)
        self.integral = bool(integral)
        self.smoothing = check_positive("smoothing", smoothing)
        self.deadzone = check_fraction("deadzone", deadzone)
        self.process_noise = check_positive("process_noise", process_noise)
        self.torque_noise = check_nonnegative("torque_noise", torque_noise, unit=" N·m")
        self.n = n
        self.posture = post
        if model not in ("controller", "real"):
            raise InputError(f"model must be 'controller' or 'real', got {model!r}")
        self.model = model
        if setpoint not in ("compensation", "model"):
            raise InputError(f"setpoint must be 'compensation' or 'model', got {setpoint!r}")
        if chain is not None:
            if chain.n != n:
                raise InputError(f"chain has n = {chain.n} links, the robot {n}")
        else:
            chain = PlanarChain(robot.view(model, friction=friction))  # type: ignore[arg-type]
        self.chain = chain
        cont = linearize(chain, upright_equilibrium(chain, post))
        self.q_star = cont.q_eq.copy()
        self.u_star = np.asarray(cont.u_eq, dtype=float)
        disc = cont.discretize(self.ts)
        ad, bd = disc.A, disc.B
        m, l_in = bd.shape
        self._act = np.flatnonzero(chain.params.actuated)
        qm = np.asarray(Q, dtype=float)
        qm = qm * np.eye(m) if qm.ndim == 0 else qm
        if integral:
            # ξ⁺ = ξ + ts·(q_act − q_act*): the augmented DLQR (LQI)
            a_aug = np.zeros((m + l_in, m + l_in))
            a_aug[:m, :m] = ad
            a_aug[m:, m:] = np.eye(l_in)
            a_aug[m + np.arange(l_in), self._act] = self.ts
            b_aug = np.vstack([bd, np.zeros((l_in, l_in))])
            q_aug = np.zeros((m + l_in, m + l_in))
            q_aug[:m, :m] = qm
            q_aug[m:, m:] = Qi * np.eye(l_in)
            self.design: LQRResult = dlqr(a_aug, b_aug, q_aug, R, self.ts)
        else:
            self.design = dlqr(ad, bd, qm, R, self.ts)
        self.K = self.design.K
        self.gain = gain
        if gain == "minimax":
            if integral:
                raise InputError("the minimax gain is a static state feedback: use integral=False")
            key = (
                json.dumps(robot.to_dict(), sort_keys=True, default=str),
                self.ts,
                tuple(post),
                float(np.sum(qm)),
                json.dumps(np.asarray(R).tolist()),
                model,
            )
            if key not in _GAINS:
                family = plant_family(
                    robot,
                    ts=self.ts,
                    posture=tuple(float(v) for v in post),
                    view=model,  # type: ignore[arg-type]
                    draws=0 if model == "real" else 12,
                    cog_offset=0.0 if model == "real" else 0.15,
                )
                _GAINS[key] = minimax_gain(family, self.K)
            self.K = _GAINS[key]
        elif gain != "lqr":
            raise InputError(f"gain must be 'lqr' or 'minimax', got {gain!r}")
        # actuators: what a joint can deliver with the dead zone, and the dead zone's torque
        act = [
            JointActuator(servos=max(j.servos, 1), deadzone=self.deadzone)
            for j in robot.joints
            if j.actuated
        ]
        self.u_max = np.array([a.joint_max_torque for a in act])
        self.tau_dz = np.array([a.deadzone_units * a.resolution for a in act])
        if deadzone_torque is not None:
            dz = np.broadcast_to(np.asarray(deadzone_torque, dtype=float), self.tau_dz.shape)
            if not (np.all(np.isfinite(dz)) and np.all(dz >= 0)):
                raise InputError(f"deadzone_torque must be >= 0 N·m, got {dz.tolist()}")
            full = np.array(
                [JointActuator(servos=a.servos, deadzone=0.0).joint_max_torque for a in act]
            )
            self.tau_dz = dz.copy()
            self.u_max = full - self.tau_dz
        self._compensate = bool(np.any(self.tau_dz > 0))

        # fixed set point (integral off): the thesis's compensation about the handstand
        alpha = compensation_angles(robot, compensation)
        q_fixed = alpha.copy()
        q_fixed[0] += math.pi / 2
        self._dx_fixed = np.concatenate([q_fixed - self.q_star, np.zeros(n)])
        if integral:  # the posture is held by the integrators; q1 starts from α1
            self._dx_fixed[1:n] = 0.0
        if setpoint == "model":  # the model's own equilibrium with the posture held
            self._dx_fixed = np.zeros(2 * n)
        # limits: the DLQR where its path respects them, MPC where it does not
        self._mpc: ConstrainedLQR | None = None
        if not (isinstance(mpc_horizon, int) and mpc_horizon >= 0):
            raise InputError(
                f"mpc_horizon must be a whole number of samples >= 0, got {mpc_horizon!r}"
            )
        if mpc_horizon > 0:
            if integral or gain != "lqr":
                raise InputError(
                    "the MPC limits work with the DLQR gain: use integral=False, gain='lqr'"
                )
            box = np.asarray(mpc_box, dtype=float).reshape(-1)
            if box.size != l_in or not np.all(box > 0):
                raise InputError(
                    f"mpc_box must give {l_in} positive half-widths (rad), got {list(mpc_box)!r}"
                )
            if not (math.isfinite(mpc_margin) and mpc_margin >= 0):
                raise InputError(f"mpc_margin must be >= 0 rad, got {mpc_margin!r}")
            check_nonnegative("mpc_soft", mpc_soft, what="a finite price")
            ref = self.q_star + self._dx_fixed[:n]
            acts = self._act
            lo = np.maximum(robot.lower[acts] + mpc_margin, ref[acts] - box)
            hi = np.minimum(robot.upper[acts] - mpc_margin, ref[acts] + box)
            rm = np.asarray(R, dtype=float)
            rm = rm * np.eye(l_in) if rm.ndim == 0 else rm
            self._mpc = ConstrainedLQR(
                ad,
                bd,
                qm,
                rm,
                horizon=mpc_horizon,
                u_lower=-self.u_max - self.u_star,
                u_upper=self.u_max - self.u_star,
                states=acts,
                x_lower=lo - ref[acts],
                x_upper=hi - ref[acts],
                soft=mpc_soft,
            )
        # Kalman filter on δx; measurement noise = quantisation variances
        rn = np.diag(
            [quantization_variance(check_positive("encoder_resolution", o.encoder_resolution))] * n
            + [
                quantization_variance(robot.gyro_resolution)
                + quantization_variance(RADS_PER_SPEED_UNIT)
            ]
            + [quantization_variance(RADS_PER_SPEED_UNIT)] * (n - 1)
        )
        qn = np.zeros((m, m))
        qn[n:, n:] = np.eye(n) * self.process_noise**2
        qn[:n, :n] = np.eye(n) * (self.process_noise * self.ts) ** 2
        if self.torque_noise > 0:  # the servos' torque error, through the input matrix
            qn = qn + self.torque_noise**2 * (bd @ bd.T)
        self.kalman_design = kalman_gain(ad, np.eye(m), qn, rn)
        self._ad, self._bd, self._qn = ad, bd, qn
        self._kf: KalmanFilter | CellKalmanFilter = KalmanFilter(
            ad, bd, np.eye(m), self.kalman_design.L
        )
        self._xi = np.zeros(l_in)
        self._u_prev = np.zeros(l_in)
        self._first = True

    @property
    def q_ref(self) -> FloatArray:
        """The set point of the model (rad): where the loop's final error is measured from."""
        return np.asarray(self.q_star + self._dx_fixed[: self.n])

    @property
    def estimate(self) -> FloatArray:
        """The last state estimate [q, q̇] (absolute q, rad and rad/s), as the law used it."""
        return np.asarray(np.concatenate([self.q_star, np.zeros(self.n)]) + self._kf.x)

    def law_arrays(self) -> dict[str, Any]:
        """What :meth:`compute` uses, for the compiled loop (``simulation.batch_robust``);
        an :class:`InputError` for another filter than :class:`KalmanFilter` (a study's)."""
        if type(kf := self._kf) is not KalmanFilter:
            raise InputError(f"the compiled loop runs the constant-gain Kalman filter, got {kf!r}")
        keys = ("kalman", "integral", "q_star", "u_star", "u_max", "tau_dz", "smoothing", "ts")
        return {k: getattr(self, k) for k in keys} | {
            "compensate": self._compensate, "dx_fixed": self._dx_fixed, "act": self._act,
            "A": kf.A, "B": kf.B, "C": kf.C, "L": kf.L, "K": self.K, "mpc": self._mpc,
        }  # fmt: skip

    def reset(self) -> None:
        """Forget the estimate, the integrators and the last input."""
        self._u_prev = np.zeros_like(self._u_prev)
        self._xi = np.zeros_like(self._xi)
        self._first = True
        if self._mpc is not None:
            self._mpc.reset()

    def compensate(self, u: ArrayLike) -> FloatArray:
        """Add the smoothed inverse of the dead zone to a torque request (N·m)."""
        u_arr = np.asarray(u, dtype=float)
        return np.asarray(u_arr + self.tau_dz * np.clip(u_arr / self.smoothing, -1.0, 1.0))

    def _filter_input(self, dx_meas: FloatArray, meas: Measurement) -> FloatArray:
        """What the filter is given at a sample: the measured state's offset from x*.

        A subclass with another filter (a study's) reads the measurement its own way."""
        return dx_meas

    def _excite(self, t: float, raw: FloatArray) -> FloatArray:
        """The torque request before it is clipped: the law's own here; a subclass (a
        study's) may add an excitation, which the filter then predicts with."""
        return raw

    def compute(self, t: float, meas: Measurement) -> FloatArray:
        """Torque requests (N·m) of the actuated joints."""
        n = self.n
        dx_meas = meas.state - np.concatenate([self.q_star, np.zeros(n)])
        if self.kalman:
            if self._first:
                self._kf.reset(dx_meas)
            dx = self._kf.update(self._filter_input(dx_meas, meas), self._u_prev)
        else:
            dx = dx_meas
        self._first = False
        err = dx - self._dx_fixed
        if self.integral:
            raw = self.u_star - self.K @ np.concatenate([err, self._xi])
        elif self._mpc is not None:
            raw = self.u_star + self._mpc(err)
        else:
            raw = self.u_star - self.K @ err
        raw = self._excite(t, raw)
        u = np.clip(raw, -self.u_max, self.u_max)
        if self.integral:
            # conditional integration: a saturated joint's integrator holds (anti-windup)
            free = np.abs(raw) < self.u_max
            self._xi = self._xi + np.where(free, self.ts * dx[self._act], 0.0)
        self._u_prev = u - self.u_star
        if self._compensate:
            return self.compensate(u)
        return np.asarray(u)


def robust_controller(
    robot: ChainRobot | None = None,
    *,
    ts: float = 0.01,
    compensation: Compensation = "hands",
    chain: PlanarChain | None = None,
    deadzone_torque: ArrayLike | None = None,
    **options: Any,
) -> RobustBalance:
    """The issue-7 balance controller (registry name ``robust``).

    ``options`` are the fields of :class:`RobustOptions`.
    """
    robot = robot if robot is not None else load_chain_robot("gymnast")
    return RobustBalance(
        robot,
        RobustOptions(compensation=compensation, **options),
        ts=ts,
        chain=chain,
        deadzone_torque=deadzone_torque,
    )


#: Posture of the ``identified`` controller (rad): :data:`DEFAULT_POSTURE`, the hips held
#: 0.1 rad forward (the Monte Carlo and the scenarios start straight).
IDENTIFIED_POSTURE = DEFAULT_POSTURE

#: Price of the ``identified`` controller's soft joint limits (``mpc_soft``): the MPC's QP
#: stays feasible where the hard one fails (docs/control.md).
IDENTIFIED_MPC_SOFT = 1e8

#: Process-noise models of the ``identified`` controller's Kalman filter (``estimator``):
#: the options of :class:`RobustBalance` each sets; ``"auto"`` chooses by the side of f*.
ESTIMATORS: dict[str, dict[str, float]] = {
    "auto": {},
    "momentum": {"torque_noise": 5.0, "process_noise": 0.002},
    "rates": {"torque_noise": 0.0, "process_noise": PROCESS_NOISE},
}


def identified_options(
    chain: PlanarChain,
    *,
    posture: Sequence[float] = IDENTIFIED_POSTURE,
    mpc_horizon: int = 40,
    mpc_soft: float = IDENTIFIED_MPC_SOFT,
    estimator: str = "auto",
    **options: Any,
) -> tuple[RobustOptions, str]:
    """The design of the ``identified`` controller on ``chain``, and its estimator's name.

    The set point at the identified model's own equilibrium, ``posture``, the soft-limited
    MPC, and the process-noise model ``estimator`` (``"auto"``: chosen by the side of f*,
    see :func:`identified_controller`); ``options`` (fields of :class:`RobustOptions`) win.

    Raises
    ------
    InputError
        An unknown ``estimator``.
    """
    if estimator not in ESTIMATORS:
        raise InputError(f"estimator must be one of {', '.join(ESTIMATORS)}, got {estimator!r}")
    kind = estimator
    if kind == "auto":
        f_star, _ = uncontrollable_friction(chain, posture)
        f_hat = float(np.max(chain.params.friction[~chain.params.actuated]))
        kind = "momentum" if f_hat < f_star else "rates"
    design = RobustOptions(
        setpoint="model",
        posture=posture,
        mpc_horizon=mpc_horizon,
        mpc_soft=mpc_soft,
        **{**ESTIMATORS[kind], **options},
    )
    return design, kind


def identified_controller(
    robot: ChainRobot | None = None,
    *,
    ts: float = 0.01,
    chain: PlanarChain | None = None,
    deadzone_torque: ArrayLike | None = None,
    posture: Sequence[float] = IDENTIFIED_POSTURE,
    mpc_horizon: int = 40,
    mpc_soft: float = IDENTIFIED_MPC_SOFT,
    estimator: str = "auto",
    **options: Any,
) -> RobustBalance:
    """The balance controller designed on an identified chain (registry name ``identified``).

    :class:`RobustBalance` with the model, the hand friction and the dead zones measured by
    the hanging experiment (:mod:`bioloid.studies.hangtest`), and its set point at that
    model's own upright equilibrium. ``robot`` supplies only the joint limits, servo counts
    and sensor resolutions.

    ``estimator`` picks the Kalman filter's process-noise model (:data:`ESTIMATORS`):
    ``"momentum"`` puts the model error in the servos' torques (``torque_noise`` 5 N·m,
    ``process_noise`` 0.002 rad/s), so the filter integrates the hands' angular momentum,
    which only gravity and the bar friction change, and leans on the 10 °/s gyroscope
    only slowly; ``"rates"`` is the isotropic 0.5 rad/s of :class:`RobustBalance`;
    ``"auto"`` (default) takes ``"momentum"`` when the identified hand friction lies below
    the identified model's own near-uncontrollable friction f*
    (:func:`uncontrollable_friction`) and ``"rates"`` above it, where each measured best
    (docs/control.md). ``process_noise`` / ``torque_noise`` given in ``options`` win.

    The hips are held at 0.1 rad (``posture``, :data:`IDENTIFIED_POSTURE`) and the MPC's
    joint limits are soft (``mpc_soft``, :data:`IDENTIFIED_MPC_SOFT`): together they
    balance more of the Monte Carlo's draws than the hips straight and hard limits
    (docs/control.md gives the counts).

    Raises
    ------
    InputError
        Without ``chain``: the estimate comes from an experiment on the robot, which the
        simulator runs first (``bioloid simulate handstand``, ``bioloid robustness``).
    """
    if chain is None:
        raise InputError(
            "controller 'identified' is designed on the hanging experiment's estimate: "
            "run it through the simulator (bioloid simulate handstand, bioloid robustness), "
            "which identifies the robot on the bar first, or through the bus with the "
            "estimate of bioloid run hangtest (bioloid run handstand --identification FILE)"
        )
    robot = robot if robot is not None else load_chain_robot("gymnast")
    design, kind = identified_options(
        chain,
        posture=posture,
        mpc_horizon=mpc_horizon,
        mpc_soft=mpc_soft,
        estimator=estimator,
        **options,
    )
    return RobustBalance(
        robot,
        design,
        ts=ts,
        chain=chain,
        deadzone_torque=deadzone_torque,
        name="identified",
        estimator=kind,
    )
