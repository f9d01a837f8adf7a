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

from results import write_result

from derivations.controller_choices import Variant
from pvs_verify.compiled.codegen import BASENAME, generate
from pvs_verify.model.casadi_functions import functions
from pvs_verify.numeric.scipy_reference import numpy_step as reference_step

HERE = Path(__file__).resolve().parent
ARGS = ([-100.0, 200.0], [0.0, 270.0], [0.05, 0.1], [0.1, 0.05], [850.0, 0.2],
        [0.25, 15.0, 70.0, 100.0, 20.0, 30.0, 30.0, 20.0], [70.0, 4.0],
        [0.2604, 0.2509, -0.000499, 0.9965, 0.00263, 1.0768], [0.01, 0.05, 0.03, 0.12])


def numpy_step():
    """The proof variant's step as one numpy function (``scipy_reference.numpy_step``)."""
    step = reference_step(Variant.PROOF)
    flat = step.flatten(*ARGS)
    return lambda: step.lambdified(*flat)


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
    write_result("bench_codegen", "one controller step of the proof variant ((23), mu_ref_dot "
                 "by AD, (30)) per call", {"generated C (gcc -O2)": c_ns,
                                           "casadi Function from Python": 1e9 * t_casadi,
                                           "numpy (lambdified sympy)": 1e9 * t_numpy},
                 unit="time per call [ns]")


if __name__ == "__main__":
    main()
