"""The casadi Functions of the controller and the plant, built once from the derivations.

Every formula comes from :mod:`derivations` through
:func:`pvs_verify.model.symbolic_bridge.to_casadi`; the simulator, the checker and the generated C
all use these objects, and no formula is typed again in casadi. Parameters are inputs, not
constants, so one set of Functions serves every scenario and gain set. Loading them from the
cache needs neither sympy nor the derivations; building them does.

Input vectors (all SI, pixels for image quantities):

- ``xi`` = [x_m, d_m] px, ``xi_d`` = [x_d1, x_d2] px, ``v_T`` = [xdot_Tmc, zdot_Tmc] m/s;
- ``camera`` = [f px, D m];
- ``gains`` = [k1, k2, a1, a2, b1, b2, c1, c2] of (55); ``Kc`` = [Kc_1, Kc_2] of (23);
- ``theta`` = [th1..th6] of (29); ``compensation`` = [l_v, k_v, l_omega, k_omega] of (32);
- ``mu``, ``mu_ref``, ``mu_ref_dot``, ``mu_r`` = [v m/s, omega rad/s] (and their rates);
- ``pose`` = [x m, y m, theta rad] (world), ``target`` = [x m, y m] (world).

Functions keyed by controller are dicts over :class:`derivations.controller_choices.Variant`; a
user's controller (:class:`derivations.controller_choices.UserLaw`) gets its own on first use,
cached apart.
"""

from __future__ import annotations

import functools
import json
import os
from pathlib import Path
from typing import Any, NamedTuple

import casadi as ca

from derivations.controller_choices import UserLaw, Variant
from ..runtime import cache
from ..runtime.atomic import write_text

__all__ = ["Functions", "ControllerFunctions", "functions", "build_functions", "load_functions",
           "store", "load_or_build", "entry_path", "entry_key", "mapped", "user_functions"]


class ControllerFunctions(NamedTuple):
    """The Functions of one controller (a :class:`~derivations.controller_choices.Variant` or a
    user's :class:`~derivations.controller_choices.UserLaw`), from its K (2x2) and v_xi.

    Attributes
    ----------
    gain_matrix : casadi.Function
        (xi, xi_d, gains) -> K, dense 2x2 (column major: K11, K21, K12, K22).
    lambda_min_M : casadi.Function
        (xi, xi_d, gains, camera) -> lambda_M, the smallest eigenvalue of
        M = K^T J J^T K (Section 4.6).
    kinematic : casadi.Function
        (xi, xi_d, v_T, camera, gains, Kc) -> (mu_ref, v_xi): the kinematic law (23) and its
        passive output.
    step : casadi.Function
        (xi, xi_d, v_T, mu, camera, gains, Kc, theta, compensation) -> (mu_r, mu_ref,
        mu_ref_dot, v_xi): one controller step, (23) then the compensation (30) with mu_ref_dot
        along the vision model (14).
    feature_loop : casadi.Function
        (xi_d, camera, gains, Kc) -> (A, B): the kinematic loop xi_dot = J (mu_ref(xi) + w)
        linearised at xi = xi_d, static target.
    """

    gain_matrix: ca.Function
    lambda_min_M: ca.Function
    kinematic: ca.Function
    step: ca.Function
    feature_loop: ca.Function


#: The kinds of Functions built per controller (the fields of :class:`ControllerFunctions`).
_KEYED = ControllerFunctions._fields


class _ByController(dict[Any, ca.Function]):
    """The Functions of one kind (one of ``_KEYED``) keyed by controller: the
    :class:`~derivations.controller_choices.Variant` members, and a
    :class:`~derivations.controller_choices.UserLaw`'s,
    built (or loaded from the cache) on first use (:func:`user_functions`)."""

    def __init__(self, kind: str, items: Any = ()) -> None:
        super().__init__(items)
        self.kind = kind

    def __missing__(self, law: Any) -> ca.Function:
        if not isinstance(law, UserLaw):
            raise KeyError(law)
        fn: ca.Function = getattr(user_functions(law), self.kind)
        self[law] = fn
        return fn


