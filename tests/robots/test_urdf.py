"""The URDF models: they load in yourdfpy and MuJoCo and carry the same body as the data."""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np
import pytest
import yourdfpy
from numpy.testing import assert_allclose

from bioloid.dynamics import PlanarChain
from bioloid.robots import load_chain_robot, load_humanoid
from bioloid.robots.urdf import gymnast_urdf, humanoid_urdf


def _load(tmp_path: Path, text: str) -> yourdfpy.URDF:
    p = tmp_path / "robot.urdf"
    p.write_text(text, encoding="utf-8")
    return yourdfpy.URDF.load(str(p), load_meshes=False, build_scene_graph=True)


def test_gymnast_urdf_kinematics_match_the_chain(tmp_path: Path) -> None:
    robot = load_chain_robot("gymnast")
    urdf = _load(tmp_path, gymnast_urdf())
    assert urdf.actuated_joint_names == ["hands", "shoulders", "hips"]
    chain = PlanarChain(robot.view("real"))
    for q in ([math.pi / 2, 0.0, 0.0], [0.4, -0.8, 1.1]):
        urdf.update_cfg(np.array(q))
        pts = chain.joint_positions(np.array(q))
        for name, p in zip(("arms", "torso", "legs"), pts[:3], strict=True):
            t = urdf.get_transform(name, "world")
            assert_allclose(t[:3, 3], [p[0], 0.0, p[1]], atol=1e-12)
    j = urdf.joint_map
    assert j["hips"].limit.lower == pytest.approx(math.radians(-11.7))
    assert j["shoulders"].limit.effort == pytest.approx(2.0)
    assert j["hands"].type == "continuous"
    assert float(j["hands"].dynamics.damping) == pytest.approx(0.3)
    for lk in robot.links:
        assert urdf.link_map[lk.name].inertial.mass == pytest.approx(lk.mass)


def test_urdfs_load_in_mujoco(tmp_path: Path) -> None:
    g = mujoco.MjModel.from_xml_string(gymnast_urdf())
    assert g.nq == 3
    assert g.body_mass.sum() == pytest.approx(sum(lk.mass for lk in load_chain_robot().links))
    h = mujoco.MjModel.from_xml_string(humanoid_urdf())
    assert h.nq == 18
    # URDF has no free joint: MuJoCo welds the root link (torso) to the world
    hum = load_humanoid()
    assert h.body_mass.sum() == pytest.approx(hum.total_mass - hum.block("torso").mass)


def test_humanoid_urdf_tree(tmp_path: Path) -> None:
    robot = load_humanoid()
    urdf = _load(tmp_path, humanoid_urdf())
    assert len(urdf.actuated_joint_names) == 18
    assert urdf.base_link == "torso"
    urdf.update_cfg(np.zeros(18))
    for b in robot.blocks:
        assert_allclose(urdf.get_transform(b.name, "torso")[:3, 3], b.position, atol=1e-12)
