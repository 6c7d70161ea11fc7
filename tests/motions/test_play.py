"""Our pages on the simulated humanoid: the bow and the sit-down/stand-up pair play without
falling and do what their names say; ``motion play``'s JSON and its refusals."""

from __future__ import annotations

import json
import math

import pytest

from bioloid.cli.main import main
from bioloid.motions.mtn import SLOTS, MotionFile, Page, Step
from bioloid.motions.stock import READY, load_stock
from bioloid.motions.stock import pose as _pose
from bioloid.simulation.humanoid import HumanoidPlant
from bioloid.simulation.motionplay import play_on_humanoid

KEYS = {
    "page", "pages_played", "fell", "fell_at", "torso_tilt_max_deg", "final_tilt_deg",
    "displacement", "heading_change_deg", "final_height", "peak_torque", "duration",
}  # fmt: skip


@pytest.fixture(scope="module")
def ready() -> tuple[float, float]:
    """The ready pose's tilt (deg) and torso height (m) after standing 2 s."""
    out = play_on_humanoid(load_stock(), "Ready", duration=2.0)
    assert not out.fell
    return out.final_tilt_deg, out.final_height


def test_the_bow_bends_the_torso_and_comes_back_without_falling(ready: tuple[float, float]) -> None:
    tilt0, height0 = ready
    out = play_on_humanoid(load_stock(), "Bow")
    assert not out.fell and out.fell_at is None
    assert out.pages_played == [load_stock().find("Bow")]
    assert out.torso_tilt_max_deg > tilt0 + 25.0  # it bowed
    assert abs(out.final_tilt_deg - tilt0) < 3.0 and abs(out.final_height - height0) < 0.005
    assert math.hypot(*out.displacement) < 0.03
    assert abs(out.displacement[1]) < 0.003 and abs(out.heading_change_deg) < 1.0  # symmetric
    assert max(out.peak_torque.values()) <= 1.0  # within the AX-12's 1 N·m


def test_sit_down_then_stand_up_on_the_same_body(ready: tuple[float, float]) -> None:
    tilt0, height0 = ready
    motion = load_stock()
    plant = HumanoidPlant()
    sit = play_on_humanoid(motion, "Sit down", plant=plant)
    assert not sit.fell and sit.torso_tilt_max_deg < 30.0
    assert sit.final_height < height0 - 0.04  # it went down
    stand = play_on_humanoid(motion, "Stand up", plant=plant, reset=False)
    assert not stand.fell and stand.torso_tilt_max_deg < 30.0
    assert abs(stand.final_height - height0) < 0.005 and abs(stand.final_tilt_deg - tilt0) < 3.0


