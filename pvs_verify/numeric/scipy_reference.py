"""A plain scipy ``solve_ivp`` + numpy implementation of the continuous closed loop.

It is the baseline of the simulator benchmark and an independent route to the same trajectory:
the closed loop is assembled in sympy (features, (23), (30) with mu_ref_dot by symbolic
differentiation, (29)) and turned into one numpy function; no casadi is involved.
Exact v_T, Pioneer dynamics, the paper's camera model.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any, Literal, Protocol, cast

import numpy as np
import sympy as sp
from numpy.typing import ArrayLike, NDArray
from scipy.integrate import solve_ivp

from derivations import controllers, kinematic, paper, vision
from derivations import symbols as S
from derivations.dynamics import compensation_law
from derivations.controller_choices import Variant
from ..model.choices import Dynamics, EstimatorKind
from ..model.closed_loop import parameters

if TYPE_CHECKING:
    from ..model.scenario import Scenario

__all__ = ["numpy_rhs", "solve_reference", "kinematic_expression", "kinematic_rhs",
           "kinematic_parameters", "numpy_step"]


class _NumpyStep(Protocol):
    """What :func:`numpy_step` returns: ``step(*args)`` -> mu_r, and the two parts of it."""

    flatten: Callable[..., list[float]]
    lambdified: Callable[..., Any]

    def __call__(self, *args: ArrayLike) -> NDArray[np.float64]: ...


_px, _py, _th, _v, _w, _t = sp.symbols("px py th v_state w_state t_ref", real=True)
_target = sp.symbols("tx0 ty0 tvx tvy", real=True)


def _on_features():
    """Features and v_T of a straight-line target (the amplitude term is left out of this
    baseline) as functions of the pose and t."""
    tx = _target[0] + _target[2] * _t
    ty = _target[1] + _target[3] * _t
    cx, cz = vision.world_to_camera(tx - _px, ty - _py, _th)
    xi = vision.features_in_camera().subs({vision.xc: cx, vision.zc: cz})
    vx, vz = vision.world_to_camera(_target[2], _target[3], _th)           # (10)
    return {S.x_m: xi[0], S.d_m: xi[1], S.e1: xi[0] - S.xd1, S.e2: xi[1] - S.xd2,
            S.vTx: vx, S.vTz: vz}


@functools.cache
def kinematic_expression(variant: Variant | str = Variant.PROOF) -> sp.Matrix:
    """The kinematic loop (ideal robot, exact v_T): pose rates (1) with mu = mu_ref (23), and
    the integrands of (22) and (26), v_xi^T (mu + J^-1 J_T v_T) and ||v_xi||^2, as one sympy
    vector in (t, [x, y, theta, supply, v_sq], params) with the params of
    :func:`kinematic_parameters`."""
    on_features = _on_features()
    v_xi = controllers.variant_output(variant)
    mu_ref = kinematic.kinematic_law(v_xi, paper.Kc_23)                   # (23)
    v_T = sp.Matrix([S.vTx, S.vTz])
    supply = (v_xi.T * (mu_ref + vision.feedforward_matrix() * v_T))[0, 0]
    v_sq = (v_xi.T * v_xi)[0, 0]
    pose_dot = vision.unicycle(_th, mu_ref[0], mu_ref[1])                 # (1)
    return sp.Matrix([*pose_dot, supply, v_sq]).subs(on_features)


def kinematic_rhs(variant: Variant | str = Variant.PROOF,
                  modules: str = "numpy") -> Callable[..., Any]:
    """:func:`kinematic_expression` as a function f(t, y, params) of ``modules`` (e.g.
    "numpy", or "jax" for the benchmark against diffrax)."""
    params = (S.f, S.D, S.xd1, S.xd2, *S.kinematic_gains(), S.kc1, S.kc2, *_target)
    return sp.lambdify((_t, (_px, _py, _th, sp.Symbol("q1"), sp.Symbol("q2")), params),
                       list(kinematic_expression(variant)), modules=modules, cse=True)


def kinematic_parameters(s: Scenario) -> tuple[float, ...]:
    """The numbers of :func:`kinematic_rhs`'s params for scenario ``s``."""
    n = parameters(s)
    return (*n["camera"], *n["xi_d"], *n["gains"], *n["Kc"], *n["target"][:4])


