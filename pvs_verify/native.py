"""The closed loop integrated in compiled C: casadi generates the right-hand side (state and
integrals) of ``closed_loop.system``, and a compiled driver integrates it on the output grid:

- ``dop853`` (``dop853.c``): scipy's DOP853 algorithm (explicit Runge-Kutta 8(5,3),
  error-controlled, 7th-order dense output), in C;
- ``lsoda`` (``lsoda_driver.cpp`` around the C++ port of ODEPACK's LSODA in ``lsoda/``):
  variable-order Adams, switching to BDF where the loop is stiff; Nordsieck interpolation at
  the grid points. C++.

One shared library per closed-loop structure and method, compiled on first use (``$CC``, else
``cc``, for dop853; ``$CXX``, else ``c++``, for lsoda) and kept in a cache folder
(``$PVS_VERIFY_CACHE``, else ``~/.cache/pvs-verify``) under the hash of its sources, flags and
processor, so sweep workers and later runs load it without compiling. :func:`available` says
whether a method's compiler works on this machine.
"""

import ctypes
import functools
import os
import platform
import shutil
import subprocess
import tempfile
from pathlib import Path
from types import SimpleNamespace

import casadi as ca
import numpy as np
from scipy.integrate._ivp import dop853_coefficients as dop

from . import cache
from .atomic import atomic_path, write_text
from .closed_loop import system
from .functions import functions
from .linear import _loop_matrices

__all__ = ["available", "preferred", "integrate", "geometry", "gain_diagonal", "feature_loop",
           "library", "NativeError", "MAX_STEPS", "METHODS"]

#: Steps after which a run stops with status -2 (a stiff loop needs many explicit steps).
MAX_STEPS = 2_000_000
METHODS = ("dop853", "lsoda")
_HERE = Path(__file__).parent
# errno is never read: -fno-math-errno lets sqrt compile to one instruction.
_OPT = ("-O3", "-march=native", "-fno-math-errno", "-shared", "-fPIC")
# No -std for lsoda: it would apply to the generated C file too (the compilers' defaults,
# C++14 or newer and C17, are what the port and the generated code need).
FLAGS = {"dop853": (*_OPT, "-std=c99"), "lsoda": _OPT}
#: The LSODA port alone may reassociate sums (measured: 2-4% faster runs); this changes the
#: rounding of its linear algebra only, and no flag here assumes finite values, so non-finite
#: states are still caught.
PORT_FLAGS = ("-O3", "-march=native", "-fPIC", "-fno-math-errno", "-fno-trapping-math",
              "-fassociative-math", "-fno-signed-zeros")
#: Source files of each driver (relative to the package), copied next to the generated system.
_DRIVERS = {"dop853": ("dop853.c",), "lsoda": ("lsoda_driver.cpp", "lsoda_port.h", "lsoda/LSODA.h")}
#: The LSODA port does not depend on the system: compiled once into an object file.
_PORT = ("lsoda_port.cpp", "lsoda_port.h", "lsoda/LSODA.cpp", "lsoda/LSODA.h", "lsoda/helper.h")
_STATS = {"dop853": ("nsteps", "nfev", "nreject"), "lsoda": ("nsteps", "nfev", "njev", "method")}


class NativeError(RuntimeError):
    """The compiled integrator could not be built (no compiler, or the compiler failed)."""


def _compiler(method):
    if method == "lsoda":
        return os.environ.get("CXX") or "c++"
    return os.environ.get("CC") or "cc"


def _table(name, a):
    a = np.asarray(a, dtype=float)
    if a.ndim == 1:
        body = ", ".join(repr(float(v)) for v in a)
        return f"static const double {name}[{a.size}] = {{{body}}};\n"
    rows = ",\n    ".join("{" + ", ".join(repr(float(v)) for v in r) + "}" for r in a)
    return f"static const double {name}[{a.shape[0]}][{a.shape[1]}] = {{\n    {rows}}};\n"


def tables():
    """dop853_tables.h: the coefficients of scipy's DOP853, printed with round-trip precision."""
    n = dop.N_STAGES
    return ("/* Generated from scipy.integrate._ivp.dop853_coefficients. */\n"
            f"#define DOP_STAGES {n}\n#define DOP_STAGES_EXTENDED {dop.N_STAGES_EXTENDED}\n"
            f"#define DOP_POWER {dop.INTERPOLATOR_POWER}\n"
            + _table("DOP_A", dop.A) + _table("DOP_B", dop.A[n, :n]) + _table("DOP_C", dop.C)
            + _table("DOP_E3", dop.E3) + _table("DOP_E5", dop.E5) + _table("DOP_D", dop.D))


