"""Dynamics of the planar n-link chain: equations of motion, linearisation, discretisation."""

from __future__ import annotations

from bioloid.dynamics.chain import Energy, PlanarChain
from bioloid.dynamics.linear import (
    LinearModel,
    c2d,
    equilibrium_input,
    handstand,
    linearize,
    numeric_jacobian,
)

__all__ = [
    "Energy",
    "LinearModel",
    "PlanarChain",
    "c2d",
    "equilibrium_input",
    "handstand",
    "linearize",
    "numeric_jacobian",
]
