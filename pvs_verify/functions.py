"""The casadi Functions of the controller and the plant, built once from the derivations.

Every formula comes from :mod:`derivations` through :func:`pvs_verify.symbolic_bridge.to_casadi`;
the simulator, the checker and the generated C all use these objects. Parameters are inputs, not
constants, so one set of Functions serves every scenario and gain set.

Input vectors (all SI, pixels for image quantities):

- ``xi`` = [x_m, d_m] px, ``xi_d`` = [x_d1, x_d2] px, ``v_T`` = [xdot_Tmc, zdot_Tmc] m/s;
- ``camera`` = [f px, D m];
- ``gains`` = [k1, k2, a1, a2, b1, b2, c1, c2] of (55); ``Kc`` = [Kc_1, Kc_2] of (23);
- ``theta`` = [th1..th6] of (29); ``compensation`` = [l_v, k_v, l_omega, k_omega] of (32);
- ``mu``, ``mu_ref``, ``mu_ref_dot``, ``mu_r`` = [v m/s, omega rad/s] (and their rates).
"""

import functools
import json
from pathlib import Path
from types import SimpleNamespace

import casadi as ca
import sympy as sp

from derivations import dynamics, kinematic, paper, vision
from derivations import symbols as S

from . import cache
from .atomic import write_text
from .symbolic_bridge import to_casadi

__all__ = ["functions", "build_functions", "mapped", "gain_vector", "compensation_vector",
           "VARIANTS", "GAIN_NAMES", "COMPENSATION_NAMES"]

#: proof: v_xi = J^T K xi~ with K of (55); printed: (56); repaired: J^T K_r xi~ with K_r of
#: (55) frozen at the goal features, for which (19) is a storage function (not the paper's).
VARIANTS = ("proof", "printed", "repaired")
GAIN_NAMES = ("k1", "k2", "a1", "a2", "b1", "b2", "c1", "c2")
COMPENSATION_NAMES = ("l_v", "k_v", "l_omega", "k_omega")


# Placeholders for quantities the sympy laws take as inputs: v_xi (23) and mu_ref, its rate (30).
NU = sp.Matrix(sp.symbols("nu_1 nu_2", real=True))
REF = sp.Matrix(sp.symbols("v_ref omega_ref vdot_ref omegadot_ref", real=True))


def gain_vector(controller):
    """The ``gains`` input of the Functions: (55)'s gains of a scenario's controller, in order."""
    return [controller.gains[k] for k in GAIN_NAMES]


def compensation_vector(controller):
    """The ``compensation`` input: [l_v, k_v, l_omega, k_omega] of (32)."""
    return [controller.compensation[k] for k in COMPENSATION_NAMES]


@functools.lru_cache(maxsize=256)
def mapped(fn, n, shared=()):
    """``fn`` evaluated at n points in one call; inputs whose index is in ``shared`` are passed
    once for all points (casadi's reduce_in), which saves converting repeated columns."""
    return fn.map(n, [i in shared for i in range(fn.n_in())], [False] * fn.n_out())


def _sym(name, n):
    return ca.SX.sym(name, n)


def sources_digest():
    """Hash of everything the Functions are built from: the derivations, this module, the
    sympy-to-casadi bridge, and the sympy and casadi versions."""
    import derivations

    here = Path(__file__).parent
    files = sorted(Path(derivations.__file__).parent.glob("*.py")) + [
        here / "functions.py", here / "symbolic_bridge.py"]
    return cache.digest(*(f.read_text(encoding="utf-8") for f in files), sp.__version__,
                        ca.__version__)


@functools.cache
def functions():
    """Every Function, built once per machine: loaded from the cache folder
    (:mod:`pvs_verify.cache`, entry named by the hash of the derivations and this module), else
    derived from sympy (:func:`build_functions`, some seconds) and stored there."""
    path = cache.folder("functions") / f"functions_{sources_digest()}.json"
    try:
        stored = json.loads(path.read_text(encoding="utf-8"))
        return SimpleNamespace(**{
            name: ca.Function.deserialize(v) if isinstance(v, str)
            else {k: ca.Function.deserialize(f) for k, f in v.items()}
            for name, v in stored.items()})
    except (OSError, ValueError, RuntimeError, AttributeError):
        pass                                    # missing or unreadable: build it again
    ns = build_functions()
    write_text(str(path), json.dumps({
        name: v.serialize() if isinstance(v, ca.Function)
        else {k: f.serialize() for k, f in v.items()} for name, v in vars(ns).items()}))
    return ns


