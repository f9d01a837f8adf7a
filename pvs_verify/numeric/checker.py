"""Testing the paper's inequalities along simulated trajectories (numeric verdicts).

Every integral (``closed_loop.INTEGRAL_NAMES``) is integrated with the state by the same
integrator, and evaluated at every time T of the output grid. V(0) is the line integral (19)
along the straight segment from 0 to xi_tilde(0) (the integral is path dependent for K of (55),
see ``kinematic.storage``, so the path is part of the statement). The margin comes from the run
at the scenario's tolerances; its error bound is the change of the margin's minimum when the run
is repeated at 100x looser tolerances (which bounds the error of the looser run, and so amply
that of the verdict's run), plus the quadrature error of V(0). Where a margin lies inside that
bound, the setting is run again at 100x tighter tolerances and the verdict and bound come from
that pair instead; a margin inside its bound then is ``inconclusive``. What each claim states is
the table :data:`pvs_verify.model.numeric_claims.NUMERIC_CLAIMS`.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable, Iterable, Sequence
from typing import TYPE_CHECKING, Any, Literal, NamedTuple, overload

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.integrate import quad

from derivations.verdict import Verdict
from ..compiled import integrators
from ..model.choices import COMPILED_METHODS, Integrator
from ..model.closed_loop import INTEGRAL_NAMES, ClosedLoop, Integrals, build_loop, loop_of
from ..model.casadi_functions import functions, mapped
from .linearised import closed_loop_hinf_norm, velocity_dynamics_passive
from ..model.numeric_claims import BY_ID, CONVERGENCE_TOLERANCE, NUMERIC_IDS, SETTINGS, by_setting
from ..model.numeric_claims import NumericClaim
from .simulation import Result, resolve_method, simulate_batch, simulate_continuous

if TYPE_CHECKING:
    from ..model.scenario import Scenario

__all__ = ["storage_at_start", "check_scenario", "check_batch", "run_checks", "BATCH",
           "certify_fails", "minimum_between_grid_points", "hidden_dip",
           "independent_method", "CERTIFY", "inequality_sides", "margins",
           "trajectory_sides", "inequality_verdict", "decide", "lambda_min_M", "NUMERIC_IDS",
           "SETTINGS", "CONVERGENCE_TOLERANCE", "TIGHTEN", "Outcome"]

#: A fail is confirmed by an independent method at tolerances this many times tighter (down to
#: :data:`FINEST`, the tightest that double precision supports).
CERTIFY = 1000.0
FINEST = (1e-13, 1e-15)
#: The error bound comes from a rerun at tolerances this many times looser (and, where the
#: verdict stays undecided, the verdict from one this many times tighter).
TIGHTEN = 100.0
#: No error bound is below this times the size of what the margin is computed from: the
#: double-precision rounding of the running integrals, accumulated over the steps (measured:
#: DOP853 runs of experiment 2 at rtol 1e-9 and 1e-11, whose tolerance errors are far smaller,
#: differ by 7e-13 of the (22) margin).
ROUNDING = 1e-12


@functools.cache
def _legendre(n):
    return np.polynomial.legendre.leggauss(n)


def storage_at_start(loop: ClosedLoop | Scenario, xi_tilde0: ArrayLike,
                     compiled: bool = True) -> tuple[float, float]:
    """V(0) = int_0^1 r xi~0^T K(xi_d + r xi~0) xi~0 dr (19) on the straight segment.

    Parameters
    ----------
    loop : ClosedLoop or Scenario
        Its controller's K, xi_d and gains.
    xi_tilde0 : (float, float)
        xi~(0) [px].
    compiled : bool
        Evaluate K in the C compiled with the closed loop where a compiler works (True), or
        with casadi (False); both give the same numbers.

    Returns
    -------
    (float, float)
        V(0) [px^2 times the unit of K: px^-2 for pure-number k1, k2] and an absolute error
        estimate.

    Notes
    -----
    The integrand is analytic on each piece between
    the break points (r = 0, 1, and where x_m changes sign, since ``|x_m|`` has a kink there), so
    Gauss-Legendre rules of 40 and 80 nodes per piece (pieces graded towards 0) give the value and
    the error estimate in vectorised evaluations; adaptive Gauss-Kronrod takes over if they
    disagree beyond 1e-13.
    """
    loop = loop_of(loop)
    xi_d, gains = loop.parts["xi_d"], loop.parts["gains"]
    e0 = np.asarray(xi_tilde0, dtype=float)
    gain = functions().gain_matrix[loop.structure.variant]
    breaks = _storage_breaks(xi_d, e0)
    method = integrators.preferred() if compiled else None

    def integrand(r):
        r = np.atleast_1d(r)
        xi = xi_d[:, None] + e0[:, None] * r[None, :]
        if method:                         # the same Function, compiled with the closed loop
            k = integrators.gain_matrices(loop, xi.T, method)
        else:
            # n 2x2 blocks side by side -> one row of K11, K21, K12, K22 per point.
            k = np.asarray(mapped(gain, r.size, (1, 2))(xi, xi_d, gains)).T.reshape(-1, 4)
        return r * (k @ _quadratic_form(e0))

    nodes, weights, owner = _gauss_nodes(breaks)
    found = _gauss_storage(weights * integrand(nodes), owner)
    if found is not None:
        return found
    value, err = quad(lambda r: float(integrand(r)[0]), 0.0, 1.0, points=breaks[1:-1],
                      epsabs=0.0, epsrel=1e-13, limit=200)
    return value, err


def _storage_breaks(xi_d, e0):
    """The break points of the storage integral's pieces: r = 0, 1, where x_m changes sign,
    and, since K11 has poles at r = +-i sqrt(c1)/|xi~0_1| (c1 + x_m^2), close to r = 0, pieces
    graded towards 0 so that each is far from its poles relative to its length."""
    ends = {0.0, 1.0, 1 / 256, 1 / 64, 1 / 16, 1 / 4}
    if e0[0] != 0 and 0 < -xi_d[0] / e0[0] < 1:
        ends.add(-xi_d[0] / e0[0])
    return sorted(ends)


def _quadratic_form(e0):
    """xi~0^T K xi~0 from K's entries K11, K21, K12, K22 (column major): their coefficients."""
    return np.array([e0[0] * e0[0], e0[0] * e0[1], e0[1] * e0[0], e0[1] * e0[1]])


def _gauss_nodes(breaks, orders=(40, 80)):
    """(nodes, weights, owner) of the composite Gauss-Legendre rules of every order on the
    pieces between ``breaks``; ``owner``: the order of each node. Read-only arrays, made once
    for each set of breaks (most scenarios share theirs: r = 0, 1 and the graded pieces)."""
    return _gauss_rule(tuple(float(b) for b in breaks), tuple(orders))


@functools.lru_cache(maxsize=256)
def _gauss_rule(breaks, orders):
    nodes, weights, owner = [], [], []
    for k, n in enumerate(orders):
        x, w = _legendre(n)
        for a, b in zip(breaks[:-1], breaks[1:]):
            nodes.append((b - a) / 2 * x + (a + b) / 2)
            weights.append((b - a) / 2 * w)
            owner.append(np.full(n, k))
    out = np.concatenate(nodes), np.concatenate(weights), np.concatenate(owner)
    for a in out:
        a.setflags(write=False)
    return out


