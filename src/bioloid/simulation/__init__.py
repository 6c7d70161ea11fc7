"""Simulation: plants (planar chain, MuJoCo) behind one interface, sensors, actuators, the
sampled-data closed loop, and the chapter-6 scenario suite."""

from __future__ import annotations

from bioloid.simulation.actuators import Actuator, IdealActuator, ServoActuator
from bioloid.simulation.loop import FALL_ANGLE, Outcome, SimResult, simulate
from bioloid.simulation.plants import MujocoPlant, PlanarPlant, Plant, make_plant
from bioloid.simulation.scenarios import SCENARIOS, Scenario, get_scenario, run_scenario
from bioloid.simulation.sensors import SensorConfig, Sensors
from bioloid.simulation.trajectory import Trajectory

__all__ = [
    "FALL_ANGLE",
    "SCENARIOS",
    "Actuator",
    "IdealActuator",
    "MujocoPlant",
    "Outcome",
    "PlanarPlant",
    "Plant",
    "Scenario",
    "SensorConfig",
    "Sensors",
    "ServoActuator",
    "SimResult",
    "Trajectory",
    "get_scenario",
    "make_plant",
    "run_scenario",
    "simulate",
]
