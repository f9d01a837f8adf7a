"""A user's controller: formulas read against a whitelist (never evaluated), validated in the
scenario, and the claims of (19)-(24) re-derived for it under the contract's ids."""

import builtins
import io

import pytest
import sympy as sp

from pvs_verify.cli import main
from derivations import controller_claims, controllers, paper, symbols
from derivations.checks import run_all
from derivations.user_formulas import ExpressionError, check_formula, to_sympy
from pvs_verify.model.scenario import ScenarioError, from_dict

K55 = {"K11": "k1/((a1 + Abs(xi_tilde_1))*(b1 + d_m)*(c1 + x_m**2))",
       "K22": "k2/((a2 + Abs(xi_tilde_2))*(b2 + d_m**2)*(c2 + Abs(x_m)))"}
NAMES = controllers.formula_symbols(["k1", "g"])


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
    assert expr == symbols.k1 / (1 + sp.Abs(e1)) ** 2 - sp.sqrt(d_m) * sp.Rational(5, 2) \
        + sp.Max(x_m, g, 3)                      # a decimal read as the exact number written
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
    ("Max(k1)", "2 to 16"),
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
        check_formula(text, NAMES)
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
           ({**K55, "gains": {"g": -1.0}},
            "controller.gains.g: must be a number in [1e-12, 1e+12]"),
           ({**K55, "gains": {"x_m": 1.0}}, "controller.gains.x_m: unknown key")]
    for controller, says in bad:
        with pytest.raises(ScenarioError) as info:
            from_dict({"controller": controller})
        assert str(info.value).startswith(says), str(info.value)


def test_a_formula_checked_once_is_not_trusted_again_when_bad_or_with_other_names():
    """The whitelist's answer is kept per (formula, names) for the thousands of scenarios of
    one controller a sweep makes; a bad formula is refused every time it is met, a formula
    valid with one set of gains is refused where its gain is not declared, and a K entry that
    uses the camera's f is refused on every scenario, not only the first."""
    bad = {"K11": "k1 * q", "K22": "k2"}
    for _ in range(2):
        with pytest.raises(ScenarioError, match="controller.K11: unknown name 'q'"):
            from_dict({"controller": bad})
    own = {"K11": "k1 * g", "K22": "k2", "gains": {"g": 2.0}}
    assert from_dict({"controller": own}).controller.custom
    with pytest.raises(ScenarioError, match="unknown name 'g'"):
        from_dict({"controller": {"K11": "k1 * g", "K22": "k2"}})
    camera = {"K11": "k1 * f", "K22": "k2"}
    for _ in range(2):
        with pytest.raises(ScenarioError, match="uses f"):
            from_dict({"controller": camera})
    s = from_dict({"controller": own})
    for _ in range(2):
        with pytest.raises(ScenarioError, match="unknown name 'q'"):
            s.with_(controller={"K22": "k2 * q"})


@pytest.mark.slow
def test_k_of_55_typed_in_reproduces_the_built_in_verdicts():
    s = from_dict({"controller": K55})
    uc = controller_claims.controller(s)
    assert uc.K == sp.ImmutableMatrix(paper.K_55)
    mine = controller_claims.verdicts(s)
    built_in = run_all(controller_claims.CONTROLLER_CLAIM_IDS)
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
    (v,) = controller_claims.verdicts(s, [claim])
    assert v.status == "fail" and says in v.summary, v.summary


def test_a_users_own_gains_are_taken_at_their_values():
    s = from_dict({"controller": {"K11": "g1/(1 + Abs(xi_tilde_1))",
                                  "K22": "g2*k2/(1 + xi_tilde_2**2)",
                                  "gains": {"g1": 2.0, "g2": 3.0}, "name": "mine"}})
    uc = controller_claims.controller(s)
    assert sp.simplify(uc.K[0, 0] - 2 / (1 + sp.Abs(symbols.e1))) == 0
    assert uc.K[1, 1].has(symbols.k2) and not uc.K[1, 1].free_symbols & {NAMES["g"]}
    (v,) = controller_claims.verdicts(s, ["kinematic.storage"])
    assert v.status == "pass" and v.variant == "mine"