def _gauss_storage(values, owner):
    """(V(0), error) from the weighted integrand at the nodes of :func:`_gauss_nodes` (the
    finer rule's sum; the error: its difference to the coarser one, never below the rounding
    of summing a few hundred terms), or None where they disagree beyond 1e-13."""
    coarse, value = (float(v) for v in np.bincount(owner, values, minlength=2))
    err = max(abs(value - coarse), 64 * np.finfo(float).eps * abs(value))
    return (value, err) if err <= 1e-13 * abs(value) else None


def _storages_at_start(loops, starts):
    """:func:`storage_at_start` of each loop at its xi~(0) (``starts``): K at the nodes of all
    their integrals in one compiled call for each structure; one whose rules disagree (or
    where no compiler works) computed alone."""
    method = integrators.preferred()
    out = [None] * len(loops)
    if method is None:
        return [storage_at_start(loop, e0) for loop, e0 in zip(loops, starts)]
    groups = {}
    for j, loop in enumerate(loops):
        groups.setdefault(loop.structure, []).append(j)
    for structure, members in groups.items():
        points, rules, sizes = [], [], []
        for j in members:
            d, e0 = loops[j].parts["xi_d"], np.asarray(starts[j], dtype=float)
            nodes, weights, owner = _gauss_nodes(_storage_breaks(d, e0))
            points.append((d[:, None] + e0[:, None] * nodes[None, :]).T)
            sizes.append(len(nodes))
            rules.append((nodes, weights, owner, e0))
        # Each scenario's xi_d and gains at each of its nodes (one structure: one layout).
        xi_d, gains = (np.repeat([loops[j].parts[name] for j in members], sizes, axis=0)
                       for name in ("xi_d", "gains"))
        k = integrators.gain_matrices_at(integrators.library(structure, method),
                                         np.concatenate(points), xi_d, gains)
        at = 0
        for j, (nodes, weights, owner, e0) in zip(members, rules):
            values = nodes * (k[at:at + len(nodes)] @ _quadratic_form(e0))
            at += len(nodes)
            out[j] = (_gauss_storage(weights * values, owner)
                      or storage_at_start(loops[j], starts[j]))
    return out


def lambda_min_M(result: Result) -> NDArray[np.float64]:
    """lambda_min(M(t)), M = K^T J J^T K, on the output grid (``functions().lambda_min_M``,
    evaluated with the run's signals)."""
    return np.asarray(result.signals["lambda_M"], dtype=float).ravel()


def _integrals(run: Result) -> Integrals:
    """The running integrals of a continuous run (a sampled run has none)."""
    if run.integrals is None:
        raise ValueError("the inequalities need a continuous run's integrals")
    return run.integrals


def inequality_sides(result: Result, V0: float, eps: float, ids: Iterable[str] | None = None
                     ) -> tuple[dict[str, tuple[Any, Any]], NDArray[np.float64]]:
    """(left side, right side) over the grid of every inequality (or of those in ``ids``), in
    the form lhs <= rhs (:data:`~pvs_verify.model.numeric_claims.NUMERIC_CLAIMS`), and the
    running infimum of lambda_min(M)."""
    q = _integrals(result)
    lam = np.minimum.accumulate(lambda_min_M(result))
    wanted = NUMERIC_IDS if ids is None else ids
    return {i: sides(q, V0, eps, lam) for i in wanted if (sides := BY_ID[i].sides)}, lam


def margins(result: Result, V0: float, eps: float, ids: Iterable[str] | None = None
            ) -> tuple[dict[str, Any], NDArray[np.float64]]:
    """Margin curves (rhs - lhs over the grid) of every inequality the run supports (or of
    those in ``ids``), and the running infimum of lambda_min(M)."""
    sides, lam = inequality_sides(result, V0, eps, ids)
    return {k: rhs - lhs for k, (lhs, rhs) in sides.items()}, lam


def trajectory_sides(s: Scenario, setting: str
                     ) -> tuple[Result, float, dict[str, tuple[Any, Any]], NDArray[np.float64]]:
    """Both sides of every inequality of one setting along a simulated run.

    Parameters
    ----------
    s : Scenario
    setting : str
        A key of :data:`SETTINGS`: "kinematic" ((22), (26)), "dynamic" ((43)) or
        "estimated" ((53), (54)).

    Returns
    -------
    (Result, float, dict, ndarray)
        The run, V(0) (19), {claim id: (lhs, rhs)} over the grid, and the running infimum of
        lambda_min(M).
    """
    loop = build_loop(_in_setting(s, setting))
    result = simulate_continuous(loop)
    V0, _ = storage_at_start(loop, result.signals["xi_tilde"][0])
    sides, lam = inequality_sides(result, V0, min(loop.scenario.controller.Kc))
    return result, V0, sides, lam


def _in_setting(s, setting):
    """Scenario ``s`` in the setting ``setting`` of :data:`SETTINGS`: ``s`` itself where it is
    in that setting already (the copy would equal it; validating it again is a share of a
    sweep's time), else the copy with the setting's sections (:func:`_setting_section`)."""
    overrides = SETTINGS[setting].overrides
    if all(getattr(getattr(s, section), key) == value
           for section, values in overrides.items() for key, value in values.items()):
        return s
    return s.with_(**{section: _setting_section(getattr(s, section), setting, section)
                      for section in overrides})


@functools.lru_cache(maxsize=64)
def _setting_section(section, setting, name):
    """``section`` (the frozen section ``name`` of a scenario) with the values of ``setting``:
    made and checked once per section and setting. The scenarios of a sweep share their base's
    robot and estimator sections, so each setting's copies of them are made once, not once per
    scenario (two of the three copies a setting's scenario took)."""
    return dataclasses.replace(section, **SETTINGS[setting].overrides[name])


def decide(margin: float, bound: float, run: Result, failed: str, passed: str,
           stopped_fails: bool = False) -> tuple[str, str]:
    """The one ladder from a margin and its error bound to (status, summary).

    error if the integration failed; fail if ``stopped_fails`` and the run stopped early; fail
    below -bound (summary ``failed``); inconclusive inside the bound, or if the run stopped
    early; else pass (summary ``passed``). A NaN (a fault in the run) is an error, an infinite
    margin inconclusive: neither is ever a pass. (:func:`_rung`: the status alone.)
    """
    return _worded(_rung(margin, bound, run, stopped_fails), run, failed, passed)


def _worded(decided, run, failed, passed):
    """(status, summary) of a (status, rung) of :func:`_rung`."""
    status, rung = decided
    if rung == "failed":
        return status, failed
    if rung == "passed":
        return status, passed
    if rung == "no convergence":
        return status, f"no convergence: {run.message} at t = {run.t[-1]:.2f} s"
    if rung == "stopped":
        return status, f"holds up to t = {run.t[-1]:.2f} s, but the run stopped: {run.message}"
    return status, rung


def _rung(margin, bound, run, stopped_fails=False):
    """(status, rung) of :func:`decide`'s ladder: the rung is its summary where that is fixed
    text, else which one it is (``failed``, ``passed``, ``no convergence``, ``stopped``)."""
    if run.status == -1:
        return "error", "integration failed; no verdict"
    if stopped_fails and not run.success:
        return "fail", "no convergence"
    if math.isnan(margin) or math.isnan(bound):
        return "error", "NaN in the run's signals; no verdict"
    if not math.isfinite(margin):
        return "inconclusive", "the margin is not finite on this run"
    if margin < -bound:
        return "fail", "failed"
    if margin <= bound:
        return "inconclusive", "margin inside the numerical error bound"
    if not run.success:
        return "inconclusive", "stopped"
    return "pass", "passed"


class Outcome(NamedTuple):
    """A verdict without its text (summary and detail): what a sweep records of it, decided by
    the same ladder from the same numbers (:func:`check_batch` with ``records``)."""

    id: str
    status: str
    margin: float
    error_bound: float


