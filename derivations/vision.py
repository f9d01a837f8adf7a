"""Section 3: the vision system model, derived from the geometry (pinhole camera on a unicycle).

Every quantity is computed from the geometry or from an earlier derived quantity; the printed
forms in :mod:`derivations.paper` are only compared with them.
"""

import functools
from collections.abc import Callable
from typing import Any

import sympy as sp

from . import paper
from .equality import PHYSICAL, compare, sign_definite
from .symbols import D, d, d_m, f, omega, phi, v, vTx, vTz, x_m
from .claims import Check, check, from_comparison, show, symbolic
from .verdict import Verdict
from .kept import kept

__all__ = [
    "unicycle", "world_to_camera", "camera_to_world", "polar_posture", "features_in_camera", "features_from_projection", "silhouette_features",
    "image_jacobian_polar", "robot_polar_jacobian", "target_velocity_map", "target_polar_jacobian",
    "to_features", "to_polar", "image_jacobian", "target_jacobian", "feedforward_matrix",
    "direct_feature_rate",
]

# World quantities as plain symbols: relative position of the target (X, Y) = target - robot,
# robot heading theta, and the target's world velocity.
X, Y = sp.symbols("X Y", real=True)
theta = sp.Symbol("theta", real=True)
xt_dot, yt_dot = sp.symbols("xdot_T ydot_T", real=True)

# Radius-to-distance ratio of the silhouette model.
rho = sp.Symbol("rho", positive=True)


def unicycle(heading: sp.Expr, v_: sp.Expr, omega_: sp.Expr) -> sp.Matrix:
    """(1): the unicycle, world-frame pose rates (x_dot, y_dot, theta_dot) of the robot."""
    return sp.Matrix([v_ * sp.cos(heading), v_ * sp.sin(heading), omega_])


def world_to_camera(dx: sp.Expr, dy: sp.Expr, heading: sp.Expr) -> tuple[sp.Expr, sp.Expr]:
    """Camera coordinates ``(x_Tmc, z_Tmc)`` of a world offset: Z along the heading, X to the right."""
    return (dx * sp.sin(heading) - dy * sp.cos(heading),
            dx * sp.cos(heading) + dy * sp.sin(heading))


def camera_to_world(xc: sp.Expr, zc: sp.Expr, heading: sp.Expr) -> tuple[sp.Expr, sp.Expr]:
    """Inverse of :func:`world_to_camera` (a rotation, so its transpose)."""
    return (xc * sp.sin(heading) + zc * sp.cos(heading),
            -xc * sp.cos(heading) + zc * sp.sin(heading))


def polar_posture(dx: sp.Expr, dy: sp.Expr, heading: sp.Expr) -> tuple[sp.Expr, sp.Expr]:
    """(5) read backwards: the relative posture (phi, d) of a target at the world offset
    (dx, dy) = target - robot, seen from a robot with this heading; phi is the bearing from the
    optical axis Z_mc (positive to the right), d the distance from C."""
    cx, cz = world_to_camera(dx, dy, heading)
    return sp.atan2(cx, cz), sp.sqrt(cx ** 2 + cz ** 2)


def _polar_substitution():
    """World offset (X, Y) written through (d, phi, theta) by (5): x_Tmc = d sin(phi), z_Tmc = d cos(phi)."""
    wx, wy = camera_to_world(d * sp.sin(phi), d * sp.cos(phi), theta)
    return {X: wx, Y: wy}


#: Camera-frame coordinates of the target's centre (x_Tmc, z_Tmc).
xc, zc = sp.symbols("x_Tmc z_Tmc", real=True)


@functools.cache
def features_in_camera() -> sp.Matrix:
    """(3)-(4): x_m from the projected centre, d_m from the two projected end points of the
    diameter P1, P2 (parallel to the image plane, at the centre's depth), in (x_Tmc, z_Tmc)."""
    x_centre = f * xc / zc                                          # (3) at the centre
    x1, x2 = f * (xc - D / 2) / zc, f * (xc + D / 2) / zc           # (3) at P1 and P2
    return sp.Matrix([x_centre, sp.simplify(x2 - x1)])              # (4)


