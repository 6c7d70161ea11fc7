"""The robot data: both configurations load, validate, and the two chain views agree with it."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from bioloid.errors import ConfigError, ModelError
from bioloid.robots import load_chain_robot, load_humanoid

GYMNAST_TABLE_5_1 = {  # l (mm), lc (mm), m (g), I (g·cm²)
    "arms": (143.6, 68.7, 367.6, 7890.7),
    "torso": (115.8, 57.5, 981.5, 32898.6),
    "legs": (184.0, 116.3, 576.4, 11328.0),
}


def test_gymnast_table_5_1_in_si() -> None:
    r = load_chain_robot("gymnast")
    assert [lk.name for lk in r.links] == ["arms", "torso", "legs"]
    for lk in r.links:
        l_mm, lc_mm, m_g, i_gcm2 = GYMNAST_TABLE_5_1[lk.name]
        assert lk.length == pytest.approx(l_mm / 1000)
        assert lk.com_distance == pytest.approx(lc_mm / 1000)
        assert lk.mass == pytest.approx(m_g / 1000)
        assert lk.inertia[2, 2] == pytest.approx(i_gcm2 * 1e-7)  # Table 5.1 I is Izz of Table 4.2


def test_gyro_on_the_torso_section_4_2() -> None:
    r = load_chain_robot("gymnast")
    assert r.gyro_body == "torso" and r.gyro_link == 1
    assert r.gyro_resolution == pytest.approx(math.radians(10.0))
    legs = dataclasses.replace(r, gyro_body="legs")
    assert legs.gyro_link == 2
    with pytest.raises(ModelError, match=r"gyro body 'head' is not a link of gymnast"):
        _ = dataclasses.replace(r, gyro_body="head").gyro_link


def test_gymnast_joint_limits_section_4_1() -> None:
    r = load_chain_robot("gymnast")
    hands, shoulders, hips = r.joints
    assert not hands.actuated and shoulders.actuated and hips.actuated
    assert math.degrees(shoulders.lower) == pytest.approx(-150)
    assert math.degrees(shoulders.upper) == pytest.approx(150)
    # hips: 40 ticks back = 11.7°
    assert math.degrees(hips.lower) == pytest.approx(-40 * 300 / 1023, abs=0.05)
    assert shoulders.servos == hips.servos == 2
    assert hands.friction == pytest.approx(0.3)


def test_two_views_from_the_same_data() -> None:
    r = load_chain_robot("gymnast")
    ctrl, real = r.view("controller"), r.view("real")
    np.testing.assert_array_equal(ctrl.com_across, 0)
    # the real CoG lies at the same distance lc from the joint, rotated by γ (Table 4.1)
    np.testing.assert_allclose(np.hypot(real.com_along, real.com_across), ctrl.com_along)
    gam = [math.radians(g) for g in (2.94, 17.65, 4.54)]
    np.testing.assert_allclose(np.arctan2(-real.com_across, real.com_along), gam)
    np.testing.assert_array_equal(ctrl.mass, real.mass)
    assert ctrl.friction[0] == 0 and real.friction[0] == pytest.approx(0.3)


def test_humanoid_19_blocks_18_servos() -> None:
    h = load_humanoid()
    assert len(h.blocks) == 19
    assert h.servo_ids == list(range(1, 19))
    assert h.block("torso").parent is None
    # Fig. 4.6 chain from the foot up to the torso
    names = []
    b = h.block("left_foot")
    while b.parent is not None:
        names.append(b.name)
        b = h.block(b.parent)
    assert names == [
        "left_foot",
        "left_ankle",
        "left_lower_leg",
        "left_upper_leg",
        "left_hip",
        "left_groin",
    ]
    # Table 4.3 positions (mm → m), missing coordinates inherited from the parent
    np.testing.assert_allclose(h.block("left_lower_leg").position, [-0.014, -0.191, -0.033])
    # Table 4.3 prints z = 114.25 mm; read as the kit's 67.5 mm upper arm (robot-data.md)
    np.testing.assert_allclose(h.block("right_lower_arm").position, [0.015, 0.0, 0.1435])
    # Appendix C masses (g): torso 648.5, and twice each of the 9 blocks of a side
    assert h.total_mass == pytest.approx(
        (648.5 + 2 * (11.9 + 76.5 + 76.7 + 15.1 + 137.9 + 31.2 + 86.6 + 137.9 + 54.4)) / 1000
    )
    # left/right mirror: the lower arm's xz and yz products of inertia change sign (Table C.1)
    la, ra = h.block("left_lower_arm").inertia, h.block("right_lower_arm").inertia
    np.testing.assert_allclose(la * [[1, 1, -1], [1, 1, -1], [-1, -1, 1]], ra)


BASE = """
name = "mine"
[[links]]
name = "a"
length = 0.2
com_distance = 0.1
mass = {mass}
inertia = {inertia}
[[links]]
name = "b"
length = 0.2
com_distance = 0.1
mass = 0.5
inertia = 0.002
"""


def test_user_chain_toml(tmp_path: Path) -> None:
    f = tmp_path / "mine.toml"
    f.write_text(BASE.format(mass=0.4, inertia=0.001))
    r = load_chain_robot(str(f))
    assert r.n == 2 and r.view().actuated.tolist() == [False, True]


@pytest.mark.parametrize(
    ("mass", "inertia", "match"),
    [
        (-0.4, "0.001", "mass must be positive, got -0.4"),
        (0.4, "-0.001", "inertia must be positive, got -0.001"),
        (0.4, "[[1, 0, 0], [0, 1, 0], [0, 0, -1]]", "positive definite"),
        (0.4, "[[1, 0, 0], [0, 1, 0], [0, 0, 5]]", "triangle inequality"),
        (0.4, "[[1, 2, 0], [0, 1, 0], [0, 0, 1]]", "symmetric"),
    ],
)
def test_unphysical_data_is_refused(tmp_path: Path, mass: float, inertia: str, match: str) -> None:
    f = tmp_path / "bad.toml"
    f.write_text(BASE.format(mass=mass, inertia=inertia))
    with pytest.raises(ModelError, match=match):
        load_chain_robot(str(f))


def test_no_links_and_bad_files(tmp_path: Path) -> None:
    f = tmp_path / "empty.toml"
    f.write_text('name = "x"\n')
    with pytest.raises(ModelError, match="n = 0"):
        load_chain_robot(str(f))
    g = tmp_path / "broken.toml"
    g.write_text("[[links]\nname = ")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_chain_robot(str(g))
    with pytest.raises(ConfigError, match="does not exist"):
        load_chain_robot(str(tmp_path / "missing.toml"))
    with pytest.raises(ModelError, match="unknown robot 'robbie'"):
        load_chain_robot("robbie")
