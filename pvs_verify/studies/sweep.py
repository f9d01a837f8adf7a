"""Random sweeps and falsification of the numeric verdicts over the scenario space.

A scenario is drawn from ``numpy.random.default_rng([seed, index])``, so the sweep is the same
whatever the order or the machine its scenarios run on; each worst case is written as a scenario
file that ``pvs-verify check --scenario`` reproduces exactly. With an output folder every
finished scenario is journaled as it finishes (``journal.jsonl``), so an interrupted sweep
loses nothing and ``resume`` continues it.
"""

import gc
import math
import multiprocessing
import os
import signal
import sys
import threading
import tomllib
from collections.abc import Callable, Iterable, Mapping
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from types import FrameType
from typing import Any, NoReturn

import numpy as np
from numpy.typing import NDArray

from derivations.verdict import STATUSES
from ..runtime.atomic import write_text
from ..runtime.journal import JOURNAL, Journal, JournalError, is_number
from ..numeric.checker import NUMERIC_IDS, check_scenario
from ..runtime.processes import pool_options
from ..runtime.progress import Progress
from ..model.scenario import Scenario, ScenarioError, from_dict, to_toml, validate_initial_geometry

__all__ = ["random_scenario", "run_sweep", "prepare", "SweepResult", "SweepInterrupted",
           "check_index", "stop_on_sigterm", "stopping", "accepts",
                      "sweep_result",
           "resume_settings", "falsify",
           "finalize", "CERTIFY_SAMPLE",
           "SEARCH_SPACE"]

#: Ranges of the random scenarios (robot at the origin, heading along x).
SPACE = {"distance": (0.8, 2.5), "bearing": (-0.3, 0.3), "speed": (0.0, 0.15),
         "direction": (-0.6, 0.6), "amplitude": (0.0, 0.3), "period": (15.0, 40.0),
         "gain_scale": (0.5, 2.0)}


def _scenario_from(base, name, distance, bearing, speed, direction, amplitude, period,
                   gain_scales=None, kc_scales=None):
    """A scenario with the target at (distance, bearing) from the robot (bearing to the right
    positive, as phi), moving at ``speed`` along ``direction`` (world, rad)."""
    target = (distance * math.cos(bearing), -distance * math.sin(bearing))
    velocity = (speed * math.cos(direction), speed * math.sin(direction))
    c = base.controller
    gains = dict(c.gains)
    Kc = c.Kc
    if gain_scales is not None:               # one scale per gain, the user's own ones too
        gains = {k: float(v * g) for (k, v), g in zip(c.gains.items(), gain_scales,
                                                      strict=True)}
    if kc_scales is not None:
        Kc = tuple(float(k * g) for k, g in zip(c.Kc, kc_scales))
    return base.with_(name=name, target={"position": target, "velocity": velocity,
                                         "amplitude": float(amplitude), "period": float(period)},
                      controller={"gains": gains, "Kc": Kc})


def random_scenario(base: Scenario, seed: int, index: int, fixed_gains: bool = False) -> Scenario:
    """Scenario ``index`` of the sweep with ``seed``.

    Parameters
    ----------
    base : Scenario
    seed, index : int
        The draw comes from ``numpy.random.default_rng([seed, index])``: the same whatever the
        order or machine.
    fixed_gains : bool
        Keep the base's gains and Kc (the same poses and target paths are drawn; the gain
        scales drawn are not applied): a sweep of one controller, as the repair confirms.

    Returns
    -------
    Scenario
        Named ``sweep-<seed>-<index>``, target in view at t = 0.
    """
    rng = np.random.default_rng([seed, index])
    u = {k: rng.uniform(*v) for k, v in SPACE.items() if k != "gain_scale"}
    lo, hi = SPACE["gain_scale"]
    scales: NDArray[Any] | None = np.exp(rng.uniform(math.log(lo), math.log(hi), 8))
    kc_scales: NDArray[Any] | None = np.exp(rng.uniform(math.log(lo), math.log(hi), 2))
    # A user's own gains (declared after the paper's eight) drawn last, so that the paper's
    # draws are the same with or without them.
    own = len(base.controller.gains) - 8
    if own > 0:
        scales = np.concatenate([scales, np.exp(rng.uniform(math.log(lo), math.log(hi), own))])
    if fixed_gains:
        scales = kc_scales = None
    s = _scenario_from(base, f"sweep-{seed}-{index}", u["distance"], u["bearing"], u["speed"],
                       u["direction"], u["amplitude"], u["period"], scales, kc_scales)
    validate_initial_geometry(s)
    return s


