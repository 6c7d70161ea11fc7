"""The chapter-6 report: every scenario run, the thesis's outcome beside ours.

:func:`run_suite` runs the scenarios; :func:`compare` turns the results into rows (one per
scenario) and *claims* (the thesis's comparative statements, each checked on our numbers);
:func:`report_markdown` / :func:`report_html` render one page. Plots are drawn by the caller
(the CLI, with :mod:`bioloid.viz.trajectory_plot`) and linked by file name.
"""

from __future__ import annotations

import dataclasses
import html
import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass

import numpy as np

from bioloid.control.controllers import dlqr_controller
from bioloid.dynamics import PlanarChain, linearize
from bioloid.robots import load_chain_robot
from bioloid.simulation.loop import SimResult
from bioloid.studies.scenarios import SCENARIOS, Scenario, run_scenario


@dataclass(frozen=True)
class Row:
    """One scenario's line of the report."""

    scenario: Scenario
    result: SimResult
    agrees: bool
    note: str


@dataclass(frozen=True)
class Claim:
    """A comparative statement of §6.2-6.4 checked on our results."""

    text: str
    ours: str
    holds: bool


def run_suite(
    names: Iterable[str] | None = None,
    *,
    duration: float | None = None,
    plant: str | None = None,
    seed: int = 0,
    progress: Callable[[str], None] | None = None,
) -> dict[str, SimResult]:
    """Run the scenarios ``names`` (default all), optionally overriding duration and plant."""
    out: dict[str, SimResult] = {}
    for name in names if names is not None else SCENARIOS:
        sc = SCENARIOS[name].replace(duration=duration, plant=plant)
        if progress is not None:
            progress(name)
        out[name] = run_scenario(sc, seed=seed)
    return out


def _note(sc: Scenario, res: SimResult) -> str:
    o = res.outcome
    if o.balanced:
        return f"stays up {o.duration:g} s; peak torque {max(o.peak_torque):.2f} N·m"
    return o.reason


def compare(
    results: Mapping[str, SimResult], explain: Mapping[str, str] | None = None
) -> tuple[list[Row], list[Claim]]:
    """Rows (thesis beside ours) and the checked comparative claims.

    ``explain`` maps a scenario name to the reason found for a difference from the thesis;
    it is printed only where the outcomes differ.
    """
    explain = explain or {}
    rows: list[Row] = []
    for name, res in results.items():
        cfg = res.meta.get("config") or {}
        sc = SCENARIOS[name].replace(duration=cfg.get("duration"), plant=cfg.get("plant"))
        agrees = res.outcome.balanced == sc.thesis_balanced
        note = _note(sc, res)
        if not agrees:
            note += f". Differs from the thesis ({_yes(sc.thesis_balanced)}): " + explain.get(
                name, "not explained by this run; see docs/simulation.md"
            )
        rows.append(Row(sc, res, agrees, note))
    claims: list[Claim] = []

    def peak(n: str) -> float:
        return float(max(results[n].outcome.peak_torque))

    def rms(n: str) -> float:
        return float(np.mean(results[n].outcome.rms_torque))

    have = set(results)
    for n in ("dlqr-10ms", "dlqr-20ms"):
        if n in have:
            claims.append(
                Claim(
                    f"{n}: the 2 N·m of two servos is never reached, angles within limits (§6.4)",
                    f"peak {peak(n):.3f} N·m; {results[n].outcome.reason}",
                    peak(n) < 2.0 and results[n].outcome.balanced,
                )
            )
    if {"dlqr-10ms", "compensated-all"} <= have:
        claims.append(
            Claim(
                "Table 6.1 compensation gives smaller torques than the hands-only one "
                "(Fig. 6.5a vs 6.4a)",
                f"peak {peak('compensated-all'):.3f} vs {peak('dlqr-10ms'):.3f} N·m; "
                f"RMS {rms('compensated-all'):.3f} vs {rms('dlqr-10ms'):.3f} N·m",
                peak("compensated-all") < peak("dlqr-10ms")
                and rms("compensated-all") < rms("dlqr-10ms"),
            )
        )
        e_all = results["compensated-all"].trajectory.q[-1]
        e_h = results["dlqr-10ms"].trajectory.q[-1]
        claims.append(
            Claim(
                '…and a straighter final posture ("stretcher")',
                f"final abs(q2)+abs(q3) {abs(e_all[1]) + abs(e_all[2]):.3f} vs "
                f"{abs(e_h[1]) + abs(e_h[2]):.3f} rad",
                abs(e_all[1]) + abs(e_all[2]) < abs(e_h[1]) + abs(e_h[2]),
            )
        )
    if {"compensated-all", "encoder-quantized"} <= have:
        claims.append(
            Claim(
                "encoder quantisation causes chattering (Fig. 6.5b)",
                f"RMS torque {rms('encoder-quantized'):.3f} vs {rms('compensated-all'):.3f} N·m "
                f"without; torque total variation {_tv(results['encoder-quantized']):.1f} vs "
                f"{_tv(results['compensated-all']):.1f} N·m",
                _tv(results["encoder-quantized"]) > 2 * _tv(results["compensated-all"]),
            )
        )
    if {"encoder-quantized", "gyro-quantized"} <= have:
        claims.append(
            Claim(
                "the 10 °/s gyro gives larger control actions (Fig. 6.6c)",
                f"peak {peak('gyro-quantized'):.3f} vs {peak('encoder-quantized'):.3f} N·m; "
                f"RMS {rms('gyro-quantized'):.3f} vs {rms('encoder-quantized'):.3f} N·m",
                peak("gyro-quantized") > peak("encoder-quantized")
                and rms("gyro-quantized") > rms("encoder-quantized"),
            )
        )
    if "deadzone" in have:
        o = results["deadzone"].outcome
        claims.append(
            Claim(
                "with the dead zone the torques saturate (Fig. 6.6d)",
                f"requested torque beyond what the servos deliver in {100 * o.saturation:.1f} % of "
                f"the samples; peak delivered {max(o.peak_torque):.3f} N·m",
                o.saturation > 0.0,
            )
        )
    if "bar-friction" in have:
        growth = friction_growth_rate()
        claims.append(
            Claim(
                "reason (linearised loop): the hand-bar friction makes the DLQR 10 ms loop "
                "unstable",
                "with 0.3 N·m·s/rad the closed loop's largest pole has modulus "
                f"{math.exp(growth * 0.01):.4f} (growth {growth:.1f} 1/s, time constant "
                f"{1000 / growth:.0f} ms); without friction "
                f"{math.exp(friction_growth_rate(0.0) * 0.01):.4f}",
                growth > 0,
            )
        )
        o = results["bar-friction"].outcome
        claims.append(
            Claim(
                "with hand-bar friction it destabilises in less than 6 s (Fig. 6.7)",
                o.reason,
                (not o.balanced) and o.fell_at is not None and o.fell_at < 6.0,
            )
        )
    return rows, claims


