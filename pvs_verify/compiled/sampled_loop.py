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
from ..model.closed_loop import (PLANT_LAYOUT, ParameterLayout, gain_names, initial_state,
                                 layout, layout_problems, parameters, plant, structure)
from ..model.casadi_functions import functions
from ..model.geometry import stop_code
from ..model.prefilter import prefilter_step
from .integrators import compile_files, c_compiler, compiler_identity, identity_source
from .integrators import load_checked

if TYPE_CHECKING:
    from derivations.controller_choices import UserLaw, Variant
    from ..model.scenario import Scenario

#: Compiler flags of the sampled loop.
_FLAGS = ("-O2", "-fPIC", "-shared", "-std=c99")

__all__ = ["RK4_STEPS", "ROW_NAMES", "FRAME_NAMES", "frame_layout", "run_sampled",
           "frame_function"]

#: RK4 steps of the plant per camera frame.
RK4_STEPS = 32
#: Numbers carried from frame to frame besides the state: the filter's estimate (4) and the
#: held mu_cmd, mu_ref, mu_ref_dot, v_xi and mu_f (2 each).
_CARRIED = 14
#: The per-frame rows of a run (as in the reference loop), then the stop code.
ROW_NAMES = ("state", "xi", "xi_meas", "mu", "mu_ref", "mu_r", "v_xi", "v_T", "v_T_used",
             "target", "camera_xz", "mu_ref_dot", "mu_f", "stop")
#: The sampled loop's own numbers, the block ``frame`` after the continuous loop's layout:
#: camera period [s], camera frames per control period, alpha and beta of the filter, the
#: robot's limits [m/s, rad/s], image width [px], limits on (1) or off (0), the prefilter's
#: bounds [m/s, rad/s] and rate bounds [m/s^2, rad/s^2] (read where it is on).
FRAME_NAMES = ("period", "ratio", "alpha", "beta", "max_v", "max_omega", "image_width",
               "limits", "prefilter_v", "prefilter_omega", "prefilter_a_v", "prefilter_a_omega")


def frame_layout(law: Variant | UserLaw) -> ParameterLayout:
    """The parameter layout of a frame (:func:`frame_function`): the continuous loop's
    (:func:`pvs_verify.model.closed_loop.layout`) and the block ``frame`` of
    :data:`FRAME_NAMES`."""
    return layout(law).extended(("frame", len(FRAME_NAMES)))


def _rk4(dynamics):
    """(x, p, h) -> the plant (command held, p = [mu_r, theta]) after :data:`RK4_STEPS` RK4
    steps of h: one camera period for h = period / RK4_STEPS (inputs p and h repeated per
    step, as ``mapaccum`` takes them)."""
    sys_ = plant(dynamics)
    f = ca.Function("plant_ode", [sys_.x, sys_.p], [sys_.ode])
    x, p, h = ca.MX.sym("x", sys_.x.numel()), PLANT_LAYOUT.symbol("p", ca.MX), ca.MX.sym("h")
    k1 = f(x, p)
    k2 = f(x + h / 2 * k1, p)
    k3 = f(x + h / 2 * k2, p)
    k4 = f(x + h * k3, p)
    one = ca.Function("rk4_step", [x, p, h], [x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)])
    return one.mapaccum("plant_period", RK4_STEPS)


