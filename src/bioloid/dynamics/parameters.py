"""The parameters of a planar n-link chain: what the dynamics compute with.

Robots build them (:meth:`bioloid.robots.ChainRobot.view`); identification builds them from
estimated base parameters; the dynamics never need to know where they came from.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from bioloid.errors import ModelError
from bioloid.units import FloatArray

#: Which chain a robot generates: the controller's model, or the simulator's "real" one.
ChainView = Literal["controller", "real"]


@dataclass(frozen=True)
class ChainParameters:
    """Parameters of a planar n-link chain in the thesis convention (SI, arrays of length n).

    q1 is absolute from +x, the other joints relative; gravity along -y.

    Attributes
    ----------
    length, com_along, com_across, mass, inertia
        Per link: joint-to-joint length, CoG offset along and across (CCW positive) the
        link axis, mass and planar moment of inertia about the CoG.
    friction
        Viscous friction per joint (N·m·s/rad).
    actuated
        Boolean mask of the actuated joints.
    gravity
        Gravitational acceleration (m/s²), along -y.
    names
        Link names.
    """

    length: FloatArray
    com_along: FloatArray
    com_across: FloatArray
    mass: FloatArray
    inertia: FloatArray
    friction: FloatArray
    actuated: NDArray[np.bool_]
    gravity: float = 9.81
    names: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        n = np.asarray(self.length).size
        if n < 1:
            raise ModelError(f"a chain needs at least one link, got n = {n}")
        for attr in ("length", "com_along", "com_across", "mass", "inertia", "friction"):
            arr = np.asarray(getattr(self, attr), dtype=float).reshape(-1)
            if arr.size != n:
                raise ModelError(f"chain: {attr} has {arr.size} entries, expected n = {n}")
            if not np.all(np.isfinite(arr)):
                raise ModelError(f"chain: {attr} must be finite, got {arr.tolist()}")
            object.__setattr__(self, attr, arr)
        act = np.asarray(self.actuated, dtype=bool).reshape(-1)
        if act.size != n:
            raise ModelError(f"chain: actuated has {act.size} entries, expected n = {n}")
        object.__setattr__(self, "actuated", act)
        for i in range(n):
            label = self.names[i] if i < len(self.names) else f"link {i + 1}"
            if self.mass[i] <= 0:
                raise ModelError(f"{label}: mass must be positive, got {self.mass[i]!r} kg")
            if self.inertia[i] <= 0:
                raise ModelError(
                    f"{label}: inertia must be positive, got {self.inertia[i]!r} kg·m²"
                )
            if self.length[i] < 0:
                raise ModelError(f"{label}: length must be non-negative, got {self.length[i]!r}")
            if self.friction[i] < 0:
                raise ModelError(
                    f"{label}: friction must be non-negative, got {self.friction[i]!r}"
                )
        if not math.isfinite(self.gravity) or self.gravity < 0:
            raise ModelError(f"chain: gravity must be finite and >= 0, got {self.gravity!r}")
        if not self.names:
            object.__setattr__(self, "names", tuple(f"link{i + 1}" for i in range(n)))

    @property
    def n(self) -> int:
        """Number of links."""
        return int(self.length.size)

    @property
    def n_inputs(self) -> int:
        """Number of actuated joints."""
        return int(self.actuated.sum())

    def input_matrix(self) -> FloatArray:
        """The n × l matrix T mapping actuator torques to joint torques (eq. 5.18)."""
        return np.eye(self.n)[:, self.actuated]