class Functions(NamedTuple):
    """Every casadi Function of the controller and the plant (:func:`functions`); the inputs
    are the vectors of this module's docstring, by name.

    Attributes
    ----------
    unicycle : casadi.Function
        (pose, mu) -> pose_dot: the unicycle (1).
    world_to_camera : casadi.Function
        (pose, vector) -> camera_vector: a world vector in the camera frame ((10) for a
        velocity).
    camera_to_world : casadi.Function
        (pose, camera_point) -> world_point.
    features : casadi.Function
        (pose, target, camera) -> (xi, camera_xz): the paper's features (4) and the target's
        centre in the camera frame.
    silhouette : casadi.Function
        (pose, target, camera) -> (xi, camera_xz): the features of the cylinder's true
        silhouette.
    reconstruct_target : casadi.Function
        (pose, xi, camera) -> target: the target's world position from the features, (4)
        solved.
    image_jacobian : casadi.Function
        (xi, camera) -> (J, J_T): the image Jacobians (16) and (15).
    feedforward : casadi.Function
        (xi, camera) -> Jinv_JT: the feed-forward J^-1 J_T of (23).
    model_matrices : casadi.Function
        (mu, theta) -> (H, C, F) of the dynamic model (29).
    dynamics : casadi.Function
        (mu, mu_r, theta) -> mu_dot: the dynamic model (29).
    compensation : casadi.Function
        (mu, mu_ref, mu_ref_dot, theta, compensation) -> mu_r: the dynamic compensation (30)
        with the gains of (32).
    alpha_beta : casadi.Function
        (x, v, z, T, alpha, beta) -> (x_next, v_next): one frame of the alpha-beta filter.
    observer : casadi.Function
        (x, v, z, gains) -> (x_dot, v_dot): the continuous alpha-beta observer, gains
        (alpha / T, beta / T^2).
    gain_matrix, lambda_min_M, kinematic, step, feature_loop : dict
        The :class:`ControllerFunctions` of each controller, keyed by
        :class:`~derivations.controller_choices.Variant` (a
        :class:`~derivations.controller_choices.UserLaw`'s are built or loaded on first use).
    """

    unicycle: ca.Function
    world_to_camera: ca.Function
    camera_to_world: ca.Function
    features: ca.Function
    silhouette: ca.Function
    reconstruct_target: ca.Function
    image_jacobian: ca.Function
    feedforward: ca.Function
    model_matrices: ca.Function
    dynamics: ca.Function
    compensation: ca.Function
    alpha_beta: ca.Function
    observer: ca.Function
    gain_matrix: dict[Any, ca.Function]
    lambda_min_M: dict[Any, ca.Function]
    kinematic: dict[Any, ca.Function]
    step: dict[Any, ca.Function]
    feature_loop: dict[Any, ca.Function]


@functools.lru_cache(maxsize=256)
def mapped(fn: ca.Function, n: int, shared: tuple[int, ...] = ()) -> ca.Function:
    """``fn`` evaluated at n points in one call; inputs whose index is in ``shared`` are passed
    once for all points (casadi's reduce_in), which saves converting repeated columns."""
    return fn.map(n, [i in shared for i in range(fn.n_in())], [False] * fn.n_out())


def _sym(name: str, n: int) -> ca.SX:
    return ca.SX.sym(name, n)


def entry_key() -> str:
    """The cache key of the Functions (:func:`pvs_verify.runtime.cache.key`): every file of the
    package,
    which holds the derivations, and the versions of sympy and casadi among others."""
    return cache.key("functions")


def entry_path() -> Path:
    """The cache entry of the Functions: ``<cache>/functions/functions_<entry_key>.json``."""
    return cache.folder("functions") / f"functions_{entry_key()}.json"


def functions() -> Functions:
    """Every Function, built once per machine and loaded once per process for each cache
    folder (:func:`entry_path`; :func:`load_or_build`).

    Returns
    -------
    Functions
        casadi Functions by name; those of :class:`ControllerFunctions` are dicts keyed by
        :class:`~derivations.controller_choices.Variant`.
    """
    return _functions_in(cache.root())


@functools.cache
def _functions_in(cache_root):
    return load_or_build(entry_path())


#: The item of a stored set of Functions that names its cache key.
_KEY_ITEM = "pvs_entry_key"


def _read_keyed(path, key):
    """The serialized Functions stored at ``path`` ({name: text}), once the entry names ``key``
    (None: any); :class:`pvs_verify.runtime.cache.Unusable` if it names another."""
    stored = json.loads(Path(path).read_text(encoding="utf-8"))
    if not isinstance(stored, dict):
        raise ValueError("not a stored set of Functions")
    named = stored.pop(_KEY_ITEM, None)
    if key is not None and named != key:
        raise cache.Unusable("it is the entry of another build")
    return stored


