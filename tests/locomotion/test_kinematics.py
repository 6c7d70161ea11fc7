"""The leg's closed-form kinematics: IK∘FK round trips, and FK against MuJoCo's."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from numpy.testing import assert_allclose

from bioloid.errors import InputError
from bioloid.locomotion.kinematics import FootPose, LegKinematics, Legs
from bioloid.locomotion.params import GaitParams
from bioloid.robots import load_humanoid
from bioloid.robots.humanoid_mjcf import forward_kinematics, hinge_order, humanoid_mjcf
from bioloid.robots.mjcf import FRAME_QUAT

ROBOT = load_humanoid()
LEGS = Legs.of(ROBOT)
SIDES = ("left", "right")


def random_q(leg: LegKinematics, rng: np.random.Generator, n: int) -> np.ndarray:
    """Joint angles on the IK's branch: |yaw| < 90°, |rolls| < 90°, knee bent forward."""
    lo = np.array([-1.4, -1.2, -2.0, -2.5, -2.0, -1.2])
    hi = np.array([1.4, 1.2, 2.0, leg.straight_knee - 0.05, 2.0, 1.2])
    return rng.uniform(lo, hi, size=(n, 6))


@pytest.mark.parametrize("side", SIDES)
def test_ik_inverts_fk_on_random_poses(side: str) -> None:
    leg = LEGS.leg(side)  # type: ignore[arg-type]
    rng = np.random.default_rng(28)
    for q in random_q(leg, rng, 500):
        pose = leg.forward(q)
        q_ik = leg.inverse(pose, check_limits=False)
        assert_allclose(q_ik, q, atol=1e-9)
        back = leg.forward(q_ik)
        assert_allclose(back.position, pose.position, atol=1e-12)
        assert_allclose(back.rotation, pose.rotation, atol=1e-12)


@pytest.mark.parametrize("side", SIDES)
def test_fk_inverts_ik_on_walking_poses(side: str) -> None:
    """Targets (not angles) drawn at random in the walking range are met exactly."""
    leg = LEGS.leg(side)  # type: ignore[arg-type]
    rng = np.random.default_rng(1)
    y0 = (0.036 - 0.033) * (1 if side == "left" else -1)
    for _ in range(300):
        p = [rng.uniform(-0.03, 0.07), y0 + rng.uniform(-0.02, 0.02), -rng.uniform(0.12, 0.16)]
        yaw, pitch, roll = rng.uniform(-0.4, 0.4), rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2)
        pose = FootPose.from_rpy(p, yaw=yaw, pitch=pitch, roll=roll)
        q = leg.inverse(pose)
        got = leg.forward(q)
        assert_allclose(got.position, p, atol=1e-12)
        assert_allclose(got.rpy, (roll, pitch, yaw), atol=1e-12)
        assert q[3] < leg.straight_knee  # the forward-bent branch


def test_leg_geometry_is_the_robot_data() -> None:
    left, right = LEGS.left, LEGS.right
    assert left.servo_ids == (8, 10, 12, 14, 16, 18)
    assert right.servo_ids == (7, 9, 11, 13, 15, 17)
    # Table 4.3: thigh (1,-115.5) -> (-14,-191), shank -> (1,-266.5) mm
    assert left.thigh_length == pytest.approx(math.hypot(0.015, 0.0755), abs=1e-15)
    assert left.reach[1] == pytest.approx(2 * math.hypot(0.015, 0.0755), abs=1e-15)
    assert math.degrees(left.straight_knee) == pytest.approx(
        -2 * math.degrees(math.atan2(15, 75.5))
    )
    assert_allclose(left.hip_origin, [-0.016, 0.033, -0.1155], atol=1e-15)
    assert_allclose(right.hip_origin, [-0.016, -0.033, -0.1155], atol=1e-15)
    # q = 0: the sole 151 + 32 mm below the hip origin, 17 mm ahead of it, flat
    for leg in (left, right):
        pose = leg.forward(np.zeros(6))
        assert_allclose(pose.position, [0.017, 0.0, -0.183], atol=1e-15)
        assert_allclose(pose.rotation, np.eye(3), atol=1e-15)
        # q = 0 is on the other knee branch (the knee 22.5° behind the straight leg)
        assert_allclose(leg.inverse(pose, knee="backward"), np.zeros(6), atol=1e-12)
    # the hip yaws' ranges carry the kit's ±45° mounting (docs/humanoid.md: 105° / 195°)
    assert_allclose(np.degrees(left.limits[0]), [-105, 195], atol=0.2)
    assert_allclose(np.degrees(right.limits[0]), [-195, 105], atol=0.2)