def test_symbolic_cli_takes_a_users_controller_and_bad_input_is_one_line(tmp_path):
    good = tmp_path / "mine.toml"
    good.write_text('[controller]\nname = "frozen"\nK11 = "k1/((a1 + Abs(xi_tilde_1))*(b1 + '
                    'xi_d2))"\nK22 = "k2/((a2 + Abs(xi_tilde_2))*(b2 + xi_d2**2))"\n')
    code, out, _ = _run("symbolic", "--scenario", str(good), "--id", "kinematic.storage")
    assert code == 0 and "controller frozen of" in out and "kinematic.storage" in out
    code, out, _ = _run("symbolic", "--variant", "repaired", "--id", "kinematic.v_bounded")
    assert code == 1 and "controller repaired:" in out and "unbounded" in out
    code, _, err = _run("symbolic", "--scenario", str(good), "--id", "vision.J1")
    assert code == 2 and "re-derived for it: kinematic.storage" in err
    bad = tmp_path / "bad.toml"
    bad.write_text('[controller]\nK11 = "__import__(\'os\')"\nK22 = "k2"\n')
    for command in (["symbolic"], ["check"], ["simulate"], ["sweep"],
                    ["codegen", "--out", str(tmp_path / "c")]):
        code, _, err = _run(*command, "--scenario", str(bad))
        assert code == 2 and "controller.K11: calling '__import__' is not allowed" in err
        assert err.count("\n") == 1


#: An exact K with off-diagonal entries: K = g(q) [[1, c], [c, 1]], q = xi~^T [[1, c], [c, 1]] xi~,
#: so xi~^T K dxi~ = g(q) dq / 2 and V(xi~) = k1 (1 - (1 + q / s^2)^(-1/2)) in closed form.
_Q = "(xi_tilde_1**2 + 2*c*xi_tilde_1*xi_tilde_2 + xi_tilde_2**2)"
_G = f"k1/(s**2*(1 + {_Q}/s**2)**1.5)"
COUPLED = {"K11": _G, "K22": _G, "K12": f"c*{_G}", "K21": f"c*{_G}", "name": "coupled"}


def _coupled(**gains):
    from pvs_verify.model.experiments import experiment

    base = experiment(2).with_(duration=10.0)
    return base.with_(controller={**COUPLED, "gains": {**base.controller.gains, "k1": 20.0,
                                                       "s": 60.0, "c": 0.3, **gains}})


@pytest.mark.slow
def test_an_off_diagonal_k_runs_through_the_numeric_checks_with_its_off_diagonal_entries():
    from pvs_verify.numeric.checker import check_scenario, storage_at_start

    s = _coupled()
    assert [v.status for v in controller_claims.verdicts(s)] == ["pass"] * 4
    e0 = (-120.0, 40.0)
    q0 = e0[0] ** 2 + 2 * 0.3 * e0[0] * e0[1] + e0[1] ** 2
    closed_form = 20.0 * (1 - (1 + q0 / 60.0 ** 2) ** -0.5)
    for compiled in (True, False):
        value, err = storage_at_start(s, e0, compiled=compiled)
        assert abs(value - closed_form) <= max(err, 1e-12 * closed_form)
    # Without its off-diagonal entries the same K gives another V: the entries are used.
    diag_only = s.with_(controller={"K12": "", "K21": ""})
    assert abs(storage_at_start(diag_only, e0)[0] - closed_form) > 0.5
    by_id = {v.id: v for v in check_scenario(s, ["ineq.22", "ineq.26", "conv.error"])}
    # An exact storage: (22) holds with equality, so its margin is zero within its bound.
    assert by_id["ineq.22"].status in ("pass", "inconclusive")
    assert abs(by_id["ineq.22"].margin) <= by_id["ineq.22"].error_bound
    assert by_id["ineq.26"].status == "pass" and by_id["conv.error"].status == "pass"


def test_an_off_diagonal_k_that_is_not_positive_definite_fails_the_storage_claim():
    # |c| > 1: [[1, c], [c, 1]] is indefinite, and so is K; q = xi~^T [[1, c], [c, 1]] xi~
    # then takes values below -s^2, where (1 + q/s^2)^1.5 is not real: the point is given.
    (v,) = controller_claims.verdicts(_coupled(c=1.5), ["kinematic.storage"])
    assert v.status == "fail" and "K(xi_tilde) is not real at" in v.summary
    x1, x2 = (float(p.split("=")[1]) for p in v.detail["point"].split(", ")[1:])
    assert x1 ** 2 + 2 * 1.5 * x1 * x2 + x2 ** 2 < 0         # q < 0 there: indefinite


