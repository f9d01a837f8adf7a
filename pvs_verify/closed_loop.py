"""The continuous closed loop as one casadi ODE: unicycle (1), dynamic model (29), camera (4),
kinematic law (23), dynamic compensation (30) with mu_ref_dot by automatic differentiation along
the closed loop, and the target-velocity source (exact, or a continuous alpha-beta observer).

One system is built per structural choice (variant, dynamics, estimator, camera model) and cached;
all numbers enter as the parameter vector, so sweeps reuse the same compiled objects.
"""

import functools
from types import SimpleNamespace

import casadi as ca
import numpy as np

from derivations.dynamics import PIONEER_PARAMETERS

from . import target as target_motion
from .functions import compensation_vector, functions, gain_vector

__all__ = ["system", "structure", "parameter_vector", "initial_state", "PARAMETER_LAYOUT",
           "OUTPUT_NAMES", "INTEGRAL_NAMES"]

#: Layout of the parameter vector p (name, length).
PARAMETER_LAYOUT = (("camera", 2), ("xi_d", 2), ("gains", 8), ("Kc", 2), ("theta", 6),
                    ("compensation", 4), ("target", target_motion.N_PARAMETERS),
                    ("observer", 2), ("t0", 1))
OUTPUT_NAMES = ("xi", "xi_tilde", "mu", "mu_ref", "mu_r", "v_xi", "v_T", "v_T_used", "target",
                "camera_xz", "mu_ref_dot", "lambda_M")
#: The signals the geometry checks and the inequality checker need (lambda_M: lambda_min(M)).
GEOMETRY_NAMES = ("xi", "xi_tilde", "camera_xz", "lambda_M")
#: Running integrals from 0 to t, integrated with the state (extra states of the compiled
#: integrators, or cvodes quadratures).
INTEGRAL_NAMES = ("supply", "v_sq", "mu_tilde_sq", "v_mu_tilde", "xi_tilde_sq", "w_sq", "v_w")


def _split(p):
    out, i = {}, 0
    for name, n in PARAMETER_LAYOUT:
        out[name] = p[i:i + n]
        i += n
    return out


def structure(s):
    """The structural choices of a Scenario that select its :func:`system` (and compiled
    library): (variant, dynamics, estimator, camera model)."""
    return (s.controller.variant, s.robot.dynamics, s.estimator.kind, s.camera.model)


def parameter_vector(s, t0=0.0):
    """The numeric parameter vector of a Scenario (and a time offset ``t0``)."""
    c = s.controller
    T = s.camera.period
    observer = (s.estimator.alpha / T, s.estimator.beta / T ** 2)   # continuous alpha-beta limit
    return np.concatenate([
        [s.camera.f, s.camera.D], c.xi_d, gain_vector(c), c.Kc,
        PIONEER_PARAMETERS[s.robot.parameters], compensation_vector(c),
        target_motion.parameters(s.target), observer, [t0]]).astype(float)


def camera_to_world(pose, xc, zc):
    """World position of a camera-frame point (x to the right, z along the heading)."""
    th = pose[2]
    return ca.vertcat(pose[0] + xc * ca.sin(th) + zc * ca.cos(th),
                      pose[1] - xc * ca.cos(th) + zc * ca.sin(th))


def world_to_camera_velocity(pose, vw):
    """(10): a world velocity expressed in the camera frame, robot held still."""
    th = pose[2]
    return ca.vertcat(vw[0] * ca.sin(th) - vw[1] * ca.cos(th), vw[0] * ca.cos(th) + vw[1] * ca.sin(th))


def reconstruct_target(pose, xi, camera):
    """Target centre in the world from the features by inverting (4): z = f D / d_m, x = x_m D / d_m."""
    zc = camera[0] * camera[1] / xi[1]
    xc = xi[0] * camera[1] / xi[1]
    return camera_to_world(pose, xc, zc)


