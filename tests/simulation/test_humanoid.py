"""The humanoid plant: 18 servo models on MuJoCo; standing, registers, starts, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bioloid.errors import InputError
from bioloid.simulation.humanoid import HumanoidPlant
from bioloid.units import RAD_PER_TICK


def support_box(plant: HumanoidPlant) -> tuple[np.ndarray, np.ndarray]:
    m, d = plant.model, plant.data
    pts = []
    for side in ("left", "right"):
        g = m.geom(f"{side}_foot_sole").id
        rot = d.geom_xmat[g].reshape(3, 3)
        for sx in (-1, 1):
            for sz in (-1, 1):
                pts.append((d.geom_xpos[g] + rot @ (m.geom_size[g] * [sx, -1, sz]))[:2])
    p = np.array(pts)
    return p.min(axis=0), p.max(axis=0)


def test_ready_pose_holds_for_10_s() -> None:
    plant = HumanoidPlant()
    tilt0, h0 = plant.torso_tilt(), plant.torso_height()
    worst = 0.0
    for _ in range(100):
        plant.step(0.1)
        worst = max(worst, abs(plant.torso_tilt() - tilt0))
        lo, hi = support_box(plant)
        com = plant.com()[:2]
        assert np.all(com > lo) and np.all(com < hi)
    assert plant.t == pytest.approx(10.0)
    assert math.degrees(worst) < 3.0
    assert plant.torso_height() > h0 - 0.005  # no more than the servos' compliance sag
    # the servos pull the load: the knees carry the most, within the 1 N·m
    tau = plant.torques()
    assert max(tau, key=lambda k: abs(tau[k])) in (13, 14)
    assert max(abs(v) for v in tau.values()) < 1.0
    # left and right mirror each other
    q = plant.q
    assert abs(q[12] - q[13]) < math.radians(0.5)  # knees (ids 13, 14) about z: equal


def knee_sag(slope_ticks: int) -> float:
    plant = HumanoidPlant()
    plant.set_compliance(slope=slope_ticks * RAD_PER_TICK)
    goal = plant.servos.goal_position.copy()
    plant.step(1.0)
    return float(abs(plant.shaft_angles()[12] - goal[12]))


def test_the_compliance_slope_acts_as_on_the_servo() -> None:
    soft, stiff = knee_sag(64), knee_sag(16)
    assert stiff < 0.6 * soft
    assert stiff > 0.0


def test_torque_limit_and_torque_off_let_it_sink() -> None:
    plant = HumanoidPlant()
    h0 = plant.torso_height()
    plant.set_torque_limit(0.1, ids=[13, 14])
    plant.step(1.0)
    assert plant.torso_height() < h0 - 0.02
    limp = HumanoidPlant()
    limp.set_torque_enabled(False)
    limp.step(1.5)
    assert limp.torso_height() < 0.6 * h0
    assert all(v == 0.0 for v in limp.torques().values())


def test_goal_positions_move_the_servos() -> None:
    plant = HumanoidPlant()
    ready = plant.present_ticks()
    plant.set_goal_ticks({1: ready[1] + 150, 2: ready[2] - 150})  # both arms forward, mirrored
    plant.step(1.0)
    now = plant.present_ticks()
    assert abs(now[1] - (ready[1] + 150)) <= 3 and abs(now[2] - (ready[2] - 150)) <= 3
    plant.set_goal_q({1: 0.0})
    plant.set_moving_speed(0.5, ids=1)
    before = plant.q[0]
    plant.step(0.2)
    # Moving Speed caps the speed: at most ~0.5 rad/s over 0.2 s
    assert abs(plant.q[0] - before) < 0.5 * 0.2 * 1.2


@pytest.mark.parametrize(("start", "facing"), [("prone", -1.0), ("supine", 1.0)])
def test_lying_starts(start: str, facing: float) -> None:
    plant = HumanoidPlant(start=start)  # type: ignore[arg-type]
    plant.step(0.5)
    fwd = plant.torso_rotation()[:, 0]  # the torso's front
    assert facing * fwd[2] > math.cos(math.radians(20.0))
    assert plant.torso_height() < 0.08
    assert float(np.abs(plant.data.qvel).max()) < 0.5  # at rest


def test_deterministic() -> None:
    a, b = HumanoidPlant(), HumanoidPlant()
    a.step(0.3)
    b.step(0.3)
    np.testing.assert_array_equal(a.data.qpos, b.data.qpos)


def test_bad_input_is_named() -> None:
    plant = HumanoidPlant()
    with pytest.raises(InputError, match="servo id 19 is not one of"):
        plant.set_goal_ticks({19: 500})
    with pytest.raises(InputError, match=r"servo 3: ticks must lie in 0\.\.1023, got 1100"):
        plant.set_goal_ticks({3: 1100})
    with pytest.raises(InputError, match="expected 18 ticks"):
        plant.set_goal_ticks([512] * 17)
    with pytest.raises(InputError, match="whole multiple of the plant step"):
        plant.step(0.0015)
    with pytest.raises(InputError, match="start must be standing, prone or supine"):
        plant.reset("sitting")  # type: ignore[arg-type]
    with pytest.raises(InputError, match="torque limit must be a fraction"):
        plant.set_torque_limit(1.5)


def test_torso_sensors_quantise_and_add_the_data_noise() -> None:
    plant = HumanoidPlant(sensor_noise=False)
    plant.step(0.5)
    r = plant.read_imu()
    g = 9.81
    # at rest: no rate; the accelerometer reads g along the torso's up (leaning ~10° forward)
    assert r.gyro_counts.tolist() == [0, 0]
    res = plant.robot.accel.resolution
    up = plant.torso_rotation().T @ np.array([0.0, 0.0, g])  # gravity's reaction, torso frame
    assert np.all(np.abs(r.accel - up) <= res / 2 + 0.02)
    assert r.accel_counts[1] == round(up[1] / res)
    # a pitch rate of 47 °/s reads 5 KRG-3 steps of 10 °/s; saturation at 278 steps
    s = plant.sensors
    rd = s.read(np.radians([0.0, 0.0, 47.0]), up)
    assert rd.gyro_counts.tolist() == [0, 5]
    assert s.read(np.radians([1e4, 0.0, -1e4]), up).gyro_counts.tolist() == [278, -278]
    noisy = HumanoidPlant(seed=3).sensors
    counts = np.array(
        [noisy.read(np.radians([0.0, 0.0, 5.0]), up).gyro_counts[1] for _ in range(4000)]
    )
    # 5 °/s plus 2 °/s noise rounds to 0 or 1 step about half the time each
    assert 0.4 < counts.mean() < 0.6


def test_a_push_makes_a_fall_that_looks_like_one() -> None:
    plant = HumanoidPlant()
    m, d = plant.model, plant.data
    torso = m.body("torso").id
    d.xfrc_applied[torso, 0] = 6.0  # 6 N forward for 0.15 s
    plant.step(0.15)
    d.xfrc_applied[torso, 0] = 0.0
    floor = m.geom("floor").id
    touched: set[str] = set()
    for _ in range(250):
        plant.step(0.01)
        for c in d.contact[: d.ncon]:
            assert c.dist > -0.005  # nothing sinks into the floor or into another block
            if floor in (c.geom1, c.geom2):
                touched.add(m.geom(c.geom2 if c.geom1 == floor else c.geom1).name)
    assert math.degrees(plant.torso_tilt()) > 60.0  # it lies on its front
    assert plant.torso_rotation()[:, 0][2] < -0.5
    # it lands on its knees and its upper body (shoulders, arms or torso), not on its soles only
    assert any("leg" in g for g in touched)
    assert any(k in g for g in touched for k in ("torso", "shoulder", "arm"))


def test_reset_restores_the_registers_in_place() -> None:
    plant = HumanoidPlant()
    bank, slope = plant.servos, plant.servos.cw_slope
    plant.set_compliance(slope=0.5)
    plant.set_torque_limit(0.3)
    plant.step(0.2)
    plant.reset("supine")
    assert plant.servos is bank and plant.servos.cw_slope is slope
    assert slope[0] == pytest.approx(32 * RAD_PER_TICK) and bank.torque_limit[0] == 1.0
    assert plant.t == 0.0 and bool(bank.torque_enabled.all())
