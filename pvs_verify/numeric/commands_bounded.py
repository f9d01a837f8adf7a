"""The claim ``kinematic.commands_bounded``: whether the commands mu_r of (30)-(32) stay within
a spec's |v| <= max_v, |omega| <= max_omega over the stated ranges of a family, for a
controller and its gains.

It is decided by sound means only:

- with the reference prefilter on (:mod:`pvs_verify.model.prefilter`) the reference (30)
  tracks is bounded, |mu_f| <= the prefilter's bounds and |mu_f_dot| <= its rates, and
  :func:`derivations.command_bounds.command_bound` bounds |mu_r| exactly (rational interval
  arithmetic over (30) derived from the model) on a box of measured speeds that
  :func:`derivations.command_bounds.reachable_speeds` shows the Pioneer 3-DX cannot leave under
  commands so bounded: ``pass`` where that bound is within the spec;
- a claim fails only by a counterexample: a point of the stated ranges (features in view,
  target velocity, measured speed) at which (30) evaluated as the controller runs it gives a
  command beyond the spec by more than the evaluation's rounding bound. Without the prefilter
  no sound bound is formed (mu_ref and its rate are not bounded by construction), so the claim
  is ``fail`` with a counterexample or else ``inconclusive``; with it, a bound above the spec
  is checked at the box's corners, ``fail`` where a corner exceeds the spec, else
  ``inconclusive`` (the bound is not attained within the rounding bound).
"""

from __future__ import annotations

import itertools
import math
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from derivations.command_bounds import command_bound, reachable_speeds
from derivations.paper_numbers import PIONEER_PARAMETERS
from derivations.verdict import Verdict
from ..model import prefilter
from ..model.casadi_functions import functions
from ..model.closed_loop import parameters
from ..model.repair_spec import COMMANDS_BOUNDED

if TYPE_CHECKING:
    from ..model.scenario import Scenario

__all__ = ["StatedRanges", "commands_bounded", "COMMAND_ROUNDING"]

_REF = "(23), (30)-(32), Section 4.4"
#: Relative rounding bound of a command evaluated in double precision (casadi, a few hundred
#: operations): a counterexample must exceed the spec by more than this times max(1, |value|).
COMMAND_ROUNDING = 1e-9
#: Factors of the robot's own limits tried, in order, as the box of measured speeds.
_SPEED_BOXES = (1.0, 1.5, 2.0, 4.0)


class StatedRanges(NamedTuple):
    """The stated ranges of a family that the claim covers.

    Attributes
    ----------
    distance : (float, float)
        Distance of the target from the camera [m] (the goal's distance is added by the claim).
    speed : float
        Largest target speed [m/s] (constant part plus the sinusoid's largest lateral speed).
    acceleration : float
        Largest target acceleration [m/s^2] (the sinusoid's); the controller's mu_ref_dot holds
        v_T over a step, so it enters the sampled commands only through the estimate.
    """

    distance: tuple[float, float]
    speed: float
    acceleration: float


def _up(q):
    """A rational shown to 6 digits, rounded up."""
    return f"{math.ceil(float(q) * 1e6 * (1 + 1e-12)) / 1e6:.6f}"


def _verdict(s, status, summary, **detail):
    return Verdict(id=COMMANDS_BOUNDED, paper_ref=_REF, kind="symbolic", status=status,
                   summary=summary, detail={k: v for k, v in detail.items() if v is not None},
                   variant=s.controller.label)


def _speed_box(s, theta, bound_of):
    """The first box of measured speeds (a factor of the robot's own limits) that the model
    (29) keeps under the commands ``bound_of(box)`` allows, and that holds the initial speed;
    None where none does."""
    r = s.robot
    for factor in _SPEED_BOXES:
        box = (factor * r.max_v, factor * r.max_omega)
        if abs(r.velocity[0]) > box[0] or abs(r.velocity[1]) > box[1]:
            continue
        if reachable_speeds(theta, bound_of(box), box):
            return box
    return None


