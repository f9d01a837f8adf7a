"""One test per symbolic claim id: the verdict established by derivation, and why."""

import pytest

from derivations.checks import CLAIM_IDS

# id -> (status, a fragment the verdict must contain in its summary or detail)
EXPECTED = {
    "vision.features": ("conditional", "rho"),
    "vision.J1": ("pass", "equal"),
    "vision.J2": ("pass", "equal"),
    "vision.A": ("pass", "equal"),
    "vision.J0": ("pass", "equal"),
    "vision.JT": ("pass", "equal"),
    "vision.J": ("pass", "equal"),
    "vision.model": ("pass", "equal by evaluation"),
    "vision.J_invertible": ("pass", "-d_m**2/D"),
    "vision.Jinv_JT": ("pass", "[[-x_m/f, -1], [d_m/(D*f), 0]]"),
    "kinematic.storage": ("fail", "along xi2 then xi1"),
    "kinematic.passivity_identity": ("conditional", "kinematic.storage"),
    "kinematic.v_printed": ("fail", "(-D + f)"),
    "kinematic.v_bounded": ("pass", "k2/(D*c2*f) + k1/(2*D*sqrt(c1)*f)"),
    "kinematic.closed_loop": ("pass", "equal"),
    "kinematic.v_zero_implies_error_zero": ("conditional", "d_m >= d_min"),
    "dynamics.model": ("pass", "equal"),
    "dynamics.C_skew": ("pass", "equal"),
    "dynamics.F_pd": ("conditional", "martins2018: F > 0 for v in Interval.open(-oo, 14.93"),
    "dynamics.closed_loop": ("pass", "equal"),
    "dynamics.Vdot": ("conditional", "mu~^T C mu~ = 0"),
    "dynamics.T_sector": ("conditional", "l_v*tanh(X*k_v/l_v)/X"),
    "robustness.eq53": ("conditional", "2*V0/epsilon"),
    "robustness.eq54": ("fail", "2*V0/(epsilon*lambda_M)"),
    "robustness.gamma": ("conditional", "1/(epsilon*sqrt(lambda_M))"),
}

REFS = {"vision.features": "eq6", "vision.J1": "eq8", "vision.J2": "eq9", "vision.A": "eq10",
        "vision.J0": "eq11", "vision.JT": "eq15", "vision.J": "eq16", "vision.model": "eq14",
        "vision.J_invertible": "eq16-det", "vision.Jinv_JT": "eq23-ff",
        "kinematic.storage": "eq19", "kinematic.passivity_identity": "eq20-22",
        "kinematic.v_printed": "eq56", "kinematic.v_bounded": "eq55-bound",
        "kinematic.closed_loop": "eq24", "kinematic.v_zero_implies_error_zero": "eq27-28",
        "dynamics.model": "eq29", "dynamics.C_skew": "eq29-skew", "dynamics.F_pd": "eq29-F",
        "dynamics.closed_loop": "eq33", "dynamics.Vdot": "eq35", "dynamics.T_sector": "eq37",
        "robustness.eq53": "eq53", "robustness.eq54": "eq54", "robustness.gamma": "gamma"}


def test_every_contract_id_has_an_expectation():
    assert set(EXPECTED) == set(CLAIM_IDS)


@pytest.mark.parametrize("claim_id", [pytest.param(i, id=REFS[i]) for i in CLAIM_IDS])
def test_claim_verdict(symbolic_verdicts, claim_id):
    verdict = symbolic_verdicts[claim_id]
    status, fragment = EXPECTED[claim_id]
    assert verdict.id == claim_id and verdict.kind == "symbolic"
    assert verdict.status == status, verdict.summary
    text = verdict.summary + " " + " ".join(str(x) for x in verdict.detail.values())
    assert fragment in text


def test_v_printed_differs_exactly_in_the_first_term_of_omega(symbolic_verdicts):
    """(56) divides k1 (f^2 + x_m^2) xi~_1 by D where J^T K xi~ divides by f."""
    verdict = symbolic_verdicts["kinematic.v_printed"]
    assert "entry (1, 0)" in verdict.summary
    assert verdict.detail["difference"].startswith("printed - derived, entry 1: k1*xitilde_1*(-D + f)")


def test_storage_counterexample_values_differ(symbolic_verdicts):
    text = symbolic_verdicts["kinematic.storage"].detail["counterexample"]
    values = [float(x.split(" along")[0]) for x in text.split("V = ")[1].split(", ")[:3]]
    assert abs(values[0] - values[1]) > 0.5 * max(values)


def test_eq54_uses_lambda_M_of_the_paper_gains(symbolic_verdicts):
    from derivations.robustness import paper_lambda_M

    lam = paper_lambda_M()
    assert 1e-10 < lam < 1e-8   # K ~ 1e-7 and J ~ 1e2..1e3 at xi_d = (0, 270)
    assert f"{lam:.3e}" in symbolic_verdicts["robustness.eq54"].detail["paper"]
