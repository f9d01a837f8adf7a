"""Linear analysis of the kinematic loop about the goal xi = xi_d (perfect velocity tracking)."""

import casadi as ca
import numpy as np

from .functions import GAIN_NAMES, functions

__all__ = ["feature_loop_eigenvalues"]


def feature_loop_eigenvalues(s):
    """Eigenvalues [1/s] of d(xi_dot)/d(xi) at xi_d for xi_dot = J mu_ref(xi), static target.

    The fastest one bounds the sampling period of a stable sampled-data loop: a forward-Euler
    (zero-order hold) discretisation needs |lambda| T < 2.
    """
    fn = functions()
    xi = ca.SX.sym("xi", 2)
    c = s.controller
    camera = [s.camera.f, s.camera.D]
    gains = [c.gains[k] for k in GAIN_NAMES]
    mu_ref, _ = fn.kinematic[c.variant](xi, c.xi_d, ca.DM.zeros(2), camera, gains, c.Kc)
    J, _ = fn.image_jacobian(xi, camera)
    A = ca.Function("A", [xi], [ca.jacobian(J @ mu_ref, xi)])(c.xi_d)
    return np.linalg.eigvals(np.asarray(A))