def friction_growth_rate(friction: float = 0.3, ts: float = 0.01) -> float:
    """Growth rate (1/s) of the slowest-decaying mode of the DLQR loop with hand-bar friction.

    The DLQR of ``dlqr-10ms`` (designed without friction) closed around the controller model
    linearised *with* viscous friction ``friction`` at the hands: ``ln|z|max / ts``. Positive
    means the loop is unstable: the explanation of Fig. 6.7.
    """
    robot = load_chain_robot("gymnast")
    ctrl = dlqr_controller(robot, ts=ts)
    params = dataclasses.replace(
        robot.view("controller"), friction=np.r_[friction, np.zeros(robot.n - 1)]
    )
    d = linearize(PlanarChain(params)).discretize(ts)
    z = np.linalg.eigvals(d.A - d.B @ ctrl.K)
    return float(np.log(np.abs(z).max()) / ts)


def _tv(res: SimResult) -> float:
    u = res.trajectory.u
    return float(np.abs(np.diff(u, axis=0)).sum()) if len(u) > 1 else 0.0


def _x0_text(rows: list[Row]) -> str:
    starts = {r.scenario.x0 for r in rows}
    if len(starts) != 1:
        return "Initial states differ between the rows (see each scenario's x0)."
    x0 = starts.pop()
    return (
        f"Initial state x0 = [q1 − π/2, q2, q3, q̇1, q̇2, q̇3] = "
        f"[{', '.join(f'{v:g}' for v in x0)}] (rad, rad/s)."
    )


def _yes(b: bool) -> str:
    return "balances" if b else "fails"


