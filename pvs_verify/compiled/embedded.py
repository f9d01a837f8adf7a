"""The generated controller built for a microcontroller: a Cortex-M4 with its FPU, by Debian's
``gcc-arm-none-eabi``, strict warnings as errors; what the object needs from outside (only
``math.h`` functions and the compiler's own runtime helpers are allowed: no allocation, no
stdio, no other libc), its flash size and its stack use.
"""

from __future__ import annotations

import ctypes
import os
import re
import shutil
import subprocess
from collections.abc import Iterable
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

if TYPE_CHECKING:
    import casadi as ca

__all__ = ["COMPILER", "CORTEX_M4_FLAGS", "MATH_H", "EmbeddedError", "cross_compiler",
           "build_firmware", "disallowed",
           "single_precision", "SingleStep"]

COMPILER = "arm-none-eabi-gcc"
CORTEX_M4_FLAGS = ("-std=c99", "-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard",
                   "-mfpu=fpv4-sp-d16", "-Os", "-Wall", "-Wextra", "-Werror", "-fstack-usage",
                   "-ffunction-sections", "-c")
#: The functions of C99's math.h (double, float and long double forms) a controller may call.
MATH_H = frozenset(
    name + suffix
    for name in ("acos", "asin", "atan", "atan2", "cos", "sin", "tan", "acosh", "asinh", "atanh",
                 "cosh", "sinh", "tanh", "exp", "exp2", "expm1", "frexp", "ilogb", "ldexp",
                 "log", "log10", "log1p", "log2", "logb", "modf", "scalbn", "scalbln", "cbrt",
                 "fabs", "hypot", "pow", "sqrt", "erf", "erfc", "lgamma", "tgamma", "ceil",
                 "floor", "nearbyint", "rint", "lrint", "llrint", "round", "lround", "llround",
                 "trunc", "fmod", "remainder", "remquo", "copysign", "nan", "nextafter",
                 "nexttoward", "fdim", "fmax", "fmin", "fma")
    for suffix in ("", "f", "l"))
#: The compiler's runtime helpers, allowed besides math.h.
_RUNTIME = re.compile(r"^(__aeabi_\w+|__gnu_\w+|memcpy|memset|memmove)$")


class EmbeddedError(RuntimeError):
    """The cross compiler is missing or fails; the message is one line."""


def cross_compiler() -> str:
    """The path of :data:`COMPILER`, or :class:`EmbeddedError` saying how to install it."""
    path = shutil.which(COMPILER)
    if path is None:
        raise EmbeddedError(f"{COMPILER} not found (Debian/Ubuntu: apt-get install "
                            "gcc-arm-none-eabi libnewlib-arm-none-eabi)")
    return path


def disallowed(undefined: Iterable[str]) -> list[str]:
    """The undefined symbols of an object that are neither math.h functions nor the
    compiler's runtime helpers (allocation, stdio, any other libc call)."""
    return sorted(s for s in undefined if s not in MATH_H and not _RUNTIME.match(s))


