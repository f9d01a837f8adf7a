"""The inequality checker: V(0), the verdict logic on curves that violate or satisfy each
inequality, and the verdicts on real trajectories."""

import types

import numpy as np
import pytest

from derivations import kinematic, paper
from derivations.paper_numbers import PAPER_GAINS
from pvs_verify.model.closed_loop import INTEGRAL_NAMES
from pvs_verify.model.experiments import experiment
from pvs_verify.model.closed_loop import parameters
from pvs_verify.model.casadi_functions import functions
from pvs_verify.model.numeric_claims import SETTINGS
from pvs_verify.numeric.checker import (NUMERIC_IDS, ROUNDING, check_scenario, inequality_verdict,
                                        margins, storage_at_start, trajectory_sides)


def test_storage_at_start_matches_the_symbolic_line_integral():
    s = experiment(1)
    e0 = (-226.6666666666667, 113.33333333333333 - 270.0)
    value, err = storage_at_start(s, e0)
    values = kinematic.numbers(paper.K_55.free_symbols | {kinematic.xd1, kinematic.xd2},
                               {**PAPER_GAINS, **kinematic.PAPER_NUMBERS})
    exact = kinematic.storage_line_integral(paper.K_55, e0, [], values)
    assert err < 1e-12 * value
    assert abs(value - float(exact)) < 1e-10 * value


def test_storage_at_start_handles_the_sign_change_of_x_m():
    s = experiment(1).with_(controller={"xi_d": (50.0, 270.0)})
    value, err = storage_at_start(s, (-120.0, -60.0))       # x_m crosses 0 at r = 5/12
    values = kinematic.numbers(paper.K_55.free_symbols | {kinematic.xd1, kinematic.xd2},
                               {**PAPER_GAINS, **kinematic.PAPER_NUMBERS,
                                "xi_d1": 50.0})
    # The same straight segment, split where |x_m| has its kink so mpmath integrates smooth parts.
    exact = kinematic.storage_line_integral(paper.K_55, (-120.0, -60.0), [(-50.0, -25.0)], values)
    assert abs(value - float(exact)) < 1e-10 * value


def fake_result(integrals, n=5, success=True):
    s = experiment(2)
    xi = np.tile([0.0, 170.0], (n, 1)) + np.linspace(10, 0, n)[:, None]
    return types.SimpleNamespace(
        scenario=s, t=np.linspace(0, 4, n), status=0 if success else 1, success=success,
        message="reached the end of the simulation" if success else "target left the field of view",
        signals={"xi": xi, "lambda_M": lambda_at(s, xi)}, integrals=integrals)


def lambda_at(s, xi):
    """lambda_min(M) at the feature rows ``xi``, as the simulator's signals carry it."""
    fn = functions().lambda_min_M[s.controller.variant]
    n = parameters(s)
    return np.array([float(fn(x, n["xi_d"], n["gains"], n["camera"])) for x in xi])


def curves_for(values):
    base = {k: np.zeros(5) for k in INTEGRAL_NAMES}
    base.update({k: np.asarray(v, dtype=float) for k, v in values.items()})
    return base


V0, EPS = 1.0, 4.0
# For each inequality: integrals that violate it, and integrals that satisfy it with margin.
CASES = {
    "ineq.22": ({"supply": [0, -0.5, -1.5, -2, -2]}, {"supply": [0, -0.1, -0.2, -0.3, -0.3]}),
    "ineq.26": ({"v_sq": [0, 0.1, 0.5, 1, 1]}, {"v_sq": [0, 0.01, 0.02, 0.1, 0.1]}),
    "ineq.43": ({"v_sq": [0, 1, 2, 3, 3], "mu_tilde_sq": [0, 0, 0, 0, 0]},
                {"v_sq": [0, 0.1, 0.1, 0.1, 0.1], "mu_tilde_sq": [0, 1, 1, 1, 1]}),
    "ineq.53": ({"v_sq": [0, 1, 2, 3, 3]}, {"v_sq": [0, 0.1, 0.2, 0.2, 0.2]}),
    "ineq.53.corrected": ({"v_sq": [0, 1, 2, 3, 3]}, {"v_sq": [0, 0.1, 0.2, 0.2, 0.2]}),
    "ineq.54": ({"xi_tilde_sq": [0, 10, 20, 30, 30]}, {"xi_tilde_sq": [0, 0.1, 0.2, 0.3, 0.3]}),
    "ineq.54.corrected": ({"xi_tilde_sq": [0, 1e12, 2e12, 3e12, 3e12]},
                          {"xi_tilde_sq": [0, 1, 2, 3, 3]}),
}


