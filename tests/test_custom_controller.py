"""A user's controller: formulas read against a whitelist (never evaluated), validated in the
scenario, and the claims of (19)-(24) re-derived for it under the contract's ids."""

import builtins
import io

import pytest
import sympy as sp

from pvs_verify.cli import main
from pvs_verify.derivations import custom, paper, symbols
from pvs_verify.derivations.checks import run_all
from pvs_verify.expressions import ExpressionError, check, to_sympy
from pvs_verify.scenario import ScenarioError, from_dict

K55 = {"K11": "k1/((a1 + Abs(xi_tilde_1))*(b1 + d_m)*(c1 + x_m**2))",
       "K22": "k2/((a2 + Abs(xi_tilde_2))*(b2 + d_m**2)*(c2 + Abs(x_m)))"}
NAMES = custom.formula_symbols(["k1", "g"])


def _run(*argv):
    out, err = io.StringIO(), io.StringIO()
    import contextlib

    with contextlib.redirect_stderr(err):
        code = main(list(argv), out=out)
    return code, out.getvalue(), err.getvalue()


def test_formulas_are_built_from_the_checked_tree_without_evaluating_text(monkeypatch):
    def refuse(*_a, **_k):
        raise AssertionError("user text must never be evaluated")

    monkeypatch.setattr(builtins, "eval", refuse)
    monkeypatch.setattr(sp, "sympify", refuse)
    monkeypatch.setattr(sp, "parse_expr", refuse)
    expr = to_sympy("k1/(1 + Abs(xi_tilde_1))**2 - sqrt(d_m)*2.5 + Max(x_m, g, 3)", NAMES)
    e1, d_m, x_m = symbols.e1, symbols.d_m, symbols.x_m
    k1, g = NAMES["k1"], NAMES["g"]
    assert expr == symbols.k1 / (1 + sp.Abs(e1)) ** 2 - sp.sqrt(d_m) * sp.Float("2.5") \
        + sp.Max(x_m, g, 3)
    assert k1 is symbols.k1 and g.is_positive


@pytest.mark.parametrize("text, says", [
    ("__import__('os').system('true')", """calling "__import__('os').system" is not allowed"""),
    ("__import__('os')", "calling '__import__' is not allowed"),
    ("open('/etc/passwd')", "calling 'open' is not allowed"),
    ("k1.real", "is not allowed (Attribute)"),
    ("(lambda: 1)()", "calling"),
    ("[k1][0]", "is not allowed"),
    ("'k1'", "is not a number"),
    ("q * k1", "unknown name 'q'"),
    ("Abs", "a function must be called"),
    ("Abs(k1, k1)", "takes 1 argument(s), got 2"),
    ("Max(k1)", "two or more"),
    ("sqrt(x=k1)", "positional arguments only"),
    ("2 ** 1000", "larger than 16"),
    ("k1 @ k1", "MatMult"),
    ("k1 < 2", "Compare"),
    ("k1 +", "is not a formula"),
    ("", "is empty"),
    ("k1" + " + k1" * 500, "characters long"),
])
def test_a_formula_outside_the_whitelist_is_rejected_with_the_reason(text, says):
    with pytest.raises(ExpressionError) as info:
        check(text, NAMES)
    assert says in str(info.value) and "\n" not in str(info.value)


def test_the_scenario_validates_a_users_controller_key_by_key():
    s = from_dict({"controller": {**K55, "name": "mine"}})
    assert s.controller.custom and s.controller.label == "mine"
    assert from_dict({"controller": K55}).controller.label == "custom"
    bad = [({"K11": "k1"}, "controller.K22: missing"),
           ({**K55, "K12": "zz"}, "controller.K12: unknown name 'zz'"),
           ({**K55, "variant": "printed"}, "controller.variant: must be 'proof'"),
           ({**K55, "v_xi_1": "xi_tilde_1"}, "controller.v_xi_2: missing"),
           ({"v_xi_1": "1", "v_xi_2": "1"}, "controller.v_xi_1: only with a user's K11"),
           ({"gains": {"g": 1.0}}, "controller.gains.g: unknown key"),
           ({**K55, "gains": {"g": -1.0}}, "controller.gains.g: must be > 0"),
           ({**K55, "gains": {"x_m": 1.0}}, "controller.gains.x_m: unknown key")]
    for controller, says in bad:
        with pytest.raises(ScenarioError) as info:
            from_dict({"controller": controller})
        assert str(info.value).startswith(says), str(info.value)


