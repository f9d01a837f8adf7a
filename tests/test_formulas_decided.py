"""Every user formula is decided or refused: refused at reading in one line (exit 2, the key
named) when it is not finite or not real anywhere, holds a constant a double cannot hold or an
exponent that is not a small number, also once sympy has evaluated it; read exactly otherwise.
The claims of (19)-(24) for one controller never contradict each other, symbolic work runs
under a budget, and the places where the suite was blind have their tests."""

import io
import time
from fractions import Fraction

import pytest
import sympy as sp

from pvs_verify.cli import main
from derivations import kinematic, paper
from derivations.controllers import formula_symbols
from derivations.symbols import e1
from derivations.user_formulas import ExpressionError, to_sympy

SYMBOLS = formula_symbols(["k1", "k2", "a1", "a2", "b1", "b2", "c1", "c2", "g"])


@pytest.mark.parametrize("text, says", [
    ("k1*x_m**(2**2**2**2)", "the exponent 65536 is larger than 16"),     # the hang
    ("k1*x_m**(2**2**2**2**2)", "the exponent 65536 is larger than 16"),
    ("k1*x_m**k2", "is not a number"),
    ("(x_m**4)**8", "the exponent 32 (once simplified)"),
    ("x_m**16*x_m**16", "the exponent 32 (once simplified)"),
    ("1/0", "divides by zero"),
    ("k1/(x_m - x_m)", "is not finite at any point"),
    ("k1*sqrt(-1)", "is not real at any point"),
    ("k1*(-8)**(1/3)", "is not real"),
    ("log(0)*k1", "is not finite at any point"),
    ("exp(1000)*k1", "the argument of exp is a constant beyond 700"),
    ("1" + "0" * 1900, "written with 1901 digits"),
    ("1e-400*k1", "the number 1e-400 is outside what a double holds"),
    ("1e300*1e300*k1", "the constant 1e600 is outside"),
    ("foo(x_m)", "calling 'foo' is not allowed"),          # allowed arguments, unknown function
    ("sinh(k1)", "calling 'sinh' is not allowed"),
    ("1e999999999", "outside what a double holds"),        # 10**999999999 is never built
    ("(1e300)**16", "outside what a double holds"),
    ("Abs(1e300)**16", "outside what a double holds"),    # sympy's own evaluation, bounded
    ("((((((((Abs(2)**16)**16)**16)**16)**16)**16)**16)**16)", "outside what a double holds"),
    ("exp(exp(10))", "the argument of exp is a constant beyond 700"),
    ("exp(1e300)", "the argument of exp is a constant beyond 700"),
    ("sin(1e30)*k1", "the argument of sin is a constant beyond 700"),
    ("Max(sqrt(-1), x_m)", "cannot be evaluated"),
    ("Min(1/(x_m-x_m), 2)", "cannot be evaluated"),
    ("k1*atan(1/(x_m-x_m))", "not a finite real number"),
    ("Max(" + ", ".join(f"x_m + {i}" for i in range(17)) + ")", "takes 2 to 16 argument(s)"),
])
def test_a_formula_that_cannot_be_decided_is_refused_in_one_line_at_once(text, says):
    start = time.monotonic()
    with pytest.raises(ExpressionError) as info:
        to_sympy(text, SYMBOLS)
    assert says in str(info.value) and "\n" not in str(info.value)
    assert len(str(info.value)) < 300                  # no 300-digit number in the message
    assert time.monotonic() - start < 5


def test_a_long_sum_is_not_nesting():
    assert to_sympy(" + ".join(f"x_m*{i}" for i in range(1, 45)), SYMBOLS) == 990 * SYMBOLS["x_m"]


def test_decimals_are_read_exactly_whatever_their_digits():
    expr = to_sympy("0.1000000000000000000001*k1 + 2.5e-7*k2", SYMBOLS)
    k1, k2 = SYMBOLS["k1"], SYMBOLS["k2"]
    assert expr == sp.Rational(1000000000000000000001, 10 ** 22) * k1 + sp.Rational(1, 4000000) * k2
    assert to_sympy("1e-299*k1", SYMBOLS) == sp.Rational(1, 10 ** 299) * k1


def test_valid_formulas_of_the_examples_stay_valid():
    for text in ("k1/(s1**2*(a1 + (xi_tilde_1/s1)**2 + (xi_tilde_2/s2)**2)**1.5)",
                 "k1/((a1 + Abs(xi_tilde_1))*(b1 + xi_d2)*(c1 + xi_d1**2))", "k1*x_m**(1/3)",
                 "2**0.5*k1", "k1*1e8", "k1*1e-9"):
        to_sympy(text, formula_symbols(["k1", "a1", "b1", "c1", "s1", "s2"]))


@pytest.mark.parametrize("command", [["symbolic"], ["simulate"], ["check"], ["codegen",
                                                                             "--out", "{tmp}"]])
