"""The ceiling of a repair: the share of the family that any controller could meet.

For each scenario of a seeded sample of the repair's confirmation family (the first
:data:`CEILING_SAMPLE` scenarios of its sweep, at camera rate), one optimal-control problem asks
whether *some* sequence of commands meets the performance part of the specification:

- the commands are piecewise constant at the control period and within the spec's and the
  robot's bounds (``|v| <= min(max_v, robot max_v)``, ``|omega|`` likewise);
- the robot follows the unicycle (1) and the Pioneer 3-DX dynamics (29) from its initial pose
  and velocity (the casadi Functions of :mod:`pvs_verify.model.casadi_functions`, through
  :func:`pvs_verify.model.closed_loop.plant`), integrated by classical Runge-Kutta over each
  camera frame;
- at every camera frame the target stays in view, in front of the camera and apart from the
  robot (the complement of :func:`pvs_verify.model.geometry.stop_conditions`, on the true
  features (4)), and from ``settle_s`` on every ``|xi~_i| <= error_px``;
- the target's motion is known exactly, from t = 0 to the end: no noise, no estimate, no
  causality. It is a **clairvoyant bound**: a scenario that no command sequence meets cannot
  be met by any controller, however it is built.

The problem is one casadi ``Opti`` problem, built once per frame count and control ratio and
turned into a Function (``Opti.to_function``) whose inputs are the scenario's numbers and the
initial guess (primal and dual), solved by IPOPT. Each scenario is then:

- ``feasible``: IPOPT solved it and the commands found, re-run through the same dynamics with
  cvodes (another integrator, frame by frame), meet every requirement of the spec; the
  optimisation keeps :data:`MARGIN_PX` px inside the feature bounds so that the re-run holds;
- ``infeasible``: IPOPT stopped at a point of locally least constraint violation that is not
  feasible (``Infeasible_Problem_Detected``); a local certificate, not a global proof;
- ``undecided``: anything else (an iteration limit, a restoration failure, a solution that
  misses the spec when re-run); listed with the reason, never counted either way.

The ceiling is the share found feasible among the decided scenarios, with its 95 %
Clopper-Pearson interval (:func:`clopper_pearson`). A found-feasible scenario is proved
feasible for the clairvoyant problem (by the re-run), so the share is a lower bound on the
clairvoyant limit; the clairvoyant limit bounds any causal controller from above. A spec that
asks for more of the family than the interval's upper end is reported above the ceiling.

It is computed once per family and limits and kept in the cache folder (``ceiling/``, one
journal per key: the key hashes every package file, the sweep's seed, the scene, the limits and
the solver's settings, and the journal's first line must equal it when it is read), one line per
scenario as it is decided: an interrupted ceiling keeps what it decided and the next repair
continues it. The sample's size is not in the key: scenario i of the sample is the same whatever
its size, so a ceiling of n scenarios takes those a smaller or a larger one decided and decides
only the others.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import contextlib
import math
import os
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from ..runtime import cache
from ..runtime.journal import FolderBusy, open_journal, workspace
from ..runtime.processes import WorkerDied, WorkerPool
from ..runtime import stopping
from ..runtime.stopping import Stopped, stop_if_requested
from .sweep import SweepPlan

if TYPE_CHECKING:
    from ..model.repair_spec import PerformanceSpec, RobustnessSpec
    from ..model.scenario import Scenario

__all__ = ["CEILING_SAMPLE", "IPOPT_OPTIONS", "MARGIN_PX", "OUTCOMES", "Ceiling",
           "ScenarioBound", "clopper_pearson", "ceiling_of", "decide_scenario", "ceiling_plan"]

#: Scenarios of the family in the ceiling's sample (the first of the confirmation sweep), at
#: most ``robustness.n``: one costs 3-10 s of wall time on this 2-core machine, by its load
#: (benchmarks/bench_ceiling.py: 326 s for 100 at a load average of 2, 1,021 s with other
#: work beside it), so that the sample and the rest of the default repair stay within its
#: 30 min with the cache cold on a loaded machine too (200 would not).
CEILING_SAMPLE = 100

#: IPOPT's settings (besides silence).
IPOPT_OPTIONS: dict[str, Any] = {"max_iter": 500, "tol": 1e-8, "acceptable_iter": 0}

#: How far inside the spec's feature bounds the optimisation keeps [px].
MARGIN_PX = 0.01

#: The outcomes of one scenario.
OUTCOMES = ("feasible", "infeasible", "undecided")

#: IPOPT's statuses of a solved problem, and of a locally infeasible one.
_SOLVED = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
_INFEASIBLE = ("Infeasible_Problem_Detected",)


def clopper_pearson(k: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """The exact (Clopper-Pearson) interval of a binomial share of ``k`` successes in ``n``:
    (B(a/2; k, n-k+1), B(1-a/2; k+1, n-k)) with B(q; a, b) the q-quantile of the beta
    distribution and a = 1 - confidence, the lower end 0 where k = 0 and the upper 1 where
    k = n (Clopper and Pearson, Biometrika 26 (1934) 404-413). (nan, nan) for n = 0."""
    if not (0 <= k <= n) or not 0 < confidence < 1:
        raise ValueError(f"need 0 <= k <= n and a confidence in (0, 1), got k = {k}, n = {n}, "
                         f"confidence = {confidence}")
    if n == 0:
        return math.nan, math.nan
    from scipy.stats import beta

    a = 1.0 - confidence
    low = 0.0 if k == 0 else float(beta.ppf(a / 2, k, n - k + 1))
    high = 1.0 if k == n else float(beta.ppf(1 - a / 2, k + 1, n - k))
    return low, high


@dataclasses.dataclass(frozen=True)
class ScenarioBound:
    """One scenario of the ceiling decided (:func:`decide_scenario`).

    Attributes
    ----------
    index : int
        Its index in the family's sweep.
    name : str
        The scenario's name.
    outcome : str
        One of :data:`OUTCOMES`.
    status : str
        IPOPT's return status.
    why : str
        For a scenario not feasible: why, in words (the requirement the re-run misses, or the
        solver's status); empty otherwise.
    iterations : int
        IPOPT's iterations.
    """

    index: int
    name: str
    outcome: str
    status: str
    why: str
    iterations: int


@dataclasses.dataclass(frozen=True)
class Ceiling:
    """The ceiling over the sample (:func:`ceiling_of`).

    Attributes
    ----------
    n : int
        Scenarios in the sample.
    feasible, infeasible : tuple of int
        Their indices, by outcome.
    undecided : tuple of (int, str, str)
        (index, name, why) of each scenario the solver did not decide.
    share : float
        Found feasible among the decided scenarios (nan: none decided).
    interval : (float, float)
        Its 95 % Clopper-Pearson interval.
    """

    n: int
    feasible: tuple[int, ...]
    infeasible: tuple[int, ...]
    undecided: tuple[tuple[int, str, str], ...]
    share: float
    interval: tuple[float, float]

    @property
    def decided(self) -> int:
        """Scenarios decided (feasible or infeasible)."""
        return len(self.feasible) + len(self.infeasible)

    def to_dict(self) -> dict[str, Any]:
        """As ``repair.json`` holds it."""
        return {"kind": "clairvoyant", "n": self.n, "feasible": len(self.feasible),
                "infeasible": len(self.infeasible), "undecided": len(self.undecided),
                "share": self.share, "interval": list(self.interval),
                "infeasible_indices": list(self.infeasible),
                "undecided_scenarios": [{"index": i, "name": name, "why": why}
                                        for i, name, why in self.undecided]}

    def describe(self) -> str:
        """One line: the share with its interval, the counts."""
        low, high = self.interval
        share = (f"{100 * self.share:.1f}% (95% interval {100 * low:.1f}%-{100 * high:.1f}%)"
                 if self.decided else "none decided")
        return (f"clairvoyant bound on {self.n} scenarios: {len(self.feasible)} found feasible, "
                f"{len(self.infeasible)} infeasible, {len(self.undecided)} undecided: {share}")


def ceiling_plan(base: Scenario, r: RobustnessSpec) -> SweepPlan:
    """The ceiling's sample: the first min(:data:`CEILING_SAMPLE`, ``r.n``) scenarios of the
    confirmation sweep of ``r`` around ``base`` (the same scenes, gains held fixed)."""
    return SweepPlan(min(CEILING_SAMPLE, r.n), r.seed, base, fixed_gains=True)


def _grid(s):
    """(frames, frames per control period) of scenario ``s`` at camera rate."""
    frames = int(round(s.duration / s.camera.period))
    return frames, max(1, int(round(s.controller.period / s.camera.period)))


@functools.cache
def _problem(frames: int, ratio: int) -> tuple[Any, int, int]:
    """The clairvoyant problem of ``frames`` camera frames with the command held ``ratio``
    frames, built once: (Function, primal size, dual size). The Function's inputs are the
    scenario's numbers (initial state, target motion, camera, xi_d, theta of (29), command
    bounds, image width, frame period, per frame the feature allowance) and the initial
    guess (primal, dual); its outputs the solution (primal, dual)."""
    import casadi as ca

    from ..model import target_motion
    from ..model.casadi_functions import functions
    from ..model.choices import Dynamics
    from ..model.closed_loop import plant
    from ..model.geometry import ROBOT_RADIUS

    fn = functions()
    body = plant(Dynamics.PIONEER3DX)
    ode = ca.Function("plant", [body.x, body.p], [body.ode])
    x, p, h = body.x, body.p, ca.SX.sym("h")
    k1 = ode(x, p)
    k2 = ode(x + h / 2 * k1, p)
    k3 = ode(x + h / 2 * k2, p)
    k4 = ode(x + h * k3, p)
    frame = ca.Function("frame", [x, p, h], [x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)])
    nodes = -(-frames // ratio)
    opti = ca.Opti()
    x0, motion, camera, xi_d = (opti.parameter(n) for n in (5, target_motion.N_PARAMETERS, 2,
                                                             2))
    theta, bound, width, period = (opti.parameter(n) for n in (6, 2, 1, 1))
    allowance = opti.parameter(2, frames + 1)
    X = opti.variable(5, nodes + 1)
    U = opti.variable(2, nodes)
    opti.subject_to(X[:, 0] == x0)
    opti.subject_to(opti.bounded(-ca.repmat(bound, 1, nodes), U, ca.repmat(bound, 1, nodes)))
    poses, ks = [], []
    for j in range(nodes):
        state, held = X[:, j], ca.vertcat(U[:, j], theta)
        for k in range(j * ratio + 1, min((j + 1) * ratio, frames) + 1):
            state = frame(state, held, period)
            poses.append(state[0:3])
            ks.append(k)
        opti.subject_to(X[:, j + 1] == state)
    n = len(ks)
    where, _ = target_motion.function().map(n)(ca.DM(ks).T * period, motion)
    xi, camera_xz = fn.features.map(n)(ca.horzcat(*poses), where, camera)
    opti.subject_to(camera_xz[1, :] >= 0)                                   # not behind
    opti.subject_to(camera_xz[0, :] ** 2 + camera_xz[1, :] ** 2             # not reached
                    >= (camera[1] / 2 + ROBOT_RADIUS) ** 2)
    opti.subject_to(opti.bounded(-width / 2, xi[0, :], width / 2))           # in the image
    allowed = allowance[:, ks]
    opti.subject_to(opti.bounded(-allowed, xi - ca.repmat(xi_d, 1, n), allowed))
    # A feasibility problem: the objective only regularises the commands.
    opti.minimize(ca.sumsqr(ca.diff(U, 1, 1)) + 1e-3 * ca.sumsqr(U))
    opti.solver("ipopt", {"print_time": False, "expand": True},
                {"print_level": 0, "sb": "yes", **IPOPT_OPTIONS})
    solve = opti.to_function(
        "clairvoyant", [x0, motion, camera, xi_d, theta, bound, width, period, allowance,
                        opti.x, opti.lam_g], [opti.x, opti.lam_g])
    return solve, int(opti.x.numel()), int(opti.lam_g.numel())


def _inputs(s, p):
    """The problem's numeric inputs for scenario ``s`` (at camera rate) and spec ``p``."""
    from ..model.closed_loop import initial_state, parameters

    frames, _ = _grid(s)
    n = parameters(s)
    times = np.arange(frames + 1) * s.camera.period
    allow = np.where(times >= p.settle_s, p.error_px - MARGIN_PX, 1e6)
    return [initial_state(s)[:5], n["target"], n["camera"], n["xi_d"], n["theta"],
            _bounds(s, p), s.camera.image_width - 2 * MARGIN_PX, s.camera.period,
            np.tile(allow, (2, 1))]


