"""The continuous closed loop as one casadi ODE, and the object that carries it for a scenario.

:func:`system` assembles, once per :class:`~pvs_verify.model.choices.Structure`, the unicycle (1),
the dynamic model (29), the camera (4), the kinematic law (23), the dynamic compensation (30) with
mu_ref_dot by automatic differentiation along the closed loop, and the target-velocity source
(exact, or a continuous alpha-beta observer). Every formula is a Function of
:mod:`pvs_verify.model.casadi_functions`; all numbers enter as the parameter vector, so sweeps
reuse the same compiled objects.

:func:`build_loop` turns a scenario into a :class:`ClosedLoop`: the system, its initial state, its
parameter vector and output grid, built once and handed down to the integrators and the checker.
:func:`parameters` is the one conversion of a scenario's numbers into the Functions' inputs.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, replace
from types import SimpleNamespace
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from derivations.paper_numbers import COMPENSATION_NAMES, GAIN_NAMES, PIONEER_PARAMETERS
from derivations.controller_choices import UserLaw
from . import target_motion
from .choices import CameraModel, Dynamics, Integrator, Structure
from .casadi_functions import functions

if TYPE_CHECKING:
    from derivations.controller_choices import Variant
    from .scenario import Scenario

__all__ = ["ClosedLoop", "build_loop", "loop_of", "system", "plant", "structure", "parameters",
           "parameter_vector", "initial_state", "PARAMETER_LAYOUT", "layout", "gain_names", "OUTPUT_NAMES", "GEOMETRY_NAMES",
           "INTEGRAL_NAMES"]

#: Layout of the parameter vector p (name, length) of the built-in controllers; a user's
#: controller has its own gains after the paper's eight (:func:`layout`).
PARAMETER_LAYOUT = (("camera", 2), ("xi_d", 2), ("gains", 8), ("Kc", 2), ("theta", 6),
                    ("compensation", 4), ("target", target_motion.N_PARAMETERS),
                    ("observer", 2), ("t0", 1))


def layout(law: Variant | UserLaw) -> tuple[tuple[str, int], ...]:
    """The parameter layout of a controller (a Variant or a UserLaw): :data:`PARAMETER_LAYOUT`
    with ``gains`` of length 8 plus the user's own gains."""
    extra = len(law.gain_names) if isinstance(law, UserLaw) else 0
    return tuple((name, n + extra if name == "gains" else n) for name, n in PARAMETER_LAYOUT)


def gain_names(law: Variant | UserLaw) -> tuple[str, ...]:
    """The names of a controller's ``gains`` input, in order: the paper's eight, then a
    user's own in declared order."""
    return (*GAIN_NAMES, *(law.gain_names if isinstance(law, UserLaw) else ()))
OUTPUT_NAMES = ("xi", "xi_tilde", "mu", "mu_ref", "mu_r", "v_xi", "v_T", "v_T_used", "target",
                "camera_xz", "mu_ref_dot", "lambda_M")
#: The signals the geometry checks and the inequality checker need (lambda_M: lambda_min(M)).
GEOMETRY_NAMES = ("xi", "xi_tilde", "camera_xz", "lambda_M")
#: Running integrals from 0 to t, integrated with the state (extra states of the compiled
#: integrators, or cvodes quadratures).
INTEGRAL_NAMES = ("supply", "v_sq", "mu_tilde_sq", "v_mu_tilde", "xi_tilde_sq", "w_sq", "v_w")


def structure(s: Scenario) -> Structure:
    """The structural choices of a Scenario that select its :func:`system` (and compiled
    library)."""
    return Structure(s.controller.law, s.robot.dynamics, s.estimator.kind, s.camera.model)