def _write_keyed(path, items, key):
    """Write the serialized Functions ``items`` to ``path`` (atomically), naming ``key``."""
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    write_text(str(path), json.dumps({**items, **({_KEY_ITEM: key} if key else {})}))


def load_functions(path: str | os.PathLike[str], key: str | None = None) -> Functions:
    """The Functions stored at ``path`` (``OSError``/``ValueError``/``RuntimeError`` if it is
    missing or unreadable, or holds another set of names than :class:`Functions`;
    :class:`pvs_verify.runtime.cache.Unusable` if ``key`` is given and the entry names
    another)."""
    stored = _read_keyed(path, key)
    try:
        items: dict[str, Any] = {
            name: _ByController(name, {Variant(k): ca.Function.deserialize(f)
                                       for k, f in v.items()})
            if name in _KEYED else ca.Function.deserialize(v) for name, v in stored.items()}
        return Functions(**items)
    except (AttributeError, KeyError, TypeError, ValueError, NotImplementedError) as exc:
        raise ValueError(f"not a stored set of Functions: {exc}") from None


def store(ns: Functions, path: str | os.PathLike[str], key: str | None = None) -> None:
    """Write the Functions ``ns`` to ``path`` (atomically; its folder is created), naming
    ``key`` in it when given: one item per field of :class:`Functions`."""
    items = ns._asdict()
    _write_keyed(path, {name: {str(k): f.serialize() for k, f in v.items()
                               if isinstance(k, Variant)}
                        if name in _KEYED else v.serialize() for name, v in items.items()},
                 key)


def load_or_build(path: str | os.PathLike[str], key: str | None = None) -> Functions:
    """The Functions stored at ``path`` under ``key`` (default :func:`entry_key`), checked
    against the digest sealed at their build (:func:`pvs_verify.runtime.cache.load_entry`); if that
    entry is missing, unreadable or fails its check, derived from sympy
    (:func:`build_functions`, some seconds) and stored there."""
    key = key or entry_key()
    return cache.load_entry(Path(path), key, lambda p: store(build_functions(), p, key),
                            lambda p, fresh: load_functions(p, key))


class _Inputs(NamedTuple):
    """The symbolic inputs of the Functions (casadi SX, named and sized as in this module's
    docstring) and ``env``, the map from the derivations' sympy symbols to them."""

    xi: ca.SX
    xi_d: ca.SX
    v_T: ca.SX
    camera: ca.SX
    gains: ca.SX
    Kc: ca.SX
    theta: ca.SX
    comp: ca.SX
    mu: ca.SX
    mu_ref: ca.SX
    mu_ref_dot: ca.SX
    mu_r: ca.SX
    env: dict[Any, ca.SX]


def _inputs(gain_names=()):
    """The :class:`_Inputs`; ``gain_names``: a user's own gains, after the paper's eight in the
    ``gains`` input."""
    from derivations import symbols as S
    from derivations.controllers import formula_symbols

    xi, xi_d, v_T, camera = _sym("xi", 2), _sym("xi_d", 2), _sym("v_T", 2), _sym("camera", 2)
    gains, Kc, theta = _sym("gains", 8 + len(gain_names)), _sym("Kc", 2), _sym("theta", 6)
    comp = _sym("compensation", 4)
    mu, mu_ref, mu_ref_dot, mu_r = (_sym(n, 2) for n in ("mu", "mu_ref", "mu_ref_dot", "mu_r"))
    env = {S.x_m: xi[0], S.d_m: xi[1], S.f: camera[0], S.D: camera[1],
           S.e1: xi[0] - xi_d[0], S.e2: xi[1] - xi_d[1], S.xd1: xi_d[0], S.xd2: xi_d[1],
           S.vTx: v_T[0], S.vTz: v_T[1], S.kc1: Kc[0], S.kc2: Kc[1],
           S.v: mu[0], S.omega: mu[1], S.lv: comp[0], S.kv: comp[1], S.lw: comp[2],
           S.kw: comp[3], S.mu_t1: mu[0] - mu_ref[0], S.mu_t2: mu[1] - mu_ref[1]}
    own = formula_symbols(gain_names)
    env.update(dict(zip([*S.kinematic_gains(), *(own[n] for n in gain_names)],
                        ca.vertsplit(gains))))
    env.update(dict(zip(S.th, ca.vertsplit(theta))))
    return _Inputs(xi=xi, xi_d=xi_d, v_T=v_T, camera=camera, gains=gains, Kc=Kc, theta=theta,
                   comp=comp, mu=mu, mu_ref=mu_ref, mu_ref_dot=mu_ref_dot, mu_r=mu_r, env=env)


