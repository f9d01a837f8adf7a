"""The valid range of every number a user gives, with its unit: one table, :data:`RANGES`.

It holds every numeric key of a scenario file and every numeric flag of the command line.
Scenario validation (:mod:`pvs_verify.model.scenario`) and the command line's flags
(:mod:`pvs_verify.cli`) both check values against it, before any computing; the README lists it
(``tests/test_ranges.py`` compares the two). The ranges are physical: what a camera, a mobile
robot and its target can be, and gains far beyond any tuning, so that a value inside them runs
and a value outside them is refused in one line naming the key, the range and the unit.

Also here: how an error message shows a value (:func:`shown`; a number as
:func:`derivations.quoting.number` quotes it).
"""

import fnmatch
from dataclasses import dataclass
from typing import Any

from derivations.quoting import number

__all__ = ["Range", "RANGES", "RangeError", "range_of", "check_range", "shown"]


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

    def __contains__(self, x: float) -> bool:
        """Whether the real number ``x`` (an int of any size, or a float) is in the range; NaN
        is in none."""
        size = abs(x) if self.either_sign else x
        above = size > self.low if self.low_open else size >= self.low
        below = size < self.high if self.high_open else size <= self.high
        return bool(above and below)

    @property
    def interval(self) -> str:
        """The range as the README and the error messages write it: ``[0.001, 10]``,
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
_DURATION = Range(0.0, 1e6, "s", low_open=True)         # 11.6 days; the grid limit comes first
_PERIOD = Range(1e-4, 10.0, "s")                        # 10 kHz to one frame in 10 s
_POSITION = Range(-1000.0, 1000.0, "m")                 # within 1 km of the world's origin
_SPEED = Range(-100.0, 100.0, "m/s")
_TURN_RATE = Range(-100.0, 100.0, "rad/s")
_GAIN = Range(1e-12, 1e12)                              # positive gains, any tuning
_SIGNED_GAIN = Range(1e-12, 1e12, either_sign=True)     # nonzero, either sign
_PIXELS = Range(1.0, 1e6, "px")
_SEED = Range(0, 10 ** 18, integer=True)

#: Every numeric scenario key (a vector's entries as ``key[i]``; ``*`` matches any gain name,
#: the longest matching pattern applies) and every numeric flag: its :class:`Range`.
RANGES = {
    "duration": _DURATION,
    "camera.f": _PIXELS,
    "camera.D": Range(1e-3, 10.0, "m"),
    "camera.image_width": _PIXELS,
    "camera.noise": Range(0.0, 1000.0, "px"),
    "camera.period": _PERIOD,
    "camera.seed": _SEED,
    "robot.pose[0]": _POSITION,
    "robot.pose[1]": _POSITION,
    "robot.pose[2]": Range(-10.0, 10.0, "rad"),
    "robot.velocity[0]": _SPEED,
    "robot.velocity[1]": _TURN_RATE,
    "robot.max_v": Range(1e-3, 100.0, "m/s"),
    "robot.max_omega": Range(1e-3, 100.0, "rad/s"),
    "target.position[0]": _POSITION,
    "target.position[1]": _POSITION,
    "target.velocity[0]": _SPEED,
    "target.velocity[1]": _SPEED,
    "target.amplitude": Range(0.0, 1000.0, "m"),
    "target.period": Range(1e-2, 1e6, "s"),
    "controller.xi_d[0]": Range(-1e6, 1e6, "px"),
    "controller.xi_d[1]": Range(1e-3, 1e6, "px"),
    "controller.gains.*": _GAIN,
    "controller.gains.l_*": _SIGNED_GAIN,
    "controller.Kc[0]": _GAIN,
    "controller.Kc[1]": _GAIN,
    "controller.compensation.l_v": _SIGNED_GAIN,
    "controller.compensation.k_v": _GAIN,
    "controller.compensation.l_omega": _SIGNED_GAIN,
    "controller.compensation.k_omega": _GAIN,
    "controller.period": _PERIOD,
    "estimator.alpha": Range(0.0, 2.0, low_open=True, high_open=True),
    "estimator.beta": Range(0.0, 4.0, low_open=True, high_open=True),
    "simulation.rtol": Range(1e-14, 0.1),
    "simulation.atol": Range(1e-20, 1.0),
    "simulation.output_step": Range(1e-6, 1e4, "s"),
    # Flags of the command line.
    "--experiment": Range(1, 3, integer=True),
    "--duration": _DURATION,
    # A sweep keeps each finished scenario's record (about 1.7 KB) until its end: 10^6 of them
    # stay within 2 GB (and take some 40 minutes at 400 scenarios/s).
    "--n": Range(1, 1_000_000, "scenarios", integer=True),
    "--seed": _SEED,
    "--workers": Range(1, 256, "processes", integer=True),     # the pool forks them all at once
    "--maxiter": Range(1, 1000, "generations", integer=True),
    # Seconds of symbolic work per claim on a user's formulas (symbolic): up to a day.
    "--budget": Range(0.0, 86400.0, "s", low_open=True),
}


class RangeError(ValueError):
    """A value outside its key's range (or not a number): ``key`` and ``reason``."""

    def __init__(self, key: str, reason: str) -> None:
        super().__init__(f"{key}: {reason}")
        self.key, self.reason = key, reason


def range_of(key: str) -> Range:
    """The :class:`Range` of a scenario key or flag (``KeyError`` for one that has none)."""
    if key in RANGES:
        return RANGES[key]
    patterns = [p for p in RANGES if "*" in p and fnmatch.fnmatchcase(key, p)]
    if not patterns:
        raise KeyError(key)
    return RANGES[max(patterns, key=len)]


def check_range(key: str, value: Any) -> float | int:
    """``value`` as its number (an int for an integer range, else a float) if it is a number in
    the range of ``key``; else :class:`RangeError` saying the range, its unit and the value."""
    r = range_of(key)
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
