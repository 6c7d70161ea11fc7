"""The RoboPlus Motion ``.mtn`` text format: parse, validate, write.

A ``.mtn`` file is what the RoboPlus Motion tool saves and downloads to the CM-5/CM-510 board.
It is line-based text, ``key=value``::

    type=motion
    version=1.0
    enable=1 1 ... (26 flags: which servo ids 1-26 the file drives)
    motor_type=0 0 ... (26 integers, kept as read)
    page_begin                      <- page 1; pages are numbered by their order, 1..255
    name=Bow
    compliance=5 5 ... (26 levels 1-7: the servo's compliance slope is 2**level)
    play_param=NEXT EXIT REPEAT SPEED INERTIAL
    step=P1 ... P26 PAUSE TIME      <- 26 goal positions (ticks 0-1023), pause and time (s)
    page_end
    page_begin
    ...

The readings this module takes (docs/motions.md says why):

* ``play_param`` holds five integers: the next page (0 = none), the exit page (0 = none), the
  repeat count (1-255, 1 = play once), the speed rate in 1/32 (32 = 1.0x, the board's
  page-header byte) and the control of inertial force (0-255, the board's acceleration byte;
  32 is the tool's default).
* ``PAUSE`` and ``TIME`` are seconds with three decimals, in the board's 8 ms unit (the step's
  bytes): 0.000-2.040 s for the pause, 0.008-2.040 s for the time. A page has at most 7 steps
  (the board's 512-byte page: a 64-byte header and 7 steps of 64 bytes) and a name of at most
  13 characters (its 14-byte name field).
* A link (next or exit) must name a page of the file that has steps.

Every check names the line and what was expected (:class:`~bioloid.errors.MotionFileError`);
a file written by :func:`format_mtn` parses back equal, and a file in the tool's layout
(``\\n`` or ``\\r\\n`` line ends, no blank lines) writes back byte for byte.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from bioloid.errors import MotionFileError
from bioloid.io import atomic_write_bytes

SLOTS = 26
"""Servo slots of a page (ids 1-26)."""
MAX_PAGES = 255
"""Pages of a file (1-255)."""
MAX_STEPS = 7
"""Steps of a page (the board's page holds seven)."""
MAX_NAME = 13
"""Characters of a page name (the board's 14-byte field, NUL-terminated)."""
TIME_UNIT = 0.008
"""The unit of a step's pause and time (s): one byte each in the board's page."""
MAX_UNITS = 255
SPEED_ONE = 32
"""The speed rate that plays at 1.0x."""
DEFAULT_COMPLIANCE = 5
DEFAULT_ENABLE = (1,) * 18 + (0,) * (SLOTS - 18)
"""The humanoid's 18 servos (ids 1-18) enabled, slots 19-26 not."""

_NUMBER = re.compile(r"^\d+(\.\d+)?$")


def _fail(message: str, line: int | None = None) -> MotionFileError:
    return MotionFileError(message, line=line)


def check_units(what: str, seconds: float, *, minimum: int = 0) -> int:
    """``seconds`` as a whole number of 8 ms units in ``minimum``..255.

    Raises
    ------
    MotionFileError
        When ``seconds`` is not a multiple of 0.008 s in that range.
    """
    units = round(seconds / TIME_UNIT)
    lo, hi = minimum * TIME_UNIT, MAX_UNITS * TIME_UNIT
    if not (minimum <= units <= MAX_UNITS and abs(units * TIME_UNIT - seconds) < 1e-6):
        raise _fail(f"{what} must be a multiple of 0.008 s in {lo:.3f}..{hi:.3f}, got {seconds!r}")
    return units


def _check_ints(what: str, values: Sequence[int], lo: int, hi: int) -> tuple[int, ...]:
    out = tuple(values)
    if len(out) != SLOTS:
        raise _fail(f"{what} must have {SLOTS} values (ids 1-{SLOTS}), got {len(out)}")
    for i, v in enumerate(out):
        if not (isinstance(v, int) and not isinstance(v, bool) and lo <= v <= hi):
            raise _fail(f"{what}: id {i + 1} must be an integer in {lo}..{hi}, got {v!r}")
    return out


def _check_range(what: str, value: int, lo: int, hi: int) -> int:
    if not (isinstance(value, int) and not isinstance(value, bool) and lo <= value <= hi):
        raise _fail(f"{what} must be an integer in {lo}..{hi}, got {value!r}")
    return value


@dataclass(frozen=True)
class Step:
    """One pose of a page: the board moves to it over ``time``, then holds it for ``pause``.

    Attributes
    ----------
    positions
        The 26 goal positions (ticks 0-1023) of ids 1-26.
    pause
        The hold after the move (s), a multiple of 0.008 s in 0-2.040.
    time
        The move's play time at speed 1.0x (s), a multiple of 0.008 s in 0.008-2.040.
    """

    positions: tuple[int, ...]
    pause: float
    time: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "positions", _check_ints("step", self.positions, 0, 1023))
        check_units("a step's pause", self.pause)
        check_units("a step's time", self.time, minimum=1)

    @property
    def pause_units(self) -> int:
        """The pause in 8 ms units."""
        return round(self.pause / TIME_UNIT)

    @property
    def time_units(self) -> int:
        """The play time in 8 ms units."""
        return round(self.time / TIME_UNIT)


