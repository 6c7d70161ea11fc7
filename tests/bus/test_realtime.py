"""The thesis's link in real time: CM-5 relay at 57600 baud within 2 % of eq. 2.1."""

from __future__ import annotations

from collections.abc import Callable

import pytest

from bioloid import units
from bioloid.bus import CM5Client, SerialTransport, budget, run_cm5_stream, run_loop

from .conftest import Server

#: times real I/O or the wall clock: `make test` runs it alone, after the parallel pass
pytestmark = pytest.mark.serial

EQ_2_1 = 57600 / ((19 + 1) * 2 * 10)


def test_cm5_relay_loop_rate_matches_eq_2_1(serve: Callable[..., Server]) -> None:
    srv = serve("--ids", "1-19", "--mode", "cm5", "--baud", "57600", "--realtime")
    tr = SerialTransport(srv.address, 57600)
    try:
        client = CM5Client(tr, 19, baud=57600)
        first = client.transact()
        assert len(first.positions) == 19 and all(p == 0.0 for p in first.positions)
        rep = run_cm5_stream(client, 290, pipeline=2)  # ≈ 2 s
    finally:
        tr.close()
    assert EQ_2_1 == budget("cm5", 57600, 19).rate == 144.0
    # The loop's rate from its median period: robust to the scheduler stalls of a shared
    # CI machine (a 100 ms stall in 2 s would move the count/time rate by 5 %).
    assert 1.0 / rep.period_p50 == pytest.approx(EQ_2_1, rel=0.02)
    # Pacing never beats the line: every answer's 40 bytes cross it after the first request
    # was sent, so cycles / elapsed < 144 Hz however late any cycle was. (The count/time
    # ``rate`` starts at the first answer: when that one is read late on a loaded machine,
    # CI measured 144.48 Hz.)
    assert rep.cycles / rep.elapsed < EQ_2_1
    assert rep.rate >= 0.5 * EQ_2_1  # it ran continuously (stalls only cost count/time rate)


def test_cm5_positions_goal_and_telemetry(serve: Callable[..., Server]) -> None:
    srv = serve("--ids", "1-3", "--mode", "cm5")
    tr = SerialTransport(srv.address, 57600)
    try:
        c = CM5Client(tr, 3)
        c.transact()
        # torque is off at power-on: the goal is written, the shaft stays
        s = c.transact(goal=700, slot=1)
        assert s.positions == (0.0, 0.0, 0.0)
    finally:
        tr.close()
    srv2 = serve("--ids", "4", "--mode", "cm5", "--exchange", "telemetry", "--voltage", "9.6")
    tr = SerialTransport(srv2.address, 57600)
    try:
        t = CM5Client(tr, 1, exchange="telemetry").transact()
        assert t.positions == (0.0,) and t.voltage == pytest.approx(9.6) and t.temperature == 30.0
    finally:
        tr.close()


def test_dynamixel_realtime_round_trip_is_paced(serve: Callable[..., Server]) -> None:
    from bioloid.bus import Bus

    srv = serve("--ids", "1", "--baud", "57600", "--realtime")
    with Bus.open(srv.address, 57600) as bus:
        bus.write_raw(1, "return_delay_time", 0)
        rep = run_loop(lambda k: bus.read_raw(1, "present_position"), 40, rate=50)
    # READ 8 bytes out + 8 back at 57600 baud, half duplex: the floor of the round trip
    floor = units.line_time_s(16, 57600)
    assert rep.latency_p50 >= floor
    assert rep.latency_p50 < floor + 0.01
    assert rep.period_p50 == pytest.approx(0.02, rel=0.05)
    # absolute deadlines: cycle k starts no sooner than k periods after the loop's start
    assert (rep.cycles - 1) / rep.elapsed <= 50
