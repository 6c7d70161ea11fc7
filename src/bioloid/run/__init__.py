"""The bus in the loop: the same controllers the simulator runs, through a Dynamixel bus
to a virtual or a real gymnast (built on :mod:`bioloid.bus`'s public API).

* :mod:`bioloid.run.runner`: :class:`HandstandRunner`, the fixed-rate loop (read, estimate,
  compute, SYNC WRITE, log) and its :class:`RunReport`;
* :mod:`bioloid.run.body`: :class:`BodyRunner`, any whole-body pose controller (the
  humanoid's walk) through the Dynamixel bus or the CM-5's pose exchange;
* :mod:`bioloid.run.hangtest`: the hanging experiment through the bus;
* :mod:`bioloid.run.virtual`: a physics-backed virtual gymnast on a virtual bus.
"""

from __future__ import annotations

from bioloid.run.body import BodyRunner, BodyRunReport, CM5Link, DynamixelLink
from bioloid.run.hangtest import run_hanging_experiment_bus
from bioloid.run.runner import (
    READ_ADDRESS,
    HandstandRunner,
    RunReport,
    loop_report,
    palindrome_order,
    read_log,
)
from bioloid.run.virtual import VirtualGymnast, virtual_gymnast

__all__ = [
    "READ_ADDRESS",
    "BodyRunReport",
    "BodyRunner",
    "CM5Link",
    "DynamixelLink",
    "HandstandRunner",
    "RunReport",
    "VirtualGymnast",
    "loop_report",
    "palindrome_order",
    "read_log",
    "run_hanging_experiment_bus",
    "virtual_gymnast",
]