def _bounds(s, p):
    return np.array([min(p.max_v, s.robot.max_v), min(p.max_omega, s.robot.max_omega)])


def _rerun(s, p, commands):
    """Why the held ``commands`` (2, nodes) miss the spec on ``s`` when re-run through the
    plant with cvodes frame by frame (empty: they meet it)."""
    import casadi as ca

    from ..model.casadi_functions import functions
    from ..model.choices import Dynamics
    from ..model.closed_loop import initial_state, parameters, plant
    from ..model.geometry import STOP_MESSAGES, first_stop
    from ..model import target_motion

    frames, ratio = _grid(s)
    body = plant(Dynamics.PIONEER3DX)
    step = ca.integrator("rerun", "cvodes", {"x": body.x, "p": body.p, "ode": body.ode}, 0.0,
                         s.camera.period, {"abstol": 1e-12, "reltol": 1e-10})
    n = parameters(s)
    held = np.vstack([commands[:, np.arange(frames) // ratio],
                      np.tile(n["theta"][:, None], (1, frames))])
    states = np.asarray(step.mapaccum(frames)(x0=initial_state(s)[:5], p=held)["xf"])
    poses = np.hstack([initial_state(s)[:3, None], states[0:3, :]])
    times = np.arange(frames + 1) * s.camera.period
    where, _ = target_motion.function().map(frames + 1)(times[None, :], n["target"])
    xi, camera_xz = (np.asarray(a) for a in functions().features.map(frames + 1)(
        poses, where, n["camera"]))
    row, code = first_stop(camera_xz.T, xi.T, s.camera.D, s.camera.image_width)
    if row is not None:
        return f"{STOP_MESSAGES[code]} at t = {times[row]:.2f} s"
    late = times >= p.settle_s
    error = np.abs(xi - np.asarray(n["xi_d"])[:, None])[:, late]
    if error.size and error.max() > p.error_px:
        return f"|xi~| up to {error.max():.3f} px after {p.settle_s:g} s"
    return ""


def decide_scenario(s: Scenario, p: PerformanceSpec, index: int = 0) -> ScenarioBound:
    """Whether any command sequence meets the performance spec ``p`` on scenario ``s`` (at
    camera rate, its target's motion known exactly): the clairvoyant problem solved by IPOPT
    from a cold start, a solution re-run with cvodes (see the module's text)."""
    frames, ratio = _grid(s)
    solve, n_x, n_g = _problem(frames, ratio)
    primal, _ = solve(*_inputs(s, p), np.zeros(n_x), np.zeros(n_g))
    stats = solve.stats()
    status, iterations = str(stats.get("return_status", "unknown")), int(stats.get("iter_count",
                                                                                   -1))
    if status in _INFEASIBLE:
        return ScenarioBound(index, s.name, "infeasible", status,
                             f"IPOPT: {status} (locally infeasible)", iterations)
    if status not in _SOLVED:
        return ScenarioBound(index, s.name, "undecided", status, f"IPOPT: {status}",
                             iterations)
    nodes = -(-frames // ratio)
    flat = np.asarray(primal).ravel()
    # Opti orders its variables as declared: X (5, nodes + 1), then U (2, nodes), by column.
    commands = flat[5 * (nodes + 1):].reshape(nodes, 2).T
    bound = _bounds(s, p)[:, None]
    why = _rerun(s, p, np.clip(commands, -bound, bound))
    if why:
        return ScenarioBound(index, s.name, "undecided", status,
                             f"the commands found miss the spec when re-run: {why}", iterations)
    return ScenarioBound(index, s.name, "feasible", status, "", iterations)


def _decided(plan: SweepPlan, p: PerformanceSpec, at_rate: Callable[[Scenario], Scenario],
             indices: list[int]) -> list[ScenarioBound]:
    """:func:`decide_scenario` of scenarios ``indices`` of ``plan`` at camera rate (a pool's
    task)."""
    return [decide_scenario(at_rate(plan.scenario(i)), p, i) for i in indices]


def _limits(p: PerformanceSpec) -> dict[str, Any]:
    return {k: getattr(p, k) for k in ("camera_fps", "control_hz", "settle_s", "error_px",
                                       "max_v", "max_omega")}


def _scene(s: Scenario) -> dict[str, Any]:
    """What of scenario ``s`` the clairvoyant problem depends on: everything but the
    controller's law and gains (its goal xi_d and period stay)."""
    doc = s.to_dict()
    controller = doc.pop("controller")
    return {**doc, "controller": {"xi_d": list(controller["xi_d"]),
                                  "period": controller["period"]}}


def _accepts(n):
    def accept(record):
        return (record["index"] < n and record.get("outcome") in OUTCOMES
                and isinstance(record.get("name"), str) and isinstance(record.get("status"), str)
                and isinstance(record.get("why"), str)
                and isinstance(record.get("iterations"), int))
    return accept


@contextlib.contextmanager
def _held(folder):
    """The ceiling's folder held by this process; where another process holds it (computing
    the same ceiling), waited for: what it decides is journaled there, and taken."""
    while True:
        try:
            held = workspace(folder, resume=True, overwrite=False)
            held.__enter__()
            break
        except FolderBusy:
            time.sleep(1.0)
    try:
        yield
    finally:
        held.__exit__(None, None, None)


def ceiling_of(base: Scenario, p: PerformanceSpec, r: RobustnessSpec,
               at_rate: Callable[[Scenario], Scenario],
               progress: Callable[[int, int], object] | None = None,
               workers: int | None = None) -> Ceiling:
    """The ceiling of the family of ``r`` around ``base`` under the performance spec ``p``:
    each scenario of :func:`ceiling_plan`, made camera-rate by ``at_rate`` (the repair's
    ``functools.partial(at_camera_rate, p=p)``, a module-level function so that it reaches
    the workers), decided (:func:`decide_scenario`) on ``workers`` local processes, journaled
    in the cache folder as it is decided and taken from there when it is (see the module's
    text). A stop is :class:`~pvs_verify.runtime.stopping.Stopped` with the scenarios
    decided."""
    plan = ceiling_plan(base, r)
    first = at_rate(plan.scenario(0))
    # As JSON reads it back (tuples as lists), so that a journal's first line can equal it.
    meta = json.loads(json.dumps({
        "kind": "pvs-verify ceiling", "sample": CEILING_SAMPLE, "seed": plan.seed,
        "scene": _scene(at_rate(base)), "limits": _limits(p), "ipopt": IPOPT_OPTIONS,
        "margin_px": MARGIN_PX}, default=str))
    key = cache.key("ceiling", json.dumps(meta, sort_keys=True))
    folder = os.path.join(cache.folder("ceiling"), f"ceiling_{key}")
    with _held(folder):
        journal = open_journal(folder, {**meta, "key": key}, True, "ceiling",
                               _accepts(CEILING_SAMPLE))
        # Those of this sample's scenarios the journal holds (it may hold more: a larger one's).
        bounds = {i: ScenarioBound(**{f.name: rec[f.name]
                                      for f in dataclasses.fields(ScenarioBound)})
                  for i, rec in journal.records.items() if i < plan.n}
        try:
            todo = [i for i in range(plan.n) if i not in bounds]
            if progress:
                progress(len(bounds), plan.n)
            if todo:
                _problem(*_grid(first))               # built once, inherited by the workers
                workers = workers or os.cpu_count() or 1
                size = max(1, min(4, len(todo) // (4 * workers)))
                chunks = [todo[k:k + size] for k in range(0, len(todo), size)]
                with WorkerPool(workers) as pool:
                    for chunk, outcome in pool.each(functools.partial(_decided, plan, p, at_rate),
                                                    chunks, split=lambda c: [[i] for i in c],
                                                    what="scenarios of the ceiling"):
                        if isinstance(outcome, WorkerDied):
                            raise RuntimeError(f"the worker process deciding "
                                               f"{plan.scenario(chunk[0]).name} of the ceiling "
                                               "died, also when it ran alone")
                        for one in outcome:
                            index, line = one.index, dataclasses.asdict(one)
                            with stopping.held():   # a stop counts what the journal holds
                                journal.append(line)
                                bounds[index] = one
                        if progress:
                            progress(len(bounds), plan.n)
                        stop_if_requested(len(bounds), plan.n, journal.path,
                                          "scenarios of the ceiling")
        except KeyboardInterrupt:
            raise Stopped(len(bounds), plan.n, journal.path,
                          "scenarios of the ceiling") from None
        finally:
            journal.close()
    by = {o: tuple(i for i in range(plan.n) if bounds[i].outcome == o) for o in OUTCOMES}
    decided = len(by["feasible"]) + len(by["infeasible"])
    share = len(by["feasible"]) / decided if decided else math.nan
    return Ceiling(plan.n, by["feasible"], by["infeasible"],
                   tuple((i, bounds[i].name, bounds[i].why) for i in by["undecided"]), share,
                   clopper_pearson(len(by["feasible"]), decided))
