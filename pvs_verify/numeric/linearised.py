"""Linear analysis of the kinematic loop about the goal xi = xi_d (perfect velocity tracking):
the linearised loop, as a python-control ``StateSpace`` for its H-infinity norm (imported on
first use; the norm of a loop is kept in the cache folder, so that a run that meets the same
loop again does not import it), and our own KYP passivity test (python-control's
``ispassive`` needs cvxopt)."""

from __future__ import annotations

import functools
import importlib.metadata
import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from derivations.paper_numbers import PIONEER_PARAMETERS
from ..compiled import integrators
from ..model.closed_loop import ClosedLoop, loop_of
from ..model.casadi_functions import functions
from ..runtime import cache
from ..runtime.atomic import write_text

if TYPE_CHECKING:
    from ..model.scenario import Scenario

__all__ = ["feature_loop_eigenvalues", "feature_loop", "state_space", "hinf_norm",
           "kept_hinf_norm", "closed_loop_hinf_norm",
           "passive_state_output", "velocity_dynamics_passive"]


def feature_loop(s: Scenario | ClosedLoop,
                 compiled: bool = True) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(A, B) of xi_dot = J (mu_ref(xi) + w) linearised at xi = xi_d (static target): the
    kinematic loop with the disturbance w of Section 4.6 entering at the velocity input.

    Parameters
    ----------
    s : Scenario or ClosedLoop
    compiled : bool
        Evaluate the Function (``functions().feature_loop``) in the C compiled with the closed
        loop where a compiler works (True), or with casadi (False); both give the same numbers.

    Returns
    -------
    (ndarray (2, 2), ndarray (2, 2))
    """
    loop = loop_of(s)
    method = integrators.preferred() if compiled else None
    if method:
        return integrators.feature_loop_in_c(loop, method)
    A, B = functions().feature_loop[loop.structure.variant](
        *(loop.parts[k] for k in ("xi_d", "camera", "gains", "Kc")))
    return np.asarray(A), np.asarray(B)


def state_space(A: ArrayLike, B: ArrayLike) -> Any:
    """The system x_dot = A x + B w, y = x as a python-control ``StateSpace`` (C = I, D = 0).

    python-control is imported here, on first use, not with this module (its import loads
    scipy.signal and matplotlib.pyplot); the sweep's workers never call this.

    Parameters
    ----------
    A : array (n, n)
        The state matrix.
    B : array (n, m)
        The input matrix.

    Returns
    -------
    control.StateSpace
        The system; its ``poles()`` are the eigenvalues of A.
    """
    import control

    A, B = np.asarray(A, dtype=float), np.asarray(B, dtype=float)
    return control.ss(A, B, np.eye(A.shape[0]), np.zeros((A.shape[0], B.shape[1])))


def hinf_norm(A: ArrayLike, B: ArrayLike, rtol: float = 1e-10) -> float:
    """H-infinity norm of the stable system x_dot = A x + B w, y = x (C = I, D = 0).

    python-control's ``norm(sys, "inf", method="scipy")`` (its Hamiltonian bisection, which
    needs no slycot) on the system as a ``StateSpace``. That method takes square systems only
    (as many inputs as outputs), so B is given zero columns up to n inputs, or the output zero
    rows up to m: neither changes the norm.

    Parameters
    ----------
    A, B : array
        The system, as :func:`state_space` takes it.
    rtol : float
        Relative accuracy of the result.

    Returns
    -------
    float
        The norm; ``inf`` when A has an eigenvalue on (within 1e-8 of) the imaginary axis.
    """
    import control

    A, B = np.asarray(A, dtype=float), np.asarray(B, dtype=float)
    n, m = B.shape
    k = max(n, m)
    B_square = np.hstack([B, np.zeros((n, k - m))])
    C_square = np.vstack([np.eye(n), np.zeros((k - n, n))])
    system = control.ss(A, B_square, C_square, np.zeros((k, k)))
    return float(control.norm(system, "inf", tol=rtol, print_warning=False, method="scipy"))


def kept_hinf_norm(A: ArrayLike, B: ArrayLike, rtol: float = 1e-10) -> float:
    """:func:`hinf_norm`, kept in the cache folder (``<cache>/linear``): an entry is keyed by the
    matrices (their shapes and bytes), ``rtol``, python-control's version and every file of
    the packages, and sealed with its digest (:func:`pvs_verify.runtime.cache.load_entry`: one
    that is missing is computed, one that fails its check is computed again with a note). A run
    that meets a loop it has met before (the default run's six) takes the norm from there and
    does not import python-control.

    Parameters
    ----------
    A, B : array
        The system, as :func:`hinf_norm` takes it.
    rtol : float
        Relative accuracy of the result.

    Returns
    -------
    float
        The norm, as :func:`hinf_norm` gives it.
    """
    A = np.ascontiguousarray(A, dtype=float)
    B = np.ascontiguousarray(B, dtype=float)
    entry_key = cache.key("hinf-norm", _control_version(), A.shape, A.tobytes().hex(), B.shape,
                          B.tobytes().hex(), repr(float(rtol)))

    def build(path: Path) -> None:
        write_text(str(path), json.dumps({"key": entry_key, "norm": repr(hinf_norm(A, B, rtol))}))

    def load(path: Path, fresh: bool) -> float:
        doc = json.loads(path.read_text(encoding="utf-8"))
        if doc["key"] != entry_key:
            raise cache.Unusable("the entry names another key")
        return float(doc["norm"])

    return cache.load_entry(cache.folder("linear") / f"hinf_{entry_key}.json", entry_key,
                            build, load)


@functools.cache
def _control_version():
    """python-control's installed version, or "absent" (read once: about 1 ms a reading)."""
    try:
        return importlib.metadata.version("control")
    except importlib.metadata.PackageNotFoundError:
        return "absent"


def closed_loop_hinf_norm(s: Scenario | ClosedLoop, compiled: bool = True) -> float:
    """H-infinity norm of the kinematic loop linearised at the goal, from w to xi~ (Section 4.6).

    Parameters
    ----------
    s : Scenario or ClosedLoop
    compiled : bool
        See :func:`feature_loop`.

    Returns
    -------
    float
        :func:`hinf_norm` of :func:`feature_loop` (:func:`kept_hinf_norm`: from the cache
        where this loop's norm is kept); infinite with poles on or near the imaginary axis.
    """
    return kept_hinf_norm(*feature_loop(s, compiled))


def passive_state_output(A: ArrayLike, B: ArrayLike) -> bool:
    """Whether x_dot = A x + B u, y = x (square, B invertible) is passive.

    By the Kalman-Yakubovich-Popov lemma the system is passive iff some P = P^T > 0 has
    A^T P + P A <= 0 and P B = C^T = I (Willems, "Dissipative dynamical systems", Arch. Rational
    Mech. Anal. 45 (1972); Khalil, Nonlinear Systems, 3rd ed., Lemma 6.4). With C = I the second
    condition fixes P = B^-1, so the test is exact: B^-1 symmetric positive definite and
    A^T B^-1 + B^-1 A negative semidefinite.
    """
    P = np.linalg.inv(np.asarray(B, dtype=float))
    A = np.asarray(A, dtype=float)
    tol = 1e-12 * max(1.0, np.abs(P).max(), np.abs(A).max())
    if np.abs(P - P.T).max() > tol or np.linalg.eigvalsh((P + P.T) / 2).min() <= 0:
        return False
    return bool(np.linalg.eigvalsh(A.T @ P + P @ A).max() <= tol * np.abs(A.T @ P).max())


def velocity_dynamics_passive(s: Scenario) -> bool:
    """Passivity of (29) linearised at mu = 0, from mu_r to mu: mu_dot = H^-1 (mu_r - F(0) mu)
    (C(0) = 0), by :func:`passive_state_output`."""
    return _passive(s.robot.parameters)


@functools.cache
def _passive(parameters):
    th = PIONEER_PARAMETERS[parameters]
    H_inv = np.diag([1 / th[0], 1 / th[1]])
    F0 = np.diag([th[3], th[5]])
    return passive_state_output(-H_inv @ F0, H_inv)


def feature_loop_eigenvalues(s: Scenario | ClosedLoop) -> NDArray[Any]:
    """Eigenvalues [1/s] of d(xi_dot)/d(xi) at xi_d for xi_dot = J mu_ref(xi), static target.

    The fastest one bounds the sampling period of a stable sampled-data loop: a forward-Euler
    (zero-order hold) discretisation needs |lambda| T < 2.
    """
    return np.linalg.eigvals(feature_loop(s)[0])