def build_functions() -> Functions:
    """Derive every Function from the sympy model (:class:`Functions`)."""
    import sympy as sp

    from derivations import controllers, dynamics, estimator, paper, vision
    from derivations import symbols as S
    from .symbolic_bridge import to_casadi

    # Placeholders for quantities the sympy laws take as inputs: mu_ref and its rate (30).
    ref = sp.Matrix(sp.symbols("v_ref omega_ref vdot_ref omegadot_ref", real=True))
    x = _inputs()
    xi, camera, theta, comp, env = x.xi, x.camera, x.theta, x.comp, x.env
    mu, mu_ref, mu_ref_dot, mu_r = x.mu, x.mu_ref, x.mu_ref_dot, x.mu_r
    pose, target, vec = _sym("pose", 3), _sym("target", 2), _sym("vector", 2)

    ns: dict[str, Any] = {}      # the fields of Functions, filled in turn
    # The unicycle (1) and the frames: a world vector in the camera frame ((10) for a velocity)
    # and a camera-frame point in the world.
    heading = {vision.theta: pose[2]}
    ns["unicycle"] = ca.Function(
        "unicycle", [pose, mu], [to_casadi(vision.unicycle(vision.theta, S.v, S.omega),
                                           {**env, **heading})], ["pose", "mu"], ["pose_dot"])
    to_cam = vision.world_to_camera(vision.X, vision.Y, vision.theta)
    ns["world_to_camera"] = ca.Function(
        "world_to_camera", [pose, vec],
        [ca.vertcat(*(to_casadi(c, {**heading, vision.X: vec[0], vision.Y: vec[1]})
                      for c in to_cam))], ["pose", "vector"], ["camera_vector"])
    to_world = vision.camera_to_world(vision.xc, vision.zc, vision.theta)
    ns["camera_to_world"] = ca.Function(
        "camera_to_world", [pose, vec],
        [pose[0:2] + ca.vertcat(*(to_casadi(c, {**heading, vision.xc: vec[0], vision.zc: vec[1]})
                                  for c in to_world))], ["pose", "camera_point"], ["world_point"])
    # Camera: the paper's features (4) and the true silhouette of the cylinder, from world poses.
    cx, cz = ca.vertsplit(ns["world_to_camera"](pose, target - pose[0:2]))
    feat = to_casadi(vision.features_in_camera(), {**env, vision.xc: cx, vision.zc: cz})
    ns["features"] = ca.Function("features", [pose, target, camera], [feat, ca.vertcat(cx, cz)],
                              ["pose", "target", "camera"], ["xi", "camera_xz"])
    bearing, dist = ca.atan2(cx, cz), ca.sqrt(cx ** 2 + cz ** 2)
    sil = to_casadi(vision.silhouette_features(),
                    {**env, S.phi: bearing, vision.rho: camera[1] / (2 * dist)})
    ns["silhouette"] = ca.Function("silhouette", [pose, target, camera], [sil, ca.vertcat(cx, cz)],
                                ["pose", "target", "camera"], ["xi", "camera_xz"])
    # The target's centre in the world from the features: (4) solved for (x_Tmc, z_Tmc).
    feat_sym = vision.features_in_camera()
    centre = sp.solve([sp.Eq(S.x_m, feat_sym[0]), sp.Eq(S.d_m, feat_sym[1])],
                      [vision.xc, vision.zc], dict=True)[0]
    ns["reconstruct_target"] = ca.Function(
        "reconstruct_target", [pose, xi, camera],
        [ns["camera_to_world"](pose, to_casadi(sp.Matrix([centre[vision.xc], centre[vision.zc]]),
                                            env))],
        ["pose", "xi", "camera"], ["target"])
    # Image Jacobians (16), (15) and the feed-forward J^-1 J_T of (23).
    J = to_casadi(vision.image_jacobian(), env)
    JT = to_casadi(vision.target_jacobian(), env)
    ns["image_jacobian"] = ca.Function("image_jacobian", [xi, camera], [J, JT],
                                    ["xi", "camera"], ["J", "J_T"])
    ns["feedforward"] = ca.Function("feedforward", [xi, camera],
                                 [to_casadi(vision.feedforward_matrix(), env)],
                                 ["xi", "camera"], ["Jinv_JT"])
    # Dynamic model (29) and the compensation law (30)-(32).
    H, C, F = (to_casadi(m, env) for m in (paper.H_29, paper.C_29, paper.F_29))
    ns["model_matrices"] = ca.Function("model_matrices", [mu, theta], [H, C, F],
                                    ["mu", "theta"], ["H", "C", "F"])
    mu_dot = ca.solve(H, mu_r - C @ mu - F @ mu)                      # (29)
    ns["dynamics"] = ca.Function("dynamics", [mu, mu_r, theta], [mu_dot],
                              ["mu", "mu_r", "theta"], ["mu_dot"])
    comp_expr = to_casadi(                                                  # (30)
        dynamics.compensation_law(ref[:2, 0], ref[2:, 0], paper.H_29, paper.C_29, paper.F_29),
        {**env, **dict(zip(ref, ca.vertsplit(ca.vertcat(mu_ref, mu_ref_dot))))})
    ns["compensation"] = ca.Function(
        "dynamic_compensation", [mu, mu_ref, mu_ref_dot, theta, comp], [comp_expr],
        ["mu", "mu_ref", "mu_ref_dot", "theta", "compensation"], ["mu_r"])
    # The alpha-beta filter (derivations.estimator): one frame, and the continuous observer.
    pos, vel, z = _sym("x", 2), _sym("v", 2), _sym("z", 2)
    period, alpha, beta, gains_obs = _sym("T", 1), _sym("alpha", 1), _sym("beta", 1), _sym("l", 2)
    xs, vs, zs = (sp.Matrix(sp.symbols(f"{n}_1 {n}_2", real=True)) for n in "xvz")
    Ts, alphas, betas, l1, l2 = sp.symbols("T alpha beta l_1 l_2", real=True)
    ab_env = {**dict(zip(xs, ca.vertsplit(pos))), **dict(zip(vs, ca.vertsplit(vel))),
              **dict(zip(zs, ca.vertsplit(z))), Ts: period, alphas: alpha, betas: beta,
              l1: gains_obs[0], l2: gains_obs[1]}
    ns["alpha_beta"] = ca.Function(
        "alpha_beta_step", [pos, vel, z, period, alpha, beta],
        [to_casadi(e, ab_env) for e in estimator.alpha_beta_step(xs, vs, zs, Ts, alphas, betas)],
        ["x", "v", "z", "T", "alpha", "beta"], ["x_next", "v_next"])
    ns["observer"] = ca.Function(
        "observer", [pos, vel, z, gains_obs],
        [to_casadi(e, ab_env) for e in estimator.continuous_observer(xs, vs, zs, l1, l2)],
        ["x", "v", "z", "gains"], ["x_dot", "v_dot"])
    # K(xi~), v_xi and the laws built on them, for each variant (derivations.controllers).
    per = {variant: _controller_functions(str(variant), *controllers.matrices(variant),
                                          ns["image_jacobian"], ns["compensation"], x)
           for variant in Variant}
    for kind in _KEYED:
        ns[kind] = _ByController(kind, {v: getattr(one, kind) for v, one in per.items()})
    return Functions(**ns)


