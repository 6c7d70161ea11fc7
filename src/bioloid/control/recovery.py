"""How far must the joints swing to save a start? A linear bound on recoverability.

Near the hand friction f* (:func:`bioloid.control.robust.uncontrollable_friction`) the
handstand's slow unstable mode can barely be moved by the servos: whatever the controller,
it must swing the shoulders and hips far to stop that mode from growing. This module puts a
number on "far". For the linearised, sampled chain x⁺ = A·x + B·u about an equilibrium, with
perfect knowledge of the model and the state, it solves the linear program

    minimise    t
    subject to  x₀ given,  x_{k+1} = A·x_k + B·u_k                     (k = 0 … N−1)
                |(x_k)_j| ≤ t           for every watched state j    (k = 1 … N)
                lower ≤ u_eq + u_k ≤ upper,  lower_x ≤ x_k ≤ upper_x  (the bounds given)
                w_iᵀ·x_N = 0           for every unstable mode i (|λ_i| > 1, left eigenvectors)

(the unstable modes must be cancelled by step N; the stable ones decay by themselves). Its
value, the *recovery excursion*, is the smallest peak excursion of the watched states (the
actuated joints' angles) with which any input sequence within the torque bound can bring
the unstable modes back to rest within the horizon. It is a bound of the linear model with
perfect knowledge: knowing less (quantised sensors, an identified model, the dead zone)
cannot make the needed swing smaller, and where the excursion is large the linearisation
itself stops holding, so a large value says that a controller acting in the linear regime
cannot save the start. It says nothing about a controller that uses the nonlinear dynamics.

The program is solved sparse, with the states as variables (no powers of A), by HiGHS
through :func:`scipy.optimize.linprog`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from bioloid.dynamics import PlanarChain, linearize
from bioloid.errors import InputError
from bioloid.units import FloatArray

Objective = Literal["excursion", "torque"]


@dataclass(frozen=True)
class RecoveryBound:
    """The linear program's answer for one start.

    Attributes
    ----------
    feasible
        Whether any input within the bounds cancels the unstable modes within the horizon.
    value
        The optimum: the peak excursion of the watched states (``objective="excursion"``,
        rad for joint angles) or the peak absolute input (``"torque"``, N·m); ``inf`` when
        infeasible, ``nan`` when the solver stopped without an answer (``status``).
    objective
        What was minimised.
    horizon
        Number of samples N.
    u
        The optimal inputs (N, m), deviations from the equilibrium input; empty if infeasible.
    x
        The predicted states (N + 1, 2n), deviations from the equilibrium; empty if infeasible.
    status
        :func:`scipy.optimize.linprog`'s status (0 solved, 1 time or iteration limit,
        2 infeasible, 4 numerical difficulties).
    """

    feasible: bool
    value: float
    objective: str
    horizon: int
    u: FloatArray
    x: FloatArray
    status: int


def unstable_left_modes(a: ArrayLike) -> FloatArray:
    """Real rows W whose products W·x are the coordinates of A's modes with |λ| > 1.

    A complex pair contributes the real and imaginary parts of its left eigenvector.
    """
    am = np.asarray(a, dtype=float)
    lam, w = np.linalg.eig(am.T)
    keep = np.abs(lam) > 1.0
    rows: list[FloatArray] = []
    for v, vec in zip(lam[keep], w[:, keep].T, strict=True):
        if abs(v.imag) > 1e-12:
            if v.imag < 0:  # its conjugate gives the same two rows
                continue
            rows.extend([vec.real, vec.imag])
        else:
            rows.append(vec.real)
    if not rows:
        return np.zeros((0, am.shape[0]))
    out = np.array(rows)
    return np.asarray(out / np.linalg.norm(out, axis=1, keepdims=True))


def recovery_lp(
    a: ArrayLike,
    b: ArrayLike,
    x0: ArrayLike,
    *,
    horizon: int,
    watched: Sequence[int] = (),
    objective: Objective = "excursion",
    u_lower: ArrayLike | None = None,
    u_upper: ArrayLike | None = None,
    x_lower: ArrayLike | None = None,
    x_upper: ArrayLike | None = None,
    time_limit: float = 10.0,
) -> RecoveryBound:
    """Solve the recovery linear program of the module docstring for x⁺ = A·x + B·u.

    Parameters
    ----------
    a, b
        The discrete model (2n × 2n, 2n × m).
    x0
        The start (deviation from the equilibrium).
    horizon
        N, samples within which the unstable modes must be cancelled.
    watched
        Indices of the states whose peak |x_j| is minimised (``objective="excursion"``).
    objective
        ``"excursion"``: minimise the watched states' peak; ``"torque"``: minimise the peak
        |u| (then ``u_lower``/``u_upper`` are not needed).
    u_lower, u_upper
        Bounds on the input deviations u (length m; None for none).
    x_lower, x_upper
        Bounds on the state deviations x_k, k ≥ 1 (length 2n; ±inf for none).
    time_limit
        Seconds HiGHS may spend; past it the answer is ``nan`` (status 1), never a guess.

    Returns
    -------
    RecoveryBound
    """
    from scipy import sparse
    from scipy.optimize import linprog

    am = np.atleast_2d(np.asarray(a, dtype=float))
    bm = np.asarray(b, dtype=float)
    bm = bm.reshape(-1, 1) if bm.ndim == 1 else bm
    s = np.asarray(x0, dtype=float).reshape(-1)
    ns = int(am.shape[0])
    if am.shape != (ns, ns) or bm.shape[0] != ns or s.size != ns:
        raise InputError(
            f"need A (k×k), B (k×m) and x0 (k): got A {am.shape}, B {bm.shape}, x0 {s.shape}"
        )
    if not (np.all(np.isfinite(am)) and np.all(np.isfinite(bm)) and np.all(np.isfinite(s))):
        raise InputError("A, B and x0 must be finite")
    if not (isinstance(horizon, (int, np.integer)) and horizon >= 1):
        raise InputError(f"horizon must be a whole number of samples >= 1, got {horizon!r}")
    if objective not in ("excursion", "torque"):
        raise InputError(f"objective must be 'excursion' or 'torque', got {objective!r}")
    watch = [int(j) for j in watched]
    if objective == "excursion" and not watch:
        raise InputError("objective 'excursion' needs the watched states' indices")
    if any(not 0 <= j < ns for j in watch):
        raise InputError(f"watched indices must lie in 0…{ns - 1}, got {watch}")
    if not (math.isfinite(time_limit) and time_limit > 0):
        raise InputError(f"time_limit must be a positive number of seconds, got {time_limit!r}")
    m = int(bm.shape[1])
    n_h = int(horizon)

    def bounds(v: ArrayLike | None, size: int, fill: float, name: str) -> FloatArray:
        if v is None:
            return np.full(size, fill)
        arr = np.broadcast_to(np.asarray(v, dtype=float), (size,)).copy()
        if np.any(np.isnan(arr)):
            raise InputError(f"{name} must be numbers (±inf for none), got {arr.tolist()}")
        return arr

    ul, uu = bounds(u_lower, m, -np.inf, "u_lower"), bounds(u_upper, m, np.inf, "u_upper")
    xl, xu = bounds(x_lower, ns, -np.inf, "x_lower"), bounds(x_upper, ns, np.inf, "x_upper")
    if np.any(ul > uu) or np.any(xl > xu):
        raise InputError("each lower bound must not exceed its upper bound")

    # variables: [u_0 … u_{N−1}, x_1 … x_N, t]
    nu, nx = n_h * m, n_h * ns
    nv = nu + nx + 1
    # dynamics: x_{k+1} − A·x_k − B·u_k = 0, with x_0 = s known (it moves to the right side)
    shift = sparse.eye(n_h, k=-1)  # x_k of row k+1 is the previous block
    dyn = sparse.hstack(
        [
            -sparse.kron(sparse.eye(n_h), bm),
            sparse.eye(nx) - sparse.kron(shift, am),
            sparse.csr_matrix((nx, 1)),
        ]
    )
    b_dyn = np.concatenate([am @ s, np.zeros(nx - ns)])
    # the unstable modes' coordinates at N are zero
    w = unstable_left_modes(am)
    final = sparse.hstack(
        [sparse.csr_matrix((w.shape[0], nv - ns - 1)), w, sparse.csr_matrix((w.shape[0], 1))]
    )
    a_eq = sparse.vstack([dyn, final]).tocsr()
    b_eq = np.concatenate([b_dyn, np.zeros(w.shape[0])])
    # the peak: ±v_c − t ≤ 0 for each bounded column c (watched states or inputs)
    if objective == "excursion":
        cols = np.array([nu + k * ns + j for k in range(n_h) for j in watch])
    else:
        cols = np.arange(nu)
    rows = np.arange(2 * cols.size)
    a_ub = sparse.csr_matrix(
        (
            np.concatenate([np.tile([1.0, -1.0], cols.size), -np.ones(rows.size)]),
            (
                np.concatenate([rows, rows]),
                np.concatenate([np.repeat(cols, 2), np.full(rows.size, nv - 1)]),
            ),
        ),
        shape=(rows.size, nv),
    )
    b_ub = np.zeros(rows.size)
    var_bounds = np.column_stack(
        [
            np.concatenate([np.tile(ul, n_h), np.tile(xl, n_h), [0.0]]),
            np.concatenate([np.tile(uu, n_h), np.tile(xu, n_h), [np.inf]]),
        ]
    )
    c = np.zeros(nv)
    c[-1] = 1.0
    res = linprog(
        c,
        A_ub=a_ub,
        b_ub=b_ub,
        A_eq=a_eq,
        b_eq=b_eq,
        bounds=var_bounds,
        method="highs",
        options={"time_limit": float(time_limit)},
    )
    if res.status != 0:
        value = math.inf if res.status == 2 else math.nan
        return RecoveryBound(
            False, value, objective, n_h, np.zeros((0, m)), np.zeros((0, ns)), int(res.status)
        )
    z = np.asarray(res.x, dtype=float)
    u = z[:nu].reshape(n_h, m)
    x = np.vstack([s, z[nu : nu + nx].reshape(n_h, ns)])
    return RecoveryBound(True, float(z[-1]), objective, n_h, u, x, int(res.status))


def recovery_excursion(
    chain: PlanarChain,
    q0: ArrayLike,
    qd0: ArrayLike | None = None,
    *,
    posture: Sequence[float] | None = None,
    ts: float = 0.01,
    duration: float = 0.8,
    torque_limit: ArrayLike = 2.0,
    lower: ArrayLike | None = None,
    upper: ArrayLike | None = None,
) -> RecoveryBound:
    """The smallest peak swing of the actuated joints that saves the start (q0, q̇0).

    ``chain`` (the true plant, with its hand friction) is linearised where it balances with
    ``posture`` (default all 0) and sampled at ``ts``; the program of the module docstring
    is solved with the actuated joints' angles watched, their torques within
    ±``torque_limit`` (absolute, so the equilibrium's holding torque counts) and their
    angles within [``lower``, ``upper``] (absolute, rad; the robot's joint limits).

    Parameters
    ----------
    chain
        The plant's chain.
    q0, qd0
        The start (absolute angles, rad; rates, rad/s, default 0).
    posture
        Shoulder and hip angles of the equilibrium (rad).
    ts
        Sample time (s).
    duration
        Horizon (s) within which the unstable modes must be cancelled.
    torque_limit
        Per actuated joint (N·m).
    lower, upper
        Joint limits of all n joints (rad); only the actuated ones are used.

    Returns
    -------
    RecoveryBound
        ``value`` in rad.
    """
    from bioloid.dynamics import upright_equilibrium

    n = chain.n
    q = np.asarray(q0, dtype=float).reshape(-1)
    qd = np.zeros(n) if qd0 is None else np.asarray(qd0, dtype=float).reshape(-1)
    if q.size != n or qd.size != n or not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))):
        raise InputError(f"q0 and qd0 must be {n} finite numbers each, got {q0!r}, {qd0!r}")
    if not (math.isfinite(ts) and ts > 0 and math.isfinite(duration) and duration >= ts):
        raise InputError(
            f"need ts > 0 and duration >= ts (s), got ts {ts!r}, duration {duration!r}"
        )
    act = np.flatnonzero(chain.params.actuated)
    lim = np.broadcast_to(np.asarray(torque_limit, dtype=float), (act.size,))
    if not np.all(lim > 0):
        raise InputError(f"torque_limit must be > 0 N·m, got {lim.tolist()}")
    post = tuple(float(v) for v in (posture if posture is not None else [0.0] * (n - 1)))
    lin = linearize(chain, upright_equilibrium(chain, post))
    disc = lin.discretize(ts)
    q_eq, u_eq = lin.q_eq, np.asarray(lin.u_eq, dtype=float)
    x_lo = np.full(2 * n, -np.inf)
    x_hi = np.full(2 * n, np.inf)
    if lower is not None:
        x_lo[act] = np.asarray(lower, dtype=float).reshape(-1)[act] - q_eq[act]
    if upper is not None:
        x_hi[act] = np.asarray(upper, dtype=float).reshape(-1)[act] - q_eq[act]
    return recovery_lp(
        disc.A,
        disc.B,
        np.concatenate([q - q_eq, qd]),
        horizon=round(duration / ts),
        watched=act.tolist(),
        objective="excursion",
        u_lower=-lim - u_eq,
        u_upper=lim - u_eq,
        x_lower=x_lo,
        x_upper=x_hi,
    )
