"""The sampled-data loop as one compiled function: every camera frame of a run in C.

:func:`pvs_verify.numeric.simulation.simulate_sampled` steps the loop frame by frame in Python (the
reference). Here the same frame (target, camera, stop rule, pixel noise, alpha-beta filter,
the controller every ``ratio`` frames with zero-order hold and limits, then the plant over one
camera period) is one casadi graph, accumulated over all frames (``mapaccum``), generated as C,
compiled once per structure, frame count and flags into the cache folder, and called once per
run. The plant is integrated by classical Runge-Kutta (RK4) on :data:`RK4_STEPS` equal steps
per frame instead of cvodes; the noise is drawn by the same numpy generator in the same order,
so a run agrees with the reference loop to the plant's integration error
(``tests/test_sampled_compiled.py``).
"""

from __future__ import annotations

import shutil
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np

from ..runtime import cache
from ..model import target_motion
from ..model.choices import CameraModel, Dynamics, EstimatorKind
from ..model.closed_loop import initial_state, parameters, plant, structure
from ..model.casadi_functions import functions
from ..model.geometry import stop_conditions
from .integrators import compile_files, c_compiler, compiler_identity, identity_source
from .integrators import load_checked

if TYPE_CHECKING:
    from ..model.scenario import Scenario

#: Compiler flags of the sampled loop.
_FLAGS = ("-O2", "-fPIC", "-shared", "-std=c99")

__all__ = ["RK4_STEPS", "ROW_NAMES", "run_sampled", "frame_function"]

#: RK4 steps of the plant per camera frame.
RK4_STEPS = 32
#: The per-frame rows of a run (as in the reference loop), then the stop code.
ROW_NAMES = ("state", "xi", "xi_meas", "mu", "mu_ref", "mu_r", "v_xi", "v_T", "v_T_used",
             "target", "camera_xz", "mu_ref_dot", "stop")


def _rk4(dynamics):
    """(x, p, h) -> the plant (command held, p = [mu_r, theta]) after :data:`RK4_STEPS` RK4
    steps of h: one camera period for h = period / RK4_STEPS (inputs p and h repeated per
    step, as ``mapaccum`` takes them)."""
    sys_ = plant(dynamics)
    f = ca.Function("plant_ode", [sys_.x, sys_.p], [sys_.ode])
    x, p, h = ca.MX.sym("x", sys_.x.numel()), ca.MX.sym("p", sys_.p.numel()), ca.MX.sym("h")
    k1 = f(x, p)
    k2 = f(x + h / 2 * k1, p)
    k3 = f(x + h / 2 * k2, p)
    k4 = f(x + h * k3, p)
    one = ca.Function("rk4_step", [x, p, h], [x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)])
    return one.mapaccum("plant_period", RK4_STEPS)


def frame_function(s: Scenario) -> ca.Function:
    """The casadi Function of one frame of scenario ``s``'s structure: (k, carry, noise, p) ->
    (carry, row). ``carry`` = [state, est_x, est_v, mu_cmd, mu_ref, mu_ref_dot, v_xi]; ``p``
    as :func:`_frame_parameters`."""
    fn = functions()
    key = structure(s)
    dynamic = s.robot.dynamics is Dynamics.PIONEER3DX
    nx = 3 + s.robot.dynamics.n_states
    n_gains = len(parameters(s)["gains"])
    k, noise = ca.MX.sym("k"), ca.MX.sym("noise", 2)
    carry = ca.MX.sym("carry", nx + 12)
    p = ca.MX.sym("p", 6 + 2 + 2 + n_gains + 2 + 6 + 4 + 8)
    x, est_x, est_v = carry[:nx], carry[nx:nx + 2], carry[nx + 2:nx + 4]
    mu_cmd, mu_ref, mu_ref_dot, v_xi = (carry[nx + 4 + 2 * i:nx + 6 + 2 * i] for i in range(4))
    offsets = np.cumsum([0, 6, 2, 2, n_gains, 2, 6, 4, 8])
    tp, camera, xi_d, gains, Kc, theta, comp, rest = (
        p[offsets[i]:offsets[i + 1]] for i in range(8))
    Tc, ratio, alpha, beta, max_v, max_w, width, limits = (rest[i] for i in range(8))
    t = k * Tc
    pos, vel = target_motion.function()(t, tp)
    measure = fn.silhouette if s.camera.model is CameraModel.SILHOUETTE else fn.features
    xi_true, cxz = measure(x[0:3], pos, camera)
    behind, near, out = stop_conditions(cxz[0], cxz[1], xi_true[0], camera[1], width)
    stop = ca.if_else(behind, 2, ca.if_else(near, 3, ca.if_else(out, 1, 0)))
    xi = xi_true + noise
    v_T = fn.world_to_camera(x[0:3], vel)
    if s.estimator.kind is EstimatorKind.ALPHA_BETA:
        z = fn.reconstruct_target(x[0:3], xi, camera)
        ab_x, ab_v = fn.alpha_beta(est_x, est_v, z, Tc, alpha, beta)
        first = k == 0
        est_x = ca.if_else(first, z, ab_x)
        est_v = ca.if_else(first, ca.MX.zeros(2), ab_v)
        v_used = fn.world_to_camera(x[0:3], est_v)
    else:
        v_used = v_T
    mu_meas = x[3:5] if dynamic else mu_cmd
    new_r, new_ref, new_rate, new_v = fn.step[key.variant](xi, xi_d, v_used, mu_meas, camera,
                                                           gains, Kc, theta, comp)
    control = ca.fmod(k, ratio) == 0
    command = new_r if dynamic else new_ref
    bound = ca.vertcat(max_v, max_w)
    command = ca.if_else(limits > 0, ca.fmin(ca.fmax(command, -bound), bound), command)
    mu_cmd = ca.if_else(control, command, mu_cmd)
    mu_ref = ca.if_else(control, new_ref, mu_ref)
    mu_ref_dot = ca.if_else(control, new_rate, mu_ref_dot)
    v_xi = ca.if_else(control, new_v, v_xi)
    row = ca.vertcat(x, xi_true, xi, mu_meas, mu_ref, mu_cmd, v_xi, v_T, v_used, pos, cxz,
                     mu_ref_dot, stop)
    x_next = _rk4(s.robot.dynamics)(x, ca.repmat(ca.vertcat(mu_cmd, theta), 1, RK4_STEPS),
                                    ca.repmat(Tc / RK4_STEPS, 1, RK4_STEPS))[:, -1]
    return ca.Function("pvs_frame", [carry, k, noise, p],
                       [ca.vertcat(x_next, est_x, est_v, mu_cmd, mu_ref, mu_ref_dot, v_xi),
                        row], ["carry", "k", "noise", "p"], ["carry_next", "row"])