def parameters(s: Scenario, t0: float = 0.0) -> dict[str, NDArray[np.float64]]:
    """A scenario's numbers as the named inputs of the Functions (the one place a scenario is
    turned into vectors).

    Parameters
    ----------
    s : Scenario
    t0 : float
        Time offset [s] of the target motion (a run started at t0).

    Returns
    -------
    dict of numpy arrays
        One entry per name of :data:`PARAMETER_LAYOUT`: camera [f px, D m], xi_d [px], gains of
        (55), Kc of (23), theta of (29), compensation of (32), target motion, the continuous
        alpha-beta observer gains (alpha / T, beta / T^2) and t0.
    """
    c, e, T = s.controller, s.estimator, s.camera.period
    parts = {"camera": [s.camera.f, s.camera.D], "xi_d": c.xi_d,
             "gains": [c.gains[k] for k in gain_names(c.law)], "Kc": c.Kc,
             "theta": PIONEER_PARAMETERS[s.robot.parameters],
             "compensation": [c.compensation[k] for k in COMPENSATION_NAMES],
             "target": target_motion.motion_parameters(s.target),
             "observer": [e.alpha / T, e.beta / T ** 2], "t0": [t0]}
    return {name: np.asarray(parts[name], dtype=float).reshape(n)
            for name, n in layout(c.law)}


def parameter_vector(s: Scenario, t0: float = 0.0) -> NDArray[np.float64]:
    """The numeric parameter vector p of a Scenario: :func:`parameters` in layout order."""
    return np.concatenate(list(parameters(s, t0).values()))


def _split(p, law):
    out, i = {}, 0
    for name, n in layout(law):
        out[name] = p[i:i + n]
        i += n
    return out


@functools.cache
def system(key: Structure = Structure()) -> SimpleNamespace:
    """The closed loop of a :class:`~pvs_verify.model.choices.Structure`: ``rhs`` (t, x, p) ->
    x_dot, ``outputs`` (t, x, p) -> the signals of :data:`OUTPUT_NAMES`, ``geometry`` (the signals
    of
    :data:`GEOMETRY_NAMES`), and the integrands ``quad`` of :data:`INTEGRAL_NAMES`."""
    key = Structure(*key)
    variant, dynamics, estimator, camera_model = key
    fn = functions()
    n_state = 3 + dynamics.n_states + estimator.n_states
    t, x = ca.SX.sym("t"), ca.SX.sym("x", n_state)
    p = ca.SX.sym("p", sum(n for _, n in layout(variant)))
    q = _split(p, variant)
    pose = x[0:3]
    mu_state = x[3:3 + dynamics.n_states] if dynamics.n_states else None
    est = x[3 + dynamics.n_states:] if estimator.n_states else None

    tau = t + q["t0"]
    target = target_motion.position(tau, q["target"])
    v_world = ca.jtimes(target, t, ca.SX(1.0))                          # exact dp/dt
    camera_fn = fn.silhouette if camera_model is CameraModel.SILHOUETTE else fn.features
    xi, cam_xz = camera_fn(pose, target, q["camera"])
    v_T = fn.world_to_camera(pose, v_world)                             # (10)
    if est is not None:
        z = fn.reconstruct_target(pose, xi, q["camera"])
        est_dot = ca.vertcat(*fn.observer(est[0:2], est[2:4], z, q["observer"]))
        v_used = fn.world_to_camera(pose, est[2:4])
    else:
        est_dot, v_used = ca.SX(0, 1), v_T
    mu_ref, v_xi = fn.kinematic[variant](xi, q["xi_d"], v_used, q["camera"], q["gains"], q["Kc"])

    if mu_state is None:
        mu, mu_dot = mu_ref, ca.SX(0, 1)
        pose_dot = fn.unicycle(pose, mu)                                # (1)
        mu_ref_dot, mu_r = ca.SX.zeros(2), mu_ref
    else:
        mu = mu_state
        pose_dot = fn.unicycle(pose, mu)                                # (1)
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
        t=t, x=x, p=p, ode=ode, quad=quad, n_state=n_state, structure=key,
        rhs=ca.Function("closed_loop", [t, x, p], [ode], ["t", "x", "p"], ["x_dot"]),
        outputs=ca.Function("signals", [t, x, p], signals, ["t", "x", "p"], list(OUTPUT_NAMES)),
        geometry=ca.Function("geometry", [t, x, p], [xi, xi - q["xi_d"], cam_xz, lam],
                             ["t", "x", "p"], list(GEOMETRY_NAMES)))