def _corners(s, theta, box):
    """The largest |v_r|, |omega_r| of (30) evaluated at the corners of the prefilter's box."""
    fn, c = functions(), s.controller
    numbers = parameters(s)
    best = np.zeros(2)
    point = [[], []]
    sides = [box[0], box[1], *prefilter.speed_bounds(c), *prefilter.rate_bounds(c)]
    for signs in itertools.product((-1.0, 1.0), repeat=6):
        v, w, vf, wf, ad, wd = (b * g for b, g in zip(sides, signs))
        out = np.asarray(fn.compensation([v, w], [vf, wf], [ad, wd], numbers["theta"],
                                         numbers["compensation"])).ravel()
        for i in range(2):
            if abs(out[i]) > best[i]:
                best[i], point[i] = abs(out[i]), [v, w, vf, wf, ad, wd]
    return best, point


def _counterexample(s, ranges, max_v, max_omega, samples, seed):
    """A point of the stated ranges where (30) of the unfiltered controller commands beyond
    the spec: (excess, description) of the largest excess found, or None."""
    fn, c, cam = functions(), s.controller, s.camera
    numbers = parameters(s)
    step = fn.step[c.law]
    rng = np.random.default_rng(seed)
    near = min(ranges.distance[0], cam.f * cam.D / c.xi_d[1])
    d_m = cam.f * cam.D / rng.uniform(near, ranges.distance[1], samples)
    x_m = rng.uniform(-cam.image_width / 2, cam.image_width / 2, samples)
    heading = rng.uniform(-math.pi, math.pi, samples)
    limits = np.array([max_v, max_omega])
    robot = np.array([s.robot.max_v, s.robot.max_omega])
    best = None
    for i in range(samples):
        xi = [x_m[i], d_m[i]]
        v_T = [ranges.speed * math.cos(heading[i]), ranges.speed * math.sin(heading[i])]
        at_rest = step(xi, c.xi_d, v_T, [0.0, 0.0], numbers["camera"], numbers["gains"],
                       numbers["Kc"], numbers["theta"], numbers["compensation"])
        mu_ref = np.asarray(at_rest[1]).ravel()
        tries = [("at rest", np.zeros(2), np.asarray(at_rest[0]).ravel())]
        if np.all(np.abs(mu_ref) <= robot):        # moving at mu_ref, within the robot's limits
            out = step(xi, c.xi_d, v_T, mu_ref, numbers["camera"], numbers["gains"],
                       numbers["Kc"], numbers["theta"], numbers["compensation"])
            tries.append(("at mu = mu_ref", mu_ref, np.asarray(out[0]).ravel()))
        for what, mu, mu_r in tries:
            excess = np.abs(mu_r) - limits - COMMAND_ROUNDING * np.maximum(1.0, np.abs(mu_r))
            k = int(np.argmax(excess / limits))
            if excess[k] > 0 and (best is None or excess[k] / limits[k] > best[0]):
                best = (excess[k] / limits[k],
                        f"|{('v_r', 'omega_r')[k]}| = {abs(mu_r[k]):.4g} "
                        f"{('m/s', 'rad/s')[k]} > {limits[k]:g} at x_m = {xi[0]:.1f} px, "
                        f"d_m = {xi[1]:.1f} px, v_T = ({v_T[0]:.3f}, {v_T[1]:.3f}) m/s "
                        f"(camera frame), robot {what} ({mu[0]:.3f} m/s, {mu[1]:.3f} rad/s); "
                        f"mu_ref = ({mu_ref[0]:.3f}, {mu_ref[1]:.3f})")
    return best


