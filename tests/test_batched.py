"""The batched check (many scenarios per compiled call) against the check of one scenario at a
time: the same runs, the same verdicts; and a comparison that fails on a perturbed result."""

import math
from dataclasses import replace

import numpy as np
import pytest

from pvs_verify.compiled import integrators
from pvs_verify.model.closed_loop import build_loop
from pvs_verify.model.numeric_claims import SETTINGS
from pvs_verify.model.scenario import Scenario
from pvs_verify.numeric import checker
from pvs_verify.numeric.checker import check_batch, check_scenario, run_checks
from pvs_verify.numeric.simulation import BatchResults, simulate_batch
from pvs_verify.studies.sweep import SweepPlan, random_scenario

BASE = Scenario()
SWEEP = {"certify": False, "dense": False, "details": False}     # what a sweep's workers ask
#: Margins agree to this relative difference, or within their error bound.
RELATIVE = 1e-12


def disagreements(single, batched):
    """Where two lists of verdicts of the same claims differ: a claim missing or out of
    order, a status, or a margin more than RELATIVE apart and outside its error bound."""
    out = []
    if len(single) != len(batched):
        return [f"{len(single)} verdicts against {len(batched)}"]
    for a, b in zip(single, batched):
        where = f"{a.scenario} {a.id}"
        if (a.id, a.scenario) != (b.id, b.scenario):
            out.append(f"{where}: against {b.scenario} {b.id}")
        elif a.status != b.status:
            out.append(f"{where}: status {a.status} against {b.status}")
        elif not _margins_agree(a.margin, b.margin, a.error_bound):
            out.append(f"{where}: margin {a.margin!r} against {b.margin!r} "
                       f"(bound {a.error_bound!r})")
    return out


def _margins_agree(x, y, bound):
    if x is None or y is None or not (math.isfinite(x) and math.isfinite(y)):
        return x == y or (x is not None and y is not None and math.isnan(x) and math.isnan(y))
    return abs(x - y) <= RELATIVE * max(abs(x), abs(y)) or abs(x - y) <= bound


def _batched(scenarios, **options):
    out = []
    for start in range(0, len(scenarios), checker.BATCH):
        for verdicts in check_batch(scenarios[start:start + checker.BATCH], **options):
            out.extend(verdicts)
    return out


@pytest.fixture(scope="module")
def sweep_scenarios():
    return [random_scenario(BASE, 3, i) for i in range(200)]


@pytest.fixture(scope="module")
def both_paths(sweep_scenarios):
    single = [v for s in sweep_scenarios for v in check_scenario(s, **SWEEP)]
    return single, _batched(sweep_scenarios, **SWEEP)


@pytest.fixture(scope="module")
def mixed_lengths(sweep_scenarios):
    """How many of the batched check's arrays held runs that stopped early beside runs that
    reached the end (a short run padded after its last grid point)."""
    real, seen = BatchResults.stacked, []

    def spying(self, which, width, *rest):
        seen.append(len({len(self[j].t) for j in which}) > 1)
        return real(self, which, width, *rest)

    BatchResults.stacked = spying
    try:
        _batched(sweep_scenarios[:checker.BATCH], **SWEEP)
    finally:
        BatchResults.stacked = real
    return sum(seen)


def test_the_batched_check_gives_every_verdict_of_the_check_of_one_scenario(both_paths,
                                                                          mixed_lengths):
    single, batched = both_paths
    # Runs of different lengths are checked in one array (padded), not apart.
    assert mixed_lengths > 0
    assert disagreements(single, batched) == []
    # Not vacuous: every status a sweep sees, runs that stopped early among them, and finite
    # margins throughout.
    statuses = {v.status for v in single}
    assert {"pass", "fail", "inconclusive"} <= statuses
    assert any("the run stopped" in v.summary for v in single)
    assert sum(math.isfinite(v.margin) for v in single) > 0.9 * len(single)
    # The same numbers, not only within the tolerance: the same runs and the same arithmetic.
    assert [v.margin for v in single] == [v.margin for v in batched]
    assert single == batched