def test_fk_matches_the_robot_data_fk_in_the_ready_pose() -> None:
    q = ROBOT.ready_q
    pose = forward_kinematics(ROBOT, q)
    c = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
    for side in SIDES:
        leg = LEGS.leg(side)  # type: ignore[arg-type]
        qs = q[[ROBOT.servo_ids.index(i) for i in leg.servo_ids]]
        frames = leg.block_frames(qs)
        for name, (rot, org) in frames.items():
            assert_allclose(org, c @ pose.origin[name], atol=1e-15)
            assert_allclose(rot, c @ pose.rotation[name] @ c.T, atol=1e-15)


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_string(humanoid_mjcf(ROBOT))


def test_fk_matches_mujoco(model: mujoco.MjModel) -> None:
    """Set qpos, mj_kinematics, compare the foot body and its sole box (1e-6 m, and closer)."""
    data = mujoco.MjData(model)
    rng = np.random.default_rng(5)
    order = hinge_order(ROBOT)
    torso = model.body("torso").id
    c = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
    half = ROBOT.sole.thickness / 2
    worst = 0.0
    for trial in range(40):
        q = np.zeros(18)
        for leg in (LEGS.left, LEGS.right):
            qs = random_q(leg, rng, 1)[0]
            for sid, v in zip(leg.servo_ids, qs, strict=True):
                q[ROBOT.servo_ids.index(sid)] = v
        # the torso anywhere: the comparison is in the torso's frame
        axis = rng.normal(size=3)
        quat = np.zeros(4)
        mujoco.mju_axisAngle2Quat(quat, axis / np.linalg.norm(axis), rng.uniform(0, math.pi))
        data.qpos[:3] = rng.normal(size=3) if trial else 0.0
        data.qpos[3:7] = quat if trial else FRAME_QUAT
        data.qpos[7:] = q[order]
        mujoco.mj_kinematics(model, data)
        r_t = data.xmat[torso].reshape(3, 3)
        x_t = data.xpos[torso]
        for side in SIDES:
            leg = LEGS.leg(side)  # type: ignore[arg-type]
            qs = q[[ROBOT.servo_ids.index(i) for i in leg.servo_ids]]
            pose = leg.forward(qs)
            foot = model.body(f"{side}_foot").id
            r_mj = c @ r_t.T @ data.xmat[foot].reshape(3, 3) @ c.T
            o_mj = c @ r_t.T @ (data.xpos[foot] - x_t)
            geom = model.geom(f"{side}_foot_sole").id
            g_mj = c @ r_t.T @ (data.geom_xpos[geom] - x_t)
            sole_mj = g_mj - r_mj @ np.array([0.0, 0.0, half]) - leg.hip_origin
            frames = leg.block_frames(qs)
            assert_allclose(r_mj, pose.rotation, atol=1e-9)
            assert_allclose(o_mj, frames[f"{side}_foot"][1], atol=1e-6)
            assert_allclose(sole_mj, pose.position, atol=1e-6)
            worst = max(worst, float(np.abs(sole_mj - pose.position).max()))
    assert worst < 1e-9  # in fact to rounding


