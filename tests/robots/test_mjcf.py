"""The MJCF models: generated from the robot data, loadable, physically the same body."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from numpy.testing import assert_allclose

from bioloid.dynamics import PlanarChain
from bioloid.errors import InputError
from bioloid.robots import load_chain_robot, load_humanoid
from bioloid.robots.mjcf import gymnast_mjcf, humanoid_mjcf, link_inertia


@pytest.fixture(scope="module")
def gymnast() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_string(gymnast_mjcf())


def _tensor(model: mujoco.MjModel, body: int) -> np.ndarray:
    r = np.zeros(9)
    mujoco.mju_quat2Mat(r, model.body_iquat[body])
    rm = r.reshape(3, 3)
    return rm @ np.diag(model.body_inertia[body]) @ rm.T


def test_gymnast_bodies_carry_the_data(gymnast: mujoco.MjModel) -> None:
    robot = load_chain_robot("gymnast")
    for i, lk in enumerate(robot.links):
        b = mujoco.mj_name2id(gymnast, mujoco.mjtObj.mjOBJ_BODY, lk.name)
        assert gymnast.body_mass[b] == pytest.approx(lk.mass, rel=1e-12)
        assert_allclose(gymnast.body_ipos[b], [lk.com_along, lk.com_across, 0.0], atol=1e-12)
        # full tensor of Table 4.2, rotated into the link frame; the planar moment is kept
        assert_allclose(_tensor(gymnast, b), link_inertia(robot, i), atol=1e-12)
        assert _tensor(gymnast, b)[2, 2] == pytest.approx(lk.inertia[2, 2], rel=1e-9)
        assert np.trace(_tensor(gymnast, b)) == pytest.approx(np.trace(lk.inertia), rel=1e-9)


def test_gymnast_joints_actuators_limits(gymnast: mujoco.MjModel) -> None:
    def jid(name: str) -> int:
        return int(mujoco.mj_name2id(gymnast, mujoco.mjtObj.mjOBJ_JOINT, name))

    assert gymnast.nq == 3 and gymnast.nu == 2
    assert not gymnast.jnt_limited[jid("hands")]
    assert_allclose(gymnast.jnt_range[jid("shoulders")], np.radians([-150, 150]))
    assert_allclose(gymnast.jnt_range[jid("hips")], np.radians([-11.7, 150]))
    assert gymnast.dof_damping[jid("hands")] == pytest.approx(0.3)
    assert gymnast.dof_damping[jid("shoulders")] == 0.0
    assert_allclose(gymnast.actuator_ctrlrange, [[-2, 2], [-2, 2]])  # two AX-12 of 1 N·m
    assert [gymnast.actuator(i).name for i in range(2)] == ["shoulders", "hips"]
    no_friction = mujoco.MjModel.from_xml_string(gymnast_mjcf(friction=False))
    assert no_friction.dof_damping.max() == 0.0
    assert mujoco.mj_name2id(gymnast, mujoco.mjtObj.mjOBJ_CAMERA, "side") >= 0


@pytest.mark.parametrize("com", ["real", "axis"])
def test_gymnast_cog_matches_planar_chain(com: str) -> None:
    robot = load_chain_robot("gymnast")
    model = mujoco.MjModel.from_xml_string(gymnast_mjcf(com=com))  # type: ignore[arg-type]
    data = mujoco.MjData(model)
    chain = PlanarChain(robot.view("real" if com == "real" else "controller"))
    for q in ([math.pi / 2, 0, 0], [0.3, -1.0, 0.7], [2.0, 0.4, -0.2]):
        data.qpos[:] = q
        mujoco.mj_forward(model, data)
        arms = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "arms")
        x, y = chain.com(np.array(q))
        # data frame (x, y) is world (x, z) in MuJoCo's z-up world
        assert_allclose(data.subtree_com[arms][[0, 2]], [x, y], atol=1e-12)
        assert abs(data.subtree_com[arms][1]) < 1e-12


def test_gymnast_rejects_bad_options() -> None:
    with pytest.raises(InputError, match="com must be"):
        gymnast_mjcf(com="middle")  # type: ignore[arg-type]
    with pytest.raises(InputError, match="timestep"):
        gymnast_mjcf(timestep=-1.0)


def test_humanoid_model_and_a_limp_fall() -> None:
    robot = load_humanoid()
    model = mujoco.MjModel.from_xml_string(humanoid_mjcf())
    assert model.njnt == 19  # the free joint and 18 hinges, one a servo
    assert model.nq == 7 + 18 and model.nu == 18
    assert model.body_mass.sum() == pytest.approx(robot.total_mass, rel=1e-12)
    for b in robot.blocks:
        if b.parent is not None:
            j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, b.name)
            assert_allclose(model.jnt_axis[j], np.asarray(b.axis))
    # motors (torque sources for the servo model), not position actuators
    assert set(model.actuator_biastype.tolist()) == {int(mujoco.mjtBias.mjBIAS_NONE)}
    assert_allclose(model.actuator_gainprm[:, 0], 1.0)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("stand").id)
    torso = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "torso")
    z0 = float(data.qpos[2])
    mujoco.mj_step(model, data, nstep=2000)  # 2 s with every servo limp (ctrl = 0)
    assert data.qpos[2] < 0.6 * z0  # it collapsed
    floor = model.geom("floor").id
    touching = set()
    for c in data.contact[: data.ncon]:
        if floor in (c.geom1, c.geom2):
            touching.add(model.geom(c.geom2 if c.geom1 == floor else c.geom1).name)
            assert c.dist > -0.005  # resting on the floor, not sunk into it
    assert touching - {"left_foot_sole", "right_foot_sole"}  # more than its soles touch
    assert data.xpos[torso][2] > 0.0
    # without the floor's contacts the same robot falls through it
    xml = humanoid_mjcf().replace(
        'name="floor" type="plane"', 'name="floor" contype="0" conaffinity="0" type="plane"'
    )
    free = mujoco.MjModel.from_xml_string(xml)
    fd = mujoco.MjData(free)
    mujoco.mj_resetDataKeyframe(free, fd, 0)
    mujoco.mj_step(free, fd, nstep=500)
    assert fd.qpos[2] < 0.0
