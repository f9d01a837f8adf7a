"""Benchmark: a route for the batched check's Python time, measured: the margins of its grid
stage (``checker._grid_stage``) computed in C, one pass a run and claim, beside the numpy
arrays the package computes them on, in the same sweep.

The grid stage is the largest stage of the batched path's Python time (``bench_sweep``'s
breakdown). Of it, this times the part a compiled pass can take over: for each setting of a
batch, the claims' two sides on the fine and the coarse runs' integrals, the margin curves,
where each is lowest, its value and the sides there, the coarse curves' lowest values and the
largest |second difference| (what ``_lowest``, ``np.diff`` and ``_dips_that_matter`` read);
on numpy by the package's own functions (``checker._margin_curves``,
``checker._largest_second``), and in C (``fused_margins.c`` appended to the
casadi code of the claims' own ``sides`` formulas, built with the compiled integrators' flags
in a temporary folder). The rest of the stage (error bounds, the dips and refinement orders of
the curves near a status change, the per-claim bookkeeping) would stay as it is.

Both run inside a real sweep of ``--n`` scenarios (seed ``--seed``, ``checker.BATCH`` a batch)
on one core, on the very arrays each batch's compiled calls have just written, in alternating
order (whichever goes first finds the arrays colder), and once more each at once after (warm).
Every output of the C pass is compared with numpy's bit for bit (the bits of each double; a
run with a NaN by its flag alone, since the check decides such a run alone); a difference, or
a batch whose C pass could not run, is counted and printed, and the figures of such a run are
not written. Each round first measures its own baseline with ``bench_sweep``'s functions: the
batched check of the same scenarios on this core with only its compiled calls timed (the
Python time of a scenario and its compiled time), then with the grid stage alone timed. Every
time here is CPU time (``time.process_time``). Printed and written to
``benchmarks/results/bench_fused_margins.json``: the medians of the rounds in µs per scenario,
and in its breakdown each round's figures, the Python share of each round now, with the C
pass's saving, with the whole stage taking what the C pass takes (a lower bound: the rest of
the stage, its bookkeeping included, counted as nothing) and with the whole stage gone, and
the setting-batches compared and differing.

    .venv/bin/python benchmarks/bench_fused_margins.py [--n 1280] [--seed 3] [--repeat 3]
"""

import argparse
import ctypes
import gc
import math
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import casadi as ca
import numpy as np

import bench_sweep
from results import write_result

from pvs_verify.compiled import integrators
from pvs_verify.model.closed_loop import INTEGRAL_NAMES
from pvs_verify.model.numeric_claims import NUMERIC_CLAIMS, by_setting
from pvs_verify.model.scenario import Scenario
from pvs_verify.numeric import checker
from pvs_verify.runtime.processes import keep_freed_memory
from pvs_verify.studies.sweep import SweepPlan, prepare

HERE = Path(__file__).resolve().parent
#: The claims with two sides, in the order of the C table.
SIDED = tuple(c for c in NUMERIC_CLAIMS if c.sides is not None)
#: The flags of the compiled integrators' libraries (``integrators.library``).
FLAGS = integrators._FLAGS
#: The longest output grid a run may have (a stack buffer of the C pass).
MAX_WIDTH = 4096
#: The outputs the C pass gives per claim and run, with their dtypes.
OUTPUTS = (("i", np.intc), ("at", float), ("lhs", float), ("rhs", float), ("nan", np.intc),
           ("dip", float))


