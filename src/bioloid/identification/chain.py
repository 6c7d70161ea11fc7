"""Identification of a planar chain's dynamics from one experiment on the bar.

The thesis weighed and measured the robot's blocks (chapter 4); a controller that must work
on a robot whose masses, lengths and CoGs are only known to ±10 % can instead measure the
dynamics that matter, in place. The chain's equations are linear in its base parameters θ
(:meth:`bioloid.dynamics.PlanarChain.base_parameters`), so one experiment with the joints
moving and the hands swinging on the bar gives a linear least-squares problem:

* every joint, every sample: ``Y(q, q̇, q̈)·θ + D·q̇ = τ`` with the regressor Y of
  :meth:`~bioloid.dynamics.PlanarChain.regressor`;
* the passive hands: τ = 0, and their viscous friction D₁ is a further unknown;
* the actuated joints: τ is the commanded torque less the servos' dead zone, whose size
  τ_dz (N·m, each joint) is a further unknown entering as ``τ_dz·sign(τ)``.

The actuated rows fix the scale of θ (the passive row alone is homogeneous in it). The
angles are smoothed and differentiated with a Savitzky–Golay filter (the encoders are
quantised at 0.293°); the commanded torques, held over each sample, are moved to the sample
instants by averaging neighbours and smoothed by the same filter.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.signal
from numpy.typing import ArrayLike

from bioloid.dynamics import ChainParameters, PlanarChain
from bioloid.errors import InputError
from bioloid.units import FloatArray

#: The ``format`` field of a saved :class:`ChainIdentification` (``bioloid run hangtest``).
IDENTIFICATION_FORMAT = "bioloid-chain-identification/1"


@dataclass(frozen=True)
class ChainIdentification:
    """The estimate of :func:`identify_chain`.

    Attributes
    ----------
    theta
        Base parameters (layout of :meth:`bioloid.dynamics.PlanarChain.base_parameters`).
    friction
        Viscous friction per joint (N·m·s/rad): estimated for the passive joints, 0 for the
        actuated ones (their servos' losses are in the dead zone term).
    deadzone_torque
        Dead zone of each actuated joint (N·m): the torque request that delivers nothing.
    rms
        Root-mean-square equation residual (N·m) over the rows used.
    rows
        Number of equations used.
    condition
        Condition number of the scaled least-squares matrix (large: poorly excited).
    """

    theta: FloatArray
    friction: FloatArray
    deadzone_torque: FloatArray
    rms: float
    rows: int
    condition: float

    def chain(self, template: ChainParameters) -> PlanarChain:
        """The identified chain (kinematics from ``template``, dynamics from the estimate)."""
        return PlanarChain.from_base_parameters(template, self.theta, friction=self.friction)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready values (what ``bioloid run hangtest --save`` writes, with the format)."""
        return {
            "format": IDENTIFICATION_FORMAT,
            "theta": [float(v) for v in self.theta],
            "friction": [float(v) for v in self.friction],
            "deadzone_torque": [float(v) for v in self.deadzone_torque],
            "rms": float(self.rms),
            "rows": int(self.rows),
            "condition": float(self.condition),
        }

    @classmethod
    def from_dict(cls, data: Any, template: ChainParameters) -> ChainIdentification:
        """The estimate written by :meth:`to_dict`, checked against the chain ``template``.

        Raises
        ------
        InputError
            Not this format, a missing field, or a value of the wrong size or sign (named).
        """
        if not isinstance(data, dict):
            raise InputError(f"expected a JSON object, got {type(data).__name__}")
        if data.get("format") != IDENTIFICATION_FORMAT:
            raise InputError(
                f"format is {data.get('format')!r}, expected {IDENTIFICATION_FORMAT!r}"
            )
        n = template.n
        sizes = {
            "theta": PlanarChain(template).n_base,
            "friction": n,
            "deadzone_torque": template.n_inputs,
        }
        arrays: dict[str, FloatArray] = {}
        for key, size in sizes.items():
            val = data.get(key)
            try:
                arr = np.asarray(val, dtype=float)
            except (TypeError, ValueError):
                raise InputError(f"{key} must be a list of numbers, got {val!r}") from None
            if arr.shape != (size,) or not np.all(np.isfinite(arr)):
                raise InputError(
                    f"{key} must be {size} finite numbers for this {n}-link chain, got {val!r}"
                )
            arrays[key] = arr
        for key in ("friction", "deadzone_torque"):
            if np.any(arrays[key] < 0):
                raise InputError(f"{key} must not be negative, got {arrays[key].tolist()!r}")
        scalars: dict[str, float] = {}
        for key in ("rms", "rows", "condition"):
            val = data.get(key)
            if isinstance(val, bool) or not isinstance(val, (int, float)):
                raise InputError(f"{key} must be a number, got {val!r}")
            scalars[key] = float(val)
        return cls(
            theta=arrays["theta"],
            friction=arrays["friction"],
            deadzone_torque=arrays["deadzone_torque"],
            rms=scalars["rms"],
            rows=int(scalars["rows"]),
            condition=scalars["condition"],
        )


def _uniform_step(t: FloatArray) -> float:
    if t.ndim != 1 or t.size < 2:
        raise InputError(f"t must be a 1-D array of at least 2 times, got shape {t.shape}")
    dt = np.diff(t)
    ts = float(np.median(dt))
    if not (ts > 0 and np.all(np.abs(dt - ts) < 1e-6 * max(ts, 1.0) + 1e-9)):
        raise InputError("t must be uniformly sampled (one controller period apart)")
    return ts


def delivered_torque(u: ArrayLike, deadzone: ArrayLike) -> FloatArray:
    """Torque delivered for the request ``u`` through a dead zone: sign(u)·max(0, |u| − τ_dz)."""
    uu = np.asarray(u, dtype=float)
    dz = np.asarray(deadzone, dtype=float)
    return np.asarray(np.sign(uu) * np.maximum(0.0, np.abs(uu) - dz))


def identify_chain(
    t: ArrayLike,
    q: ArrayLike,
    u: ArrayLike,
    template: ChainParameters,
    *,
    window: int = 31,
    polyorder: int = 3,
    interval: float = 0.3,
    stride: int = 5,
    max_deadzone: float = 0.5,
) -> ChainIdentification:
    """Estimate a chain's base parameters, hand friction and servo dead zones from one run.

    The Lagrange equations are integrated over short intervals (the generalised momentum's
    change equals the impulse of the forces), which needs the rates but no accelerations:
    quantised encoders make a second derivative useless.

    Parameters
    ----------
    t
        Sample times (s), uniform, shape (N,).
    q
        Measured joint angles (rad), shape (N, n), thesis convention.
    u
        Commanded torques of the actuated joints (N·m), each held from its sample to the
        next, shape (N, l).
    template
        Gives n, which joints are actuated and g (its masses and lengths are not used).
    window, polyorder
        Savitzky–Golay window (samples, odd) and polynomial order for q and q̇.
    interval
        Length of each integration interval (s).
    stride
        Samples between the starts of successive intervals.
    max_deadzone
        Upper bound of the dead-zone search (N·m).

    Returns
    -------
    ChainIdentification

    Raises
    ------
    InputError
        For arrays of the wrong shape, non-uniform times, or too short a run.
    """
    from scipy.optimize import minimize

    tt = np.asarray(t, dtype=float)
    ts = _uniform_step(tt)
    qq = np.asarray(q, dtype=float)
    uu = np.asarray(u, dtype=float)
    n = template.n
    act = np.asarray(template.actuated, dtype=bool)
    n_act = int(act.sum())
    if qq.shape != (tt.size, n):
        raise InputError(f"q must have shape ({tt.size}, {n}), got {qq.shape}")
    if uu.shape != (tt.size, n_act):
        raise InputError(f"u must have shape ({tt.size}, {n_act}), got {uu.shape}")
    if not (np.all(np.isfinite(qq)) and np.all(np.isfinite(uu))):
        raise InputError("q and u must be finite")
    if not (isinstance(window, int) and window % 2 == 1 and window > polyorder + 1):
        raise InputError(f"window must be an odd number of samples > polyorder + 1, got {window!r}")
    width = round(interval / ts)
    if width < 2:
        raise InputError(f"interval must span at least 2 samples of {ts:g} s, got {interval!r}")
    if not (isinstance(stride, int) and stride >= 1):
        raise InputError(f"stride must be a positive number of samples, got {stride!r}")
    chain = PlanarChain(template)
    p = chain.n_base
    passive = np.flatnonzero(~act)
    active = np.flatnonzero(act)
    lo, hi = window, tt.size - window
    starts = np.arange(lo, hi - width, stride)
    if starts.size * n < 2 * (p + n):
        raise InputError(f"too short a run ({tt.size} samples) for {p + n} unknowns")

    def sg(x: FloatArray, deriv: int) -> FloatArray:
        out = scipy.signal.savgol_filter(
            x, window, polyorder, deriv=deriv, delta=ts, axis=0, mode="interp"
        )
        return np.asarray(out, dtype=float)

    qs, qd = sg(qq, 0), sg(qq, 1)
    yp, yf = chain.momentum_regressor(qs, qd)  # (N, n, p)
    # cumulative trapezoid of Yf; the held commands integrate exactly as sums
    iyf = np.zeros_like(yf)
    iyf[1:] = np.cumsum(0.5 * (yf[1:] + yf[:-1]) * ts, axis=0)
    ends = starts + width
    lhs = (yp[ends] - yp[starts]) - (iyf[ends] - iyf[starts])  # (W, n, p)
    dq = qs[ends] - qs[starts]  # (W, n)
    n_fr = passive.size
    rows_a = []
    for j in range(n):
        extra = np.zeros((starts.size, n_fr))
        if j in passive:
            extra[:, int(np.flatnonzero(passive == j)[0])] = dq[:, j]
        rows_a.append(np.hstack([lhs[:, j, :], extra]))
    a = np.vstack(rows_a)
    scale = np.linalg.norm(a, axis=0)
    scale[scale == 0] = 1.0
    a_s = a / scale

    def impulses(dz: FloatArray) -> FloatArray:
        # the actuated joints' impulses (a passive joint's is zero)
        cum = np.zeros((tt.size + 1, n_act))
        cum[1:] = np.cumsum(delivered_torque(uu, dz) * ts, axis=0)
        out = np.zeros((n, starts.size))
        out[active] = (cum[ends] - cum[starts]).T
        return out.reshape(-1)

    def solve(dz: FloatArray) -> tuple[FloatArray, float]:
        b = impulses(dz)
        sol, *_ = np.linalg.lstsq(a_s, b, rcond=None)
        r = a_s @ sol - b
        return sol / scale, float(r @ r)

    def cost(z: FloatArray) -> float:
        return solve(np.clip(z, 0.0, max_deadzone))[1]

    best = min(
        (
            minimize(
                cost,
                np.full(n_act, z0),
                method="Nelder-Mead",
                options={"xatol": 1e-4, "fatol": 1e-12},
            )
            for z0 in (0.05, 0.2)
        ),
        key=lambda r: float(r.fun),
    )
    dz = np.clip(np.asarray(best.x, dtype=float), 0.0, max_deadzone)
    sol, sse = solve(dz)
    sv = np.linalg.svd(a_s, compute_uv=False)
    friction = np.zeros(n)
    friction[passive] = sol[p:]
    return ChainIdentification(
        theta=np.asarray(sol[:p]),
        friction=friction,
        deadzone_torque=dz,
        rms=float(np.sqrt(sse / a.shape[0]) / ts / width),
        rows=int(a.shape[0]),
        condition=float(sv[0] / sv[-1]) if sv[-1] > 0 else math.inf,
    )