@functools.cache
def system(variant="proof", dynamics="pioneer3dx", estimator="exact", camera_model="paper"):
    """The closed loop: ``ode`` Function (t, x, p) -> x_dot and ``outputs`` (t, x, p) -> signals."""
    fn = functions()
    n_state = 3 + (2 if dynamics == "pioneer3dx" else 0) + (4 if estimator == "alpha-beta" else 0)
    t, x = ca.SX.sym("t"), ca.SX.sym("x", n_state)
    p = ca.SX.sym("p", sum(n for _, n in PARAMETER_LAYOUT))
    q = _split(p)
    pose = x[0:3]
    i = 3
    mu_state = None
    if dynamics == "pioneer3dx":
        mu_state, i = x[i:i + 2], i + 2
    est = x[i:i + 4] if estimator == "alpha-beta" else None

    tau = t + q["t0"]
    target = target_motion.position(tau, q["target"])
    v_world = ca.jtimes(target, t, ca.SX(1.0))                          # exact dp/dt
    camera_fn = fn.features if camera_model == "paper" else fn.silhouette
    xi, cam_xz = camera_fn(pose, target, q["camera"])
    v_T = world_to_camera_velocity(pose, v_world)
    if est is not None:
        z = reconstruct_target(pose, xi, q["camera"])
        residual = z - est[0:2]
        est_dot = ca.vertcat(est[2:4] + q["observer"][0] * residual, q["observer"][1] * residual)
        v_used = world_to_camera_velocity(pose, est[2:4])
    else:
        est_dot, v_used = ca.SX(0, 1), v_T
    mu_ref, v_xi = fn.kinematic[variant](xi, q["xi_d"], v_used, q["camera"], q["gains"], q["Kc"])

    def unicycle(mu):                                                   # (1)
        return ca.vertcat(mu[0] * ca.cos(pose[2]), mu[0] * ca.sin(pose[2]), mu[1])

    if mu_state is None:
        mu, mu_dot = mu_ref, ca.SX(0, 1)
        pose_dot = unicycle(mu)
        mu_ref_dot, mu_r = ca.SX.zeros(2), mu_ref
    else:
        mu = mu_state
        pose_dot = unicycle(mu)
        # d/dt mu_ref along the closed loop: mu_ref depends on the pose, the observer and t.
        observer = [] if est is None else [(est, est_dot)]
        depends = ca.vertcat(pose, *[e for e, _ in observer], t)
        rates = ca.vertcat(pose_dot, *[r for _, r in observer], ca.SX(1.0))
        mu_ref_dot = ca.jtimes(mu_ref, depends, rates)
        mu_r = fn.compensation(mu, mu_ref, mu_ref_dot, q["theta"], q["compensation"])   # (30)
        mu_dot = fn.dynamics(mu, mu_r, q["theta"])                                      # (29)
    ode = ca.vertcat(pose_dot, mu_dot, est_dot)
    lam = fn.lambda_min_M[variant](xi, q["xi_d"], q["gains"], q["camera"])
    signals = [xi, xi - q["xi_d"], mu, mu_ref, mu_r, v_xi, v_T, v_used, target, cam_xz, mu_ref_dot,
               lam]
    # Integrands of the passivity and L2 inequalities (Section 4), integrated as quadratures.
    feedforward = fn.feedforward(xi, q["camera"])                       # J^-1 J_T
    mu_tilde = mu - mu_ref                                              # (31)
    w = mu_tilde + feedforward @ (v_T - v_used)                         # Section 4.6
    xi_tilde = xi - q["xi_d"]
    quad = ca.vertcat(ca.dot(v_xi, mu + feedforward @ v_T), ca.dot(v_xi, v_xi),
                      ca.dot(mu_tilde, mu_tilde), ca.dot(v_xi, mu_tilde),
                      ca.dot(xi_tilde, xi_tilde), ca.dot(w, w), ca.dot(v_xi, w))
    return SimpleNamespace(
        t=t, x=x, p=p, ode=ode, quad=quad, n_state=n_state, variant=variant, dynamics=dynamics,
        estimator=estimator, camera_model=camera_model,
        rhs=ca.Function("closed_loop", [t, x, p], [ode], ["t", "x", "p"], ["x_dot"]),
        outputs=ca.Function("signals", [t, x, p], signals, ["t", "x", "p"], list(OUTPUT_NAMES)),
        geometry=ca.Function("geometry", [t, x, p], [xi, xi - q["xi_d"], cam_xz, lam],
                             ["t", "x", "p"], list(GEOMETRY_NAMES)))


def initial_state(s):
    """Robot pose, then (v, omega) with the Pioneer dynamics, then the observer (target at its
    reconstructed position, velocity 0) with the alpha-beta estimator."""
    parts = [list(s.robot.pose)]
    if s.robot.dynamics == "pioneer3dx":
        parts.append(list(s.robot.velocity))
    if s.estimator.kind == "alpha-beta":
        parts.append([*s.target.position, 0.0, 0.0])
    return np.concatenate(parts).astype(float)
