"""The chapter-3 experiments against a virtual AX-12 (in-memory bus, lockstep clock)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from bioloid.bus import Bus, DynamixelEndpoint, MemoryTransport, VirtualAX12, VirtualBus
from bioloid.errors import RunFailed
from bioloid.identification import estimate
from bioloid.identification.data import read_io_data
from bioloid.identification.experiments import (
    ExperimentData,
    deadzone_experiment,
    leg_mgl,
    position_safe,
    servo_id_experiment,
    torque_speed_experiment,
)
from bioloid.servo.ax12 import AX12Model, PendulumLoadedAX12
from bioloid.servo.interface import ServoModel
from bioloid.servo.parameters import TABLE_3_1, load_parameters

TS = 0.01


def lockstep(model: ServoModel) -> tuple[Bus, VirtualBus]:
    vbus = VirtualBus([VirtualAX12(1, model)], clock="lockstep")
    return Bus(MemoryTransport(DynamixelEndpoint(vbus))), vbus


@pytest.fixture(scope="module")
def servo_run() -> ExperimentData:
    bus, vbus = lockstep(AX12Model())
    return servo_id_experiment(bus, 1, duration=20.0, pace=lambda k: vbus.advance(TS))


def test_experiment_csv_identify_recovers_the_servo_tf(
    servo_run: ExperimentData, tmp_path: Path
) -> None:
    path = tmp_path / "servo.csv"
    path.write_text(servo_run.to_csv_text())
    data = read_io_data(path)  # u, y and ts from the t column
    assert data.ts == pytest.approx(TS)
    p = load_parameters()
    for structure, orders in (("bj", {"nc": 1, "nd": 1}), ("oe", {})):
        m = estimate(data.y, data.u, structure, nb=1, nf=2, nk=1, ts=data.ts, **orders)
        assert_allclose(m.F, p.tf_f, rtol=0.05)
        assert_allclose(m.B, p.tf_b, rtol=0.05)
        assert m.B[0] == 0.0


def test_servo_id_logs_the_thesis_quantities(servo_run: ExperimentData) -> None:
    d = servo_run
    assert d.t.size == 2000 and d.meta["late_fraction"] == 0.0
    # position is read in 0.293° ticks and stays inside the 300° the potentiometer reads
    ticks = d.position / (np.radians(300) / 1023)
    assert_allclose(ticks, np.round(ticks), atol=1e-9)
    assert np.max(np.abs(d.position)) < np.radians(150)
    # eq. 3.4 and the reference speed in rad/s (0.111 rpm a unit)
    assert_allclose(d.y[1:], np.diff(d.position) / TS)
    assert_allclose(d.u, d.command_units * 0.111 * 2 * np.pi / 60)
    assert set(np.unique(np.abs(d.command_units))) == {409.0}
    header = d.to_csv_text().splitlines()[0]
    assert header == "t,u,y,position,velocity_filtered,command_units"


def test_position_safe_bounds_the_expected_position() -> None:
    ref = np.ones(1000)
    out = position_safe(ref, TS, gain=2.0, limit=1.0)
    pos = np.cumsum(2.0 * out * TS)
    assert np.max(np.abs(pos)) <= 1.0 + 2.0 * TS
    assert set(np.unique(out)) == {-1.0, 1.0}


def test_deadzone_sweep_finds_the_servo_deadzone() -> None:
    bus, vbus = lockstep(AX12Model(deadzone=0.08))
    res = deadzone_experiment(bus, 1, amplitude=0.3, steps=61, pace=lambda k: vbus.advance(TS))
    step = 0.6 / 60
    assert res.width == pytest.approx(0.08, abs=step)
    assert res.lower == pytest.approx(-res.upper)
    # outside the dead zone the steady speed is the eq. 3.5 DC gain times the reference
    gain = load_parameters().tf_dc_gain * 1023 * 0.111 * 2 * np.pi / 60
    assert res.speed[0] == pytest.approx(gain * 0.3, rel=0.02)


def test_leg_load_matches_table_3_1() -> None:
    rows = np.array([r for r in TABLE_3_1 if r[2] != 0.0])
    ratio = rows[:, 2] / np.sin(np.radians(rows[:, 1]))  # eq. 3.2: T / sin(angle) = m g L_CG
    assert leg_mgl() == pytest.approx(ratio.mean(), rel=0.01)


def test_torque_speed_recovers_the_servo_slope() -> None:
    mgl = leg_mgl()
    bus, vbus = lockstep(PendulumLoadedAX12(mgl))
    res = torque_speed_experiment(bus, 1, mgl, pace=lambda k: vbus.advance(TS))
    p = load_parameters()
    # inside the 10 % dead zone the leg hangs (Table 3.1's zero rows) ...
    assert np.all(res.torque[np.abs(res.command_units) < 102] == 0.0)
    # ... above it the held torque is eq. 3.3's slope times the command
    assert res.fit is not None
    assert res.fit.slope == pytest.approx(p.torque_speed.slope, rel=0.02)
    lifted = res.command_units >= 150
    assert_allclose(res.torque[lifted], p.torque_speed.slope * res.command_units[lifted], rtol=0.02)


def test_torque_speed_without_a_load_fails() -> None:
    bus, vbus = lockstep(AX12Model())
    with pytest.raises(RunFailed, match="did not settle"):
        torque_speed_experiment(bus, 1, 0.3, commands=(200,), pace=lambda k: vbus.advance(TS))
