"""Benchmark: one experiment-1 run (40 s simulated, continuous mode, rtol 1e-9, atol 1e-11).

Our simulator (casadi cvodes on the closed-loop Functions, one integrator call over the 801-point
output grid) against the plain scipy ``solve_ivp`` + numpy implementation of the same closed loop
(:mod:`pvs_verify.reference`), both measured in this run. Build and first-call costs are excluded
from both (casadi Function build, sympy lambdify); they are reported separately.

    .venv/bin/python benchmarks/bench_simulate.py [--repeat N]
"""

import argparse
import time

import numpy as np

from pvs_verify.closed_loop import initial_state, parameter_vector
from pvs_verify.experiments import experiment
from pvs_verify.reference import numpy_rhs, solve_reference
from pvs_verify.simulate import _integrator


def best_of(fn, repeat):
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - start)
    return min(times), out


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeat", type=int, default=10)
    args = ap.parse_args()
    s = experiment(1)
    dt, n = s.simulation.output_step, int(round(s.duration / s.simulation.output_step))
    grid = tuple(np.arange(1, n + 1) * dt)

    start = time.perf_counter()
    F = _integrator((s.controller.variant, s.robot.dynamics, s.estimator.kind, s.camera.model),
                    grid, s.simulation.rtol, s.simulation.atol)
    p, x0 = parameter_vector(s), initial_state(s)
    F(x0=x0, p=p)
    build_casadi = time.perf_counter() - start
    start = time.perf_counter()
    numpy_rhs(s.controller.variant)
    build_numpy = time.perf_counter() - start

    t_ours, X = best_of(lambda: np.asarray(F(x0=x0, p=p)["xf"]), args.repeat)
    t_eval = np.arange(n + 1) * dt
    print(f"experiment 1, {s.duration:g} s simulated, variant {s.controller.variant}, "
          f"rtol {s.simulation.rtol:g}, atol {s.simulation.atol:g}, best of {args.repeat}")
    print(f"  casadi cvodes (ours)        {1e3 * t_ours:9.2f} ms   (build {build_casadi:.2f} s)")
    for method in ("RK45", "LSODA", "BDF"):
        t_ref, ref = best_of(lambda: solve_reference(s, t_eval=t_eval, method=method),
                             max(1, args.repeat // 2))
        diff = np.abs(ref.y[:, -1] - X[:, -1]).max()
        print(f"  scipy solve_ivp {method:<6}      {1e3 * t_ref:9.2f} ms   ratio "
              f"{t_ref / t_ours:6.1f}x   nfev {ref.nfev}   |final state diff| {diff:.1e}"
              + (f"   (lambdify {build_numpy:.2f} s)" if method == "RK45" else ""))


if __name__ == "__main__":
    main()
