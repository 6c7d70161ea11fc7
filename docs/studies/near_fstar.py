"""Study: the ``identified`` controller with other options near f* (docs/control.md).

Not part of the package and not run by the tests: it reproduces the tables of
docs/control.md, "What limits the draws near f*". It registers a study controller
``near`` that builds ``identified`` and, when the *identified* hand friction lies within
``band`` of the identified model's own f*, applies the options in ``near`` (``Q`` given as
its diagonal). Samples are those of ``bioloid robustness`` (seed 0).

Usage::

    python docs/studies/near_fstar.py fstar OUT.json                      # d = f - f* per draw
    python docs/studies/near_fstar.py run NAME IDX.json OPTS DUR OUT.json [CONFIG]

``NAME`` is ``identified``, ``identified-probed`` (with the study options ``cells``,
``dither``: :mod:`bioloid.studies.probes`) or ``near``; ``OPTS`` a JSON object of the
factory's options
(for ``near``: ``{"near": {"Q": [100, 1000, 1000, 100, 100, 100]}}``); ``CONFIG`` a JSON
object of :class:`~bioloid.studies.draws.MonteCarloConfig` fields
(``{"gyro": false}`` gives the gyroscope the true rate).
"""

from __future__ import annotations

import json
import sys
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import numpy as np

from bioloid.control.base import Controller
from bioloid.control.registry import ControllerSpec, register_controller
from bioloid.control.robust import IDENTIFIED_POSTURE
from bioloid.control.uncertainty import uncontrollable_friction
from bioloid.dynamics import PlanarChain
from bioloid.robots import ChainRobot, load_chain_robot
from bioloid.studies import draws
from bioloid.studies import montecarlo as mc
from bioloid.studies.probes import probed_controller, register_probed


def _options(opts: dict[str, Any]) -> dict[str, Any]:
    out = dict(opts)
    if isinstance(out.get("Q"), list):
        out["Q"] = np.diag(out["Q"])
    return out


def near_controller(
    robot: ChainRobot | None = None,
    *,
    chain: PlanarChain,
    band: float = 0.06,
    near: dict[str, Any] | None = None,
    **options: Any,
) -> Controller:
    """``identified``, with ``near`` applied when the identified |f − f*| < ``band``."""
    f_star, _ = uncontrollable_friction(chain, options.get("posture", IDENTIFIED_POSTURE))
    f_hat = float(np.max(chain.params.friction[~chain.params.actuated]))
    if near and abs(f_hat - f_star) < band:
        options = {**options, **near}
    return probed_controller("identified", robot, chain=chain, **_options(options))


register_controller(
    "near", ControllerSpec(near_controller, needs_identification=True), replace=True
)
register_probed()  # identified-probed: ``identified`` with the study options (cells, dither)


def distance_to_fstar(index: int) -> tuple[int, float]:
    """Draw ``index``'s hand friction minus its true chain's f*."""
    cfg = draws.MonteCarloConfig(samples=1000)
    nominal = load_chain_robot("gymnast")
    d = draws.draw_sample(cfg, index, nominal.n)
    real = draws.perturbed_robot(nominal, d)
    f_star, _ = uncontrollable_friction(PlanarChain(real.view("real", friction=True)))
    return index, d.friction - f_star


def _one(job: tuple[str, int, dict[str, Any], float, dict[str, Any]]) -> dict[str, Any]:
    name, index, opts, duration, config = job
    cfg = draws.MonteCarloConfig(samples=1000, duration=duration, **config)
    r = mc.run_sample(name, cfg, index, opts)
    return {"i": index, "ok": r.success, "fell": r.fell_at, "reason": r.reason}


def main(argv: list[str]) -> None:
    """Command line (see the module docstring)."""
    with ProcessPoolExecutor(2) as pool:
        if argv[0] == "fstar":
            out = dict(pool.map(distance_to_fstar, range(1000), chunksize=20))
            with open(argv[1], "w") as fh:
                json.dump(out, fh)
            return
        name, duration, path = argv[1], float(argv[4]), argv[5]
        with open(argv[2]) as fh:
            indices = json.load(fh)
        opts, config = json.loads(argv[3]), json.loads(argv[6]) if len(argv) > 6 else {}
        jobs = [(name, int(i), opts, duration, config) for i in indices]
        res = list(pool.map(_one, jobs))
        with open(path, "w") as fh:
            json.dump(res, fh)
        print(sum(r["ok"] for r in res), "/", len(res))


if __name__ == "__main__":
    main(sys.argv[1:])
