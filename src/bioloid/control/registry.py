"""Controllers by name, for the command line and the scenario suite.

Each factory takes the robot (or ``None`` for the gymnast) and keyword options, and returns
a :class:`bioloid.control.base.Controller`. To add one, add a line to :data:`CONTROLLERS`.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from typing import Any

from bioloid.control.base import Controller
from bioloid.control.controllers import dlqr_controller, lqr_controller
from bioloid.control.robust import identified_controller, robust_controller
from bioloid.errors import InputError
from bioloid.robots import ChainRobot

ControllerFactory = Callable[..., Controller]

#: name → factory(robot, **options)
CONTROLLERS: dict[str, ControllerFactory] = {
    "lqr": lqr_controller,
    "dlqr": dlqr_controller,
    "robust": robust_controller,
    "identified": identified_controller,
}

#: Controllers designed on an experiment on the robot itself: the simulator runs the
#: hanging experiment (:mod:`bioloid.simulation.hangtest`) and passes its estimate in.
NEEDS_IDENTIFICATION = frozenset({"identified"})


def controller_names() -> list[str]:
    """The names of the registered controllers, sorted (what ``--controller`` accepts)."""
    return sorted(CONTROLLERS)


def check_controller(name: str, **options: Any) -> None:
    """Check a controller name and its options without building it.

    Raises
    ------
    InputError
        Unknown name, or an option the factory does not take.
    """
    try:
        factory = CONTROLLERS[name]
    except KeyError:
        raise InputError(
            f"unknown controller {name!r}; expected one of {sorted(CONTROLLERS)}"
        ) from None
    try:
        inspect.signature(factory).bind(None, **options)
    except TypeError as exc:
        raise InputError(f"controller {name!r}: {exc}") from None


def make_controller(name: str, robot: ChainRobot | None = None, **options: Any) -> Controller:
    """Build the controller ``name`` for ``robot`` with ``options`` (e.g. ``ts``, ``compensation``).

    Raises
    ------
    InputError
        Unknown name, or an option the factory does not take.
    """
    check_controller(name, **options)
    return CONTROLLERS[name](robot, **options)
