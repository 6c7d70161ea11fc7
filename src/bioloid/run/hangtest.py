"""The hanging experiment through the bus: the simulator's excitation, run by a
:class:`~bioloid.run.runner.HandstandRunner`, and the chain identified from its log."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Literal

from bioloid.bus import Bus
from bioloid.bus.physics import BOARD_ID
from bioloid.robots import ChainRobot
from bioloid.run.runner import HandstandRunner, RunReport
from bioloid.simulation.plants import make_plant
from bioloid.studies.hangtest import (
    ExcitationController,
    HangingExperiment,
    HangingRecord,
    excitation_record,
    hanging_x0,
)


def run_hanging_experiment_bus(
    bus: Bus,
    robot: ChainRobot,
    *,
    experiment: HangingExperiment | None = None,
    rate: float = 100.0,
    board_id: int = BOARD_ID,
    pace: bool = True,
    hands: Literal["board", "gyro"] = "board",
    hands_start: float | None = None,
    log: str | Path | None = None,
) -> tuple[RunReport, HangingRecord | None]:
    """The hanging experiment through the bus, and the chain identified from its log.

    The same :class:`~bioloid.studies.hangtest.ExcitationController` as the simulator's
    :func:`~bioloid.studies.hangtest.run_hanging_experiment` runs in a
    :class:`HandstandRunner` (the gymnast hanging: no fall angle, the joint limits kept),
    and :func:`~bioloid.studies.hangtest.excitation_record` identifies the chain from
    what the loop measured and commanded. On a lockstep virtual gymnast started at
    :func:`~bioloid.studies.hangtest.hanging_x0` this is the simulator's experiment.

    Parameters
    ----------
    bus
        The bus to the hanging gymnast.
    robot
        Nominal robot data (servo ids, sensors, the identification's kinematics).
    experiment
        The excitation (default :class:`~bioloid.studies.hangtest.HangingExperiment`
        at ``1/rate``); its ``ts`` must be ``1/rate``. The run lasts its ``duration``.
    rate, board_id, pace, hands, log
        As :class:`HandstandRunner` and :meth:`HandstandRunner.run`.
    hands_start
        ``hands="gyro"``: q1 at the first cycle (rad; default: hanging at rest with the
        joints at the excitation's centre, on the nominal data). With the gymnast's 10 °/s
        gyro the integrated q1 drifts 0.08 rad over the experiment's 10 s of swinging and
        the estimate is poor (docs/run.md); ``bioloid run hangtest`` reads the board.

    Returns
    -------
    tuple
        The run's :class:`RunReport`, and the :class:`~bioloid.studies.hangtest.
        HangingRecord` (None when the run stopped early: nothing is identified from part
        of an experiment).
    """
    exp = experiment if experiment is not None else HangingExperiment(ts=1.0 / rate)
    ctrl = ExcitationController.for_robot(exp, robot)
    start: dict[str, float] = {}  # the runner reads hands_start for "gyro" only
    if hands == "gyro":
        if hands_start is None:
            nominal = make_plant("planar", robot, com="axis")
            hands_start = float(hanging_x0(nominal, exp)[0]) + math.pi / 2
        start["hands_start"] = hands_start
    runner = HandstandRunner(
        bus,
        ctrl,
        robot,
        rate=rate,
        board_id=board_id,
        fall_angle=math.pi,
        pace=pace,
        hands=hands,
        **start,
    )
    rep = runner.run(exp.duration, log)
    if not rep.ok:
        return rep, None
    return rep, excitation_record(ctrl, robot, reason=rep.reason)