def claims_source():
    """C source of the claims' sides as casadi Functions ``pvs_claim_<k>`` (k: the index in
    :data:`SIDED`), from each claim's own ``sides`` called on symbols, and ``pvs_reads`` (per
    claim: bit c set where it reads integral c, bit ``PVS_NQ`` where it reads lam)."""
    mode = ca.GlobalOptions.getNumpyMode()
    ca.GlobalOptions.setNumpyMode(-1)         # numpy's sqrt and maximum on symbols, quietly
    try:
        nq = len(INTEGRAL_NAMES)
        qs = ca.SX.sym("q", nq)
        V0, eps, lam = (ca.SX.sym(name) for name in ("V0", "eps", "lam"))
        q = {name: qs[k] for k, name in enumerate(INTEGRAL_NAMES)}
        cg = ca.CodeGenerator("pvs_fused.c", {"with_header": False})
        reads = []
        for k, claim in enumerate(SIDED):
            lhs, rhs = (ca.SX(side) for side in claim.sides(q, V0, eps, lam))
            fn = ca.Function(f"pvs_claim_{k}", [qs, V0, eps, lam], [lhs, rhs])
            if fn.sz_w() > 64 or fn.sz_iw() > 1 or fn.sz_arg() > 4 or fn.sz_res() > 2:
                raise ValueError(f"{claim.id}: its work arrays outgrow fused_margins.c's")
            cg.add(fn)
            both = ca.vertcat(lhs, rhs)
            reads.append(sum(int(ca.depends_on(both, qs[c])) << c for c in range(nq))
                         + (int(ca.depends_on(both, lam)) << nq))
        return (cg.dump() + f"#include <math.h>\n#include <stdint.h>\n#define PVS_NQ {nq}\n"
                f"#define PVS_MAX_WIDTH {MAX_WIDTH}\n"
                f"static const int pvs_reads[] = {{{', '.join(map(str, reads))}}};\n")
    finally:
        ca.GlobalOptions.setNumpyMode(mode)


def build(folder):
    """The C pass, built in ``folder``: its ctypes function."""
    text = (HERE / "fused_margins.c").read_text(encoding="utf-8")
    text = text.replace("PVS_CLAIMS_RUNS", "\n".join(f"PVS_CLAIM_RUN({k})"
                                                     for k in range(len(SIDED))))
    text = text.replace("PVS_CLAIMS_TABLE", ", ".join(f"pvs_run_{k}" for k in range(len(SIDED))))
    src, lib = Path(folder) / "fused.c", Path(folder) / "fused.so"
    src.write_text(claims_source() + text, encoding="utf-8")
    run = subprocess.run([integrators.c_compiler(), *FLAGS, "-o", str(lib), str(src), "-lm"],
                         capture_output=True, text=True, check=False)
    if run.returncode:
        raise RuntimeError(f"the C pass does not build: {run.stderr.strip()[-500:]}")
    fn = ctypes.CDLL(str(lib)).pvs_fused_margins
    dbl = np.ctypeslib.ndpointer(dtype=np.float64, flags="C_CONTIGUOUS")
    ints = np.ctypeslib.ndpointer(dtype=np.intc, flags="C_CONTIGUOUS")
    offsets = np.ctypeslib.ndpointer(dtype=np.int64, flags="C_CONTIGUOUS")
    fn.argtypes = [ctypes.c_int, ints, ctypes.c_int, ctypes.c_int, ctypes.c_void_p, offsets,
                   ctypes.c_int, ints, dbl, dbl, ctypes.c_void_p, ctypes.c_int64, ctypes.c_void_p,
                   ints, dbl, dbl, dbl, ints, dbl]
    fn.restype = ctypes.c_int
    return fn