def test_the_records_of_the_batched_check_are_the_numbers_of_its_verdicts(both_paths,
                                                                         sweep_scenarios,
                                                                         monkeypatch):
    # What a sweep records (records=True: no text) is each verdict's id, status, margin and
    # bound, bit for bit, decided by the same ladder.
    single, _ = both_paths

    def numbers(verdicts):
        return [(v.id, v.status, v.margin, v.error_bound) for v in verdicts]

    records = _batched(sweep_scenarios, **SWEEP, records=True)
    assert numbers(records) == numbers(single)
    outcomes = [o for o in records if isinstance(o, checker.Outcome)]
    assert len(outcomes) > 0.9 * len(records)
    assert {o.status for o in outcomes} >= {"pass", "fail", "inconclusive"}
    assert {o.id for o in outcomes} == set(checker.NUMERIC_IDS)
    # Not vacuous: a ladder that passes what fails is caught, on the claims of their own
    # rules too.
    real = checker._rung

    def lenient(margin, bound, run, stopped_fails=False):
        status, rung = real(margin, bound, run, stopped_fails)
        return ("pass", "passed") if status == "fail" else (status, rung)

    monkeypatch.setattr(checker, "_rung", lenient)
    wrong = _batched(sweep_scenarios[:checker.BATCH], **SWEEP, records=True)
    differ = {a[0] for a, b in zip(numbers(single), numbers(wrong)) if a != b}
    assert {"ineq.22", "conv.error"} <= differ
    with pytest.raises(ValueError, match="certify=False"):
        check_batch(sweep_scenarios[:2], records=True)


@pytest.mark.parametrize("ids", [["l2.gain"], ["ineq.54"], ["ineq.22", "conv.error"],
                                 ["ineq.53", "l2.gain"], ["ineq.53"]])
def test_records_of_some_claims_read_lambda_only_where_one_of_them_does(sweep_scenarios, ids,
                                                                       monkeypatch):
    """A sweep of some claims records what the check of one scenario gives for them, the
    running infimum of lambda_min(M) computed only for the settings whose claims read it
    (l2.gain's own rule among them)."""
    scenarios = sweep_scenarios[:24]
    single = [(v.id, v.status, v.margin, v.error_bound)
              for s in scenarios for v in check_scenario(s, ids, **SWEEP)]
    real, asked = BatchResults.stacked, []

    def spying(self, which, width, running_lambda=True):
        asked.append(running_lambda)
        return real(self, which, width, running_lambda)

    monkeypatch.setattr(BatchResults, "stacked", spying)
    records = [(o.id, o.status, o.margin, o.error_bound)
               for start in range(0, len(scenarios), 8)
               for verdicts in check_batch(scenarios[start:start + 8], ids, **SWEEP,
                                           records=True) for o in verdicts]
    assert records == single
    reads = any(i in ("l2.gain", "ineq.54") for i in ids)
    assert set(asked) == {reads}


def test_a_perturbed_batched_result_is_caught(both_paths, monkeypatch):
    single, batched = both_paths
    k = next(i for i, v in enumerate(batched) if v.status == "pass")
    v = batched[k]
    wrong_status = [*batched[:k], replace(v, status="fail"), *batched[k + 1:]]
    assert disagreements(single, wrong_status) == [f"{v.scenario} {v.id}: status pass against "
                                                   "fail"]
    shifted = replace(v, margin=v.margin + max(abs(v.margin) * 1e-9, 2 * v.error_bound))
    assert len(disagreements(single, [*batched[:k], shifted, *batched[k + 1:]])) == 1
    within = replace(v, margin=v.margin * (1 + RELATIVE / 2))
    assert disagreements(single, [*batched[:k], within, *batched[k + 1:]]) == []
    # A fault in the batched runs themselves: the integrals of every third run 1 % off.
    original = integrators.integrate_batch

    def perturbed(*args, **kwargs):
        runs = original(*args, **kwargs)
        runs.rows[::3, :, -7:] *= 1.01
        return runs

    monkeypatch.setattr(integrators, "integrate_batch", perturbed)
    n = 8
    wrong = _batched([random_scenario(BASE, 3, i) for i in range(n)], **SWEEP)
    per_scenario = len(single) // 200
    found = disagreements(single[:n * per_scenario], wrong)
    assert len(found) >= 3, found


