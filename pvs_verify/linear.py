"""Linear analysis of the kinematic loop about the goal xi = xi_d (perfect velocity tracking)."""

import functools
import math

import casadi as ca
import numpy as np

from .functions import functions, gain_vector

__all__ = ["feature_loop_eigenvalues", "feature_loop", "closed_loop_hinf_norm",
           "velocity_dynamics_passive"]


@functools.cache
def _loop_matrices(variant):
    """casadi Function (xi_d, camera, gains, Kc) -> (A, B) of :func:`feature_loop`."""
    fn = functions()
    xi, xi_d, camera = ca.SX.sym("xi", 2), ca.SX.sym("xi_d", 2), ca.SX.sym("camera", 2)
    gains, Kc = ca.SX.sym("gains", 8), ca.SX.sym("Kc", 2)
    mu_ref, _ = fn.kinematic[variant](xi, xi_d, ca.DM.zeros(2), camera, gains, Kc)
    J, _ = fn.image_jacobian(xi, camera)
    A = ca.substitute(ca.jacobian(J @ mu_ref, xi), xi, xi_d)
    B = ca.substitute(J, xi, xi_d)
    return ca.Function("feature_loop", [xi_d, camera, gains, Kc], [A, B])


def feature_loop(s):
    """(A, B) of xi_dot = J (mu_ref(xi) + w) linearised at xi = xi_d (static target): the
    kinematic loop with the disturbance w of Section 4.6 entering at the velocity input
    (the same Function compiled with the closed loop where a compiler works)."""
    from . import native
    from .closed_loop import structure

    c = s.controller
    args = (c.xi_d, [s.camera.f, s.camera.D], gain_vector(c), c.Kc)
    compiled = native.preferred()
    if compiled:
        return native.feature_loop(structure(s), *args, method=compiled)
    A, B = _loop_matrices(c.variant)(*args)
    return np.asarray(A), np.asarray(B)


def closed_loop_hinf_norm(s):
    """H-infinity norm of the linearised kinematic loop from w to xi_tilde (python-control's
    L-infinity norm, ``linfnorm``; infinite with poles on or near the imaginary axis, as in
    ``control.norm``, whose other checks this skips)."""
    import control

    A, B = feature_loop(s)
    if np.any(np.abs(np.linalg.eigvals(A).real) <= 1e-8):       # np.isclose(., 0)
        return math.inf
    return float(control.linfnorm(control.ss(A, B, np.eye(2), np.zeros((2, 2))))[0])


def velocity_dynamics_passive(s):
    """python-control's passivity test of (29) linearised at mu = 0, from mu_r to mu:
    mu_dot = H^-1 (mu_r - F(0) mu) (C(0) = 0)."""
    return _passive(s.robot.parameters)


@functools.cache
def _passive(parameters):
    import control
    from derivations.dynamics import PIONEER_PARAMETERS

    th = PIONEER_PARAMETERS[parameters]
    H_inv = np.diag([1 / th[0], 1 / th[1]])
    F0 = np.diag([th[3], th[5]])
    return bool(control.ispassive(control.ss(-H_inv @ F0, H_inv, np.eye(2), np.zeros((2, 2)))))


def feature_loop_eigenvalues(s):
    """Eigenvalues [1/s] of d(xi_dot)/d(xi) at xi_d for xi_dot = J mu_ref(xi), static target.

    The fastest one bounds the sampling period of a stable sampled-data loop: a forward-Euler
    (zero-order hold) discretisation needs |lambda| T < 2.
    """
    return np.linalg.eigvals(feature_loop(s)[0])
