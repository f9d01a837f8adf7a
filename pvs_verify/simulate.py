"""Simulating a scenario: continuous (the setting of the theorems) or sampled-data (Section 5).

The result mirrors scipy's ``solve_ivp``: ``t``, the signals, ``status``, ``message``, ``success``.
A run that stops early (target out of view, behind the camera, robot at the target, integration
failure) ends with a non-zero status and never counts as a success.
"""

import functools
import math
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from derivations.dynamics import PIONEER_PARAMETERS

from . import native
from . import target as target_motion
from .closed_loop import (GEOMETRY_NAMES, INTEGRAL_NAMES, OUTPUT_NAMES, initial_state,
                          parameter_vector, reconstruct_target, structure, system,
                          world_to_camera_velocity)
from .functions import compensation_vector, functions, gain_vector, mapped
from .linear import feature_loop_eigenvalues
from .scenario import ROBOT_RADIUS

__all__ = ["simulate", "Result", "STATUS", "summary", "convergence_time"]

STATUS = {0: "reached the end of the simulation", 1: "target left the field of view",
          2: "target behind the camera", 3: "robot reached the target",
          -1: "integration failed"}

#: Continuous runs are integrated in chunks of this many seconds, checking the geometry between.
CHUNK = 2.0


@dataclass
class Result:
    """Trajectories on the output grid (rows = time)."""

    t: np.ndarray
    state: np.ndarray
    signals: dict
    status: int
    message: str
    scenario: object
    extra: dict = field(default_factory=dict)

    @property
    def success(self):
        return self.status == 0

    def __getattr__(self, name):
        signals = self.__dict__.get("signals", {})
        if name in signals:
            return signals[name]
        raise AttributeError(name)

    @property
    def pose(self):
        return self.state[:, :3]

    @property
    def relative(self):
        """Relative posture (d [m], phi [rad]) of the target from the camera frame coordinates."""
        xc, zc = self.signals["camera_xz"][:, 0], self.signals["camera_xz"][:, 1]
        return np.hypot(xc, zc), np.arctan2(xc, zc)


def _geometry_status(s, camera_xz, xi):
    """First grid index where the geometry ends the run, and its status (or None, 0): 2 behind
    the camera, 3 collision, 1 out of the image; at one index, in that order."""
    xc, zc = camera_xz[:, 0], camera_xz[:, 1]
    reach = s.camera.D / 2 + ROBOT_RADIUS
    behind, near = zc <= 0, np.hypot(xc, zc) <= reach
    bad = behind | near | (np.abs(xi[:, 0]) > s.camera.image_width / 2)
    if not bad.any():
        return None, 0
    k = int(np.argmax(bad))
    return k, 2 if behind[k] else 3 if near[k] else 1


@functools.lru_cache(maxsize=64)
def _integrator(key, grid, rtol, atol):
    sys_ = system(*key)
    dae = {"x": sys_.x, "t": sys_.t, "p": sys_.p, "ode": sys_.ode, "quad": sys_.quad}
    # The quadratures take part in the error control, so the integrals carry the tolerances too.
    opts = {"abstol": atol, "reltol": rtol, "max_num_steps": 200000, "quad_err_con": True}
    return ca.integrator("closed_loop", "cvodes", dae, 0.0, list(grid), opts)


def _signals(sys_, t, X, p, full=True):
    """The output signals at the grid points ``t`` (rows of ``X``), parameters ``p``."""
    fn, names = (sys_.outputs, OUTPUT_NAMES) if full else (sys_.geometry, GEOMETRY_NAMES)
    out = mapped(fn, len(t), (2,))(np.asarray(t)[None, :], X.T, p)   # one p for all points
    return {name: np.asarray(v).T for name, v in zip(names, out)}


def _method(requested):
    """(method, note) for ``simulation.integrator = requested``: the one place ``auto`` is
    resolved. ``auto`` is the first compiled method of ``native.METHODS`` that builds here
    (bdf), else cvodes (no working C compiler), with a note saying why."""
    if requested != "auto":
        return requested, {}
    method = native.preferred()
    if method is not None:
        return method, {}
    return "cvodes", {"note": "no working C compiler: cvodes instead of bdf"}


