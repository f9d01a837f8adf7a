"""Target motion in the world frame: a straight line at constant velocity plus an optional lateral
sinusoid (a curved path with varying speed and heading), as casadi expressions of time.
Its velocity is taken by automatic differentiation where it is used."""

from __future__ import annotations

import functools
import math
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from .scenario import Target

__all__ = ["position", "motion_parameters", "function", "N_PARAMETERS"]

#: [x0, y0, vx, vy, amplitude, period]
N_PARAMETERS = 6


def motion_parameters(target: Target) -> NDArray[np.float64]:
    """The motion parameter vector of a :class:`pvs_verify.model.scenario.Target`."""
    return np.array([*target.position, *target.velocity, target.amplitude, target.period])


def _normal(vx, vy):
    speed = ca.sqrt(vx ** 2 + vy ** 2)
    # Left normal of the velocity; for a target without a constant part the sinusoid runs along y.
    return (ca.if_else(speed > 0, -vy / ca.fmax(speed, 1e-300), 0),
            ca.if_else(speed > 0, vx / ca.fmax(speed, 1e-300), 1))


def position(t: ca.SX, p: ca.SX) -> ca.SX:
    """p(t) = p0 + v t + A n sin(2 pi t / P), n the left normal of v."""
    nx, ny = _normal(p[2], p[3])
    s = p[4] * ca.sin(2 * math.pi * t / p[5])
    return ca.vertcat(p[0] + p[2] * t + s * nx, p[1] + p[3] * t + s * ny)


@functools.cache
def function() -> ca.Function:
    """casadi Function (t, p) -> (position, velocity) of the target, the velocity by automatic
    differentiation."""
    t, p = ca.SX.sym("t"), ca.SX.sym("p", N_PARAMETERS)
    pos = position(t, p)
    return ca.Function("target", [t, p], [pos, ca.jtimes(pos, t, ca.SX(1.0))], ["t", "p"],
                       ["position", "velocity"])