def _rhs_function(sys_):
    q = ca.SX.sym("q", sys_.quad.numel())
    # Common subexpressions shared between the state and the integrand expressions.
    return ca.Function("pvs_rhs", [sys_.t, ca.vertcat(sys_.x, q), sys_.p],
                       ca.cse([sys_.ode, sys_.quad]), ["t", "x", "p"], ["x_dot", "q_dot"])


def _rows_loop(fn, strided):
    """C source of ``<fn>_rows(n, args..., out)``: casadi Function ``fn`` at n points. Input i
    is a pointer with a row stride (``strided[i]``) or one array shared by all points; the
    outputs of point k are written one after another from ``out + k * width``."""
    name = fn.name()
    params, args = [], []
    for i, per_row in enumerate(strided):
        params.append(f"const casadi_real *a{i}" + (f", int s{i}" if per_row else ""))
        args.append(f"arg[{i}] = a{i}" + (f" + (long)k * s{i};" if per_row else ";"))
    offsets = np.cumsum([0] + [fn.numel_out(i) for i in range(fn.n_out())])
    res = " ".join(f"res[{i}] = o + {o};" for i, o in enumerate(offsets[:-1]))
    return f"""
/* {name} at each of n points (generated by pvs_verify.native._rows_loop). */
CASADI_SYMBOL_EXPORT void {name}_rows(int n, {", ".join(params)}, casadi_real *out) {{
  casadi_real w[{fn.sz_w()} + 1];
  casadi_int iw[{fn.sz_iw()} + 1];
  int k;
  for (k = 0; k < n; ++k) {{
    const casadi_real *arg[{fn.n_in()}];
    casadi_real *res[{fn.n_out()}];
    casadi_real *o = out + (long)k * {offsets[-1]};
    {" ".join(args)}
    {res}
    {name}(arg, res, iw, w, 0);
  }}
}}
"""


def _jacobian_function(f):
    """d(x_dot, q_dot)/d(x, q) of the right-hand side ``f``, dense and column-major (the
    columns of the integrals are zero: nothing depends on them)."""
    t, y, p = f.sx_in()
    jac = ca.jacobian(ca.vertcat(*f.call([t, y, p])), y)
    return ca.Function("pvs_jacobian", [t, y, p], [ca.densify(ca.cse(jac))], ["t", "x", "p"],
                       ["jac"])


def _sources(key, method):
    """{file name: text} of the library of ``key`` and ``method``, and its macros."""
    sys_ = system(*key)
    f = _rhs_function(sys_)
    g = sys_.geometry
    g = ca.Function("pvs_geometry", g.sx_in(), ca.cse(g.call(g.sx_in())), g.name_in(),
                    g.name_out())
    k = functions().gain_matrix[key[0]]
    k = ca.Function("pvs_gain", k.sx_in(), ca.cse(k.call(k.sx_in())), k.name_in(), k.name_out())
    loop = _loop_matrices(key[0])
    loop = ca.Function("pvs_feature_loop", loop.sx_in(),
                       [ca.densify(e) for e in ca.cse(loop.call(loop.sx_in()))])
    cg = ca.CodeGenerator("pvs_system.c", {"with_header": False})
    cg.add(f)
    cg.add(g)
    cg.add(k)
    cg.add(loop)
    jac = None
    if method == "lsoda":
        jac = _jacobian_function(f)
        cg.add(jac)
    defines = {"PVS_NX": sys_.n_state, "PVS_NQ": sys_.quad.numel(), "PVS_SZ_W": f.sz_w(),
               "PVS_SZ_IW": f.sz_iw()}
    if jac is not None:
        defines.update(PVS_JAC_SZ_W=jac.sz_w(), PVS_JAC_SZ_IW=jac.sz_iw())
    # The checker's signals at every row of a trajectory (t and rows strided, p shared), and the
    # diagonal of K (55) at the nodes of the storage integral (xi strided, xi_d, gains shared).
    files = {"pvs_system.c": cg.dump() + _rows_loop(g, (True, True, False))
             + _rows_loop(k, (True, False, False))
             + _rows_loop(loop, (False, False, False, False))}
    files.update(_read(_DRIVERS[method]))
    if method == "dop853":
        files["dop853_tables.h"] = tables()
    return files, defines


