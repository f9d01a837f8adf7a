"""Benchmark: sweep throughput (scenarios of 40 s simulated time, every numeric claim checked).

Ours: ``run_sweep`` on all local cores (each scenario = 3 settings x 2 tolerances = 6 cvodes
runs with the quadratures, plus V(0) and lambda_min(M)). Baseline, measured in the same run: the
plain scipy ``solve_ivp`` (RK45) + numpy closed loop of ``pvs_verify.reference`` for the same
6 runs per scenario, without any integral (so the baseline does less work).

    .venv/bin/python benchmarks/bench_sweep.py [--n 20]
"""

import argparse
import os
import time

import numpy as np

from pvs_verify.reference import numpy_rhs, solve_reference
from pvs_verify.scenario import Scenario
from pvs_verify.sweep import random_scenario, run_sweep

GOAL = (10_000, 60.0)


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--n", type=int, default=20)
    args = ap.parse_args()
    base = Scenario()
    start = time.perf_counter()
    run_sweep(args.n, 0, base, progress=None)
    ours = time.perf_counter() - start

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
    rate = args.n / ours
    print(f"sweep of {args.n} scenarios, {base.duration:g} s simulated each, {cores} cores")
    print(f"  ours      {ours:8.2f} s   {rate:7.2f} scenarios/s   "
          f"-> 10,000 scenarios in {GOAL[0] / rate:8.0f} s (goal {GOAL[1]:g} s)")
    print(f"  baseline  {baseline:8.2f} s per scenario on 1 core   {1 / baseline:7.2f} scenarios/s"
          f"   ratio (ours on {cores} cores / baseline on 1) {rate * baseline:5.1f}x")


if __name__ == "__main__":
    main()