@dataclass(frozen=True)
class Page:
    """One page: a name, the servos' compliance, how it plays and links, up to 7 steps.

    Attributes
    ----------
    name
        At most 13 printable ASCII characters ("" for an unused page).
    compliance
        The 26 compliance levels 1-7 (slope ``2**level``: 5 is the AX-12's default 32).
    next, exit
        The page played after this one, and the one played when playback is stopped
        (0 = none).
    repeat
        How many times the page plays before its next page (1-255).
    speed
        The speed rate in 1/32 (32 = 1.0x, 64 = twice as fast), 1-255.
    inertial_force
        The control of inertial force, 0-255: the acceleration ramp of each move in board
        ticks (docs/motions.md).
    steps
        Up to 7 :class:`Step`.
    """

    name: str = ""
    compliance: tuple[int, ...] = (DEFAULT_COMPLIANCE,) * SLOTS
    next: int = 0
    exit: int = 0
    repeat: int = 1
    speed: int = SPEED_ONE
    inertial_force: int = 32
    steps: tuple[Step, ...] = ()

    def __post_init__(self) -> None:
        if not (
            len(self.name) <= MAX_NAME
            and all(" " <= c <= "~" for c in self.name)
            and self.name == self.name.strip()
        ):
            raise _fail(
                f"a page name must be at most {MAX_NAME} printable ASCII characters without "
                f"leading or trailing blanks, got {self.name!r}"
            )
        object.__setattr__(self, "compliance", _check_ints("compliance", self.compliance, 1, 7))
        _check_range("the next page", self.next, 0, MAX_PAGES)
        _check_range("the exit page", self.exit, 0, MAX_PAGES)
        _check_range("the repeat count", self.repeat, 1, 255)
        _check_range("the speed rate (32 = 1.0x)", self.speed, 1, 255)
        _check_range("the inertial force", self.inertial_force, 0, 255)
        object.__setattr__(self, "steps", tuple(self.steps))
        if len(self.steps) > MAX_STEPS:
            raise _fail(f"a page holds at most {MAX_STEPS} steps, got {len(self.steps)}")

    @property
    def speed_rate(self) -> float:
        """The speed as a factor (1.0 = as written)."""
        return self.speed / SPEED_ONE

    @property
    def empty(self) -> bool:
        """True for a page without steps (it plays nothing)."""
        return not self.steps


def _empty_pages(n: int) -> tuple[Page, ...]:
    return (Page(),) * n