def _features_at(result, k):
    """", at x_m = ... px, d_m = ... px": the features at row ``k`` of a run, where known."""
    xi = result.signals.get("xi") if isinstance(result.signals, dict) else None
    if xi is None or len(xi) <= k or not np.all(np.isfinite(xi[k])):
        return ""
    return f", at x_m = {xi[k][0]:.6g} px, d_m = {xi[k][1]:.6g} px"


def _numeric(claim, s, status, summary, detail, margin, bound):
    if status == "fail" and "assumption" not in detail:
        detail["assumption"] = claim.assumption_for(s.controller.law)
    return Verdict(id=claim.id, paper_ref=claim.ref, kind="numeric", status=status,
                   summary=summary, detail=detail, scenario=s.name, variant=s.controller.label,
                   margin=float(margin), error_bound=float(bound))


def _run_detail(claim, run, detail):
    return dict(detail, statement=claim.statement, setting=claim.setting.name,
                run=f"status {run.status}: {run.message} at t = {run.t[-1]:.2f} s")


def inequality_verdict(claim_id: str, s: Scenario, coarse_curve: NDArray[Any],
                       fine_curve: NDArray[Any], bound_extra: float, result: Result,
                       detail: dict[str, Any] | None = None, scale: NDArray[Any] | None = None,
                       between: Callable[[float], tuple[float, float, str, float]] | None = None
                       ) -> Verdict:
    """Verdict of an inequality from the margin curve of the fine run; the bound is how much
    the minimum moved between the two tolerances, plus ``bound_extra`` (the propagated
    quadrature error of V(0)), and never below the rounding of the margin: :data:`ROUNDING`
    times the larger of |margin| and ``scale`` (the size of the two sides it is the difference
    of, where they cancel). ``between(tolerance)``: (margin, time, how, unresolved) of the
    minimum between the grid points (:func:`minimum_between_grid_points`), used where it is
    lower; what it leaves unresolved is added to the bound."""
    claim = BY_ID[claim_id]
    fine_nan = bool(np.isnan(fine_curve).any())
    if np.isnan(fine_curve).all() or np.isnan(coarse_curve).all():
        d = _run_detail(claim, result, detail or {})
        where = _features_at(result, 0)
        return _numeric(claim, s, "error", "NaN in the run's integrals or signals from t = "
                        f"{result.t[0]:.2f} s{where}; no verdict", d, math.nan, math.inf)
    fine_curve = np.asarray(fine_curve)
    (i,), (grid_margin,), (bound,) = _grid_minima(
        fine_curve[None], np.asarray(coarse_curve)[None], np.array([bound_extra]),
        () if scale is None else (np.asarray(scale)[None],))
    i, grid_margin, bound = int(i), float(grid_margin), float(bound)
    margin, worst, how = (grid_margin, float(result.t[i]), "at the grid points")
    if between is not None and not fine_nan:
        low, when, how, unresolved = between(bound)
        if low < margin:
            margin, worst = low, when
        bound += unresolved
    nan = np.flatnonzero(np.isnan(fine_curve if fine_nan else coarse_curve))
    if nan.size:                     # a fault in the run: nothing it computed decides anything
        d = _minimum_detail(claim, result, detail, worst, how)
        k = min(nan[0], len(result.t) - 1)
        return _numeric(claim, s, "error", f"NaN in the run's integrals or signals from t = "
                        f"{result.t[k]:.2f} s{_features_at(result, k)}; no verdict", d, margin,
                        math.inf)
    return _minimum_verdict(claim, s, result, detail, margin, worst, how, bound)


def _grid_minima(fine, coarse, extra, scale=(), lowest=None):
    """Of margin curves, one run a row (``fine``: the verdict's runs; ``coarse``: the runs of
    the bound): each row's index and value of its lowest grid point, and its error bound: how
    much the minimum moved between the two tolerances, plus ``extra`` (per row), never below
    :data:`ROUNDING` times the largest of |margin| and of the magnitudes of the arrays
    ``scale`` (the sides the margin is the difference of) there. ``lowest``: :func:`_lowest`
    of the curves, where known (rows padded with NaN after their end and none before);
    without it, NaN is skipped wherever it is."""
    rows = np.arange(len(fine))
    if lowest is None:
        i, low = np.nanargmin(fine, axis=-1), np.nanmin(coarse, axis=-1)
    else:
        i, low = lowest
    margin = fine[rows, i]
    bound = np.abs(margin - low) + extra
    size = np.abs(margin)
    for a in scale:
        size = np.maximum(size, np.abs(a[rows, i]))
    return i, margin, np.maximum(bound, ROUNDING * size)


def _lowest(fine, coarse, lengths):
    """(where each row of ``fine`` is lowest, each row of ``coarse``'s lowest value), over each
    row's grid points (``lengths``: fine's and coarse's; a row padded with NaN after them,
    :func:`_each_row`). A row with a NaN before its end shows it: its index points at its first
    NaN (``argmin``'s way), its value is NaN."""
    return _each_row(np.argmin, fine, lengths[0]), _each_row(np.min, coarse, lengths[1])


def _each_row(reduce, curves, lengths, **options):
    """``reduce(row[:n], **options)`` of each row of ``curves``, n its entry of ``lengths``, for
    rows that hold NaN after their length and none before: all rows reduced at once, then each
    shorter row alone (a full row's reduction is its own; a reduction ignoring NaN, as
    ``nanargmin``, would copy the array first)."""
    out = reduce(curves, axis=-1, **options)
    for r in np.flatnonzero(lengths < curves.shape[-1]):
        out[r] = reduce(curves[r, :lengths[r]], **options)
    return out


def _minimum_detail(claim, result, detail, worst, how):
    d = _run_detail(claim, result, detail or {})
    d["worst_time"] = f"{worst:.3f} s"
    d["minimum"] = how
    return d


def _minimum_verdict(claim, s, result, detail, margin, worst, how, bound):
    """The verdict of a margin curve without NaN: its minimum ``margin`` at ``worst``, found
    ``how``, and its error bound, decided by :func:`decide`."""
    d = _minimum_detail(claim, result, detail, worst, how)
    status, summary = decide(margin, bound, result,
                             f"violated at t = {worst:.2f} s by {-margin:.3e}",
                             f"holds at every T of the grid, min margin at t = {worst:.2f} s")
    return _numeric(claim, s, status, summary, d, margin, bound)


#: Sub-steps of an output interval re-integrated to find a minimum between grid points, and
#: the most intervals re-integrated per claim.
REFINED_SUBSTEPS = 64
MAX_REFINED = 16
#: The method of those pieces: a one-step method at full order from its first step (a
#: multistep one would restart at order 1 on every piece).
PIECES = Integrator.DOP853
#: Dips smaller than this fraction of the margin are added to its bound, not integrated.
RESOLUTION = 1e-6


def _lower_bounds(curve, second=None):
    """Per output interval, how low the margin can be between its end points: the lower end
    point minus h^2 |m''| / 8, |m''| h^2 estimated from the second differences around it
    (taken twice, for safety). ``second``: |the second differences| of ``curve``, where
    known."""
    d2 = np.abs(np.diff(curve, 2, axis=-1)) if second is None else second
    around = np.concatenate([d2[..., :1], d2, d2[..., -1:]], axis=-1)
    return (np.minimum(curve[..., :-1], curve[..., 1:])
            - 2 * np.maximum(around[..., :-1], around[..., 1:]) / 8)