@pytest.mark.parametrize("claim_id", list(CASES))
def test_each_inequality_fails_on_a_violating_trajectory_and_passes_on_a_good_one(claim_id):
    bad, good = CASES[claim_id]
    for values, want in ((bad, "fail"), (good, "pass")):
        r = fake_result(curves_for(values))
        curves, _ = margins(r, V0, EPS)
        v = inequality_verdict(claim_id, r.scenario, curves[claim_id], curves[claim_id], 0.0, r, {})
        assert v.status == want, (claim_id, want, v.margin)
        assert v.kind == "numeric" and v.error_bound == pytest.approx(ROUNDING * abs(v.margin))


def test_margin_inside_the_error_bound_is_inconclusive():
    r = fake_result(curves_for({"v_sq": [0, 0.1, 0.2, 0.25 - 1e-9, 0.25 - 1e-9]}))
    fine, _ = margins(r, V0, EPS)
    coarse = {k: c - 1e-6 for k, c in fine.items()}           # the minimum moves by 1e-6
    v = inequality_verdict("ineq.26", r.scenario, coarse["ineq.26"], fine["ineq.26"], 0.0, r, {})
    assert v.margin == pytest.approx(1e-9) and v.error_bound == pytest.approx(1e-6)
    assert v.status == "inconclusive"


def test_an_incomplete_run_never_passes():
    r = fake_result(curves_for({"v_sq": [0, 0.01, 0.02, 0.03, 0.03]}), success=False)
    curves, _ = margins(r, V0, EPS)
    v = inequality_verdict("ineq.26", r.scenario, curves["ineq.26"], curves["ineq.26"], 0.0, r, {})
    assert v.status == "inconclusive" and "stopped" in v.summary


@pytest.fixture(scope="module")
def exp2_verdicts():
    return {variant: {v.id: v for v in check_scenario(experiment(2).with_(
        controller={"variant": variant}))} for variant in ("proof", "printed")}


def test_every_numeric_id_is_checked(exp2_verdicts):
    assert sorted(exp2_verdicts["proof"]) == sorted(NUMERIC_IDS)


@pytest.mark.parametrize("claim_id", ["ineq.22", "ineq.26", "ineq.43", "ineq.53"])
def test_printed_variant_violates_the_passivity_bounds(exp2_verdicts, claim_id):
    """(56) is not J^T K xi~: the identity behind (22) fails, and so do the bounds on it."""
    v = exp2_verdicts["printed"][claim_id]
    assert v.status == "fail" and v.margin < -1e3 * v.error_bound
    assert "not the passive output" in v.detail["assumption"]


@pytest.mark.parametrize("claim_id", ["ineq.22", "ineq.26", "ineq.43", "ineq.53",
                                      "ineq.53.corrected", "ineq.54", "ineq.54.corrected",
                                      "l2.gain"])
def test_proof_variant_satisfies_them_on_experiment_2(exp2_verdicts, claim_id):
    v = exp2_verdicts["proof"][claim_id]
    assert v.status == "pass" and v.margin > v.error_bound >= 0


def test_convergence_verdicts(exp2_verdicts):
    assert exp2_verdicts["proof"]["conv.error"].status == "fail"      # ~148 px left after 60 s
    assert exp2_verdicts["printed"]["conv.error"].status == "pass"


def test_l2_gain_reports_the_linearised_norm_and_passivity(exp2_verdicts):
    d = exp2_verdicts["proof"]["l2.gain"].detail
    assert "H-infinity norm" in d["hinf"] and "passive = True" in d["velocity_dynamics"]


def test_exp1_proof_run_stops_so_nothing_passes():
    verdicts = check_scenario(experiment(1), ids=["ineq.22", "conv.error"])
    assert [v.status for v in verdicts] == ["inconclusive", "fail"]


def test_lambda_min_M_matches_numpy_eigenvalues():
    from pvs_verify.numeric.checker import lambda_min_M
    from pvs_verify.numeric.simulation import simulate

    r = simulate(experiment(2).with_(duration=5.0, simulation={"output_step": 0.5}))
    fn, s = functions(), r.scenario
    gains = parameters(s)["gains"]
    for x, lam in zip(r.xi, lambda_min_M(r)):
        K = np.asarray(fn.gain_matrix[s.controller.variant](x, s.controller.xi_d, gains))
        J = np.asarray(fn.image_jacobian(x, [s.camera.f, s.camera.D])[0])
        A = J.T @ K
        want = np.linalg.svd(A, compute_uv=False)[-1] ** 2      # smallest singular value^2
        assert lam == pytest.approx(want, rel=1e-9)


