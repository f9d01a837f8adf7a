"""Benchmark: one controller step (kinematic law (23) + dynamic compensation (30), with
mu_ref_dot by automatic differentiation) per call, three ways, measured in this run:

- the generated C (``pvs_step_proof``) in a C loop, compiled with gcc -O2;
- the same casadi Function called from Python;
- a numpy implementation (the sympy expression of the same step, lambdified to numpy).

    .venv/bin/python benchmarks/bench_codegen.py
"""

import subprocess
import tempfile
import time
from pathlib import Path

import casadi as ca
import numpy as np
import sympy as sp

from pvs_verify.derivations import kinematic, paper, vision
from pvs_verify.derivations import symbols as S
from pvs_verify.derivations.dynamics import compensation_law
from pvs_verify.codegen import BASENAME, generate
from pvs_verify.functions import functions

HERE = Path(__file__).resolve().parent
ARGS = ([-100.0, 200.0], [0.0, 270.0], [0.05, 0.1], [0.1, 0.05], [850.0, 0.2],
        [0.25, 15.0, 70.0, 100.0, 20.0, 30.0, 30.0, 20.0], [70.0, 4.0],
        [0.2604, 0.2509, -0.000499, 0.9965, 0.00263, 1.0768], [0.01, 0.05, 0.03, 0.12])


def numpy_step():
    """The proof variant's step as one numpy function of the features and parameters."""
    mu = sp.Matrix([S.v, S.omega])
    v_T = sp.Matrix([S.vTx, S.vTz])
    mu_ref = kinematic.kinematic_law(kinematic.passivity_output(), paper.Kc_23).subs(
        {S.e1: S.x_m - S.xd1, S.e2: S.d_m - S.xd2})
    xi_rate = vision.image_jacobian() * mu + vision.target_jacobian() * v_T       # (14)
    mu_ref_dot = mu_ref.jacobian([S.x_m, S.d_m]) * xi_rate
    mu_r = compensation_law(mu_ref, mu_ref_dot, paper.H_29, paper.C_29, paper.F_29).subs(
        {S.mu_t1: S.v - mu_ref[0], S.mu_t2: S.omega - mu_ref[1]})
    args = (S.x_m, S.d_m, S.xd1, S.xd2, S.vTx, S.vTz, S.v, S.omega, S.f, S.D,
            *S.kinematic_gains(), S.kc1, S.kc2, *S.th, S.lv, S.kv, S.lw, S.kw)
    fn = sp.lambdify(args, list(mu_r), modules="numpy", cse=True)
    flat = [x for a in ARGS for x in a]
    return lambda: fn(*flat)


def per_call(fn, n):
    start = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - start) / n


def main():
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        generate(out)
        exe = out / "bench_step"
        subprocess.run(["gcc", "-std=c99", "-O2", f"-I{out}", str(HERE / "bench_step.c"),
                        str(out / f"{BASENAME}.c"), "-o", str(exe), "-lm"], check=True)
        runs = [subprocess.run([str(exe)], capture_output=True, text=True,
                               check=True).stdout.strip() for _ in range(5)]
    c_line = min(runs, key=lambda r: float(r.split()[0]))
    step = functions().step["proof"]
    dm_args = [ca.DM(a) for a in ARGS]
    t_casadi = min(per_call(lambda: step(*dm_args), 20000) for _ in range(3))
    np_fn = numpy_step()
    want = np.asarray(step(*ARGS)[0]).ravel()
    assert np.allclose(np_fn(), want, rtol=1e-10), "numpy step disagrees with casadi"
    t_numpy = min(per_call(np_fn, 20000) for _ in range(3))
    c_ns = float(c_line.split()[0])
    print("controller step (proof variant: (23) + mu_ref_dot by AD + (30)), per call")
    print(f"  generated C, C loop       {c_ns:10.1f} ns   best of 5 runs of 2e6 calls")
    print(f"  casadi Function, Python   {1e9 * t_casadi:10.1f} ns   ({1e9 * t_casadi / c_ns:.0f}x C)")
    print(f"  numpy (lambdified sympy)  {1e9 * t_numpy:10.1f} ns   ({1e9 * t_numpy / c_ns:.0f}x C)")


if __name__ == "__main__":
    main()