def hidden_dip(curve: NDArray[Any]) -> float:
    """How far below its lowest grid value the margin could reach between grid points
    (:func:`_lower_bounds`)."""
    return float(_hidden_dips(np.asarray(curve)[None])[0])


def _hidden_dips(curves, second=None):
    """:func:`hidden_dip` of each row (``second``: as :func:`_lower_bounds` takes it)."""
    if curves.shape[-1] < 3:
        return np.zeros(len(curves))
    return np.maximum(0.0, np.nanmin(curves, axis=-1)
                      - np.nanmin(_lower_bounds(curves, second), axis=-1))


def _dips_that_matter(curves, margin, tolerance, lengths=None, second=None):
    """Of margin curves without NaN (rows) whose grid minima are ``margin`` with error bounds
    ``tolerance``: (fail, dense, dip) per row: ``fail``, the minimum is a fail that a dip
    between the grid points can only deepen; ``dense``, a dip could change the status, so the
    minimum between the grid points must be found; ``dip``, how deep a dip can be (where
    neither). The deepest possible dip anywhere, h^2 max|m''| / 8 (twice, for safety), is a
    cheap bound on :func:`hidden_dip`; the interval-by-interval one only where that does not
    suffice. ``lengths``: each row's grid points (a row padded after them), default all;
    ``second``: |the second differences| of ``curves``, where known."""
    fail = margin < -tolerance
    width = curves.shape[-1]
    lengths = np.full(len(curves), width) if lengths is None else np.asarray(lengths)
    dip = np.zeros(len(curves))
    if width > 2:
        if second is None:
            second = np.abs(np.diff(curves, 2, axis=-1))
        dip = _largest_second(second, lengths) / 4
    close = ~fail & (margin - dip <= tolerance)
    for n in np.unique(lengths[close]):
        at = np.flatnonzero(close & (lengths == n))
        dip[at] = _hidden_dips(curves[at, :n], None if second is None else second[at, :n - 2])
    return fail, ~fail & ~(margin - dip > tolerance), dip


def _largest_second(second, lengths):
    """The largest of each row's |second differences| ``second``, 0 where it has none, over
    the row's ``lengths`` grid points (:func:`_each_row`)."""
    return _each_row(np.max, second, np.maximum(lengths - 2, 0), initial=0.0)


def _grid_how(fail, dip):
    return ("at the grid points; a dip between them can only deepen the fail" if fail else
            f"at the grid points; a dip between them (at most {dip:.1e}) cannot change the "
            "status")


def _dense_if_it_matters(dense, curve, t, tolerance=0.0):
    """The grid minimum where no dip between grid points could change the status (a pass with
    room for the deepest possible dip, or a fail), else :func:`minimum_between_grid_points`.
    ``curve`` holds no NaN (:func:`inequality_verdict` asks only then)."""
    curve = np.asarray(curve)
    i = int(np.argmin(curve))
    margin = float(curve[i])
    (fail,), (dense_needed,), (dip,) = _dips_that_matter(curve[None], np.array([margin]),
                                                         np.array([tolerance]))
    if dense_needed:
        return dense(tolerance)
    return (margin, float(t[i]), _grid_how(fail, dip), 0.0)


def minimum_between_grid_points(loop: ClosedLoop, run: Result, claim: NumericClaim, V0: float,
                                eps: float, curve: NDArray[Any], tolerance: float = 0.0
                                ) -> tuple[float, float, str, float]:
    """The margin's minimum between the output grid points (dense output of the compiled
    integrators on a finer grid, by :data:`PIECES`).

    An interval can hide a dip of at most h^2 |m''| / 8 below its lower end point; |m''| h^2 is
    estimated from the second differences of the margin around it (taken twice, for safety).
    Every interval whose end points minus that dip reach more than ``tolerance`` (the margin's
    error bound) and :data:`RESOLUTION` of the margin below the lowest value found is
    integrated again from its left end point, on :data:`REFINED_SUBSTEPS` sub-steps, at the
    run's tolerances (at most :data:`MAX_REFINED`, lowest first); what the others could still
    hide below it is returned as ``unresolved``.

    Returns
    -------
    (float, float, str, float)
        The minimum, its time [s], how it was found (for the verdict's detail), and the depth
        that the intervals not integrated again could still hide below it.
    """
    if not _has_dense_output(run):
        i = int(np.nanargmin(curve))
        return (float(curve[i]), float(run.t[i]),
                "at the grid points (no dense output on this run)", 0.0)
    assert run.rtol is not None and run.atol is not None       # _has_dense_output
    at = dataclasses.replace(loop, rtol=run.rtol, atol=run.atol)
    sub_t = _sub_steps(run)

    def piece(k):
        one = dataclasses.replace(at, x0=run.state[k], p=at.starting_at(run.t[k]))
        rows, status, _ = integrators.integrate(one, PIECES, grid=sub_t)
        if status != 0 or not claim.uses_lambda_M:
            return rows, status, None
        return rows, status, integrators.geometry(one, sub_t[:len(rows)], rows, PIECES)

    return _refined_minimum(loop, run, claim, V0, eps, curve, tolerance, piece)


def _has_dense_output(run):
    """Whether a run's minimum between grid points can be found (a compiled run's grid of at
    least 3 points, its tolerances known)."""
    method = run.integrator
    return not (method is None or not Integrator(method).compiled or len(run.t) < 3
                or run.rtol is None or run.atol is None)


def _sub_steps(run):
    """The grid of a piece re-integrated from a grid point: :data:`REFINED_SUBSTEPS` sub-steps
    of one output interval (read-only)."""
    return _sub_grid(float(run.t[1] - run.t[0]))


@functools.lru_cache(maxsize=64)
def _sub_grid(step):
    grid = np.linspace(0.0, step, REFINED_SUBSTEPS + 1)
    grid.setflags(write=False)
    return grid


def _refinement_order(curve, tolerance):
    """(lower, threshold, order): each output interval's lower bound (:func:`_lower_bounds`),
    the dip below the minimum not worth integrating (within the bound, or within
    :data:`RESOLUTION` of the margin: it is added to the bound instead), and the intervals to
    integrate again, lowest first, at most :data:`MAX_REFINED`."""
    lower = _lower_bounds(curve)
    return lower, _threshold(tolerance, np.nanmin(curve)), _lowest_first(lower)


def _refinement_orders(curves, lengths, tolerance, best, second=None):
    """:func:`_refinement_order` of each row of ``curves`` (its first ``lengths`` points, none
    of them NaN; its error bound ``tolerance``, its lowest value ``best``), the rows of one
    length at once (``second``: |the second differences| of ``curves``, where known)."""
    out: list[Any] = [None] * len(curves)
    threshold = _threshold(tolerance, best).tolist()
    for n in np.unique(lengths):
        at = np.flatnonzero(lengths == n)
        lower = _lower_bounds(curves[at, :n], None if second is None else second[at, :n - 2])
        for r, row, row_order in zip(at.tolist(), lower, _lowest_first(lower)):
            out[r] = (row, threshold[r], row_order)
    return out


def _threshold(tolerance, best):
    """:func:`_refinement_order`'s threshold of a curve (or of rows) whose lowest value is
    ``best``."""
    return np.maximum(tolerance, RESOLUTION * np.abs(best))


def _lowest_first(lower):
    """The intervals of :func:`_lower_bounds` (each row's) worth integrating again first: the
    lowest :data:`MAX_REFINED`, lowest first."""
    return np.argsort(lower, axis=-1)[..., :MAX_REFINED]