def simulate_continuous(s, full=True):
    """Integrate the continuous closed loop on the output grid (``full=False``: only the signals
    of ``closed_loop.GEOMETRY_NAMES``, which is what the checker needs).

    ``simulation.integrator`` chooses the method: ``bdf`` (variable-order NDF/BDF) or ``dop853``
    (explicit Runge-Kutta), both compiled C (:mod:`.native`), ``cvodes`` (casadi's BDF), or
    ``auto`` (:func:`_method`: bdf, else cvodes). ``Result.extra["integrator"]`` says which one
    ran; a compiled run that stops early says why in ``Result.message``.
    One call covers the whole grid and the geometry is checked afterwards: the run is cut at the
    first grid point where it ends the run. A run whose integration fails keeps the grid points
    reached before (cvodes: integrated again in chunks of :data:`CHUNK` seconds, checking the
    geometry between them, to find where it stops).
    """
    key = structure(s)
    sys_ = system(*key)
    dt = s.simulation.output_step
    n_total = int(round(s.duration / dt))
    t_all = np.arange(n_total + 1) * dt
    x0, p = initial_state(s), parameter_vector(s)
    method, extra = _method(s.simulation.integrator)
    message = None
    if method in native.METHODS:
        rows, code, stats = native.integrate(key, x0, p, t_all, s.simulation.rtol,
                                             s.simulation.atol, method=method)
        extra["stats"] = stats
        if stats.get("stiff"):
            extra["note"] = "the loop is stiff: bdf takes far fewer steps here"
        t, X, Q = t_all[:len(rows)], rows[:, :sys_.n_state], rows[:, sys_.n_state:]
        status = 0 if code == 0 else -1
        if code != 0:
            message = f"{STATUS[-1]}: {native.STATUS_MESSAGES[code]} (integrator status {code})"
    else:
        t, X, Q, status = _cvodes(s, key, sys_, t_all, x0, p)
    extra["integrator"] = method
    if method != "cvodes" and not full:
        signals = native.geometry(key, t, rows[:len(t)], p, method)
    else:
        signals = _signals(sys_, t, X, p, full)
    first, code = _geometry_status(s, signals["camera_xz"], signals["xi"])
    if first is not None:
        status, message = code, None
        t, X, Q = t[:first + 1], X[:first + 1], Q[:first + 1]
        signals = {k: v[:first + 1] for k, v in signals.items()}
    extra["integrals"] = {n: Q[:, i] for i, n in enumerate(INTEGRAL_NAMES)}
    return Result(t, X, signals, status, message or STATUS[status], s, extra=extra)


def _cvodes(s, key, sys_, t_all, x0, p):
    """cvodes over the whole grid in one call, or in chunks if that call fails."""
    n_q = len(INTEGRAL_NAMES)
    F = _integrator(key, tuple(t_all[1:]), s.simulation.rtol, s.simulation.atol)
    try:
        out = F(x0=x0, p=p)
        X, Q = np.asarray(out["xf"]).T, np.asarray(out["qf"]).T
        whole = bool(np.all(np.isfinite(X)) and np.all(np.isfinite(Q)))
    except RuntimeError:
        whole = False
    if whole:
        return t_all, np.vstack([x0, X]), np.vstack([np.zeros(n_q), Q]), 0
    return _chunked(s, key, sys_, t_all, x0)


def _chunked(s, key, sys_, t_all, x):
    """The run in chunks, stopping at the first chunk whose geometry or integration fails."""
    dt = s.simulation.output_step
    n_total = len(t_all) - 1
    times, states, status = [0.0], [x], 0
    integrals, q_end = [np.zeros(len(INTEGRAL_NAMES))], np.zeros(len(INTEGRAL_NAMES))
    per_chunk = max(1, int(round(CHUNK / dt)))
    k = 0
    while k < n_total:
        m = min(per_chunk, n_total - k)
        F = _integrator(key, tuple(np.arange(1, m + 1) * dt), s.simulation.rtol,
                        s.simulation.atol)
        try:
            out = F(x0=x, p=parameter_vector(s, t0=t_all[k]))
        except RuntimeError:
            status = -1
            break
        X, Q = np.asarray(out["xf"]).T, np.asarray(out["qf"]).T + q_end
        if not (np.all(np.isfinite(X)) and np.all(np.isfinite(Q))):
            status = -1
            break
        chunk_t = t_all[k + 1:k + m + 1]
        times.extend(chunk_t)
        states.extend(X)
        integrals.extend(Q)
        q_end, x, k = Q[-1], X[-1], k + m
        sig = _signals(sys_, chunk_t, X, parameter_vector(s), full=False)
        if _geometry_status(s, sig["camera_xz"], sig["xi"])[0] is not None:
            break                                      # the caller cuts at the exact point
    return np.asarray(times), np.asarray(states), np.asarray(integrals), status


