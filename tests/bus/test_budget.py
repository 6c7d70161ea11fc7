"""Loop-rate budgets: eq. 2.1 and the Dynamixel exchanges, counted byte by byte."""

from __future__ import annotations

import pytest

from bioloid.bus import budget
from bioloid.errors import InputError
from bioloid.protocol import InstructionPacket


def test_eq_2_1_cm5_relay_19_servos_57600() -> None:
    b = budget("cm5", 57600, 19)
    assert b.bytes_per_cycle == (19 + 1) * 2
    assert b.rate == pytest.approx(144.0, rel=1e-12)


def test_cm5_without_overlap_counts_the_request() -> None:
    assert budget("cm5", 57600, 19, overlap=False).rate == pytest.approx(57600 / (42 * 10))


def test_sync_write_read_bytes_equal_the_encoded_packets() -> None:
    n = 18
    sync = InstructionPacket.sync_write(30, 2, {i: b"\x00\x02" for i in range(1, n + 1)})
    read = InstructionPacket.read(1, 36, 2)
    status_len = 6 + 2
    expected = len(sync.encode()) + n * (len(read.encode()) + status_len)
    b = budget("sync-write-read", 1_000_000, n)
    assert b.bytes_per_cycle == expected
    assert b.rate == pytest.approx(1e6 / (10 * expected))
    # the factory return delay (500 µs a servo) dominates at 1 Mbps
    d = budget("sync-write-read", 1_000_000, n, return_delay=500e-6)
    assert 1 / d.rate == pytest.approx(10 * expected / 1e6 + n * 500e-6)


def test_budget_errors_name_the_value() -> None:
    with pytest.raises(InputError, match="unknown exchange 'bulk'"):
        budget("bulk", 57600, 19)
    with pytest.raises(InputError, match="servos must be a positive integer, got 0"):
        budget("cm5", 57600, 0)


def test_fixed_rate_loop_skips_missed_slots_instead_of_bursting(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import bioloid.bus.loop as loop_mod

    class FakeTime:
        """A clock that only moves when slept on (or by a step), for a deterministic loop."""

        now = 0.0

        def monotonic(self) -> float:
            return self.now

        def sleep(self, dt: float) -> None:
            self.now += max(dt, 1e-4)

    clock = FakeTime()
    monkeypatch.setattr(loop_mod, "time", clock)

    def step(k: int) -> None:
        clock.now += 0.055 if k == 3 else 0.001  # cycle 3 stalls for 5.5 periods

    rep = loop_mod.run_loop(step, 12, rate=100)
    # cycle 3 starts at 30 ms and ends at 85 ms: slots 4..8 are skipped, cycle 4 runs at 90 ms
    assert rep.missed == 5
    assert rep.overruns == 1
    assert rep.period_p50 == pytest.approx(0.01, abs=2e-4)
    assert rep.period_p99 > 0.05  # the one 60 ms period (interpolated percentile of 11)
    assert rep.rate == pytest.approx(11 / 0.16, rel=1e-2)  # 12 starts from 0 to 160 ms