def check_index(base: Scenario, seed: int, index: int, ids: Iterable[str] | None = None,
                fixed_gains: bool = False) -> dict[str, Any]:
    """Scenario ``index`` of the sweep checked: a journal record ``{"index", "verdicts",
    "error"}``, each verdict as [id, status, margin, error_bound]. A scenario that cannot be
    checked is recorded with the reason, never dropped."""
    s = random_scenario(base, seed, index, fixed_gains)
    try:
        # Grid minima with the hidden dip in the bound, no certification, no details (a record
        # keeps none): the worst cases and a sample of the fails are checked in full at the end
        # (finalize).
        verdicts = check_scenario(s, ids, certify=False, dense=False, details=False)
    except (RuntimeError, ValueError) as exc:
        return {"index": index, "verdicts": [], "error": f"{s.name}: {type(exc).__name__}: {exc}"}
    return {"index": index, "error": None,
            "verdicts": [[v.id, v.status, v.margin, v.error_bound] for v in verdicts]}


def _check_chunk(args):
    base, seed, indices, ids, fixed_gains = args
    return [check_index(base, seed, i, ids, fixed_gains) for i in indices]


@dataclass
class SweepResult:
    counts: dict[str, dict[str, int]]
    # id -> (margin, error_bound, status, Scenario)
    worst: dict[str, tuple[float | None, float | None, str, Scenario]]
    errors: list[tuple[str, str]] = field(default_factory=list)
    n: int = 0
    # id -> (confirmed, checked, fails)
    certified: dict[str, tuple[int, int, int]] = field(default_factory=dict)
    # id -> index of the worst scenario
    worst_index: dict[str, int] = field(default_factory=dict)


#: Fails of each claim certified by an independent run, besides its worst case.
CERTIFY_SAMPLE = 20


def prepare(base: Scenario) -> None:
    """Check ``base`` once in this process: builds the closed loops, their compiled integrators
    and every cached Function and import the checker uses, so that forked workers start ready.
    What it built lives as long as the process (some 180,000 objects, most of them the sympy
    derivations): ``gc.freeze`` keeps the collector from scanning them again in every full
    collection (measured: 0.66 -> 0.05 ms of collection per scenario)."""
    try:
        check_scenario(base)
    except (RuntimeError, ValueError):
        pass                              # the sweep reports its own scenarios' errors
    gc.freeze()


class SweepInterrupted(Exception):
    """SIGINT or SIGTERM stopped the sweep; ``done`` of ``n`` scenarios are in the journal."""

    def __init__(self, done: int, n: int, journal: str | None) -> None:
        super().__init__(f"{done} of {n} scenarios done")
        self.done, self.n, self.journal = done, n, journal


def _meta(n, seed, base, ids, fixed_gains=False):
    return {"kind": "pvs-verify sweep", "n": n, "seed": seed,
            "ids": None if ids is None else list(ids), "base": to_toml(base),
            **({"fixed_gains": True} if fixed_gains else {})}


def accepts(n: int, ids: Iterable[str] | None = None) -> Callable[[dict[str, Any]], bool]:
    """Whether a journal record is one of a sweep of ``n`` scenarios checking ``ids`` (default
    all numeric claims): its index in range, its error a reason or None, each verdict
    [id, status, margin, bound] of a claim checked."""
    wanted = set(ids or NUMERIC_IDS)

    def number(x):
        return x is None or is_number(x)

    def accept(record):
        verdicts = record.get("verdicts")
        return (record["index"] < n and isinstance(verdicts, list)
                and (record.get("error") is None or isinstance(record["error"], str))
                and "error" in record
                and all(isinstance(v, list) and len(v) == 4 and v[0] in wanted
                        and v[1] in STATUSES and number(v[2]) and number(v[3])
                        for v in verdicts))
    return accept