# --------------------------------------------------------------------------- sampled data

@functools.lru_cache(maxsize=8)
def _plant_step(dynamics, period, rtol, atol):
    """Plant over one camera period with the command held: state pose (+ mu), p = [mu_r, theta]."""
    fn = functions()
    n = 5 if dynamics == "pioneer3dx" else 3
    x, p = ca.SX.sym("x", n), ca.SX.sym("p", 8)
    mu_cmd, theta = p[0:2], p[2:8]
    mu = x[3:5] if dynamics == "pioneer3dx" else mu_cmd
    pose_dot = ca.vertcat(mu[0] * ca.cos(x[2]), mu[0] * ca.sin(x[2]), mu[1])
    ode = ca.vertcat(pose_dot, fn.dynamics(mu, mu_cmd, theta)) if n == 5 else pose_dot
    opts = {"abstol": atol, "reltol": rtol}
    return ca.integrator("plant", "cvodes", {"x": x, "p": p, "ode": ode}, 0.0, period, opts)


@functools.cache
def _target_function():
    t, p = ca.SX.sym("t"), ca.SX.sym("p", target_motion.N_PARAMETERS)
    pos = target_motion.position(t, p)
    return ca.Function("target", [t, p], [pos, ca.jtimes(pos, t, ca.SX(1.0))])


def alpha_beta_step(x, v, z, period, alpha, beta):
    """One alpha-beta update (the casadi Function ``functions().alpha_beta``) on numpy arrays."""
    x_next, v_next = functions().alpha_beta(x, v, z, period, alpha, beta)
    return np.asarray(x_next).ravel(), np.asarray(v_next).ravel()


def simulate_sampled(s, controller=None):
    """Camera frames every ``camera.period``; control every ``controller.period`` (rounded to a
    whole number of frames), zero-order hold, alpha-beta or exact v_T, noise, velocity limits.

    ``controller`` replaces the controller step (same inputs and outputs as
    ``functions().step[variant]``), e.g. the compiled C loaded with ``casadi.external``.
    """
    fn = functions()
    c, cam = s.controller, s.camera
    Tc = cam.period
    ratio = max(1, int(round(c.period / Tc)))
    n = int(round(s.duration / Tc))
    theta = np.asarray(PIONEER_PARAMETERS[s.robot.parameters], dtype=float)
    gains = np.array(gain_vector(c))
    comp = np.array(compensation_vector(c))
    camera = np.array([cam.f, cam.D])
    tp = target_motion.parameters(s.target)
    plant = _plant_step(s.robot.dynamics, Tc, s.simulation.rtol, s.simulation.atol)
    step = controller or fn.step[c.variant]
    target_fn = _target_function()
    measure = fn.features if cam.model == "paper" else fn.silhouette
    rng = np.random.default_rng(cam.seed)
    x = initial_state(s)[: 5 if s.robot.dynamics == "pioneer3dx" else 3]
    est_x = est_v = None
    mu_cmd = np.zeros(2)
    rows = {k: [] for k in ("t", "state", "xi", "xi_meas", "mu", "mu_ref", "mu_r", "v_xi", "v_T",
                            "v_T_used", "target", "camera_xz", "mu_ref_dot")}
    status = 0
    mu_ref = v_xi = mu_ref_dot = np.zeros(2)
    for k in range(n + 1):
        t = k * Tc
        pos, vel = (np.asarray(a).ravel() for a in target_fn(t, tp))
        xi_true, cxz = (np.asarray(a).ravel() for a in measure(x[:3], pos, camera))
        first, code = _geometry_status(s, cxz[None, :], xi_true[None, :])
        if first is not None:
            status = code
            break
        xi = xi_true + (rng.normal(0.0, cam.noise, 2) if cam.noise > 0 else 0.0)
        v_T = np.asarray(world_to_camera_velocity(x[:3], vel)).ravel()
        if s.estimator.kind == "alpha-beta":
            z = np.asarray(reconstruct_target(x[:3], xi, camera)).ravel()
            if est_x is None:
                est_x, est_v = z, np.zeros(2)
            else:
                est_x, est_v = alpha_beta_step(est_x, est_v, z, Tc, s.estimator.alpha,
                                               s.estimator.beta)
            v_used = np.asarray(world_to_camera_velocity(x[:3], est_v)).ravel()
        else:
            v_used = v_T
        mu_meas = x[3:5] if s.robot.dynamics == "pioneer3dx" else mu_cmd
        if k % ratio == 0:
            out = step(xi, c.xi_d, v_used, mu_meas, camera, gains, c.Kc, theta, comp)
            mu_r, mu_ref, mu_ref_dot, v_xi = (np.asarray(a).ravel() for a in out)
            mu_cmd = mu_r if s.robot.dynamics == "pioneer3dx" else mu_ref.copy()
            if s.robot.limits:
                mu_cmd = np.clip(mu_cmd, [-s.robot.max_v, -s.robot.max_omega],
                                 [s.robot.max_v, s.robot.max_omega])
        for name, val in (("t", t), ("state", x.copy()), ("xi", xi_true), ("xi_meas", xi),
                          ("mu", mu_meas.copy()), ("mu_ref", mu_ref), ("mu_r", mu_cmd.copy()),
                          ("v_xi", v_xi), ("v_T", v_T), ("v_T_used", v_used), ("target", pos),
                          ("camera_xz", cxz), ("mu_ref_dot", mu_ref_dot)):
            rows[name].append(val)
        if k == n:
            break
        try:
            x = np.asarray(plant(x0=x, p=np.concatenate([mu_cmd, theta]))["xf"]).ravel()
        except RuntimeError:
            status = -1
            break
        if not np.all(np.isfinite(x)):
            status = -1
            break
    t = np.asarray(rows.pop("t"))
    state = np.asarray(rows.pop("state"))
    signals = {k: np.asarray(v).reshape(len(t), -1) for k, v in rows.items()}
    signals["xi_tilde"] = signals["xi"] - np.asarray(c.xi_d)
    return Result(t, state, signals, status, STATUS[status], s)


