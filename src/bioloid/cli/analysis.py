"""``bioloid linearize`` and ``bioloid lqr``: the linear model and its regulators."""

from __future__ import annotations

from typing import Any

import numpy as np
import typer

from bioloid.cli.common import console, emit_json, to_jsonable
from bioloid.control.lqr import dlqr, lqr
from bioloid.dynamics import LinearModel, PlanarChain, linearize
from bioloid.dynamics.linear import check_analysis_size
from bioloid.errors import InputError
from bioloid.robots import load_chain_robot


def _model(robot: str, view: str) -> LinearModel:
    if view not in ("controller", "real"):
        raise InputError(f"--view {view!r}: expected 'controller' or 'real'")
    r = load_chain_robot(robot)
    check_analysis_size(r.n, f"robot {robot}")
    return linearize(PlanarChain(r.view("real" if view == "real" else "controller")))


def _fmt(m: np.ndarray) -> str:
    return np.array2string(np.asarray(m), precision=4, suppress_small=True, max_line_width=120)


def linearize_cmd(
    robot: str = typer.Argument("gymnast", help="gymnast or the path of a chain TOML file"),
    ts: float | None = typer.Option(
        None, "--ts", help="Also give the ZOH model at this sample time (s)."
    ),
    view: str = typer.Option(
        "controller", "--view", help="controller (Table 5.1) or real (CoG offsets)."
    ),
    json_out: bool = typer.Option(False, "--json", help="Print JSON."),
) -> None:
    """Linearise about the handstand: A, B, poles (eqs. 5.27-5.28), ZOH model (5.36).

    Example: bioloid linearize gymnast --ts 0.01 --json
    """
    lm = _model(robot, view)
    out: dict[str, Any] = {
        "A": lm.A,
        "B": lm.B,
        "poles": lm.poles(),
        "reachability_rank": lm.reachability_rank(),
        "observability_rank": lm.observability_rank(),
        "state": ["q1 - q1*"]
        + [f"q{i + 1}" for i in range(1, lm.n_states // 2)]
        + [f"qd{i + 1}" for i in range(lm.n_states // 2)],
    }
    if ts is not None:
        d = lm.discretize(ts)
        out.update(
            Ad=d.A,
            Bd=d.B,
            ts=ts,
            reachability_rank=d.reachability_rank(),
            observability_rank=d.observability_rank(),
        )
    if json_out:
        emit_json(out)
        return
    console.print(f"A =\n{_fmt(lm.A)}\nB =\n{_fmt(lm.B)}")
    console.print(
        f"poles = {_fmt(lm.poles().real if np.allclose(lm.poles().imag, 0) else lm.poles())}"
    )
    if ts is not None:
        console.print(f"Ad (Ts = {ts} s) =\n{_fmt(out['Ad'])}\nBd =\n{_fmt(out['Bd'])}")
    console.print(
        f"reachability rank {out['reachability_rank']}, "
        f"observability rank {out['observability_rank']}"
    )


def lqr_cmd(
    robot: str = typer.Argument("gymnast", help="gymnast or the path of a chain TOML file"),
    ts: float | None = typer.Option(
        None, "--ts", help="Design a DLQR on the ZOH model at this sample time (s)."
    ),
    q: float = typer.Option(1.0, "--q", help="State weight: Q = q·I."),
    r: float = typer.Option(1.0, "--r", help="Input weight: R = r·I."),
    view: str = typer.Option("controller", "--view", help="controller (Table 5.1) or real."),
    json_out: bool = typer.Option(False, "--json", help="Print JSON."),
) -> None:
    """LQR (eq. 6.5) or DLQR (eqs. 6.8-6.9) gains for u = −K·x in the thesis's state order.

    Example: bioloid lqr gymnast --ts 0.01 --q 100 --r 1 --json
    """
    lm = _model(robot, view)
    if ts is None:
        res = lqr(lm.A, lm.B, q, r)
    else:
        d = lm.discretize(ts)
        res = dlqr(d.A, d.B, q, r, ts=ts)
    out = {
        "K": res.K,
        "closed_loop_poles": res.closed_loop_poles,
        "S": res.S,
        "ts": ts,
        "Q": q,
        "R": r,
    }
    if json_out:
        emit_json(out)
        return
    kind = "LQR" if ts is None else f"DLQR (Ts = {ts} s)"
    console.print(f"{kind}, Q = {q}·I, R = {r}·I, u = −K·x\nK =\n{_fmt(res.K)}")
    console.print(f"closed-loop poles = {to_jsonable(res.closed_loop_poles)}")


def register(app: typer.Typer) -> None:
    """Add ``linearize`` and ``lqr`` to the root app."""
    app.command("linearize")(linearize_cmd)
    app.command("lqr")(lqr_cmd)