@functools.cache
def features_from_projection() -> sp.Matrix:
    """(6): the features (4) in the relative posture (phi, d), through (5)."""
    return sp.simplify(features_in_camera().subs({xc: d * sp.sin(phi), zc: d * sp.cos(phi)}))


@functools.cache
def silhouette_features() -> sp.Matrix:
    """What a pinhole camera really sees of a cylinder of radius D/2: its two tangent lines.

    The occluding edges are at bearings phi +- alpha with sin(alpha) = rho = D / (2 d); the
    measured centre is the midpoint of the two edge images and the width their difference.
    Returned in (phi, rho) with d = D / (2 rho).
    """
    alpha = sp.asin(rho)
    left, right = f * sp.tan(phi - alpha), f * sp.tan(phi + alpha)
    centre = sp.simplify(sp.expand_trig((left + right) / 2))
    width = sp.simplify(sp.expand_trig(right - left))
    return sp.Matrix([centre, width])


def image_jacobian_polar(xi: sp.Matrix | None = None) -> sp.Matrix:
    """(7): J1 = d(xi_1, xi_2) / d(phi, d)."""
    xi = features_from_projection() if xi is None else xi
    return sp.simplify(xi.jacobian([phi, d]))


@functools.cache
def _polar_of_world():
    return polar_posture(X, Y, theta)


def _time_derivative(expr, x_dot, y_dot, theta_dot):
    return (sp.diff(expr, X) * x_dot + sp.diff(expr, Y) * y_dot + sp.diff(expr, theta) * theta_dot)


@functools.cache
def robot_polar_jacobian() -> sp.Matrix:
    """(9): J2, from the unicycle (1) with the target fixed.

    (phi, d) are functions of the world offset (X, Y) = target - robot and the heading; with
    x_dot = v cos(theta), y_dot = v sin(theta), theta_dot = omega and a fixed target,
    X_dot = -v cos(theta), Y_dot = -v sin(theta).
    """
    x_dot, y_dot, theta_dot = unicycle(theta, v, omega)
    rates = sp.Matrix([_time_derivative(q, -x_dot, -y_dot, theta_dot) for q in _polar_of_world()])
    J2 = rates.jacobian([v, omega])
    return _simplify_polar(J2.subs(_polar_substitution()))


def _simplify_polar(expr):
    """Simplify an expression of (d, phi, theta) on |phi| < pi/2 (so cos(phi) > 0)."""
    expr = expr.applyfunc(lambda e: sp.simplify(sp.trigsimp(sp.simplify(e))))
    return expr.applyfunc(sp.simplify)


def target_velocity_map() -> sp.Matrix:
    """(10): A, from differentiating (5) in time with the robot fixed."""
    polar_position = sp.Matrix([d * sp.sin(phi), d * sp.cos(phi)])     # (5)
    return polar_position.jacobian([phi, d])


def target_polar_jacobian() -> sp.Matrix:
    """(11): J0 = A^-1."""
    return sp.simplify(target_velocity_map().inv())


def to_features(expr: Any) -> Any:
    """Rewrite an expression of (phi, d) in the image features (x_m, d_m), |phi| < pi/2.

    From (6): tan(phi) = x_m / f and d = f D / (d_m cos(phi)) = D sqrt(f^2 + x_m^2) / d_m.
    """
    sub = {phi: sp.atan(x_m / f), d: D * sp.sqrt(f ** 2 + x_m ** 2) / d_m}
    out = sp.sympify(expr).subs(sub)
    return out.applyfunc(sp.simplify) if isinstance(out, sp.MatrixBase) else sp.simplify(out)


def to_polar(expr: Any) -> Any:
    """Rewrite an expression of (x_m, d_m) in (phi, d) through (6)."""
    xi = features_from_projection()
    return sp.sympify(expr).subs({x_m: xi[0], d_m: xi[1]})


@kept
def image_jacobian() -> sp.Matrix:
    """(12), (16): J = J1 J2 in the image features."""
    return to_features(image_jacobian_polar() * robot_polar_jacobian())


@functools.cache
def target_jacobian() -> sp.Matrix:
    """(13), (15): J_T = J1 J0 in the image features."""
    return to_features(image_jacobian_polar() * target_polar_jacobian())