def build_firmware(c_file: str, extra_flags: Iterable[str] = ()) -> dict[str, Any]:
    """Cross-compile ``c_file`` (an object next to it) and measure it.

    Parameters
    ----------
    c_file : str
        A C source, e.g. ``pvs_controller.c`` of :func:`pvs_verify.compiled.codegen.generate`.
    extra_flags : iterable of str
        More compiler flags (e.g. ``-Dcasadi_real=float``).

    Returns
    -------
    dict
        ``object`` (path), ``flags``, ``undefined`` (symbols it needs), ``disallowed`` (those
        of them outside math.h and the runtime helpers), ``flash`` (text + data bytes), ``ram``
        (data + bss bytes) and ``stack`` ({function: frame bytes} from ``-fstack-usage``).

    Raises
    ------
    EmbeddedError
        With the compiler's first error line.
    """
    gcc = cross_compiler()
    obj = os.path.splitext(c_file)[0] + ".cortex-m4.o"
    flags = (*CORTEX_M4_FLAGS, *extra_flags)
    proc = subprocess.run([gcc, *flags, c_file, "-o", obj], capture_output=True, text=True,
                          timeout=600)
    if proc.returncode != 0:
        first = next((line for line in proc.stderr.splitlines() if "error" in line),
                     proc.stderr.strip().splitlines()[-1] if proc.stderr.strip() else "?")
        raise EmbeddedError(f"{COMPILER} failed on {os.path.basename(c_file)}: {first}")
    tool = gcc[:-len("gcc")]
    nm = subprocess.run([tool + "nm", "-u", obj], capture_output=True, text=True, timeout=60)
    undefined = sorted(line.split()[-1] for line in nm.stdout.splitlines() if line.strip())
    size = subprocess.run([tool + "size", obj], capture_output=True, text=True, timeout=60)
    text, data, bss = (int(v) for v in size.stdout.splitlines()[1].split()[:3])
    stack = {}
    su = os.path.splitext(obj)[0] + ".su"
    if os.path.exists(su):
        with open(su, encoding="utf-8") as fh:
            for line in fh:
                where, frame, _kind = line.rstrip("\n").split("\t")
                stack[where.rsplit(":", 1)[-1]] = int(frame)
    return {"object": obj, "flags": flags, "undefined": undefined,
            "disallowed": disallowed(undefined), "flash": text + data, "ram": data + bss,
            "stack": stack}


class SingleStep:
    """A function of the generated C compiled for the host in single precision
    (``-Dcasadi_real=float``, as on the M4's FPU) and called through the plain C ABI: ``step(*
    inputs)`` -> the outputs, each a float64 array of the float32 results."""

    def __init__(self, library: str, name: str, reference: ca.Function) -> None:
        self.reference = reference              # the double-precision casadi Function
        fn = getattr(ctypes.CDLL(library), name)
        flt_p = ctypes.POINTER(ctypes.c_float)
        fn.restype = ctypes.c_int
        fn.argtypes = [ctypes.POINTER(flt_p), ctypes.POINTER(flt_p), ctypes.c_void_p, flt_p,
                       ctypes.c_int]
        self._fn, self._p = fn, flt_p

    def __call__(self, *inputs: ArrayLike) -> list[NDArray[np.float64]]:
        ref, flt_p = self.reference, self._p
        args = [np.ascontiguousarray(np.asarray(a, dtype=np.float32).ravel()) for a in inputs]
        outs = [np.zeros(ref.numel_out(i), dtype=np.float32) for i in range(ref.n_out())]
        work = np.zeros(max(1, ref.sz_w()), dtype=np.float32)
        arg = (flt_p * len(args))(*[a.ctypes.data_as(flt_p) for a in args])
        res = (flt_p * len(outs))(*[o.ctypes.data_as(flt_p) for o in outs])
        if self._fn(arg, res, None, work.ctypes.data_as(flt_p), 0) != 0:
            raise EmbeddedError(f"{ref.name()} in single precision returned an error")
        return [o.astype(float) for o in outs]


def single_precision(c_file: str, name: str, reference: ca.Function,
                     host_compiler: str = "cc") -> SingleStep:

    """:class:`SingleStep` of function ``name`` of ``c_file`` (generated C), compiled for the
    host with ``-Dcasadi_real=float`` into a shared library beside it; ``reference`` is the
    double-precision casadi Function it is compared with."""
    library = os.path.splitext(c_file)[0] + ".float.so"
    proc = subprocess.run([host_compiler, "-std=c99", "-O2", "-fPIC", "-shared",
                           "-Dcasadi_real=float", c_file, "-o", library, "-lm"],
                          capture_output=True, text=True, timeout=600)
    if proc.returncode != 0:
        raise EmbeddedError(f"{host_compiler} failed on {os.path.basename(c_file)} in single "
                            f"precision: {(proc.stderr.strip().splitlines() or ['?'])[0]}")
    return SingleStep(library, name, reference)