@dataclass(frozen=True)
class MotionFile:
    """A whole ``.mtn`` file: the servos it drives and its pages (``pages[0]`` is page 1).

    Attributes
    ----------
    pages
        1-255 pages, numbered by position from 1; the tool writes all 255.
    enable
        26 flags (0/1): the ids the file drives.
    motor_type
        26 integers, kept as read.
    version
        The header's version (``1.0`` or another ``1.x``).
    newline
        The line end the file was read with (``"\\n"`` or ``"\\r\\n"``), written back.
    """

    pages: tuple[Page, ...] = field(default_factory=lambda: _empty_pages(MAX_PAGES))
    enable: tuple[int, ...] = DEFAULT_ENABLE
    motor_type: tuple[int, ...] = (0,) * SLOTS
    version: str = "1.0"
    newline: str = "\n"

    def __post_init__(self) -> None:
        object.__setattr__(self, "pages", tuple(self.pages))
        if not 1 <= len(self.pages) <= MAX_PAGES:
            raise _fail(f"a motion file holds 1..{MAX_PAGES} pages, got {len(self.pages)}")
        object.__setattr__(self, "enable", _check_ints("enable", self.enable, 0, 1))
        object.__setattr__(self, "motor_type", _check_ints("motor_type", self.motor_type, 0, 255))
        if not re.fullmatch(r"1\.\d+", self.version):
            raise _fail(f"version must be 1.x, got {self.version!r}")
        if self.newline not in ("\n", "\r\n"):
            raise _fail(f"newline must be '\\n' or '\\r\\n', got {self.newline!r}")
        for number, page in enumerate(self.pages, start=1):
            for what, link in (("next", page.next), ("exit", page.exit)):
                problem = self._link_problem(link)
                if problem:
                    raise _fail(f"page {number} links {what} to page {link}, {problem}")

    def _link_problem(self, link: int) -> str:
        if link == 0:
            return ""
        if link > len(self.pages):
            return f"which does not exist (the file has pages 1..{len(self.pages)})"
        if self.pages[link - 1].empty:
            return "which has no steps (expected a page with steps, or 0 for none)"
        return ""

    @classmethod
    def from_pages(
        cls, pages: Mapping[int, Page], *, enable: Sequence[int] = DEFAULT_ENABLE
    ) -> MotionFile:
        """A 255-page file with ``pages`` (number → page) and the other pages empty."""
        full = list(_empty_pages(MAX_PAGES))
        for number, page in pages.items():
            _check_range("a page number", number, 1, MAX_PAGES)
            full[number - 1] = page
        return cls(pages=tuple(full), enable=tuple(enable))

    def page(self, number: int) -> Page:
        """Page ``number`` (1-based)."""
        _check_range("a page number", number, 1, len(self.pages))
        return self.pages[number - 1]

    def find(self, key: str | int) -> int:
        """The number of the page named ``key`` (or numbered, for an int or a digit string).

        Raises
        ------
        MotionFileError
            When no page has that name or number, or the page has no steps.
        """
        if isinstance(key, int) or key.strip().isdigit():
            number = int(key)
            if not 1 <= number <= len(self.pages):
                raise _fail(f"page {number} does not exist (the file has 1..{len(self.pages)})")
        else:
            found = [i for i, p in enumerate(self.pages, start=1) if p.name == key.strip()]
            if not found:
                names = sorted({p.name for p in self.pages if p.name})
                raise _fail(f"no page named {key!r}; the pages are named {names}")
            number = found[0]
        if self.pages[number - 1].empty:
            raise _fail(f"page {number} has no steps: it plays nothing")
        return number

    def used(self) -> list[int]:
        """The numbers of the pages that have steps."""
        return [i for i, p in enumerate(self.pages, start=1) if not p.empty]


# ---------------------------------------------------------------------- writing


def _ints(values: Iterable[int]) -> str:
    return " ".join(str(v) for v in values)