@functools.cache
def feedforward_matrix() -> sp.Matrix:
    """J^-1 J_T, the feed-forward matrix of (23), in the image features."""
    return sp.simplify(image_jacobian().inv() * target_jacobian())


@functools.cache
def direct_feature_rate() -> sp.Matrix:
    """xi_dot of a moving target seen from a moving robot, differentiated in world coordinates.

    Returned in (phi, d, theta) with the target's world velocity written through its camera-frame
    components v_T = (v_Tx, v_Tz) as (10) defines them (robot held still).
    """
    cx, cz = world_to_camera(X, Y, theta)
    xi_world = features_in_camera().subs({xc: cx, zc: cz})             # (4)
    rate = xi_world.applyfunc(lambda q: _time_derivative(
        q, xt_dot - v * sp.cos(theta), yt_dot - v * sp.sin(theta), omega))
    wx, wy = camera_to_world(vTx, vTz, theta)
    return _simplify_polar(rate.subs({xt_dot: wx, yt_dot: wy}).subs(_polar_substitution()))


# --------------------------------------------------------------------------- checks

@check("vision.features")
def check_features(printed: sp.Matrix = paper.features_6) -> Verdict:
    derived = features_from_projection()
    cmp = compare(derived, printed)
    if cmp.equal is not True:
        return from_comparison("vision.features", "xi (6)", derived, printed, cmp)
    # Against the true silhouette: width ratio and centre offset in (phi, rho), rho = D/(2d).
    sil = silhouette_features()
    model = derived.subs(d, D / (2 * rho))
    ratio = sp.simplify(sil[1] / model[1])
    # ratio = 1 <=> cos^2(phi)(1 - cos^2(phi)) + rho^2 (cos^2(phi) - rho^2) = 0 (squared form);
    # both terms are >= 0 while the target is fully in front (cos^2(phi) > rho^2).
    c = sp.Symbol("c", positive=True)
    exact_condition = sp.factor(sp.expand(
        (c ** 2 - rho ** 2) ** 2 - c ** 2 * (1 - rho ** 2)))
    rows = []
    for dist, bearing in ((0.63, 0.0), (1.0, 0.0), (1.0, 0.3), (2.0, 0.5), (0.4, 0.0)):
        r = D / (2 * dist)
        num = {rho: r.subs(D, 0.2), phi: bearing, f: 850}
        width_err = float(ratio.subs(num) - 1)
        centre_err = float((sil[0] - model[0]).subs(num))
        rows.append(f"d={dist} m, phi={bearing} rad: d_m error {100 * width_err:+.3f} %, "
                    f"x_m error {centre_err:+.3f} px")
    return symbolic(
        "vision.features", "conditional",
        "(6) follows from projecting the centre and the diameter end points; a real cylinder's "
        "silhouette gives it only as D/d -> 0 at phi = 0",
        derived=show(derived), printed=show(printed), compared=cmp.describe(),
        silhouette=show(sil),
        width_ratio=f"silhouette width / d_m = {sp.sstr(ratio)} (rho = D/(2d))",
        condition=("exact only in the limit rho = D/(2d) -> 0 with phi = 0: the squared form of "
                   f"ratio = 1 is {sp.sstr(exact_condition)} = 0 with c = cos(phi), i.e. "
                   "c^2 (1 - c^2) + rho^2 (c^2 - rho^2) = 0, a sum of two terms >= 0 that "
                   "vanishes only for c = 1 and rho = 0; to first order the d_m error is "
                   "(sec(phi) - 1) + rho^2/2"),
        examples="; ".join(rows) + " (D = 0.2 m, f = 850 px)",
    )


def _matches(claim_id: str, what: str, derived: Any, printed: Any, **detail: Any) -> Verdict:
    """The verdict of "printed ``what`` equals the derived one", compared entry by entry."""
    return from_comparison(claim_id, what, derived, printed, compare(derived, printed), **detail)


