"""Benchmark: one experiment-1 run (40 s simulated, continuous mode, rtol 1e-9, atol 1e-11).

Our simulator's compiled integrators (:mod:`pvs_verify.compiled.integrators` on the
casadi-generated closed loop, state and the 7 integrals, output on the 801-point grid): every
method of ``integrators.METHODS`` (bdf, which the default ``integrator = "auto"`` runs, and
dop853); casadi's cvodes on the same loop, and the whole ``simulate_continuous`` call (integration
plus the output signals), against the plain scipy ``solve_ivp`` + numpy implementation of the same
closed loop (:mod:`pvs_verify.numeric.scipy_reference`, state only, no integrals), all measured in
this run. Build and first-call costs are excluded (C compilation, casadi Function build, sympy
lambdify); they are reported separately.

    .venv/bin/python benchmarks/bench_simulate.py [--repeat N]
"""

import argparse
import time

import numpy as np

import casadi as ca

from results import write_result

from pvs_verify.compiled import integrators
from pvs_verify.model.closed_loop import build_loop
from pvs_verify.model.experiments import experiment
from pvs_verify.numeric.scipy_reference import numpy_rhs, solve_reference
from pvs_verify.numeric.simulation import simulate_continuous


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

    loop = build_loop(s)
    key, p, x0 = loop.structure, loop.p, loop.x0
    t_eval = loop.grid
    rtol, atol = loop.rtol, loop.atol
    builds = {}
    for method in integrators.METHODS:
        start = time.perf_counter()
        integrators.library(key, method)
        builds[method] = time.perf_counter() - start
    start = time.perf_counter()
    sys_ = loop.system
    F = ca.integrator("closed_loop", "cvodes", {"x": sys_.x, "t": sys_.t, "p": sys_.p,
                                                "ode": sys_.ode, "quad": sys_.quad},
                      0.0, list(grid), {"abstol": atol, "reltol": rtol, "max_num_steps": 200000,
                                        "quad_err_con": True})
    F(x0=x0, p=p)
    build_casadi = time.perf_counter() - start
    start = time.perf_counter()
    numpy_rhs(s.controller.variant)
    build_numpy = time.perf_counter() - start

    runs = {}
    for method in integrators.METHODS:
        elapsed, (rows, code, stats) = best_of(
            lambda: integrators.integrate(loop, method), args.repeat)
        if code != 0:
            raise SystemExit(f"the compiled {method} stopped: {integrators.STATUS_MESSAGES[code]}")
        runs[method] = (elapsed, rows, stats)
    X = runs["dop853"][1][:, :len(x0)].T
    t_cvodes, Xc = best_of(lambda: np.asarray(F(x0=x0, p=p)["xf"]), args.repeat)
    t_sim, _ = best_of(lambda: simulate_continuous(loop), args.repeat)
    print(f"experiment 1, {s.duration:g} s simulated, variant {s.controller.variant}, "
          f"rtol {rtol:g}, atol {atol:g}, best of {args.repeat}")
    for method, (elapsed, rows, stats) in runs.items():
        counters = ", ".join(f"{k} {v}" for k, v in stats.items())
        print(f"  ours: compiled {method:<11} {1e3 * elapsed:9.3f} ms   (build {builds[method]:.2f} s: "
              f"Functions + C, cached on disk; {counters}; |final state diff| "
              f"{np.abs(rows[-1, :len(x0)] - X[:, -1]).max():.1e})")
    print(f"  ours: casadi cvodes        {1e3 * t_cvodes:9.3f} ms   (build {build_casadi:.2f} s; "
          f"|final state diff| {np.abs(Xc[:, -1] - X[:, -1]).max():.1e})")
    print(f"  ours: simulate_continuous  {1e3 * t_sim:9.3f} ms   (auto: bdf + output signals)")
    figures = {f"compiled {m}": runs[m][0] for m in runs}
    figures.update({"casadi cvodes": t_cvodes, "simulate_continuous (auto)": t_sim})
    for method in ("RK45", "LSODA", "BDF"):
        t_ref, ref = best_of(lambda: solve_reference(s, t_eval=t_eval, method=method),
                             max(1, args.repeat // 2))
        diff = np.abs(ref.y[:, -1] - X[:, -1]).max()
        ratios = ", ".join(f"{m} {t_ref / runs[m][0]:6.1f}x" for m in runs)
        print(f"  scipy solve_ivp {method:<6}     {1e3 * t_ref:9.2f} ms   ratio to {ratios}, "
              f"cvodes {t_ref / t_cvodes:5.1f}x   nfev {ref.nfev}   "
              f"|final state diff| {diff:.1e}"
              + (f"   (lambdify {build_numpy:.2f} s)" if method == "RK45" else ""))
        figures[f"scipy solve_ivp {method}"] = t_ref
    write_result("bench_simulate", "one experiment-1 run (40 s simulated, continuous mode, "
                 "rtol 1e-9, atol 1e-11), build costs excluded, best of the repeats", figures)


if __name__ == "__main__":
    main()
