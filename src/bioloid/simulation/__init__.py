"""Simulation: plants (planar chain, MuJoCo) behind one interface, sensors, actuators, the
sampled-data closed loop and trajectories: what any robot's closed loop needs. The studies
(the chapter-6 scenarios, the Monte Carlo) are in :mod:`bioloid.studies`."""

from __future__ import annotations

from bioloid.simulation.actuators import Actuator, IdealActuator, ServoActuator
from bioloid.simulation.loop import Outcome, SimResult, simulate
from bioloid.simulation.plants import MujocoPlant, PlanarPlant, Plant, make_plant
from bioloid.simulation.sensors import SensorConfig, Sensors
from bioloid.simulation.task import FALL_ANGLE, Handstand, HandstandRun, Task, TaskRun
from bioloid.simulation.trajectory import Trajectory

__all__ = [
    "FALL_ANGLE",
    "Actuator",
    "Handstand",
    "HandstandRun",
    "IdealActuator",
    "MujocoPlant",
    "Outcome",
    "PlanarPlant",
    "Plant",
    "SensorConfig",
    "Sensors",
    "ServoActuator",
    "SimResult",
    "Task",
    "TaskRun",
    "Trajectory",
    "make_plant",
    "simulate",
]