def frame_function(s: Scenario) -> ca.Function:
    """The casadi Function of one frame of scenario ``s``'s structure: (k, carry, noise, p) ->
    (carry, row). ``carry`` = [state, est_x, est_v, mu_cmd, mu_ref, mu_ref_dot, v_xi, mu_f];
    ``p`` in :func:`frame_layout` (:func:`_frame_parameters`). Where the controller's
    prefilter is on (:mod:`pvs_verify.model.prefilter`), (30) tracks mu_f at the prefilter's
    bounded rate; otherwise mu_f is mu_ref and the graph is the one without it."""
    fn = functions()
    key = structure(s)
    dynamic = s.robot.dynamics is Dynamics.PIONEER3DX
    nx = 3 + s.robot.dynamics.n_states
    blocks = frame_layout(s.controller.law)
    measure = fn.silhouette if s.camera.model is CameraModel.SILHOUETTE else fn.features
    problems = layout_problems(blocks, (measure, fn.step[key.variant], fn.dynamics))
    if problems:
        raise ValueError("; ".join(problems))
    k, noise = ca.MX.sym("k"), ca.MX.sym("noise", 2)
    carry = ca.MX.sym("carry", nx + _CARRIED)
    p = blocks.symbol("p", ca.MX)
    x, est_x, est_v = carry[:nx], carry[nx:nx + 2], carry[nx + 2:nx + 4]
    mu_cmd, mu_ref, mu_ref_dot, v_xi, mu_f = (carry[nx + 4 + 2 * i:nx + 6 + 2 * i]
                                              for i in range(5))
    q = blocks.unpack(p)
    tp, camera, xi_d, gains, Kc, theta, comp = (q[name] for name in (
        "target", "camera", "xi_d", "gains", "Kc", "theta", "compensation"))
    frame = dict(zip(FRAME_NAMES, ca.vertsplit(q["frame"])))
    Tc, ratio, alpha, beta = (frame[name] for name in ("period", "ratio", "alpha", "beta"))
    t = k * Tc
    pos, vel = target_motion.function()(t, tp)
    xi_true, cxz = measure(x[0:3], pos, camera)
    stop = stop_code(cxz[0], cxz[1], xi_true[0], camera[1], frame["image_width"])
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
    new_f = new_ref
    if s.controller.prefiltered:
        speeds = ca.vertcat(frame["prefilter_v"], frame["prefilter_omega"])
        rates = ca.vertcat(frame["prefilter_a_v"], frame["prefilter_a_omega"])
        previous = ca.if_else(k == 0, ca.fmin(ca.fmax(mu_meas, -speeds), speeds), mu_f)
        new_f, new_rate = prefilter_step()(previous, new_ref, new_rate, speeds, rates,
                                           ratio * Tc)
        new_r = fn.compensation(mu_meas, new_f, new_rate, theta, comp)
    command = new_r if dynamic else new_f
    bound = ca.vertcat(frame["max_v"], frame["max_omega"])
    command = ca.if_else(frame["limits"] > 0, ca.fmin(ca.fmax(command, -bound), bound), command)
    mu_cmd = ca.if_else(control, command, mu_cmd)
    mu_ref = ca.if_else(control, new_ref, mu_ref)
    mu_ref_dot = ca.if_else(control, new_rate, mu_ref_dot)
    v_xi = ca.if_else(control, new_v, v_xi)
    mu_f = ca.if_else(control, new_f, mu_f)
    row = ca.vertcat(x, xi_true, xi, mu_meas, mu_ref, mu_cmd, v_xi, v_T, v_used, pos, cxz,
                     mu_ref_dot, mu_f, stop)
    held = PLANT_LAYOUT.pack_symbols({"mu_r": mu_cmd, "theta": theta})
    x_next = _rk4(s.robot.dynamics)(x, ca.repmat(held, 1, RK4_STEPS),
                                    ca.repmat(Tc / RK4_STEPS, 1, RK4_STEPS))[:, -1]
    return ca.Function("pvs_frame", [carry, k, noise, p],
                       [ca.vertcat(x_next, est_x, est_v, mu_cmd, mu_ref, mu_ref_dot, v_xi, mu_f),
                        row], ["carry", "k", "noise", "p"], ["carry_next", "row"])


def _frame_parameters(s):
    """The numbers of :func:`frame_function`'s ``p``: the scenario's :func:`parameters` and
    its ``frame`` block."""
    c, cam, r, e = s.controller, s.camera, s.robot, s.estimator
    frame = {"period": cam.period, "ratio": max(1, int(round(c.period / cam.period))),
             "alpha": e.alpha, "beta": e.beta, "max_v": r.max_v, "max_omega": r.max_omega,
             "image_width": cam.image_width, "limits": 1.0 if r.limits else 0.0,
             **{name: getattr(c, name) for name in FRAME_NAMES if name.startswith("prefilter_")}}
    return frame_layout(c.law).pack({**parameters(s),
                                     "frame": [frame[name] for name in FRAME_NAMES]})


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
    return "/".join(map(str, (*structure(s), len(gain_names(s.controller.law)),
                              *(("prefiltered",) if s.controller.prefiltered else ()))))


