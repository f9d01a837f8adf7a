"""The generated closed-loop program (``pvs_closed_loop.c``, written by :func:`codegen.generate`)
built with the strict flags, run, and compared with the Python sampled simulation of the same
scenario: whether the C controller reproduces the scenario's closed loop.

The program models what the C needs to show the controller: the Pioneer 3-DX plant (RK4 at
1 ms), the paper's camera features (4), the exact target velocity, one camera frame per control
period, no pixel noise; the comparison runs the Python loop (cvodes) with the same settings. The
two plants agree to ~1e-8 (RK4's error at 1 ms against cvodes at rtol 1e-9), so a state
difference above :data:`TOLERANCE` is a different closed loop, not integration error.
"""

from __future__ import annotations

import csv
import io
import os
import shutil
import subprocess
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ..model.choices import CameraModel, Dynamics, EstimatorKind, Mode
from ..compiled.codegen import BASENAME, PROGRAM, generate
from ..compiled.integrators import NativeError, c_compiler, compile_files
from .simulation import simulate

if TYPE_CHECKING:
    from ..model.scenario import Scenario

__all__ = ["STRICT", "TOLERANCE", "ClosedLoopError", "as_in_c", "build_program", "run_program",
           "reproduce", "reproduce_generated"]

#: The contract's strict flags, with the optimisation the program is built with.
STRICT = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O2")
#: Largest state difference (m, rad, m/s, rad/s) between C and Python that counts as equal.
TOLERANCE = 1e-6
_STATE = ("x", "y", "heading", "v", "omega")


class ClosedLoopError(RuntimeError):
    """The program did not build (a warning under -Werror counts) or failed to run."""


def as_in_c(s: Scenario) -> Scenario:
    """Scenario ``s`` with the settings the C program models: one camera frame per control
    period, no pixel noise, the exact target velocity, the sampled mode."""
    return s.with_(camera={"period": s.controller.period, "noise": 0.0},
                   estimator={"kind": EstimatorKind.EXACT},
                   simulation={"mode": Mode.SAMPLED})


def build_program(c_dir: str | os.PathLike[str], exe: str | os.PathLike[str] | None = None,
                  cc: str | None = None) -> Path:
    """Compile ``pvs_closed_loop.c`` with ``pvs_controller.c`` of ``c_dir`` (strict flags, any
    warning is an error); returns the executable's path."""
    c_dir = Path(c_dir)
    exe = Path(exe or c_dir / "closed_loop")
    files = {name: (c_dir / name).read_text(encoding="utf-8")
             for name in (PROGRAM, f"{BASENAME}.c", f"{BASENAME}.h", "pvs_params.h")}
    try:
        compile_files(exe, cc or c_compiler(), files,
                      [*STRICT, "-I{tmp}", f"{{tmp}}/{PROGRAM}", f"{{tmp}}/{BASENAME}.c",
                       "-o", "{tmp}/out", "-lm"])
    except NativeError as exc:
        raise ClosedLoopError(str(exc)) from None
    exe.chmod(0o755)
    return exe


def run_program(exe: str | os.PathLike[str], duration: float,
                period: float) -> tuple[dict[str, NDArray[np.float64]], int, str]:
    """Run the program; returns (rows as {column: array}, exit code, stderr)."""
    try:
        proc = subprocess.run([str(exe), repr(float(duration)), repr(float(period))],
                              capture_output=True, text=True, timeout=600, check=False)
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise ClosedLoopError(f"{exe}: {exc}") from None
    if proc.returncode not in (0, 1):
        raise ClosedLoopError(f"{exe} exited {proc.returncode}: {proc.stderr.strip()}")
    rows = list(csv.DictReader(io.StringIO(proc.stdout)))
    columns = {k: np.array([float(r[k]) for r in rows]) for k in (rows[0] if rows else ())}
    return columns, proc.returncode, proc.stderr.strip()


def reproduce(s: Scenario, c_dir: str | os.PathLike[str],
              exe: str | os.PathLike[str] | None = None) -> dict[str, Any]:
    """Whether the C closed loop in ``c_dir`` (generated for ``s``) reproduces ``s`` run by the
    Python sampled loop with the settings of :func:`as_in_c`.

    Returns
    -------
    dict
        ``agree`` (True, False, or None where the program does not model the scenario:
        another robot model or camera model), ``rows`` (C, Python), ``state_error`` (largest
        difference of the state, mixed units: m, rad, m/s, rad/s), ``command_error`` (of the
        commands v_r, omega_r), ``c_stop`` (the program's message where the geometry ended its
        run), ``message``.
    """
    if s.robot.dynamics is not Dynamics.PIONEER3DX or s.camera.model is not CameraModel.PAPER:
        return {"agree": None, "message": "not reproduced: the C program models the Pioneer "
                "3-DX dynamics and the paper's camera features"}
    s = as_in_c(s)
    exe = exe or build_program(c_dir)
    rows, code, stderr = run_program(exe, s.duration, s.controller.period)
    py = simulate(s)
    n_c, n_py = len(rows.get("t", ())), len(py.t)
    out: dict[str, Any] = {"rows": [n_c, n_py], "c_stop": stderr if code == 1 else "",
                           "state_error": None, "command_error": None}
    if n_c != n_py or (code == 1) != (py.status != 0):
        out.update(agree=False, message=f"the C run has {n_c} rows ({stderr or 'to the end'}), "
                   f"the Python run {n_py} ({py.message})")
        return out
    c_state = np.column_stack([rows[k] for k in _STATE])
    c_cmd = np.column_stack([rows["v_r"], rows["omega_r"]])
    state_err = float(np.abs(c_state - py.state[:, :5]).max()) if n_c else 0.0
    cmd_err = float(np.abs(c_cmd - py.mu_r).max()) if n_c else 0.0
    agree = max(state_err, cmd_err) <= TOLERANCE
    out.update(agree=agree, state_error=state_err, command_error=cmd_err,
               message=f"{n_c} periods of {s.controller.period:g} s, state within "
                       f"{state_err:.1e}, commands within {cmd_err:.1e} of the Python loop "
                       f"({'<=' if agree else '>'} {TOLERANCE:g})")
    return out


def reproduce_generated(s: Scenario, folder: str | os.PathLike[str],
                        origin: str = "a reproduction") -> dict[str, Any]:

    """:func:`reproduce` with the C generated for ``s`` into ``folder`` first; a program that
    does not build (a warning counts) or fails to run is ``agree`` False with the compiler's or
    the program's words; without a C compiler it is ``agree`` None (not decided)."""
    generate(str(folder), s, origin)
    if shutil.which(c_compiler()) is None:
        return {"agree": None, "message": f"not run: no C compiler {c_compiler()!r} here"}
    try:
        return reproduce(s, folder)
    except ClosedLoopError as exc:
        lines = str(exc).splitlines()
        said = next((ln for ln in lines[1:] if "error" in ln or "warning" in ln), lines[-1])
        return {"agree": False, "message": "did not build or run: " + said.strip()[:300]}
