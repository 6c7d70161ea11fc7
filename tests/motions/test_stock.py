"""Our packaged pages: the data file is their text, the poses are symmetric moves from the
ready pose, and the pages that return to standing end on it."""

from __future__ import annotations

import json

import pytest

from bioloid.cli.main import main
from bioloid.motions.stock import READY, load_stock, pose
from bioloid.motions.stock import main as stock_main


def test_the_data_file_is_the_generated_text(capsys: pytest.CaptureFixture[str]) -> None:
    assert stock_main(["--check"]) == 0, capsys.readouterr().out


def test_every_pose_is_a_symmetric_move_from_ready() -> None:
    motion = load_stock()
    for number in motion.used():
        for step in motion.page(number).steps:
            d = [t - r for t, r in zip(step.positions[:18], READY, strict=True)]
            for right in range(0, 18, 2):
                assert d[right] == -d[right + 1], (number, right + 1)
            assert step.positions[18:] == (512,) * 8


def test_pages_back_to_standing_end_on_the_ready_pose() -> None:
    motion = load_stock()
    for name in ("Ready", "Bow", "Stand up"):
        assert motion.page(motion.find(name)).steps[-1].positions[:18] == READY


def test_pose_refuses_unknown_moves_and_ticks_out_of_range() -> None:
    with pytest.raises(ValueError, match="unknown move 'neck'"):
        pose(neck=10)
    with pytest.raises(ValueError, match=r"outside 0\.\.1023"):
        pose(shoulder_forward=-150)


def test_show_knows_the_packaged_file(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["motion", "show", "bioloid", "--json"]) == 0
    names = [p["name"] for p in json.loads(capsys.readouterr().out)["pages"]]
    assert {"Ready", "Bow", "Sit down", "Stand up"} <= set(names)


@pytest.mark.parametrize(
    ("move", "ids", "sense"),
    [
        ("hip_flex", (11, 12), +1),  # q about the lateral axis: the thigh forward
        ("knee_flex", (13, 14), -1),  # the shin back
        ("ankle_dorsiflex", (15, 16), +1),
        ("shoulder_forward", (1, 2), +1),
    ],
)
def test_the_senses_agree_with_the_bodys_zeros_and_directions(
    move: str, ids: tuple[int, int], sense: int
) -> None:
    """The kit's senses read from the ready pose, against the robot data's directions (an
    independent reading, robots/data/humanoid.toml): a sagittal move turns both sides' joint
    angles the same way."""
    import numpy as np

    from bioloid.robots import load_humanoid

    robot = load_humanoid()
    q0 = robot.ticks_to_q(np.array(READY))
    q1 = robot.ticks_to_q(np.array(pose(**{move: 20.0})[:18]))
    dq = np.degrees(q1 - q0)
    for i in ids:
        assert dq[i - 1] == pytest.approx(sense * 20.0, abs=0.2), (move, i)
    assert np.count_nonzero(np.abs(dq) > 1e-9) == 2
