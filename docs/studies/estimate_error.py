"""Study: how far a balance controller's state estimate is from the simulated truth.

Not part of the package and not run by the tests: it gives the error table of
docs/control.md, "A filter that reads the quantisers' cells". For Monte Carlo draw
``INDEX`` (seed 0, the issue's quantised sensors and the draw's dead zone, planar plant) it
runs each controller for ``DUR`` seconds and prints: balanced, the fall time, the rms error
of each estimated state [q1, q2, q3, q̇1, q̇2, q̇3] against the true state, and the rms of
the DLQR gain times that error per actuated joint (N·m).

Usage::

    python docs/studies/estimate_error.py INDEX DUR OPTS [OPTS ...]

``OPTS`` is a JSON object of controller options; ``"name"`` picks the controller
(default ``identified``; ``near`` and ``identified-probed``, which takes the study options
``cells`` and ``dither``, are registered by ``near_fstar.py``), e.g.
``'{"name": "identified-probed", "estimator": "momentum", "cells": true}'``.
"""

from __future__ import annotations

import json
import sys
from typing import Any

import near_fstar  # noqa: F401  (registers the study controller "near")
import numpy as np
from numpy.typing import NDArray

from bioloid.control.base import Measurement
from bioloid.control.robust import RobustBalance
from bioloid.studies.draws import MonteCarloConfig
from bioloid.studies.montecarlo import build_sample


class Logged:
    """Runs a :class:`RobustBalance` and keeps the estimate it used at each sample."""

    def __init__(self, ctrl: RobustBalance) -> None:
        self.ctrl = ctrl
        self.ts = ctrl.ts
        self.t: list[float] = []
        self.x: list[NDArray[np.float64]] = []

    def reset(self) -> None:
        """Reset the controller."""
        self.ctrl.reset()

    def compute(self, t: float, meas: Measurement) -> NDArray[np.float64]:
        """The controller's torques; the estimate is logged."""
        u = self.ctrl.compute(t, meas)
        self.t.append(t)
        self.x.append(self.ctrl.estimate.copy())
        return u


def run(index: int, opts: dict[str, Any], duration: float) -> tuple[bool, float | None, Any]:
    """One run: (balanced, fall time, [state errors..., torque errors...])."""
    opts = dict(opts)
    name = opts.pop("name", "identified")
    setup = build_sample(name, MonteCarloConfig(samples=1000), index, opts)
    built = setup.controller
    if not isinstance(built, RobustBalance):
        raise SystemExit(f"controller {name!r} is not a RobustBalance")
    logged = Logged(built)
    res = setup.simulate(duration, logged)
    t = np.array(logged.t)
    est = np.array(logged.x)
    tr = res.trajectory
    n = built.n
    true = np.column_stack(
        [np.interp(t, tr.t, tr.q[:, j]) for j in range(n)]
        + [np.interp(t, tr.t, tr.qd[:, j]) for j in range(n)]
    )
    err = est - true
    state = np.sqrt(np.mean(err**2, axis=0))
    torque = np.sqrt(np.mean((err @ built.K.T) ** 2, axis=0))
    return res.outcome.balanced, res.outcome.fell_at, np.concatenate([state, torque])


def main(argv: list[str]) -> None:
    """Command line (see the module docstring)."""
    index, duration = int(argv[0]), float(argv[1])
    for spec in argv[2:]:
        ok, fell, errors = run(index, json.loads(spec), duration)
        print(index, spec, ok, fell, " ".join(f"{e:.5f}" for e in errors), flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
