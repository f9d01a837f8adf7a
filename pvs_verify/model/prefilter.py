"""The reference prefilter between the kinematic law (23) and the compensation (30).

At each control step k (period T) the reference the compensation tracks is

    mu_f[k] = mu_f[k-1] + clip(sat(mu_ref[k]) - mu_f[k-1], -a T, a T),

``sat`` clipping v to [-bound_v, bound_v] and omega to [-bound_omega, bound_omega] each on its
own (componentwise, docs/repair.md says why), ``a`` = (a_v, a_omega) the rate bounds. The rate
(30) takes is, per component, the law's own rate mu_ref_dot clipped to [-a, a] where the
component passes through unchanged (mu_f = mu_ref), and the finite difference
(mu_f[k] - mu_f[k-1]) / T where the prefilter acts; so |mu_f| <= bound and |mu_f_dot| <= a at
every step by construction. (The finite difference everywhere differentiates the pixel
noise: on experiment 1 at 30 fps, 1 px, the settled error grew from 3.1 px to 5.5 px with the
prefilter's bounds never reached; docs/repair.md.) Before the first step mu_f is the measured
velocity, saturated.
One casadi Function, used by the Python reference loop and the compiled loop alike.
"""

from __future__ import annotations

import functools
from typing import TYPE_CHECKING

import casadi as ca

if TYPE_CHECKING:
    from .scenario import Controller

__all__ = ["prefilter_step", "speed_bounds", "rate_bounds"]


@functools.cache
def prefilter_step() -> ca.Function:
    """(mu_prev, mu_ref, mu_ref_dot, bound, rate, T) -> (mu_f, mu_f_dot): one step of the
    prefilter, componentwise. ``mu_ref_dot`` is the law's own rate (along the vision model);
    the rate returned for (30) is it, clipped to the rate bound, where the component passes
    through (neither saturated nor rate-limited, so mu_f = mu_ref), and the finite difference
    (mu_f - mu_prev) / T where the prefilter acts: bounded by ``rate`` either way."""
    prev, ref, ref_dot, bound, rate = (ca.SX.sym(n, 2) for n in (
        "mu_prev", "mu_ref", "mu_ref_dot", "bound", "rate"))
    T = ca.SX.sym("T")
    saturated = ca.fmin(ca.fmax(ref, -bound), bound)
    wanted = saturated - prev
    step = ca.fmin(ca.fmax(wanted, -rate * T), rate * T)
    passes = ca.logic_and(ca.fabs(ref) <= bound, ca.fabs(wanted) <= rate * T)
    mu_f_dot = ca.if_else(passes, ca.fmin(ca.fmax(ref_dot, -rate), rate), step / T)
    return ca.Function("prefilter", [prev, ref, ref_dot, bound, rate, T], [prev + step, mu_f_dot],
                       ["mu_prev", "mu_ref", "mu_ref_dot", "bound", "rate", "T"],
                       ["mu_f", "mu_f_dot"])


def speed_bounds(c: Controller) -> tuple[float, float]:
    """(|v_f| bound [m/s], |omega_f| bound [rad/s]) of controller ``c``."""
    return (c.prefilter_v, c.prefilter_omega)


def rate_bounds(c: Controller) -> tuple[float, float]:
    """(|v_f_dot| bound [m/s^2], |omega_f_dot| bound [rad/s^2]) of controller ``c``."""
    return (c.prefilter_a_v, c.prefilter_a_omega)