@pytest.mark.slow
def test_k_of_55_typed_in_gives_the_proof_variants_numeric_verdicts_bit_for_bit():
    from pvs_verify.model.experiments import experiment
    from pvs_verify.numeric.checker import check_scenario

    ids = ["ineq.22", "ineq.26", "conv.error"]
    base = experiment(2).with_(duration=15.0)
    typed = base.with_(controller={**K55, "name": "typed"})
    mine, built_in = check_scenario(typed, ids), check_scenario(base, ids)
    assert [v.variant for v in mine] == ["typed"] * 3
    assert [(v.id, v.status, v.margin, v.error_bound) for v in mine] == \
        [(v.id, v.status, v.margin, v.error_bound) for v in built_in]


@pytest.mark.slow
def test_frozen_k_typed_in_is_the_repaired_variant_in_simulation_sampled_loop_and_sweep():
    import numpy as np

    from pvs_verify.model.experiments import experiment
    from pvs_verify.model.scenario import load_scenario
    from pvs_verify.numeric.simulation import simulate
    from pvs_verify.studies.sweep import run_sweep

    user = load_scenario("examples/user_controller.toml", experiment(1).with_(duration=5.0))
    repaired = experiment(1).with_(duration=5.0, controller={"variant": "repaired"})
    for mode in ("continuous", "sampled"):
        a = simulate(user.with_(simulation={"mode": mode}))
        b = simulate(repaired.with_(simulation={"mode": mode}))
        assert np.array_equal(a.state, b.state) and a.status == b.status
    ids = ["ineq.22", "conv.error"]
    mine = run_sweep(3, 4, user.with_(duration=10.0), ids, workers=1, progress=None)
    theirs = run_sweep(3, 4, repaired.with_(duration=10.0), ids, workers=1, progress=None)
    assert mine.counts == theirs.counts
    assert {k: v[:3] for k, v in mine.worst.items()} == {k: v[:3] for k, v in theirs.worst.items()}