def _refinement_candidates(best, refinement):
    """The intervals :func:`_refined_minimum` can integrate again, of a curve whose grid
    minimum is ``best`` and its :func:`_refinement_order`: those that could hide a dip below it
    (the minimum found only falls, so it needs at most these)."""
    lower, threshold, order = refinement
    return order[:np.count_nonzero(lower[order] < best - threshold)].tolist()


def _first_min(a):
    """``numpy.nanargmin`` of a 1-D array, without its copy where ``a`` holds no NaN (the first
    NaN is where ``argmin`` points when it holds one)."""
    i = int(np.argmin(a))
    return int(np.nanargmin(a)) if math.isnan(a[i]) else i


def _refined_minimum(loop, run, claim, V0, eps, curve, tolerance, piece, lam_grid=None,
                     refinement=None):
    """:func:`minimum_between_grid_points` with ``piece(k)``: (rows, status, geometry or
    None) of the output interval k integrated again from its left end point on
    :func:`_sub_steps` (geometry where the claim uses lambda_min(M)); ``lam_grid``, the run's
    running infimum of lambda_min(M), and ``refinement``, :func:`_refinement_order`, where
    known."""
    t = run.t
    i = _first_min(curve)
    best = (float(curve[i]), float(t[i]))
    integrals = _integrals(run)
    if lam_grid is None and claim.uses_lambda_M:
        lam_grid = np.minimum.accumulate(lambda_min_M(run))
    sub_t = _sub_steps(run)
    lower, threshold, order = refinement or _refinement_order(curve, tolerance)
    refined, done = 0, np.zeros(len(lower), dtype=bool)
    for k in order:
        if not lower[k] < best[0] - threshold:
            break
        done[k] = True
        rows, status, geo = piece(k)
        if status != 0:
            continue
        start = np.array([integrals[name][k] for name in INTEGRAL_NAMES])
        q = Integrals.of_columns(start + rows[:, loop.n_state:])
        lam = None                              # read by the claims that use it only
        if claim.uses_lambda_M:
            assert lam_grid is not None
            lam = np.minimum(lam_grid[k], np.minimum.accumulate(geo["lambda_M"].ravel()))
        assert claim.sides is not None          # a claim of its own rule has no margin curve
        lhs, rhs = claim.sides(q, V0, eps, lam)
        sub = rhs - lhs
        j = _first_min(sub)
        refined += 1
        if sub[j] < best[0]:
            best = (float(sub[j]), float(t[k] + sub_t[j]))
    unresolved = max(0.0, best[0] - float(np.min(lower[~done], initial=np.inf)))
    how = (f"between grid points: {refined} output interval(s) re-integrated on "
           f"{REFINED_SUBSTEPS} sub-steps" if refined
           else "at the grid points; no interval can hide a dip beyond the error bound")
    return (*best, how, unresolved)


def check_scenario(s: Scenario, ids: Iterable[str] | None = None, certify: bool = True,
                   dense: bool = True, details: bool = True) -> list[Verdict]:
    """Every numeric verdict for scenario ``s`` (its variant, gains and target), each in the
    setting its inequality is stated in.

    Parameters
    ----------
    s : Scenario
    ids : iterable of str, optional
        Claim ids of :data:`NUMERIC_IDS`; default all.
    certify : bool
        Confirm every ``fail`` by an independent run (:func:`certify_fails`); a fail it does
        not confirm is ``inconclusive``. Sweeps certify a sample instead.
    dense : bool
        Find each margin's minimum between the grid points too
        (:func:`minimum_between_grid_points`); False: only where the dip the intervals could
        hide (:func:`hidden_dip`) could change the status. Sweeps check their scenarios with
        False and recheck their worst cases with True.
    details : bool
        False: leave out the details that decide nothing (the H-infinity norm of the
        linearised loop and the passivity of the linearised velocity dynamics in ``l2.gain``),
        which a sweep does not keep.

    Returns
    -------
    list of Verdict
        In report order: (22), (26) kinematic; (43), (28)/(44) dynamic; (53), (54), (45)
        with the alpha-beta filter.
    """
    eps = min(s.controller.Kc)
    out = []
    storage = {}                      # V(0) depends only on xi~(0) and K: shared by the settings
    resolved = resolve_method(s.simulation.integrator)
    for setting, claims in by_setting(ids).items():
        loop = build_loop(_in_setting(s, setting), resolved)
        # The verdict comes from the run at the scenario's tolerances; its error bound from a
        # rerun at TIGHTEN x looser ones, which bounds the error of that looser run and so, more
        # than amply, of the verdict's run. Where a verdict stays undecided (its margin inside
        # that bound) or the looser run fails, the pair moves down: the verdict from a run at
        # TIGHTEN x tighter tolerances, the bound from its difference to the scenario's run.
        fine = simulate_continuous(loop, full=False)
        e0 = tuple(fine.signals["xi_tilde"][0])
        if e0 not in storage:
            storage[e0] = storage_at_start(loop, e0)
        coarse = simulate_continuous(loop.tightened(1 / TIGHTEN), full=False)
        verdicts = _setting_verdicts(loop, claims, coarse, fine, storage[e0], eps, dense=dense,
                                     details=details)
        out.extend(_settled(loop, claims, coarse, fine, verdicts, storage[e0], eps, certify,
                            dense, details))
    return out


def _settled(loop, claims, coarse, fine, verdicts, storage, eps, certify, dense, details):
    """One setting's verdicts from its pair of runs, settled: where the looser run failed or a
    verdict stays undecided, the pair moves down (the verdict from a run at TIGHTEN x tighter
    tolerances, the bound from its difference to the scenario's run); with ``certify``, every
    fail confirmed or not (:func:`certify_fails`)."""
    if coarse.status == -1 or any(_undecided(v) for v in verdicts):
        tighter = simulate_continuous(loop.tightened(TIGHTEN), full=False)
        verdicts = _setting_verdicts(loop, claims, fine, tighter, storage, eps, refined=True,
                                     dense=dense, details=details)
        fine = tighter
    if certify:
        verdicts = certify_fails(loop, claims, verdicts, fine, storage, eps)
    return verdicts


#: Scenarios checked together by :func:`run_checks` and a sweep's workers (each batch's runs of
#: one setting in one compiled call: 64 scenarios take some 0.2-0.45 s on one core, so a stop
#: waits for no more; a batch of 64 spends about a sixth less Python time per scenario than one
#: of 16); 1: one at a time by :func:`check_scenario`.
BATCH = 64


@overload
def check_batch(scenarios: Sequence[Scenario], ids: Iterable[str] | None = None,
                certify: bool = True, dense: bool = True, details: bool = True,
                records: Literal[False] = False) -> list[list[Verdict]]: ...


@overload
def check_batch(scenarios: Sequence[Scenario], ids: Iterable[str] | None = None,
                certify: bool = True, dense: bool = True, details: bool = True, *,
                records: Literal[True]) -> list[list[Verdict | Outcome]]: ...