def simulate(s, controller=None):
    """Run a scenario in its simulation mode (``controller``: see :func:`simulate_sampled`)."""
    if s.simulation.mode == "sampled":
        return simulate_sampled(s, controller)
    if controller is not None:
        raise ValueError("a replacement controller runs in the sampled mode only")
    return simulate_continuous(s)


def convergence_time(result, tolerance=(5.0, 5.0)):
    """First time after which |xi~_i| <= tolerance_i [px] until the end (NaN if never)."""
    err = np.abs(result.signals["xi_tilde"])
    ok = np.all(err <= np.asarray(tolerance), axis=1)
    if not ok[-1]:
        return math.nan
    bad = np.flatnonzero(~ok)
    return float(result.t[bad[-1] + 1]) if bad.size else float(result.t[0])


def summary(result, tolerance=5.0):
    """The numbers ``pvs-verify simulate`` prints, as a JSON-ready dict."""
    s = result.scenario
    d, phi = result.relative
    conv = convergence_time(result, (tolerance, tolerance))
    return {
        "scenario": s.name, "variant": s.controller.variant, "mode": s.simulation.mode,
        "dynamics": s.robot.dynamics, "estimator": s.estimator.kind, "camera": s.camera.model,
        "status": result.status, "message": result.message, "success": result.success,
        "t_end": float(result.t[-1]), "duration": s.duration,
        "final_error": [float(x) for x in result.signals["xi_tilde"][-1]],
        "final_d": float(d[-1]), "final_phi_deg": float(np.degrees(phi[-1])),
        "convergence_time": None if math.isnan(conv) else conv, "tolerance_px": tolerance,
        # continuous: the method that ran and why (auto's switch); sampled: cvodes per frame
        "integrator": result.extra.get("integrator", "cvodes per camera period"),
        "integrator_note": result.extra.get("note"),
        "integrator_stats": result.extra.get("stats") if result.extra.get("integrator") in
        native.METHODS else None, "rtol": s.simulation.rtol,
        "atol": s.simulation.atol,
        "max_v": float(np.abs(result.signals["mu"][:, 0]).max()),
        "max_omega": float(np.abs(result.signals["mu"][:, 1]).max()),
        "goal_eigenvalues_per_s": sorted(float(np.real(x)) for x in feature_loop_eigenvalues(s)),
    }
