"""`EepromStore`: the servos' EEPROM images saved by a writer thread, atomically."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from bioloid.bus import EepromStore, VirtualAX12
from bioloid.errors import InputError
from bioloid.protocol import InstructionPacket
from bioloid.servo.simple import SimpleServo

#: times real I/O or the wall clock: `make test` runs it alone, after the parallel pass
pytestmark = pytest.mark.serial


def _image(store_path: Path, key: int) -> bytes:
    return bytes.fromhex(json.loads(store_path.read_text())["servos"][str(key)])


def test_the_last_of_many_changes_is_in_the_file_after_close(tmp_path: Path) -> None:
    path = tmp_path / "eeprom.json"
    store = EepromStore(path)
    servo = VirtualAX12(3, SimpleServo())
    store.bind(servo, 3)
    for delay in range(1, 60):  # a burst: the writer may merge them, never lose the last
        assert servo.handle(InstructionPacket(3, 0x03, bytes([5, delay]))) is not None  # WRITE
    store.close()
    assert _image(path, 3) == servo.eeprom() and _image(path, 3)[5] == 59
    again = EepromStore(path)  # and it loads back
    assert again.get(3) == servo.eeprom()


def test_a_failed_background_write_is_raised_by_close(tmp_path: Path) -> None:
    folder = tmp_path / "gone"
    folder.mkdir()
    store = EepromStore(folder / "eeprom.json")
    shutil.rmtree(folder)
    store.update(1, bytes(24))
    with pytest.raises(InputError, match=r"gone.*does not exist"):
        store.close()
