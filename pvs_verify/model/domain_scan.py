"""A user's controller scanned over the physical domain before any run.

A formula the reader accepts is finite and real somewhere, but may not be everywhere
(``k1/xi_tilde_1`` at the goal, ``sqrt(x_m)`` left of the image centre). The numeric commands
look for such points first, with the compiled Functions of the controller (K and its output
v_xi) at a seeded set of features: the goal, the corners and edges of the image, and
:data:`SAMPLES` seeded points of it, with the scenario's gains and, for a sweep, the gains
scaled to the ends of its range and at seeded draws inside it. A point where K or v_xi is not
finite (a complex value is not finite there) is a usage error naming the key and the point,
before any computing.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .closed_loop import gain_names, parameters
from .casadi_functions import functions

if TYPE_CHECKING:
    from .scenario import Scenario

__all__ = ["scan", "SAMPLES", "D_M_RANGE"]

#: Seeded points of the image per gain set.
SAMPLES = 512
#: The apparent widths d_m [px] scanned: from a target 100 m away to one at the robot's
#: radius, as f D / z.
D_M_RANGE = (100.0, 0.2)


def _features(s, rng):
    half = s.camera.image_width / 2
    f_D = s.camera.f * s.camera.D
    d_lo, d_hi = f_D / D_M_RANGE[0], f_D / D_M_RANGE[1]
    xs = np.concatenate([[-half, 0.0, half], rng.uniform(-half, half, SAMPLES)])
    ds = np.concatenate([[d_lo, (d_lo + d_hi) / 2, d_hi], rng.uniform(d_lo, d_hi, SAMPLES)])
    corners = np.array([[x, d] for x in xs[:3] for d in ds[:3]])
    return np.vstack([np.asarray(s.controller.xi_d, dtype=float)[None, :], corners,
                      np.column_stack([xs[3:], ds[3:]])])


def scan(s: Scenario, gain_scale: tuple[float, float] | None = None,
         seed: int = 0) -> str | None:

    """None, or the one-line reason a user's controller cannot be run: the key of the entry
    that is not finite and the point.

    Parameters
    ----------
    s : Scenario
    gain_scale : (float, float), optional
        A sweep's range of gain factors: the gains are also scanned scaled by both ends and by
        seeded draws (log-uniform) inside it.
    seed : int
    """
    c = s.controller
    if not c.custom:
        return None
    fn = functions()
    K, law = fn.gain_matrix[c.law], fn.kinematic[c.law]
    p = parameters(s)
    rng = np.random.default_rng([seed, 11])
    xi = _features(s, rng)
    gain_sets = [("the scenario's gains", p["gains"])]
    if gain_scale is not None:
        lo, hi = gain_scale
        gain_sets += [(f"the gains times {lo:g}", p["gains"] * lo),
                      (f"the gains times {hi:g}", p["gains"] * hi)]
        for _ in range(4):
            scales = np.exp(rng.uniform(np.log(lo), np.log(hi), len(p["gains"])))
            gain_sets.append(("the gains times a drawn factor each", p["gains"] * scales))
    names = gain_names(c.law)
    K_keys = ("K11", "K21", "K12", "K22")
    v_keys = ("v_xi_1", "v_xi_2") if c.v_xi_1 else ("v_xi (J^T K xi~) 1", "v_xi (J^T K xi~) 2")
    n = len(xi)
    K_map = K.map(n)
    law_map = law.map(n)
    for what, gains in gain_sets:
        # K is 2x2 per point: the map gives [K(1) K(2) ...] (2 x 2n); rows K11, K21, K12, K22.
        Ks = np.asarray(K_map(xi.T, np.tile(p["xi_d"][:, None], n), np.tile(gains[:, None], n)))
        Ks = Ks.reshape(2, n, 2).transpose(2, 0, 1).reshape(4, n)
        _, v = law_map(xi.T, np.tile(p["xi_d"][:, None], n), np.zeros((2, n)),
                       np.tile(p["camera"][:, None], n), np.tile(gains[:, None], n),
                       np.tile(p["Kc"][:, None], n))
        for values, keys in ((Ks, K_keys), (np.asarray(v), v_keys)):
            bad = ~np.isfinite(values)
            if bad.any():
                row, col = np.argwhere(bad)[0]
                key = keys[row]
                prefix = "controller." if key in c.formulas else ""
                point = f"x_m = {xi[col, 0]:.6g} px, d_m = {xi[col, 1]:.6g} px"
                extra = "" if what == "the scenario's gains" else (
                    " (" + ", ".join(f"{k} = {g:.6g}" for k, g in zip(names, gains)) + ")")
                return (f"{prefix}{key}: not finite at {point} with {what}{extra}: the "
                        "controller cannot be run there")
    return None