def _frame_parameters(s):
    c, cam, r, e = s.controller, s.camera, s.robot, s.estimator
    n = parameters(s)
    ratio = max(1, int(round(c.period / cam.period)))
    return np.concatenate([n["target"], n["camera"], n["xi_d"], n["gains"], n["Kc"], n["theta"],
                           n["compensation"], [cam.period, ratio, e.alpha, e.beta, r.max_v,
                                               r.max_omega, cam.image_width,
                                               1.0 if r.limits else 0.0]])


def _frames(s):
    return int(round(s.duration / s.camera.period))


#: Loaded runs by (structure text, frames, cache root, compiler).
_LOADED: dict[tuple[Any, ...], Any] = {}


def _library(s, frames):
    """The compiled run of ``frames + 1`` frames for scenario ``s``'s structure: a casadi
    Function loaded from a shared library, built into the cache folder once (keyed by
    :func:`pvs_verify.runtime.cache.key` and checked when loaded:
    :func:`pvs_verify.runtime.cache.load_entry`)."""
    compiler = c_compiler()
    text = _structure_text(s)
    loaded = (text, frames, cache.root(), compiler)
    if loaded in _LOADED:
        return _LOADED[loaded]
    name = "pvs_sampled_run"
    entry_key = cache.key("sampled", text, frames, compiler_identity(compiler), *_FLAGS,
                          RK4_STEPS)
    target = cache.folder("sampled") / f"sampled_{entry_key}.so"

    def build(path):
        run_fn = frame_function(s).mapaccum(name, frames + 1, [0], [0])
        cg = ca.CodeGenerator("pvs_sampled.c", {"with_header": False})
        cg.add(run_fn)
        compile_files(path, compiler, {"pvs_sampled.c": cg.dump() + identity_source(entry_key)},
                      (*_FLAGS, "-o", "{tmp}/out", "{tmp}/pvs_sampled.c", "-lm"))

    def load(path, fresh):
        load_checked(path, entry_key, fresh)          # names itself: then casadi loads it
        if not fresh:
            return ca.external(name, str(path))
        copy = cache.private_copy(path)
        try:
            return ca.external(name, str(copy))
        finally:
            shutil.rmtree(copy.parent, ignore_errors=True)

    _LOADED[loaded] = cache.load_entry(target, entry_key, build, load)
    return _LOADED[loaded]


def _structure_text(s):
    """What the compiled run's graph depends on besides its numbers: the structure (controller,
    dynamics, estimator, camera model) and the length of the gains input."""
    return "/".join(map(str, (*structure(s), len(parameters(s)["gains"]))))


def run_sampled(s: Scenario) -> dict[str, Any]:
    """Scenario ``s`` in the sampled mode through the compiled loop.

    Parameters
    ----------
    s : Scenario

    Returns
    -------
    dict
        ``t`` [s], the rows of :data:`ROW_NAMES` up to the first frame where the geometry
        stops the run (as the reference loop keeps them), and ``status`` (0 or the stop code).

    Raises
    ------
    pvs_verify.compiled.integrators.NativeError
        Without a working C compiler.
    """
    frames = _frames(s)
    lib = _library(s, frames)
    rng = np.random.default_rng(s.camera.seed)
    noise = (rng.normal(0.0, s.camera.noise, (frames + 1, 2)) if s.camera.noise > 0
             else np.zeros((frames + 1, 2)))
    nx = 3 + s.robot.dynamics.n_states
    carry0 = np.zeros(nx + 12)
    carry0[:nx] = initial_state(s)[:nx]
    p = _frame_parameters(s)
    _, rows = lib(carry0, np.arange(frames + 1)[None, :], noise.T, np.tile(p, (frames + 1, 1)).T)
    rows = np.asarray(rows).T
    stops = np.flatnonzero(rows[:, -1] > 0)
    end = int(stops[0]) if stops.size else frames + 1
    status = int(rows[stops[0], -1]) if stops.size else 0
    sizes = (nx, 2, 2, 2, 2, 2, 2, 2, 2, 2, 2, 2, 1)
    split = np.cumsum([0, *sizes])
    out: dict[str, Any] = {name: rows[:end, a:b]
                           for name, a, b in zip(ROW_NAMES, split[:-1], split[1:])}
    out["t"] = np.arange(end) * s.camera.period
    out["status"] = status
    return out
