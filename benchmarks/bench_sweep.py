"""Benchmark: sweep throughput (scenarios of 40 s simulated time, every numeric claim checked).

Ours: ``run_sweep`` on all local cores (each scenario = 3 settings x 2 tolerances = 6 runs of
the compiled integrator with the 7 integrals, plus V(0), lambda_min(M), the H-infinity norm and
the verdicts), at the default tolerances (rtol 1e-9, the 100x looser rerun for the bound, and
the 100x tighter one where a verdict is undecided), plus the sweep's final full check of its worst
cases and a sample of its fails. The
fixed costs are building the Functions once (``prepare``, timed) and that final check, which
checks at most 21 scenarios per claim whatever n is (timed inside each sweep, median); then
``--repeat`` sweeps of n scenarios (seeds 0, 1, ...) in the prepared process, each timed whole
(starting its workers included, so the rate is a little pessimistic) less its final check; the
10,000-scenario time is fixed costs + 10,000 / median rate. The machine's CPU steal (time the hypervisor gave to other guests, from
/proc/stat) over the measured sweeps is printed with the result: it slows every figure here
(the goal is judged on the measured rate; the steal-corrected time is printed as an estimate).
Baseline, measured in the same run: the plain scipy ``solve_ivp`` (RK45) + numpy closed loop of
``pvs_verify.numeric.scipy_reference`` for the same 6 runs per scenario, without any integral (so
the baseline does less work), on one core.

    .venv/bin/python benchmarks/bench_sweep.py [--n 2000] [--repeat 3]
"""

import argparse
import os
import statistics
import time

import numpy as np

from pvs_verify.numeric.scipy_reference import numpy_rhs, solve_reference
from pvs_verify.model.scenario import Scenario
from pvs_verify.studies import sweep
from pvs_verify.studies.sweep import prepare, random_scenario, run_sweep

GOAL = (10_000, 30.0)


def cpu_times():
    """(busy, steal) jiffies of all CPUs from /proc/stat, or None where there is none."""
    try:
        with open("/proc/stat", encoding="ascii") as fh:
            fields = [int(v) for v in fh.readline().split()[1:]]
    except (OSError, ValueError):
        return None
    steal = fields[7] if len(fields) > 7 else 0
    return sum(fields[:3]) + sum(fields[5:7]) + steal, steal


def steal_fraction(before, after):
    if before is None or after is None or after[0] == before[0]:
        return float("nan")
    return (after[1] - before[1]) / (after[0] - before[0])


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--n", type=int, default=2000)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    base = Scenario()
    start = time.perf_counter()
    prepare(base)                                      # what every sweep does first, once
    build = time.perf_counter() - start
    rates, finals = [], []
    final_check = sweep.finalize

    def timed_final_check(*a, **k):
        start = time.perf_counter()
        final_check(*a, **k)
        finals.append(time.perf_counter() - start)

    sweep.finalize = timed_final_check
    cpu0 = cpu_times()
    for r in range(args.repeat):
        start = time.perf_counter()
        run_sweep(args.n, r, base, progress=None)
        elapsed = time.perf_counter() - start              # worker start included
        rates.append(args.n / (elapsed - finals[-1]))
    steal = steal_fraction(cpu0, cpu_times())
    sweep.finalize = final_check
    rate = statistics.median(rates)
    final = statistics.median(finals)
    fixed = build + final

    numpy_rhs("proof")
    start = time.perf_counter()
    m = max(2, args.n // 4)
    for i in range(m):
        s = random_scenario(base, 0, i).with_(target={"amplitude": 0.0})
        for rtol, atol in ((1e-9, 1e-11), (1e-11, 1e-13)):
            for _ in range(3):
                solve_reference(s.with_(simulation={"rtol": rtol, "atol": atol}),
                                t_eval=np.arange(801) * 0.05)
    baseline = (time.perf_counter() - start) / m

    cores = os.cpu_count()
    projected = fixed + GOAL[0] / rate
    print(f"sweep, {base.duration:g} s simulated per scenario, every numeric claim, {cores} cores")
    print(f"  ours      {rate:7.2f} scenarios/s (median of {len(rates)} sweeps of {args.n}: "
          f"{', '.join(f'{r:.1f}' for r in rates)}), fixed cost {fixed:.2f} s (build {build:.2f} s, "
          f"final check of the worst cases and sampled fails {final:.2f} s)")
    print(f"            -> 10,000 scenarios in {projected:8.0f} s (goal {GOAL[1]:g} s: "
          f"{'met' if projected <= GOAL[1] else 'NOT met'}); CPU steal during the sweeps "
          f"{100 * steal:.0f}%")
    if steal == steal and steal > 0.02:               # an estimate, never the verdict above
        print(f"            (estimate with the stolen CPU time given back, rate / (1 - steal): "
              f"{fixed + GOAL[0] * (1 - steal) / rate:.0f} s)")
    print(f"  baseline  {baseline:8.3f} s per scenario on 1 core   {1 / baseline:7.2f} scenarios/s"
          f"   ratio (ours on {cores} cores / baseline on 1) {rate * baseline:5.1f}x")


if __name__ == "__main__":
    main()
