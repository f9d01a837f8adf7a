"""Generate, compile warning-free, load back with casadi.external, compare: the round trip."""

import io
import shutil
import subprocess

import casadi as ca
import numpy as np
import pytest

from pvs_verify.cli import main
from pvs_verify.codegen import BASENAME, controller_functions

STRICT = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O2"]
pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc not available")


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


@pytest.mark.parametrize("name", ["pvs_kinematic_proof", "pvs_kinematic_printed",
                                  "pvs_dynamic_compensation", "pvs_alpha_beta_step"])
def test_compiled_functions_equal_the_python_ones(library, name):
    py = controller_functions()[name]
    c = ca.external(name, str(library))
    assert [c.name_in(i) for i in range(c.n_in())] == py.name_in()
    rng = np.random.default_rng(11)
    worst = 0.0
    for _ in range(1000):
        if name.startswith("pvs_kinematic"):
            args = [[rng.uniform(-320, 320), rng.uniform(20, 600)],
                    [rng.uniform(-50, 50), rng.uniform(100, 300)], rng.uniform(-1, 1, 2),
                    [rng.uniform(300, 1500), rng.uniform(0.05, 0.5)],
                    rng.uniform(0.1, 100, 8), rng.uniform(1, 100, 2)]
        elif name == "pvs_alpha_beta_step":
            args = [rng.uniform(-5, 5, 2), rng.uniform(-1, 1, 2), rng.uniform(-5, 5, 2),
                    rng.uniform(0.01, 0.1), rng.uniform(0.1, 1.9), rng.uniform(0.01, 0.2)]
        else:
            args = [rng.uniform(-1, 1, 2), rng.uniform(-1, 1, 2), rng.uniform(-2, 2, 2),
                    [0.2604, 0.2509, -0.000499, 0.9965, 0.00263, 1.0768],
                    rng.uniform(0.005, 0.5, 4)]
        for a, b in zip(py(*args) if py.n_out() > 1 else [py(*args)],
                        c(*args) if c.n_out() > 1 else [c(*args)]):
            a, b = np.asarray(a).ravel(), np.asarray(b).ravel()
            rel = np.abs(a - b) / np.maximum(np.abs(a), 1e-300)
            worst = max(worst, rel.max())
    assert worst <= 1e-12