def format_mtn(motion: MotionFile) -> str:
    """The text of ``motion`` in the tool's layout (every page, ``page_begin``..``page_end``)."""
    lines = [
        "type=motion",
        f"version={motion.version}",
        f"enable={_ints(motion.enable)}",
        f"motor_type={_ints(motion.motor_type)}",
    ]
    for page in motion.pages:
        lines += [
            "page_begin",
            f"name={page.name}",
            f"compliance={_ints(page.compliance)}",
            "play_param="
            + _ints((page.next, page.exit, page.repeat, page.speed, page.inertial_force)),
        ]
        for s in page.steps:
            pause = s.pause_units * TIME_UNIT
            time = s.time_units * TIME_UNIT
            lines.append(f"step={_ints(s.positions)} {pause:.3f} {time:.3f}")
        lines.append("page_end")
    return motion.newline.join(lines) + motion.newline


def write_mtn(motion: MotionFile, path: str | Path) -> None:
    """Write ``motion`` to ``path`` atomically, in the tool's layout."""
    atomic_write_bytes(Path(path), format_mtn(motion).encode("ascii"))


# ---------------------------------------------------------------------- parsing


def _int_list(text: str, lineno: int, what: str, count: int, lo: int, hi: int) -> list[int]:
    tokens = text.split()
    if len(tokens) != count:
        raise _fail(f"{what} must have {count} values, got {len(tokens)}", lineno)
    out = []
    for i, tok in enumerate(tokens):
        if not tok.isdigit() or not lo <= int(tok) <= hi:
            raise _fail(
                f"{what}: value {i + 1} must be an integer in {lo}..{hi}, got {tok!r}", lineno
            )
        out.append(int(tok))
    return out


def _seconds(tok: str, lineno: int, what: str, minimum: int) -> float:
    if not _NUMBER.match(tok):
        raise _fail(f"{what} must be a number of seconds, got {tok!r}", lineno)
    try:
        units = check_units(what, float(tok), minimum=minimum)
    except MotionFileError as exc:
        raise _fail(exc.message, lineno) from None
    return units * TIME_UNIT


def _step(text: str, lineno: int) -> Step:
    tokens = text.split()
    if len(tokens) != SLOTS + 2:
        raise _fail(
            f"a step must have {SLOTS} goal positions, a pause and a time "
            f"({SLOTS + 2} values), got {len(tokens)}",
            lineno,
        )
    positions = []
    for i, tok in enumerate(tokens[:SLOTS]):
        if not tok.isdigit() or int(tok) > 1023:
            raise _fail(f"step: the goal of id {i + 1} must be ticks 0..1023, got {tok!r}", lineno)
        positions.append(int(tok))
    pause = _seconds(tokens[SLOTS], lineno, "a step's pause", 0)
    time = _seconds(tokens[SLOTS + 1], lineno, "a step's time", 1)
    return Step(tuple(positions), pause, time)


class _Lines:
    def __init__(self, text: str) -> None:
        self.lines = [(n, line) for n, line in enumerate(text.splitlines(), start=1)]
        self.lines = [(n, line.strip()) for n, line in self.lines if line.strip()]
        self.i = 0
        self.last = self.lines[-1][0] if self.lines else 1

    def peek(self) -> tuple[int, str] | None:
        return self.lines[self.i] if self.i < len(self.lines) else None

    def take(self, key: str, expected: str) -> tuple[int, str]:
        item = self.peek()
        if item is None:
            raise _fail(f"the file ends early: expected {expected}", self.last)
        lineno, line = item
        name, eq, value = line.partition("=")
        if name.strip() != key or (key in ("page_begin", "page_end")) != (not eq):
            raise _fail(f"expected {expected}, got {line[:40]!r}", lineno)
        self.i += 1
        return lineno, value.strip()