def check_batch(scenarios: Sequence[Scenario], ids: Iterable[str] | None = None,
                certify: bool = True, dense: bool = True, details: bool = True,
                records: bool = False) -> list[list[Verdict]] | list[list[Verdict | Outcome]]:
    """:func:`check_scenario` of each of ``scenarios``, in their order, checked together: the
    runs of one setting of every scenario at the scenario's tolerances and at the looser ones of
    the bound in one compiled call (:func:`~pvs_verify.numeric.simulation.simulate_batch`),
    their margins, grid minima, error bounds and hidden dips as arrays (one row a scenario),
    the pieces re-integrated to find minima between grid points in one more call; the same
    verdict ladder (:func:`decide`) decides each. A scenario whose runs stopped early, failed
    or hold a NaN is decided from the same runs one scenario at a time, and a verdict left
    undecided moves down to tighter tolerances as in :func:`check_scenario`: every verdict is
    the one :func:`check_scenario` gives (equal numbers, the same status and text).
    ``ids``, ``certify``, ``dense``, ``details``: as there. ``records`` (without ``certify``):
    the verdicts decided on arrays as :class:`Outcome` (id, status, margin, bound: what a sweep
    records), without the text no record keeps; a verdict decided otherwise (alone, or after a
    rerun) stays a :class:`Verdict`."""
    if records and certify:
        raise ValueError("a fail is certified from its verdict's detail: records need "
                         "certify=False")
    m = len(scenarios)
    out: list[list[Verdict]] = [[] for _ in range(m)]
    storage: list[dict[tuple[float, ...], tuple[float, float]]] = [{} for _ in range(m)]
    eps = [min(s.controller.Kc) for s in scenarios]
    methods = {s.simulation.integrator for s in scenarios}    # resolved once each (read only)
    once = {method: resolve_method(method) for method in methods}
    resolved = [once[s.simulation.integrator] for s in scenarios]
    for setting, claims in by_setting(ids).items():
        loops = [build_loop(_in_setting(s, setting), r) for s, r in zip(scenarios, resolved)]
        runs = simulate_batch(loops + [loop.tightened(1 / TIGHTEN) for loop in loops])
        fines, coarses = runs[:m], runs[m:]
        starts = [tuple(fine.signals["xi_tilde"][0]) for fine in fines]
        due = [j for j in range(m) if starts[j] not in storage[j]]
        for j, found in zip(due, _storages_at_start([loops[j] for j in due],
                                                    [starts[j] for j in due])):
            storage[j][starts[j]] = found
        stores = [storage[j][e0] for j, e0 in enumerate(starts)]
        verdicts = _batch_verdicts(runs, loops, claims, stores, eps, dense, details, records)
        for j, loop in enumerate(loops):
            out[j].extend(_settled(loop, claims, coarses[j], fines[j], verdicts[j], stores[j],
                                   eps[j], certify, dense, details))
    return out


def _batch_verdicts(runs, loops, claims, stores, eps, dense, details, records=False):
    """:func:`_setting_verdicts` of each scenario (its loop, runs, V(0) and eps), on arrays:
    every scenario with dense output in one array a claim, one row a scenario, a run that
    stopped early padded after its last grid point (:func:`_grid_stage`),
    the minima between grid points of them all from one compiled call of the pieces
    (:func:`_dense_minima`); a scenario with a NaN in a margin, or a run without dense output,
    alone (the ladder says what the NaN is). ``records``: those on arrays as
    :class:`Outcome`."""
    out = [None] * len(loops)
    fines, coarses = runs[:len(loops)], runs[len(loops):]
    members = [j for j, fine in enumerate(fines) if _has_dense_output(fine)]
    found, bounds, lams, wanted = {}, {}, {}, []
    if members:
        _grid_stage(runs, members, claims, coarses, fines, stores, eps, dense, found, bounds, lams,
                    wanted, records)
    found.update(_dense_minima(loops, fines, stores, eps, wanted, lams))
    for j, lam in lams.items():
        fine, coarse, loop = fines[j], coarses[j], loops[j]
        if records:
            out[j] = _outcomes(claims, coarse, fine, eps[j], lam, found, bounds, j)
            continue
        detail = _setting_detail(coarse, fine, stores[j], eps[j], lam, False)
        verdicts = []
        for claim in claims:
            if claim.id in _OWN_RULES:
                verdicts.append(_OWN_RULES[claim.id](loop, coarse, fine, eps[j], lam, detail,
                                                     details))
                continue
            # The minimum found only falls from the grid's (at its time where it does not).
            margin, worst, how, unresolved = found[j, claim.id]
            verdicts.append(_minimum_verdict(claim, fine.scenario, fine, detail, margin, worst,
                                             how, bounds[j, claim.id] + unresolved))
        out[j] = verdicts
    for j, verdicts in enumerate(out):
        if verdicts is None:
            out[j] = _setting_verdicts(loops[j], claims, coarses[j], fines[j], stores[j], eps[j],
                                       dense=dense, details=details)
    return out


def _outcomes(claims, coarse, fine, eps, lam, found, bounds, j):
    """The :class:`Outcome` of each of ``claims`` for scenario ``j`` of
    :func:`_batch_verdicts`: the numbers and the ladder of its :class:`Verdict`."""
    out = []
    for claim in claims:
        own = _OWN_OUTCOMES.get(claim.id)
        if own is not None:
            status, _, margin, bound, _ = own(coarse, fine, eps, lam)
        else:
            margin, _, _, unresolved = found[j, claim.id]
            bound = bounds[j, claim.id] + unresolved
            status = _rung(margin, bound, fine)[0]
        out.append(Outcome(claim.id, status, float(margin), float(bound)))
    return out


def _grid_stage(runs, members, claims, coarses, fines, stores, eps, dense, found, bounds, lams,
                wanted, records=False):
    """The margins of the scenarios ``members`` one array a claim (one row a scenario, a run
    that stopped early padded with NaN after its last grid point): their grid minima and error
    bounds (``bounds``, by (scenario, claim id)), and either their minimum (``found``: the
    grid's, where no dip between grid points can change the status) or a request for the one
    between grid points (``wanted``: scenario, claim, curve, bound, the grid minimum and
    :func:`_refinement_order`); ``lams``: each scenario's
    running infimum of lambda_min(M). A scenario with a NaN in a margin is left out (decided
    alone). ``records``: without how a minimum was found (no :class:`Outcome` says it)."""
    (n_f, n_c), width, V0, e = _stage_inputs(members, coarses, fines, stores, eps)
    m = len(fines)
    # The running infimum of lambda_min(M) where a claim or a verdict's detail reads it; else
    # None (a claim that read it anyway would fail loudly, not silently).
    lam_read = not records or any(claim.uses_lambda_M for claim in claims)
    q_f, lam_f = runs.stacked(members, width, lam_read)
    q_c, lam_c = runs.stacked([m + j for j in members], width, lam_read)
    curves = {}
    nan = np.zeros(len(members), dtype=bool)
    every = np.arange(len(members))
    for claim in claims:
        if claim.sides is None:
            continue
        f, c, lhs, rhs, i, low = curves[claim.id] = _margin_curves(
            claim, (q_f, q_c), V0, e, (lam_f, lam_c), (n_f, n_c))
        nan |= np.isnan(f[every, i]) | np.isnan(low)   # a NaN before a row's end shows in them
    keep = np.flatnonzero(~nan)
    kept = keep if nan.any() else slice(None)      # every row: views, not copies
    rows = [members[r] for r in keep]
    n_f = n_f[keep]
    if lam_f is None:
        lams.update((j, None) for j in rows)
        lam_end: Any = [None] * len(rows)
    else:
        lams.update((j, lam_f[r, :n]) for r, j, n in zip(keep, rows, n_f))
        lam_end = lam_f[keep, n_f - 1]
    for claim in claims:
        if claim.sides is None:
            continue
        f, c, lhs, rhs, i, low = (a[kept] for a in curves[claim.id])
        extra = np.array([claim.coefficient(eps[j], lam) * stores[j][1]
                          for j, lam in zip(rows, lam_end)])
        i, margin, bound = _grid_minima(f, c, extra, (lhs, rhs), (i, low))
        second = np.abs(np.diff(f, 2, axis=-1))    # for the dips and the refinement orders
        if dense:                        # every minimum between grid points is found
            fail, due = np.zeros(len(rows), dtype=bool), np.ones(len(rows), dtype=bool)
            dip = np.zeros(len(rows))
        else:
            fail, due, dip = _dips_that_matter(f, margin, bound, n_f, second)
        bound_r, due_r, margin_r, i_r = bound.tolist(), due.tolist(), margin.tolist(), i.tolist()
        at = np.flatnonzero(due)
        orders = iter(_refinement_orders(f[at], n_f[at], bound[at], margin[at], second[at]))
        for r, j in enumerate(rows):
            bounds[j, claim.id] = bound_r[r]
            if due_r[r]:
                wanted.append((j, claim, f[r, :n_f[r]], bound_r[r], margin_r[r], next(orders)))
            else:
                found[j, claim.id] = (margin_r[r], float(fines[j].t[i_r[r]]),
                                      None if records else _grid_how(fail[r], dip[r]), 0.0)


