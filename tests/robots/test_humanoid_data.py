"""The humanoid's data checked against physics and the kit: mass properties, ids, zeros."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from numpy.testing import assert_allclose

from bioloid.errors import InputError, ModelError
from bioloid.robots import load_humanoid
from bioloid.robots.humanoid_mjcf import _excluded_pairs, forward_kinematics, humanoid_mjcf
from bioloid.units import RAD_PER_TICK

ROBOT = load_humanoid()
KIT_IDS = {
    "shoulder": (1, 2),
    "upper_arm": (3, 4),
    "lower_arm": (5, 6),
    "groin": (7, 8),
    "hip": (9, 10),
    "upper_leg": (11, 12),
    "lower_leg": (13, 14),
    "ankle": (15, 16),
    "foot": (17, 18),
}


def box_inertia(mass: float, size: np.ndarray) -> np.ndarray:
    x, y, z = size
    return mass / 12.0 * np.array([y * y + z * z, x * x + z * z, x * x + y * y])


@pytest.mark.parametrize("block", [b.name for b in ROBOT.blocks])
def test_tensor_is_physical_and_near_its_box(block: str) -> None:
    b = ROBOT.block(block)
    t = b.inertia
    assert_allclose(t, t.T, atol=0)
    eig = np.linalg.eigvalsh(t)
    assert eig.min() > 0
    assert eig[0] + eig[1] >= eig[2]  # triangle inequality of the principal moments
    box = box_inertia(b.mass, b.box)
    ratio = np.trace(t) / box.sum()
    assert 1 / 3 <= ratio <= 3, f"{block}: trace {np.trace(t):.3g} vs box {box.sum():.3g}"
    # read as printed ("g·cm²", 100 times larger) no block is within a factor of 10 of its box
    assert 100 * ratio > 10


def test_the_tensors_are_appendix_c_in_g_mm2() -> None:
    # Table C.4: torso 1043443.0 "g·cm²" → 1.043443e-3 kg·m² (1 g·mm² = 1e-9 kg·m²)
    assert ROBOT.block("torso").inertia[0, 0] == pytest.approx(1043443.0e-9)
    assert ROBOT.block("right_lower_leg").inertia[1, 1] == pytest.approx(13525.4e-9)
    assert ROBOT.block("left_ankle").inertia[1, 1] == pytest.approx(59738.1e-9)
    # the foot (C.10 repeats the lower leg's tensor) is the box of its mass and size
    foot = ROBOT.block("left_foot")
    assert_allclose(np.diag(foot.inertia), box_inertia(foot.mass, foot.box), rtol=1e-5)


def test_kit_ids_sides_and_mirrors() -> None:
    assert ROBOT.servo_ids == list(range(1, 19))
    for part, (right, left) in KIT_IDS.items():
        r, lf = ROBOT.by_id(right), ROBOT.by_id(left)
        assert (r.name, lf.name) == (f"right_{part}", f"left_{part}")
        assert r.position[2] == -lf.position[2] and r.position[2] >= 0
        # mirrored servos: the same sign for a joint about x or y, opposite about z
        assert r.axis == lf.axis
        assert r.direction == (lf.direction if r.axis != (0.0, 0.0, 1.0) else -lf.direction)
        assert r.zero == -lf.zero


def test_ticks_and_joint_angles() -> None:
    ticks = np.array(ROBOT.ready_ticks, dtype=float)
    assert_allclose(ROBOT.q_to_ticks(ROBOT.ticks_to_q(ticks)), ticks, atol=1e-9)
    q = ROBOT.ticks_to_q(np.full(18, 612.0))
    # 100 ticks from the centre: the servo turned 100·300/1023°, about its zero and direction
    expect = ROBOT.directions * (100 * RAD_PER_TICK - ROBOT.zeros)
    assert_allclose(q, expect)
    with pytest.raises(InputError, match=r"0\.\.1023"):
        ROBOT.ticks_to_q(np.full(18, 1024.0))
    with pytest.raises(InputError, match="18 finite ticks"):
        ROBOT.ticks_to_q(np.zeros(17))


def test_ready_pose_is_a_symmetric_crouch() -> None:
    q = dict(zip(ROBOT.servo_ids, ROBOT.ready_q, strict=True))
    for right, left in KIT_IDS.values():
        about_z = ROBOT.by_id(right).axis == (0.0, 0.0, 1.0)
        mirrored = q[left] if about_z else -q[left]  # the left joint seen in a mirror
        assert abs(q[right] - mirrored) <= 1.01 * RAD_PER_TICK  # within one tick
    # crouched: hips flexed, knees bent the other way, ankles flexed, each by tens of degrees
    assert math.degrees(q[11]) > 30 and math.degrees(q[13]) < -60 and math.degrees(q[15]) > 30
    # the hip yaws are at their (45°) mounting zero: the feet point forward
    assert abs(q[7]) < RAD_PER_TICK and abs(q[8]) < RAD_PER_TICK


def _stand() -> tuple[mujoco.MjModel, mujoco.MjData]:
    model = mujoco.MjModel.from_xml_string(humanoid_mjcf(ROBOT))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("stand").id)
    mujoco.mj_forward(model, data)
    return model, data


def test_ready_pose_soles_flat_at_one_height_com_over_the_feet() -> None:
    model, data = _stand()
    corners = []
    for side in ("left", "right"):
        g = model.geom(f"{side}_foot_sole").id
        rot = data.geom_xmat[g].reshape(3, 3)
        normal = rot[:, 1]  # the sole's up (the data frame's y)
        assert math.degrees(math.acos(min(1.0, normal[2]))) < 1.0
        half = model.geom_size[g]
        for sx in (-1, 1):
            for sz in (-1, 1):
                corners.append(data.geom_xpos[g] + rot @ (half * np.array([sx, -1.0, sz])))
    c = np.array(corners)
    assert np.ptp(c[:, 2]) < 1e-3  # both soles' undersides at the same height
    # the CoM's ground projection inside the support polygon (convex hull of the 8 corners)
    com = data.subtree_com[model.body("torso").id][:2]
    hull = c[:, :2]
    lo, hi = hull.min(axis=0), hull.max(axis=0)
    assert np.all(com > lo + 0.01) and np.all(com < hi - 0.01)
    # and the two feet side by side, pointing forward (world +x)
    for side in ("left", "right"):
        fwd = data.xmat[model.body(f"{side}_foot").id].reshape(3, 3)[:, 0]
        assert fwd[0] > math.cos(math.radians(2.0))


def test_own_forward_kinematics_equals_mujoco() -> None:
    model, data = _stand()
    pose = forward_kinematics(ROBOT, ROBOT.ready_q)
    torso = model.body("torso").id
    r0, p0 = data.xmat[torso].reshape(3, 3), data.xpos[torso]
    for b in ROBOT.blocks:
        i = model.body(b.name).id
        assert_allclose(data.xpos[i], p0 + r0 @ pose.origin[b.name], atol=1e-12)
        assert_allclose(data.xmat[i].reshape(3, 3), r0 @ pose.rotation[b.name], atol=1e-12)


def test_neighbours_do_not_collide_the_rest_do() -> None:
    pairs = set(_excluded_pairs(ROBOT))
    assert ("torso", "left_shoulder") in pairs and ("torso", "left_upper_arm") in pairs
    assert ("left_upper_leg", "left_ankle") in pairs
    names = {tuple(sorted(p)) for p in pairs}
    assert ("left_lower_arm", "torso") not in names
    assert ("left_foot", "right_foot") not in names
    assert ("left_foot", "left_lower_leg") in names
    assert ("left_foot", "left_upper_leg") not in names
    _, data = _stand()
    assert data.ncon == 0  # nothing touches in the ready pose (the soles are 0 over the floor)


def test_bad_humanoid_data_is_named(tmp_path: pytest.TempPathFactory) -> None:
    from importlib import resources

    text = resources.files("bioloid.robots").joinpath("data/humanoid.toml").read_text("utf-8")
    bad = text.replace("direction = -1", "direction = 2", 1)
    path = tmp_path / "h.toml"  # type: ignore[operator]
    path.write_text(bad)
    with pytest.raises(ModelError, match="direction must be 1 or -1, got 2"):
        load_humanoid(str(path))
    path.write_text(text.replace("ticks = [235,", "ticks = [1235,"))
    with pytest.raises(ModelError, match=r"ready_pose\]: ticks must be 18 integers"):
        load_humanoid(str(path))


def test_joint_ranges_are_the_servos_300_degrees_in_mjcf_and_urdf() -> None:
    from bioloid.robots.urdf import humanoid_urdf

    mj = mujoco.MjModel.from_xml_string(humanoid_mjcf(ROBOT))
    ur = mujoco.MjModel.from_xml_string(humanoid_urdf(ROBOT))
    q_lo = ROBOT.ticks_to_q(np.zeros(18))  # every servo at tick 0, then at tick 1023
    q_hi = ROBOT.ticks_to_q(np.full(18, 1023.0))
    for k, b in enumerate(ROBOT.servo_blocks):
        rng = mj.joint(b.name).range
        assert_allclose(ur.joint(b.name).range, rng, atol=1e-12)
        assert_allclose(rng, sorted([q_lo[k], q_hi[k]]), atol=1e-12)
    # the hip yaw's 45° mounting shifts its range: 105° one way, 195° the other
    assert_allclose(np.degrees(mj.joint("right_groin").range), [-194.85, 105.15], atol=0.01)


def test_the_kits_arm_and_hip_reach() -> None:
    """The arm of the kit (robot-data.md, "Arms and hips"): 67.5 mm from the upper-arm servo's
    axis to the elbow's, and the hips fold to 140° with the knees at 150° (the thesis's hip
    servos reach 150°, §4.1) without the thighs or shins meeting the torso."""
    robot = load_humanoid()
    for side in ("left", "right"):
        upper, lower = robot.block(f"{side}_upper_arm"), robot.block(f"{side}_lower_arm")
        assert np.linalg.norm(lower.position - upper.position) == pytest.approx(0.0675)
    model = mujoco.MjModel.from_xml_string(humanoid_mjcf(robot, timestep=0.001))
    data = mujoco.MjData(model)
    data.qpos[2] = 1.0  # in the air: only self-contacts
    fold = {"upper_leg": 140.0, "lower_leg": -150.0, "ankle": 70.0}
    for side in ("left", "right"):
        for part, deg in fold.items():
            data.joint(f"{side}_{part}").qpos[0] = math.radians(deg)
    mujoco.mj_forward(model, data)
    torso = model.body("torso").id
    legs = {model.body(f"{s}_{p}").id for s in ("left", "right") for p in fold}
    pairs = {
        frozenset((int(model.geom_bodyid[c.geom1]), int(model.geom_bodyid[c.geom2])))
        for c in data.contact[: data.ncon]
    }
    assert not [p for p in pairs if torso in p and p & legs]
