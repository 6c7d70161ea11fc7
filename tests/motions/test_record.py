"""``motion record``: a trajectory becomes pages the board plays through every pose at its time."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from bioloid.cli.main import main
from bioloid.errors import InputError
from bioloid.motions.mtn import MAX_STEPS, read_mtn
from bioloid.motions.playback import BOARD_TICK, board_ticks
from bioloid.motions.record import make_trajectory, read_trajectory, record_pages
from bioloid.motions.stock import READY
from bioloid.units import RAD_PER_TICK


def _sine(n: int = 12, dt: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(n) * dt + 0.013  # not on the 8 ms grid
    ticks = np.array(READY, dtype=float) + np.outer(np.sin(2 * np.pi * t), np.arange(18) % 5 * 10.0)
    return t, np.floor(ticks + 0.5)


def test_the_board_passes_every_pose_within_4_ms_of_its_time() -> None:
    t, ticks = _sine()
    rec = record_pages(make_trajectory(t, ticks, units="ticks"), first=10, name="Sine", lead=0.5)
    assert rec.pages == (10, 11) and rec.steps == 12
    assert [len(rec.motion.page(n).steps) for n in rec.pages] == [MAX_STEPS, 5]
    assert rec.motion.page(10).next == 11 and rec.motion.page(11).name == "Sine 2"
    assert rec.max_time_error <= 0.004 + 1e-12
    played = {tick.index: tick.goals[:18] for tick in board_ticks(rec.motion, 10, (512,) * 26)}
    for k in range(len(t)):
        arrival = 0.5 + t[k] - t[0]
        index = int(np.floor(arrival / BOARD_TICK + 0.5))  # the nearest tick, halves up
        assert abs(index * BOARD_TICK - arrival) <= 0.004 + 1e-12
        assert played[index] == tuple(int(v) for v in ticks[k])
    assert max(played) * BOARD_TICK == pytest.approx(rec.duration)


def test_a_long_gap_is_split_on_the_straight_line() -> None:
    ticks = np.array([READY, [v + 40 for v in READY]], dtype=float)
    rec = record_pages(make_trajectory([0.0, 5.0], ticks, units="ticks"), lead=0.2)
    steps = rec.motion.page(1).steps
    assert [s.time_units for s in steps] == [25, 209, 208, 208]  # 5 s = 625 units in 3 steps
    assert steps[2].positions[0] == round(READY[0] + 40 * 417 / 625)
    assert steps[-1].positions[:18] == tuple(v + 40 for v in READY)


def test_rad_goes_through_the_joint_data_and_missing_ids_keep_ready() -> None:
    q = np.array([[0.1, -0.2]])
    rec = record_pages(
        make_trajectory([0.0], q, ids=[11, 12], units="rad"),
        q_to_ticks=lambda qq: 512 + np.asarray(qq) / RAD_PER_TICK,
    )
    pos = rec.motion.page(1).steps[0].positions
    assert pos[10:12] == (512 + round(0.1 / RAD_PER_TICK), 512 - round(0.2 / RAD_PER_TICK))
    assert pos[:10] == READY[:10] and pos[12:18] == READY[12:]


def test_bad_trajectories_are_refused() -> None:
    with pytest.raises(InputError, match="times must increase: pose 3"):
        make_trajectory([0, 1, 1], np.zeros((3, 18)), units="ticks")
    with pytest.raises(InputError, match=r"poses 1 and 2 are 0\.0020 s apart"):
        record_pages(make_trajectory([0, 0.002], np.full((2, 18), 512.0), units="ticks"))
    with pytest.raises(InputError, match=r"pose 1 \(t = 0 s\) puts id 1 at 1100.0 ticks"):
        record_pages(make_trajectory([0], [[1100.0] + [512.0] * 17], units="ticks"))
    with pytest.raises(InputError, match="do not fit in pages"):
        record_pages(
            make_trajectory(np.arange(20.0), np.full((20, 18), 512.0), units="ticks"), first=254
        )


def test_the_command_writes_a_file_the_parser_and_show_accept(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    t, ticks = _sine(9)
    csv = tmp_path / "poses.csv"
    rows = ["t," + ",".join(str(i) for i in range(1, 19))]
    rows += [f"{tk}," + ",".join(f"{v:g}" for v in row) for tk, row in zip(t, ticks, strict=True)]
    csv.write_text("\n".join(rows) + "\n")
    assert read_trajectory(csv, "ticks").ids == tuple(range(1, 19))
    out = tmp_path / "mine.mtn"
    argv = ["motion", "record", str(csv), "--out", str(out), "--units", "ticks", "--name", "Wave"]
    assert main([*argv, "--page", "3", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["pages"] == [3, 4] and data["names"] == ["Wave", "Wave 2"] and data["steps"] == 9
    motion = read_mtn(out)
    assert motion.used() == [3, 4] and len(motion.pages) == 255
    # into an existing file: its pages stay
    assert main([*argv, "--into", str(out), "--page", "20", "--out", str(out), "--json"]) == 0
    capsys.readouterr()
    assert read_mtn(out).used() == [3, 4, 20, 21]
    assert main(["motion", "show", str(out), "--json"]) == 0
    capsys.readouterr()
    assert main(["motion", "record", str(csv), "--out", str(out), "--units", "deg"]) == 2
    assert "--units must be 'rad' or 'ticks'" in capsys.readouterr().err


def test_rad_through_the_command_uses_the_humanoids_joint_data(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from bioloid.robots import load_humanoid

    robot = load_humanoid()
    q = robot.ready_q.copy()
    poses = [q.tolist(), (q + np.where(np.arange(18) >= 10, 0.1, 0.0)).tolist()]
    traj = tmp_path / "q.json"
    traj.write_text(json.dumps({"t": [0.0, 0.496], "ids": list(range(1, 19)), "poses": poses}))
    out = tmp_path / "q.mtn"
    assert main(["motion", "record", str(traj), "--out", str(out), "--json"]) == 0
    capsys.readouterr()
    steps = read_mtn(out).page(1).steps
    assert steps[0].positions[:18] == READY  # the ready pose's angles give its ticks back
    want = np.floor(robot.q_to_ticks(np.array(poses[1])) + 0.5).astype(int)
    assert steps[1].positions[:18] == tuple(int(v) for v in want)
    assert steps[1].time == pytest.approx(0.496)