def test_the_full_check_of_many_scenarios_is_the_same(monkeypatch):
    """Minima between grid points, certified fails, details, and other integrators (cvodes
    runs alone) in one batch."""
    short = BASE.with_(duration=10.0)
    scenarios = [random_scenario(short, 5, i) for i in range(5)]
    scenarios += [random_scenario(short, 6, 0).with_(simulation={"integrator": "dop853"}),
                  random_scenario(short, 6, 1).with_(simulation={"integrator": "cvodes"})]
    single = [v for s in scenarios for v in check_scenario(s)]
    batched = run_checks(scenarios)
    assert disagreements(single, batched) == []
    assert single == batched
    assert any("certified" in v.detail for v in single)
    assert any("between grid points" in v.detail.get("minimum", "") for v in single)


def test_batched_runs_are_the_runs_of_one_scenario():
    for setting in SETTINGS.values():
        loops = [build_loop(random_scenario(BASE, 3, i).with_(**setting.overrides))
                 for i in range(4)]
        loops[1] = loops[1].tightened(100)
        lib = integrators.library(loops[0].structure, integrators.METHODS[0])
        runs = integrators.integrate_batch([lp.x0 for lp in loops], [lp.p for lp in loops],
                                           loops[0].grid, [lp.rtol for lp in loops],
                                           [lp.atol for lp in loops], lib)
        for j, loop in enumerate(loops):
            rows, status, stats = integrators.integrate(loop, lib.method, lib=lib)
            assert (rows.shape, status, stats) == (runs.run(j)[0].shape, *runs.run(j)[1:])
            assert np.array_equal(rows, runs.run(j)[0])
            alone = integrators.geometry(loop, loop.grid[:len(rows)], rows, lib=lib)
            together = runs.signals(j, lib)
            assert all(np.array_equal(alone[name], together[name]) for name in alone)
        xi = np.array([[10.0, 60.0], [-40.0, 80.0]])
        each = integrators.gain_matrices_at(lib, xi, [loops[0].parts["xi_d"]] * 2,
                                            [loops[0].parts["gains"], loops[2].parts["gains"]])
        assert np.array_equal(each[0], integrators.gain_matrices(loops[0], xi[:1])[0])
        assert np.array_equal(each[1], integrators.gain_matrices(loops[2], xi[1:])[0])
        assert not np.array_equal(each[1], integrators.gain_matrices(loops[0], xi[1:])[0])


def test_stacked_runs_are_each_runs_own_numbers_nan_after_its_end():
    """The integrals and lambda_min(M) of many runs as arrays, read from the compiled call's
    arrays (consecutive runs, or any) or copied run by run (runs of two calls): each row the
    run's own numbers up to its last grid point, NaN after it."""
    scenarios = [random_scenario(BASE, 3, i) for i in range(12)]
    loops = [build_loop(s) for s in scenarios]
    dop = [build_loop(s.with_(simulation={"integrator": "dop853"})) for s in scenarios[:2]]
    runs = simulate_batch(loops + dop)
    lengths = [len(r.t) for r in runs]
    assert len(set(lengths)) > 1                        # some runs stopped early
    width = max(lengths)

    def expected(j):
        q = np.full((len(checker.INTEGRAL_NAMES), width), np.nan)
        lam = np.full(width, np.nan)
        n = lengths[j]
        q[:, :n] = [runs[j].integrals[name] for name in checker.INTEGRAL_NAMES]
        lam[:n] = np.minimum.accumulate(checker.lambda_min_M(runs[j]))
        return q, lam

    for which in ([0, 1, 2, 3], [5, 2, 9], list(range(12)), [3, 12, 13], [12]):
        q, lam = runs.stacked(which, width)
        for r, j in enumerate(which):
            want_q, want_lam = expected(j)
            got_q = np.array([q[name][r] for name in checker.INTEGRAL_NAMES])
            assert np.array_equal(got_q, want_q, equal_nan=True), (which, j)
            assert np.array_equal(lam[r], want_lam, equal_nan=True), (which, j)
    # Without the infimum: the same integrals, and None for it.
    for which in ([0, 1, 2, 3], [3, 12, 13]):
        q, lam = runs.stacked(which, width)
        q_alone, none = runs.stacked(which, width, running_lambda=False)
        assert none is None
        assert all(np.array_equal(q[k], q_alone[k], equal_nan=True) for k in q)
    # A mapping of the seven names only, as Integrals is.
    q, _ = runs.stacked([0, 1], width)
    assert "lambda_M" not in q and q.get("lambda_M") is None and list(q) == list(
        checker.INTEGRAL_NAMES)
    # Not vacuous: a row that is another run's is caught.
    assert not np.array_equal(q["supply"][0], expected(1)[0][0], equal_nan=True)


