"""The one exception tree of bioloid.

Every error the package raises on purpose derives from :class:`BioloidError`,
so a caller (and the command line) can catch them all in one place::

    BioloidError
    ├── InputError            bad input from a user: a value out of range, a malformed file
    │   ├── ModelError        robot data that is not physical (negative mass, bad inertia, n = 0)
    │   ├── ConfigError       a malformed TOML configuration or an unknown option in it
    │   └── MotionFileError   a malformed RoboPlus Motion (.mtn) file or page (names the line)
    ├── ProtocolError         bytes that are not a valid Dynamixel Protocol 1.0 packet
    │   └── ChecksumError     a packet whose checksum does not match
    ├── BusError              the bus failed to deliver a transaction
    │   ├── BusTimeoutError   no (complete) status packet within the timeout
    │   └── ServoError        a status packet came back with error bits set (``.error`` holds them)
    ├── SimulationError       a simulation could not be carried out
    │   └── DivergenceError   the state became NaN/inf or left the model's validity
    └── RunFailed             a run ended without reaching its goal (exit code 1 on the CLI)

``InputError`` maps to exit code 2 on the command line, everything else to exit code 1.
"""

from __future__ import annotations

import math

ERROR_BIT_NAMES = (
    "INPUT_VOLTAGE",
    "ANGLE_LIMIT",
    "OVERHEATING",
    "RANGE",
    "CHECKSUM",
    "OVERLOAD",
    "INSTRUCTION",
)
"""Names of bits 0-6 of a status packet's error byte (thesis Table 2.1); bit 7 is always 0."""


def describe_error(error: int) -> str:
    """Return the names of the bits set in ``error``, e.g. ``"RANGE|ANGLE_LIMIT"``.

    Parameters
    ----------
    error
        The raw error byte (0-255).

    Returns
    -------
    str
        ``"none"`` when no bit is set; bit 7 (never set by a servo) is shown as ``0x80``.
    """
    names = [name for i, name in enumerate(ERROR_BIT_NAMES) if error & (1 << i)]
    if error & 0x80:
        names.append("0x80")
    return "|".join(names) if names else "none"


class BioloidError(Exception):
    """Base class of every error bioloid raises on purpose."""


class InputError(BioloidError, ValueError):
    """A user-supplied value is invalid; the message names the value and what was expected."""


class ModelError(InputError):
    """Robot or chain data that is not physical or not consistent."""


class ConfigError(InputError):
    """A configuration file that cannot be read or that holds an unknown option."""


class MotionFileError(InputError):
    """A RoboPlus Motion (``.mtn``) file or page that the tool and the board would not accept.

    Parameters
    ----------
    message
        What is wrong and what was expected.
    line
        The 1-based line of the file, when the error comes from parsing one.
    source
        The file's name, for the message.
    """

    def __init__(self, message: str, *, line: int | None = None, source: str = "") -> None:
        self.message = message
        self.line = line
        self.source = source
        where = ", ".join([source] * bool(source) + [f"line {line}"] * (line is not None))
        super().__init__(f"{where}: {message}" if where else message)


class ProtocolError(BioloidError):
    """Bytes that do not form a valid Dynamixel Protocol 1.0 packet."""


class ChecksumError(ProtocolError):
    """A packet whose checksum byte does not match its contents."""


class BusError(BioloidError):
    """A bus transaction could not be completed."""


class BusTimeoutError(BusError, TimeoutError):
    """No complete status packet arrived within the timeout."""


class ServoError(BusError):
    """A servo answered with error bits set.

    Parameters
    ----------
    servo_id
        The id of the servo that answered.
    error
        The raw error byte of the status packet.
    message
        Optional human-readable context.
    """

    def __init__(self, servo_id: int, error: int, message: str = "") -> None:
        self.servo_id = servo_id
        self.error = error
        text = f"servo {servo_id} reported error 0x{error:02X} ({describe_error(error)})"
        super().__init__(f"{text}: {message}" if message else text)


class SimulationError(BioloidError):
    """A simulation could not be carried out."""


class DivergenceError(SimulationError):
    """The simulated state diverged (NaN, inf, or outside the model's validity)."""


class RunFailed(BioloidError):
    """A run finished but did not reach its goal."""


def _is_number(value: object) -> bool:
    """A finite int or float (a bool is not a number here)."""
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def check_nonnegative(
    name: str, value: object, *, what: str = "a finite number", unit: str = ""
) -> float:
    """``value`` as a float, if it is a finite real number >= 0.

    Parameters
    ----------
    name
        The option's name, for the message.
    value
        The value given.
    what, unit
        How the message words the expectation: ``"{name} must be {what} >= 0{unit}"``.

    Raises
    ------
    InputError
        Naming ``name`` and ``value`` when it is not a finite int or float >= 0 (a bool is
        not).
    """
    if not (_is_number(value) and value >= 0):  # type: ignore[operator]
        raise InputError(f"{name} must be {what} >= 0{unit}, got {value!r}")
    return float(value)  # type: ignore[arg-type]


def check_positive(name: str, value: object, *, what: str = "a positive number") -> float:
    """``value`` as a float, if it is a finite real number > 0.

    Parameters are those of :func:`check_nonnegative`; the message reads ``"{name} must be
    {what}, got {value!r}"``.

    Raises
    ------
    InputError
        When ``value`` is not a finite int or float > 0 (a bool is not).
    """
    if not (_is_number(value) and value > 0):  # type: ignore[operator]
        raise InputError(f"{name} must be {what}, got {value!r}")
    return float(value)  # type: ignore[arg-type]


def check_fraction(name: str, value: object) -> float:
    """``value`` as a float, if it is a finite real number in [0, 1).

    Parameters are those of :func:`check_nonnegative`; the message reads ``"{name} must be a
    fraction in [0, 1), got {value!r}"``.

    Raises
    ------
    InputError
        When ``value`` is not a finite int or float in [0, 1) (a bool is not).
    """
    if not (_is_number(value) and 0 <= value < 1):  # type: ignore[operator]
        raise InputError(f"{name} must be a fraction in [0, 1), got {value!r}")
    return float(value)  # type: ignore[arg-type]
