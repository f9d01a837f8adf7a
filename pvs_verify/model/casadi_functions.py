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

import functools
import json
import os
from pathlib import Path
from types import SimpleNamespace

import casadi as ca

from derivations.controller_choices import UserLaw, Variant
from ..runtime import cache
from ..runtime.atomic import write_text

__all__ = ["functions", "build_functions", "load_functions", "store", "load_or_build",
           "entry_path", "entry_key", "mapped", "user_functions"]

_KEYED = ("gain_matrix", "lambda_min_M", "kinematic", "step", "feature_loop")


class _ByController(dict):
    """The Functions of one kind (one of ``_KEYED``) keyed by controller: the
    :class:`~derivations.controller_choices.Variant` members, and a
    :class:`~derivations.controller_choices.UserLaw`'s,
    built (or loaded from the cache) on first use (:func:`user_functions`)."""

    def __init__(self, kind, items=()):
        super().__init__(items)
        self.kind = kind

    def __missing__(self, law):
        if not isinstance(law, UserLaw):
            raise KeyError(law)
        fn = getattr(user_functions(law), self.kind)
        self[law] = fn
        return fn


@functools.lru_cache(maxsize=256)
def mapped(fn: ca.Function, n: int, shared: tuple[int, ...] = ()) -> ca.Function:
    """``fn`` evaluated at n points in one call; inputs whose index is in ``shared`` are passed
    once for all points (casadi's reduce_in), which saves converting repeated columns."""
    return fn.map(n, [i in shared for i in range(fn.n_in())], [False] * fn.n_out())


def _sym(name, n):
    return ca.SX.sym(name, n)


def entry_key() -> str:
    """The cache key of the Functions (:func:`pvs_verify.runtime.cache.key`): every file of the
    package,
    which holds the derivations, and the versions of sympy and casadi among others."""
    return cache.key("functions")


def entry_path() -> Path:
    """The cache entry of the Functions: ``<cache>/functions/functions_<entry_key>.json``."""
    return cache.folder("functions") / f"functions_{entry_key()}.json"