def parse_mtn(text: str, *, source: str = "") -> MotionFile:
    """Parse the text of a ``.mtn`` file.

    Parameters
    ----------
    text
        The file's text.
    source
        The file's name, for error messages.

    Raises
    ------
    MotionFileError
        Naming the line and what was expected, for anything the tool would not have written.
    """
    try:
        return _parse(text)
    except MotionFileError as exc:
        if source:
            raise MotionFileError(exc.message, line=exc.line, source=source) from None
        raise


def _parse(text: str) -> MotionFile:
    newline = "\r\n" if "\r\n" in text else "\n"
    lines = _Lines(text)
    n, value = lines.take("type", "the header 'type=motion'")
    if value != "motion":
        raise _fail(f"expected the header 'type=motion', got 'type={value}'", n)
    n, version = lines.take("version", "'version=1.x'")
    if not re.fullmatch(r"1\.\d+", version):
        raise _fail(f"expected 'version=1.x' (RoboPlus Motion), got 'version={version}'", n)
    n, value = lines.take("enable", "'enable=' and 26 flags 0/1")
    enable = _int_list(value, n, "enable", SLOTS, 0, 1)
    n, value = lines.take("motor_type", "'motor_type=' and 26 integers")
    motor_type = _int_list(value, n, "motor_type", SLOTS, 0, 255)
    pages: list[Page] = []
    links: list[tuple[int, int, str, int]] = []  # (line, page, what, target)
    while lines.peek() is not None:
        if len(pages) == MAX_PAGES:
            raise _fail(f"a file holds at most {MAX_PAGES} pages", lines.peek()[0])  # type: ignore[index]
        number = len(pages) + 1
        lines.take("page_begin", f"'page_begin' (page {number})")
        _, name = lines.take("name", f"'name=' (page {number})")
        n, value = lines.take("compliance", f"'compliance=' and 26 levels (page {number})")
        compliance = _int_list(value, n, "compliance", SLOTS, 1, 7)
        pn, value = lines.take("play_param", f"'play_param=' and 5 integers (page {number})")
        params = value.split()
        if len(params) != 5 or not all(p.isdigit() for p in params):
            raise _fail(
                "play_param must be 5 integers: next page, exit page, repeat count, "
                f"speed rate (32 = 1.0x), inertial force; got {value!r}",
                pn,
            )
        nxt, ext, repeat, speed, inertial = (int(p) for p in params)
        steps: list[Step] = []
        while (item := lines.peek()) is not None and item[1].startswith("step="):
            sn, value = lines.take("step", "a step")
            if len(steps) == MAX_STEPS:
                raise _fail(f"a page holds at most {MAX_STEPS} steps (page {number})", sn)
            steps.append(_step(value, sn))
        lines.take("page_end", f"'step=...' or 'page_end' (page {number})")
        try:
            page = Page(name, tuple(compliance), nxt, ext, repeat, speed, inertial, tuple(steps))
        except MotionFileError as exc:
            raise _fail(f"{exc.message} (page {number})", pn) from None
        pages.append(page)
        links += [(pn, number, "next", nxt), (pn, number, "exit", ext)]
    if not pages:
        raise _fail("expected at least one page ('page_begin')", lines.last)
    for lineno, number, what, target in links:
        if target == 0:
            continue
        if target > len(pages):
            problem = f"which does not exist (the file has pages 1..{len(pages)})"
        elif pages[target - 1].empty:
            problem = "which has no steps (expected a page with steps, or 0 for none)"
        else:
            continue
        raise _fail(f"page {number} links {what} to page {target}, {problem}", lineno)
    return MotionFile(tuple(pages), tuple(enable), tuple(motor_type), version, newline)


def read_mtn(path: str | Path) -> MotionFile:
    """Read and parse the ``.mtn`` file at ``path`` (errors name the file and the line)."""
    p = Path(path)
    data = p.read_bytes()
    try:
        text = data.decode("ascii")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise MotionFileError(
            f"expected ASCII text (a RoboPlus .mtn file), got byte 0x{data[exc.start]:02X}",
            line=line,
            source=str(p),
        ) from None
    return parse_mtn(text, source=str(p))
