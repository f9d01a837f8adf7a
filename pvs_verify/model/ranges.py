"""The valid range of a number a user gives, with its unit (:class:`Range`), and the check of a
value against it.

The ranges of a scenario's numbers sit on the fields of its dataclasses, as their metadata
(:mod:`pvs_verify.model.scenario`, whose :data:`~pvs_verify.model.scenario.RANGES` is the table
of every key, read from the fields); the numeric flags of the command line that are no scenario
key have theirs here (:data:`FLAG_RANGES`). The ranges shared by both, or by several fields, are
named by what they bound (:data:`DURATION`, :data:`SEED`, ...). Scenario validation and the
command line's flags check values against them, before any computing; the docs list them
(``tests/test_ranges.py`` compares the two). The ranges are physical: what a camera, a mobile
robot and its target can be, and gains far beyond any tuning, so that a value inside them runs
and a value outside them is refused in one line naming the key, the range and the unit.

Also here: how an error message shows a value (:func:`shown`; a number as
:func:`derivations.quoting.number` quotes it).
"""

from dataclasses import dataclass
from typing import Any

from derivations.quoting import number

__all__ = ["Range", "FLAG_RANGES", "RangeError", "check_range", "shown", "DURATION", "PERIOD",
           "POSITION", "SPEED", "TURN_RATE", "GAIN", "SIGNED_GAIN", "PIXELS", "SEED"]


@dataclass(frozen=True)
class Range:
    """The numbers ``low`` .. ``high`` in ``unit`` (empty: none), each end included unless
    ``low_open`` / ``high_open``; with ``either_sign`` the bounds hold for the magnitude (a
    signed value; ``low`` > 0 keeps it away from zero); ``integer``: whole numbers only."""

    low: float
    high: float
    unit: str = ""
    low_open: bool = False
    high_open: bool = False
    either_sign: bool = False
    integer: bool = False

    def __contains__(self, x):
        """Whether the real number ``x`` (an int of any size, or a float) is in the range; NaN
        is in none."""
        size = abs(x) if self.either_sign else x
        above = size > self.low if self.low_open else size >= self.low
        below = size < self.high if self.high_open else size <= self.high
        return bool(above and below)

    @property
    def interval(self) -> str:
        """The range as the docs and the error messages write it: ``[0.001, 10]``,
        ``(0, 1000000]``, ``[-1e+12, -1e-12] or [1e-12, 1e+12]``."""
        plain = (f"{'(' if self.low_open else '['}{number(self.low)}, "
                 f"{number(self.high)}{')' if self.high_open else ']'}")
        if not self.either_sign:
            return plain
        mirrored = (f"{'(' if self.high_open else '['}{number(-self.high)}, "
                    f"{number(-self.low)}{')' if self.low_open else ']'}")
        return f"{mirrored} or {plain}"

    def describe(self) -> str:
        """What a value must be: ``a number in [0.001, 10] m``."""
        kind = "an integer" if self.integer else "a number"
        return f"{kind} in {self.interval}" + (f" {self.unit}" if self.unit else "")


# Shared ranges, named by what they bound.
#: A run's length: 11.6 days at most (the grid limit of its step comes first).
DURATION = Range(0.0, 1e6, "s", low_open=True)
#: A sampling period: 10 kHz to one frame in 10 s.
PERIOD = Range(1e-4, 10.0, "s")
#: A coordinate: within 1 km of the world's origin.
POSITION = Range(-1000.0, 1000.0, "m")
#: A speed, either way.
SPEED = Range(-100.0, 100.0, "m/s")
#: A turn rate, either way.
TURN_RATE = Range(-100.0, 100.0, "rad/s")
#: A positive gain, of any tuning.
GAIN = Range(1e-12, 1e12)
#: A nonzero gain of either sign.
SIGNED_GAIN = Range(1e-12, 1e12, either_sign=True)
#: An image length.
PIXELS = Range(1.0, 1e6, "px")
#: A seed of random numbers.
SEED = Range(0, 10 ** 18, integer=True)

#: Every numeric flag of the command line: its :class:`Range` (``--duration`` is the scenario's
#: ``duration``).
FLAG_RANGES = {
    "--experiment": Range(1, 3, integer=True),
    "--duration": DURATION,
    # A sweep keeps each finished scenario's record (about 1.7 KB) until its end: 10^6 of them
    # stay within 2 GB (and take some 40 minutes at 400 scenarios/s).
    "--n": Range(1, 1_000_000, "scenarios", integer=True),
    "--seed": SEED,
    "--workers": Range(1, 256, "processes", integer=True),     # the pool forks them all at once
    "--maxiter": Range(1, 1000, "generations", integer=True),
    # Seconds of symbolic work per claim on a user's formulas (symbolic): up to a day.
    "--budget": Range(0.0, 86400.0, "s", low_open=True),
}


class RangeError(ValueError):
    """A value outside its key's range (or not a number): ``key`` and ``reason``."""

    def __init__(self, key, reason):
        super().__init__(f"{key}: {reason}")
        self.key, self.reason = key, reason


def check_range(key: str, value: Any, r: Range) -> int | float:
    """``value`` as its number (an int for an integer range, else a float) if it is a number in
    the range ``r`` of ``key`` (a scenario key or a flag); else :class:`RangeError` saying the
    range, its unit and the value."""
    real = isinstance(value, (int, float)) and not isinstance(value, bool)
    if real and (not r.integer or isinstance(value, int)) and value in r:
        return value if r.integer else float(value)
    got = shown(value) if real else f"{type(value).__name__} {shown(value)}"
    raise RangeError(key, f"must be {r.describe()}, got {got}")


def shown(value: object, width: int = 60, depth: int = 0) -> str:
    """A value as a message quotes it: numbers by :func:`number`, true/false, arrays and tables
    element by element; cut to ``width`` characters."""
    if depth > 3:
        return "..."
    if isinstance(value, bool):
        text = "true" if value else "false"
    elif isinstance(value, (int, float)):
        text = number(value)
    elif isinstance(value, (list, tuple)):
        text = "[" + ", ".join(shown(v, width, depth + 1) for v in value[:8]) + (
            ", ...]" if len(value) > 8 else "]")
    elif isinstance(value, dict):
        items = list(value.items())
        text = "{" + ", ".join(f"{k} = {shown(v, width, depth + 1)}" for k, v in items[:8]) + (
            ", ...}" if len(items) > 8 else "}")
    else:
        text = repr(value)
    return text if len(text) <= width else text[:width - 3] + "..."
