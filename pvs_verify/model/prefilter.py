"""The reference prefilter between the kinematic law (23) and the compensation (30).

At each control step k (period T) the reference the compensation tracks is

    mu_f[k] = mu_f[k-1] + clip(sat(mu_ref[k]) - mu_f[k-1], -a T, a T),

``sat`` clipping v to [-bound_v, bound_v] and omega to [-bound_omega, bound_omega] each on its
own (componentwise, docs/repair.md says why), ``a`` = (a_v, a_omega) the rate bounds; the rate
(30) takes is mu_f_dot = (mu_f[k] - mu_f[k-1]) / T, so |mu_f| <= bound and |mu_f_dot| <= a at
every step by construction. Before the first step mu_f is the measured velocity, saturated.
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
    """(mu_prev, mu_ref, bound, rate, T) -> (mu_f, mu_f_dot): one step of the prefilter."""
    prev, ref, bound, rate = (ca.SX.sym(n, 2) for n in ("mu_prev", "mu_ref", "bound", "rate"))
    T = ca.SX.sym("T")
    saturated = ca.fmin(ca.fmax(ref, -bound), bound)
    step = ca.fmin(ca.fmax(saturated - prev, -rate * T), rate * T)
    mu_f = prev + step
    return ca.Function("prefilter", [prev, ref, bound, rate, T], [mu_f, step / T],
                       ["mu_prev", "mu_ref", "bound", "rate", "T"], ["mu_f", "mu_f_dot"])


def speed_bounds(c: Controller) -> tuple[float, float]:
    """(|v_f| bound [m/s], |omega_f| bound [rad/s]) of controller ``c``."""
    return (c.prefilter_v, c.prefilter_omega)


def rate_bounds(c: Controller) -> tuple[float, float]:
    """(|v_f_dot| bound [m/s^2], |omega_f_dot| bound [rad/s^2]) of controller ``c``."""
    return (c.prefilter_a_v, c.prefilter_a_omega)
