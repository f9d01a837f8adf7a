"""Tests aimed at the places where a check could be wrong and the rest of the suite pass: too
few sample points in the symbolic equality, a wrong epsilon or V(0) wired into the margins,
numbers drifting from their published source, a sweep's worst case, and the generated C
compared only with the Functions it was generated from."""

import io
import re
import shutil
import subprocess
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
import sympy as sp

from derivations import paper_numbers
from derivations import kinematic, paper
from derivations import symbols as S
from derivations.equality import PHYSICAL, compare

ROOT = Path(__file__).resolve().parents[1]


# --------------------------------------------------------------- symbolic equality

def test_one_point_cannot_tell_abs_x_from_x_but_compare_does():
    """|xi~_1| and xi~_1 agree at every positive point: with one sample point some seeds call
    them equal; compare's default finds the difference for every seed."""
    one_point = [compare(sp.Abs(S.e1), S.e1, n=1, seed=seed, exact=False).equal
                 for seed in range(20)]
    assert True in one_point and False in one_point
    for seed in range(20):
        c = compare(sp.Abs(S.e1), S.e1, seed=seed)
        assert c.equal is False and float(c.point["xitilde_1"]) < 0


def test_compare_finds_a_difference_confined_to_half_the_domain_in_a_matrix_entry():
    wrong = sp.Matrix(paper.K_55)
    wrong[0, 0] = paper.K_55[0, 0].subs(sp.Abs(S.e1), S.e1)      # |xi~_1| typed as xi~_1
    c = compare(paper.K_55, wrong, domain=PHYSICAL)
    assert c.equal is False and c.entry == (0, 0)


# --------------------------------------------------------------- margins rebuilt independently

@pytest.fixture(scope="module")
def exp2_runs():
    """Experiment 2 (proof variant) in each setting: the checker's verdicts and, for the
    rebuild, the run at the scenario's tolerances and V(0) from the symbolic line integral."""
    from pvs_verify.model.closed_loop import build_loop
    from pvs_verify.model.experiments import experiment
    from pvs_verify.model.numeric_claims import SETTINGS
    from pvs_verify.numeric.checker import check_scenario
    from pvs_verify.numeric.simulation import simulate_continuous

    s = experiment(2)
    verdicts = {v.id: v for v in check_scenario(s)}
    runs = {name: simulate_continuous(build_loop(s.with_(**st.overrides)), full=False)
            for name, st in SETTINGS.items()}
    e0 = runs["kinematic"].signals["xi_tilde"][0]
    values = kinematic.numbers(paper.K_55.free_symbols | {S.xd1, S.xd2},
                               {**paper_numbers.PAPER_GAINS, "xi_d1": 0.0, "xi_d2": 170.0})
    V0 = float(kinematic.storage_line_integral(paper.K_55, tuple(e0), [], values))
    return verdicts, runs, V0


def test_every_inequality_margin_rebuilt_from_the_runs_integrals(exp2_runs):
    """Each margin, typed here from the paper's statement with eps = lambda_min(Kc) = 4 of
    Section 5 and V(0) from the symbolic line integral, equals the checker's within its bound
    (a wrong epsilon, coefficient or V(0) in the checker would not)."""
    verdicts, runs, V0 = exp2_runs
    eps = 4.0
    q = {name: r.integrals for name, r in runs.items()}
    k, d, e = q["kinematic"], q["dynamic"], q["estimated"]
    lam = np.minimum.accumulate(runs["estimated"].signals["lambda_M"].ravel())
    rebuilt = {
        "ineq.22": np.min(k["supply"] + V0),
        "ineq.26": np.min(V0 / eps - k["v_sq"]),
        "ineq.43": np.min(V0 + np.sqrt(np.maximum(d["v_sq"] * d["mu_tilde_sq"], 0))
                          - eps * d["v_sq"]),
        "ineq.53": np.min(e["w_sq"] / eps ** 2 + V0 - e["v_sq"]),
        "ineq.53.corrected": np.min(e["w_sq"] / eps ** 2 + 2 * V0 / eps - e["v_sq"]),
        "ineq.54": np.min(e["w_sq"] / (lam * eps ** 2) + V0 - e["xi_tilde_sq"]),
        "ineq.54.corrected": np.min((e["w_sq"] / eps ** 2 + 2 * V0 / eps) / lam
                                    - e["xi_tilde_sq"]),
    }
    for claim, margin in rebuilt.items():
        v = verdicts[claim]
        assert abs(v.margin - margin) <= v.error_bound + 1e-12 * abs(margin), claim
    # The rule catches a wrong epsilon: with eps = 70 (the other entry of Kc) (26) moves far.
    assert abs(np.min(V0 / 70.0 - k["v_sq"]) - verdicts["ineq.26"].margin) > \
        1e3 * verdicts["ineq.26"].error_bound


# --------------------------------------------------------------- numbers against their sources