def test_a_sweeps_batched_records_are_its_records_of_one_scenario_at_a_time(monkeypatch):
    plan = SweepPlan(40, 3, BASE, ("ineq.22", "ineq.53", "l2.gain"))
    batched = plan.check_all(list(range(20, 40)))
    monkeypatch.setattr(checker, "BATCH", 1)
    assert plan.check_all(list(range(20, 40))) == batched
    assert [r["index"] for r in batched] == list(range(20, 40))


def test_a_stop_keeps_the_batches_done_and_resume_finishes_the_sweep(tmp_path, monkeypatch):
    from pvs_verify.runtime.journal import Journal
    from pvs_verify.runtime.stopping import Stopped
    from pvs_verify.studies import sweep

    base, ids = BASE.with_(duration=2.0), ["ineq.22"]
    real, calls = sweep.check_batch, {"n": 0}

    def interrupting(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 2:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(sweep, "check_batch", interrupting)
    n = 2 * checker.BATCH + 3
    with pytest.raises(Stopped) as info:
        sweep.run_sweep(n, 4, base, ids, workers=1, out_dir=tmp_path, progress=None)
    assert (info.value.done, info.value.n) == (checker.BATCH, n)       # the first batch kept
    kept = Journal.read(tmp_path)
    assert sorted(kept.records) == list(range(checker.BATCH))
    kept.close()
    monkeypatch.setattr(sweep, "check_batch", real)
    resumed = sweep.run_sweep(n, 4, base, ids, workers=1, out_dir=tmp_path, progress=None,
                              resume=True)
    whole = sweep.run_sweep(n, 4, base, ids, workers=1, progress=None)
    assert resumed.counts == whole.counts and sum(whole.counts["ineq.22"].values()) == n
    assert {k: v.margin for k, v in resumed.worst.items()} == {
        k: v.margin for k, v in whole.worst.items()}


def _benchmark(name="bench_sweep"):
    """benchmarks/NAME.py as a module (the benchmarks are scripts beside the package)."""
    import importlib
    import sys
    from pathlib import Path
    folder = str(Path(__file__).resolve().parents[1] / "benchmarks")
    if folder not in sys.path:
        sys.path.insert(0, folder)
    return importlib.import_module(name)


def test_the_sweep_benchmarks_stage_budget_splits_a_batched_check_and_puts_it_back():
    bench = _benchmark()
    plan = SweepPlan(12, 3, BASE)
    kept = [(module, name, getattr(module, name)) for module, name, _ in bench.STAGES]
    rules = dict(checker._OWN_OUTCOMES)
    budget = bench.stage_budget(plan, list(range(8, 12)), 2)
    # Every stage ran and was timed, beside the compiled calls and the rest.
    assert set(budget) == {what for *_, what in bench.STAGES} | {
        "compiled calls", "the rest"} | {f"the outcomes of {cid} (its own rule)" for cid in rules}
    assert all(value >= 0 for what, value in budget.items() if what != "the rest")
    assert budget["compiled calls"] > budget["building the closed loops"] > 0
    # Everything it wrapped is the original again, the checker's batch size too.
    assert all(getattr(module, name) is fn for module, name, fn in kept)
    assert checker._OWN_OUTCOMES == rules and checker.BATCH == bench.PATHS["batched"]
    # Without stages: the compiled share alone, the total and the compiled time per scenario.
    total, compiled = bench.compiled_time(plan, list(range(8, 12)), 2)
    assert total > compiled > 0
    lines = bench.budget_lines(budget)
    assert "for 15 %, at most" in lines[0] and len(lines) == len(budget)


@pytest.mark.skipif(not integrators.available(), reason="no C compiler for the C pass")
def test_the_fused_margins_benchmark_agrees_with_numpy_and_reports_any_difference(tmp_path):
    # bench_fused_margins times a C pass of the grid stage's margins beside numpy's: on real
    # batches every output is numpy's bit for bit, and a difference of one ulp in any output,
    # or one NaN flag, is counted (its figures are then not written).
    bench = _benchmark("bench_fused_margins")
    fn = bench.build(tmp_path)
    plan = SweepPlan(4, 3, BASE)
    kept, seen = checker._grid_stage, []

    def keeping(ours, fine, coarse):
        seen.append((ours, fine, coarse))
        return bench.differences(ours, fine, coarse)

    us, compared, bad = bench.measure(fn, plan, list(range(4)), keeping)
    assert checker._grid_stage is kept and compared == 3 and bad == 0
    assert set(us) == {"numpy", "C", "numpy, warm", "C, warm"} and min(us.values()) > 0
    ours, fine, coarse = seen[-1]                  # the estimated setting: four claims
    assert len(ours) == 4 and bench.differences(ours, fine, coarse) == 0
    for name, side in (("at", fine), ("lhs", fine), ("rhs", fine), ("dip", fine),
                       ("at", coarse)):
        wrong = {**side, name: side[name].copy()}
        wrong[name][2, 1] = np.nextafter(wrong[name][2, 1], np.inf)
        pair = (wrong, coarse) if side is fine else (fine, wrong)
        assert bench.differences(ours, *pair) == 1, name
    for name in ("i", "nan"):
        wrong = {**fine, name: fine[name].copy()}
        wrong[name][0, 3] ^= 1
        assert bench.differences(ours, wrong, coarse) == 1, name
    wrong = {**coarse, "nan": coarse["nan"].copy()}
    wrong["nan"][1, 2] ^= 1
    assert bench.differences(ours, fine, wrong) == 1
    wrong = {**fine, "f": fine["f"].copy()}
    wrong["f"][1, 0, 5] = np.nextafter(wrong["f"][1, 0, 5], np.inf)
    assert bench.differences(ours, wrong, coarse) == 1
    low, at = ours[0][4].copy(), coarse["at"].copy()     # -0.0 is not 0.0
    low[0], at[0, 0] = -0.0, 0.0
    assert bench.differences([(*ours[0][:4], low, ours[0][5])], fine, {**coarse, "at": at}) == 1
    # A batch whose C pass cannot run is counted, not left out.
    def failing(*args):
        raise ValueError("the runs are not all of one compiled call")
    assert bench.measure(fn, plan, list(range(4)), failing)[1:] == (3, 3)


@pytest.mark.skipif(not integrators.available(), reason="no C compiler for the C pass")
def test_the_fused_margins_pass_keeps_numpys_nan_and_infinity(tmp_path):
    # A NaN in an integral a claim reads flags that claim's run (and no other claim's), as
    # numpy's NaN in the margin does; two infinite points in a row leave a NaN in the second
    # differences, which numpy's max keeps, and so does the pass.
    from pvs_verify.model.closed_loop import INTEGRAL_NAMES
    from pvs_verify.model.numeric_claims import BY_ID
    bench = _benchmark("bench_fused_margins")
    fn = bench.build(tmp_path)
    loops = [build_loop(checker._in_setting(random_scenario(BASE, 3, i), "kinematic"))
             for i in range(4)]
    runs = simulate_batch(loops + [loop.tightened(1 / checker.TIGHTEN) for loop in loops])
    members, m = [0, 1, 2, 3], 4
    lengths = (np.array([len(runs[j].t) for j in members]),
               np.array([len(runs[m + j].t) for j in members]))
    width = int(max(lengths[0].max(), lengths[1].max()))
    (_, batch, n_state, _), = runs._blocks
    column = {name: n_state + k for k, name in enumerate(INTEGRAL_NAMES)}
    batch.rows[0, 100:102, column["v_sq"]] = np.inf       # fine run 0: ineq.26's margin -inf
    batch.rows[1, 200, column["supply"]] = np.nan         # fine run 1: ineq.22 reads it
    batch.rows[m + 2, 50, column["v_sq"]] = np.nan        # coarse run 2: ineq.26 reads it
    claims = [BY_ID["ineq.22"], BY_ID["ineq.26"]]
    V0, e = np.ones((4, 1)), np.full((4, 1), 0.5)
    with np.errstate(invalid="ignore"):                   # inf - inf, on purpose
        ours = bench.on_numpy(runs, members, claims, V0, e, lengths, width, m, False)
    fine, coarse = bench.fused(fn, runs, members, claims, V0.ravel(), e.ravel(), m, lengths,
                               width)
    assert bench.differences(ours, fine, coarse) == 0
    assert fine["nan"].tolist() == [[0, 1, 0, 0], [0, 0, 0, 0]]
    assert coarse["nan"].tolist() == [[0, 0, 0, 0], [0, 0, 1, 0]]
    assert np.isnan(ours[1][5][0]) and np.isnan(fine["dip"][1, 0])
    assert fine["i"][1, 0] == 100 and fine["at"][1, 0] == -np.inf
    # A maximum that drops the NaN, as C's comparison would, is a difference.
    dropped = {**fine, "dip": fine["dip"].copy()}
    with np.errstate(invalid="ignore"):
        dropped["dip"][1, 0] = np.nanmax(np.abs(np.diff(ours[1][2][0], 2)))
    assert bench.differences(ours, dropped, coarse) == 1
    # (43)'s sqrt(max(v_sq mu_tilde_sq, 0)): C's fmax drops a NaN of mu_tilde_sq that numpy's
    # maximum passes on to the margin; the pass flags the NaN it read.
    loops = [build_loop(checker._in_setting(random_scenario(BASE, 3, i), "dynamic"))
             for i in range(2)]
    runs = simulate_batch(loops + [loop.tightened(1 / checker.TIGHTEN) for loop in loops])
    (_, batch, n_state, _), = runs._blocks
    batch.rows[1, 300, n_state + INTEGRAL_NAMES.index("mu_tilde_sq")] = np.nan
    lengths = (np.array([len(runs[j].t) for j in (0, 1)]),
               np.array([len(runs[2 + j].t) for j in (0, 1)]))
    width = int(max(lengths[0].max(), lengths[1].max()))
    claims, V0, e = [BY_ID["ineq.43"]], np.ones((2, 1)), np.full((2, 1), 0.5)
    ours = bench.on_numpy(runs, [0, 1], claims, V0, e, lengths, width, 2, False)
    fine, coarse = bench.fused(fn, runs, [0, 1], claims, V0.ravel(), e.ravel(), 2, lengths,
                               width)
    assert np.isnan(ours[0][2][1, 300]) and not np.isnan(fine["f"][0, 1, 300])
    assert fine["nan"].tolist() == [[0, 1]] and bench.differences(ours, fine, coarse) == 0


def test_the_reductions_of_padded_rows_are_those_of_each_row_alone():
    # Rows that stopped early hold NaN after their last grid point: the grid minima, their
    # bounds and the dips are each row's own numbers, as the row alone gives them.
    rng = np.random.default_rng(7)
    walk = rng.normal(size=(12, 40)).cumsum(axis=1)
    # Rows that fail, rows that pass by less than a dip between grid points could take (the
    # dips found interval by interval), and rows that pass by far.
    kind = np.arange(12) % 3
    fine = walk + np.where(kind == 0, 0.0, np.where(kind == 1, 0.05, 50.0)
                           - np.where(kind == 0, 0.0, walk.min(axis=1)))[:, None]
    coarse = fine + 1e-6 * rng.normal(size=fine.shape)
    n_f = np.array([40, 40, 3, 17, 40, 25, 40, 39, 40, 8, 40, 31])
    n_c = n_f.copy()
    n_c[3] = 16                                   # a looser run may stop a point sooner
    for r in range(len(fine)):
        fine[r, n_f[r]:] = np.nan
        coarse[r, n_c[r]:] = np.nan
    extra = rng.uniform(0, 1e-3, len(fine))
    scale = np.abs(fine) + 1.0
    lowest = checker._lowest(fine, coarse, (n_f, n_c))
    i, margin, bound = checker._grid_minima(fine, coarse, extra, (scale,), lowest)
    fail, due, dip = checker._dips_that_matter(fine, margin, bound, n_f)
    for r in range(len(fine)):
        (ia,), (ma,), (ba,) = checker._grid_minima(fine[r:r + 1, :n_f[r]],
                                                   coarse[r:r + 1, :n_c[r]], extra[r:r + 1],
                                                   (scale[r:r + 1, :n_f[r]],))
        assert (i[r], margin[r], bound[r]) == (ia, ma, ba)
        (fa,), (da,), (pa,) = checker._dips_that_matter(fine[r:r + 1, :n_f[r]], margin[r:r + 1],
                                                        bound[r:r + 1])
        assert (fail[r], due[r], dip[r]) == (fa, da, pa)
    assert not np.isnan(margin).any() and not np.isnan(lowest[1]).any()
    assert fail.any() and due.any() and (~fail & ~due).any()     # each kind of row is there
    assert (dip[due] > 0).all()
    # Not vacuous: a NaN before a row's end shows (in a full row and in a padded one, of
    # either run), and a row's minimum after its end would be a different number.
    broken, broken_c = fine.copy(), coarse.copy()
    broken[0, 5] = broken[3, 10] = broken_c[7, 2] = np.nan
    at, low = checker._lowest(broken, broken_c, (n_f, n_c))
    shows = np.isnan(broken[np.arange(len(fine)), at]) | np.isnan(low)
    assert np.flatnonzero(shows).tolist() == [0, 3, 7] and (at[0], at[3]) == (5, 10)
    # The intervals worth integrating again: each row's own, its length's rows at once.
    orders = checker._refinement_orders(fine, n_f, bound, margin)
    # The same with the padded rows' second differences handed in, as the grid stage does.
    second = np.abs(np.diff(fine, 2, axis=-1))
    given = checker._refinement_orders(fine, n_f, bound, margin, second)
    assert all(np.array_equal(a[0], b[0]) and a[1] == b[1] and np.array_equal(a[2], b[2])
               for a, b in zip(orders, given))
    assert [a.tolist() for a in checker._dips_that_matter(fine, margin, bound, n_f, second)] == [
        a.tolist() for a in (fail, due, dip)]
    for r in range(len(fine)):
        lower, threshold, order = orders[r]
        alone = checker._refinement_order(fine[r, :n_f[r]], bound[r])
        own = checker._lower_bounds(fine[r, :n_f[r]])
        assert np.array_equal(lower, own) and np.array_equal(order, np.argsort(own)[:16])
        assert threshold == max(bound[r], checker.RESOLUTION * abs(np.nanmin(fine[r])))
        assert np.array_equal(lower, alone[0]) and threshold == alone[1]
        assert np.array_equal(order, alone[2]) and len(order) == min(16, n_f[r] - 1)
    for row in (fine[1], fine[2], broken[0]):     # the first lowest, NaN skipped
        assert checker._first_min(row) == np.nanargmin(row)
    low = np.nan_to_num(fine, nan=-1e9)           # other numbers after each row's end
    assert checker._each_row(np.min, low, n_f).tolist() == np.nanmin(fine, axis=1).tolist()
    assert np.min(low, axis=1)[5] == -1e9 != margin[5]


def test_each_run_of_a_batch_is_what_run_signals_and_stop_give():
    scenarios = [random_scenario(BASE, 3, i) for i in range(12)]
    loops = [build_loop(s) for s in scenarios]
    lib = integrators.library(loops[0].structure)
    args = ([loop.x0 for loop in loops], [loop.p for loop in loops], loops[0].grid,
            [loop.rtol for loop in loops], [loop.atol for loop in loops], lib)
    runs = integrators.integrate_batch(*args, limits=[(s.camera.D, s.camera.image_width)
                                                      for s in scenarios])
    each = list(runs.each(lib))
    assert len(each) == 12 and any(stop[0] is not None for *_, stop in each)
    for j, (rows, code, stats, sig, stop) in enumerate(each):
        n = int(runs.reached[j])
        assert np.array_equal(rows, runs.rows[j, :n]) and code == runs.status[j]
        assert stop == ((n - 1, int(runs.stopped[j])) if runs.stopped[j] else (None, 0))
        assert stats.as_dict() == dict(zip(lib.stats, runs.counts[j].tolist()))
        rows_j, code_j, stats_j = runs.run(j)
        assert np.array_equal(rows, rows_j) and code == code_j and stop == runs.stop(j)
        assert stats.as_dict() == stats_j.as_dict() and stats.method == stats_j.method
        assert sig.keys() == runs.signals(j, lib).keys()
        assert all(np.array_equal(sig[k], runs.signals(j, lib)[k]) for k in sig)
    with pytest.raises(ValueError, match="stop rule"):
        next(integrators.integrate_batch(*args).each(lib))


def test_a_scenario_with_a_nan_in_a_margin_is_decided_alone_as_one_scenario_is(monkeypatch):
    # A NaN in one run's integrals before its end (the kinematic runs of one scenario, both
    # tolerances): that scenario is left out of the arrays and decided alone, the others in
    # them; every verdict the one of one scenario at a time.
    scenarios = [random_scenario(BASE, 3, i) for i in range(6)]
    faulty = build_loop(checker._in_setting(scenarios[2], "kinematic")).p
    # And one whose looser run of the bound alone holds the NaN.
    coarse_only = build_loop(checker._in_setting(scenarios[4], "kinematic")).p
    original = integrators.integrate_batch

    def with_a_nan(x0, p, grid, rtol, *args, **kwargs):
        runs = original(x0, p, grid, rtol, *args, **kwargs)
        for j, row in enumerate(np.atleast_2d(p)):
            looser = np.atleast_1d(rtol)[j if np.size(rtol) > 1 else 0] > 1e-8
            if runs.reached[j] > 100 and (np.array_equal(row, faulty)
                                          or looser and np.array_equal(row, coarse_only)):
                runs.rows[j, 100, -7] = np.nan           # the supply integral
        return runs

    monkeypatch.setattr(integrators, "integrate_batch", with_a_nan)
    single = [v for s in scenarios for v in check_scenario(s, **SWEEP)]
    batched = _batched(scenarios, **SWEEP)
    assert single == batched
    for k in (2, 4):
        bad = [v for v in batched if v.scenario == scenarios[k].name and v.id == "ineq.22"]
        assert [v.status for v in bad] == ["error"] and "NaN" in bad[0].summary
        assert bad[0].error_bound == math.inf
    assert all(v.status != "error" for v in batched
               if v.scenario not in (scenarios[2].name, scenarios[4].name))
    records = [o for verdicts in check_batch(scenarios, **SWEEP, records=True) for o in verdicts]
    assert [(v.id, v.status, v.margin, v.error_bound) for v in single] == [
        (o.id, o.status, o.margin, o.error_bound) for o in records]