def test_unreachable_and_bad_poses_say_why() -> None:
    leg = LEGS.left
    with pytest.raises(
        InputError, match=r"out of reach: the ankle is 0\.2\d+ m .* reaches 0\.0000\.\.0\.1540 m"
    ):
        leg.inverse(FootPose.from_rpy([0.0, 0.0, -0.30]))
    with pytest.raises(InputError, match=r"left \w+ would be .*, outside its servo.s range"):
        leg.inverse(FootPose.from_rpy([0.0, 0.0, -0.01]))  # folded up through the torso
    with pytest.raises(InputError, match="6 finite joint angles"):
        leg.forward([0.0] * 5)
    with pytest.raises(InputError, match="foot position must be 3 finite"):
        FootPose.from_rpy([0.0, math.nan, 0.0])
    with pytest.raises(InputError, match="side must be"):
        LegKinematics("middle")  # type: ignore[arg-type]
    with pytest.raises(InputError, match="knee must be"):
        leg.inverse(FootPose.from_rpy([0.0, 0.0, -0.15]), knee="sideways")  # type: ignore[arg-type]


def test_joint_vector_puts_legs_by_servo_id() -> None:
    base = np.arange(18.0)
    out = LEGS.joint_vector(base, np.full(6, -1.0), np.full(6, -2.0))
    for sid in range(1, 19):
        want = (
            -1.0 if sid in LEGS.left.servo_ids else -2.0 if sid in LEGS.right.servo_ids else sid - 1
        )
        assert out[sid - 1] == want
    assert base[7] == 7.0  # the input is not changed


def test_default_com_height_is_the_robot_data_com() -> None:
    """The LIPM's z_c: the 19 blocks' CoM above the soles in the nominal stance (2 mm)."""
    p = GaitParams()
    q = ROBOT.ready_q.copy()
    feet = {}
    for side, sign in (("left", 1.0), ("right", -1.0)):
        leg = LEGS.leg(side)  # type: ignore[arg-type]
        target = np.array([0.0, sign * p.foot_separation / 2, 0.0]) - leg.hip_origin
        target[0], target[2] = 0.0, -p.hip_height
        feet[side] = leg.inverse(FootPose.from_rpy(target))
    q = LEGS.joint_vector(q, feet["left"], feet["right"])
    pose = forward_kinematics(ROBOT, q)
    c = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
    com = sum(
        b.mass * (pose.origin[b.name] + pose.rotation[b.name] @ (b.com - b.position))
        for b in ROBOT.blocks
    )
    com_b = c @ (com / ROBOT.total_mass)
    sole_z = LEGS.left.hip_origin[2] - p.hip_height
    assert com_b[2] - sole_z == pytest.approx(p.com_height, abs=0.002)


def test_hip_yaw_ticks_carry_the_kits_45_degree_mounting() -> None:
    """The IK's hip yaw is the joint angle; the ticks add the groins' ±45° zeros."""
    from bioloid.units import RAD_PER_TICK

    leg = LEGS.left
    flat = leg.inverse(FootPose.from_rpy([0.0, 0.003, -0.16]))
    turned = leg.inverse(FootPose.from_rpy([0.0, 0.003, -0.16], yaw=math.radians(10)))
    assert flat[0] == pytest.approx(0.0, abs=1e-12)
    assert turned[0] == pytest.approx(math.radians(10), abs=1e-12)  # sole flat: yaw = foot's
    base = np.zeros(18)
    t_flat = ROBOT.q_to_ticks(LEGS.joint_vector(base, flat, np.zeros(6)))
    t_turn = ROBOT.q_to_ticks(LEGS.joint_vector(base, turned, np.zeros(6)))
    step = math.radians(45) / RAD_PER_TICK
    assert t_flat[7] == pytest.approx(512 + step, abs=1e-9)  # id 8, zero +45°
    assert t_flat[6] == pytest.approx(512 - step, abs=1e-9)  # id 7, zero −45°
    # servo 8 turns against the joint (direction −1): 10° of yaw is 34.1 ticks down
    assert t_turn[7] - t_flat[7] == pytest.approx(-math.radians(10) / RAD_PER_TICK, abs=1e-9)
