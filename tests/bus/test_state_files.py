"""``bus serve --state FILE``: checked at start (one line ``error: FILE: ...``, exit 2),
symlinks followed, read-only files refused, writes atomic onto the resolved path."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from bioloid.bus import EepromStore, VirtualAX12
from bioloid.bus.state import STATE_FORMAT, check_image, load_state
from bioloid.cli.main import main
from bioloid.errors import InputError
from bioloid.protocol import InstructionPacket
from bioloid.protocol.table import default_image
from bioloid.servo.simple import SimpleServo

FACTORY = bytes(default_image()[:24])


def _image(**changes: int) -> bytes:
    """The factory EEPROM with some bytes (by address) changed."""
    img = bytearray(FACTORY)
    for key, value in changes.items():
        img[int(key[1:])] = value
    return bytes(img)


def _write(path: Path, servos: dict[str, str]) -> Path:
    path.write_text(json.dumps({"format": STATE_FORMAT, "servos": servos}))
    return path


def _serve(capsys: pytest.CaptureFixture[str], state: Path) -> tuple[int, str]:
    rc = main(["bus", "serve", "--ids", "1,2", "--state", str(state), "--tcp", "127.0.0.1:0"])
    return rc, capsys.readouterr().err


ANGLE_FFFF = bytearray(FACTORY)
ANGLE_FFFF[8:10] = b"\xff\xff"


@pytest.mark.parametrize(
    ("servos", "message"),
    [
        (
            {"abc": FACTORY.hex()},
            "servo key 'abc' is not a servo id (expected an integer in 0..253)",
        ),
        ({"254": FACTORY.hex()}, "servo key '254' is not a servo id"),
        ({"1": _image(a3=254).hex()}, "servo 1: id (address 3) is 254 (0xFE), expected 0..253"),
        (
            {"2": bytes(ANGLE_FFFF).hex()},
            "servo 2: ccw_angle_limit (address 8) is 65535 (0xFFFF), expected 0..1023",
        ),
        ({"1": FACTORY[:23].hex()}, "servo 1: 23 bytes, expected 24"),
        ({"1": (FACTORY + b"\x00").hex()}, "servo 1: 25 bytes, expected 24"),
        ({"1": "zz" * 24}, "servo 1: image 'zzzz"),
        ({"1": 7}, "servo 1: image must be a hex string, got int"),
    ],
)
def test_a_bad_state_file_is_refused_at_start_with_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], servos: dict[str, str], message: str
) -> None:
    state = _write(tmp_path / "eeprom.json", servos)
    before = state.read_bytes()
    rc, err = _serve(capsys, state)
    assert rc == 2
    assert err.startswith(f"error: {state}: ") and message in err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert state.read_bytes() == before  # nothing was written


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (b"\xff\xfe not utf-8", "not UTF-8 text"),
        (b"{", "not JSON"),
        (b'{"format": "other/1", "servos": {}}', "format is 'other/1'"),
        (b'{"format": "bioloid-eeprom/1", "servos": []}', "'servos' must be an object"),
    ],
)
def test_a_file_that_is_not_a_state_file_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], text: bytes, message: str
) -> None:
    state = tmp_path / "eeprom.json"
    state.write_bytes(text)
    rc, err = _serve(capsys, state)
    assert rc == 2 and err.startswith(f"error: {state}: ") and message in err
    assert err.count("\n") == 1


def test_check_image_accepts_every_factory_image_and_the_reserved_bytes() -> None:
    assert check_image(FACTORY) is None
    assert check_image(_image(a10=0xAB, a19=0xFF, a23=0x7F)) is None  # reserved: anything
    assert check_image(_image(a16=3)) is not None  # status return level 0..2


def test_a_read_only_state_file_is_refused_not_replaced(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    state = _write(tmp_path / "eeprom.json", {"1": FACTORY.hex()})
    state.chmod(0o444)
    before = state.read_bytes()
    rc, err = _serve(capsys, state)
    assert rc == 2 and err == f"error: {state}: the file is read-only; not replacing it\n"
    assert state.read_bytes() == before and oct(state.stat().st_mode & 0o777) == "0o444"


def test_a_symlinked_state_file_updates_its_target_and_stays_a_link(tmp_path: Path) -> None:
    real = tmp_path / "data" / "eeprom.json"
    real.parent.mkdir()
    _write(real, {"3": FACTORY.hex(), "7": _image(a5=9).hex()})
    link = tmp_path / "eeprom.json"
    link.symlink_to(Path("data") / "eeprom.json")
    store = EepromStore(link)
    assert store.target == real.resolve() and store.get(7) == _image(a5=9)
    servo = VirtualAX12(3, SimpleServo(), eeprom=store.get(3))
    store.bind(servo, 3)
    assert servo.handle(InstructionPacket(3, 0x03, bytes([5, 42]))) is not None  # WRITE delay 42
    store.close()
    assert link.is_symlink() and os.readlink(link) == str(Path("data") / "eeprom.json")
    saved = load_state(real)
    assert saved[3][5] == 42 and saved[7] == _image(a5=9)  # the other servo's image is kept
    assert sorted(p.name for p in real.parent.iterdir()) == ["eeprom.json"]  # no temp file
    assert sorted(p.name for p in tmp_path.iterdir()) == ["data", "eeprom.json"]


def test_a_dangling_symlink_creates_its_target(tmp_path: Path) -> None:
    link = tmp_path / "eeprom.json"
    link.symlink_to(tmp_path / "new.json")
    store = EepromStore(link)
    store.update(1, FACTORY)
    store.close()
    assert link.is_symlink() and load_state(tmp_path / "new.json") == {1: FACTORY}


def test_a_state_file_in_a_missing_folder_is_refused(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="does not exist"):
        EepromStore(tmp_path / "nowhere" / "eeprom.json")