def test_k_of_55_typed_in_reproduces_the_built_in_verdicts():
    s = from_dict({"controller": K55})
    uc = custom.user_controller(s.controller, s.camera)
    assert uc.K == sp.ImmutableMatrix(paper.K_55)
    mine = custom.verdicts(s)
    built_in = run_all(custom.CLAIMS)
    assert [v.variant for v in mine] == ["custom"] * 4
    assert [(v.id, v.status) for v in mine] == [(v.id, v.status) for v in built_in]
    storage, base = mine[0].detail, built_in[0].detail
    assert storage["curl"] == base["curl"]
    numbers = storage["counterexample"].split(": V = ")[1]
    assert numbers == base["counterexample"].split(": V = ")[1]     # the same three V values
    assert mine[2].detail["bound"] == built_in[2].detail["bound"]


@pytest.mark.parametrize("controller, claim, says", [
    ({"K11": "k1/(a1 + d_m)", "K22": "k2"}, "kinematic.storage", "not an exact form"),
    ({"K11": "-k1", "K22": "k2"}, "kinematic.storage", "not positive definite"),
    ({"K11": "k1", "K22": "k2"}, "kinematic.v_bounded", "unbounded"),
    ({"K11": "k1/(1 + Abs(xi_tilde_1))", "K22": "k2/(1 + Abs(xi_tilde_2))",
      "v_xi_1": "0", "v_xi_2": "xi_tilde_2"}, "kinematic.passivity_identity", "differs"),
])
def test_a_flawed_controller_is_rejected_with_the_reason(controller, claim, says):
    s = from_dict({"controller": controller})
    (v,) = custom.verdicts(s, [claim])
    assert v.status == "fail" and says in v.summary, v.summary


def test_a_users_own_gains_are_taken_at_their_values():
    s = from_dict({"controller": {"K11": "g1/(1 + Abs(xi_tilde_1))",
                                  "K22": "g2*k2/(1 + xi_tilde_2**2)",
                                  "gains": {"g1": 2.0, "g2": 3.0}, "name": "mine"}})
    uc = custom.user_controller(s.controller, s.camera)
    assert sp.simplify(uc.K[0, 0] - 2 / (1 + sp.Abs(symbols.e1))) == 0
    assert uc.K[1, 1].has(symbols.k2) and not uc.K[1, 1].free_symbols & {NAMES["g"]}
    (v,) = custom.verdicts(s, ["kinematic.storage"])
    assert v.status == "pass" and v.variant == "mine"


def test_symbolic_cli_takes_a_users_controller_and_other_commands_refuse_it(tmp_path):
    good = tmp_path / "mine.toml"
    good.write_text('[controller]\nname = "frozen"\nK11 = "k1/((a1 + Abs(xi_tilde_1))*(b1 + '
                    'xi_d2))"\nK22 = "k2/((a2 + Abs(xi_tilde_2))*(b2 + xi_d2**2))"\n')
    code, out, _ = _run("symbolic", "--scenario", str(good), "--id", "kinematic.storage")
    assert code == 0 and "controller frozen of" in out and "kinematic.storage" in out
    code, _, err = _run("symbolic", "--scenario", str(good), "--id", "vision.J1")
    assert code == 2 and "re-derived for it: kinematic.storage" in err
    for command in (["check", "--scenario", str(good)], ["simulate", "--scenario", str(good)]):
        code, _, err = _run(*command)
        assert code == 2 and "checked symbolically so far" in err and err.count("\n") == 1
    bad = tmp_path / "bad.toml"
    bad.write_text('[controller]\nK11 = "__import__(\'os\')"\nK22 = "k2"\n')
    code, _, err = _run("symbolic", "--scenario", str(bad))
    assert code == 2 and "controller.K11: calling '__import__' is not allowed" in err
    assert err.count("\n") == 1


def test_the_numeric_layer_refuses_a_users_controller_instead_of_running_the_built_in_one():
    from pvs_verify.closed_loop import build, parameters

    s = from_dict({"controller": K55})
    for fn in (build, parameters):
        with pytest.raises(ScenarioError, match="checked symbolically so far"):
            fn(s)