def test_the_paper_numbers_are_those_printed_in_section_5():
    """Morales, Roberti, Toibero, Carelli, Section 5, as transcribed in docs/conventions.md."""
    assert paper_numbers.PAPER_GAINS == {"k1": 0.25, "k2": 15.0, "a1": 70.0, "a2": 100.0, "b1": 20.0,
                                   "b2": 30.0, "c1": 30.0, "c2": 20.0}
    assert paper_numbers.PAPER_KC == (70.0, 4.0)
    assert paper_numbers.PAPER_CAMERA["f"] == 850.0
    assert paper_numbers.PAPER_CAMERA["D"] == pytest.approx(270 * 0.63 / 850, rel=1e-3)
    assert paper_numbers.PAPER_XI_D == (0.0, 270.0)
    assert paper_numbers.PAPER_COMPENSATION == {"l_v": 0.01, "k_v": 0.05, "l_omega": 0.03,
                                          "k_omega": 0.12}


def test_the_identified_parameters_are_their_published_tables():
    """theta_1..theta_6 of the Pioneer 3-DX: with a laser, F. N. Martins et al. (2009); without,
    F. N. Martins and A. S. Brandao (IntechOpen, 2018), as listed in docs/conventions.md."""
    assert paper_numbers.PIONEER_PARAMETERS == {
        "martins2009": (0.2604, 0.2509, -0.000499, 0.9965, 0.00263, 1.0768),
        "martins2018": (0.5338, 0.2168, -0.0134, 0.9560, -0.0843, 1.0590)}
    assert paper_numbers.PIONEER_MAX_SPEED == 1.2 and paper_numbers.PIONEER_MAX_TURN_RATE == \
        pytest.approx(np.radians(300), rel=1e-4)


def test_the_documentation_lists_the_same_numbers():
    """docs/conventions.md, the repository's record of the sources, and paper_numbers.py agree."""
    doc = (ROOT / "docs" / "conventions.md").read_text(encoding="utf-8")
    for name, theta in paper_numbers.PIONEER_PARAMETERS.items():
        match = re.search(rf"`{name}`.*?\\theta = \(([^)]*)\)", doc, re.S)
        assert match, name
        assert tuple(float(x) for x in match.group(1).split(",")) == theta
    for key, value in paper_numbers.PAPER_GAINS.items():       # k1 as $k_1 = 0.25$
        assert re.search(rf"\${key[0]}_{key[1:]} = {value:g}\$", doc), key
    assert "$K_c = \\operatorname{diag}(70, 4)$" in doc and "$f = 850$ px" in doc


# --------------------------------------------------------------- a sweep's worst case

def test_the_sweeps_worst_case_is_the_minimum_over_its_scenarios_checked_one_by_one():
    from pvs_verify.numeric.checker import check_scenario
    from pvs_verify.model.scenario import Scenario
    from pvs_verify.studies.sweep import random_scenario, run_sweep

    base, ids = Scenario(duration=10.0), ["ineq.22", "ineq.26", "conv.error"]
    sweep = run_sweep(6, 13, base, ids, workers=2, progress=None)
    each = [check_scenario(random_scenario(base, 13, i), ids) for i in range(6)]
    for claim in ids:
        margins = [v.margin for vs in each for v in vs if v.id == claim]
        assert sweep.worst[claim][0] == min(margins)
        assert sweep.worst[claim][3] == random_scenario(base, 13, int(np.argmin(margins)))


# --------------------------------------------------------------- the generated C, independently

@pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc not available")
def test_the_generated_controller_step_equals_the_lambdified_sympy_law(tmp_path):
    """The C of pvs_step_proof against the law assembled in sympy and lambdified to numpy
    (scipy_reference.numpy_step: (23), mu_ref_dot along (14), (30)), not against the casadi
    Functions
    the C was generated from."""
    from pvs_verify.cli import main
    from pvs_verify.compiled.codegen import BASENAME
    from pvs_verify.numeric.scipy_reference import numpy_step

    assert main(["codegen", "--out", str(tmp_path)], out=io.StringIO()) == 0
    lib = tmp_path / "libpvs.so"
    subprocess.run(["gcc", "-std=c99", "-O2", "-fPIC", "-shared", str(tmp_path / f"{BASENAME}.c"),
                    "-o", str(lib), "-lm"], check=True)
    step = ca.external("pvs_step_proof", str(lib))
    law = numpy_step("proof")
    rng = np.random.default_rng(21)
    for _ in range(50):
        args = ([rng.uniform(-300, 300), rng.uniform(40, 500)], [rng.uniform(-40, 40), 170.0],
                rng.uniform(-0.3, 0.3, 2), rng.uniform(-0.5, 0.5, 2), [850.0, 0.2],
                np.array(list(paper_numbers.PAPER_GAINS.values())) * rng.uniform(0.5, 2, 8),
                [70.0, 4.0], paper_numbers.PIONEER_PARAMETERS["martins2009"],
                list(paper_numbers.PAPER_COMPENSATION.values()))
        c_value = np.asarray(step(*args)[0]).ravel()
        np.testing.assert_allclose(c_value, law(*args), rtol=1e-9, atol=1e-12)
