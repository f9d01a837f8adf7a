"""Benchmark: wall time of the default run (`pvs-verify`, every symbolic and numeric check on
the paper's defaults), as a user meets it, including interpreter start and the casadi build.
Goal: at most 60 s on this machine.

    .venv/bin/python benchmarks/bench_default_run.py [--repeat N]
"""

import argparse
import shutil
import subprocess
import sys
import time
from pathlib import Path

from results import write_result

GOAL = 60.0


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeat", type=int, default=2)
    args = ap.parse_args()
    exe = shutil.which("pvs-verify", path=str(Path(sys.executable).parent))
    times = []
    for _ in range(args.repeat):
        start = time.perf_counter()
        proc = subprocess.run([exe, "--format", "json"], capture_output=True, text=True)
        times.append(time.perf_counter() - start)
        if proc.returncode not in (0, 1, 3):
            sys.exit(f"pvs-verify failed with exit code {proc.returncode}: {proc.stderr[-500:]}")
    best = min(times)
    print(f"default run: best {best:.1f} s, runs {', '.join(f'{t:.1f}' for t in times)} s; "
          f"goal {GOAL:g} s: {'met' if best <= GOAL else 'NOT met'}")
    write_result("bench_default_run", "wall time of the default run (pvs-verify --format json, "
                 "every verdict on the paper's defaults), whole process, best of the runs",
                 {"default run (best)": best, "goal": GOAL})


if __name__ == "__main__":
    main()
