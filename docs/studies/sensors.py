"""Study: the Monte Carlo with finer sensors than the thesis's (docs/control.md).

Not part of the package and not run by the tests: it reproduces the table of
docs/control.md, "Finer sensors: what 95 % takes". The draws are those of ``bioloid
robustness`` (seed 0, 30 s), run through ``montecarlo.run_sample``. The only change is
the sensors' resolution, and the controller is told the new one:

* the robot data's gyroscope step (``ChainRobot.gyro_resolution``, 10 °/s in the
  thesis, chapter 4, "Friction and Gyroscope resolution") is replaced
  (``MonteCarloConfig.gyro_resolution``), so that the plant's gyroscope and the
  controller's Kalman filter both use the new step;
* the encoders' step (0.293°, the AX-12's 1,024 ticks over 300°) is replaced in the
  sensors (``MonteCarloConfig.encoder_resolution``) and in the filter's quantisation
  variance (the controller's option ``encoder_resolution``, ``RobustOptions``).

The servos' speed readings keep their 0.111 rpm step. ``NAME`` and ``OPTS`` are as in
``near_fstar.py run`` (it registers the ``near`` controller).

Usage::

    python docs/studies/sensors.py run NAME IDX.json OPTS GYRO_DEG_S ENC_DEG OUT.jsonl
    python docs/studies/sensors.py bands OUT.jsonl [OUT.jsonl ...]

``run`` appends one JSON line per draw to ``OUT.jsonl`` and skips the draws already there,
so a stopped run goes on where it stopped; ``bands`` counts the balanced draws of the
files together by d = f − f* (``data/d_fstar_seed0_1000.json``).
"""

from __future__ import annotations

import json
import lzma
import math
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import near_fstar  # noqa: F401  (registers the study controller ``near``)
from bands import LABELS, band

from bioloid.studies import draws
from bioloid.studies import montecarlo as mc

HERE = Path(__file__).parent / "data"


def _one(job: tuple[str, int, dict[str, Any], float, float]) -> dict[str, Any]:
    name, index, opts, gyro_deg_s, encoder_deg = job
    encoder = math.radians(encoder_deg)
    cfg = draws.MonteCarloConfig(
        samples=1000,
        duration=30.0,
        encoder_resolution=encoder,
        gyro_resolution=math.radians(gyro_deg_s),
    )
    r = mc.run_sample(name, cfg, index, {**opts, "encoder_resolution": encoder})
    return {"i": index, "ok": r.success, "fell": r.fell_at, "reason": r.reason}


def _read(paths: list[str]) -> dict[int, bool]:
    out: dict[int, bool] = {}
    for path in paths:
        opener = lzma.open if path.endswith(".xz") else open
        with opener(path, "rt") as fh:
            for line in fh:
                r = json.loads(line)
                out[int(r["i"])] = bool(r["ok"])
    return out


def main(argv: list[str]) -> None:
    """Command line (see the module docstring)."""
    if argv[:1] == ["bands"] and len(argv) > 1:
        got = _read(argv[1:])
        d = json.loads((HERE / "d_fstar_seed0_1000.json").read_text())
        for k, label in enumerate(LABELS):
            members = [i for i in got if band(d[str(i)]) == k]
            print(f"{label:>15}: {sum(got[i] for i in members)}/{len(members)}")
        print(f"{'all':>15}: {sum(got.values())}/{len(got)}")
        return
    if argv[:1] != ["run"] or len(argv) != 7:
        raise SystemExit(f"usage: see the docstring\n{__doc__}")
    name, opts = argv[1], json.loads(argv[3])
    gyro, encoder, path = float(argv[4]), float(argv[5]), Path(argv[6])
    indices = [int(i) for i in json.loads(Path(argv[2]).read_text())]
    done = set(_read([str(path)])) if path.exists() else set()
    jobs = [(name, i, opts, gyro, encoder) for i in indices if i not in done]
    pool = ProcessPoolExecutor(2)
    with pool, open(path, "a") as fh:
        for r in pool.map(_one, jobs, chunksize=1):
            fh.write(json.dumps(r) + "\n")
            fh.flush()
    got = _read([str(path)])
    print(sum(got.values()), "/", len(got))


if __name__ == "__main__":
    main(sys.argv[1:])
