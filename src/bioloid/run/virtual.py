"""A physics-backed virtual gymnast behind virtual AX-12s and the KRG3 sensor board: what
``bioloid bus serve --physics`` serves and the runner's tests drive in lockstep."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from bioloid.bus import VirtualBus
from bioloid.bus.physics import GymnastWorld, PhysicsEndpoint
from bioloid.errors import InputError
from bioloid.robots import ChainRobot, load_chain_robot
from bioloid.servo.ax12 import JointActuator
from bioloid.simulation.plants import PlantKind, make_plant
from bioloid.studies.scenarios import DEFAULT_X0


@dataclass(frozen=True)
class VirtualGymnast:
    """A physics-backed virtual gymnast on a virtual bus (what ``bus serve --physics`` serves).

    Attributes
    ----------
    world
        The :class:`~bioloid.bus.physics.GymnastWorld` (plant, servos, sensor board).
    bus
        The :class:`~bioloid.bus.VirtualBus` holding its devices.
    period
        Lockstep: the physics time a SYNC WRITE advances (s).
    """

    world: GymnastWorld
    bus: VirtualBus
    period: float

    def endpoint(self) -> PhysicsEndpoint:
        """A byte endpoint for one connection (a pty, a socket, a memory transport)."""
        return PhysicsEndpoint(self.bus, self.world, self.period)


def virtual_gymnast(
    physics: PlantKind = "mujoco",
    clock: Literal["realtime", "lockstep"] = "lockstep",
    *,
    period: float = 0.01,
    x0: ArrayLike = DEFAULT_X0,
    deadzone: float = 0.0,
    friction: bool = False,
    voltage: float = 10.0,
    robot: ChainRobot | None = None,
) -> VirtualGymnast:
    """Build the gymnast on ``physics`` behind virtual AX-12s and the KRG3 sensor board.

    Parameters
    ----------
    physics
        ``"mujoco"`` or ``"planar"`` (the plants of :mod:`bioloid.simulation.plants`, with the
        real CoG offsets, as the chapter-6 scenarios use).
    clock
        ``"realtime"``: the physics follows the wall clock; ``"lockstep"``: it advances
        ``period`` after each SYNC WRITE.
    period
        Lockstep step (s).
    x0
        Initial state [q1 − π/2, q2, q3, q̇1, q̇2, q̇3] (default the scenarios').
    deadzone
        Servo dead zone, fraction of the 1023-unit speed range (§6.4: 0.10).
    friction
        Hand-bar viscous friction (0.3 N·m·s/rad).
    voltage
        Battery voltage the servos see (V).
    robot
        Robot data (default the gymnast).
    """
    if physics not in ("mujoco", "planar"):
        raise InputError(f"--physics {physics!r}: expected none, mujoco or planar")
    if clock not in ("realtime", "lockstep"):
        raise InputError(f"--clock {clock!r}: expected realtime or lockstep")
    if not (isinstance(period, (int, float)) and math.isfinite(period) and period > 0):
        raise InputError(f"--period {period!r}: expected a positive number of seconds")
    if not 0.0 <= deadzone < 1.0:
        raise InputError(f"--deadzone {deadzone!r}: expected a fraction in [0, 1)")
    state = np.asarray(x0, dtype=float).reshape(-1)
    robot = robot if robot is not None else load_chain_robot("gymnast")
    if state.size != 2 * robot.n or not np.all(np.isfinite(state)):
        raise InputError(f"--x0 must be {2 * robot.n} finite numbers, got {state.tolist()!r}")
    plant = make_plant(physics, robot, friction=friction)
    one = JointActuator(servos=1, deadzone=deadzone)

    def servo_torque(u: float) -> float:
        return float(one.output([u]))

    q0 = state[: robot.n].copy()
    q0[0] += math.pi / 2
    world = GymnastWorld(
        plant,
        [j.servo_ids for j in robot.joints if j.actuated],
        servo_torque,
        q0=q0,
        qd0=state[robot.n :],
        rate_step=robot.gyro_resolution,
        supply_voltage=voltage,
    )
    vbus = VirtualBus(world.devices(), clock="lockstep" if clock == "lockstep" else "wall")
    return VirtualGymnast(world, vbus, float(period))
