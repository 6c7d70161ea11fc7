"""What a closed-loop run is for: the task the loop is given.

The loop (:func:`bioloid.simulation.loop.simulate`) steps sensors, controller, actuators and
plant, and knows nothing of balance or walking. A :class:`Task` says what the run is for:
its set point, and what ends it as a failure ("fell"). :class:`Handstand` is the gymnast's
task on the bar; a walk is another task of the same loop (its own fall rule, e.g. the
torso's height, and its own final error, e.g. the distance from the gait's goal).

A task is started once per run (:meth:`Task.start`), on the plant and the controller of that
run, and gives a :class:`TaskRun` that the loop asks at every sample.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from bioloid.control.base import Controller, HasSetPoint
from bioloid.dynamics import ChainView, PlanarChain
from bioloid.errors import InputError
from bioloid.simulation.plants import Plant
from bioloid.units import FloatArray

#: Default fall criterion: CoG angle from the vertical through the bar (rad).
FALL_ANGLE = math.radians(30.0)


@runtime_checkable
class TaskRun(Protocol):
    """A task started on one run: asked by the loop at every sample, then once at the end."""

    def failure(self, t: float, q: FloatArray, qd: FloatArray) -> str | None:
        """Why the run fails at ``t`` (one line, e.g. "fell at 3.42 s: …"), or ``None``.

        Called with a finite state; the loop itself ends a run on a non-finite one.
        """
        ...

    def final_error(self, q: FloatArray) -> float:
        """How far the final angles are from the task's set point (rad, a norm)."""
        ...

    def final_angle(self, q: FloatArray) -> float:
        """The task's figure of the final posture (rad; the handstand: the CoG's angle)."""
        ...


@runtime_checkable
class Task(Protocol):
    """What a closed-loop run is for (the handstand, a walk, …)."""

    def start(self, plant: Plant, controller: Controller | None) -> TaskRun:
        """The task on ``plant`` run by ``controller`` (``None``: a policy acting from
        outside the loop, e.g. an environment's), before the first sample."""
        ...


@dataclass(frozen=True)
class Handstand:
    """Balance on the bar with the CoG over it.

    The run fails when the whole CoG is more than ``fall_angle`` from the vertical through
    the bar (as seen from the bar), or, with ``check_limits``, when an actuated joint passes
    its limit (§4.1). The set point is the controller's own (:class:`HasSetPoint`), else the
    straight handstand q = (π/2, 0, …).

    Attributes
    ----------
    fall_angle
        CoG angle from the vertical that counts as a fall (rad), in (0, π].
    check_limits
        End the run when an actuated joint passes its limit.
    """

    fall_angle: float = FALL_ANGLE
    check_limits: bool = True

    def __post_init__(self) -> None:
        if not (math.isfinite(self.fall_angle) and 0 < self.fall_angle <= math.pi):
            raise InputError(f"fall_angle must be in (0, π] rad, got {self.fall_angle!r}")

    def start(self, plant: Plant, controller: Controller | None = None) -> HandstandRun:
        """The handstand on ``plant`` (its CoG model) with ``controller``'s set point (the
        straight handstand without one, or for a controller without a set point)."""
        robot = plant.robot
        view: ChainView = "real" if plant.com == "real" else "controller"
        if isinstance(controller, HasSetPoint):
            q_ref = np.asarray(controller.q_ref, dtype=float)
        else:
            q_ref = np.r_[math.pi / 2, np.zeros(robot.n - 1)]
        return HandstandRun(
            self,
            PlanarChain(robot.view(view, friction=False)),
            q_ref,
            np.array([j.actuated for j in robot.joints]),
            tuple(j.name for j in robot.joints),
            robot.lower,
            robot.upper,
        )


@dataclass(frozen=True)
class HandstandRun:
    """:class:`Handstand` started on one run (:meth:`Handstand.start`)."""

    task: Handstand
    cog_chain: PlanarChain
    q_ref: FloatArray
    actuated: NDArray[np.bool_]
    joint_names: tuple[str, ...]
    lower: FloatArray
    upper: FloatArray

    def cog_angle(self, q: FloatArray) -> float:
        """The CoG's angle from the vertical through the bar (rad)."""
        cog = self.cog_chain.com(q)
        return math.atan2(float(cog[0]), float(cog[1]))

    def failure(self, t: float, q: FloatArray, qd: FloatArray) -> str | None:
        """A fall (the CoG past ``fall_angle``), else a joint past its limit, else None."""
        phi = self.cog_angle(q)
        fall = self.task.fall_angle
        if abs(phi) > fall:
            return (
                f"fell at {t:.2f} s: CoG {math.degrees(phi):+.0f}° from the vertical "
                f"(limit {math.degrees(fall):.0f}°)"
            )
        if self.task.check_limits:
            bad = np.flatnonzero(self.actuated & ((q < self.lower) | (q > self.upper)))
            if bad.size:
                j = int(bad[0])
                return (
                    f"{self.joint_names[j]} past its limit at {t:.2f} s "
                    f"({math.degrees(q[j]):.1f}° outside {math.degrees(self.lower[j]):.1f}°"
                    f"…{math.degrees(self.upper[j]):.1f}°)"
                )
        return None

    def final_error(self, q: FloatArray) -> float:
        """‖q − q_ref‖ (rad); ``inf`` for a non-finite state."""
        return float(np.linalg.norm(q - self.q_ref)) if np.all(np.isfinite(q)) else math.inf

    def final_angle(self, q: FloatArray) -> float:
        """The final CoG angle (rad); NaN for a non-finite state."""
        return self.cog_angle(q) if np.all(np.isfinite(q)) else math.atan2(np.nan, np.nan)
