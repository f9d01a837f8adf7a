"""Generate, compile warning-free, load back with casadi.external, compare: the round trip."""

import io
import shutil
import subprocess

import casadi as ca
import numpy as np
import pytest

from pvs_verify.cli import main
from pvs_verify.compiled.codegen import BASENAME, controller_functions

STRICT = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O2"]
pytestmark = [pytest.mark.needs_cc,
              pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc not available")]


@pytest.fixture(scope="module")
def library(tmp_path_factory):
    out = tmp_path_factory.mktemp("c")
    assert main(["codegen", "--out", str(out)], out=io.StringIO()) == 0
    src = out / f"{BASENAME}.c"
    lib = out / f"lib{BASENAME}.so"
    for extra in (["-fPIC", "-shared", "-o", str(lib)], ["-c", "-o", str(out / "p.o")]):
        proc = subprocess.run(["gcc", *STRICT, str(src), *extra, "-lm"], capture_output=True,
                              text=True)
        assert proc.returncode == 0 and proc.stderr == "", proc.stderr
    return lib


def test_header_documents_every_function(library):
    header = (library.parent / f"{BASENAME}.h").read_text()
    for name in controller_functions():
        assert f" * {name}: work sizes" in header
        assert f"int {name}(" in header
    assert "malloc" not in (library.parent / f"{BASENAME}.c").read_text()


def random_input(name, rng):
    """A seeded point of the valid domain for an input, by its name."""
    draws = {
        "xi": lambda: [rng.uniform(-320, 320), rng.uniform(20, 600)],
        "xi_d": lambda: [rng.uniform(-50, 50), rng.uniform(100, 300)],
        "v_T": lambda: rng.uniform(-1, 1, 2),
        "camera": lambda: [rng.uniform(300, 1500), rng.uniform(0.05, 0.5)],
        "gains": lambda: rng.uniform(0.1, 100, 8), "Kc": lambda: rng.uniform(1, 100, 2),
        "mu": lambda: rng.uniform(-1, 1, 2), "mu_ref": lambda: rng.uniform(-1, 1, 2),
        "mu_ref_dot": lambda: rng.uniform(-2, 2, 2),
        "theta": lambda: [0.2604, 0.2509, -0.000499, 0.9965, 0.00263, 1.0768],
        "compensation": lambda: rng.uniform(0.005, 0.5, 4),
        "x": lambda: rng.uniform(-5, 5, 2), "v": lambda: rng.uniform(-1, 1, 2),
        "z": lambda: rng.uniform(-5, 5, 2), "T": lambda: rng.uniform(0.01, 0.1),
        "alpha": lambda: rng.uniform(0.1, 1.9), "beta": lambda: rng.uniform(0.01, 0.2),
    }
    return draws[name]()


@pytest.mark.parametrize("name", list(controller_functions()))
def test_compiled_functions_equal_the_python_ones(library, name):
    py = controller_functions()[name]
    c = ca.external(name, str(library))
    assert [c.name_in(i) for i in range(c.n_in())] == py.name_in()
    assert [c.name_out(i) for i in range(c.n_out())] == py.name_out()
    rng = np.random.default_rng(11)
    worst = 0.0
    for _ in range(1000):
        args = [random_input(n, rng) for n in py.name_in()]
        want, got = py.call(args), c.call(args)
        for a, b in zip(want, got):
            a, b = np.asarray(a).ravel(), np.asarray(b).ravel()
            rel = np.abs(a - b) / np.maximum(np.abs(a), 1e-300)
            worst = max(worst, rel.max())
    assert worst <= 1e-12


@pytest.mark.parametrize("number", [1, 2])
def test_closed_loop_with_the_compiled_controller_matches(library, number):
    """Experiment 1 and 2 (sampled, 10 Hz) with pvs_step_proof from the C library in the loop."""
    from pvs_verify.model.experiments import experiment
    from pvs_verify.numeric.simulation import simulate

    s = experiment(number).with_(simulation={"mode": "sampled"}, duration=20.0)
    python = simulate(s)
    compiled = simulate(s, controller=ca.external("pvs_step_proof", str(library)))
    assert compiled.status == python.status
    np.testing.assert_allclose(compiled.state, python.state, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(compiled.mu_r, python.mu_r, rtol=1e-10, atol=1e-14)


def test_closed_loop_program_reproduces_the_python_simulation(library, tmp_path):
    """pvs_closed_loop.c (generated controller + RK4 plant in C) against the Python sampled
    simulation of experiment 1 at the same 0.1 s period, row by row."""
    import csv

    from pvs_verify.model.experiments import experiment
    from pvs_verify.numeric.simulation import simulate

    exe = tmp_path / "closed_loop"
    proc = subprocess.run(["gcc", *STRICT, f"-I{library.parent}",
                           str(library.parent / "pvs_closed_loop.c"),
                           str(library.parent / f"{BASENAME}.c"), "-o", str(exe), "-lm"],
                          capture_output=True, text=True)
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr
    run = subprocess.run([str(exe), "30", "0.1"], capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stderr
    rows = list(csv.DictReader(io.StringIO(run.stdout)))
    c_state = np.array([[float(r[k]) for k in ("x", "y", "heading", "v", "omega")] for r in rows])
    s = experiment(1).with_(duration=30.0, camera={"period": 0.1}, controller={"period": 0.1},
                            simulation={"mode": "sampled"})
    py = simulate(s)
    assert py.success and len(rows) == len(py.t) == 301
    np.testing.assert_allclose([float(r["t"]) for r in rows], py.t, atol=1e-12)
    # RK4 at 1 ms against cvodes at rtol 1e-9: the two plants agree to ~1e-9.
    np.testing.assert_allclose(c_state, py.state, rtol=0, atol=1e-8)
    c_cmd = np.array([[float(r["v_r"]), float(r["omega_r"])] for r in rows])
    np.testing.assert_allclose(c_cmd, py.mu_r, rtol=0, atol=1e-8)


USER_K = {"K11": "k1/(a1 + xi_tilde_1**2 + xi_tilde_2**2)**1.5",
          "K22": "k2/(a1 + xi_tilde_1**2 + xi_tilde_2**2)**1.5",
          "gains": {"k1": 3e5, "k2": 3e6, "a1": 100.0}}


@pytest.mark.parametrize("number, controller", [
    (1, {"variant": "proof"}),            # the geometry ends this run: the C ends it too
    (2, {"variant": "repaired", "gains": {"k1": 0.8, "k2": 115.0}}),
    (3, {"variant": "printed", "period": 0.01}),
    (2, {"variant": "proof", **USER_K, "name": "radial"}),
])
def test_each_controller_s_closed_loop_is_reproduced_in_c(tmp_path, number, controller):
    """The scenario's own controller (PVS_STEP), a moving target, the robot's limits."""
    from pvs_verify.numeric.c_closed_loop import reproduce_generated
    from pvs_verify.model.experiments import experiment

    gains = {**experiment(number).controller.gains, **controller.pop("gains", {})}
    s = experiment(number).with_(controller={**controller, "gains": gains},
                                 robot={"limits": True}, duration=25.0)
    record = reproduce_generated(s, tmp_path)
    assert record["agree"] is True, record["message"]
    assert record["rows"][0] == record["rows"][1] > 0
    assert record["state_error"] < 1e-7
    law = s.controller.law
    step = "pvs_step_user" if s.controller.custom else f"pvs_step_{law}"
    assert f"#define PVS_STEP {step}\n" in (tmp_path / "pvs_params.h").read_text()


def test_a_closed_loop_that_differs_in_c_is_reported_as_differing(tmp_path):
    """The check can fail: the C run with another gain in pvs_params.h, and a program that
    does not build warning-free."""
    from pvs_verify.numeric import c_closed_loop
    from pvs_verify.compiled.codegen import generate
    from pvs_verify.model.experiments import experiment

    s = experiment(2).with_(duration=10.0)
    generate(str(tmp_path), s)
    params = tmp_path / "pvs_params.h"
    text = params.read_text()
    k1 = repr(float(s.controller.gains["k1"]))
    gains = next(line for line in text.splitlines() if line.lstrip().startswith("/* gains:"))
    params.write_text(text.replace(gains, gains.replace(f"*/ {k1},", f"*/ {k1}1,")))
    assert params.read_text() != text
    record = c_closed_loop.reproduce(s, tmp_path)
    assert record["agree"] is False and record["state_error"] > c_closed_loop.TOLERANCE
    program = tmp_path / "pvs_closed_loop.c"
    program.write_text(program.read_text().replace("int k, j;", "int k, j, unused;"))
    with pytest.raises(c_closed_loop.ClosedLoopError, match="unused"):
        c_closed_loop.build_program(tmp_path)


def test_ctypes_call_matches(library):
    """The plain C ABI: arg/res pointer arrays and a work array, called through ctypes."""
    import ctypes

    lib = ctypes.CDLL(str(library))
    py = controller_functions()["pvs_step_printed"]
    dbl_p = ctypes.POINTER(ctypes.c_double)
    fn = lib.pvs_step_printed
    fn.restype = ctypes.c_int
    fn.argtypes = [ctypes.POINTER(dbl_p), ctypes.POINTER(dbl_p), ctypes.c_void_p, dbl_p,
                   ctypes.c_int]
    rng = np.random.default_rng(5)
    for _ in range(200):
        args = [np.ascontiguousarray(random_input(n, rng), dtype=float).ravel()
                for n in py.name_in()]
        outs = [np.zeros(py.numel_out(i)) for i in range(py.n_out())]
        arg = (dbl_p * len(args))(*[a.ctypes.data_as(dbl_p) for a in args])
        res = (dbl_p * len(outs))(*[o.ctypes.data_as(dbl_p) for o in outs])
        work = np.zeros(py.sz_w())
        assert fn(arg, res, None, work.ctypes.data_as(dbl_p), 0) == 0
        for o, want in zip(outs, py.call(args)):
            np.testing.assert_allclose(o, np.asarray(want).ravel(), rtol=1e-12, atol=1e-300)


def test_reproduce_generated_says_not_decided_without_a_compiler_and_not_reproduced_on_a_warning(
        tmp_path, monkeypatch):
    from pvs_verify.numeric import c_closed_loop
    from pvs_verify.model.experiments import experiment

    s = experiment(2).with_(duration=2.0)
    monkeypatch.setenv("CC", "no-such-cc")
    record = c_closed_loop.reproduce_generated(s, tmp_path / "a")
    assert record["agree"] is None and "no C compiler 'no-such-cc'" in record["message"]
    monkeypatch.delenv("CC")
    real = c_closed_loop.generate

    def with_a_warning(folder, *args):
        paths = real(folder, *args)
        program = tmp_path / "b" / "pvs_closed_loop.c"
        program.write_text(program.read_text().replace("int k, j;", "int k, j, unused;"))
        return paths

    monkeypatch.setattr(c_closed_loop, "generate", with_a_warning)
    record = c_closed_loop.reproduce_generated(s, tmp_path / "b")
    assert record["agree"] is False and record["message"].startswith("did not build or run: ")
    assert "unused" in record["message"]