def test_the_command_line_refuses_such_a_formula_with_exit_2_naming_the_key(command, tmp_path,
                                                                            capsys):
    path = tmp_path / "bad.toml"
    path.write_text('[controller]\nK11 = "k1/(x_m - x_m)"\nK22 = "k2"\n')
    argv = [a.replace("{tmp}", str(tmp_path / "c")) for a in command]
    start = time.monotonic()
    assert main([*argv, "--scenario", str(path)], out=io.StringIO()) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "controller.K11" in err and "not finite" in err
    assert time.monotonic() - start < 30


# ------------------------------------------------------------------ claims that agree

def _claims(K):
    return (kinematic.check_storage(K), kinematic.check_passivity_identity(None, K))


@pytest.mark.parametrize("K, storage_says, identity_status, condition_says", [
    (sp.zeros(2, 2), "not positive definite", "conditional", "zero"),
    (sp.diag(-1, 1), "not positive definite", "conditional", "negative"),
    (sp.diag(1 / e1, 1), "not finite at", "conditional", "sign change"),
    (paper.K_55, "not an exact form", "conditional", "curl"),
])
def test_the_claims_of_one_controller_never_contradict_each_other(K, storage_says,
                                                                  identity_status,
                                                                  condition_says):
    storage, identity = _claims(K)
    assert storage.status == "fail" and storage_says in storage.summary
    assert identity.status == identity_status != "pass"
    assert condition_says in identity.detail["condition"]


def test_a_k_not_finite_somewhere_fails_storage_with_the_point():
    storage, _ = _claims(sp.diag(1 / e1, 1))
    point = storage.detail["point"]
    assert point.startswith("xitilde_1=") and abs(float(point.split("=")[1])) < 1e-9


def test_a_good_k_passes_both():
    storage, identity = _claims(kinematic.repaired_gain_matrix())
    assert storage.status == identity.status == "pass"


# ------------------------------------------------------------------------- the budget

def test_work_past_its_budget_is_stopped_and_work_within_it_returns():
    from pvs_verify.runtime.processes import within

    start = time.monotonic()
    assert within(0.5, time.sleep, 30) == (False, None)
    assert time.monotonic() - start < 5
    assert within(30, sum, [1, 2, 3]) == (True, 6)
    with pytest.raises(ZeroDivisionError):
        within(30, divmod, 1, 0)


def test_a_claim_past_its_budget_is_inconclusive_and_says_why(capsys, tmp_path, monkeypatch):
    # An empty cache folder: a verdict kept from an earlier run would need no work at all.
    folder = tmp_path / "cache"
    folder.mkdir(mode=0o700)
    monkeypatch.setenv("PVS_VERIFY_CACHE", str(folder))
    argv = ["symbolic", "--scenario", "examples/user_controller.toml", "--budget", "0.001",
            "--format", "json"]
    out = io.StringIO()
    assert main(argv, out=out) == 3
    import json

    verdicts = json.loads(out.getvalue())["checks"]
    assert {v["status"] for v in verdicts} == {"inconclusive"}
    assert all("budget of 0.001 s" in v["summary"] for v in verdicts)
    assert main(["symbolic", "--scenario", "examples/user_controller.toml", "--budget",
                 "0"]) == 2


# ------------------------------------------------------------ where the suite was blind

def _fake_run(v_max, settled=0.5):
    import numpy as np
    from types import SimpleNamespace

    t = np.linspace(0, 20, 201)
    mu_r = np.zeros((len(t), 2))
    mu_r[5, 0] = v_max
    xi_tilde = np.full((len(t), 2), settled)
    return SimpleNamespace(t=t, status=0, message="ok",
                           signals={"xi_tilde": xi_tilde, "mu_r": mu_r})


@pytest.mark.parametrize("excess", [1.001, 1.5, 2.0, 9.9])
def test_a_run_whose_only_violation_is_the_command_limit_is_not_met(excess, monkeypatch):
    import importlib

    from pvs_verify.model.repair_spec import spec_from

    from pvs_verify.model.scenario import Scenario

    repair = importlib.import_module("pvs_verify.studies.repair")     # the module, not the face's
    p = spec_from({}).performance
    limit = p.max_v
    monkeypatch.setattr(repair, "simulate", lambda s, compiled=True: _fake_run(limit * excess))
    record = repair.performance(Scenario(), p)
    assert not record.met and record.missed(p) == ["|v|"]
    assert record.violation(p) > 0
    monkeypatch.setattr(repair, "simulate", lambda s, compiled=True: _fake_run(limit * 0.999))
    record = repair.performance(Scenario(), p)
    assert record.met and record.missed(p) == []