def _controller_functions(name, K, v_xi, image_jacobian, compensation, x):
    """The :class:`ControllerFunctions` of one controller, K (2x2) and v_xi (2x1) as sympy:
    ``gain_matrix`` (K, dense), ``lambda_min_M``, ``kinematic`` (23), ``feature_loop``
    (linearised at the goal) and ``step`` (one controller step with (30));
    ``image_jacobian`` and ``compensation`` are the Functions they call, ``x`` the inputs
    (:func:`_inputs`)."""
    import sympy as sp

    from derivations import kinematic, paper
    from .symbolic_bridge import to_casadi

    nu = sp.Matrix(sp.symbols("nu_1 nu_2", real=True))       # v_xi as the input of (23)
    xi, xi_d, v_T, camera, gains, Kc = x.xi, x.xi_d, x.v_T, x.camera, x.gains, x.Kc
    env = x.env
    # K, dense (column major: K11, K21, K12, K22), off-diagonal entries included.
    gain_matrix = ca.Function("gain_matrix", [xi, xi_d, gains],
                                  [ca.densify(to_casadi(sp.Matrix(K), env))],
                                  ["xi", "xi_d", "gains"], ["K"])
    # lambda_min(M) of M = K^T J J^T K = A^T A, A = J^T K (Section 4.6), without cancellation:
    # lambda_max from the trace, lambda_min = det(A)^2 / lambda_max.
    J, _ = image_jacobian(xi, camera)
    A = J.T @ gain_matrix(xi, xi_d, gains)
    M = A.T @ A
    lam_max = (M[0, 0] + M[1, 1]) / 2 + ca.sqrt(((M[0, 0] - M[1, 1]) / 2) ** 2 + M[0, 1] ** 2)
    lambda_min_M = ca.Function(
        "lambda_min_M", [xi, xi_d, gains, camera], [ca.det(A) ** 2 / lam_max],
        ["xi", "xi_d", "gains", "camera"], ["lambda_M"])
    v = to_casadi(sp.Matrix(v_xi), env)
    mu_c = to_casadi(kinematic.kinematic_law(nu, paper.Kc_23),                # (23)
                     {**env, **dict(zip(nu, ca.vertsplit(v)))})
    law = ca.Function(f"kinematic_{name}", [xi, xi_d, v_T, camera, gains, Kc], [mu_c, v],
                      ["xi", "xi_d", "v_T", "camera", "gains", "Kc"], ["mu_ref", "v_xi"])
    # The kinematic loop xi_dot = J (mu_ref(xi) + w) linearised at xi = xi_d (static target):
    # (A, B) with A = d(J mu_ref)/d(xi), B = J, both at xi_d.
    mu_0, _ = law(xi, xi_d, ca.DM.zeros(2), camera, gains, Kc)
    feature_loop = ca.Function(
        "feature_loop", [xi_d, camera, gains, Kc],
        [ca.substitute(ca.jacobian(J @ mu_0, xi), xi, xi_d), ca.substitute(J, xi, xi_d)],
        ["xi_d", "camera", "gains", "Kc"], ["A", "B"])
    # One controller step per frame: (23), mu_ref_dot along the vision model xi_dot = J mu + J_T v_T
    # (14) by automatic differentiation with v_T held, and (30).
    mu_ref, v_out = law(xi, xi_d, v_T, camera, gains, Kc)
    J_, JT_ = image_jacobian(xi, camera)
    rate = ca.jtimes(mu_ref, xi, J_ @ x.mu + JT_ @ v_T)
    mu_cmd = compensation(x.mu, mu_ref, rate, x.theta, x.comp)
    step = ca.Function(
        f"controller_step_{name}",
        [xi, xi_d, v_T, x.mu, camera, gains, Kc, x.theta, x.comp],
        [mu_cmd, mu_ref, rate, v_out],
        ["xi", "xi_d", "v_T", "mu", "camera", "gains", "Kc", "theta", "compensation"],
        ["mu_r", "mu_ref", "mu_ref_dot", "v_xi"])
    return ControllerFunctions(gain_matrix=gain_matrix, lambda_min_M=lambda_min_M,
                               kinematic=law, step=step, feature_loop=feature_loop)


def user_functions(law: UserLaw) -> ControllerFunctions:

    """The Functions of ``_KEYED`` for a user's controller (a :class:`UserLaw`): built from
    its formulas once per machine (cached apart from the built-in ones, under the law's name)
    and loaded once per process."""
    return _user_functions_in(law, cache.root())


@functools.cache
def _user_functions_in(law, cache_root):
    key = cache.key("user functions", law)
    path = cache.folder("functions") / f"{law}_{key}.json"

    def build(p):
        from derivations.controllers import matrices

        base = functions()
        one = _controller_functions(str(law), *matrices(law), base.image_jacobian,
                                    base.compensation, _inputs(law.gain_names))
        _write_keyed(p, {k: getattr(one, k).serialize() for k in _KEYED}, key)

    def load_one(p, fresh):
        stored = _read_keyed(p, key)
        return ControllerFunctions(**{k: ca.Function.deserialize(stored[k]) for k in _KEYED})

    return cache.load_entry(path, key, build, load_one)
