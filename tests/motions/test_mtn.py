"""The .mtn format: round trips, the tool's layout byte for byte, and every refusal names
its line and what was expected."""

from __future__ import annotations

from pathlib import Path

import pytest

from bioloid.errors import InputError, MotionFileError
from bioloid.motions.mtn import (
    MAX_PAGES,
    SLOTS,
    MotionFile,
    Page,
    Step,
    format_mtn,
    parse_mtn,
    read_mtn,
    write_mtn,
)

READY = (235, 788, 279, 744, 462, 561, 358, 666, 507, 516, 341, 682, 240, 783, 647, 376, 507, 516)
POSE = READY + (512,) * (SLOTS - len(READY))


def _tool_text(newline: str = "\n") -> str:
    """A file laid out as the tool writes it: header, then all 255 pages."""
    steps = " ".join(str(v) for v in POSE)
    lines = [
        "type=motion",
        "version=1.0",
        "enable=" + " ".join(["1"] * 18 + ["0"] * 8),
        "motor_type=" + " ".join(["0"] * 26),
    ]
    for number in range(1, MAX_PAGES + 1):
        lines.append("page_begin")
        if number == 1:
            lines += [
                "name=Ready",
                "compliance=" + " ".join(["5"] * 26),
                "play_param=2 0 1 32 32",
                f"step={steps} 0.000 0.496",
            ]
        elif number == 2:
            lines += [
                "name=Wave",
                "compliance=" + " ".join(["4"] * 12 + ["6"] * 14),
                "play_param=0 1 3 48 0",
                f"step={steps} 0.104 0.200",
                f"step={steps} 2.040 2.040",
            ]
        else:
            lines += ["name=", "compliance=" + " ".join(["5"] * 26), "play_param=0 0 1 32 32"]
        lines.append("page_end")
    return newline.join(lines) + newline


@pytest.mark.parametrize("newline", ["\n", "\r\n"])
def test_a_file_in_the_tools_layout_writes_back_byte_for_byte(newline: str) -> None:
    text = _tool_text(newline)
    motion = parse_mtn(text)
    assert format_mtn(motion) == text
    assert len(motion.pages) == MAX_PAGES and motion.used() == [1, 2]
    wave = motion.page(2)
    assert (wave.next, wave.exit, wave.repeat, wave.speed, wave.inertial_force) == (0, 1, 3, 48, 0)
    assert wave.speed_rate == pytest.approx(1.5)
    assert wave.steps[1].pause_units == 255 and wave.steps[0].time_units == 25
    assert wave.compliance[:12] == (4,) * 12
    assert motion.find("Wave") == 2 and motion.find("1") == 1


def test_write_then_parse_is_the_same_motion(tmp_path: Path) -> None:
    steps = tuple(
        Step(tuple((i * 37 + k) % 1024 for i in range(SLOTS)), 0.008 * k, 0.008 * (k + 1))
        for k in range(7)
    )
    pages = {
        3: Page(
            "Bow", (3,) * SLOTS, next=7, exit=0, repeat=2, speed=16, inertial_force=5, steps=steps
        ),
        7: Page("Back", steps=steps[:1]),
    }
    motion = MotionFile.from_pages(pages)
    path = tmp_path / "m.mtn"
    write_mtn(motion, path)
    assert read_mtn(path) == motion
    assert path.read_bytes() == format_mtn(motion).encode("ascii")


def _lines(text: str) -> list[str]:
    return text.split("\n")


def _edit(line: int, new: str) -> str:
    lines = _lines(_tool_text())
    lines[line - 1] = new
    return "\n".join(lines)


STEP = "step=" + " ".join(str(v) for v in POSE)