def build_functions():
    """Derive every Function from the sympy model; returns a namespace of casadi Functions."""
    xi, xi_d, v_T = _sym("xi", 2), _sym("xi_d", 2), _sym("v_T", 2)
    camera, gains, Kc = _sym("camera", 2), _sym("gains", 8), _sym("Kc", 2)
    theta, comp = _sym("theta", 6), _sym("compensation", 4)
    mu, mu_ref, mu_ref_dot, mu_r = (_sym(n, 2) for n in ("mu", "mu_ref", "mu_ref_dot", "mu_r"))
    pose, target = _sym("pose", 3), _sym("target", 2)

    env = {S.x_m: xi[0], S.d_m: xi[1], S.f: camera[0], S.D: camera[1],
           S.e1: xi[0] - xi_d[0], S.e2: xi[1] - xi_d[1], S.xd1: xi_d[0], S.xd2: xi_d[1],
           S.vTx: v_T[0], S.vTz: v_T[1], S.kc1: Kc[0], S.kc2: Kc[1],
           S.v: mu[0], S.omega: mu[1], S.lv: comp[0], S.kv: comp[1], S.lw: comp[2],
           S.kw: comp[3], S.mu_t1: mu[0] - mu_ref[0], S.mu_t2: mu[1] - mu_ref[1]}
    env.update(dict(zip(S.kinematic_gains(), ca.vertsplit(gains))))
    env.update(dict(zip(S.th, ca.vertsplit(theta))))

    ns = SimpleNamespace()
    # Camera: the paper's features (4) and the true silhouette of the cylinder, from world poses.
    dx, dy = target[0] - pose[0], target[1] - pose[1]
    cam_env = {vision.X: dx, vision.Y: dy, vision.theta: pose[2]}
    cx, cz = (to_casadi(c, cam_env) for c in vision.world_to_camera(vision.X, vision.Y,
                                                                    vision.theta))
    feat = to_casadi(vision.features_in_camera(), {**env, vision.xc: cx, vision.zc: cz})
    ns.features = ca.Function("features", [pose, target, camera], [feat, ca.vertcat(cx, cz)],
                              ["pose", "target", "camera"], ["xi", "camera_xz"])
    bearing, dist = ca.atan2(cx, cz), ca.sqrt(cx ** 2 + cz ** 2)
    sil = to_casadi(vision.silhouette_features(),
                    {**env, S.phi: bearing, vision.rho: camera[1] / (2 * dist)})
    ns.silhouette = ca.Function("silhouette", [pose, target, camera], [sil, ca.vertcat(cx, cz)],
                                ["pose", "target", "camera"], ["xi", "camera_xz"])
    # Image Jacobians (16), (15) and the feed-forward J^-1 J_T of (23).
    J = to_casadi(vision.image_jacobian(), env)
    JT = to_casadi(vision.target_jacobian(), env)
    ns.image_jacobian = ca.Function("image_jacobian", [xi, camera], [J, JT],
                                    ["xi", "camera"], ["J", "J_T"])
    ns.feedforward = ca.Function("feedforward", [xi, camera],
                                 [to_casadi(vision.feedforward_matrix(), env)],
                                 ["xi", "camera"], ["Jinv_JT"])
    # K(xi~) of each variant: (55) for proof and printed, (55) frozen at xi_d for repaired.
    K_sym = {"proof": paper.K_55, "printed": paper.K_55,
             "repaired": kinematic.repaired_gain_matrix()}
    ns.gain_matrix = {
        variant: ca.Function("gain_matrix", [xi, xi_d, gains], [ca.diag(to_casadi(K, env))],
                             ["xi", "xi_d", "gains"], ["K_diag"])
        for variant, K in K_sym.items()}
    # lambda_min(M) of M = K^T J J^T K = A^T A, A = J^T K (Section 4.6), without cancellation:
    # lambda_max from the trace, lambda_min = det(A)^2 / lambda_max.
    ns.lambda_min_M = {}
    for variant, K in ns.gain_matrix.items():
        A = J.T @ ca.diag(K(xi, xi_d, gains))
        M = A.T @ A
        lam_max = (M[0, 0] + M[1, 1]) / 2 + ca.sqrt(((M[0, 0] - M[1, 1]) / 2) ** 2 + M[0, 1] ** 2)
        ns.lambda_min_M[variant] = ca.Function(
            "lambda_min_M", [xi, xi_d, gains, camera], [ca.det(A) ** 2 / lam_max],
            ["xi", "xi_d", "gains", "camera"], ["lambda_M"])
    # v_xi: the proof's J^T K xi~ (21), (55), (56) exactly as printed, or the repaired form.
    outputs = {"proof": to_casadi(kinematic.passivity_output(), env),
               "printed": to_casadi(paper.v_56, env),
               "repaired": to_casadi(kinematic.passivity_output(K_sym["repaired"]), env)}
    law = {}
    for variant, v_xi in outputs.items():
        mu_c = to_casadi(kinematic.kinematic_law(NU, paper.Kc_23),            # (23)
                         {**env, **dict(zip(NU, ca.vertsplit(v_xi)))})
        law[variant] = ca.Function(
            f"kinematic_{variant}", [xi, xi_d, v_T, camera, gains, Kc], [mu_c, v_xi],
            ["xi", "xi_d", "v_T", "camera", "gains", "Kc"], ["mu_ref", "v_xi"])
    ns.kinematic = law
    # Dynamic model (29) and the compensation law (30)-(32).
    H, C, F = (to_casadi(m, env) for m in (paper.H_29, paper.C_29, paper.F_29))
    ns.model_matrices = ca.Function("model_matrices", [mu, theta], [H, C, F],
                                    ["mu", "theta"], ["H", "C", "F"])
    mu_dot = ca.solve(H, mu_r - C @ mu - F @ mu)                      # (29)
    ns.dynamics = ca.Function("dynamics", [mu, mu_r, theta], [mu_dot],
                              ["mu", "mu_r", "theta"], ["mu_dot"])
    comp_expr = to_casadi(                                                  # (30)
        dynamics.compensation_law(REF[:2, 0], REF[2:, 0], paper.H_29, paper.C_29, paper.F_29),
        {**env, **dict(zip(REF, ca.vertsplit(ca.vertcat(mu_ref, mu_ref_dot))))})
    ns.compensation = ca.Function(
        "dynamic_compensation", [mu, mu_ref, mu_ref_dot, theta, comp], [comp_expr],
        ["mu", "mu_ref", "mu_ref_dot", "theta", "compensation"], ["mu_r"])
    # One controller step per frame: (23), mu_ref_dot along the vision model xi_dot = J mu + J_T v_T
    # (14) by automatic differentiation with v_T held, and (30).
    J_fn = ns.image_jacobian
    ns.step = {}
    for variant, f in law.items():
        mu_c, v_xi = f(xi, xi_d, v_T, camera, gains, Kc)
        J_, JT_ = J_fn(xi, camera)
        rate = ca.jtimes(mu_c, xi, J_ @ mu + JT_ @ v_T)
        mu_cmd = ns.compensation(mu, mu_c, rate, theta, comp)
        ns.step[variant] = ca.Function(
            f"controller_step_{variant}",
            [xi, xi_d, v_T, mu, camera, gains, Kc, theta, comp], [mu_cmd, mu_c, rate, v_xi],
            ["xi", "xi_d", "v_T", "mu", "camera", "gains", "Kc", "theta", "compensation"],
            ["mu_r", "mu_ref", "mu_ref_dot", "v_xi"])
    # One alpha-beta update (paper's ref. [15], docs/conventions.md): predict x- = x + T v, v- = v;
    # residual r = z - x-; correct x = x- + alpha r, v = v- + (beta / T) r.
    pos, vel, z = _sym("x", 2), _sym("v", 2), _sym("z", 2)
    period, alpha, beta = _sym("T", 1), _sym("alpha", 1), _sym("beta", 1)
    predicted = pos + period * vel
    residual = z - predicted
    ns.alpha_beta = ca.Function(
        "alpha_beta_step", [pos, vel, z, period, alpha, beta],
        [predicted + alpha * residual, vel + beta / period * residual],
        ["x", "v", "z", "T", "alpha", "beta"], ["x_next", "v_next"])
    return ns