def _stage_inputs(members, coarses, fines, stores, eps):
    """Of the scenarios ``members`` of :func:`_grid_stage`: (the grid points of their fine and
    of their coarse runs, the width of the arrays that hold them, V(0) and eps as columns:
    one row a scenario)."""
    n_f = np.array([len(fines[j].t) for j in members])
    n_c = np.array([len(coarses[j].t) for j in members])
    return ((n_f, n_c), int(max(n_f.max(), n_c.max())),
            np.array([stores[j][0] for j in members])[:, None],
            np.array([eps[j] for j in members])[:, None])


def _margin_curves(claim, q, V0, eps, lam, lengths):
    """Of one claim, on the runs of :func:`_grid_stage` (``q``, ``lam``, ``lengths``: the fine
    runs', then the coarse runs'; ``V0``, ``eps``: one row a scenario): (the margin curves of
    the fine runs and of the coarse ones, the fine runs' two sides, and :func:`_lowest` of the
    curves)."""
    lhs, rhs = claim.sides(q[0], V0, eps, lam[0])
    lhs_c, rhs_c = claim.sides(q[1], V0, eps, lam[1])
    f, c = rhs - lhs, rhs_c - lhs_c
    return (f, c, lhs, rhs, *_lowest(f, c, lengths))


def _dense_minima(loops, fines, stores, eps, wanted, lams):
    """{(row, claim id): (margin, time, how, unresolved)} of :func:`minimum_between_grid_points`
    for each of ``wanted`` (row, claim, margin curve, error bound, grid minimum,
    :func:`_refinement_order`: as :func:`_grid_stage` asks for it), with every piece it can
    re-integrate integrated first, all in one compiled call of :data:`PIECES` for each
    structure."""
    pieces = {}
    for j, _, _, _, best, refinement in wanted:
        for k in _refinement_candidates(best, refinement):
            pieces.setdefault((j, k), None)
    by_structure = {}
    for j, k in pieces:
        by_structure.setdefault(loops[j].structure, []).append((j, k))
    for structure, keys in by_structure.items():
        lib = integrators.library(structure, PIECES)
        runs = integrators.integrate_batch(
            [fines[j].state[k] for j, k in keys],
            [loops[j].starting_at(fines[j].t[k]) for j, k in keys],
            np.stack([_sub_steps(fines[j]) for j, _ in keys]),
            [fines[j].rtol for j, _ in keys], [fines[j].atol for j, _ in keys], lib)
        for n, key in enumerate(keys):
            rows, status, _ = runs.run(n)
            pieces[key] = (rows, status, runs.signals(n, lib) if status == 0 else None)
    out = {}
    for j, claim, curve, bound, _, refinement in wanted:
        out[j, claim.id] = _refined_minimum(loops[j], fines[j], claim, stores[j][0], eps[j],
                                            curve, bound, lambda k, j=j: pieces[j, k],
                                            lams.get(j), refinement)
    return out


def independent_method(method: Integrator | str) -> Integrator:
    """The integrator that confirms a verdict of ``method``: a compiled method's independent
    partner (its record in :data:`pvs_verify.model.choices.COMPILED_METHODS`); for cvodes, which
    runs where ``auto``'s first compiled method cannot, that method's partner where a compiler
    works (else cvodes again, which is said)."""
    method = Integrator(method)
    if method in COMPILED_METHODS:
        return COMPILED_METHODS[method].independent
    partner = COMPILED_METHODS[integrators.METHODS[0]].independent
    return partner if integrators.available(partner) else Integrator.CVODES


def certify_fails(loop: ClosedLoop, claims: Iterable[NumericClaim], verdicts: list[Verdict],
                  run: Result, storage: tuple[float, float], eps: float) -> list[Verdict]:
    """Every ``fail`` of one setting confirmed, or not, by rerunning its trajectory with
    :func:`independent_method` at :data:`CERTIFY` x tighter tolerances (at most
    :data:`FINEST`): confirmed if the claim fails there too (its margin below the rounding
    floor). The verdict's detail says ``certified``: by what, with both margins; a fail not
    confirmed becomes ``inconclusive`` with the reason."""
    failed = {v.id for v in verdicts if v.status == "fail"}
    if not failed:
        return verdicts
    if run.integrator is None or run.rtol is None or run.atol is None:
        raise ValueError("certifying a fail needs the continuous run it came from")
    method = independent_method(run.integrator)
    tolerances = (max(run.rtol / CERTIFY, FINEST[0]), max(run.atol / CERTIFY, FINEST[1]))
    check = dataclasses.replace(loop, rtol=tolerances[0], atol=tolerances[1],
                                resolved=(method, {}))
    again = simulate_continuous(check, full=False)
    redone = {v.id: v for v in _setting_verdicts(check, [c for c in claims if c.id in failed],
                                                 again, again, storage, eps)}
    how = (f"{method} at rtol {tolerances[0]:g}, atol {tolerances[1]:g}"
           + ("" if method != run.integrator else
              " (the same method: no other works here)"))
    out = []
    for v in verdicts:
        if v.id not in failed:
            out.append(v)
            continue
        w = redone[v.id]
        text = f"{how}: margin {w.margin:.6e} (this verdict's run: {v.margin:.6e})"
        if w.status == "fail":
            out.append(dataclasses.replace(v, detail={**v.detail,
                                                      "certified": "confirmed by " + text}))
        else:
            out.append(dataclasses.replace(
                v, status="inconclusive",
                summary=f"fail not confirmed by an independent run ({how}): {w.summary}",
                detail={**v.detail, "certified": f"not confirmed ({w.status}) by " + text}))
    return out


def _undecided(v):
    """A verdict whose margin lies inside its error bound (a finer run may decide it)."""
    return (v.status == "inconclusive" and v.margin is not None and math.isfinite(v.margin)
            and abs(v.margin) <= v.error_bound)


