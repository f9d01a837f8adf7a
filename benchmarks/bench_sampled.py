"""Benchmark: one candidate of the repair's performance test, experiments 1-3 in the sampled
mode at camera rate (30 fps camera, 10 Hz control with zero-order hold, 1 px Gaussian pixel
noise, alpha-beta estimate, Pioneer 3-DX dynamics, command limits), with the repaired
controller.

Ours: the compiled loop (``simulate(s, compiled=True)``, pvs_verify/compiled/sampled_loop.py),
timed after its one-off build (timed apart). Baseline, measured in the same run: the Python
reference loop (``simulate(s)``), which steps the frames in Python with cvodes for the plant.
Median of ``--repeat`` candidates each.

    .venv/bin/python benchmarks/bench_sampled.py [--repeat 5]
"""

import argparse
import statistics
import time

from results import write_result

from pvs_verify.model.experiments import experiment
from pvs_verify.numeric.simulation import simulate


def candidate():
    return [experiment(n).with_(controller={"variant": "repaired"},
                                simulation={"mode": "sampled"}, camera={"noise": 1.0},
                                estimator={"kind": "alpha-beta"}, robot={"limits": True})
            for n in (1, 2, 3)]


def timed(runs, **kwargs):
    start = time.perf_counter()
    for s in runs:
        simulate(s, **kwargs)
    return time.perf_counter() - start


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    runs = candidate()
    build = timed(runs, compiled=True)                 # builds (or loads) the libraries
    ours = statistics.median(timed(runs, compiled=True) for _ in range(args.repeat))
    baseline = statistics.median(timed(runs) for _ in range(max(1, args.repeat // 2)))
    frames = sum(int(round(s.duration / s.camera.period)) + 1 for s in runs)
    print(f"sampled mode at camera rate, experiments 1-3 ({frames} frames), one candidate")
    print(f"  ours      {1e3 * ours:8.1f} ms per candidate (compiled loop; first call with the "
          f"build {build:.2f} s)")
    print(f"  baseline  {1e3 * baseline:8.1f} ms per candidate (Python reference loop)   "
          f"ratio {baseline / ours:5.1f}x")
    write_result("bench_sampled", f"one candidate of the repair's performance test: experiments "
                 f"1-3 in the sampled mode at camera rate ({frames} frames), median of "
                 f"{args.repeat} candidates", {"ours: compiled loop": ours,
                                             "baseline: Python reference loop": baseline,
                                             "first call with the build": build})


if __name__ == "__main__":
    main()