def _printed_equals(claim_id: str, what: str, derive: Callable[[], Any], printed: Any,
                    **detail: Any) -> Check[...]:
    """A check that the printed form ``printed`` equals ``derive()``; called with another
    ``printed``, it checks that one instead."""
    @check(claim_id)
    def run(printed: Any = printed) -> Verdict:
        return _matches(claim_id, what, derive(), printed, **detail)

    run.__name__ = run.__qualname__ = "check_" + claim_id.split(".", 1)[1]
    return run


check_J1 = _printed_equals("vision.J1", "J1 (8)", image_jacobian_polar, paper.J1_8)
check_J2 = _printed_equals(
    "vision.J2", "J2 (9)", robot_polar_jacobian, paper.J2_9,
    method="d/dt of (phi, d) = (atan2(x_Tmc, z_Tmc), |(x_Tmc, z_Tmc)|) along the unicycle (1), "
           "target fixed")
check_A = _printed_equals("vision.A", "A (10)", target_velocity_map, paper.A_10)
check_J0 = _printed_equals("vision.J0", "J0 = A^-1 (11)", target_polar_jacobian, paper.J0_11)


@check("vision.JT")
def check_JT(printed: sp.Matrix = paper.JT_15) -> Verdict:
    derived = target_jacobian()
    polar = sp.simplify(image_jacobian_polar() * target_polar_jacobian())
    return _matches("vision.JT", "J_T (15)", derived, printed, polar=show(polar))


@check("vision.J")
def check_J(printed: sp.Matrix = paper.J_16) -> Verdict:
    derived = image_jacobian()
    polar = sp.simplify(image_jacobian_polar() * robot_polar_jacobian())
    return _matches("vision.J", "J (16)", derived, printed, polar=show(polar))


@check("vision.model")
def check_vision_model(J: sp.Matrix = paper.J_16, JT: sp.Matrix = paper.JT_15) -> Verdict:
    """(14) with the printed J, J_T against xi_dot differentiated directly in world coordinates."""
    direct = direct_feature_rate()
    model = to_polar(J * sp.Matrix([v, omega]) + JT * sp.Matrix([vTx, vTz]))
    domain = PHYSICAL.with_ranges({theta: (-3.1, 3.1)})
    cmp = compare(direct, model, domain=domain, exact=False)
    return from_comparison("vision.model", "model xi_dot = J mu + J_T v_T (14), (15), (16)",
                           direct, model, cmp,
                           method="features (4) of world positions, differentiated with robot "
                                  "and target both moving")


@check("vision.J_invertible")
def check_J_invertible(J: sp.Matrix | None = None) -> Verdict:
    """det J in closed form; where J is singular on the physical domain."""
    J = image_jacobian() if J is None else J
    det = sp.factor(sp.simplify(J.det()))
    sign, info = sign_definite(det)
    if sign in ("positive", "negative"):
        return symbolic("vision.J_invertible", "pass",
                        f"det J = {sp.sstr(det)} never vanishes for a target in view (d_m > 0)",
                        det=sp.sstr(det),
                        singular_set="d_m = 0 only (target at infinite distance), outside the domain")
    if sign in ("sign change", "zero"):
        return symbolic("vision.J_invertible", "fail",
                        f"det J = {sp.sstr(det)} changes sign on the physical domain: J is "
                        "singular there", det=sp.sstr(det), points=info)
    return symbolic("vision.J_invertible", "inconclusive",
                    f"det J = {sp.sstr(det)}: {info}", det=sp.sstr(det))


@check("vision.Jinv_JT")
def check_Jinv_JT(J: sp.Matrix = paper.J_16, JT: sp.Matrix = paper.JT_15) -> Verdict:
    """J^-1 J_T in closed form, from the derived J, J_T, against the one the printed forms give."""
    derived = feedforward_matrix()
    printed = sp.simplify(J.inv() * JT)
    cmp = compare(derived, printed)
    return from_comparison("vision.Jinv_JT", "J^-1 J_T (from (15), (16))", derived, printed,
                           cmp, closed_form=show(derived),
                           polar=show(sp.simplify(to_polar(derived))))


#: This section's checks in report order (read by :mod:`.checks`).
VISION_CHECKS = (check_features, check_J1, check_J2, check_A, check_J0, check_JT, check_J,
                 check_vision_model, check_J_invertible, check_Jinv_JT)