def in_c(fn, runs, which, claims, V0, eps, lam, lengths, width, curves):
    """The C pass over the runs ``which`` of ``runs`` (a ``BatchResults``; they are runs of one
    compiled call's arrays), each over its first ``lengths`` grid points: {output: array
    (claims, runs)}, and ``"f"``, the margin curves (claims, runs, ``width``: at least each
    run's length), where ``curves``."""
    places = [runs._where[j] for j in which]
    blocks = {b for b, _ in places}
    if len(blocks) != 1:
        raise ValueError("the runs are not all of one compiled call")
    _, batch, n_state, _ = runs._blocks[blocks.pop()]
    rows = batch.rows
    if rows.dtype != np.float64 or rows.strides[2] != 8:
        raise ValueError("the rows are not doubles, one after another in a row")
    ks = np.array([k for _, k in places], dtype=np.int64)
    m, nk = len(which), len(claims)
    out = {name: np.empty(nk * m, dtype=dtype) for name, dtype in OUTPUTS}
    f = np.empty((nk, m, width)) if curves else None
    status = fn(nk, np.array([SIDED.index(c) for c in claims], dtype=np.intc), m, width,
                rows.ctypes.data + n_state * rows.strides[2], ks * (rows.strides[0] // 8),
                rows.strides[1] // 8, np.ascontiguousarray(lengths, dtype=np.intc),
                np.ascontiguousarray(V0, dtype=float), np.ascontiguousarray(eps, dtype=float),
                None if lam is None else lam.ctypes.data, 0 if lam is None else lam.shape[1],
                None if f is None else f.ctypes.data, *out.values())
    if status:
        raise ValueError(f"runs longer than {MAX_WIDTH} points")
    out = {name: a.reshape(nk, m) for name, a in out.items()}
    out["f"] = f
    return out


def on_numpy(runs, members, claims, V0, eps, lengths, width, m, lam_read):
    """The same numbers as ``_grid_stage`` computes them, by its own functions: per claim
    (lhs, rhs, f, i, low, the largest |second difference|)."""
    q = runs.stacked(members, width, lam_read), runs.stacked([m + j for j in members], width,
                                                             lam_read)
    out = []
    for claim in claims:
        f, _, lhs, rhs, i, low = checker._margin_curves(claim, (q[0][0], q[1][0]), V0, eps,
                                                        (q[0][1], q[1][1]), lengths)
        largest = checker._largest_second(np.abs(np.diff(f, 2, axis=-1)), lengths[0])
        out.append((lhs, rhs, f, i, low, largest))
    return out


def fused(fn, runs, members, claims, V0, eps, m, lengths, width):
    """The C pass over the fine and the coarse runs of ``members`` (the running infimum of
    lambda_min(M) on numpy, where a claim reads it)."""
    lam_f = lam_c = None
    if any(c.uses_lambda_M for c in claims):
        lam_f = np.ascontiguousarray(runs.stacked(members, width, True)[1])
        lam_c = np.ascontiguousarray(runs.stacked([m + j for j in members], width, True)[1])
    return (in_c(fn, runs, members, claims, V0, eps, lam_f, lengths[0], width, True),
            in_c(fn, runs, [m + j for j in members], claims, V0, eps, lam_c, lengths[1], width,
                 False))


def _bits(a):
    """The bits of an array of doubles or ints, to compare exactly (-0.0 is not 0.0)."""
    a = np.ascontiguousarray(a)
    return a.view(np.uint64) if a.dtype == np.float64 else a.astype(np.int64)


def differences(numpy_out, fine, coarse):
    """How many claims' outputs of the C pass differ from numpy's in any bit (a run with a
    NaN compared by its flag alone: the check decides such a run alone)."""
    bad = 0
    for h, (lhs, rhs, f, i, low, largest) in enumerate(numpy_out):
        rows = np.arange(len(i))
        nan = np.isnan(f[rows, i]) | np.isnan(low)
        ok = np.array_equal(nan, (fine["nan"][h] | coarse["nan"][h]).astype(bool))
        g = ~nan
        pairs = ((i, fine["i"][h]), (f[rows, i], fine["at"][h]), (low, coarse["at"][h]),
                 (lhs[rows, i], fine["lhs"][h]), (rhs[rows, i], fine["rhs"][h]),
                 (largest, fine["dip"][h]))
        ok = ok and all(np.array_equal(_bits(a[g]), _bits(b[g])) for a, b in pairs)
        ours, theirs = f[g], fine["f"][h][g]
        padded = np.isnan(ours)                    # after each run's end: NaN, any NaN
        ok = ok and np.array_equal(padded, np.isnan(theirs)) and np.array_equal(
            _bits(ours[~padded]), _bits(theirs[~padded]))
        bad += not ok
    return bad


def measure(fn, plan, indices, compare=differences):
    """Check ``indices`` of ``plan`` (batched, on this core) with both passes beside each grid
    stage: (CPU µs per scenario by pass, setting-batches compared, setting-batches that
    differ or whose C pass failed)."""
    spent = {"numpy": 0.0, "C": 0.0, "numpy, warm": 0.0, "C, warm": 0.0}
    compared = differ = 0
    original = checker._grid_stage

    def beside(runs, members, claims, coarses, fines, stores, eps, *rest, **options):
        nonlocal compared, differ
        m = len(fines)
        lengths, width, V0, e = checker._stage_inputs(members, coarses, fines, stores, eps)
        sided = [c for c in claims if c.sides is not None]
        lam_read = any(c.uses_lambda_M for c in claims)
        order = ("numpy", "C") if compared % 2 == 0 else ("C", "numpy")
        compared += 1
        try:
            for which in order + tuple(f"{w}, warm" for w in order):
                start = time.process_time()
                if which.startswith("numpy"):
                    on_arrays = on_numpy(runs, members, sided, V0, e, lengths, width, m,
                                         lam_read)
                else:
                    in_pass = fused(fn, runs, members, sided, V0.ravel(), e.ravel(), m,
                                    lengths, width)
                spent[which] += time.process_time() - start
            differ += compare(on_arrays, *in_pass) > 0
        except Exception as exc:               # the sweep would recheck the batch: count it
            print(f"  the C pass failed on a batch: {exc}")
            differ += 1
        return original(runs, members, claims, coarses, fines, stores, eps, *rest, **options)

    plan.check_all(indices[:checker.BATCH])                  # libraries loaded, caches warm
    checker._grid_stage = beside
    try:
        gc.freeze()
        keep_freed_memory()
        for k in range(0, len(indices), checker.BATCH):
            plan.check_all(indices[k:k + checker.BATCH])
    finally:
        checker._grid_stage = original
        gc.unfreeze()
    return {k: 1e6 * v / len(indices) for k, v in spent.items()}, compared, differ


#: The grid stage, as bench_sweep's stage budget names it.
STAGE = next(what for _, name, what in bench_sweep.STAGES if name == "_grid_stage")


def one_round(fn, plan, indices):
    """One round on ``indices`` of ``plan``: the same round's baseline first (the batched
    check with only its compiled calls timed, then with the grid stage alone timed:
    ``bench_sweep``'s own measurements), then both passes: ({figure: µs per scenario},
    {case: Python share}, setting-batches compared, claims' outputs that differ)."""
    total, compiled = bench_sweep.compiled_time(plan, indices, checker.BATCH)
    stage = bench_sweep.stage_budget(plan, indices, checker.BATCH,
                                     [s for s in bench_sweep.STAGES if s[2] == STAGE])
    us, compared, bad = measure(fn, plan, indices)
    python, compiled, margins = 1e6 * (total - compiled), 1e6 * compiled, 1e6 * stage[STAGE]
    figures = {f"sides and reductions, {k}": v for k, v in us.items()}
    figures.update({"the margins stage, numpy (all of it)": margins,
                    "Python of a scenario": python,
                    "compiled calls of a scenario": compiled})
    left = {"now": python, "with the C pass": python - (us["numpy"] - us["C"]),
            "with the whole stage taking what the C pass takes": python - margins + us["C"],
            "with the whole stage gone": python - margins}
    return figures, {k: v / (v + compiled) for k, v in left.items()}, compared, bad


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--n", type=int, default=1280)
    ap.add_argument("--seed", type=int, default=3)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    base = Scenario()
    prepare(base)
    plan = SweepPlan(args.n, args.seed, base)
    indices = list(range(args.n))
    rounds = []
    with tempfile.TemporaryDirectory(prefix="bench-fused-") as folder:
        fn = build(folder)
        for _ in range(args.repeat):
            rounds.append(one_round(fn, plan, indices))
    compared, bad = sum(r[2] for r in rounds), sum(r[3] for r in rounds)
    expected = args.repeat * math.ceil(args.n / checker.BATCH) * len(by_setting())
    print(f"the batched check of {args.n} scenarios (seed {args.seed}) on one core, "
          f"{args.repeat} rounds, CPU µs per scenario (median, and each round); {compared} of "
          f"{expected} setting-batches compared, {bad} differ or failed")
    figures = {}
    for name in rounds[0][0]:
        values = [r[0][name] for r in rounds]
        figures[name] = statistics.median(values)
        print(f"  {name:<38}{figures[name]:7.1f}  ({', '.join(f'{v:.1f}' for v in values)})")
    shares = {}
    print("  the Python share of a scenario, each round's own:")
    for name in rounds[0][1]:
        values = [100 * r[1][name] for r in rounds]
        shares[name] = statistics.median(values)
        print(f"    {name:<50}{shares[name]:5.1f} %  ({', '.join(f'{v:.1f}' for v in values)})")
    if bad or compared != expected:
        print("  the C pass differs from numpy, failed, or missed batches: figures not written")
        sys.exit(1)
    breakdown = {"Python share of a scenario, median of rounds [%]": shares,
                 "setting-batches [count]": {"compared": compared, "expected": expected,
                                             "differing or failed": bad}}
    for r, (us, share, _, _) in enumerate(rounds, 1):
        breakdown[f"round {r}: CPU per scenario [µs]"] = us
        breakdown[f"round {r}: Python share [%]"] = {k: 100 * v for k, v in share.items()}
    write_result("bench_fused_margins", "the grid stage's margins of a batched sweep in one C "
                 "pass a run and claim, beside numpy, on one core (medians of rounds)", figures,
                 unit="CPU time per scenario [µs]", breakdown=breakdown)

if __name__ == "__main__":
    main()