@functools.cache
def _rhs_expression(variant):
    on_features = _on_features()
    v_xi = controllers.variant_output(variant)
    mu_ref = kinematic.kinematic_law(v_xi, paper.Kc_23).subs(on_features)  # (23)
    pose_dot = vision.unicycle(_th, _v, _w)                               # (1)
    mu_ref_dot = mu_ref.jacobian([_px, _py, _th, _t]) * sp.Matrix([*pose_dot, 1])
    mu = sp.Matrix([_v, _w])
    mu_r = compensation_law(mu_ref, mu_ref_dot, paper.H_29, paper.C_29, paper.F_29).subs(
        {S.v: _v, S.omega: _w, S.mu_t1: _v - mu_ref[0], S.mu_t2: _w - mu_ref[1]})     # (30)
    C = paper.C_29.subs({S.omega: _w})
    F = paper.F_29.subs({S.v: _v})
    mu_dot = paper.H_29.inv() * (mu_r - C * mu - F * mu)                   # (29)
    return sp.Matrix([*pose_dot, *mu_dot])


@functools.cache
def numpy_rhs(variant: Variant | str = Variant.PROOF) -> Callable[..., Any]:
    """f(t, y, params) as a numpy function; params in the order of :func:`_param_symbols`."""
    expr = _rhs_expression(variant)
    return sp.lambdify((_t, (_px, _py, _th, _v, _w), _param_symbols()), list(expr),
                       modules="numpy", cse=True)


def _param_symbols():
    return (S.f, S.D, S.xd1, S.xd2, *S.kinematic_gains(), S.kc1, S.kc2, *S.th,
            S.lv, S.kv, S.lw, S.kw, *_target)


def _param_values(s):
    n = parameters(s)
    return (*n["camera"], *n["xi_d"], *n["gains"], *n["Kc"], *n["theta"], *n["compensation"],
            *n["target"][:4])


# Returns scipy's OdeResult (a class scipy does not export): Any.
def solve_reference(s: Scenario,
                    t_eval: NDArray[np.floating[Any]] | Sequence[float] | None = None,
                    method: Literal["RK23", "RK45", "DOP853", "Radau", "BDF", "LSODA"] = "LSODA"
                    ) -> Any:
    """Integrate scenario ``s`` (straight-line target, exact v_T) with scipy, same tolerances."""
    if (s.target.amplitude != 0 or s.estimator.kind is not EstimatorKind.EXACT
            or s.robot.dynamics is not Dynamics.PIONEER3DX):
        raise ValueError("the reference loop covers straight-line targets, exact v_T and the "
                         "Pioneer dynamics only")
    f = numpy_rhs(s.controller.variant)
    params = _param_values(s)
    y0 = np.array([*s.robot.pose, *s.robot.velocity], dtype=float)
    return solve_ivp(lambda t, y: f(t, y, params), (0.0, s.duration), y0, method=method,
                     t_eval=t_eval, rtol=s.simulation.rtol, atol=s.simulation.atol)


@functools.cache
def numpy_step(variant: Variant | str = Variant.PROOF) -> _NumpyStep:

    """One controller step of ``variant`` assembled in sympy and lambdified to numpy, with the
    arguments of the generated ``pvs_step_<variant>`` (xi, xi_d, v_T, mu, camera, gains, Kc,
    theta, compensation): (23), mu_ref_dot = d mu_ref/d xi (J mu + J_T v_T) along (14), and
    (30). Returns f(*args) -> mu_r (array of 2). An independent route to the generated C."""
    mu = sp.Matrix([S.v, S.omega])
    v_T = sp.Matrix([S.vTx, S.vTz])
    mu_ref = kinematic.kinematic_law(controllers.variant_output(variant), paper.Kc_23).subs(
        {S.e1: S.x_m - S.xd1, S.e2: S.d_m - S.xd2})
    xi_rate = vision.image_jacobian() * mu + vision.target_jacobian() * v_T        # (14)
    mu_ref_dot = mu_ref.jacobian([S.x_m, S.d_m]) * xi_rate
    mu_r = compensation_law(mu_ref, mu_ref_dot, paper.H_29, paper.C_29, paper.F_29).subs(
        {S.mu_t1: S.v - mu_ref[0], S.mu_t2: S.omega - mu_ref[1]})                  # (30)
    groups = ((S.x_m, S.d_m), (S.xd1, S.xd2), (S.vTx, S.vTz), (S.v, S.omega), (S.f, S.D),
              S.kinematic_gains(), (S.kc1, S.kc2), S.th, (S.lv, S.kv, S.lw, S.kw))
    fn = sp.lambdify([sym for group in groups for sym in group], list(mu_r), modules="numpy",
                     cse=True)

    def flatten(*args):
        return [float(x) for a in args for x in np.ravel(a)]

    def step(*args):
        return np.array(fn(*flatten(*args)), dtype=float)

    stepper = cast(_NumpyStep, step)
    stepper.flatten, stepper.lambdified = flatten, fn     # for timing the numpy evaluation alone
    return stepper

