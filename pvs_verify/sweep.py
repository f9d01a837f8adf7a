"""Random sweeps and falsification of the numeric verdicts over the scenario space.

A scenario is drawn from ``numpy.random.default_rng([seed, index])``, so the sweep is the same
whatever the order or the machine its scenarios run on; each worst case is written as a scenario
file that ``pvs-verify check --scenario`` reproduces exactly.
"""

import gc
import math
import os
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from .atomic import write_text
from .passivity import NUMERIC_IDS, check_scenario
from .progress import Progress
from .scenario import Scenario, ScenarioError, to_toml, validate_initial_geometry
from .verdict import STATUSES

__all__ = ["random_scenario", "run_sweep", "prepare", "SweepResult", "search", "SEARCH_SPACE"]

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
    if gain_scales is not None:
        gains = {k: float(v * g) for (k, v), g in zip(c.gains.items(), gain_scales)}
    if kc_scales is not None:
        Kc = tuple(float(k * g) for k, g in zip(c.Kc, kc_scales))
    return base.with_(name=name, target={"position": target, "velocity": velocity,
                                         "amplitude": float(amplitude), "period": float(period)},
                      controller={"gains": gains, "Kc": Kc})


def random_scenario(base, seed, index):
    """Scenario ``index`` of the sweep with ``seed``.

    Parameters
    ----------
    base : Scenario
    seed, index : int
        The draw comes from ``numpy.random.default_rng([seed, index])``: the same whatever the
        order or machine.

    Returns
    -------
    Scenario
        Named ``sweep-<seed>-<index>``, target in view at t = 0.
    """
    rng = np.random.default_rng([seed, index])
    u = {k: rng.uniform(*v) for k, v in SPACE.items() if k != "gain_scale"}
    lo, hi = SPACE["gain_scale"]
    scales = np.exp(rng.uniform(math.log(lo), math.log(hi), 8))
    kc_scales = np.exp(rng.uniform(math.log(lo), math.log(hi), 2))
    s = _scenario_from(base, f"sweep-{seed}-{index}", u["distance"], u["bearing"], u["speed"],
                       u["direction"], u["amplitude"], u["period"], scales, kc_scales)
    validate_initial_geometry(s)
    return s


def _check_one(args):
    base, seed, index, ids = args
    s = random_scenario(base, seed, index)
    try:
        verdicts = check_scenario(s, ids)
    except (RuntimeError, ValueError) as exc:        # a run that cannot be checked is recorded
        return s, [], f"{type(exc).__name__}: {exc}"
    return s, verdicts, None


@dataclass
class SweepResult:
    counts: dict
    worst: dict                 # id -> (margin, error_bound, status, Scenario)
    errors: list = field(default_factory=list)
    n: int = 0


def prepare(base):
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


def run_sweep(n, seed, base=None, ids=None, workers=None, dask_address=None, out_dir=None,
              progress=True):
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
        Write each claim's worst case there as ``worst_<id>.toml``.
    progress : True, None or callable
        True: the progress bar on a terminal; None: none; or ``progress(done, total)``.

    Returns
    -------
    SweepResult
        ``counts`` {id: {status: n}}, ``worst`` {id: (margin, bound, status, Scenario)},
        ``errors`` [(name, reason)].
    """
    base = base or Scenario()
    bar = Progress(unit="scenario") if progress is True else None
    progress = bar if bar is not None else progress
    tasks = [(base, seed, i, ids) for i in range(n)]
    if dask_address:
        from distributed import Client

        with Client(dask_address) as client:
            futures = client.map(_check_one, tasks, pure=False)
            results = client.gather(futures)
        if progress:
            progress(n, n)
    elif (workers or os.cpu_count() or 1) > 1 and n > 1:
        results = []
        workers = workers or os.cpu_count()
        prepare(base)                        # forked workers inherit what is built here
        with ProcessPoolExecutor(max_workers=workers) as pool:
            chunk = max(1, min(16, n // (8 * workers)))
            for i, r in enumerate(pool.map(_check_one, tasks, chunksize=chunk)):
                results.append(r)
                if progress:
                    progress(i + 1, n)
    else:
        results = []
        for i, task in enumerate(tasks):
            results.append(_check_one(task))
            if progress:
                progress(i + 1, n)
    wanted = list(ids) if ids else list(NUMERIC_IDS)
    counts = {i: {s: 0 for s in STATUSES} for i in wanted}
    worst, errors = {}, []
    for s, verdicts, err in results:
        if err:
            errors.append((s.name, err))
        for v in verdicts:
            counts[v.id][v.status] += 1
            if v.margin is not None and math.isfinite(v.margin) and (
                    v.id not in worst or v.margin < worst[v.id][0]):
                worst[v.id] = (v.margin, v.error_bound, v.status, s)
    if bar is not None:
        bar.done()
    result = SweepResult(counts, worst, errors, n)
    if out_dir:
        write_worst_cases(result, out_dir)
    return result


def write_worst_cases(result, out_dir):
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


def search(claim_id, base=None, seed=0, maxiter=5, popsize=6, out_dir=None):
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

    res = differential_evolution(objective, bounds, seed=seed, maxiter=maxiter, popsize=popsize,
                                 tol=0, polish=False, updating="immediate")
    best = scenario_of(res.x)
    if out_dir:
        os.makedirs(out_dir, exist_ok=True)
        write_text(os.path.join(out_dir, f"counterexample_{claim_id}.toml"), to_toml(best))
    return float(res.fun), best, seen["n"]