def _setting_verdicts(loop, claims, coarse, fine, storage, eps, refined=False, dense=True,
                      details=True):
    """The verdicts of one setting's ``claims`` from the margins of the run ``fine`` (the
    verdict) and ``coarse`` (the bound); ``refined``: the pair is the tighter one; ``dense``,
    ``details``: as in :func:`check_scenario`."""
    V0, V0_err = storage
    wanted = [c.id for c in claims]
    c_curves, _ = margins(coarse, V0, eps, wanted)
    sides, lam = inequality_sides(fine, V0, eps, wanted)
    f_curves = {k: rhs - lhs for k, (lhs, rhs) in sides.items()}
    detail = _setting_detail(coarse, fine, storage, eps, lam, refined)
    out = []
    for claim in claims:
        if claim.id in _OWN_RULES:
            out.append(_OWN_RULES[claim.id](loop, coarse, fine, eps, lam, detail, details))
        else:
            lhs, rhs = sides[claim.id]
            between = functools.partial(minimum_between_grid_points, loop, fine, claim, V0,
                                        eps, f_curves[claim.id])
            if not dense:
                between = functools.partial(_dense_if_it_matters, between, f_curves[claim.id],
                                            fine.t)
            out.append(inequality_verdict(
                claim.id, fine.scenario, c_curves[claim.id], f_curves[claim.id],
                claim.coefficient(eps, lam[-1]) * V0_err, fine, detail,
                scale=np.maximum(np.abs(lhs), np.abs(rhs)), between=between))
    return out


def _setting_detail(coarse, fine, storage, eps, lam, refined):
    """The details every verdict of one setting shares: V(0), eps, lambda_min(M) (``lam``, its
    running infimum on ``fine``) and the tolerances of the pair of runs."""
    V0, V0_err = storage
    j = int(np.argmin(lam))
    return {"V0": f"{V0:.6e} (straight segment, quadrature error {V0_err:.1e})",
            "eps": f"lambda_min(Kc) = {eps:g}",
            "lambda_M": f"inf lambda_min(M) = {lam[-1]:.3e} at t = {fine.t[j]:.2f} s",
            "tolerances": (
                f"verdict at rtol {fine.rtol:g}, atol {fine.atol:g}; bound from a rerun at "
                f"{TIGHTEN:g}x looser tolerances (rtol {coarse.rtol:g})" if not refined else
                f"undecided at rtol {coarse.rtol:g}: verdict from a rerun at {TIGHTEN:g}x "
                f"tighter tolerances (rtol {fine.rtol:g}, atol {fine.atol:g}), bound from the "
                "change between the two")}


def _convergence_outcome(coarse, fine, eps, lam):
    """(status and rung of :func:`_rung`, margin, bound, the final error [px]) of conv.error."""
    err = np.abs(fine.signals["xi_tilde"][-1]).max()
    err_c = np.abs(coarse.signals["xi_tilde"][-1]).max()
    margin = CONVERGENCE_TOLERANCE - err          # NaN on a faulty run: the ladder says so
    bound = max(abs(err - err_c), ROUNDING * abs(margin))
    return (*_rung(margin, bound, fine, stopped_fails=True), margin, bound, err)


def _convergence(loop, coarse, fine, eps, lam, detail, details=True):
    claim, s = BY_ID["conv.error"], loop.scenario
    status, rung, margin, bound, err = _convergence_outcome(coarse, fine, eps, lam)
    d = _run_detail(claim, fine, detail)
    d["final_error"] = (f"{fine.signals['xi_tilde'][-1].round(4).tolist()} px at "
                        f"t = {fine.t[-1]:.2f} s")
    status, summary = _worded((status, rung), fine, f"xi~ still {err:.3g} px at the end of the run",
                              f"final |xi~| = {err:.2e} px")
    if status == "fail" and fine.success:
        d["assumption"] = ("v_xi -> 0 is slow: K of (55) makes the bearing gain ~1/x_m^2 "
                           "small far from the goal")
    return _numeric(claim, s, status, summary, d, margin, bound)


def _l2_gain_outcome(coarse, fine, eps, lam):
    """(status and rung of :func:`_rung`, margin, bound, (gamma, the empirical gain)) of
    l2.gain: inconclusive where ||w|| = 0 on a run that did not fail."""
    q_f, q_c = _integrals(fine), _integrals(coarse)
    gamma = 1 / (eps * math.sqrt(lam[-1]))

    def empirical(q):
        return math.sqrt(q["xi_tilde_sq"][-1] / q["w_sq"][-1]) if q["w_sq"][-1] > 0 else math.inf

    emp, emp_c = empirical(q_f), empirical(q_c)
    margin = gamma - emp
    bound = max(abs(emp - emp_c), ROUNDING * abs(margin)) if math.isfinite(emp) else math.inf
    if not math.isfinite(emp) and fine.status != -1:
        decided = ("inconclusive", "||w|| = 0 on the run: the gain is not exercised")
    else:
        decided = _rung(margin, bound, fine)
    return (*decided, margin, bound, (gamma, emp))


def _l2_gain(loop, coarse, fine, eps, lam, detail, details=True):
    claim, s = BY_ID["l2.gain"], loop.scenario
    status, rung, margin, bound, (gamma, emp) = _l2_gain_outcome(coarse, fine, eps, lam)
    d = _run_detail(claim, fine, detail)
    d.update(gamma=f"{gamma:.4e}",
             empirical=f"||xi~||_2T / ||w||_2T = {emp:.4e} at T = {fine.t[-1]:.2f} s")
    if details:
        d.update(hinf=_hinf_detail(loop),
                 velocity_dynamics=f"linearised (29) at mu = 0, mu_r -> mu: passive = "
                                   f"{velocity_dynamics_passive(s)}")
    status, summary = _worded((status, rung), fine,
                              f"empirical gain {emp:.3e} exceeds gamma = {gamma:.3e}",
                              f"empirical gain {emp:.3e} <= gamma = {gamma:.3e}")
    return _numeric(claim, s, status, summary, d, margin, bound)


def _hinf_detail(loop):
    """The H-infinity norm of the linearised loop, a detail of ``l2.gain`` that decides nothing:
    where its iteration does not converge (poles decades apart, as with f = 1 px) it says so."""
    what = "H-infinity norm of the kinematic loop linearised at the goal (w -> xi~)"
    try:
        return f"{what}: {closed_loop_hinf_norm(loop):.4e}"
    except RuntimeError as exc:
        return f"{what}: not computed ({exc})"


#: The claims without two sides (``NumericClaim.sides`` None) and their rules.
_OWN_RULES = {"conv.error": _convergence, "l2.gain": _l2_gain}
#: Their status, margin and bound without the text: (coarse, fine, eps, lam) -> (status,
#: rung, margin, bound, the numbers their text shows).
_OWN_OUTCOMES = {"conv.error": _convergence_outcome, "l2.gain": _l2_gain_outcome}


def run_checks(scenarios: Sequence[Scenario], ids: Iterable[str] | None = None,
               progress: Callable[[int, int, str], object] | None = None) -> list[Verdict]:

    """Numeric verdicts for every scenario in turn (:func:`check_scenario`).

    Parameters
    ----------
    scenarios : list of Scenario
    ids : iterable of str, optional
        Numeric claim ids; default all.
    progress : callable, optional
        ``progress(i, n, label)`` before each scenario.

    Returns
    -------
    list of Verdict

    Notes
    -----
    One scenario is checked by :func:`check_scenario`; more are checked :data:`BATCH` at a
    time by :func:`check_batch`, which gives the same verdicts.
    """
    if len(scenarios) == 1 or BATCH <= 1:
        out = []
        for i, sc in enumerate(scenarios):
            if progress:
                progress(i, len(scenarios), f"check {sc.name}/{sc.controller.label}")
            out.extend(check_scenario(sc, ids))
        return out
    out = []
    for start in range(0, len(scenarios), BATCH):
        batch = scenarios[start:start + BATCH]
        if progress:
            for i, sc in enumerate(batch, start):
                progress(i, len(scenarios), f"check {sc.name}/{sc.controller.label}")
        for verdicts in check_batch(batch, ids):
            out.extend(verdicts)
    return out
