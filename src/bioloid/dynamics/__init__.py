"""Dynamics of the planar n-link chain: its parameters, equations of motion, statics,
linearisation, discretisation. Generic: it knows no robot (robots build its parameters)."""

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
from bioloid.dynamics.parameters import ChainParameters, ChainView
from bioloid.dynamics.statics import hanging_equilibrium, upright_equilibrium

__all__ = [
    "ChainParameters",
    "ChainView",
    "Energy",
    "LinearModel",
    "PlanarChain",
    "c2d",
    "equilibrium_input",
    "handstand",
    "hanging_equilibrium",
    "linearize",
    "numeric_jacobian",
    "upright_equilibrium",
]
