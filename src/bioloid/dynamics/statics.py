"""Statics of the planar chain: the equilibria the balance and the hanging test start from."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from bioloid.dynamics.chain import PlanarChain
from bioloid.units import FloatArray


def upright_equilibrium(chain: PlanarChain, posture: ArrayLike | None = None) -> FloatArray:
    """q1 that puts the whole CoG over the bar with the other joints at ``posture`` (rad).

    Solved by Newton's method on the hands' gravity torque g·m·x_CoG (zero with the CoG over
    the bar), from the handstand; it uses only the chain's dynamics, so it also serves a chain
    built from identified base parameters.
    """
    n = chain.n
    q = np.zeros(n)
    q[0] = math.pi / 2
    if posture is not None:
        q[1:] = np.asarray(posture, dtype=float)
    for _ in range(50):
        x = float(chain.gravity(q)[0])
        dq = q.copy()
        dq[0] += 1e-7
        slope = (float(chain.gravity(dq)[0]) - x) / 1e-7
        step = x / slope
        q[0] -= step
        if abs(step) < 1e-13:
            break
    return q


def hanging_equilibrium(chain: PlanarChain, posture: ArrayLike | None = None) -> FloatArray:
    """The hanging rest with the other joints at ``posture`` (rad): the CoG under the bar.

    :func:`upright_equilibrium` turned by π about the bar (the same posture, upside down).
    """
    q = upright_equilibrium(chain, posture)
    q[0] -= math.pi
    return q
