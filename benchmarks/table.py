"""Print pytest-benchmark's JSON as one table: each figure, its baseline in the same run, the ratio.

Usage: ``python -m benchmarks.table [.benchmarks/bench.json]`` (``make bench`` runs it).

A benchmark states its figures in ``extra_info``. Either explicitly, ``figure`` (words),
``value``, ``baseline`` and ``ratio`` (benchmarks/test_bench_batch.py), or by the older
convention of the other benchmark files: the first float entry is the figure, and each
``ratio_*`` entry is one row, named by its own key (which says what it compares: the keys
are not ordered figure/baseline pairs, so no baseline value is guessed for it).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

Row = tuple[str, str, float, str, float | None, float | None]


def _num(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def rows(data: dict[str, Any]) -> list[Row]:
    """(benchmark, figure, value, baseline name, baseline, ratio) for each figure."""
    out: list[Row] = []
    for b in data.get("benchmarks", []):
        name = b.get("fullname", b.get("name", "?")).split("::")[-1]
        info = b.get("extra_info", {})
        if {"value", "baseline", "ratio"} <= set(info):
            out.append(
                (
                    name,
                    str(info.get("figure", "value")),
                    float(info["value"]),
                    str(info.get("baseline_what", "baseline")),
                    float(info["baseline"]),
                    float(info["ratio"]),
                )
            )
            continue
        floats = [(k, float(v)) for k, v in info.items() if _num(v) and isinstance(v, float)]
        figures = [(k, v) for k, v in floats if not k.startswith("ratio")]
        if not figures:
            mean = float(b["stats"]["mean"])
            out.append((name, "mean time (s)", mean, "", None, None))
            continue
        fig, val = figures[0]
        ratios = [k for k, _ in floats if k.startswith("ratio")]
        if not ratios:
            out.append((name, fig, val, "", None, None))
        for r in ratios:
            out.append((name, fig, val, r, None, float(info[r])))
    return out


def _fmt(v: float | None) -> str:
    if v is None:
        return "—"
    if v == 0 or 1e-3 <= abs(v) < 1e6:
        return f"{v:,.4g}" if abs(v) < 1e4 else f"{v:,.0f}"
    return f"{v:.3e}"


def table(data: dict[str, Any]) -> str:
    """The Markdown table, headed by the machine the run was on."""
    m = data.get("machine_info", {})
    cpu = m.get("cpu", {})
    head = (
        f"machine: {cpu.get('brand_raw', m.get('processor', '?'))}, "
        f"{cpu.get('count', '?')} cores, Python {m.get('python_version', '?')}; "
        f"run {data.get('datetime', '?')}"
    )
    lines = [
        head,
        "",
        "| benchmark | figure | value | baseline (same run) | baseline | ratio |",
        "|---|---|---|---|---|---|",
    ]
    for name, fig, val, bname, base, ratio in rows(data):
        lines.append(f"| {name} | {fig} | {_fmt(val)} | {bname} | {_fmt(base)} | {_fmt(ratio)} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Print the table of the JSON file given (default ``.benchmarks/bench.json``)."""
    args = sys.argv[1:] if argv is None else argv
    path = Path(args[0] if args else ".benchmarks/bench.json")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as e:
        print(f"error: cannot read benchmark JSON {path}: {e}", file=sys.stderr)
        return 2
    print(table(data))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
