"""``bioloid simulate swingup``: from hanging at rest to the handstand, then held.

Exit code 0 when the run completed, whether the handstand was reached or not (``held`` in
the JSON says). Exit 2 for bad input, 1 when no plan could be found.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import typer

from bioloid.cli.common import console, emit_json, new_table
from bioloid.errors import InputError
from bioloid.io import check_writable

#: The handstand counts as reached when the CoG is this close to the vertical (rad) with
#: every joint rate under REACH_RATE (rad/s).
REACH_ANGLE = math.radians(5.0)
REACH_RATE = 0.5


@dataclass(frozen=True)
class SwingupOutcome:
    """Summary of a swing-up run (the ``--json`` keys)."""

    reached_at: float | None
    held: bool
    peak_torque: tuple[float, ...]
    plan_duration: float
    switched_at: float | None
    reason: str
    duration: float


def _cog_angles(robot: Any, q: Any) -> Any:
    from bioloid.dynamics import PlanarChain

    chain = PlanarChain(robot.view("real", friction=False))
    cog = chain.com(q)
    return np.arctan2(cog[:, 0], cog[:, 1])


def run_swingup(
    controller: str = "robust",
    plant: str = "planar",
    hold: float = 5.0,
) -> tuple[SwingupOutcome, Any]:
    """Plan, track and balance; returns the outcome and the :class:`SimResult`."""
    from bioloid.control.swingup import swingup_controller
    from bioloid.robots import load_chain_robot
    from bioloid.simulation.actuators import ServoActuator
    from bioloid.simulation.loop import simulate
    from bioloid.simulation.plants import make_plant
    from bioloid.simulation.sensors import SensorConfig
    from bioloid.simulation.task import FALL_ANGLE
    from bioloid.studies.hangtest import plant_controller

    if plant not in ("planar", "mujoco"):
        raise InputError(f"--plant must be 'planar' or 'mujoco', got {plant!r}")
    if not (math.isfinite(hold) and hold > 0):
        raise InputError(f"--hold must be a positive number of seconds, got {hold!r}")
    robot = load_chain_robot("gymnast")
    p = make_plant(plant, robot, com="real", friction=True, h=1e-3)  # type: ignore[arg-type]
    actuator = ServoActuator(robot)
    options: dict[str, Any] = {"ts": 0.01}
    if controller == "robust":
        options["deadzone"] = 0.0  # the swing-up runs without a dead zone (issue 7)
    # `identified` is designed on the hanging experiment, run first on the same plant,
    # sensors and servos (the robot starts hanging); any other comes from the registry
    balance = plant_controller(
        controller, robot, p, sensors=SensorConfig(), actuator=actuator, **options
    )
    ctrl, plan = swingup_controller(balance, robot)
    res = simulate(
        p,
        ctrl,
        duration=plan.duration + hold,
        q0=[-math.pi / 2, 0.0, 0.0],
        actuator=actuator,
        fall_angle=math.pi,  # the run starts hanging: judged below, not by the loop
        meta={"scenario": "swingup", "controller": ctrl.name},
    )
    tr = res.trajectory
    phi = _cog_angles(robot, tr.q)
    near = (np.abs(phi) < REACH_ANGLE) & (np.abs(tr.qd).max(axis=1) < REACH_RATE)
    reached = np.flatnonzero(near)
    reached_at = float(tr.t[reached[0]]) if reached.size else None
    held = False
    if reached_at is not None and res.outcome.balanced:
        after = tr.t >= reached_at
        held = bool(np.all(np.abs(phi[after]) < FALL_ANGLE)) and bool(
            tr.t[-1] - reached_at >= min(hold, 1.0)
        )
    reason = (
        res.outcome.reason
        if not res.outcome.balanced
        else (
            f"reached the handstand at {reached_at:.2f} s and held it to {tr.t[-1]:.2f} s"
            if held
            else "did not reach the handstand"
        )
    )
    out = SwingupOutcome(
        reached_at=reached_at,
        held=held,
        peak_torque=tuple(float(v) for v in res.outcome.peak_torque),
        plan_duration=plan.duration,
        switched_at=ctrl.switched_at,
        reason=reason,
        duration=float(tr.t[-1]),
    )
    return out, res


def register(app: typer.Typer) -> None:
    """Add ``simulate swingup`` to the ``simulate`` group."""

    @app.command("swingup")
    def swingup(
        controller: str = typer.Option(
            "robust",
            "--controller",
            help="Balance controller after the swing-up (robust, dlqr, …).",
        ),
        plant: str = typer.Option("planar", "--plant", help="Plant: planar or mujoco."),
        hold: float = typer.Option(5.0, "--hold", help="Seconds to hold after the plan ends."),
        plot: str | None = typer.Option(
            None, "--plot", help="Write the run's plot (.png/.pdf/.svg)."
        ),
        video: str | None = typer.Option(None, "--video", help="Render a video (.mp4/.gif)."),
        json_out: bool = typer.Option(False, "--json", help="Print the outcome as JSON."),
    ) -> None:
        """Swing up from hanging at rest to the handstand (collocation + TVLQR), then balance.

        Exit code 0 when the run completed, whether it reached the handstand or not.

        Example: bioloid simulate swingup --plant mujoco --json --plot swingup.png
        """
        for path in (plot, video):
            if path is not None:
                check_writable(path)
        out, res = run_swingup(controller, plant, hold)
        if plot is not None:
            from bioloid.viz.trajectory_plot import plot_trajectory

            plot_trajectory(res.trajectory, plot, title=f"swing-up ({plant}): {out.reason}")
        if video is not None:
            from bioloid.viz.video import render_video

            render_video(res.trajectory, video)
        if json_out:
            emit_json(
                {
                    "reached_at": out.reached_at,
                    "held": out.held,
                    "peak_torque": list(out.peak_torque),
                    "plan_duration": out.plan_duration,
                    "switched_at": out.switched_at,
                    "reason": out.reason,
                    "duration": out.duration,
                    "plant": plant,
                    "controller": controller,
                }
            )
            return
        t = new_table(f"swing-up on the {plant} plant", ("quantity", "value"))
        t.add_row("outcome", out.reason)
        t.add_row("reached at (s)", "-" if out.reached_at is None else f"{out.reached_at:.2f}")
        t.add_row("held", str(out.held))
        t.add_row("peak torque (N·m)", ", ".join(f"{v:.3f}" for v in out.peak_torque))
        t.add_row("plan / switch (s)", f"{out.plan_duration:.2f} / {out.switched_at}")
        console.print(t)