def test_play_json_has_the_documented_keys(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["motion", "play", "bioloid", "--page", "1", "--duration", "0.4", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert set(data) == KEYS
    assert data["page"] == 1 and data["pages_played"] == [1] and data["fell"] is False
    assert data["duration"] == pytest.approx(0.4)
    assert set(data["peak_torque"]) == {str(i) for i in range(1, 19)}
    assert len(data["displacement"]) == 2


def test_play_refuses_bad_input(tmp_path, capsys: pytest.CaptureFixture[str]) -> None:  # type: ignore[no-untyped-def]
    base = ["motion", "play", "bioloid", "--page"]
    for argv, message in [
        ([*base, "Bow", "--from", "sideways"], "--from must be one of standing, prone, supine"),
        ([*base, "Dance"], "no page named 'Dance'"),
        ([*base, "Bow", "--plant", "planar"], "--plant must be 'mujoco'"),
        ([*base, "Bow", "--html", str(tmp_path / "a.png")], "unsupported page format '.png'"),
        ([*base, "Bow", "--duration", "-1"], "--duration must be a positive number"),
    ]:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and message in err[0], err
    loop = MotionFile.from_pages(
        {1: Page("A", next=2, steps=(Step(READY + (512,) * (SLOTS - 18), 0.0, 0.2),)),
         2: Page("B", next=1, steps=(Step(READY + (512,) * (SLOTS - 18), 0.0, 0.2),))}
    )  # fmt: skip
    from bioloid.motions.mtn import write_mtn

    write_mtn(loop, tmp_path / "loop.mtn")
    assert main(["motion", "play", str(tmp_path / "loop.mtn"), "--page", "A"]) == 2
    assert "links back to page 1 and plays forever; give --duration" in capsys.readouterr().err


def test_lying_the_robot_has_not_fallen_until_it_stood() -> None:
    """From prone, the ready pose leaves the robot lying: no fall, the tilt stays near 90°;
    a sit-up from supine sits upright on the floor, which is not standing either."""
    motion = load_stock()
    prone = play_on_humanoid(motion, "Ready", start="prone", duration=1.5)
    assert not prone.fell and prone.stood_at is None and prone.final_tilt_deg > 60.0
    sit = MotionFile.from_pages(
        {1: Page("Situp", steps=(Step(_pose(hip_flex=40, knee_flex=-80), 0.0, 0.6),))}
    )  # hips at 90°, legs straight: sitting on the floor
    supine = play_on_humanoid(sit, 1, start="supine", duration=1.5)
    assert supine.final_tilt_deg < 10.0 and supine.final_height < 0.18  # upright, but sitting
    assert supine.stood_at is None and not supine.fell


def test_play_writes_a_video(tmp_path, capsys: pytest.CaptureFixture[str]) -> None:  # type: ignore[no-untyped-def]
    import imageio.v3 as iio

    path = tmp_path / "bow.gif"
    argv = ["motion", "play", "bioloid", "--page", "Bow", "--duration", "0.32"]
    assert main([*argv, "--video", str(path), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["duration"] == pytest.approx(0.32)
    frames = iio.imread(path, index=None)
    assert len(frames) >= 5  # 0.32 s at 30 frames a second, a frame every 32 ms of play


def test_play_writes_a_3d_page(tmp_path, capsys: pytest.CaptureFixture[str]) -> None:  # type: ignore[no-untyped-def]
    path = tmp_path / "bow.html"
    argv = ["motion", "play", "bioloid", "--page", "Bow", "--duration", "0.32"]
    assert main([*argv, "--html", str(path), "--json"]) == 0
    capsys.readouterr()
    text = path.read_text(encoding="utf-8")
    assert "<title>bioloid motion Bow</title>" in text and text.count('"name":"0.') >= 2


def test_the_f_getup_brings_the_robot_from_prone_to_standing(
    ready: tuple[float, float], capsys: pytest.CaptureFixture[str]
) -> None:
    """``motion play bioloid --page "F getup" --from prone`` ends standing: the ready pose's
    tilt within 3° and its torso height within 5 mm, having stood up, never fallen."""
    tilt0, height0 = ready
    argv = ["motion", "play", "bioloid", "--page", "F getup", "--from", "prone", "--json"]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["page"] == load_stock().find("F getup") and out["fell"] is False
    assert out["torso_tilt_max_deg"] > 80.0  # it started lying face down
    assert abs(out["final_tilt_deg"] - tilt0) < 3.0
    assert abs(out["final_height"] - height0) < 0.005
    assert abs(out["displacement"][1]) < 0.01 and abs(out["heading_change_deg"]) < 5.0
    assert max(out["peak_torque"].values()) <= 1.0


def test_without_the_push_back_the_f_getup_stays_down() -> None:
    """The page's fifth step (the hands push the CoM back over the soles) is what lets it
    stand: without it the same page ends on hands and feet or lying, not standing."""
    stock = load_stock()
    page = stock.pages[stock.find("F getup") - 1]  # pages are numbered from 1
    steps = page.steps[:4] + page.steps[5:]
    cut = MotionFile.from_pages({1: Page("No push", page.compliance, steps=steps)})
    out = play_on_humanoid(cut, 1, start="prone")
    assert out.stood_at is None or out.fell or out.final_height < 0.25