def test_proof_variant_violates_22_where_the_storage_is_path_dependent():
    """Sweep seed 1, scenario 37 (found by `pvs-verify sweep --n 40 --seed 1`): with perfect
    velocity tracking and exact v_T the supply is -int v^T Kc v, and it exceeds the
    straight-segment V(0) by 68 %: (19) is not a storage function for K of (55)."""
    from pvs_verify.model.scenario import Scenario
    from pvs_verify.studies.sweep import random_scenario

    s = random_scenario(Scenario(), 1, 37)
    v = check_scenario(s, ["ineq.22"])[0]
    assert s.controller.variant == "proof"
    # The bound is the change to a 100x looser rerun (an overestimate of the verdict's error):
    # the violation is still 1e5 times larger.
    assert v.status == "fail" and v.margin < -1e4 * v.error_bound
    assert "kinematic.storage" in v.detail["assumption"]


def test_repaired_controller_satisfies_22_on_the_counterexample():
    """The same scenario with K frozen at the goal features (kinematic.repaired_gain_matrix):
    (19) is then a storage function and (22) holds with margin."""
    from pvs_verify.model.scenario import Scenario
    from pvs_verify.studies.sweep import random_scenario

    s = random_scenario(Scenario(), 1, 37).with_(controller={"variant": "repaired"})
    v = check_scenario(s, ["ineq.22"])[0]
    assert v.status == "pass" and v.margin > 1e3 * v.error_bound


@pytest.mark.parametrize("n", [1, 2])
@pytest.mark.reference
def test_hinf_norm_is_python_controls_and_the_peak_gain(n):
    """The H-infinity norm of the linearised loop is control.norm's, and the largest singular
    value of G(j omega) over a dense grid reaches it (from below, within the grid's resolution)."""
    control = pytest.importorskip("control")
    pytest.importorskip("slycot")

    from pvs_verify.numeric.linearised import closed_loop_hinf_norm, feature_loop

    s = experiment(n)
    A, B = feature_loop(s)
    assert np.all(np.linalg.eigvals(A).real < 0)
    value = closed_loop_hinf_norm(s)
    assert value == pytest.approx(control.norm(control.ss(A, B, np.eye(2), np.zeros((2, 2))),
                                               p="inf"), rel=1e-9)
    peak = max(np.linalg.svd(np.linalg.solve(1j * w * np.eye(2) - A, B), compute_uv=False)[0]
               for w in np.concatenate([[0.0], np.logspace(-4, 4, 4001)]))
    assert peak <= value * (1 + 1e-6) and peak >= value * (1 - 1e-3)


def test_an_undecided_margin_is_refined_at_tighter_tolerances_and_never_passes():
    """The target starts at the goal and stays there: every integral is 0, so the (22) and (26)
    margins are 0, inside any bound. The setting is run again 100x tighter, and the verdicts
    stay inconclusive; a decided scenario keeps the looser pair."""
    at_goal = experiment(1).with_(target={"position": (850 * 0.2 / 270, 0.0)}, duration=5.0)
    for v in check_scenario(at_goal, ["ineq.22", "ineq.26"]):
        assert v.status == "inconclusive" and abs(v.margin) <= v.error_bound
        assert v.detail["tolerances"].startswith("undecided at rtol 1e-09: verdict from a rerun "
                                                 "at 100x tighter tolerances (rtol 1e-11")
    (decided,) = check_scenario(experiment(2).with_(duration=5.0), ["ineq.26"])
    assert decided.status == "pass" and "100x looser tolerances (rtol 1e-07)" in \
        decided.detail["tolerances"]


@pytest.mark.parametrize("claim_id", ["ineq.22", "ineq.26", "ineq.54"])
def test_a_nan_in_the_run_is_an_error_never_a_pass(claim_id):
    """A NaN in one integral at one grid point (a fault) would be skipped by a NaN-ignoring
    minimum and the rest could pass: it is an error instead."""
    good = curves_for({"v_sq": [0, 0.01, 0.02, 0.03, 0.03], "supply": [0, 0, 0, 0, 0]})
    r = fake_result(good)
    curves, _ = margins(r, V0, EPS)
    assert inequality_verdict(claim_id, r.scenario, curves[claim_id], curves[claim_id], 0.0,
                              r).status == "pass"
    bad = {k: v.copy() for k, v in good.items()}
    for name in ("v_sq", "supply", "xi_tilde_sq"):
        bad[name][2] = np.nan
    curves_bad, _ = margins(fake_result(bad), V0, EPS)
    v = inequality_verdict(claim_id, r.scenario, curves_bad[claim_id], curves[claim_id], 0.0, r)
    assert v.status == "error" and "NaN" in v.summary and "t = 2.00 s" in v.summary
    v = inequality_verdict(claim_id, r.scenario, curves[claim_id], curves_bad[claim_id], 0.0, r)
    assert v.status == "error"