def test_the_alpha_beta_filters_continuous_limit_is_its_closed_form():
    """The discrete filter with alpha = l1 T, beta = l2 T^2, as T -> 0, is the continuous
    observer; and the closed loop's observer gains are those l1 = alpha / T, l2 = beta / T^2."""
    from pvs_verify.model.closed_loop import parameters
    from derivations.estimator import alpha_beta_step, continuous_observer
    from pvs_verify.model.scenario import Scenario

    x, v, z, T, l1, l2 = sp.symbols("x v z T l1 l2", real=True)
    x_next, v_next = alpha_beta_step(x, v, z, T, l1 * T, l2 * T ** 2)
    rates = [sp.limit((x_next - x) / T, T, 0), sp.limit((v_next - v) / T, T, 0)]
    assert [sp.simplify(a - b) for a, b in zip(rates, continuous_observer(x, v, z, l1, l2))] \
        == [0, 0]
    s = Scenario().with_(estimator={"kind": "alpha-beta", "alpha": 0.3, "beta": 0.05},
                         camera={"period": 0.04})
    gains = parameters(s)["observer"]
    assert gains[0] == pytest.approx(0.3 / 0.04, rel=1e-15)
    assert gains[1] == pytest.approx(0.05 / 0.04 ** 2, rel=1e-15)
    assert Fraction(gains[1]).limit_denominator(1000) == Fraction(125, 4)


# ------------------------------------------------- not finite or not real somewhere

def test_a_k_not_real_somewhere_fails_storage_with_the_point():
    from derivations.symbols import x_m

    storage, identity = _claims(sp.diag(sp.sqrt(x_m) + 1, 1))
    assert storage.status == "fail" and "not real at x_m=-" in storage.summary
    assert identity.status != "pass"


SINGULAR = {
    "at the goal": ('K11 = "k1/(a1*xi_tilde_1)"', "controller.K11: not finite at x_m = 0 px, "
                                                  "d_m = 270 px with the scenario's gains"),
    "left of the centre": ('K11 = "k1*sqrt(x_m)/(a1 + Abs(xi_tilde_1))"',
                           "controller.K11: not finite at x_m = -320 px"),
    "another entry": ('K11 = "k1/(a1 + Abs(xi_tilde_1))"\nK12 = "sqrt(x_m + 300)"',
                      "controller.K12: not finite at x_m = -320 px, d_m = 1.7"),
    "another entry at the goal": ('K11 = "k1/(a1 + Abs(xi_tilde_1))"\n'
                                  'K21 = "sqrt(d_m - 300)"',
                                  "controller.K21: not finite at x_m = 0 px, d_m = 270 px"),
    "its own output": ('K11 = "k1/(a1 + Abs(xi_tilde_1))"\nv_xi_1 = "1/(d_m - 270)"\n'
                       'v_xi_2 = "xi_tilde_2"', "controller.v_xi_1: not finite at"),
}


@pytest.mark.parametrize("where", SINGULAR)
@pytest.mark.parametrize("command", [["simulate"], ["check"], ["sweep", "--n", "2"]])
def test_the_numeric_commands_find_a_singular_point_before_any_run(where, command, tmp_path,
                                                                  monkeypatch, capsys):
    import importlib

    for module, name in (("pvs_verify.numeric.simulation", "simulate"),
                         ("pvs_verify.studies.sweep", "run_sweep"),
                         ("pvs_verify.studies.commands", "run_checks")):
        monkeypatch.setattr(importlib.import_module(module), name,
                            lambda *a, **k: pytest.fail("computed before the scan"))
    formula, says = SINGULAR[where]
    path = tmp_path / "s.toml"
    path.write_text(f'[controller]\n{formula}\nK22 = "k2/(a2 + Abs(xi_tilde_2))"\n')
    assert main([*command, "--scenario", str(path)], out=io.StringIO()) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and says in err


def test_a_sweep_scans_the_gains_it_will_draw(tmp_path, capsys):
    """Finite at the scenario's gains, not with a1 halved: refused by sweep, run by simulate."""
    path = tmp_path / "s.toml"
    path.write_text('duration = 1.0\n[controller]\n'
                    'K11 = "k1*sqrt(a1 - 50)/((a1 + Abs(xi_tilde_1))*(b1 + xi_d2))"\n'
                    'K22 = "k2/((a2 + Abs(xi_tilde_2))*(b2 + xi_d2**2))"\n')
    assert main(["sweep", "--n", "1", "--scenario", str(path)], out=io.StringIO()) == 2
    err = capsys.readouterr().err
    assert "with the gains times 0.5" in err and "a1 = 35" in err
    assert main(["simulate", "--scenario", str(path)], out=io.StringIO()) in (0, 1)


def test_a_singularity_a_run_meets_is_an_error_verdict_naming_t_and_the_point():
    """Past the scan (the library, no scan): NaN from the start is an error verdict with the
    time and the features, never a crash."""
    from pvs_verify.numeric.checker import check_scenario
    from pvs_verify.model.scenario import from_dict

    s = from_dict({"duration": 2.0, "controller": {
        "K11": "k1*sqrt(x_m + 200)/((a1 + Abs(xi_tilde_1))*(b1 + xi_d2))",
        "K22": "k2/((a2 + Abs(xi_tilde_2))*(b2 + xi_d2**2))"}})
    verdicts = check_scenario(s, ["ineq.22", "conv.error"])
    assert {v.status for v in verdicts} == {"error"}
    assert "t = 0.00 s, at x_m = -226.667 px" in verdicts[0].summary
