"""``pvs-verify repair``: search the gains of a controller structure for one that meets a stated
specification at camera rate, then prove and test it.

A specification (:mod:`pvs_verify.model.repair_spec`: TOML, every key with a default, README
"pvs-verify repair") states:

- the structure searched: a built-in variant, or the controller of a scenario file (a user's K);
- the proof obligations: claims of (19)-(24) (:mod:`derivations.controller_claims`),
  decided symbolically for the structure: each must ``pass``; a structure that fails one is
  reported with the reason, and no gain makes up for it;
- the performance at camera rate: experiments 1-3 in the sampled mode (camera fps, control
  rate with zero-order hold, pixel noise, alpha-beta estimate, Pioneer 3-DX dynamics, the
  robot's command limits), judged on the true features: the target stays in view, every
  ``|xi~_i| <= error_px`` from ``settle_s`` on, ``|v| <= max_v`` and ``|omega| <= max_omega``;
- the robustness: a seeded sweep of n random scenarios of the sweep's family with the gains
  held fixed, where every listed numeric inequality is ``pass`` or ``inconclusive`` and the
  performance holds on at least ``share`` of them (``share_of = "family"``), or of those the
  ceiling found feasible (``"feasible"``).

Beside every result stands the ceiling (:mod:`pvs_verify.studies.ceiling`): the share of a
sample of the same family that a clairvoyant controller can meet, computed once per family and
limits; a spec asking for more of the family than its 95 % interval's upper end binds.

The search is scipy's differential evolution (seeded) over log10 factors of the listed gains,
minimising the sum of the performance violations on experiments 1-3 and, averaged, on
``search.scenarios`` random scenarios of the family (seeded apart from the confirmation's),
0 when all are met; each candidate is run by the compiled sampled loop
(:mod:`pvs_verify.compiled.sampled_loop`).
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import os
import tempfile
from collections.abc import Callable, Iterable, Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from ..runtime.atomic import write_text
from ..model.experiments import experiment
from ..model.repair_spec import (COMMANDS_BOUNDED, PerformanceSpec, ProofSpec, RepairSpec,
                                 as_list, searched_values, structure_base, unknown_gains,
                                 with_gains)
from ..model.scenario import Scenario, to_toml
from ..numeric.commands_bounded import StatedRanges, commands_bounded
from ..numeric.simulation import Result, simulate
from ..runtime.journal import JournalError, is_number, open_journal
from ..runtime.processes import WorkerDied, WorkerPool
from ..runtime.stopping import Stopped, held
from .ceiling import Ceiling, ceiling_of, clopper_pearson
from .sweep import SPACE, SweepPlan, SweepResult, run_sweep

if TYPE_CHECKING:
    from derivations.verdict import Verdict
    from ..runtime.journal import Journal

__all__ = ["performance", "obligations", "candidate", "search_gains", "confirm", "repair",
           "RepairResult", "RunPerformance", "Robustness", "reproduce_in_c", "write_outputs",
           "at_camera_rate", "family_at_camera_rate", "families_at_camera_rate",
           "noise_seed", "on_experiment",
           "experiments_performance", "REQUIREMENTS", "JournalError", "family_ranges"]

#: Seed offset of the random scenarios in the search's objective (apart from any confirmation
#: sweep's seed, so that the confirmation tests scenarios the search did not see).
_TRAINING_SEED = 1_000_003

#: How the family's runs draw their pixel noise (:func:`noise_seed`), in the journals' meta:
#: a journal of runs that drew it otherwise is other work, never resumed.
_FAMILY_NOISE = "a stream per scenario"

#: The performance requirements of a run, by the name a report counts their misses under.
REQUIREMENTS = ("in view", "|xi~| settled", "|v|", "|omega|")


def noise_seed(p: PerformanceSpec, draw: tuple[int, int] | None = None) -> int:
    """The pixel noise's seed of a run at camera rate: ``p.seed`` for the experiments
    (``draw`` None), and for scenario ``index`` of the family drawn with ``seed`` (``draw`` =
    ``(seed, index)``) a stream of its own, numpy's ``SeedSequence([p.seed, seed, index])``:
    the family's runs see independent noise, as they would on a robot (one sequence shared
    by every run makes them all meet, or all miss, on the same bursts of it)."""
    if draw is None:
        return p.seed
    state = np.random.SeedSequence([p.seed, *draw]).generate_state(1, np.uint64)
    return int(state[0]) % 10 ** 18


def at_camera_rate(s: Scenario, p: PerformanceSpec, number: int | None = None,
                   draw: tuple[int, int] | None = None) -> Scenario:
    """Scenario ``s`` (or experiment ``number`` with ``s``'s controller) in the sampled mode of
    the performance spec ``p``; ``draw`` = ``(seed, index)`` where ``s`` is scenario ``index``
    of the family drawn with ``seed``, whose pixel noise is then its own (:func:`noise_seed`)."""
    if number is not None:
        s = on_experiment(s, number)
    return s.with_(simulation={"mode": "sampled"},
                   camera={"period": 1.0 / p.camera_fps, "noise": p.noise_px,
                           "seed": noise_seed(p, draw)},
                   controller={"period": 1.0 / p.control_hz},
                   estimator={"kind": "alpha-beta"},
                   robot={"dynamics": "pioneer3dx", "limits": True})


def family_at_camera_rate(plan: SweepPlan, index: int, p: PerformanceSpec) -> Scenario:
    """Scenario ``index`` of the family ``plan`` at camera rate, with its own noise stream."""
    return families_at_camera_rate(plan, [index], p)[0]


def families_at_camera_rate(plan: SweepPlan, indices: Iterable[int],
                            p: PerformanceSpec) -> list[Scenario]:
    """:func:`family_at_camera_rate` of each of ``indices``, in their order: the same
    scenarios, drawn together (:meth:`SweepPlan.scenarios`: their geometry at t = 0 checked in
    one call)."""
    indices = list(indices)
    return [at_camera_rate(s, p, draw=(plan.seed, i))
            for i, s in zip(indices, plan.scenarios(indices))]


def on_experiment(s: Scenario, number: int) -> Scenario:
    """Experiment ``number`` (its scene and goal xi_d) with the rest of ``s``'s controller."""
    controller = dataclasses.asdict(s.controller)
    controller.pop("xi_d")
    return experiment(number).with_(controller=controller)


@dataclasses.dataclass(frozen=True)
class RunPerformance:
    """The performance requirements on one sampled run (:func:`performance`).

    Attributes
    ----------
    in_view : bool
        The target stayed in view to the run's end.
    settle_error : float
        The largest |xi~_i| from ``settle_s`` on [px] (inf: the run ended before).
    max_v, max_omega : float
        The largest |v| [m/s] and |omega| [rad/s] commanded.
    met : bool
        Every requirement met.
    message : str
        How the run ended.
    t_end, duration : float
        When it ended, of the scenario's duration [s].
    """

    in_view: bool
    settle_error: float
    max_v: float
    max_omega: float
    met: bool
    message: str
    t_end: float
    duration: float

    def missed(self, p: PerformanceSpec) -> list[str]:
        """The :data:`REQUIREMENTS` this run misses."""
        return [name for name, miss in zip(REQUIREMENTS, (
            not self.in_view, self.settle_error > p.error_px, self.max_v > p.max_v,
            self.max_omega > p.max_omega)) if miss]

    def violation(self, p: PerformanceSpec, margin: float = 0.0) -> float:
        """How far this run is from the performance spec: 0 iff met; each requirement adds
        its relative excess, a run that stops early 10 plus the share of the time it missed.
        ``margin``: the search's aim inside the spec (each bound times 1 - margin), so that
        gains found on a few scenarios keep room on the others; the spec itself is judged
        at 0."""
        inside = 1.0 - margin
        v = 0.0
        if not self.in_view:
            v += 10.0 + 10.0 * (1.0 - self.t_end / self.duration)
        if math.isfinite(self.settle_error):
            v += max(0.0, self.settle_error / (inside * p.error_px) - 1.0)
        else:
            v += 10.0
        v += max(0.0, self.max_v / (inside * p.max_v) - 1.0)
        v += max(0.0, self.max_omega / (inside * p.max_omega) - 1.0)
        return v

    def why(self, p: PerformanceSpec) -> str:
        """What this run misses, in words with the numbers."""
        parts = []
        if not self.in_view:
            parts.append(f"{self.message} at t = {self.t_end:.1f} s")
        if self.settle_error > p.error_px:
            parts.append(f"|xi~| up to {self.settle_error:.1f} px after {p.settle_s:g} s "
                         f"(spec {p.error_px:g} px)")
        if self.max_v > p.max_v:
            parts.append(f"|v| up to {self.max_v:.3f} m/s (spec {p.max_v:g})")
        if self.max_omega > p.max_omega:
            parts.append(f"|omega| up to {self.max_omega:.3f} rad/s (spec {p.max_omega:g})")
        return "; ".join(parts)


def performance(s: Scenario, p: PerformanceSpec) -> RunPerformance:
    """The performance requirements ``p`` on one sampled run of scenario ``s`` (already at
    camera rate)."""
    run = simulate(s, compiled=True)
    err = np.abs(run.signals["xi_tilde"])
    late = run.t >= p.settle_s
    settle = float(err[late].max()) if late.any() else math.inf
    cmd = np.abs(run.signals["mu_r"])
    max_v, max_w = (float(cmd[:, i].max()) if len(cmd) else 0.0 for i in range(2))
    in_view = run.status == 0
    met = in_view and settle <= p.error_px and max_v <= p.max_v and max_w <= p.max_omega
    return RunPerformance(bool(in_view), settle, max_v, max_w, bool(met), run.message,
                          float(run.t[-1]), s.duration)


def experiments_performance(s: Scenario, p: PerformanceSpec) -> dict[int, RunPerformance]:
    """{experiment: :func:`performance`} of ``s``'s controller on the spec's experiments."""
    return {n: performance(at_camera_rate(s, p, n), p) for n in p.experiments}


def family_ranges() -> StatedRanges:
    """The stated ranges of the sweep's family (:data:`pvs_verify.studies.sweep.SPACE`): the
    target's distance, its largest speed (the constant part plus the sinusoid's largest
    lateral speed 2 pi A / P) and acceleration ((2 pi / P)^2 A)."""
    amplitude, period = SPACE["amplitude"][1], SPACE["period"][0]
    return StatedRanges(SPACE["distance"], SPACE["speed"][1] + 2 * math.pi * amplitude / period,
                        (2 * math.pi / period) ** 2 * amplitude)


def obligations(s: Scenario, proof: ProofSpec,
                performance: PerformanceSpec | None = None) -> list[Verdict]:
    """The verdicts of the proof obligations for ``s``'s controller, in the spec's order: the
    claims of (19)-(24) (symbolic) and ``kinematic.commands_bounded`` (the exact bound of the
    commands within ``performance``'s limits over :func:`family_ranges`, at the spec's camera
    rate)."""
    from .commands import controller_verdicts

    p = performance or PerformanceSpec()
    symbolic_ids = [c for c in proof.claims if c != COMMANDS_BOUNDED]
    found = {v.id: v for v in (controller_verdicts(s, symbolic_ids) if symbolic_ids else [])}
    if COMMANDS_BOUNDED in proof.claims:
        found[COMMANDS_BOUNDED] = commands_bounded(at_camera_rate(s, p), p.max_v, p.max_omega,
                                                   family_ranges())
    return [found[c] for c in proof.claims]


def candidate(base: Scenario, spec: RepairSpec,
              x: Iterable[float]) -> tuple[float, float, bool]:
    """(violation on the experiments, mean violation on the search's random scenarios, whether
    the experiments meet the spec) of the gains 10**x times the base's; the violations are
    measured against the search's aim (``search.margin`` inside the spec), the last against the
    spec itself."""
    sp, p = spec.search, spec.performance
    s = with_gains(base, spec, x)
    records = experiments_performance(s, p).values()
    on_experiments = sum(r.violation(p, sp.margin) for r in records)
    family = 0.0
    training = SweepPlan(sp.scenarios, _TRAINING_SEED + sp.seed, s, fixed_gains=True)
    # The family, seeded apart from the confirmation sweep's.
    for f in families_at_camera_rate(training, range(sp.scenarios), p):
        family += performance(f, p).violation(p, sp.margin)
    return on_experiments, family / max(1, sp.scenarios), all(r.met for r in records)


def _candidate_at(base: Scenario, spec: RepairSpec,
                  task: tuple[int, list[float]]) -> tuple[float, float, bool]:
    """:func:`candidate` of a generation's ``(position, x)`` (a pool's task)."""
    return candidate(base, spec, task[1])


def search_gains(base: Scenario, spec: RepairSpec,
                 progress: Callable[[int, int], object] | None = None,
                 journal: Journal | None = None,
                 workers: int | None = None) -> tuple[Scenario, float, int]:
    """Differential evolution over log10 factors of the spec's gains, minimising the summed
    violation (:meth:`RunPerformance.violation`) over the experiments plus its mean over
    ``search.scenarios`` random scenarios of the family; stops after the generation where a
    candidate meets them all.

    Each generation's candidates are run together: on ``workers`` local processes (default
    all cores, :class:`~pvs_verify.runtime.processes.WorkerPool`), the ones ``journal`` holds
    already taken from it, and every new one added to it (the search is seeded, so a resumed
    search asks for the kept candidates in the same order). A stop (Ctrl-C) is
    :class:`~pvs_verify.runtime.stopping.Stopped` with the candidates journaled.

    Returns
    -------
    (Scenario, float, int)
        The best candidate that meets the spec on the experiments (lowest mean violation on
        the random scenarios), or if none does the lowest overall; its violation on the
        experiments (0: met); the number of candidates run.
    """
    from scipy.optimize import differential_evolution

    unknown_gains(spec, base)
    sp = spec.search
    bounds = [(-sp.decades, sp.decades)] * len(sp.gains)
    seen: dict[str, Any] = {"n": 0, "best": (math.inf, math.inf, None), "met": (math.inf, None),
                            # The most candidates: the population's size, known from the first
                            # generation (a Sobol population is scipy's, rounded up to a power
                            # of two), times the generations.
                            "total": (sp.maxiter + 1) * sp.popsize * len(bounds)}
    workers = workers or os.cpu_count() or 1
    candidate(base, spec, np.zeros(len(bounds)))    # builds what the forked workers inherit
    run = functools.partial(_candidate_at, base, spec)

    def generation(pool, xs):
        """The objective of each of ``xs``, in order (DE's ``workers`` map: it evaluates the
        candidates itself, from the journal or in the pool)."""
        xs = [[float(v) for v in x] for x in xs]
        first = seen["n"]
        if first == 0:
            seen["total"] = (sp.maxiter + 1) * len(xs)
        kept = {i: journal.records.get(first + i) if journal else None
                for i in range(len(xs))}
        todo = [(i, x) for i, x in enumerate(xs) if not (kept[i] and kept[i]["x"] == x)]
        fresh = {}
        for (i, x), value in pool.each(run, todo, what="candidates"):
            if isinstance(value, WorkerDied):
                raise RuntimeError(f"the worker process running candidate {x} of the search "
                                   "died, also when it ran alone")
            fresh[i] = value                          # journaled as soon as it is done
            if journal:
                journal.append({"index": first + i, "x": x, "experiments": value[0],
                                "family": value[1], "met": value[2]})
        values = []
        for i, x in enumerate(xs):
            on_experiments, family, met = fresh[i] if i in fresh else (
                kept[i]["experiments"], kept[i]["family"], kept[i]["met"])
            seen["n"] += 1
            if on_experiments + family < sum(seen["best"][:2]):
                seen["best"] = (on_experiments, family, np.array(x))
            if met and on_experiments + family < seen["met"][0]:
                seen["met"] = (on_experiments + family, np.array(x))
            values.append(on_experiments + family)
        if progress:
            progress(seen["n"], seen["total"])
        return values

    def done(*args, **kwargs):           # scipy >= 1.12: (intermediate_result); older: (xk,
        return seen["met"][0] == 0.0     # convergence=...)

    def unused(x):                   # the objective DE holds; generation() evaluates instead
        raise AssertionError("evaluated through the generation map")

    try:
        with WorkerPool(workers) as pool:
            # scipy takes a sequence of (min, max) pairs; scipy-stubs types only (lower,
            # upper) and Bounds.
            differential_evolution(unused, bounds,  # type: ignore[arg-type]
                                   seed=sp.seed, maxiter=sp.maxiter, popsize=sp.popsize,
                                   polish=False, tol=0.0, callback=done,
                                   init="sobol" if len(bounds) > 1 else "latinhypercube",
                                   updating="deferred",
                                   workers=lambda _func, xs: generation(pool, list(xs)))
    except KeyboardInterrupt:
        raise Stopped(len(journal.records) if journal else seen["n"], seen["total"],
                      journal.path if journal else None, "candidates") from None
    if seen["met"][1] is not None:
        return with_gains(base, spec, seen["met"][1]), 0.0, seen["n"]
    on_experiments, _, x = seen["best"]
    return with_gains(base, spec, x), on_experiments, seen["n"]


def _candidate_record(record):
    """Whether a journal record is a search candidate: its point, its violations, met."""
    return (isinstance(record.get("x"), list) and all(is_number(v) for v in record["x"])
            and is_number(record.get("experiments")) and is_number(record.get("family"))
            and isinstance(record.get("met"), bool))


def _missed_in(plan: SweepPlan, p: PerformanceSpec,
               indices: list[int]) -> list[tuple[int, list[str]]]:
    """(index, the requirements its run misses) of scenarios ``indices`` of ``plan`` at
    camera rate (a pool's task)."""
    return [(i, performance(f, p).missed(p))
            for i, f in zip(indices, families_at_camera_rate(plan, indices, p))]


@dataclasses.dataclass(frozen=True)
class Robustness:
    """The robustness spec on one controller (:func:`confirm`).

    Attributes
    ----------
    counts : dict
        {claim: {status: scenarios}} of the confirmation sweep.
    fails : dict
        {claim: scenarios where it is ``fail`` or ``error``}.
    performance_met : float
        Share of the sweep's scenarios where the performance holds.
    performance_failures : tuple of str
        The scenarios where it does not.
    performance_missed : dict
        {requirement of :data:`REQUIREMENTS`: scenarios that miss it}.
    met : bool
        No claim fails and the share judged (``share``) is at least the spec's.
    share_of : str
        What the share judged is a share of (``robustness.share_of``): ``"family"`` or
        ``"feasible"``.
    share : float
        The share judged: where the performance holds, of the ``judged`` scenarios (nan: none).
    judged : int
        Scenarios the share is of: the sweep's (``"family"``), or those of the ceiling's
        sample found feasible (``"feasible"``).
    interval : (float, float)
        The share's 95 % Clopper-Pearson interval.
    """

    counts: dict[str, dict[str, int]]
    fails: dict[str, int]
    performance_met: float
    performance_failures: tuple[str, ...]
    performance_missed: dict[str, int]
    met: bool
    share_of: str = "family"
    share: float = math.nan
    judged: int = 0
    interval: tuple[float, float] = (math.nan, math.nan)

    def to_dict(self) -> dict[str, Any]:
        """As ``repair.json`` holds it."""
        return {**dataclasses.asdict(self),
                "performance_failures": list(self.performance_failures),
                "interval": list(self.interval)}

    def describe(self) -> str:
        """The share judged with its interval, in words."""
        low, high = self.interval
        of = "of the family" if self.share_of == "family" else "of the feasible scenarios"
        if not self.judged:
            return f"no scenario {of} to judge"
        return (f"performance met on {100 * self.share:.1f}% {of} ({self.judged} scenarios; "
                f"95% interval {100 * low:.1f}%-{100 * high:.1f}%)")


def confirm(s: Scenario, spec: RepairSpec,
            progress: Callable[[int, int], object] | None = None, workers: int | None = None,
            out_dir: str | os.PathLike[str] | None = None,
            resume: bool = False, ceiling: Ceiling | None = None) -> Robustness:
    """The robustness spec on controller ``s``: a sweep with its gains fixed (numeric claims)
    and the performance on the same scenarios at camera rate, its share judged of the family
    or of the scenarios ``ceiling`` found feasible (``robustness.share_of``; the ceiling is
    computed, or taken from the cache, where it is needed and not given).

    ``out_dir``: journal the sweep there (``robustness/``) and the performance runs
    (``performance/``), and with ``resume`` continue them.
    """
    r, p = spec.robustness, spec.performance
    sweep_dir = os.path.join(out_dir, "robustness") if out_dir else None
    result: SweepResult = run_sweep(
        r.n, r.seed, s, r.claims, workers=workers, progress=progress, fixed_gains=True,
        out_dir=sweep_dir, resume=bool(resume and sweep_dir and os.path.exists(
            os.path.join(sweep_dir, "journal.jsonl"))))
    journal = open_journal(os.path.join(out_dir, "performance") if out_dir else None,
                           {"kind": "pvs-verify repair performance", "n": r.n,
                            "seed": r.seed, "base": to_toml(s), "noise": _FAMILY_NOISE},
                           resume, "repair",
                           lambda record: record["index"] < r.n and isinstance(
                               record.get("missed"), list) and set(record["missed"]) <= set(
                               REQUIREMENTS))
    plan = SweepPlan(r.n, r.seed, s, r.claims, fixed_gains=True)
    missed = {i: record["missed"] for i, record in (journal.records if journal else {}).items()}
    todo = [i for i in range(r.n) if i not in missed]
    try:
        with WorkerPool(workers or os.cpu_count() or 1) as pool:
            for chunk, outcome in pool.each(functools.partial(_missed_in, plan, p),
                                            pool.chunks(todo),
                                            split=lambda c: [[i] for i in c], what="scenarios"):
                if isinstance(outcome, WorkerDied):
                    raise RuntimeError(f"the worker process running {plan.scenario(chunk[0]).name}"
                                       " of the confirmation died, also when it ran alone")
                for i, names in outcome:          # journaled as each chunk is done
                    with held():                  # a stop counts what the journal holds
                        if journal:
                            journal.append({"index": i, "missed": names})
                        missed[i] = names
    except KeyboardInterrupt:
        raise Stopped(len(missed), r.n, journal.path if journal else None,
                      "scenarios of the confirmation") from None
    finally:
        if journal:
            journal.close()
    failures = [plan.scenario(i).name for i in range(r.n) if missed[i]]
    missing = {name: sum(name in missed[i] for i in range(r.n)) for name in REQUIREMENTS}
    share = 1.0 - len(failures) / r.n
    fails = {c: counts.get("fail", 0) + counts.get("error", 0)
             for c, counts in result.counts.items()}
    if r.share_of == "feasible":
        if ceiling is None:
            ceiling = ceiling_of(s, p, r, functools.partial(at_camera_rate, p=p),
                                 workers=workers)
        judged = list(ceiling.feasible)
    else:
        judged = list(range(r.n))
    kept = sum(not missed[i] for i in judged)
    judged_share = kept / len(judged) if judged else math.nan
    return Robustness(result.counts, fails, share, tuple(failures), missing,
                      all(v == 0 for v in fails.values()) and bool(judged)
                      and judged_share >= r.share, r.share_of, judged_share, len(judged),
                      clopper_pearson(kept, len(judged)))


@dataclasses.dataclass(frozen=True)
class RepairResult:
    """What a repair found, final when :func:`repair` returns it.

    Attributes
    ----------
    scenario : Scenario
        The best controller, as a scenario that ``check`` and ``simulate`` reproduce.
    proof : tuple of Verdict
        The proof obligations' verdicts for the controller found, with its gains.
    performance : dict
        {experiment: :class:`RunPerformance`} at camera rate.
    violation : float
        The search's violation on the experiments (0: met).
    candidates : int
        Candidates run by the search.
    robustness : Robustness or None
        The confirmation (None: not reached).
    ceiling : Ceiling or None
        The clairvoyant ceiling of the family under the spec's limits
        (:func:`pvs_verify.studies.ceiling.ceiling_of`).
    binding : tuple of str
        The requirements that bind (empty: the spec is met).
    verdicts : tuple of Verdict
        The numeric verdicts of the controller found on the experiments (continuous mode, as
        ``pvs-verify check``).
    c_closed_loop : dict
        {experiment: record of :func:`pvs_verify.numeric.c_closed_loop.reproduce`}: its
        closed loop reproduced in C (:func:`reproduce_in_c`).
    structure : str
        The structure searched; ``structures``: where the spec named several, each one's
        outcome [(name, outcome)].
    spec : RepairSpec
        The specification of the structure found.
    comparison : dict
        {experiment: {label: Result}}: the paper's controller and the one found at camera
        rate, as the figures show them.
    """

    scenario: Scenario
    proof: tuple[Verdict, ...]
    performance: dict[int, RunPerformance]
    violation: float
    candidates: int
    robustness: Robustness | None = None
    binding: tuple[str, ...] = ()
    verdicts: tuple[Verdict, ...] = ()
    c_closed_loop: dict[int, dict[str, Any]] = dataclasses.field(default_factory=dict)
    structure: str = ""
    structures: tuple[tuple[str, str], ...] = ()
    spec: RepairSpec = dataclasses.field(default_factory=RepairSpec)
    comparison: dict[int, dict[str, Result]] = dataclasses.field(default_factory=dict)
    ceiling: Ceiling | None = None

    @property
    def met(self) -> bool:
        """Whether the spec is met: nothing binds."""
        return not self.binding


def repair(spec: RepairSpec | Iterable[RepairSpec], scenario: Scenario | None = None,
           progress: Callable[[int, int, str], object] | None = None,
           workers: int | None = None, out_dir: str | os.PathLike[str] | None = None,
           resume: bool = False) -> RepairResult:
    """Search, prove and test a controller for ``spec``
    (:func:`pvs_verify.model.repair_spec.load_spec`); where it is several structures' specs,
    each in turn (journaled in ``out_dir/<structure>/``): one that fails a proof obligation is
    rejected with the reason and not searched, and the result is the best of the others
    (:func:`_rank`), with every structure's outcome in ``RepairResult.structures``. The
    controller found is then reproduced in C on each experiment (:func:`reproduce_in_c`) and
    run beside the paper's for the figures.

    Parameters
    ----------
    spec : RepairSpec or list of RepairSpec
    scenario : Scenario, optional
        Its controller is the structure when ``structure.controller = "scenario"``; its other
        sections are the base of the search.
    progress : callable, optional
        ``progress(done, total, stage)``.
    workers : int, optional
        Local processes of the search and of the robustness sweep (default all cores).
    out_dir : str, optional
        Journal the work there as it is done (``search/``, ``robustness/``,
        ``performance/``), so that an interrupted repair keeps what it did; the C
        reproduction is built in ``c/experimentN/`` (a temporary folder without it).
    resume : bool
        Continue the repair journaled in ``out_dir`` (the same spec and base), running only
        what it has not done.

    Returns
    -------
    RepairResult
    """
    specs = as_list(spec)
    for one in specs:                         # every structure's gains known before any work
        unknown_gains(one, structure_base(one, scenario))
    if len(specs) > 1:
        found = _best_structure(specs, scenario, progress, workers, out_dir, resume)
    else:
        found = _searched(specs[0], scenario, progress, workers, out_dir, resume)
    if out_dir is None:
        with tempfile.TemporaryDirectory(prefix="pvs-verify-repair-") as folder:
            found = reproduce_in_c(found, folder)
    else:
        found = reproduce_in_c(found, out_dir)
    paper = Scenario()                              # the paper's controller and gains
    p = found.spec.performance
    runs = {n: {"the paper's controller": simulate(at_camera_rate(paper, p, n), compiled=True),
                "repaired": simulate(at_camera_rate(found.scenario, p, n), compiled=True)}
            for n in p.experiments}
    return dataclasses.replace(found, comparison=runs)


def _searched(spec: RepairSpec, scenario: Scenario | None,
              progress: Callable[[int, int, str], object] | None, workers: int | None,
              out_dir: str | os.PathLike[str] | None, resume: bool) -> RepairResult:
    """One structure searched, proved, confirmed and checked (no C yet)."""
    if resume and not (out_dir and os.path.exists(os.path.join(out_dir, "search",
                                                               "journal.jsonl"))):
        raise JournalError(f"no repair to resume in {out_dir}")
    base = structure_base(spec, scenario)
    stage = (lambda name: (lambda d, t: progress(d, t, name))) if progress else (lambda name: None)
    proof = obligations(base, spec.proof, spec.performance)
    binding = [f"{v.id}: {v.status}: {v.summary}" for v in proof if v.status != "pass"]
    r = spec.robustness
    ceiling = ceiling_of(base, spec.performance, r,
                         functools.partial(at_camera_rate, p=spec.performance), stage("ceiling"),
                         workers)
    if r.share_of == "family" and ceiling.decided and r.share > ceiling.interval[1]:
        binding.append(f"ceiling: the spec asks for {100 * r.share:g}% of the family, above the "
                       f"ceiling ({ceiling.describe()})")
    elif r.share_of == "feasible" and not ceiling.feasible:
        binding.append(f"ceiling: no scenario found feasible, so there is no share of the "
                       f"feasible ones ({ceiling.describe()})")
    journal = open_journal(os.path.join(out_dir, "search") if out_dir else None,
                           {"kind": "pvs-verify repair search", "seed": spec.search.seed,
                            "base": to_toml(base), "spec": spec.to_dict(),
                            "noise": _FAMILY_NOISE}, resume, "repair",
                           _candidate_record)
    try:
        best, value, n = search_gains(base, spec, stage("search"), journal, workers)
    finally:
        if journal:
            journal.close()
    p = spec.performance
    perf = experiments_performance(best, p)
    for number, record in perf.items():
        if not record.met:
            binding.append(f"performance on experiment {number}: " + record.why(p))
    robustness = None
    if value == 0.0:
        robustness = confirm(best, spec, stage("robustness"), workers, out_dir, resume,
                             ceiling)
        for claim, k in robustness.fails.items():
            if k:
                binding.append(f"robustness: {claim} fails on {k} of {spec.robustness.n} "
                               "scenarios")
        if robustness.judged and not robustness.share >= spec.robustness.share:
            of = "scenarios" if r.share_of == "family" else "feasible scenarios"
            binding.append(f"robustness: the performance holds on "
                           f"{100 * robustness.share:.1f}% of the {of}, "
                           f"below {100 * spec.robustness.share:g}% (missed: "
                           + ", ".join(f"{name} on {k}" for name, k in
                                       robustness.performance_missed.items() if k) + ")")
    else:
        binding.append("robustness: not run, no candidate met the performance spec")
    from ..numeric.checker import check_scenario

    best = best.with_(name="repaired")
    # The obligations again, for the controller found: its own gains (s1, s2, ...) enter the
    # symbolic claims at their values, and the bound of v_xi is the one of its gains.
    final = obligations(best, spec.proof, spec.performance)
    binding += [f"{v.id}: {v.status} with the gains found: {v.summary}" for v, first
                in zip(final, proof) if v.status != "pass" and first.status == "pass"]
    verdicts = []
    for number in p.experiments:
        verdicts += check_scenario(on_experiment(best, number))
    return RepairResult(best, tuple(final), perf, value, n, robustness, tuple(binding),
                        tuple(verdicts), structure=spec.structure, spec=spec, ceiling=ceiling)


def reproduce_in_c(result: RepairResult, out_dir: str | os.PathLike[str]) -> RepairResult:
    """``result`` with the controller's closed loop on each experiment generated as C, built
    and run in ``out_dir/c/experimentN/`` and compared with the Python loop
    (:func:`pvs_verify.numeric.c_closed_loop.reproduce_generated`): a closed loop that differs
    from the Python one binds."""
    from ..numeric.c_closed_loop import reproduce_generated

    records, binding = {}, list(result.binding)
    for number in result.spec.performance.experiments:
        record = reproduce_generated(
            at_camera_rate(result.scenario, result.spec.performance, number),
            os.path.join(out_dir, "c", f"experiment{number}"),
            f"repair of {out_dir}, experiment {number}")
        records[number] = record
        if record["agree"] is False:
            binding.append(f"C: experiment {number}'s closed loop in C: {record['message']}")
    return dataclasses.replace(result, c_closed_loop=records, binding=tuple(binding))


def _rank(result):
    """Sort key of a structure's result, best first: the spec met; then the proof obligations
    passed; then the experiments met; then the family's performance share; then the
    violation on the experiments."""
    share = result.robustness.share if result.robustness and result.robustness.judged else -1.0
    return (not result.met, sum(v.status != "pass" for v in result.proof),
            result.violation > 0, -share, result.violation)


def _best_structure(specs, scenario, progress, workers, out_dir, resume):
    def searched(spec):                       # one structure's repair, in its own folder
        folder = os.path.join(out_dir, spec.structure) if out_dir else None
        again = resume and bool(folder) and os.path.exists(
            os.path.join(folder, "search", "journal.jsonl"))
        return _searched(spec, scenario, progress, workers, folder, again)

    outcomes, results = [], []
    for spec in specs:
        proof = obligations(structure_base(spec, scenario), spec.proof, spec.performance)
        failed = [f"{v.id} {v.status}" for v in proof if v.status != "pass"]
        if failed:
            outcomes.append((spec.structure, "rejected, not searched: " + ", ".join(failed)))
            continue
        result = searched(spec)
        share = (result.robustness.describe().replace("performance met", "performance")
                 if result.robustness else "experiments not met")
        outcomes.append((spec.structure,
                         ("spec met" if result.met else "spec NOT met") + f"; {share}"))
        results.append(result)
    if not results:                 # every one rejected: the first searched, to say how far
        results.append(searched(specs[0]))
    best = min(results, key=_rank)
    return dataclasses.replace(best, structures=tuple(outcomes))


def write_outputs(result: RepairResult, out_dir: str | os.PathLike[str]) -> dict[str, str]:
    """``repaired.toml`` (the best controller as a scenario that ``check`` and ``simulate``
    reproduce), the generated C in ``c/`` (its closed loop on each experiment was reproduced
    in ``c/experimentN/`` by :func:`repair`), ``repair.json`` (proof, performance,
    robustness, C, binding requirements) and the side-by-side figures; returns
    {kind: path}."""
    from pathlib import Path

    from ..compiled.codegen import generate
    from ..outputs.plots import comparison_figure

    spec, p = result.spec, result.spec.performance
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"toml": str(out / "repaired.toml"), "json": str(out / "repair.json")}
    write_text(paths["toml"], to_toml(result.scenario))
    paths.update({f"c_{k}": v for k, v in generate(str(out / "c"), result.scenario,
                                                     f"repair of {out_dir}").items()})
    doc = {"met": result.met, "structure": result.structure,
           "structures": [{"structure": n, "outcome": o} for n, o in result.structures],
           "binding": list(result.binding), "violation": result.violation,
           "candidates": result.candidates, "gains": result.scenario.controller.gains,
           "searched": searched_values(result.scenario, spec),
           "proof": [v.to_dict() for v in result.proof],
           "verdicts": [v.to_dict() for v in result.verdicts],
           "performance": {str(k): dataclasses.asdict(v) for k, v in result.performance.items()},
           "robustness": result.robustness.to_dict() if result.robustness else None,
           "ceiling": result.ceiling.to_dict() if result.ceiling else None,
           "c_closed_loop": {str(k): v for k, v in result.c_closed_loop.items()},
           "spec": spec.to_dict()}
    write_text(paths["json"], json.dumps(doc, indent=2, default=str) + "\n")
    for number, runs in result.comparison.items():
        paths[f"figure_{number}"] = comparison_figure(
            runs, str(out / f"experiment{number}.png"),
            f"experiment {number} at {p.camera_fps:g} fps, {p.control_hz:g} Hz control", p)
    return paths