def functions() -> SimpleNamespace:
    """Every Function, built once per machine and loaded once per process for each cache
    folder (:func:`entry_path`; :func:`load_or_build`).

    Returns
    -------
    types.SimpleNamespace
        casadi Functions by name; those of ``_KEYED`` are dicts keyed by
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


def load_functions(path: str | os.PathLike[str], key: str | None = None) -> SimpleNamespace:
    """The Functions stored at ``path`` (``OSError``/``ValueError``/``RuntimeError`` if it is
    missing or unreadable; :class:`pvs_verify.runtime.cache.Unusable` if ``key`` is given and the
    entry
    names another)."""
    stored = _read_keyed(path, key)
    try:
        return SimpleNamespace(**{
            name: _ByController(name, {Variant(k): ca.Function.deserialize(f)
                                       for k, f in v.items()})
            if name in _KEYED else ca.Function.deserialize(v) for name, v in stored.items()})
    except (AttributeError, KeyError, TypeError, NotImplementedError) as exc:
        raise ValueError(f"not a stored set of Functions: {exc}") from None


def store(ns: SimpleNamespace, path: str | os.PathLike[str], key: str | None = None) -> None:
    """Write the Functions ``ns`` to ``path`` (atomically; its folder is created), naming
    ``key`` in it when given."""
    _write_keyed(path, {name: {str(k): f.serialize() for k, f in v.items()
                               if isinstance(k, Variant)}
                        if name in _KEYED else v.serialize() for name, v in vars(ns).items()},
                 key)


def load_or_build(path: str | os.PathLike[str], key: str | None = None) -> SimpleNamespace:
    """The Functions stored at ``path`` under ``key`` (default :func:`entry_key`), checked
    against the digest sealed at their build (:func:`pvs_verify.runtime.cache.load_entry`); if that
    entry is missing, unreadable or fails its check, derived from sympy
    (:func:`build_functions`, some seconds) and stored there."""
    key = key or entry_key()
    return cache.load_entry(Path(path), key, lambda p: store(build_functions(), p, key),
                            lambda p, fresh: load_functions(p, key))


def _inputs(gain_names=()):
    """The symbolic inputs of the Functions (casadi SX) and ``env``, the map from the
    derivations' sympy symbols to them; ``gain_names``: a user's own gains, after the paper's
    eight in the ``gains`` input."""
    from derivations import symbols as S
    from derivations.controllers import formula_symbols

    x = SimpleNamespace(
        xi=_sym("xi", 2), xi_d=_sym("xi_d", 2), v_T=_sym("v_T", 2), camera=_sym("camera", 2),
        gains=_sym("gains", 8 + len(gain_names)), Kc=_sym("Kc", 2), theta=_sym("theta", 6),
        comp=_sym("compensation", 4),
        **{n: _sym(n, 2) for n in ("mu", "mu_ref", "mu_ref_dot", "mu_r")})
    xi, xi_d, v_T, camera, Kc, mu, mu_ref = (x.xi, x.xi_d, x.v_T, x.camera, x.Kc, x.mu,
                                             x.mu_ref)
    comp = x.comp
    x.env = {S.x_m: xi[0], S.d_m: xi[1], S.f: camera[0], S.D: camera[1],
             S.e1: xi[0] - xi_d[0], S.e2: xi[1] - xi_d[1], S.xd1: xi_d[0], S.xd2: xi_d[1],
             S.vTx: v_T[0], S.vTz: v_T[1], S.kc1: Kc[0], S.kc2: Kc[1],
             S.v: mu[0], S.omega: mu[1], S.lv: comp[0], S.kv: comp[1], S.lw: comp[2],
             S.kw: comp[3], S.mu_t1: mu[0] - mu_ref[0], S.mu_t2: mu[1] - mu_ref[1]}
    own = formula_symbols(gain_names)
    x.env.update(dict(zip([*S.kinematic_gains(), *(own[n] for n in gain_names)],
                          ca.vertsplit(x.gains))))
    x.env.update(dict(zip(S.th, ca.vertsplit(x.theta))))
    return x


def build_functions() -> SimpleNamespace:
    """Derive every Function from the sympy model; returns a namespace of casadi Functions."""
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

    ns = SimpleNamespace()
    # The unicycle (1) and the frames: a world vector in the camera frame ((10) for a velocity)
    # and a camera-frame point in the world.
    heading = {vision.theta: pose[2]}
    ns.unicycle = ca.Function(
        "unicycle", [pose, mu], [to_casadi(vision.unicycle(vision.theta, S.v, S.omega),
                                           {**env, **heading})], ["pose", "mu"], ["pose_dot"])
    to_cam = vision.world_to_camera(vision.X, vision.Y, vision.theta)
    ns.world_to_camera = ca.Function(
        "world_to_camera", [pose, vec],
        [ca.vertcat(*(to_casadi(c, {**heading, vision.X: vec[0], vision.Y: vec[1]})
                      for c in to_cam))], ["pose", "vector"], ["camera_vector"])
    to_world = vision.camera_to_world(vision.xc, vision.zc, vision.theta)
    ns.camera_to_world = ca.Function(
        "camera_to_world", [pose, vec],
        [pose[0:2] + ca.vertcat(*(to_casadi(c, {**heading, vision.xc: vec[0], vision.zc: vec[1]})
                                  for c in to_world))], ["pose", "camera_point"], ["world_point"])
    # Camera: the paper's features (4) and the true silhouette of the cylinder, from world poses.
    cx, cz = ca.vertsplit(ns.world_to_camera(pose, target - pose[0:2]))
    feat = to_casadi(vision.features_in_camera(), {**env, vision.xc: cx, vision.zc: cz})
    ns.features = ca.Function("features", [pose, target, camera], [feat, ca.vertcat(cx, cz)],
                              ["pose", "target", "camera"], ["xi", "camera_xz"])
    bearing, dist = ca.atan2(cx, cz), ca.sqrt(cx ** 2 + cz ** 2)
    sil = to_casadi(vision.silhouette_features(),
                    {**env, S.phi: bearing, vision.rho: camera[1] / (2 * dist)})
    ns.silhouette = ca.Function("silhouette", [pose, target, camera], [sil, ca.vertcat(cx, cz)],
                                ["pose", "target", "camera"], ["xi", "camera_xz"])
    # The target's centre in the world from the features: (4) solved for (x_Tmc, z_Tmc).
    feat_sym = vision.features_in_camera()
    centre = sp.solve([sp.Eq(S.x_m, feat_sym[0]), sp.Eq(S.d_m, feat_sym[1])],
                      [vision.xc, vision.zc], dict=True)[0]
    ns.reconstruct_target = ca.Function(
        "reconstruct_target", [pose, xi, camera],
        [ns.camera_to_world(pose, to_casadi(sp.Matrix([centre[vision.xc], centre[vision.zc]]),
                                            env))],
        ["pose", "xi", "camera"], ["target"])
    # Image Jacobians (16), (15) and the feed-forward J^-1 J_T of (23).
    J = to_casadi(vision.image_jacobian(), env)
    JT = to_casadi(vision.target_jacobian(), env)
    ns.image_jacobian = ca.Function("image_jacobian", [xi, camera], [J, JT],
                                    ["xi", "camera"], ["J", "J_T"])
    ns.feedforward = ca.Function("feedforward", [xi, camera],
                                 [to_casadi(vision.feedforward_matrix(), env)],
                                 ["xi", "camera"], ["Jinv_JT"])
    # Dynamic model (29) and the compensation law (30)-(32).
    H, C, F = (to_casadi(m, env) for m in (paper.H_29, paper.C_29, paper.F_29))
    ns.model_matrices = ca.Function("model_matrices", [mu, theta], [H, C, F],
                                    ["mu", "theta"], ["H", "C", "F"])
    mu_dot = ca.solve(H, mu_r - C @ mu - F @ mu)                      # (29)
    ns.dynamics = ca.Function("dynamics", [mu, mu_r, theta], [mu_dot],
                              ["mu", "mu_r", "theta"], ["mu_dot"])
    comp_expr = to_casadi(                                                  # (30)
        dynamics.compensation_law(ref[:2, 0], ref[2:, 0], paper.H_29, paper.C_29, paper.F_29),
        {**env, **dict(zip(ref, ca.vertsplit(ca.vertcat(mu_ref, mu_ref_dot))))})
    ns.compensation = ca.Function(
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
    ns.alpha_beta = ca.Function(
        "alpha_beta_step", [pos, vel, z, period, alpha, beta],
        [to_casadi(e, ab_env) for e in estimator.alpha_beta_step(xs, vs, zs, Ts, alphas, betas)],
        ["x", "v", "z", "T", "alpha", "beta"], ["x_next", "v_next"])
    ns.observer = ca.Function(
        "observer", [pos, vel, z, gains_obs],
        [to_casadi(e, ab_env) for e in estimator.continuous_observer(xs, vs, zs, l1, l2)],
        ["x", "v", "z", "gains"], ["x_dot", "v_dot"])
    # K(xi~), v_xi and the laws built on them, for each variant (derivations.controllers).
    for kind in _KEYED:
        setattr(ns, kind, _ByController(kind))
    for variant in Variant:
        one = _controller_functions(str(variant), *controllers.matrices(variant), ns, x)
        for kind in _KEYED:
            getattr(ns, kind)[variant] = getattr(one, kind)
    return ns


def _controller_functions(name, K, v_xi, base, x):
    """The Functions of one controller, K (2x2) and v_xi (2x1) as sympy: ``gain_matrix``
    (K, dense), ``lambda_min_M``, ``kinematic`` (23), ``feature_loop`` (linearised at the goal)
    and ``step`` (one controller step with (30)); ``base`` holds the Functions they call
    (image Jacobians, compensation), ``x`` the inputs (:func:`_inputs`)."""
    import sympy as sp

    from derivations import kinematic, paper
    from .symbolic_bridge import to_casadi

    nu = sp.Matrix(sp.symbols("nu_1 nu_2", real=True))       # v_xi as the input of (23)
    xi, xi_d, v_T, camera, gains, Kc = x.xi, x.xi_d, x.v_T, x.camera, x.gains, x.Kc
    env = x.env
    one = SimpleNamespace()
    # K, dense (column major: K11, K21, K12, K22), off-diagonal entries included.
    one.gain_matrix = ca.Function("gain_matrix", [xi, xi_d, gains],
                                  [ca.densify(to_casadi(sp.Matrix(K), env))],
                                  ["xi", "xi_d", "gains"], ["K"])
    # lambda_min(M) of M = K^T J J^T K = A^T A, A = J^T K (Section 4.6), without cancellation:
    # lambda_max from the trace, lambda_min = det(A)^2 / lambda_max.
    J, _ = base.image_jacobian(xi, camera)
    A = J.T @ one.gain_matrix(xi, xi_d, gains)
    M = A.T @ A
    lam_max = (M[0, 0] + M[1, 1]) / 2 + ca.sqrt(((M[0, 0] - M[1, 1]) / 2) ** 2 + M[0, 1] ** 2)
    one.lambda_min_M = ca.Function(
        "lambda_min_M", [xi, xi_d, gains, camera], [ca.det(A) ** 2 / lam_max],
        ["xi", "xi_d", "gains", "camera"], ["lambda_M"])
    v = to_casadi(sp.Matrix(v_xi), env)
    mu_c = to_casadi(kinematic.kinematic_law(nu, paper.Kc_23),                # (23)
                     {**env, **dict(zip(nu, ca.vertsplit(v)))})
    law = ca.Function(f"kinematic_{name}", [xi, xi_d, v_T, camera, gains, Kc], [mu_c, v],
                      ["xi", "xi_d", "v_T", "camera", "gains", "Kc"], ["mu_ref", "v_xi"])
    one.kinematic = law
    # The kinematic loop xi_dot = J (mu_ref(xi) + w) linearised at xi = xi_d (static target):
    # (A, B) with A = d(J mu_ref)/d(xi), B = J, both at xi_d.
    mu_0, _ = law(xi, xi_d, ca.DM.zeros(2), camera, gains, Kc)
    one.feature_loop = ca.Function(
        "feature_loop", [xi_d, camera, gains, Kc],
        [ca.substitute(ca.jacobian(J @ mu_0, xi), xi, xi_d), ca.substitute(J, xi, xi_d)],
        ["xi_d", "camera", "gains", "Kc"], ["A", "B"])
    # One controller step per frame: (23), mu_ref_dot along the vision model xi_dot = J mu + J_T v_T
    # (14) by automatic differentiation with v_T held, and (30).
    mu_ref, v_out = law(xi, xi_d, v_T, camera, gains, Kc)
    J_, JT_ = base.image_jacobian(xi, camera)
    rate = ca.jtimes(mu_ref, xi, J_ @ x.mu + JT_ @ v_T)
    mu_cmd = base.compensation(x.mu, mu_ref, rate, x.theta, x.comp)
    one.step = ca.Function(
        f"controller_step_{name}",
        [xi, xi_d, v_T, x.mu, camera, gains, Kc, x.theta, x.comp],
        [mu_cmd, mu_ref, rate, v_out],
        ["xi", "xi_d", "v_T", "mu", "camera", "gains", "Kc", "theta", "compensation"],
        ["mu_r", "mu_ref", "mu_ref_dot", "v_xi"])
    return one


def user_functions(law: UserLaw) -> SimpleNamespace:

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

        one = _controller_functions(str(law), *matrices(law), functions(),
                                    _inputs(law.gain_names))
        _write_keyed(p, {k: getattr(one, k).serialize() for k in _KEYED}, key)

    def load_one(p, fresh):
        stored = _read_keyed(p, key)
        return SimpleNamespace(**{k: ca.Function.deserialize(stored[k]) for k in _KEYED})

    return cache.load_entry(path, key, build, load_one)
