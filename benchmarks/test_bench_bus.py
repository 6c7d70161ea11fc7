"""Transactions per second over `bioloid bus serve --pty` (realtime off): the ROBOTIS SDK as
client and our client, each as a ratio to a baseline measured in the same process (the SDK's
rate for our client; our in-memory transport for both).

Run: ``.venv/bin/pytest benchmarks/test_bench_bus.py -q`` (figures in ``extra_info``).
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from bioloid.bus import Bus, DynamixelEndpoint, MemoryTransport, VirtualAX12, VirtualBus
from bioloid.servo.simple import SimpleServo

sdk = pytest.importorskip("dynamixel_sdk", reason="the ROBOTIS SDK (test extra) is not installed")

N = 100  # transactions per round


@pytest.fixture(scope="module")
def pty_path(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    path = tmp_path_factory.mktemp("bench") / "bus"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "bioloid.cli.main",
            "bus",
            "serve",
            "--robot",
            "gymnast",
            "--pty",
            str(path),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
        env=dict(os.environ, PYTHONUNBUFFERED="1"),
    )
    assert proc.stdout is not None
    line = proc.stdout.readline().strip()
    assert Path(line).is_symlink()
    yield line
    proc.terminate()
    proc.wait(10)
    proc.stdout.close()


def _rate(fn: Callable[[], object], n: int = N) -> float:
    t = time.perf_counter()
    for _ in range(n):
        fn()
    return n / (time.perf_counter() - t)


def _memory_rate() -> float:
    vb = VirtualBus([VirtualAX12(1, SimpleServo())])
    bus = Bus(MemoryTransport(DynamixelEndpoint(vb)))
    return _rate(lambda: bus.read_raw(1, "present_position"), 2 * N)


def test_bench_sdk_over_pty(benchmark: pytest.FixtureRequest, pty_path: str) -> None:
    port = sdk.PortHandler(pty_path)
    assert port.openPort()
    ph = sdk.PacketHandler(1.0)
    try:
        base = _memory_rate()

        def rounds() -> None:
            for _ in range(N):
                _, result, _ = ph.read2ByteTxRx(port, 1, 36)
                assert result == 0

        benchmark.pedantic(rounds, rounds=5, iterations=1)  # type: ignore[attr-defined]
        tps = N / benchmark.stats.stats.mean  # type: ignore[attr-defined]
        benchmark.extra_info.update(  # type: ignore[attr-defined]
            transactions_per_s=tps, memory_baseline_per_s=base, ratio_to_memory=tps / base
        )
    finally:
        port.closePort()


def test_bench_ours_over_pty(benchmark: pytest.FixtureRequest, pty_path: str) -> None:
    port = sdk.PortHandler(pty_path)
    assert port.openPort()
    ph = sdk.PacketHandler(1.0)
    sdk_tps = _rate(lambda: ph.read2ByteTxRx(port, 1, 36))
    port.closePort()
    base = _memory_rate()
    with Bus.open(pty_path) as bus:

        def rounds() -> None:
            for _ in range(N):
                bus.read_raw(1, "present_position")

        benchmark.pedantic(rounds, rounds=5, iterations=1)  # type: ignore[attr-defined]
        tps = N / benchmark.stats.stats.mean  # type: ignore[attr-defined]
        benchmark.extra_info.update(  # type: ignore[attr-defined]
            transactions_per_s=tps,
            sdk_baseline_per_s=sdk_tps,
            ratio_to_sdk=tps / sdk_tps,
            memory_baseline_per_s=base,
            ratio_to_memory=tps / base,
        )


def test_bench_ours_in_memory(benchmark: pytest.FixtureRequest) -> None:
    vb = VirtualBus([VirtualAX12(1, SimpleServo())])
    bus = Bus(MemoryTransport(DynamixelEndpoint(vb)))

    def rounds() -> None:
        for _ in range(N):
            bus.read_raw(1, "present_position")

    benchmark.pedantic(rounds, rounds=5, iterations=1)  # type: ignore[attr-defined]
    benchmark.extra_info["transactions_per_s"] = N / benchmark.stats.stats.mean  # type: ignore[attr-defined]