def _read(names):
    return {name: (_HERE / name).read_text(encoding="utf-8") for name in names}


def _compile(target, compiler, files, args):
    """Write ``files`` to a temporary folder beside ``target``, run ``compiler *args`` there
    (``{tmp}`` in an argument is that folder) and move its output ``out`` to ``target``."""
    with tempfile.TemporaryDirectory(dir=target.parent) as tmp:
        for name, text in files.items():
            (Path(tmp) / name).parent.mkdir(parents=True, exist_ok=True)
            (Path(tmp) / name).write_text(text, encoding="utf-8")
        cmd = [compiler, *(a.format(tmp=tmp) for a in args)]
        try:
            run = subprocess.run(cmd, capture_output=True, text=True, check=False)
        except OSError as exc:
            raise NativeError(f"compiler {compiler!r} not found: {exc}") from None
        if run.returncode != 0:
            raise NativeError(f"compiling failed ({' '.join(cmd)}):\n{run.stderr.strip()}")
        with atomic_path(target) as out:
            shutil.copyfile(Path(tmp) / "out", out)


@functools.cache
def _port_object():
    """The LSODA port compiled to an object file (once per machine and compiler)."""
    files = _read(_PORT)
    flags = (*PORT_FLAGS, "-c")
    digest = cache.digest(*files, *files.values(), _compiler("lsoda"), *flags, _cpu())
    target = cache.folder("native") / f"lsoda_port_{digest}.o"
    if not target.exists():
        _compile(target, _compiler("lsoda"), files, (*flags, "-o", "{tmp}/out",
                                                     "{tmp}/lsoda_port.cpp"))
    return target


def _cpu():
    """The processor the library is built for (-march=native): part of the cache key, so that a
    cache folder shared between machines never loads code built for another CPU."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            model = next((line for line in fh if line.startswith("model name")), "")
    except OSError:
        model = ""
    return f"{platform.machine()} {platform.processor()} {model.strip()}"


@functools.cache
def library(key, method="dop853"):
    """The loaded shared library of closed-loop structure ``key`` integrated by ``method``
    (compiled if not cached): its entry points ``integrate``, ``geometry_rows``, ``gain_rows``
    and ``feature_loop``, the row width ``n`` (state and integrals) and the layout of the
    geometry signals."""
    if method not in METHODS:
        raise ValueError(f"unknown compiled method {method!r}; expected one of {METHODS}")
    files, defines = _sources(key, method)
    port = (str(_port_object()),) if method == "lsoda" else ()
    digest = cache.digest(*files, *files.values(), *port, repr(sorted(defines.items())),
                          _compiler(method), *FLAGS[method], _cpu())
    target = cache.folder("native") / f"closed_loop_{method}_{digest}.so"
    if not target.exists():
        # The generated system is C whichever language the driver is in.
        _compile(target, _compiler(method), files, (
            *FLAGS[method], *(f"-D{k}={v}" for k, v in defines.items()), "-o", "{tmp}/out",
            f"{{tmp}}/{_DRIVERS[method][0]}", *port, "-x", "c", "{tmp}/pvs_system.c", "-lm"))
        write_text(str(target.with_suffix(".c")), files["pvs_system.c"])   # kept for a reader
    lib = ctypes.CDLL(str(target))
    dbl = np.ctypeslib.ndpointer(dtype=np.float64, flags="C_CONTIGUOUS")
    longs = ctypes.POINTER(ctypes.c_long)
    head = [dbl, dbl, ctypes.c_int, dbl, ctypes.c_double, ctypes.c_double, ctypes.c_long]
    if method == "dop853":
        fn = lib.pvs_integrate
        fn.argtypes = [*head, ctypes.c_int, dbl, longs, ctypes.POINTER(ctypes.c_int)]
    else:
        fn = lib.pvs_integrate_lsoda
        fn.argtypes = [*head, dbl, longs, ctypes.POINTER(ctypes.c_int)]
    fn.restype = ctypes.c_int
    rows = lib.pvs_geometry_rows
    rows.argtypes = [ctypes.c_int, dbl, ctypes.c_int, dbl, ctypes.c_int, dbl, dbl]
    rows.restype = None
    gain = lib.pvs_gain_rows
    gain.argtypes = [ctypes.c_int, dbl, ctypes.c_int, dbl, dbl, dbl]
    gain.restype = None
    loop = lib.pvs_feature_loop_rows
    loop.argtypes = [ctypes.c_int, dbl, dbl, dbl, dbl, dbl]
    loop.restype = None
    g = system(*key).geometry
    split = np.cumsum([0] + [g.numel_out(i) for i in range(g.n_out())])
    return SimpleNamespace(integrate=fn, geometry_rows=rows, gain_rows=gain, feature_loop=loop,
                           n=defines["PVS_NX"] + defines["PVS_NQ"],
                           geometry_names=tuple(g.name_out()), geometry_split=split)


@functools.cache
def available(method="dop853"):
    """Whether ``method``'s compiled integrator can be built here (tried once per process)."""
    try:
        library(("proof", "ideal", "exact", "paper"), method)
    except NativeError:
        return False
    return True


