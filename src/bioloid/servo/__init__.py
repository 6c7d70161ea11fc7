"""AX-12 servo models behind one interface (:mod:`bioloid.servo.interface`)."""

from __future__ import annotations

from bioloid.servo.interface import ServoCommand, ServoModel, ServoState

__all__ = ["ServoCommand", "ServoModel", "ServoState"]