def report_markdown(rows: list[Row], claims: list[Claim], plots: Mapping[str, str]) -> str:
    """The report as Markdown; ``plots`` maps scenario names to image file names."""
    n_ok = sum(r.agrees for r in rows)
    lines = [
        "# Chapter 6 reproduced: the handstand controllers in simulation",
        "",
        f"{n_ok} of {len(rows)} scenarios agree with the thesis on whether the gymnast stays up.",
        f"{_x0_text(rows)} A fall: the CoG more than 30° from the vertical, a joint past its "
        "limit (§4.1), or a non-finite state.",
        "",
        "| scenario | figure | setup | thesis | ours | agrees | notes |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        sc, o = r.scenario, r.result.outcome
        lines.append(
            f"| {sc.name} | {sc.figure} | {sc.title} | {_yes(sc.thesis_balanced)}: "
            f"{sc.thesis_outcome} | {_yes(o.balanced)} | {'yes' if r.agrees else '**no**'} "
            f"| {r.note} |"
        )
    lines += [
        "",
        "## The thesis's comparative statements",
        "",
        "| statement | ours | holds |",
        "|---|---|---|",
    ]
    for c in claims:
        lines.append(f"| {c.text} | {c.ours} | {'yes' if c.holds else '**no**'} |")
    lines += [
        "",
        "## Numbers",
        "",
        "| scenario | peak torque (N·m) | RMS torque (N·m) | final error (rad) | saturated |",
        "|---|---|---|---|---|",
    ]
    for r in rows:
        o = r.result.outcome
        lines.append(
            f"| {r.scenario.name} | {', '.join(f'{v:.3f}' for v in o.peak_torque)} | "
            f"{', '.join(f'{v:.3f}' for v in o.rms_torque)} | {o.final_error:.4f} | "
            f"{100 * o.saturation:.1f} % |"
        )
    lines += ["", "## Plots", ""]
    for r in rows:
        if r.scenario.name in plots:
            lines += [
                f"### {r.scenario.name} (Fig. {r.scenario.figure})",
                "",
                f"![{r.scenario.name}]({plots[r.scenario.name]})",
                "",
            ]
    return "\n".join(lines) + "\n"


def report_html(rows: list[Row], claims: list[Claim], plots: Mapping[str, str]) -> str:
    """The same page as self-contained HTML (images linked by file name)."""
    e = html.escape
    n_ok = sum(r.agrees for r in rows)
    parts = [
        "<!DOCTYPE html><html><head><meta charset='utf-8'>",
        "<title>bioloid: chapter 6 reproduced</title><style>",
        "body{font-family:sans-serif;max-width:1100px;margin:2em auto;color:#222}",
        "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;padding:4px 8px;"
        "vertical-align:top;font-size:14px}th{background:#eee}.no{color:#b00;font-weight:bold}"
        ".yes{color:#070}img{max-width:100%}",
        "</style></head><body>",
        "<h1>Chapter 6 reproduced: the handstand controllers in simulation</h1>",
        f"<p>{n_ok} of {len(rows)} scenarios agree with the thesis on whether the gymnast stays "
        f"up. {e(_x0_text(rows))} A fall: the CoG more than 30° from the vertical, a joint past "
        "its limit (§4.1), or a non-finite state.</p>",
        "<table><tr><th>scenario</th><th>figure</th><th>setup</th><th>thesis</th><th>ours</th>"
        "<th>agrees</th><th>notes</th></tr>",
    ]
    for r in rows:
        sc, o = r.scenario, r.result.outcome
        cls = "yes" if r.agrees else "no"
        parts.append(
            f"<tr><td>{e(sc.name)}</td><td>{e(sc.figure)}</td><td>{e(sc.title)}</td>"
            f"<td>{_yes(sc.thesis_balanced)}: {e(sc.thesis_outcome)}</td>"
            f"<td>{_yes(o.balanced)}</td>"
            f"<td class='{cls}'>{'yes' if r.agrees else 'no'}</td><td>{e(r.note)}</td></tr>"
        )
    parts.append(
        "</table><h2>The thesis's comparative statements</h2><table>"
        "<tr><th>statement</th><th>ours</th><th>holds</th></tr>"
    )
    for c in claims:
        cls = "yes" if c.holds else "no"
        parts.append(
            f"<tr><td>{e(c.text)}</td><td>{e(c.ours)}</td>"
            f"<td class='{cls}'>{'yes' if c.holds else 'no'}</td></tr>"
        )
    parts.append(
        "</table><h2>Numbers</h2><table><tr><th>scenario</th><th>peak torque (N·m)</th>"
        "<th>RMS torque (N·m)</th><th>final error (rad)</th><th>saturated</th></tr>"
    )
    for r in rows:
        o = r.result.outcome
        parts.append(
            f"<tr><td>{e(r.scenario.name)}</td><td>{', '.join(f'{v:.3f}' for v in o.peak_torque)}"
            f"</td><td>{', '.join(f'{v:.3f}' for v in o.rms_torque)}</td>"
            f"<td>{o.final_error:.4f}</td><td>{100 * o.saturation:.1f} %</td></tr>"
        )
    parts.append("</table><h2>Plots</h2>")
    for r in rows:
        if r.scenario.name in plots:
            parts.append(
                f"<h3>{e(r.scenario.name)} (Fig. {e(r.scenario.figure)})</h3>"
                f"<img src='{e(plots[r.scenario.name])}' alt='{e(r.scenario.name)}'>"
            )
    parts.append("</body></html>")
    return "\n".join(parts) + "\n"