@functools.cache
def plant(dynamics: Dynamics) -> SimpleNamespace:
    """The robot alone with its command held, for the sampled-data loop: state pose (1) (and
    (v, omega) with the dynamic model (29)), p = [mu_r (2), theta (6)]. Returns (x, p, ode)."""
    fn = functions()
    x, p = ca.SX.sym("x", 3 + dynamics.n_states), ca.SX.sym("p", 8)
    mu_cmd, theta = p[0:2], p[2:8]
    mu = x[3:5] if dynamics.n_states else mu_cmd
    pose_dot = fn.unicycle(x[0:3], mu)                                  # (1)
    ode = ca.vertcat(pose_dot, fn.dynamics(mu, mu_cmd, theta)) if dynamics.n_states else pose_dot
    return SimpleNamespace(x=x, p=p, ode=ode)


def initial_state(s: Scenario) -> NDArray[np.float64]:
    """Robot pose, then (v, omega) with the Pioneer dynamics, then the observer (target at its
    reconstructed position, velocity 0) with the alpha-beta estimator."""
    parts = [list(s.robot.pose)]
    if s.robot.dynamics.n_states:
        parts.append(list(s.robot.velocity))
    if s.estimator.kind.n_states:
        parts.append([*s.target.position, 0.0, 0.0])
    return np.concatenate(parts).astype(float)


@dataclass(frozen=True, eq=False)
class ClosedLoop:
    """One scenario's closed loop, built once (:func:`build_loop`) and handed to the integrators
    and the checker.

    Attributes
    ----------
    scenario : Scenario
    structure : Structure
        Selects :attr:`system` (and the compiled library).
    system : types.SimpleNamespace
        :func:`system` of the structure.
    x0 : ndarray
        Initial state (:func:`initial_state`).
    parts : dict
        The scenario's numbers by input name (:func:`parameters`).
    p : ndarray
        The parameter vector (``parts`` in layout order).
    grid : ndarray
        Output times 0, dt, ..., duration [s].
    rtol, atol : float
        Tolerances of the integration.
    resolved : (Integrator, dict) or None
        The method ``simulation.integrator`` resolves to and its note, once resolved
        (``simulation.resolve_method``); None: resolved at every run.
    """

    scenario: Scenario
    structure: Structure
    system: SimpleNamespace
    x0: NDArray[np.float64]
    parts: dict[str, NDArray[np.float64]]
    p: NDArray[np.float64]
    grid: NDArray[np.floating[Any]]
    rtol: float
    atol: float
    resolved: tuple[Integrator, dict[str, Any]] | None = None

    @property
    def n_state(self) -> int:
        return self.system.n_state

    def tightened(self, factor: float) -> ClosedLoop:
        """The same loop with both tolerances divided by ``factor``.

        Parameters
        ----------
        factor : float
            What rtol and atol are divided by.

        Returns
        -------
        ClosedLoop
            The tightened copy.
        """
        return replace(self, rtol=self.rtol / factor, atol=self.atol / factor)

    def starting_at(self, t0: float) -> NDArray[np.float64]:
        """The parameter vector of the loop restarted at time ``t0`` [s].

        Parameters
        ----------
        t0 : float
            The time [s] the restarted loop starts at.

        Returns
        -------
        numpy.ndarray
            A copy of ``p`` whose last entry is ``t0``.
        """
        p = self.p.copy()
        p[-1] = t0
        return p


def loop_of(s: Scenario | ClosedLoop) -> ClosedLoop:
    """``s`` itself if it is a :class:`ClosedLoop`, else the loop of the scenario ``s``
    (:func:`build_loop`): for the functions that accept either."""
    return s if isinstance(s, ClosedLoop) else build_loop(s)


def build_loop(s: Scenario) -> ClosedLoop:

    """The :class:`ClosedLoop` of a scenario in the continuous mode, built once.

    Parameters
    ----------
    s : Scenario

    Returns
    -------
    ClosedLoop
        The system of its structure (unicycle (1), camera (4), kinematic law (23), dynamics
        (29) with compensation (30), target-velocity source), initial state, parameters and
        output grid, at the scenario's tolerances.
    """
    key = structure(s)
    dt = s.simulation.output_step
    n_total = int(round(s.duration / dt))
    parts = parameters(s)
    return ClosedLoop(scenario=s, structure=key, system=system(key), x0=initial_state(s),
                      parts=parts, p=np.concatenate(list(parts.values())),
                      grid=np.arange(n_total + 1) * dt, rtol=s.simulation.rtol,
                      atol=s.simulation.atol)
