"""``--state FILE``: the virtual servos' EEPROM images in a JSON file, checked at load and
rewritten atomically by a writer thread.

The file is ``{"format": "bioloid-eeprom/1", "servos": {configured id: 24 bytes hex}}``.
Everything in it is checked when it is opened, before any servo exists: a key that is not an
id in 0..253, an image that is not 24 bytes, or a register outside its range (an ID of 254,
an angle limit of 0xFFFF) is refused with one line naming the file, the servo and the value.
A symlink is followed: the target is rewritten and the link kept. A file that exists but is
not writable is refused rather than replaced.
"""

from __future__ import annotations

import json
import os
import threading
from pathlib import Path

from bioloid.bus.virtual import VirtualAX12
from bioloid.errors import InputError
from bioloid.io import atomic_write_text, check_writable
from bioloid.protocol.table import EEPROM_SIZE, REGISTERS, Area

STATE_FORMAT = "bioloid-eeprom/1"

_EEPROM_REGISTERS = tuple(r for r in REGISTERS if r.area is Area.EEPROM)


def check_image(image: bytes) -> str | None:
    """Why ``image`` is not a valid AX-12 EEPROM image (None if it is).

    Every EEPROM register must hold a value in its table range (the ID 0..253, the angle
    limits 0..1023, ...); the reserved bytes (10, 19-23) may hold anything.
    """
    if len(image) != EEPROM_SIZE:
        return f"{len(image)} bytes, expected {EEPROM_SIZE}"
    for r in _EEPROM_REGISTERS:
        value = int.from_bytes(image[r.address : r.address + r.size], "little")
        if not r.min <= value <= r.max:
            return (
                f"{r.name} (address {r.address}) is {value} (0x{value:X}), "
                f"expected {r.min}..{r.max}"
            )
    return None


def _parse_key(key: object) -> int | None:
    text = str(key)
    if not (text.isascii() and text.isdigit()) or (len(text) > 1 and text[0] == "0"):
        return None
    ident = int(text)
    return ident if 0 <= ident <= 253 else None


def load_state(path: Path) -> dict[int, bytes]:
    """The images in the state file at ``path``, each checked (see the module docstring).

    Raises
    ------
    InputError
        ``"PATH: ..."``: the file is not UTF-8 JSON in the format, or an entry is invalid.
    """

    def bad(why: str) -> InputError:
        return InputError(f"{path}: {why}")

    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        raise bad("not a bioloid EEPROM file: not UTF-8 text") from None
    except json.JSONDecodeError as exc:
        raise bad(f"not a bioloid EEPROM file: not JSON ({exc.msg}, line {exc.lineno})") from None
    except OSError as exc:
        raise bad(f"cannot read it: {exc.strerror or exc}") from None
    if not isinstance(data, dict) or data.get("format") != STATE_FORMAT:
        got = data.get("format") if isinstance(data, dict) else type(data).__name__
        raise bad(f"not a bioloid EEPROM file: format is {got!r}, expected {STATE_FORMAT!r}")
    servos = data.get("servos")
    if not isinstance(servos, dict):
        raise bad(f"'servos' must be an object {{id: hex image}}, got {type(servos).__name__}")
    images: dict[int, bytes] = {}
    for key, hexes in servos.items():
        ident = _parse_key(key)
        if ident is None:
            raise bad(f"servo key {key!r} is not a servo id (expected an integer in 0..253)")
        if not isinstance(hexes, str):
            raise bad(f"servo {key}: image must be a hex string, got {type(hexes).__name__}")
        try:
            image = bytes.fromhex(hexes)
        except ValueError:
            raise bad(f"servo {key}: image {hexes!r} is not hex") from None
        why = check_image(image)
        if why is not None:
            raise bad(f"servo {key}: {why}")
        images[ident] = image
    return images


def _target(path: Path) -> Path:
    """Where the file's bytes live: the symlink's target (resolved), or ``path`` itself."""
    target = Path(os.path.realpath(path))
    check_writable(target)
    if target.exists():
        if not target.is_file():
            raise InputError(f"{path}: not a regular file")
        # no write bit at all is read-only for everyone, root included (os.access says
        # yes to root whatever the mode)
        if not os.access(target, os.W_OK) or not target.stat().st_mode & 0o222:
            raise InputError(f"{path}: the file is read-only; not replacing it")
    return target


class EepromStore:
    """EEPROM images of the virtual servos in a JSON file, rewritten atomically on change.

    The file maps each servo's configured id to its 24 EEPROM bytes (hex); a ``kill -9`` at
    any moment leaves either the old or the new file, never a partial one (a temporary file
    in the target's folder, fsynced, then ``os.replace`` onto the resolved path, so a symlink
    stays a symlink and its target is updated).

    :meth:`update` only records the image and wakes a writer thread, so the bus answers a
    write at once however slow the disk's fsyncs are; :meth:`close` (the server's exit)
    waits for that thread and writes the file one last time.

    Raises
    ------
    InputError
        At construction: the file is invalid (see :func:`load_state`), read-only, or its
        folder does not exist or is not writable.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.target = _target(self.path)
        self._images: dict[int, bytes] = {}
        self._wake = threading.Condition()
        self._io = threading.Lock()  # one atomic write at a time
        self._pending = False
        self._closed = False
        self._writer: threading.Thread | None = None
        self._error: OSError | InputError | None = None
        if self.target.exists():
            self._images = load_state(self.path)

    def get(self, key: int | str) -> bytes | None:
        """The saved image of servo ``key`` (its configured id), if any."""
        with self._wake:
            return self._images.get(int(key))

    def update(self, key: int | str, image: bytes) -> None:
        """Record a new image; the writer thread rewrites the file atomically soon after.

        Raises
        ------
        OSError, InputError
            The writer thread's last write failed (the error it met).
        """
        with self._wake:
            self._raise_error()
            self._images[int(key)] = bytes(image)
            self._pending = True
            if not self._closed and self._writer is None:  # closed: only save() writes
                self._writer = threading.Thread(
                    target=self._write_loop, name=f"eeprom-store {self.path.name}", daemon=True
                )
                self._writer.start()
            self._wake.notify()

    def save(self) -> None:
        """Write the file now (atomically), with every image recorded so far."""
        with self._io:
            with self._wake:
                text = self._text()
                self._pending = False
            atomic_write_text(self.target, text)

    def close(self) -> None:
        """Stop the writer thread and write the file one last time.

        Raises
        ------
        OSError, InputError
            The writer thread's last write failed, or this one does.
        """
        with self._wake:
            self._closed = True
            self._wake.notify()
            writer = self._writer
        if writer is not None:
            writer.join()
        with self._wake:
            self._raise_error()
        self.save()

    def bind(self, servo: VirtualAX12, key: int) -> None:
        """Save ``servo``'s EEPROM under ``key`` whenever it changes."""
        servo.on_eeprom_change = lambda s: self.update(key, s.eeprom())

    def _text(self) -> str:
        body = {
            "format": STATE_FORMAT,
            "servos": {str(k): v.hex() for k, v in sorted(self._images.items())},
        }
        return json.dumps(body, indent=1) + "\n"

    def _raise_error(self) -> None:
        if self._error is not None:
            error, self._error = self._error, None
            raise error

    def _write_loop(self) -> None:
        while True:
            with self._wake:
                while not self._pending and not self._closed:
                    self._wake.wait()
                if not self._pending:
                    return
            try:
                self.save()
            except (OSError, InputError) as exc:
                with self._wake:
                    self._error = exc
                    self._pending = False


__all__ = ["STATE_FORMAT", "EepromStore", "check_image", "load_state"]