def _called(lib, carry0, k, noise, p):
    """The rows (one a frame) of the compiled run ``lib`` from ``carry0``, frames ``k``, pixel
    noise ``noise`` and parameters ``p`` (one row a frame each): the Function evaluated on
    numpy's memory through casadi's buffer interface (``Function.buffer``). A frame's
    column of casadi's (column-major) matrices is a row of numpy's (row-major) arrays, so
    nothing is transposed or copied element by element: the ordinary call converts each
    array to a DM and the rows back through Python lists, which took as long as the run. The
    buffers hold a matrix's nonzeros only, so a Function with a structural zero in an input or
    output is called the ordinary way (which fills it in)."""
    args = [np.ascontiguousarray(a, dtype=float) for a in (carry0, k, noise, p)]
    for i, a in enumerate(args):
        rows = (lib.size2_in(i), lib.size1_in(i))        # one row a frame
        if a.shape != rows and not (a.ndim == 1 and 1 in rows and a.size == lib.numel_in(i)):
            raise ValueError(f"sampled run: input {lib.name_in(i)} has shape {a.shape}, "
                             f"the compiled run takes {rows} (one row a frame)")
    if not (all(lib.sparsity_in(i).is_dense() for i in range(lib.n_in()))
            and all(lib.sparsity_out(i).is_dense() for i in range(lib.n_out()))):
        out = lib(*(a.reshape(lib.size2_in(i), lib.size1_in(i)).T for i, a in enumerate(args)))
        return np.asarray(out[1]).T
    buf, run = lib.buffer()
    res = [np.empty((lib.size2_out(i), lib.size1_out(i))) for i in range(lib.n_out())]
    for i, a in enumerate(args):
        buf.set_arg(i, memoryview(a))
    for i, a in enumerate(res):
        buf.set_res(i, memoryview(a))
    run()
    if buf.ret() != 0:
        raise RuntimeError(f"sampled run: the compiled run returned {buf.ret()}")
    return res[1]


def _run_inputs(s):
    """(the compiled run of scenario ``s``, its inputs for :func:`_called`): the first carry
    (the state at t = 0, the filter and held commands at 0), the frames, the pixel noise
    drawn from ``camera.seed`` (zeros without noise) and the parameters, one row a frame."""
    frames = _frames(s)
    rng = np.random.default_rng(s.camera.seed)
    noise = (rng.normal(0.0, s.camera.noise, (frames + 1, 2)) if s.camera.noise > 0
             else np.zeros((frames + 1, 2)))
    nx = 3 + s.robot.dynamics.n_states
    carry0 = np.zeros(nx + _CARRIED)
    carry0[:nx] = initial_state(s)[:nx]
    p = _frame_parameters(s)
    return _library(s, frames), (carry0, np.arange(frames + 1, dtype=float), noise,
                                 np.broadcast_to(p, (frames + 1, len(p))))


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
    lib, inputs = _run_inputs(s)
    rows = _called(lib, *inputs)
    nx = 3 + s.robot.dynamics.n_states
    stops = np.flatnonzero(rows[:, -1] > 0)
    end = int(stops[0]) if stops.size else len(rows)
    status = int(rows[stops[0], -1]) if stops.size else 0
    sizes = (nx, 2, 2, 2, 2, 2, 2, 2, 2, 2, 2, 2, 2, 1)
    split = np.cumsum([0, *sizes])
    out: dict[str, Any] = {name: rows[:end, a:b]
                           for name, a, b in zip(ROW_NAMES, split[:-1], split[1:])}
    out["t"] = np.arange(end) * s.camera.period
    out["status"] = status
    return out