def preferred():
    """The compiled method ``auto`` uses: lsoda, else dop853 (no C++ compiler), else None (no C
    compiler)."""
    return next((m for m in ("lsoda", "dop853") if available(m)), None)


def integrate(key, x0, p, t, rtol, atol, max_steps=MAX_STEPS, stop_stiff=False,
              method="dop853"):
    """Integrate state and integrals (which start at 0) over the increasing grid ``t``.

    Returns (rows, status, stats): ``rows`` has one row per grid point reached (state then
    integrals), ``status`` 0 (done), -1 (non-finite values, step-size underflow, or LSODA's
    repeated error-test or corrector failures), -2 (``max_steps`` reached) or, for dop853 with
    ``stop_stiff``, -3 (the loop is stiff: Hairer's test, step size limited by stability, where
    an explicit method wastes its steps); ``stats`` = {nsteps, nfev, nreject} (dop853) or
    {nsteps, nfev, njev, method} (lsoda; method of the last step, "adams" or "bdf").
    """
    lib = library(key, method)
    t = np.ascontiguousarray(t, dtype=float)
    y0 = np.zeros(lib.n)
    y0[:len(x0)] = x0
    p = np.ascontiguousarray(p, dtype=float)
    out = np.empty((len(t), lib.n))
    stats = (ctypes.c_long * 4)()
    status = ctypes.c_int(0)
    common = (y0, p, len(t), t, rtol, atol, max_steps)
    if method == "dop853":
        k = lib.integrate(*common, int(stop_stiff), out, stats, ctypes.byref(status))
    else:
        k = lib.integrate(*common, out, stats, ctypes.byref(status))
    info = dict(zip(_STATS[method], stats))
    if method == "lsoda":
        info["method"] = {1: "adams", 2: "bdf"}.get(info["method"], "none")
    return out[:k], status.value, info


def geometry(key, t, rows, p, method="dop853"):
    """``closed_loop.system(*key).geometry`` at every row of ``integrate``'s output, in C:
    {name: array (rows, size)} for the names of ``closed_loop.GEOMETRY_NAMES``."""
    lib = library(key, method)
    rows = np.ascontiguousarray(rows, dtype=float)
    split = lib.geometry_split
    out = np.empty((len(rows), split[-1]))
    lib.geometry_rows(len(rows), np.ascontiguousarray(t, dtype=float), 1, rows, rows.shape[1],
                      np.ascontiguousarray(p, dtype=float), out)
    return {name: out[:, a:b]
            for name, a, b in zip(lib.geometry_names, split[:-1], split[1:])}


def gain_diagonal(key, xi, xi_d, gains, method="dop853"):
    """diag K(xi) of the variant ``key[0]`` (``functions().gain_matrix``) at the points ``xi``
    (array (n, 2)), in C: array (n, 2)."""
    lib = library(key, method)
    xi = np.ascontiguousarray(xi, dtype=float)
    out = np.empty((len(xi), 2))
    lib.gain_rows(len(xi), xi, 2, np.ascontiguousarray(xi_d, dtype=float),
                  np.ascontiguousarray(gains, dtype=float), out)
    return out


def feature_loop(key, xi_d, camera, gains, Kc, method="dop853"):
    """(A, B) of ``linear.feature_loop`` for the variant ``key[0]``, in C."""
    lib = library(key, method)
    out = np.empty(8)
    lib.feature_loop(1, *(np.ascontiguousarray(a, dtype=float) for a in (xi_d, camera, gains, Kc)),
                     out)
    return out[:4].reshape(2, 2, order="F"), out[4:].reshape(2, 2, order="F")