def resume_settings(out_dir: str | os.PathLike[str]
                    ) -> tuple[int, int, Scenario, list[str] | None]:
    """(n, seed, base Scenario, ids) of the sweep journaled in ``out_dir``."""
    if not os.path.exists(os.path.join(out_dir, JOURNAL)):
        raise JournalError(f"no sweep to resume in {out_dir} (no {JOURNAL})")
    meta = Journal.read_meta(out_dir)
    if meta.get("kind") != "pvs-verify sweep" or not {"n", "seed", "ids", "base"} <= set(meta):
        raise JournalError(f"{os.path.join(out_dir, JOURNAL)} is not a sweep journal")
    if meta.get("fixed_gains"):
        raise JournalError(f"{os.path.join(out_dir, JOURNAL)} is a repair's confirmation sweep "
                           "(its gains fixed): continue it with pvs-verify repair --resume")
    try:
        base = from_dict(tomllib.loads(meta["base"]))
    except (tomllib.TOMLDecodeError, ScenarioError, TypeError) as exc:
        raise JournalError(f"{os.path.join(out_dir, JOURNAL)}: its base scenario cannot be "
                           f"read ({exc})") from None
    return meta["n"], meta["seed"], base, meta["ids"]


def run_sweep(n: int, seed: int, base: Scenario | None = None, ids: Iterable[str] | None = None,
              workers: int | None = None, dask_address: str | None = None,
              out_dir: str | os.PathLike[str] | None = None,
              progress: bool | Callable[[int, int], object] | None = True, resume: bool = False,
              fixed_gains: bool = False) -> SweepResult:
    """Check ``n`` random scenarios; count statuses per claim and keep the worst margins.

    Parameters
    ----------
    n : int
        Number of scenarios (:func:`random_scenario` ``(base, seed, i)``, i < n).
    seed : int
    base : Scenario, optional
        Gains, variant and duration of every scenario (default: the paper's).
    ids : iterable of str, optional
        Numeric claim ids; default all.
    workers : int, optional
        Local processes (default: all cores).
    dask_address : str, optional
        A Dask scheduler to run on instead.
    out_dir : str, optional
        Journal every finished scenario in ``out_dir/journal.jsonl`` as it finishes, and write
        each claim's worst case there as ``worst_<id>.toml``.
    progress : True, None or callable
        True: the progress bar on a terminal; None: none; or ``progress(done, total)``.
    resume : bool
        Continue the sweep journaled in ``out_dir`` (same n, seed, base and ids), checking only
        the scenarios it has not finished.
    fixed_gains : bool
        Every scenario keeps the base's gains (:func:`random_scenario`): a sweep of one
        controller over poses and target paths.

    Returns
    -------
    SweepResult
        ``counts`` {id: {status: n}}, ``worst`` {id: (margin, bound, status, Scenario)},
        ``errors`` [(name, reason)]; the same for a resumed sweep as for one run through.

    Raises
    ------
    SweepInterrupted
        On SIGINT or SIGTERM: the workers are stopped, the finished scenarios are in the
        journal.
    """
    base = base or Scenario()
    meta = _meta(n, seed, base, ids, fixed_gains)
    journal = None
    if out_dir and resume:
        journal = Journal.read(out_dir, accepts(n, ids))
        if (journal.meta["n"], journal.meta["seed"], journal.meta["ids"], journal.meta["base"],
                journal.meta.get("fixed_gains", False)) != (n, seed, meta["ids"], meta["base"],
                                                            fixed_gains):
            raise JournalError(f"{journal.path} holds another sweep")
    elif out_dir:
        journal = Journal.start(out_dir, meta)
    records = dict(journal.records) if journal else {}
    todo = [i for i in range(n) if i not in records]
    bar = Progress(unit="scenario") if progress is True else None
    progress = bar if bar is not None else progress

    def finished(record):
        records[record["index"]] = record
        if journal:
            journal.append(record)
        if progress:
            progress(len(records), n)

    previous = signal.getsignal(signal.SIGTERM)
    in_main = threading.current_thread() is threading.main_thread()
    if in_main:
        signal.signal(signal.SIGTERM, stop_on_sigterm)
    try:
        _run(todo, base, seed, ids, workers, dask_address, finished, fixed_gains)
    except KeyboardInterrupt:
        raise SweepInterrupted(len(records), n, journal.path if journal else None) from None
    finally:
        if in_main:
            signal.signal(signal.SIGTERM, previous)
        if journal:
            journal.close()
        if bar is not None:
            bar.done()
    result = sweep_result(records, n, seed, base, ids, fixed_gains)
    finalize(result, records, base, seed, fixed_gains=fixed_gains)
    if out_dir:
        write_worst_cases(result, out_dir)
    return result


