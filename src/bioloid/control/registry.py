"""Controllers by name, for the command line, the scenario suite and the studies.

One table of :class:`ControllerSpec`: each names a factory (the robot, or ``None`` for the
gymnast, and keyword options → a :class:`bioloid.control.base.Controller`) and whether the
controller is designed on an experiment on the robot itself. To add one, call
:func:`register_controller` (the package's own are registered below);
:data:`CONTROLLERS` and :data:`NEEDS_IDENTIFICATION` are read-only views of the table.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Iterator, Mapping, Set
from dataclasses import dataclass
from typing import Any

from bioloid.control.base import Controller
from bioloid.control.controllers import dlqr_controller, lqr_controller
from bioloid.control.robust import identified_controller, robust_controller
from bioloid.errors import InputError
from bioloid.robots import ChainRobot

ControllerFactory = Callable[..., Controller]


@dataclass(frozen=True)
class ControllerSpec:
    """A controller the registry can build by name.

    Attributes
    ----------
    factory
        ``factory(robot, **options)`` → the controller (``robot`` ``None``: the gymnast).
    needs_identification
        Designed on an experiment on the robot itself: the simulator runs the hanging
        experiment (:mod:`bioloid.studies.hangtest`) and passes its estimate in (the
        factory's ``chain`` option).
    description
        One line for listings.
    """

    factory: ControllerFactory
    needs_identification: bool = False
    description: str = ""


_SPECS: dict[str, ControllerSpec] = {}


def register_controller(name: str, spec: ControllerSpec, *, replace: bool = False) -> None:
    """Make ``spec`` buildable as ``name`` (by :func:`make_controller`, the CLI, the studies).

    Raises
    ------
    InputError
        ``name`` is not a non-empty string, or is taken and ``replace`` is false.
    """
    if not (isinstance(name, str) and name):
        raise InputError(f"a controller's name must be a non-empty string, got {name!r}")
    if name in _SPECS and not replace:
        raise InputError(f"controller {name!r} is already registered (replace=True replaces it)")
    _SPECS[name] = spec


def controller_spec(name: str) -> ControllerSpec:
    """The spec registered as ``name``.

    Raises
    ------
    InputError
        Unknown name, naming the known ones.
    """
    try:
        return _SPECS[name]
    except KeyError:
        raise InputError(f"unknown controller {name!r}; expected one of {sorted(_SPECS)}") from None


class _Factories(Mapping[str, ControllerFactory]):
    """name → factory, a live read-only view of the registry."""

    def __getitem__(self, name: str) -> ControllerFactory:
        return _SPECS[name].factory

    def __iter__(self) -> Iterator[str]:
        return iter(_SPECS)

    def __len__(self) -> int:
        return len(_SPECS)


class _NeedsIdentification(Set[str]):
    """The names of the controllers that need the identification, a live read-only view."""

    def _names(self) -> list[str]:
        return [n for n, s in _SPECS.items() if s.needs_identification]

    def __contains__(self, name: object) -> bool:
        return isinstance(name, str) and name in _SPECS and _SPECS[name].needs_identification

    def __iter__(self) -> Iterator[str]:
        return iter(self._names())

    def __len__(self) -> int:
        return len(self._names())


#: name → factory(robot, **options): a read-only view of the registry.
CONTROLLERS: Mapping[str, ControllerFactory] = _Factories()

#: Controllers designed on an experiment on the robot itself: the simulator runs the
#: hanging experiment (:mod:`bioloid.studies.hangtest`) and passes its estimate in.
NEEDS_IDENTIFICATION: Set[str] = _NeedsIdentification()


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
    factory = controller_spec(name).factory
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
    return _SPECS[name].factory(robot, **options)


register_controller("lqr", ControllerSpec(lqr_controller, description="continuous LQR (eq. 6.5)"))
register_controller(
    "dlqr", ControllerSpec(dlqr_controller, description="discrete LQR (eqs. 6.8, 6.9)")
)
register_controller(
    "robust",
    ControllerSpec(robust_controller, description="Kalman filter, dead-zone compensation, MPC"),
)
register_controller(
    "identified",
    ControllerSpec(
        identified_controller,
        needs_identification=True,
        description="robust, designed on the hanging experiment's identification",
    ),
)
