"""Controllers as policies and policies as controllers.

* :class:`ControllerPolicy` runs any :class:`~bioloid.control.base.Controller` of ours as a
  policy of the gymnast environments: observation → normalised torques.
* :class:`PolicyController` runs a policy (any callable observation → action, e.g. a trained
  network's ``predict``) as a ``Controller``: in :func:`~bioloid.simulation.loop.simulate`,
  in the Monte Carlo (registered under a name in the controller registry) and through the
  bus (``HandstandRunner`` takes any ``Controller``).

Both convert with the same two functions as the environments
(:func:`~bioloid.envs.gymnast.observation`, :func:`~bioloid.envs.gymnast.measurement`) and
scale the torques by the same 2 N·m (``servos × 1 N·m``), so a controller wrapped twice,
``PolicyController(ControllerPolicy(c))``, gives ``c``'s run to the last bit
(tests/envs/test_wrappers.py).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from bioloid.control.base import Controller, Measurement
from bioloid.envs.gymnast import measurement, observation
from bioloid.errors import InputError
from bioloid.units import FloatArray

#: Torque of action 1.0 on each joint (N·m): two AX-12 at 1 N·m.
TORQUE_SCALE = (2.0, 2.0)

Policy = Callable[[FloatArray], ArrayLike]


def _scale(torque_scale: ArrayLike) -> FloatArray:
    s = np.asarray(torque_scale, dtype=float).reshape(-1)
    if s.size == 0 or not np.all(np.isfinite(s)) or np.any(s <= 0):
        raise InputError(f"torque_scale must be positive N·m, got {s.tolist()}")
    return s


class ControllerPolicy:
    """A :class:`~bioloid.control.base.Controller` as an environment policy.

    ``policy(obs)`` builds the measurement the observation stands for, calls
    ``controller.compute(t, meas)`` and returns the torques divided by ``torque_scale``
    (not clipped: the environment's servo model saturates, as in ``simulate``). The time
    ``t`` is counted from :meth:`reset` in steps of the controller's ``ts`` (pass ``t=``
    to override, e.g. ``info["t"]``).

    Parameters
    ----------
    controller
        The controller; its ``ts`` should be the environment's (checked by :meth:`check`).
    torque_scale
        N·m of action 1 per joint (the environment's ``torque_scale``).
    """

    def __init__(self, controller: Controller, torque_scale: ArrayLike = TORQUE_SCALE) -> None:
        if not isinstance(controller, Controller):
            raise InputError(
                f"controller must have ts, reset() and compute(t, meas), got "
                f"{type(controller).__name__}"
            )
        self.controller = controller
        self.torque_scale = _scale(torque_scale)
        self._k = 0

    def check(self, env: Any) -> None:
        """Refuse an environment whose control period or torque scale differ from ours."""
        o = env.unwrapped
        if abs(float(o.options.ts) - float(self.controller.ts)) > 1e-12:
            raise InputError(
                f"the controller runs at ts = {self.controller.ts!r} s, the environment at "
                f"{o.options.ts!r} s: make the environment with ts={self.controller.ts!r}"
            )
        if not np.array_equal(o.torque_scale, self.torque_scale):
            raise InputError(
                f"the environment's torque_scale {o.torque_scale.tolist()} differs from the "
                f"policy's {self.torque_scale.tolist()}"
            )

    def reset(self) -> None:
        """Reset the controller and the clock (call it with ``env.reset()``)."""
        self.controller.reset()
        self._k = 0

    def __call__(self, obs: ArrayLike, t: float | None = None) -> FloatArray:
        """The normalised torques for ``obs`` (at ``t``, default the policy's own clock)."""
        tk = self._k * float(self.controller.ts) if t is None else float(t)
        self._k += 1
        u = np.asarray(self.controller.compute(tk, measurement(np.asarray(obs), tk)), dtype=float)
        out: FloatArray = u.reshape(-1) / self.torque_scale
        return out


class PolicyController:
    """A policy (observation → normalised torques) as a :class:`~bioloid.control.base.Controller`.

    Parameters
    ----------
    policy
        Any callable from the 7-float observation (:func:`~bioloid.envs.gymnast.observation`)
        to the action; a tuple return ``(action, state)`` (stable-baselines3's ``predict``)
        takes its first item.
    ts
        Control period (s): the environment's the policy was trained at.
    torque_scale
        N·m of action 1 per joint.
    name
        Name in run records and Monte Carlo tables.
    on_reset
        Called by :meth:`reset` (a recurrent policy's state); default nothing.
    """

    def __init__(
        self,
        policy: Policy,
        *,
        ts: float = 0.01,
        torque_scale: ArrayLike = TORQUE_SCALE,
        name: str = "policy",
        on_reset: Callable[[], None] | None = None,
    ) -> None:
        if not callable(policy):
            raise InputError(f"policy must be callable (observation → action), got {policy!r}")
        if isinstance(ts, bool) or not (
            isinstance(ts, (int, float)) and math.isfinite(ts) and ts > 0
        ):
            raise InputError(f"ts must be a positive sample time (s), got {ts!r}")
        self.policy = policy
        self.ts = float(ts)
        self.torque_scale = _scale(torque_scale)
        self.name = name
        self._on_reset = on_reset

    def reset(self) -> None:
        """Reset the wrapped policy when it can be (``on_reset``, or its own ``reset()``)."""
        if self._on_reset is not None:
            self._on_reset()
        elif callable(getattr(self.policy, "reset", None)):
            self.policy.reset()  # type: ignore[attr-defined]

    def compute(self, t: float, meas: Measurement) -> FloatArray:
        """Torques (N·m): the policy's action on the observation of ``meas``, scaled."""
        out = self.policy(observation(meas))
        if isinstance(out, tuple):
            out = out[0]
        a = np.asarray(out, dtype=float).reshape(-1)
        if a.size != self.torque_scale.size:
            raise InputError(
                f"the policy returned {a.size} values, expected {self.torque_scale.size}"
            )
        u: FloatArray = a * self.torque_scale
        return u
