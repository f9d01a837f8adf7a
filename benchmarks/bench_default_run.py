"""Benchmark: wall time of the default run (`pvs-verify`, every symbolic and numeric check on
the paper's defaults), as a user meets it, including interpreter start: once on an empty cache
folder (every casadi Function derived, every library compiled, every verdict decided), then on
that folder as later runs find it (the libraries, Functions and decided verdicts kept).
Goal: at most 60 s on this machine, cold.

    .venv/bin/python benchmarks/bench_default_run.py [--repeat N]
"""

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from results import write_result

GOAL = 60.0


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeat", type=int, default=2)
    args = ap.parse_args()
    exe = shutil.which("pvs-verify", path=str(Path(sys.executable).parent))
    with tempfile.TemporaryDirectory() as folder:
        os.chmod(folder, 0o700)
        env = {**os.environ, "PVS_VERIFY_CACHE": folder}
        times = []
        for _ in range(1 + args.repeat):
            start = time.perf_counter()
            proc = subprocess.run([exe, "--format", "json"], capture_output=True, text=True,
                                  env=env)
            times.append(time.perf_counter() - start)
            if proc.returncode not in (0, 1, 3):
                sys.exit(f"pvs-verify failed with exit code {proc.returncode}: "
                         f"{proc.stderr[-500:]}")
    cold, warm = times[0], min(times[1:])
    print(f"default run: cold cache {cold:.1f} s, warm best {warm:.1f} s (runs "
          f"{', '.join(f'{t:.1f}' for t in times[1:])} s); goal {GOAL:g} s cold: "
          f"{'met' if cold <= GOAL else 'NOT met'}")
    write_result("bench_default_run", "wall time of the default run (pvs-verify --format json, "
                 "every verdict on the paper's defaults), whole process: on an empty cache "
                 "folder, then the best of the runs that find it filled",
                 {"default run, cold cache": cold, "default run, warm (best)": warm,
                  "goal": GOAL})

if __name__ == "__main__":
    main()