def finalize(result: SweepResult, records: Mapping[int, dict[str, Any]], base: Scenario,
             seed: int, sample: int = CERTIFY_SAMPLE, fixed_gains: bool = False) -> None:
    """Check each claim's worst case and a seeded sample of up to ``sample`` of its other fails
    in full: the minimum between grid points and the certification of a fail by an
    independent run (``checker.check_scenario``). Their statuses replace the sweep's (a fail
    not confirmed is counted ``inconclusive``), the worst cases carry the full margins, and
    ``result.certified`` holds (confirmed, checked, fails) per claim."""
    for claim, counts in result.counts.items():
        status_of = {index: status for index, record in records.items()
                     for cid, status, _, _ in record["verdicts"] if cid == claim}
        fails = sorted(index for index, status in status_of.items() if status == "fail")
        chosen = set()
        if fails:
            rng = np.random.default_rng([seed, len(fails), CERTIFY_SAMPLE])
            chosen = set(rng.choice(fails, size=min(sample, len(fails)),
                                    replace=False).tolist())
        worst = result.worst.get(claim)
        worst_index = result.worst_index.get(claim)
        if worst_index is not None and status_of.get(worst_index) == "fail":
            chosen.add(worst_index)
        confirmed = 0
        for index in sorted(chosen | ({worst_index} if worst_index is not None else set())):
            (v,) = check_scenario(random_scenario(base, seed, index, fixed_gains), [claim])
            counts[status_of[index]] -= 1
            counts[v.status] += 1
            confirmed += index in chosen and v.status == "fail"
            if index == worst_index and worst is not None:
                result.worst[claim] = (v.margin, v.error_bound, v.status, worst[3])
        if chosen:
            result.certified[claim] = (confirmed, len(chosen), len(fails))


#: Set once a stop was asked for (:func:`stop_on_sigterm`): an exception raised while the
#: work unwinds (a C extension may turn the interruption into another one) is that stop.
stopping = threading.Event()


def stop_on_sigterm(signum: int, frame: FrameType | None) -> NoReturn:
    """A SIGTERM (or SIGINT) handler that stops long work as Ctrl-C does (KeyboardInterrupt),
    so that what is journaled is kept and the command says so; it sets :data:`stopping`."""
    stopping.set()
    raise KeyboardInterrupt


