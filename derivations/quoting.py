"""How a message quotes a number: at most 6 significant digits, an integer too large for a
float by its count of digits, an exact fraction of any size as mantissa and power of ten.
Shared by the reader of a user's formulas and the range checks of every number a user gives."""

import math
from fractions import Fraction

__all__ = ["number"]


def number(x: float | int | Fraction) -> str:
    """A number as a message shows it: at most 6 significant digits (whole numbers below 10^7
    in full, ``1e+12`` above), an integer too large for a float by its count of digits, an
    exact fraction of any size as mantissa and power of ten (``1e-400``)."""
    if isinstance(x, Fraction):
        if x.denominator != 1 or abs(x) > 1e300:
            return _fraction(x)
        x = x.numerator
    if isinstance(x, int) and not isinstance(x, bool):
        try:
            x = float(x)
        except OverflowError:
            digits = math.floor(math.log10(abs(x))) + 1
            digits -= 10 ** (digits - 1) > abs(x)       # log10 rounds 99...9 up to a power
            return f"{'a negative' if x < 0 else 'an'} integer of {digits} digits"
    if math.isfinite(x) and x == int(x) and abs(x) < 1e7:
        return str(int(x))
    return f"{x:.6g}"


def _fraction(value: Fraction) -> str:
    """An exact number in at most 6 significant digits, whatever its size."""
    if 1e-300 <= abs(value) <= 1e300:
        return f"{float(value):.6g}"
    sign, value = "-" if value < 0 else "", abs(value)
    exponent = math.floor(math.log10(value.numerator) - math.log10(value.denominator))
    scaled = value / Fraction(10) ** exponent
    while scaled >= 10:
        scaled, exponent = scaled / 10, exponent + 1
    while scaled < 1:
        scaled, exponent = scaled * 10, exponent - 1
    mantissa = f"{float(scaled):.6g}"
    if mantissa == "10":                      # rounded up to the next power of ten
        mantissa, exponent = "1", exponent + 1
    return f"{sign}{mantissa}e{exponent}"