@pytest.mark.parametrize(
    ("line", "new", "match"),
    [
        (1, "type=action", r"line 1: expected the header 'type=motion'"),
        (1, "version=1.0", r"line 1: expected the header 'type=motion'"),
        (2, "version=2.0", r"line 2: expected 'version=1.x'"),
        (3, "enable=1 1 1", r"line 3: enable must have 26 values, got 3"),
        (8, "play_param=2 0 1 32", r"line 8: play_param must be 5 integers"),
        (
            9,
            STEP + " 0.000",
            r"line 9: a step must have 26 goal positions, a pause and a time \(28 values\), got 27",
        ),
        (
            9,
            STEP.replace("235", "1024", 1) + " 0.000 0.496",
            r"line 9: step: the goal of id 1 must be ticks 0..1023, got '1024'",
        ),
        (
            9,
            STEP.replace("235", "-5", 1) + " 0.000 0.496",
            r"line 9: step: the goal of id 1 must be ticks 0..1023, got '-5'",
        ),
        (
            9,
            STEP + " 0.000 0.500",
            r"line 9: a step's time must be a multiple of 0.008 s in 0.008..2.040, got 0.5",
        ),
        (
            9,
            STEP + " 0.000 0.000",
            r"line 9: a step's time must be a multiple of 0.008 s in 0.008..2.040",
        ),
        (
            9,
            STEP + " 2.048 0.496",
            r"line 9: a step's pause must be a multiple of 0.008 s in 0.000..2.040",
        ),
        (8, "play_param=9 0 1 32 32", r"line 8: page 1 links next to page 9, which has no steps"),
        (
            8,
            "play_param=0 0 0 32 32",
            r"line 8: the repeat count must be an integer in 1..255, got 0 \(page 1\)",
        ),
        (
            8,
            "play_param=0 0 1 0 32",
            r"line 8: the speed rate \(32 = 1.0x\) must be an integer in 1..255, got 0",
        ),
        (
            7,
            "compliance=" + " ".join(["8"] * 26),
            r"line 7: compliance: value 1 must be an integer in 1..7, got '8'",
        ),
        (6, "title=Ready", r"line 6: expected 'name=' \(page 1\)"),
        (10, "stop", r"line 10: expected 'step=...' or 'page_end' \(page 1\)"),
        (6, "name=A name far too long", r"a page name must be at most 13 printable ASCII"),
    ],
)
def test_a_malformed_file_is_refused_naming_the_line(line: int, new: str, match: str) -> None:
    with pytest.raises(MotionFileError, match=match):
        parse_mtn(_edit(line, new))


def test_a_link_past_the_last_page_and_too_many_steps() -> None:
    head = "\n".join(_lines(_tool_text())[:4])
    one = "\npage_begin\nname=A\ncompliance=" + " ".join(["5"] * 26) + "\nplay_param=0 4 1 32 32\n"
    text = head + one + (STEP + " 0.000 0.496\n") + "page_end\n"
    with pytest.raises(
        MotionFileError,
        match=r"line 8: page 1 links exit to page 4, which does not exist \(the file has",
    ):
        parse_mtn(text)
    text = head + one.replace("0 4 1", "0 0 1") + (STEP + " 0.000 0.496\n") * 8 + "page_end\n"
    with pytest.raises(MotionFileError, match=r"line 16: a page holds at most 7 steps"):
        parse_mtn(text)
    with pytest.raises(
        MotionFileError,
        match=r"line 4: expected at least one page \('page_begin'\)",
    ):
        parse_mtn(head)


def test_errors_name_the_file_and_are_input_errors(tmp_path: Path) -> None:
    path = tmp_path / "bad.mtn"
    path.write_text(_edit(9, STEP + " 0.000"))
    with pytest.raises(InputError, match=r"bad.mtn, line 9: a step must have 26"):
        read_mtn(path)
    path.write_bytes(b"type=motion\n\xff")
    with pytest.raises(MotionFileError, match=r"bad.mtn, line 2: expected ASCII"):
        read_mtn(path)


def test_the_dataclasses_check_what_they_hold() -> None:
    with pytest.raises(MotionFileError, match="step must have 26 values"):
        Step((512,) * 18, 0.0, 0.496)
    with pytest.raises(MotionFileError, match=r"id 3 must be an integer in 0\.\.1023"):
        Step((512, 512, 2000) + (512,) * 23, 0.0, 0.496)
    with pytest.raises(MotionFileError, match="at most 7 steps"):
        Page("x", steps=(Step(POSE, 0.0, 0.1 - 0.004),) * 8)
    with pytest.raises(MotionFileError, match="page 1 links next to page 2, which has no steps"):
        MotionFile.from_pages({1: Page("a", next=2, steps=(Step(POSE, 0.0, 0.496),))})
    with pytest.raises(MotionFileError, match="no page named 'Bow'"):
        MotionFile.from_pages({1: Page("a", steps=(Step(POSE, 0.0, 0.496),))}).find("Bow")
