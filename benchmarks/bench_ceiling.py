"""Benchmark: wall time of the repair's clairvoyant ceiling on its defaults (the first
``CEILING_SAMPLE`` scenarios of the 1,000-scenario confirmation family, the README's limits),
with the cache cold (a fresh cache folder: the Functions, the problem and every scenario
computed), then warm (every scenario taken from the cache's journal). Goal: the cold ceiling
and the rest of the default repair (``bench_repair.py``) within its 30 minutes on this 2-core
machine.

No baseline: nothing else computes it.

    .venv/bin/python benchmarks/bench_ceiling.py
"""

import functools
import os
import tempfile
import time

from results import write_result


def main():
    with tempfile.TemporaryDirectory() as cache_root:
        os.environ["PVS_VERIFY_CACHE"] = cache_root
        from pvs_verify.model.repair_spec import as_list, load_spec, structure_base
        from pvs_verify.studies.ceiling import CEILING_SAMPLE, ceiling_of
        from pvs_verify.studies.repair import at_camera_rate

        (spec,) = as_list(load_spec(None))
        p, r = spec.performance, spec.robustness
        base = structure_base(spec)
        at_rate = functools.partial(at_camera_rate, p=p)
        start = time.perf_counter()
        cold = ceiling_of(base, p, r, at_rate)
        cold_s = time.perf_counter() - start
        start = time.perf_counter()
        warm = ceiling_of(base, p, r, at_rate)
        warm_s = time.perf_counter() - start
        assert warm == cold
    print(cold.describe())
    for index, name, why in cold.undecided:
        print(f"  undecided {name}: {why}")
    print(f"  ours      {cold_s:8.1f} s wall cold ({cold_s / cold.n:.2f} s per scenario on "
          f"{os.cpu_count()} cores), {warm_s:.2f} s warm (from the cache); sample "
          f"{CEILING_SAMPLE} of {r.n}")
    write_result("bench_ceiling", f"the repair's clairvoyant ceiling on its defaults ({cold.n} "
                 f"scenarios of the confirmation family), wall time with the cache cold and warm",
                 {"cold (fresh cache)": cold_s, "warm (from the journal)": warm_s,
                  "cold, per scenario": cold_s / cold.n})


if __name__ == "__main__":
    main()
