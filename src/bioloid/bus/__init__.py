"""The Dynamixel bus: the :class:`Transport` seam, the :class:`Bus` client, the virtual AX-12
bus (servos, the CM-5 relay, pty/TCP server), loop-rate budgets and a fixed-rate loop."""

from __future__ import annotations

from bioloid.bus.budget import Budget, budget
from bioloid.bus.client import Bus, BusStats, ScanResult
from bioloid.bus.cm5 import CM5Client, CM5Endpoint, CM5Sample
from bioloid.bus.loop import (
    LoopReport,
    handled_signals,
    loop_statistics,
    run_cm5_stream,
    run_loop,
    run_pose_stream,
    sleep_until,
)
from bioloid.bus.server import BusServer, LinePacer
from bioloid.bus.state import EepromStore
from bioloid.bus.transport import MemoryTransport, SerialTransport, Transport
from bioloid.bus.virtual import BusDevice, DynamixelEndpoint, Reply, VirtualAX12, VirtualBus

__all__ = [
    "Budget",
    "Bus",
    "BusDevice",
    "BusServer",
    "BusStats",
    "CM5Client",
    "CM5Endpoint",
    "CM5Sample",
    "DynamixelEndpoint",
    "EepromStore",
    "LinePacer",
    "LoopReport",
    "MemoryTransport",
    "Reply",
    "ScanResult",
    "SerialTransport",
    "Transport",
    "VirtualAX12",
    "VirtualBus",
    "budget",
    "handled_signals",
    "loop_statistics",
    "run_cm5_stream",
    "run_loop",
    "run_pose_stream",
    "sleep_until",
]