def _run(todo, base, seed, ids, workers, dask_address, finished, fixed_gains=False):
    """Check the scenarios ``todo``, calling ``finished(record)`` as each one is done."""
    if not todo:
        return
    if dask_address:
        from distributed import Client, as_completed

        with Client(dask_address) as client:
            futures = client.map(check_index, [base] * len(todo), [seed] * len(todo), todo,
                                 [ids] * len(todo), [fixed_gains] * len(todo), pure=False)
            try:
                for future in as_completed(futures):
                    finished(future.result())
            finally:
                client.cancel(futures)
        return
    workers = workers or os.cpu_count() or 1
    if workers == 1 or len(todo) == 1:
        for i in todo:
            finished(check_index(base, seed, i, ids, fixed_gains))
        return
    prepare(base)                        # forked workers inherit what is built here
    size = max(1, min(16, len(todo) // (8 * workers)))
    lost = _local([todo[k:k + size] for k in range(0, len(todo), size)], base, seed, ids,
                  workers, finished, fixed_gains)
    # A worker died (killed, out of memory, a crash in C) and took the pool down: the scenarios
    # not finished are checked again in order on one worker, so that the one running when it
    # dies again is known; it is recorded as an error, never dropped and never a pass.
    singles = [i for chunk in lost for i in chunk]
    if singles:
        sys.stderr.write(f"pvs-verify: warning: a worker process died; the {len(singles)} "
                         "scenarios not finished are checked again one at a time (one whose "
                         "worker dies again is an error)\n")
    while singles:
        lost = _local([[i] for i in singles], base, seed, ids, 1, finished, fixed_gains)
        if not lost:
            return
        culprit = lost[0][0]
        finished({"index": culprit, "verdicts": [],
                  "error": f"sweep-{seed}-{culprit}: the worker process checking it died, "
                           "also when checked again alone"})
        singles = [chunk[0] for chunk in lost[1:]]


def _local(chunks, base, seed, ids, workers, finished, fixed_gains=False):
    """Check ``chunks`` (lists of indices) on a pool of forked workers; returns the chunks lost
    because a worker died (the pool breaks and every unfinished chunk is given back)."""
    lost = []
    context = multiprocessing.get_context("fork")
    with ProcessPoolExecutor(workers, mp_context=context, **pool_options()) as pool:
        futures = {pool.submit(_check_chunk, (base, seed, chunk, ids, fixed_gains)): chunk
                   for chunk in chunks}
        try:
            for future in as_completed(futures):
                try:
                    records = future.result()
                except BrokenProcessPool:
                    lost.append(futures[future])
                    continue
                for record in records:
                    finished(record)
        except BaseException:
            for child in multiprocessing.active_children():
                child.terminate()        # stop the workers at once, finished work is kept
            pool.shutdown(wait=False, cancel_futures=True)
            raise
    return sorted(lost)


def sweep_result(records: Mapping[int, dict[str, Any]], n: int, seed: int, base: Scenario,
                 ids: Iterable[str] | None = None, fixed_gains: bool = False) -> SweepResult:
    """The :class:`SweepResult` of journal records, in index order (the worst case of a claim
    is the first scenario with its lowest margin, whatever the order they finished in)."""
    wanted = list(ids) if ids else list(NUMERIC_IDS)
    counts = {i: {s: 0 for s in STATUSES} for i in wanted}
    lowest: dict[str, tuple[Any, Any, str, int]] = {}
    errors = []
    for index in sorted(records):
        record = records[index]
        if record["error"]:
            errors.append((f"sweep-{seed}-{index}", record["error"]))
            checked = {claim for claim, *_ in record["verdicts"]}
            for claim in wanted:              # not checked: an error for each claim it had
                if claim not in checked:
                    counts[claim]["error"] += 1
        for claim, status, margin, bound in record["verdicts"]:
            counts[claim][status] += 1
            if margin is not None and math.isfinite(margin) and (
                    claim not in lowest or margin < lowest[claim][0]):
                lowest[claim] = (margin, bound, status, index)
    indices = {claim: index for claim, (_, _, _, index) in lowest.items()}
    worst = {claim: (m, b, st, random_scenario(base, seed, index, fixed_gains))
             for claim, (m, b, st, index) in lowest.items()}
    return SweepResult(counts, worst, errors, n, worst_index=indices)


def write_worst_cases(result: SweepResult, out_dir: str | os.PathLike[str]) -> dict[str, str]:
    """One scenario file per id, ``worst_<id>.toml``; returns the paths."""
    os.makedirs(out_dir, exist_ok=True)
    paths = {}
    for claim_id, (_, _, _, s) in result.worst.items():
        path = os.path.join(out_dir, f"worst_{claim_id}.toml")
        write_text(path, to_toml(s))
        paths[claim_id] = path
    return paths


# --------------------------------------------------------------------------- falsification

#: Continuous parameters the search moves (the gains stay the base's).
SEARCH_SPACE = ("distance", "bearing", "speed", "direction", "amplitude", "period")


def falsify(claim_id: str, base: Scenario | None = None, seed: int = 0, maxiter: int = 5,
            popsize: int = 6, out_dir: str | os.PathLike[str] | None = None
            ) -> tuple[float, Scenario, int]:

    """Minimise one claim's margin over :data:`SEARCH_SPACE` by differential evolution.

    Parameters
    ----------
    claim_id : str
        A numeric claim id.
    base : Scenario, optional
    seed : int
    maxiter, popsize : int
        Of scipy's ``differential_evolution``.
    out_dir : str, optional
        Write the best scenario there as ``counterexample_<id>.toml``.

    Returns
    -------
    (float, Scenario, int)
        The lowest margin, its scenario, and the number of scenarios checked.
    """
    from scipy.optimize import differential_evolution

    base = base or Scenario()
    bounds = [SPACE[k] for k in SEARCH_SPACE]
    seen = {"n": 0}

    def scenario_of(x):
        return _scenario_from(base, f"search-{claim_id}", *x)

    def objective(x):
        seen["n"] += 1
        try:
            s = scenario_of(x)
            validate_initial_geometry(s)
            v = check_scenario(s, [claim_id])[0]
        except (ScenarioError, RuntimeError, ValueError):
            return 1e6
        return v.margin if v.margin is not None and math.isfinite(v.margin) else 1e6

    # scipy takes a sequence of (min, max) pairs; scipy-stubs types only (lower, upper) and
    # Bounds.
    res = differential_evolution(objective, bounds,  # type: ignore[arg-type]
                                 seed=seed, maxiter=maxiter, popsize=popsize,
                                 tol=0, polish=False, updating="immediate")
    best = scenario_of(res.x)
    if out_dir:
        os.makedirs(out_dir, exist_ok=True)
        write_text(os.path.join(out_dir, f"counterexample_{claim_id}.toml"), to_toml(best))
    return float(res.fun), best, seen["n"]