def test_decide_never_passes_a_nan_or_infinite_margin():
    from pvs_verify.numeric.checker import decide

    run = types.SimpleNamespace(status=0, success=True, t=np.array([0.0, 1.0]), message="ok")
    assert decide(1.0, 0.1, run, "f", "p") == ("pass", "p")
    assert decide(float("nan"), 0.1, run, "f", "p")[0] == "error"
    assert decide(1.0, float("nan"), run, "f", "p")[0] == "error"
    assert decide(float("inf"), 0.1, run, "f", "p")[0] == "inconclusive"
    assert decide(-1.0, 0.1, run, "f", "p") == ("fail", "f")



def test_every_fail_is_confirmed_by_an_independent_method_at_tighter_tolerances():
    verdicts = check_scenario(experiment(2).with_(controller={"variant": "printed"}),
                              ["ineq.22", "ineq.26", "ineq.43"])
    for v in verdicts:
        assert v.status == "fail"
        certified = v.detail["certified"]
        assert certified.startswith("confirmed by dop853 at rtol 1e-12, atol 1e-14: margin -")
        assert f"(this verdict's run: {v.margin:.6e})" in certified


def test_a_fail_the_independent_run_does_not_confirm_becomes_inconclusive():
    """A pass of (26) relabelled as a fail (as a numerical artefact would be) is not confirmed
    by the independent run: the certification makes it inconclusive and says why."""
    import dataclasses

    from pvs_verify.model.closed_loop import build_loop
    from pvs_verify.model.numeric_claims import BY_ID
    from pvs_verify.numeric.checker import certify_fails
    from pvs_verify.numeric.simulation import simulate_continuous

    s = experiment(2).with_(**SETTINGS["kinematic"].overrides)
    (passed,) = check_scenario(s, ["ineq.26"])
    assert passed.status == "pass"
    loop = build_loop(s)
    run = simulate_continuous(loop, full=False)
    storage = storage_at_start(loop, run.signals["xi_tilde"][0])
    forged = dataclasses.replace(passed, status="fail")
    (v,) = certify_fails(loop, [BY_ID["ineq.26"]], [forged], run, storage, 4.0)
    assert v.status == "inconclusive" and v.summary.startswith("fail not confirmed")
    assert v.detail["certified"].startswith("not confirmed (pass) by dop853")


def test_without_a_second_method_the_certificate_says_so():
    from pvs_verify.numeric.checker import independent_method

    assert independent_method("bdf") == "dop853" and independent_method("dop853") == "bdf"
    assert independent_method("cvodes") == "dop853"


def test_the_minimum_between_grid_points_is_found_and_matches_a_fine_grid_run():
    """(43) for the printed controller of experiment 2 dips lowest between the 0.05 s grid
    points near t = 0.07 s: the dense minimum is below the grid one and equals the minimum of a
    run with a 64x finer output grid."""
    s = experiment(2).with_(controller={"variant": "printed"})
    (dense,) = check_scenario(s, ["ineq.43"], certify=False)
    (grid,) = check_scenario(s, ["ineq.43"], certify=False, dense=False)
    assert dense.detail["minimum"].startswith("between grid points: ")
    assert grid.detail["minimum"].startswith("at the grid points; a dip between them can only")
    assert dense.margin < grid.margin - 1e-3 and dense.status == grid.status == "fail"
    fine = s.with_(duration=0.5, simulation={"output_step": 0.05 / 64},
                   **SETTINGS["dynamic"].overrides)
    result, V0, sides, _ = trajectory_sides(fine, "dynamic")
    lhs, rhs = sides["ineq.43"]
    assert dense.margin == pytest.approx(float(np.min(rhs - lhs)), rel=1e-6)
    assert float(dense.detail["worst_time"].split()[0]) == pytest.approx(
        result.t[int(np.argmin(rhs - lhs))], abs=0.05 / 64)


def test_a_pass_with_room_for_any_dip_keeps_its_grid_minimum_in_the_fast_mode():
    (v,) = check_scenario(experiment(2), ["ineq.26"], certify=False, dense=False)
    assert v.status == "pass"
    assert v.detail["minimum"].startswith("at the grid points; a dip between them (at most ")
