"""Study: a ``bioloid robustness --samples-csv`` file's outcomes by d = f − f* (docs/control.md).

Not part of the package and not run by the tests. It recomputes the band table of
docs/control.md ("Robustness") from the per-draw outcomes, so that the 1,000-draw figures
can be checked without the two hours the run takes. ``data/`` holds the run behind the
headline figure (``bioloid robustness --controller identified --samples 1000 --duration 30
--workers 2 --samples-csv F``, seed 0, 2026-12-17, 2-core AMD EPYC VM; xz-compressed) and
every draw's d = f − f* (``near_fstar.py fstar``: the draw's hand friction minus the PBH
minimum of its true chain).

Usage::

    python docs/studies/bands.py [SAMPLES.csv[.xz]] [D.json]
"""

from __future__ import annotations

import csv
import json
import lzma
import sys
from collections import Counter
from pathlib import Path

HERE = Path(__file__).parent / "data"
EDGES = (-0.06, -0.012, 0.012, 0.06)
LABELS = ("< -0.06", "-0.06…-0.012", "-0.012…+0.012", "+0.012…+0.06", "> +0.06")


def band(d: float) -> int:
    """Index of the band of ``d`` among ``EDGES`` (0: below −0.06 … 4: above +0.06)."""
    return sum(d >= e for e in EDGES)


def read_rows(path: Path) -> list[dict[str, str]]:
    """The CSV's rows (``.xz`` read through lzma)."""
    if path.suffix == ".xz":
        with lzma.open(path, "rt", newline="") as fh:
            return list(csv.DictReader(fh))
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def main(argv: list[str]) -> None:
    """Print each controller's balanced draws by band, and why the others ended."""
    samples = Path(argv[0]) if argv else HERE / "robustness_1000x30s_seed0.csv.xz"
    dpath = Path(argv[1]) if len(argv) > 1 else HERE / "d_fstar_seed0_1000.json"
    d = {int(k): v for k, v in json.loads(dpath.read_text()).items()}
    rows = read_rows(samples)
    for name in sorted({r["controller"] for r in rows}):
        mine = [r for r in rows if r["controller"] == name]
        ok, tot = Counter[int](), Counter[int]()
        why = Counter[str]()
        for r in mine:
            b = band(d[int(r["index"])])
            tot[b] += 1
            if r["success"] == "True":
                ok[b] += 1
            else:
                why["joint limit" if "past its limit" in r["reason"] else "CoG / other"] += 1
        good = sum(ok.values())
        print(f"{name}: {good} of {len(mine)} ({100 * good / len(mine):.1f} %)")
        for b, lab in enumerate(LABELS):
            print(f"  d {lab:>14}: {ok[b]:4d} / {tot[b]:4d}")
        print("  falls:", dict(why))


if __name__ == "__main__":
    main(sys.argv[1:])
