"""The generated controller on a microcontroller: it builds for a Cortex-M4 with warnings as
errors and needs nothing from outside but math.h and the compiler's helpers; the check of what
it needs fails on a source that allocates or prints."""

import io

import pytest

from pvs_verify.compiled import embedded
from pvs_verify.cli import main
from pvs_verify.compiled.codegen import generate
from pvs_verify.model.scenario import load_scenario


def test_only_math_h_and_the_compilers_helpers_are_allowed():
    needed = ["tanh", "sqrtf", "__aeabi_dadd", "memcpy", "malloc", "printf", "abort", "free"]
    assert embedded.disallowed(needed) == ["abort", "free", "malloc", "printf"]
    assert embedded.disallowed(["tanh", "__aeabi_ddiv", "memset"]) == []


@pytest.mark.parametrize("scenario", [None, "examples/user_controller.toml"])
def test_the_generated_controller_builds_for_a_cortex_m4_within_the_contract(
        arm_gcc, tmp_path, scenario):
    paths = generate(tmp_path, load_scenario(scenario) if scenario else None)
    report = embedded.build_firmware(paths["c"])
    assert report["disallowed"] == [] and "tanh" in report["undefined"]
    assert 4_000 < report["flash"] < 64_000 and report["ram"] == 0
    assert report["stack"]["pvs_step_proof"] > 0
    if scenario:
        assert report["stack"]["pvs_step_user"] > 0


def test_the_check_fails_on_a_source_that_allocates_prints_or_warns(arm_gcc, tmp_path):
    bad = tmp_path / "bad.c"
    bad.write_text("#include <stdio.h>\n#include <stdlib.h>\n"
                   "double *f(int n) { double *p = malloc(n * sizeof *p); printf(\"%d\", n); "
                   "return p; }\n")
    assert embedded.build_firmware(str(bad))["disallowed"] == ["malloc", "printf"]
    warns = tmp_path / "warns.c"
    warns.write_text("int g(int a) { int unused; return a; }\n")
    with pytest.raises(embedded.EmbeddedError, match="unused"):
        embedded.build_firmware(str(warns))


def test_codegen_cortex_m4_reports_and_a_missing_cross_compiler_is_exit_2(
        arm_gcc, tmp_path, monkeypatch, capsys):
    out = io.StringIO()
    assert main(["codegen", "--out", str(tmp_path / "c"), "--cortex-m4"], out=out) == 0
    text = out.getvalue()
    assert "flash" in text and "outside the contract nothing" in text
    monkeypatch.setattr(embedded, "COMPILER", "arm-none-eabi-gcc-missing")
    assert main(["codegen", "--out", str(tmp_path / "d"), "--cortex-m4"],
                out=io.StringIO()) == 2
    err = capsys.readouterr().err
    assert "--cortex-m4: arm-none-eabi-gcc-missing not found" in err and err.count("\n") == 1
    assert not (tmp_path / "d" / "pvs_controller.c").exists()


#: The casadi version the docs' Cortex-M4 numbers were measured with (another version
#: generates slightly different code, so there only the numbers' form is compared).
README_CASADI = "3.8.2"


def test_the_docs_show_the_real_cortex_m4_report(arm_gcc, tmp_path):
    import re
    from pathlib import Path

    import casadi

    page = (Path(__file__).resolve().parents[1] / "docs" / "codegen.md").read_text()
    assert f"casadi {README_CASADI}" in page
    block = page.split("$ pvs-verify codegen --out build/m4 --cortex-m4\n", 1)[1]
    shown = block.split("```", 1)[0].strip().splitlines()
    out = io.StringIO()
    assert main(["codegen", "--out", str(tmp_path / "m4"), "--cortex-m4"], out=out) == 0
    real = out.getvalue().replace(str(tmp_path / "m4"), "build/m4").splitlines()
    if casadi.__version__ != README_CASADI:
        shown, real = ([re.sub(r"\d", "#", line) for line in lines] for lines in (shown, real))
    assert shown == real


def _largest_deviation(step, reference, scenario):
    """Largest relative deviation of mu_r from ``step`` against ``reference`` along the
    scenario's sampled run (the double-precision loop's inputs at every frame)."""
    import numpy as np

    from pvs_verify.model.closed_loop import parameters
    from pvs_verify.numeric.simulation import simulate

    run, p = simulate(scenario), parameters(scenario)
    worst = 0.0
    for k in range(len(run.t)):
        sig = {name: run.signals[name][k] for name in ("xi", "v_T_used", "mu")}
        args = [sig["xi"], p["xi_d"], sig["v_T_used"], sig["mu"], p["camera"], p["gains"],
                p["Kc"], p["theta"], p["compensation"]]
        want = np.asarray(reference(*args)[0]).ravel()
        got = step(*args)[0]
        worst = max(worst, float(np.max(np.abs(got - want) / np.maximum(np.abs(want), 1e-6))))
    return worst


@pytest.mark.slow
def test_single_precision_stays_within_1e_4_of_double_along_the_experiments(tmp_path):
    import shutil

    from pvs_verify.compiled.codegen import controller_functions
    from pvs_verify.model.experiments import experiment

    if shutil.which("cc") is None:
        pytest.skip("no host C compiler")
    paths = generate(tmp_path)
    fns = controller_functions()
    for variant in ("proof", "printed"):
        name = f"pvs_step_{variant}"
        step = embedded.single_precision(paths["c"], name, fns[name])
        for n in (1, 2, 3):
            s = experiment(n).with_(controller={"variant": variant},
                                    simulation={"mode": "sampled"})
            assert _largest_deviation(step, fns[name], s) < 1e-4, (variant, n)
    # The comparison fails on a wrong reference: the same step against gains 1% off.
    import casadi as ca

    ref = fns["pvs_step_proof"]
    args = ref.sx_in()
    off = ca.Function("off", args, ref.call([*args[:5], 1.01 * args[5], *args[6:]]))
    step = embedded.single_precision(paths["c"], "pvs_step_proof", fns["pvs_step_proof"])
    s = experiment(2).with_(duration=5.0, simulation={"mode": "sampled"})
    assert _largest_deviation(step, off, s) > 1e-3
