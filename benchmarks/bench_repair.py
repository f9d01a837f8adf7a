"""Benchmark: wall time of ``pvs-verify repair`` on its defaults (the README's spec: the radial
structure's 7 gains, differential evolution with 32 random scenarios in the objective, the
1,000-scenario confirmation, the C closed loops), goal at most 30 minutes on this 2-core
machine.

Baseline, measured in the same run: one candidate of the same search with the Python
reference sampled loop instead of the compiled one (experiments 1-3 and the 32 scenarios),
times the number of candidates the repair ran: what the search alone would cost without the
compiled loop (a projection from one measured candidate, said so).

    .venv/bin/python benchmarks/bench_repair.py
"""

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from results import write_result

GOAL = 30 * 60.0


def main():
    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        proc = subprocess.run([sys.executable, "-m", "pvs_verify.cli", "repair", "--out", out],
                              capture_output=True, text=True)
        wall = time.perf_counter() - start
        doc = json.loads((Path(out) / "repair.json").read_text())
    print(proc.stdout.splitlines()[0] if proc.stdout else proc.stderr.strip())

    from pvs_verify.studies.repair import at_camera_rate
    from pvs_verify.model.repair_spec import as_list, load_spec, structure_base
    from pvs_verify.numeric.simulation import simulate
    from pvs_verify.studies.sweep import random_scenario

    (spec,) = as_list(load_spec(None))
    base = structure_base(spec)
    runs = [at_camera_rate(base, spec.performance, n) for n in spec.performance.experiments]
    runs += [at_camera_rate(random_scenario(base, 1_000_003, i, fixed_gains=True),
                            spec.performance) for i in range(spec.search.scenarios)]
    start = time.perf_counter()
    for s in runs:
        simulate(s)
    python_candidate = time.perf_counter() - start
    projected = python_candidate * doc["candidates"]
    print(f"  ours      {wall:8.1f} s wall, exit {proc.returncode} ({doc['candidates']} candidates, "
          f"{spec.robustness.n} scenarios confirmed; goal {GOAL / 60:g} min: "
          f"{'met' if wall <= GOAL else 'NOT met'})")
    print(f"  baseline  {python_candidate:8.2f} s per candidate with the Python sampled loop -> "
          f"{projected / 60:.0f} min for the search alone (projected)   ratio {projected / wall:.0f}x")
    write_result("bench_repair", f"wall time of pvs-verify repair on its defaults "
                 f"({doc['candidates']} candidates, {spec.robustness.n} scenarios confirmed, the "
                 f"ceiling and the C closed loops included), against the search alone with the "
                 f"Python sampled loop (projected from one candidate)",
                 {"ours: the whole repair": wall,
                  "baseline: the search with the Python loop (projected)": projected,
                  "goal": GOAL})


if __name__ == "__main__":
    main()
