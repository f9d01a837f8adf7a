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
  |xi~_i| <= error_px from settle_s on, |v| <= max_v and |omega| <= max_omega;
- the robustness: a seeded sweep of n random scenarios of the sweep's family with the gains
  held fixed, where every listed numeric inequality is ``pass`` or ``inconclusive`` and the
  performance holds on at least ``share`` of them.

The search is scipy's differential evolution (seeded) over log10 factors of the listed gains,
minimising the sum of the performance violations on experiments 1-3 and, averaged, on
``search.scenarios`` random scenarios of the family (seeded apart from the confirmation's),
0 when all are met; each candidate is run by the compiled sampled loop
(:mod:`pvs_verify.compiled.sampled_loop`).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from collections.abc import Callable, Iterable, Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from ..runtime.atomic import write_text
from ..model.experiments import experiment
from ..model.repair_spec import (for_structure, searched_values, structure_base, structures,
                                 unknown_gains, with_gains)
from ..model.scenario import Scenario, to_toml
from ..numeric.simulation import simulate
from ..runtime.journal import JournalError, is_number, open_journal
from ..runtime.processes import pool_options
from .sweep import random_scenario, run_sweep

if TYPE_CHECKING:
    from derivations.verdict import Verdict
    from ..runtime.journal import Journal

__all__ = ["performance", "violation", "obligations", "candidate", "search_gains", "confirm",
           "repair", "RepairResult", "write_outputs", "at_camera_rate", "on_experiment",
           "experiments_performance", "REQUIREMENTS", "missed", "JournalError"]

#: Seed offset of the random scenarios in the search's objective (apart from any confirmation
#: sweep's seed, so that the confirmation tests scenarios the search did not see).
_TRAINING_SEED = 1_000_003


def at_camera_rate(s: Scenario, spec: dict[str, Any], number: int | None = None) -> Scenario:
    """Scenario ``s`` (or experiment ``number`` with ``s``'s controller) in the sampled mode of
    the performance spec."""
    p = spec["performance"]
    if number is not None:
        s = on_experiment(s, number)
    return s.with_(simulation={"mode": "sampled"},
                   camera={"period": 1.0 / p["camera_fps"], "noise": p["noise_px"],
                           "seed": p["seed"]},
                   controller={"period": 1.0 / p["control_hz"]},
                   estimator={"kind": "alpha-beta"},
                   robot={"dynamics": "pioneer3dx", "limits": True})


def on_experiment(s: Scenario, number: int) -> Scenario:
    """Experiment ``number`` (its scene and goal xi_d) with the rest of ``s``'s controller."""
    controller = dataclasses.asdict(s.controller)
    controller.pop("xi_d")
    return experiment(number).with_(controller=controller)


def performance(s: Scenario, spec: dict[str, Any]) -> dict[str, Any]:
    """The performance requirements on one sampled run of scenario ``s`` (already at camera
    rate): {in_view, settle_error [px], max_v [m/s], max_omega [rad/s], met, message}."""
    p = spec["performance"]
    run = simulate(s, compiled=True)
    err = np.abs(run.signals["xi_tilde"])
    late = run.t >= p["settle_s"]
    settle = float(err[late].max()) if late.any() else math.inf
    cmd = np.abs(run.signals["mu_r"])
    max_v, max_w = (float(cmd[:, i].max()) if len(cmd) else 0.0 for i in range(2))
    in_view = run.status == 0
    met = (in_view and settle <= p["error_px"] and max_v <= p["max_v"]
           and max_w <= p["max_omega"])
    return {"in_view": in_view, "settle_error": settle, "max_v": max_v, "max_omega": max_w,
            "met": bool(met), "message": run.message, "t_end": float(run.t[-1]),
            "duration": s.duration}


#: The performance requirements of a run, by the name a report counts their misses under.
REQUIREMENTS = ("in view", "|xi~| settled", "|v|", "|omega|")


def missed(record: Mapping[str, Any], spec: dict[str, Any]) -> list[str]:
    """The :data:`REQUIREMENTS` one run (a :func:`performance` record) misses."""
    p = spec["performance"]
    return [name for name, miss in zip(REQUIREMENTS, (
        not record["in_view"], record["settle_error"] > p["error_px"],
        record["max_v"] > p["max_v"], record["max_omega"] > p["max_omega"])) if miss]


def violation(record: Mapping[str, Any], spec: dict[str, Any], margin: float = 0.0) -> float:
    """How far one run is from the performance spec: 0 iff met; each requirement adds its
    relative excess, a run that stops early 10 plus the share of the time it missed.
    ``margin``: the search's aim inside the spec (each bound times 1 - margin), so that gains
    found on a few scenarios keep room on the others; the spec itself is judged at 0."""
    p, inside = spec["performance"], 1.0 - margin
    v = 0.0
    if not record["in_view"]:
        v += 10.0 + 10.0 * (1.0 - record["t_end"] / record["duration"])
    if math.isfinite(record["settle_error"]):
        v += max(0.0, record["settle_error"] / (inside * p["error_px"]) - 1.0)
    else:
        v += 10.0
    v += max(0.0, record["max_v"] / (inside * p["max_v"]) - 1.0)
    v += max(0.0, record["max_omega"] / (inside * p["max_omega"]) - 1.0)
    return v


def experiments_performance(s: Scenario, spec: dict[str, Any]) -> dict[int, dict[str, Any]]:
    """{experiment: :func:`performance`} of ``s``'s controller on the spec's experiments."""
    return {n: performance(at_camera_rate(s, spec, n), spec)
            for n in spec["performance"]["experiments"]}


def obligations(s: Scenario, spec: dict[str, Any]) -> list[Verdict]:
    """The verdicts of the spec's proof obligations for ``s``'s controller (symbolic)."""
    from .commands import controller_verdicts

    return controller_verdicts(s, spec["proof"]["claims"])


def candidate(base: Scenario, spec: dict[str, Any],
              x: Iterable[float]) -> tuple[float, float, bool]:
    """(violation on the experiments, mean violation on the search's random scenarios, whether
    the experiments meet the spec) of the gains 10**x times the base's; the violations are
    measured against the search's aim (``search.margin`` inside the spec), the last against the
    spec itself."""
    sp = spec["search"]
    s = with_gains(base, spec, x)
    records = experiments_performance(s, spec).values()
    on_experiments = sum(violation(r, spec, sp["margin"]) for r in records)
    family = 0.0
    for i in range(sp["scenarios"]):              # the family, seeded apart from the sweep's
        rs = random_scenario(s, _TRAINING_SEED + sp["seed"], i, fixed_gains=True)
        family += violation(performance(at_camera_rate(rs, spec), spec), spec, sp["margin"])
    return on_experiments, family / max(1, sp["scenarios"]), all(r["met"] for r in records)


def search_gains(base: Scenario, spec: dict[str, Any],
                 progress: Callable[[int, int], object] | None = None,
                 journal: Journal | None = None,
                 workers: int | None = None) -> tuple[Scenario, float, int]:
    """Differential evolution over log10 factors of the spec's gains, minimising the summed
    :func:`violation` over the experiments plus its mean over ``search.scenarios`` random
    scenarios of the family; stops after the generation where a candidate meets them all.

    Each generation's candidates are run together: on ``workers`` local processes (default
    all cores), the ones ``journal`` (a :class:`~pvs_verify.studies.sweep.Journal`) holds already
    taken from it, and every new one added to it (the search is seeded, so a resumed search
    asks for the kept candidates in the same order).

    Returns
    -------
    (Scenario, float, int)
        The best candidate that meets the spec on the experiments (lowest mean violation on
        the random scenarios), or if none does the lowest overall; its violation on the
        experiments (0: met); the number of candidates run.
    """
    import multiprocessing
    import os
    from concurrent.futures import ProcessPoolExecutor, as_completed

    from scipy.optimize import differential_evolution

    unknown_gains(spec, base)
    sp = spec["search"]
    bounds = [(-sp["decades"], sp["decades"])] * len(sp["gains"])
    seen: dict[str, Any] = {"n": 0, "best": (math.inf, math.inf, None), "met": (math.inf, None)}
    total = (sp["maxiter"] + 1) * sp["popsize"] * len(bounds)
    workers = workers or os.cpu_count() or 1
    candidate(base, spec, np.zeros(len(bounds)))    # builds what the forked workers inherit

    def generation(pool, xs):
        """The objective of each of ``xs``, in order (DE's ``workers`` map: it evaluates the
        candidates itself, from the journal or in the pool)."""
        xs = [[float(v) for v in x] for x in xs]
        first = seen["n"]
        kept = {i: journal.records.get(first + i) if journal else None
                for i in range(len(xs))}
        todo = [i for i, x in enumerate(xs) if not (kept[i] and kept[i]["x"] == x)]
        fresh = {}

        def finished(i, value):                 # journaled as soon as it is done
            fresh[i] = value
            if journal:
                journal.append({"index": first + i, "x": xs[i], "experiments": value[0],
                                "family": value[1], "met": value[2]})

        if pool:
            futures = {pool.submit(candidate, base, spec, xs[i]): i for i in todo}
            for future in as_completed(futures):
                finished(futures[future], future.result())
        else:
            for i in todo:
                finished(i, candidate(base, spec, xs[i]))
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
            progress(seen["n"], total)
        return values

    def done(*args, **kwargs):           # scipy >= 1.12: (intermediate_result); older: (xk,
        return seen["met"][0] == 0.0     # convergence=...)

    def unused(x):                   # the objective DE holds; generation() evaluates instead
        raise AssertionError("evaluated through the generation map")

    context = multiprocessing.get_context("fork")
    pool = (ProcessPoolExecutor(workers, mp_context=context, **pool_options())
            if workers > 1 else None)
    try:
        # scipy takes a sequence of (min, max) pairs; scipy-stubs types only (lower, upper)
        # and Bounds.
        differential_evolution(unused, bounds,  # type: ignore[arg-type]
                               seed=sp["seed"], maxiter=sp["maxiter"],
                               popsize=sp["popsize"], polish=False, tol=0.0, callback=done,
                               init="sobol" if len(bounds) > 1 else "latinhypercube",
                               updating="deferred",
                               workers=lambda _func, xs: generation(pool, list(xs)))
    except BaseException:
        if pool:            # the pending candidates dropped, the running ones (< 1 s) finish
            pool.shutdown(wait=True, cancel_futures=True)
            pool = None
        raise
    finally:
        if pool:
            pool.shutdown()
    if seen["met"][1] is not None:
        return with_gains(base, spec, seen["met"][1]), 0.0, seen["n"]
    on_experiments, _, x = seen["best"]
    return with_gains(base, spec, x), on_experiments, seen["n"]


def _candidate_record(record):
    """Whether a journal record is a search candidate: its point, its violations, met."""
    return (isinstance(record.get("x"), list) and all(is_number(v) for v in record["x"])
            and is_number(record.get("experiments")) and is_number(record.get("family"))
            and isinstance(record.get("met"), bool))


def confirm(s: Scenario, spec: dict[str, Any],
            progress: Callable[[int, int], object] | None = None, workers: int | None = None,
            out_dir: str | os.PathLike[str] | None = None,
            resume: bool = False) -> dict[str, Any]:
    """The robustness spec on controller ``s``: a sweep with its gains fixed (numeric claims)
    and the performance on the same scenarios at camera rate.

    ``out_dir``: journal the sweep there (``robustness/``) and the performance runs
    (``performance/``), and with ``resume`` continue them.

    Returns
    -------
    dict
        ``counts`` {claim: {status: n}}, ``fails`` {claim: n}, ``performance_met`` (share),
        ``performance_failures`` [scenario names], ``performance_missed`` {requirement of
        :data:`REQUIREMENTS`: scenarios that miss it} and ``met``.
    """
    import os

    r = spec["robustness"]
    sweep_dir = os.path.join(out_dir, "robustness") if out_dir else None
    result = run_sweep(r["n"], r["seed"], s, r["claims"], workers=workers, progress=progress,
                       fixed_gains=True, out_dir=sweep_dir,
                       resume=bool(resume and sweep_dir and os.path.exists(
                           os.path.join(sweep_dir, "journal.jsonl"))))
    journal = open_journal(os.path.join(out_dir, "performance") if out_dir else None,
                           {"kind": "pvs-verify repair performance", "n": r["n"],
                            "seed": r["seed"], "base": to_toml(s)}, resume, "repair",
                           lambda record: record["index"] < r["n"] and isinstance(
                               record.get("missed"), list) and set(record["missed"]) <= set(
                               REQUIREMENTS))
    failures, missing = [], dict.fromkeys(REQUIREMENTS, 0)
    for i in range(r["n"]):
        rs = random_scenario(s, r["seed"], i, fixed_gains=True)
        kept = journal.records.get(i) if journal else None
        if kept is None:
            kept = {"index": i, "missed": missed(performance(at_camera_rate(rs, spec), spec),
                                                 spec)}
            if journal:
                journal.append(kept)
        if kept["missed"]:
            failures.append(rs.name)
            for name in kept["missed"]:
                missing[name] += 1
    if journal:
        journal.close()
    share = 1.0 - len(failures) / r["n"]
    fails = {c: counts.get("fail", 0) + counts.get("error", 0)
             for c, counts in result.counts.items()}
    return {"counts": result.counts, "fails": fails, "performance_met": share,
            "performance_failures": failures, "performance_missed": missing,
            "met": all(v == 0 for v in fails.values()) and share >= r["share"]}


@dataclasses.dataclass
class RepairResult:
    """What a repair found: the best scenario, the proof obligations' verdicts (for the
    controller found, with its gains), the
    performance per experiment, the robustness (None if not reached), which requirements
    bind (empty: the spec is met), and the numeric verdicts of the best controller on the
    experiments (continuous mode, as ``pvs-verify check``)."""

    scenario: Scenario
    proof: list[Verdict]
    performance: dict[int, dict[str, Any]]
    violation: float
    candidates: int
    robustness: dict[str, Any] | None = None
    binding: list[str] = dataclasses.field(default_factory=list)
    verdicts: list[Verdict] = dataclasses.field(default_factory=list)
    #: {experiment: record of :func:`pvs_verify.numeric.c_closed_loop.reproduce`}, filled by
    #: :func:`write_outputs` (the C is part of the outputs).
    c_closed_loop: dict[int, dict[str, Any]] = dataclasses.field(default_factory=dict)
    #: The structure searched; where the spec named several, each one's outcome
    #: [(name, outcome)] (:func:`repair`).
    structure: str = ""
    structures: list[tuple[str, str]] = dataclasses.field(default_factory=list)

    @property
    def met(self) -> bool:
        return not self.binding


def repair(spec: dict[str, Any], scenario: Scenario | None = None,
           progress: Callable[[int, int, str], object] | None = None,
           workers: int | None = None, out_dir: str | os.PathLike[str] | None = None,
           resume: bool = False) -> RepairResult:
    """Search, prove and test a controller for ``spec``
    (:func:`pvs_verify.model.repair_spec.load_spec`); where the spec names several structures, each
    in turn (journaled in ``out_dir/<structure>/``): one that fails a proof obligation is rejected
    with the reason and not searched, and the result is the best of the others (:func:`_rank`),
    with every structure's outcome in ``RepairResult.structures``.

    Parameters
    ----------
    spec : dict
    scenario : Scenario, optional
        Its controller is the structure when ``structure.controller = "scenario"``; its other
        sections are the base of the search.
    progress : callable, optional
        ``progress(done, total, stage)``.
    workers : int, optional
        Local processes of the search and of the robustness sweep (default all cores).
    out_dir : str, optional
        Journal the work there as it is done (``search/``, ``robustness/``,
        ``performance/``), so that an interrupted repair keeps what it did.
    resume : bool
        Continue the repair journaled in ``out_dir`` (the same spec and base), running only
        what it has not done.

    Returns
    -------
    RepairResult
    """
    import os

    names = structures(spec)
    if len(names) > 1:
        return _best_structure(spec, names, scenario, progress, workers, out_dir, resume)
    spec = for_structure(spec)
    if resume and not (out_dir and os.path.exists(os.path.join(out_dir, "search",
                                                               "journal.jsonl"))):
        raise JournalError(f"no repair to resume in {out_dir}")
    base = structure_base(spec, scenario)
    unknown_gains(spec, base)
    stage = (lambda name: (lambda d, t: progress(d, t, name))) if progress else (lambda name: None)
    proof = obligations(base, spec)
    binding = [f"{v.id}: {v.status}: {v.summary}" for v in proof if v.status != "pass"]
    journal = open_journal(os.path.join(out_dir, "search") if out_dir else None,
                           {"kind": "pvs-verify repair search", "seed": spec["search"]["seed"],
                            "base": to_toml(base), "spec": spec}, resume, "repair",
                           _candidate_record)
    try:
        best, value, n = search_gains(base, spec, stage("search"), journal, workers)
    finally:
        if journal:
            journal.close()
    perf = experiments_performance(best, spec)
    for number, record in perf.items():
        if not record["met"]:
            binding.append(f"performance on experiment {number}: " + _why(record, spec))
    robustness = None
    if value == 0.0:
        robustness = confirm(best, spec, stage("robustness"), workers, out_dir, resume)
        for claim, k in robustness["fails"].items():
            if k:
                binding.append(f"robustness: {claim} fails on {k} of "
                               f"{spec['robustness']['n']} scenarios")
        if robustness["performance_met"] < spec["robustness"]["share"]:
            binding.append(f"robustness: the performance holds on "
                           f"{100 * robustness['performance_met']:.1f}% of the scenarios, "
                           f"below {100 * spec['robustness']['share']:g}% (missed: "
                           + ", ".join(f"{name} on {k}" for name, k in
                                       robustness["performance_missed"].items() if k) + ")")
    else:
        binding.append("robustness: not run, no candidate met the performance spec")
    from ..numeric.checker import check_scenario

    best = best.with_(name="repaired")
    # The obligations again, for the controller found: its own gains (s1, s2, ...) enter the
    # symbolic claims at their values, and the bound of v_xi is the one of its gains.
    final = obligations(best, spec)
    binding += [f"{v.id}: {v.status} with the gains found: {v.summary}" for v, first
                in zip(final, proof) if v.status != "pass" and first.status == "pass"]
    verdicts = []
    for number in spec["performance"]["experiments"]:
        verdicts += check_scenario(on_experiment(best, number))
    return RepairResult(best, final, perf, value, n, robustness, binding, verdicts,
                        structure=spec["structure"]["controller"])


def _rank(result):
    """Sort key of a structure's result, best first: the spec met; then the proof obligations
    passed; then the experiments met; then the family's performance share; then the
    violation on the experiments."""
    share = result.robustness["performance_met"] if result.robustness else -1.0
    return (not result.met, sum(v.status != "pass" for v in result.proof),
            result.violation > 0, -share, result.violation)


def _best_structure(spec, names, scenario, progress, workers, out_dir, resume):
    import os

    def searched(name):                       # one structure's repair, in its own folder
        folder = os.path.join(out_dir, name) if out_dir else None
        again = resume and bool(folder) and os.path.exists(
            os.path.join(folder, "search", "journal.jsonl"))
        return repair(for_structure(spec, name), scenario, progress, workers, folder, again)

    outcomes, results = [], []
    for name in names:                        # every structure's gains known before any work
        one = for_structure(spec, name)
        unknown_gains(one, structure_base(one, scenario))
    for name in names:
        one = for_structure(spec, name)
        proof = obligations(structure_base(one, scenario), one)
        failed = [f"{v.id} {v.status}" for v in proof if v.status != "pass"]
        if failed:
            outcomes.append((name, "rejected, not searched: " + ", ".join(failed)))
            continue
        result = searched(name)
        share = (f"performance on {100 * result.robustness['performance_met']:.1f}% of the "
                 "family" if result.robustness else "experiments not met")
        outcomes.append((name, ("spec met" if result.met else "spec NOT met") + f"; {share}"))
        results.append((name, result))
    if not results:                 # every one rejected: the first searched, to say how far
        results.append((names[0], searched(names[0])))
    name, best = min(results, key=lambda nr: _rank(nr[1]))
    best.structure = name
    best.structures = outcomes
    return best


def _why(record, spec):
    p = spec["performance"]
    parts = []
    if not record["in_view"]:
        parts.append(f"{record['message']} at t = {record['t_end']:.1f} s")
    if record["settle_error"] > p["error_px"]:
        parts.append(f"|xi~| up to {record['settle_error']:.1f} px after {p['settle_s']:g} s "
                     f"(spec {p['error_px']:g} px)")
    if record["max_v"] > p["max_v"]:
        parts.append(f"|v| up to {record['max_v']:.3f} m/s (spec {p['max_v']:g})")
    if record["max_omega"] > p["max_omega"]:
        parts.append(f"|omega| up to {record['max_omega']:.3f} rad/s (spec {p['max_omega']:g})")
    return "; ".join(parts)


def write_outputs(result: RepairResult, out_dir: str | os.PathLike[str],
                  spec: dict[str, Any]) -> dict[str, str]:
    """``repaired.toml`` (the best controller as a scenario that ``check`` and ``simulate``
    reproduce), the generated C in ``c/`` and its closed loop on each experiment reproduced in
    C (``c/experimentN/``; a closed loop that differs from the Python one binds), ``repair.json``
    (proof, performance, robustness, C, binding requirements) and the side-by-side figures;
    returns {kind: path}."""
    from pathlib import Path

    from ..numeric.c_closed_loop import reproduce_generated
    from ..compiled.codegen import generate
    from ..outputs.plots import comparison_figure

    spec = for_structure(spec, result.structure or None)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"toml": str(out / "repaired.toml"), "json": str(out / "repair.json")}
    write_text(paths["toml"], to_toml(result.scenario))
    paths.update({f"c_{k}": v for k, v in generate(str(out / "c"), result.scenario,
                                                     f"repair of {out_dir}").items()})
    for number in spec["performance"]["experiments"]:
        record = reproduce_generated(at_camera_rate(result.scenario, spec, number),
                                     out / "c" / f"experiment{number}",
                                     f"repair of {out_dir}, experiment {number}")
        result.c_closed_loop[number] = record
        if record["agree"] is False:
            result.binding.append(f"C: experiment {number}'s closed loop in C: "
                                  f"{record['message']}")
    doc = {"met": result.met, "structure": result.structure,
           "structures": [{"structure": n, "outcome": o} for n, o in result.structures],
           "binding": result.binding, "violation": result.violation,
           "candidates": result.candidates, "gains": result.scenario.controller.gains,
           "searched": searched_values(result.scenario, spec),
           "proof": [v.to_dict() for v in result.proof],
           "verdicts": [v.to_dict() for v in result.verdicts],
           "performance": {str(k): v for k, v in result.performance.items()},
           "robustness": result.robustness,
           "c_closed_loop": {str(k): v for k, v in result.c_closed_loop.items()}, "spec": spec}
    write_text(paths["json"], json.dumps(doc, indent=2, default=str) + "\n")
    paper = Scenario()                              # the paper's controller and gains
    for number in spec["performance"]["experiments"]:
        runs = {"the paper's controller": simulate(at_camera_rate(paper, spec, number),
                                                   compiled=True),
                "repaired": simulate(at_camera_rate(result.scenario, spec, number),
                                     compiled=True)}
        paths[f"figure_{number}"] = comparison_figure(
            runs, str(out / f"experiment{number}.png"),
            f"experiment {number} at {spec['performance']['camera_fps']:g} fps, "
            f"{spec['performance']['control_hz']:g} Hz control",
            spec["performance"])
    return paths