def test_codegen_writes_a_users_controller_strict_warning_clean(tmp_path):
    import shutil
    import subprocess

    from pvs_verify.compiled.codegen import generate
    from pvs_verify.model.scenario import load_scenario

    paths = generate(tmp_path, load_scenario("examples/user_controller.toml"))
    header = open(paths["h"], encoding="utf-8").read()
    assert "pvs_step_user" in header and "'frozen-K'" in header
    assert "K11 = k1/((a1 + Abs(xi_tilde_1))*(b1 + xi_d2)*(c1 + xi_d1**2))" in header
    if shutil.which("gcc") is None:
        pytest.skip("no gcc to compile the generated C")
    proc = subprocess.run(["gcc", "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O2",
                           "-c", paths["c"], "-o", str(tmp_path / "c.o")],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr


def test_the_docs_example_of_a_users_controller_loads_as_the_example_file(tmp_path):
    from pathlib import Path

    from pvs_verify.model.scenario import load_scenario

    page = (Path(__file__).resolve().parents[1] / "docs" / "controller.md").read_text()
    blocks = [b.split("```", 1)[0] for b in page.split("```toml\n")[1:]]
    (block,) = [b for b in blocks if "K11 =" in b]
    (tmp_path / "mine.toml").write_text(block)
    shown = load_scenario(tmp_path / "mine.toml")
    example = load_scenario("examples/user_controller.toml")
    assert shown.controller == example.controller and shown.controller.label == "frozen-K"


def test_a_users_own_gains_are_run_time_inputs_in_declared_order(tmp_path):
    from pvs_verify.model.closed_loop import gain_names, parameters
    from pvs_verify.compiled.codegen import generate
    from pvs_verify.model.experiments import experiment
    from pvs_verify.numeric.checker import check_scenario

    frozen = {"K11": "k1/((a1 + Abs(xi_tilde_1))*(b1 + xi_d2)*(c1 + xi_d1**2))",
              "K22": "k2/((a2 + Abs(xi_tilde_2))*(b2 + xi_d2**2)*(c2 + Abs(xi_d1)))"}
    scaled = {"K11": f"g_v*({frozen['K11']})", "K22": f"g_w*({frozen['K22']})"}
    base = experiment(1).with_(duration=10.0)
    paper = base.controller.gains
    one = base.with_(controller={**scaled, "gains": {**paper, "g_w": 1.0, "g_v": 1.0}})
    two = base.with_(controller={**scaled, "gains": {**paper, "g_w": 1.0, "g_v": 2.0}})
    assert one.controller.law == two.controller.law               # one law, values are inputs
    assert gain_names(one.controller.law)[-2:] == ("g_w", "g_v")  # declared order
    assert list(parameters(two)["gains"][-2:]) == [1.0, 2.0]
    ids = ["ineq.26", "conv.error"]
    repaired = base.with_(controller={"variant": "repaired"})
    unit = [(v.status, v.margin) for v in check_scenario(one, ids)]
    assert unit == [(v.status, v.margin) for v in check_scenario(repaired, ids)]
    doubled = base.with_(controller={"variant": "repaired",
                                     "gains": {**base.controller.gains,
                                               "k1": 2 * base.controller.gains["k1"]}})
    assert [v.margin for v in check_scenario(two, ids)] == \
        [v.margin for v in check_scenario(doubled, ids)]
    header = open(generate(tmp_path, two)["params"], encoding="utf-8").read()
    assert "k1 k2 a1 a2 b1 b2 c1 c2 g_w g_v" in header


#: K a function of one weighted norm of xi~: exact, and its v_xi bounded over all features.
RADIAL = {"K11": "k1/(s1**2*(a1 + (xi_tilde_1/s1)**2 + (xi_tilde_2/s2)**2)**1.5)",
          "K22": "k1/(s2**2*(a1 + (xi_tilde_1/s1)**2 + (xi_tilde_2/s2)**2)**1.5)",
          "gains": {"s1": 100.0, "s2": 50.0}, "name": "radial"}


@pytest.mark.slow
def test_a_radial_k_passes_every_obligation_with_a_bound_that_holds_on_a_dense_grid():
    import numpy as np

    from derivations import kinematic
    from derivations.symbols import D, a1, e1, e2, f, k1, xd1, xd2

    s = from_dict({"controller": RADIAL})
    mine = controller_claims.verdicts(s)
    assert [v.status for v in mine] == ["pass"] * 4, [v.summary for v in mine]
    bounded = mine[2]
    assert bounded.detail["method"] == "polar: one elliptic radius of xi~"
    assert "|v_1| <= 0.214, |v_2| <= 0.0778" in bounded.summary
    # Independently of the sampled check inside: |v_xi| on a grid of 2.25 million features.
    uc = controller_claims.controller(s)
    bounds, coupled = kinematic.polar_output_bound(sp.Matrix(uc.v_xi))
    values = {k1: 0.25, a1: 70.0, f: 850.0, D: 0.2, xd1: 0.0, xd2: 270.0}
    E1, E2 = np.meshgrid(np.linspace(-3000, 3000, 1501), np.linspace(-269, 5000, 1501))
    for entry, bound in zip(coupled, bounds):
        worst = np.abs(sp.lambdify((e1, e2), entry.subs(values), "numpy")(E1, E2)).max()
        assert worst <= float(bound.subs(values))
        assert worst >= 0.3 * float(bound.subs(values))            # and not vacuous


def test_the_polar_bound_fails_where_it_should():
    """A K decaying too slowly is not called bounded (undecided), and a wrong bound is caught
    by the sampled points (the check reports it instead of passing)."""
    from unittest import mock

    from derivations import kinematic

    slow = {**RADIAL, "K11": RADIAL["K11"].replace("**1.5", "**1.0"),
            "K22": RADIAL["K22"].replace("**1.5", "**1.0")}
    (v,) = controller_claims.verdicts(from_dict({"controller": slow}), ["kinematic.v_bounded"])
    assert v.status == "inconclusive" and "elliptic radius" in v.summary
    real = kinematic._sup_radial
    with mock.patch.object(kinematic, "_sup_radial",
                           lambda n, c0, ex: None if real(n, c0, ex) is None
                           else real(n, c0, ex) / 4):
        (v,) = controller_claims.verdicts(from_dict({"controller": RADIAL}),
                                          ["kinematic.v_bounded"])
    assert v.status == "error" and "bound violated" in v.summary