def commands_bounded(s: Scenario, max_v: float, max_omega: float, ranges: StatedRanges,
                     samples: int = 2000, seed: int = 0) -> Verdict:
    """The claim ``kinematic.commands_bounded`` for scenario ``s``'s controller and gains.

    Parameters
    ----------
    s : Scenario
        The controller, its gains, its prefilter, the robot (its identified parameters, its
        own limits and initial speed) and the camera.
    max_v, max_omega : float
        The spec's bounds [m/s], [rad/s].
    ranges : StatedRanges
        The family's stated ranges.
    samples, seed : int
        Points of the counterexample search (it can only make the claim fail).

    Returns
    -------
    Verdict
        ``pass``: the exact bound on |mu_r| is within the spec; ``fail``: a counterexample
        (or a corner of the prefilter's box) beyond it; ``inconclusive`` otherwise.
    """
    c = s.controller
    theta = PIONEER_PARAMETERS[s.robot.parameters]
    spec = f"|v_r| <= {max_v:g} m/s, |omega_r| <= {max_omega:g} rad/s"
    stated = (f"target {ranges.distance[0]:g}-{ranges.distance[1]:g} m away (or at the goal), "
              f"in view, speed <= {ranges.speed:.3g} m/s, acceleration <= "
              f"{ranges.acceleration:.3g} m/s^2")
    if c.prefiltered:
        def bound_of(box):
            b = command_bound(theta, c.compensation, box, prefilter.speed_bounds(c),
                              prefilter.rate_bounds(c))
            return (b.v, b.omega)

        box = _speed_box(s, theta, bound_of)
        if box is None:
            return _verdict(s, "inconclusive", "no box of measured speeds (up to 4 times the "
                            "robot's limits) is kept by the model (29) under the bounded "
                            "commands, so the bound has no speed range to hold on",
                            condition="a larger box of speeds", stated_ranges=stated)
        b = command_bound(theta, c.compensation, box, prefilter.speed_bounds(c),
                          prefilter.rate_bounds(c))
        detail = dict(bound=f"|v_r| <= {_up(b.v)} m/s, |omega_r| <= {_up(b.omega)} rad/s "
                            "(exact rationals, shown rounded up)",
                      terms=f"v_r: {b.terms[0]}; omega_r: {b.terms[1]}",
                      speeds=f"|v| <= {box[0]:g} m/s, |omega| <= {box[1]:g} rad/s, kept by "
                             "(29) under these commands (each face pushed inward)",
                      prefilter=f"|v_f| <= {c.prefilter_v:g} m/s, |omega_f| <= "
                                f"{c.prefilter_omega:g} rad/s, |v_f_dot| <= "
                                f"{c.prefilter_a_v:g} m/s^2, |omega_f_dot| <= "
                                f"{c.prefilter_a_omega:g} rad/s^2",
                      stated_ranges=stated, spec=spec)
        if b.v <= max_v and b.omega <= max_omega:
            return _verdict(s, "pass", f"the commands of (30) are bounded by construction: "
                            f"|v_r| <= {float(b.v):.4g} m/s, |omega_r| <= {float(b.omega):.4g} "
                            f"rad/s, within the spec ({spec})", **detail)
        worst, point = _corners(s, theta, box)
        limits = np.array([max_v, max_omega])
        over = worst - limits - COMMAND_ROUNDING * np.maximum(1.0, worst)
        if np.any(over > 0):
            k = int(np.argmax(over))
            return _verdict(s, "fail", f"the prefilter's bounds do not fit the spec: at a "
                            f"corner of its box |{('v_r', 'omega_r')[k]}| = {worst[k]:.4g} > "
                            f"{limits[k]:g}", point=f"(v, omega, v_f, omega_f, v_f_dot, "
                            f"omega_f_dot) = {tuple(round(x, 6) for x in point[k])}", **detail)
        return _verdict(s, "inconclusive", f"the bound (|v_r| <= {float(b.v):.4g}, |omega_r| "
                        f"<= {float(b.omega):.4g}) exceeds the spec ({spec}), but no corner "
                        "of the box does", condition="tighter prefilter bounds", **detail)
    found = _counterexample(s, ranges, max_v, max_omega, samples, seed)
    if found is not None:
        return _verdict(s, "fail", f"without a prefilter the commands of (30) are not bounded "
                        f"within the spec: {found[1]}", counterexample=found[1],
                        stated_ranges=stated, spec=spec,
                        error_bound=f"relative {COMMAND_ROUNDING:g} (double precision)")
    return _verdict(s, "inconclusive", f"without a prefilter no bound on mu_ref and its rate "
                    f"is formed, and none of {samples} points of the stated ranges exceeds "
                    f"the spec ({spec})", condition="the reference prefilter "
                    "(controller.prefilter_*)", stated_ranges=stated, spec=spec)
