"""Study: the ``identified`` controller holding a bent handstand, started there (docs/control.md).

Not part of the package and not run by the tests: it reproduces the pike's figures in
docs/control.md, "Bent handstands move f*, but do not balance". Samples are those of
``bioloid robustness`` (seed 0); each starts at its own upright equilibrium for the posture
plus the drawn joint offsets and lean, and the controller holds the same posture.

Usage::

    python docs/studies/posture.py margin "[0.3, 1.2]"                 # f* and margin vs f
    python docs/studies/posture.py run IDX.json "[0.3, 1.2]" DUR OUT.json [CONFIG]

``IDX.json`` is a JSON list of sample indices; ``CONFIG`` a JSON object of
:class:`~bioloid.studies.draws.MonteCarloConfig` fields (``{"encoders": false,
"gyro": false}`` gives both sensors the true values).
"""

from __future__ import annotations

import dataclasses
import json
import sys
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import numpy as np

from bioloid.control.uncertainty import controllability_margin, uncontrollable_friction
from bioloid.dynamics import PlanarChain, upright_equilibrium
from bioloid.robots import load_chain_robot
from bioloid.studies import draws
from bioloid.studies import montecarlo as mc


def margin(posture: tuple[float, float]) -> None:
    """Print f* and σ_min([A − λI, B]) over the frictions 0–0.48 for the nominal real chain."""
    chain = PlanarChain(load_chain_robot("gymnast").view("real", friction=False))
    q_eq = upright_equilibrium(chain, posture)
    f_star, s_star = uncontrollable_friction(chain, posture)
    print(f"f* = {f_star:.4f} (margin {s_star:.4f})")
    for f in np.arange(0.0, 0.5, 0.04):
        print(f"f = {f:.2f}: margin {controllability_margin(chain, q_eq, float(f)):.3f}")


def _one(job: tuple[int, tuple[float, float], float, dict[str, Any]]) -> dict[str, Any]:
    index, posture, duration, config = job
    cfg = draws.MonteCarloConfig(samples=1000, duration=duration, **config)
    d = draws.draw_sample(cfg, index, 3)
    d = dataclasses.replace(d, joint_offset=tuple(np.add(d.joint_offset, posture)))
    r = mc.run_sample("identified", cfg, index, {"posture": posture}, draw=d)
    return {"i": index, "ok": r.success, "fell": r.fell_at, "reason": r.reason}


def main(argv: list[str]) -> None:
    """Command line (see the module docstring)."""
    posture = tuple(float(v) for v in json.loads(argv[1] if argv[0] == "margin" else argv[2]))
    if argv[0] == "margin":
        margin(posture)  # type: ignore[arg-type]
        return
    with open(argv[1]) as fh:
        indices = json.load(fh)
    config = json.loads(argv[5]) if len(argv) > 5 else {}
    jobs = [(int(i), posture, float(argv[3]), config) for i in indices]
    with ProcessPoolExecutor(2) as pool:
        res = list(pool.map(_one, jobs))
    with open(argv[4], "w") as fh:
        json.dump(res, fh)
    print(sum(r["ok"] for r in res), "/", len(res))


if __name__ == "__main__":
    main(sys.argv[1:])
