"""The robust balance's uncertainty: the family of plants a gain must stabilise, the
minimax gain over it, and the hand friction f* at which the handstand is least controllable.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from bioloid.dynamics import ChainParameters, ChainView, PlanarChain, linearize
from bioloid.errors import InputError
from bioloid.robots import ChainRobot
from bioloid.units import FloatArray


def hand_friction(params: ChainParameters, friction: float) -> FloatArray:
    """``params``' joint frictions with ``friction`` (N·m·s/rad) at the passive hands."""
    fr = params.friction.copy()
    fr[~params.actuated] = friction
    return fr


def plant_family(
    robot: ChainRobot,
    *,
    friction: Sequence[float] = (0.0, 0.125, 0.25, 0.375, 0.5),
    spread: float = 0.10,
    cog_offset: float = 0.15,
    draws: int = 12,
    posture: Sequence[float] = (0.0, 0.0),
    ts: float = 0.01,
    seed: int = 0,
    view: ChainView = "controller",
) -> list[tuple[FloatArray, FloatArray]]:
    """ZOH models (Ad, Bd) of the uncertainty set the robust gain must stabilise.

    Built from the ``view`` of the data (default the controller's, CoGs on the link axes;
    ``"real"`` uses the measured offsets of Table 4.1): the nominal chain, and
    ``draws`` chains with masses, inertias and lengths ×(1 ± ``spread``) and CoGs moved
    across their link axes by up to ±``cog_offset``·lc (offsets the controller does not
    know), each with every hand–bar friction of ``friction``. Each is linearised where it
    balances with ``posture``.
    """
    from bioloid.dynamics import upright_equilibrium

    base = robot.view(view, friction=True)
    rng = np.random.default_rng(seed)
    n = base.n
    variants = [(np.ones(n), np.ones(n), np.ones(n), np.zeros(n))]
    for _ in range(draws):
        variants.append(
            (
                rng.uniform(1 - spread, 1 + spread, n),
                rng.uniform(1 - spread, 1 + spread, n),
                rng.uniform(1 - spread, 1 + spread, n),
                rng.uniform(-cog_offset, cog_offset, n),
            )
        )
    models = []
    for mass, inertia, length, across in variants:
        for f in friction:
            params = dataclasses.replace(
                base,
                mass=base.mass * mass,
                inertia=base.inertia * inertia,
                length=base.length * length,
                com_along=base.com_along * length,
                com_across=(base.com_across + base.com_along * across) * length,
                friction=hand_friction(base, f),
            )
            chain = PlanarChain(params)
            lin = linearize(chain, upright_equilibrium(chain, posture)).discretize(ts)
            models.append((lin.A, lin.B))
    return models


def spectral_radius(models: Sequence[tuple[FloatArray, FloatArray]], K: FloatArray) -> float:
    """The largest closed-loop spectral radius of u = −K·x over ``models``."""
    return max(float(np.abs(np.linalg.eigvals(a - b @ K)).max()) for a, b in models)


def minimax_gain(
    models: Sequence[tuple[FloatArray, FloatArray]],
    K0: ArrayLike,
    *,
    rounds: int = 3,
    max_iter: int = 3000,
) -> FloatArray:
    """Static gain minimising the worst closed-loop spectral radius over ``models``.

    A derivative-free (Nelder–Mead) search from the LQR gain ``K0``, restarted ``rounds``
    times: the multi-model robust design of a static state feedback.
    """
    from scipy.optimize import minimize

    k0 = np.asarray(K0, dtype=float)
    shape = k0.shape

    def worst(k: FloatArray) -> float:
        return spectral_radius(models, k.reshape(shape))

    best = k0.ravel()
    for _ in range(rounds):
        res = minimize(
            worst,
            best,
            method="Nelder-Mead",
            options={"maxiter": max_iter, "xatol": 1e-4, "fatol": 1e-6},
        )
        best = np.asarray(res.x)
    return best.reshape(shape)


def controllability_margin(chain: PlanarChain, q_eq: ArrayLike, friction: float) -> float:
    """The PBH margin of the handstand's unstable modes at hand friction ``friction``.

    ``chain`` keeps its base parameters θ and only its hand friction is set to
    ``friction``; it is linearised at ``q_eq`` and the smallest singular value
    σ_min([A − λI, B]) over the unstable eigenvalues λ of A is returned (0: a mode that no
    torque moves; docs/control.md, last section).
    """
    base = chain.params
    ch = PlanarChain.from_base_parameters(
        base, chain.base_parameters(), friction=hand_friction(base, friction)
    )
    lin = linearize(ch, np.asarray(q_eq, dtype=float))
    a, b = lin.A, lin.B
    lam = np.linalg.eigvals(a)
    eye = np.eye(a.shape[0])
    return min(
        float(np.linalg.svd(np.hstack([a - v * eye, b]), compute_uv=False)[-1])
        for v in lam[lam.real > 0]
    )


def uncontrollable_friction(
    chain: PlanarChain,
    posture: Sequence[float] | None = None,
    *,
    upper: float = 0.5,
    step: float = 0.01,
) -> tuple[float, float]:
    """The hand friction f* at which the handstand's unstable mode is least controllable.

    For each hand–bar friction f on a grid over [0, ``upper``] (then refined by a bounded
    scalar search about the grid's minimum), ``chain`` is linearised where it balances with
    ``posture`` (default all 0) and the PBH test's smallest singular value
    σ_min([A − λI, B]) is taken over the unstable eigenvalues λ of A (docs/control.md, last
    section). Only the friction is changed: the chain keeps its base parameters θ, so an
    identified chain is searched with its identified dynamics, not its template's data.

    Returns
    -------
    tuple of float
        (f*, σ_min at f*).
    """
    from scipy.optimize import minimize_scalar

    from bioloid.dynamics import upright_equilibrium

    if not (math.isfinite(upper) and upper > 0 and math.isfinite(step) and 0 < step < upper):
        raise InputError(f"need 0 < step < upper, got step {step!r}, upper {upper!r}")
    post = tuple(float(v) for v in (posture if posture is not None else [0.0] * (chain.n - 1)))
    q_eq = upright_equilibrium(chain, post)  # gravity's: the same for every friction

    # linearise once: only the friction block −M⁻¹D of A changes with f, and it is what
    # linearize computes for that f (the same M⁻¹, the same product: the same bits as
    # controllability_margin's chain rebuilt for each f)
    base = chain.params
    ch = PlanarChain.from_base_parameters(base, chain.base_parameters(), friction=base.friction)
    lin = linearize(ch, q_eq)
    n = chain.n
    minv = np.linalg.inv(ch.mass_matrix(q_eq))
    eye = np.eye(2 * n)

    def sigma(f: float) -> float:
        a = lin.A.copy()
        a[n:, n:] = -minv @ np.diag(hand_friction(base, f))
        lam = np.linalg.eigvals(a)
        return min(
            float(np.linalg.svd(np.hstack([a - v * eye, lin.B]), compute_uv=False)[-1])
            for v in lam[lam.real > 0]
        )

    grid = np.arange(0.0, upper + step / 2, step)
    values = [sigma(float(f)) for f in grid]
    k = int(np.argmin(values))
    lo, hi = float(grid[max(k - 1, 0)]), float(grid[min(k + 1, grid.size - 1)])
    res = minimize_scalar(sigma, bounds=(lo, hi), method="bounded", options={"xatol": 1e-4})
    f_best, s_best = float(res.x), float(res.fun)
    if values[k] < s_best:
        f_best, s_best = float(grid[k]), float(values[k])
    return f_best, s_best
