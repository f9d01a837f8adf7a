"""Benchmark: ours against the peer a Python user would pick for fast ensembles, JAX with
diffrax (``vmap`` over scenarios), on the same work: the kinematic (22)/(26) check, two runs per
scenario (rtol 1e-9/atol 1e-11 for the verdict and 100x looser for its error bound, as our
checker does on a decided verdict), 40 s simulated, output every 0.05 s.

Ours: ``check_scenario(s, ["ineq.22", "ineq.26"])`` per scenario (the compiled BDF with the
integrals, V(0), margins, error bounds and verdicts included) and ``check_batch`` of the same
scenarios ``checker.BATCH`` at a time (each batch's runs in one compiled call, the same
verdicts), on one core, and ``run_sweep`` (batched) on all cores: machine against machine, ours
on all cores against diffrax on all cores. Peer: the same kinematic loop and integrands, derived in sympy
(``scipy_reference.kinematic_expression``) and lambdified to JAX, integrated by diffrax (Tsit5 and
Dopri8, PID step control) for all scenarios at once under ``jax.vmap`` + ``jax.jit``, float64;
its compile time is reported apart, and it computes only the two runs (no V(0), no verdicts), so
the comparison favours it. Straight-line targets (the sinusoid set to 0 on both sides), the
random scenarios of the sweep otherwise. Needs the ``bench`` extra; without it, says so and
exits 0.

    pip install -e '.[bench]'
    .venv/bin/python benchmarks/bench_jax.py [--n 1000] [--repeat 3]
"""

import argparse
import importlib.util
import os
import statistics
import time

import numpy as np

from results import write_result

from pvs_verify.numeric.checker import BATCH, check_batch, check_scenario
from pvs_verify.numeric.scipy_reference import kinematic_parameters, kinematic_rhs
from pvs_verify.model.scenario import Scenario
from pvs_verify.studies.sweep import prepare, random_scenario, run_sweep

IDS = ["ineq.22", "ineq.26"]


def scenarios(n, seed=0):
    base = Scenario().with_(robot={"dynamics": "ideal"}, estimator={"kind": "exact"})
    return [random_scenario(base, seed, i).with_(target={"amplitude": 0.0}) for i in range(n)]


def diffrax_runs(ss, solver_name, tolerances):
    import diffrax
    import jax
    import jax.numpy as jnp

    jax.config.update("jax_enable_x64", True)
    f = kinematic_rhs(ss[0].controller.variant, modules="jax")
    grid = jnp.asarray(np.arange(801) * 0.05)
    params = jnp.asarray([kinematic_parameters(s) for s in ss])
    y0 = jnp.asarray([[*s.robot.pose, 0.0, 0.0] for s in ss])
    solver = {"tsit5": diffrax.Tsit5(), "dopri8": diffrax.Dopri8()}[solver_name]
    term = diffrax.ODETerm(lambda t, y, p: jnp.stack(f(t, y, p)))

    def one(y, p, rtol, atol):
        sol = diffrax.diffeqsolve(term, solver, 0.0, 40.0, 0.01, y, args=p,
                                  saveat=diffrax.SaveAt(ts=grid),
                                  stepsize_controller=diffrax.PIDController(rtol=rtol, atol=atol),
                                  max_steps=200_000)
        return sol.ys[:, 3:]

    batched = jax.jit(jax.vmap(one, in_axes=(0, 0, None, None)))

    def run():
        return [batched(y0, params, r, a).block_until_ready() for r, a in tolerances]

    start = time.perf_counter()
    run()
    compile_s = time.perf_counter() - start
    return run, compile_s


def timed(fn, repeat):
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    if not all(importlib.util.find_spec(name) for name in ("jax", "diffrax")):
        print("JAX/diffrax not installed (pip install -e '.[bench]'): comparison skipped")
        return
    ss = scenarios(args.n)
    prepare(ss[0])
    t_one = timed(lambda: [check_scenario(s, IDS) for s in ss], args.repeat)
    t_batch = timed(lambda: [check_batch(ss[k:k + BATCH], IDS) for k in range(0, len(ss), BATCH)],
                    args.repeat)
    base = ss[0]
    t_all = timed(lambda: run_sweep(args.n, 0, base.with_(target={"amplitude": 0.0}), IDS,
                                    progress=None), args.repeat)
    tolerances = [(1e-9, 1e-11), (1e-7, 1e-9)]          # the checker's pair
    cores = os.cpu_count()
    print(f"kinematic (22)/(26) check, 2 runs per scenario, 40 s simulated, n = {args.n}, "
          f"median of {args.repeat}")
    print(f"  ours check_scenario, 1 core      {args.n / t_one:9.1f} scenarios/s "
          f"(V(0), margins, bounds, verdicts included)")
    print(f"  ours check_batch, 1 core         {args.n / t_batch:9.1f} scenarios/s "
          f"({BATCH} scenarios per compiled call, the same verdicts)")
    print(f"  ours run_sweep, {cores} cores         {args.n / t_all:9.1f} scenarios/s "
          "(random scenarios with the sinusoid: a little more work)")
    figures = {"ours check_scenario, 1 core: scenarios per s": args.n / t_one,
               "ours check_batch, 1 core: scenarios per s": args.n / t_batch,
               f"ours run_sweep, {cores} cores: scenarios per s": args.n / t_all}
    for name in ("tsit5", "dopri8"):
        run, compile_s = diffrax_runs(ss, name, tolerances)
        t_jax = timed(run, args.repeat)
        print(f"  diffrax {name:<6} vmap, {cores} cores  {args.n / t_jax:9.1f} scenarios/s "
              f"(compile {compile_s:.1f} s apart)   ours 1 core (batched) / diffrax "
              f"{t_jax / t_batch:5.1f}x, ours {cores} cores / diffrax {t_jax / t_all:5.1f}x "
              "(machine against machine)")
        figures[f"diffrax {name}, {cores} cores: scenarios per s"] = args.n / t_jax
        figures[f"machine against machine, ours / diffrax {name}"] = t_jax / t_all
    print(f"  load average {os.getloadavg()[0]:.2f} at the end (other work slows every figure)")
    write_result("bench_jax", f"kinematic (22)/(26) check, n = {args.n}, median of "
                 f"{args.repeat}", figures, unit="as labelled")


if __name__ == "__main__":
    main()
