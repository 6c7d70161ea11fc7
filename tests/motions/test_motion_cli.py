"""``bioloid motion show``: the pages, links and durations of a file; bad files exit 2."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from bioloid.cli.main import main
from bioloid.motions.mtn import SLOTS, MotionFile, Page, Step, write_mtn

POSE = (512,) * SLOTS


def _file(tmp_path: Path) -> Path:
    motion = MotionFile.from_pages(
        {
            1: Page(
                "Walk", next=2, exit=3, repeat=2, speed=64, steps=(Step(POSE, 0.208, 0.496),) * 2
            ),
            2: Page("Walk2", next=1, steps=(Step(POSE, 0.0, 0.304),)),
            3: Page("Rest", steps=(Step(POSE, 0.0, 1.0),)),
        }
    )
    path = tmp_path / "walk.mtn"
    write_mtn(motion, path)
    return path


def test_show_json_gives_pages_links_and_durations(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _file(tmp_path)
    assert main(["motion", "show", str(path), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["ids"] == list(range(1, 19))
    walk, walk2, rest = data["pages"]
    assert (walk["number"], walk["name"], walk["next"], walk["exit"], walk["repeat"]) == (
        1,
        "Walk",
        2,
        3,
        2,
    )
    # two plays of two 0.496 s moves and 0.208 s pauses, at 2x: 2 * 2 * (0.248 + 0.104)
    assert walk["duration"] == pytest.approx(2 * 2 * (0.248 + 0.104))
    assert walk["speed_rate"] == 2.0
    assert walk["chain"] == [1, 2] and walk["loops_to"] == 1 and walk["chain_duration"] is None
    assert rest["chain"] == [3] and rest["chain_duration"] == pytest.approx(1.0)
    assert walk2["chain"] == [2, 1] and walk2["loops_to"] == 2
    assert main(["motion", "show", str(path)]) == 0
    assert "Walk2" in capsys.readouterr().out


def test_show_refuses_a_malformed_file_with_its_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _file(tmp_path)
    lines = path.read_text().splitlines()
    lines[8] = lines[8].rsplit(" ", 1)[0]  # the first step loses its time
    path.write_text("\n".join(lines) + "\n")
    assert main(["motion", "show", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert err[0].startswith(f"error: {path}, line 9: a step must have 26 goal positions")
    assert main(["motion", "show", str(tmp_path / "none.mtn")]) == 2
