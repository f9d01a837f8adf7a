"""The reference prefilter between (23) and (30), its scenario keys, its two loops, and the
claim kinematic.commands_bounded; each check shown to fail on a wrong input."""

import io
import math

import numpy as np
import pytest
import sympy as sp

from derivations.command_bounds import Interval, command_bound, interval_of, reachable_speeds
from derivations.paper_numbers import PAPER_COMPENSATION, PIONEER_PARAMETERS
from pvs_verify.cli import main
from pvs_verify.compiled.codegen import generate
from pvs_verify.model.casadi_functions import functions
from pvs_verify.model.experiments import experiment
from pvs_verify.model.prefilter import prefilter_step
from pvs_verify.model.repair_spec import (COMMANDS_BOUNDED, RepairSpec, SpecError, spec_from,
                                          structure_base, with_gains)
from pvs_verify.model.scenario import Scenario, ScenarioError, to_toml
from pvs_verify.numeric.c_closed_loop import reproduce, reproduce_generated
from pvs_verify.numeric.commands_bounded import commands_bounded
from pvs_verify.numeric.simulation import simulate
from pvs_verify.studies.repair import at_camera_rate, family_ranges, obligations, on_experiment
from pvs_verify.studies.sweep import SweepPlan

THETA = PIONEER_PARAMETERS["martins2009"]
ON = {"prefilter_v": 0.55, "prefilter_omega": 1.1, "prefilter_a_v": 0.5,
      "prefilter_a_omega": 1.0}
SAMPLED = {"simulation": {"mode": "sampled"}}
#: The radial controller with the gains the default repair found (docs/repair.md).
FOUND = {"gains": {"k1": 0.2485, "a1": 0.6056, "s1": 432.4, "s2": 347.7},
         "Kc": 7.406, "compensation": {"l_v": 0.002041, "k_v": 0.1853}}


def _radial(prefilter=None):
    base = structure_base(RepairSpec())
    c = base.controller
    return base.with_(controller={"gains": {**c.gains, **FOUND["gains"]},
                                  "Kc": (FOUND["Kc"], c.Kc[1]),
                                  "compensation": {**c.compensation, **FOUND["compensation"]},
                                  **(prefilter or {})})


# ------------------------------------------------------------------------ the scenario keys

def test_the_prefilter_is_off_by_default_and_written_only_when_on():
    assert not Scenario().controller.prefiltered
    assert "prefilter" not in to_toml(Scenario())
    on = Scenario().with_(controller=ON)
    assert on.controller.prefiltered and "prefilter_a_omega = 1.0" in to_toml(on)


@pytest.mark.parametrize("keys, key", [
    ({"prefilter_v": 0.5}, "controller.prefilter_omega"),
    ({**ON, "prefilter_a_v": 0.0}, "controller.prefilter_a_v"),
    ({**ON, "prefilter_v": -0.1}, "controller.prefilter_v"),
])
def test_a_partial_or_negative_prefilter_is_refused_naming_the_key(keys, key):
    with pytest.raises(ScenarioError, match=key.replace(".", r"\.")):
        Scenario().with_(controller=keys)


# --------------------------------------------------------------------------- the step

def _bounded(mu_f, rate, bound, a):
    return bool(np.all(np.abs(mu_f) <= bound + 1e-15) and np.all(np.abs(rate) <= a + 1e-12))


def test_a_step_keeps_mu_f_and_its_rate_within_the_bounds():
    rng = np.random.default_rng(0)
    f = prefilter_step()
    bound, a, T = np.array([0.55, 1.1]), np.array([0.5, 1.0]), 0.1
    for _ in range(300):
        prev = rng.uniform(-1, 1, 2) * bound
        ref, ref_dot = rng.normal(0, 2, 2), rng.normal(0, 5, 2)
        mu_f, rate = (np.asarray(x).ravel() for x in f(prev, ref, ref_dot, bound, a, T))
        assert _bounded(mu_f, rate, bound, a)
        assert np.all(np.abs(mu_f - prev) <= a * T + 1e-15)
    # where a component passes through, mu_f is mu_ref and its rate the law's, clipped
    mu_f, rate = (np.asarray(x).ravel() for x in f([0.1, 0.2], [0.11, 0.25], [0.3, 7.0],
                                                   bound, a, T))
    assert np.allclose(mu_f, [0.11, 0.25]) and np.allclose(rate, [0.3, 1.0])
    # the check itself fails on an unfiltered reference
    assert not _bounded(np.array([0.9, 0.0]), np.zeros(2), bound, a)


# ---------------------------------------------------------------------------- the loops

CASE = experiment(2).with_(duration=10.0, camera={"noise": 1.0, "seed": 3},
                           estimator={"kind": "alpha-beta"}, robot={"limits": True},
                           controller=ON, **SAMPLED)


def _differences(a, b):
    assert len(a.t) == len(b.t) and a.status == b.status
    return {name: float(np.max(np.abs(a.signals[name] - b.signals[name])) /
                        max(float(np.max(np.abs(b.signals[name]))), 1e-300))
            for name in ("mu", "mu_ref", "mu_f", "mu_r", "mu_ref_dot")}


def test_the_compiled_prefiltered_loop_is_the_reference_loop():
    d = _differences(simulate(CASE, compiled=True), simulate(CASE))
    assert max(d.values()) < 1e-6, d
    wrong = CASE.with_(controller={"prefilter_a_v": 0.45})
    assert max(_differences(simulate(wrong, compiled=True), simulate(CASE)).values()) > 1e-6


def test_without_the_prefilter_mu_f_is_mu_ref_in_both_loops():
    s = CASE.with_(controller={k: 0.0 for k in ON})
    for run in (simulate(s), simulate(s, compiled=True)):
        assert np.array_equal(run.signals["mu_f"], run.signals["mu_ref"])


def test_a_continuous_run_says_it_has_no_prefilter():
    s = experiment(1).with_(duration=2.0, controller=ON)
    assert "sampled mode only" in (simulate(s).note or "")
    assert "prefilter" not in (simulate(experiment(1).with_(duration=2.0)).note or "")


def test_prefiltered_runs_command_within_the_claimed_bound():
    """On scenarios of the family at camera rate the commands stay within the exact bound,
    mu_f within the prefilter's bounds and steps; the unfiltered controller exceeds the same
    bound on some of them (the check fails on it)."""
    spec = spec_from({"structure": {"controller": "radial_prefiltered"}})
    p = spec.performance
    s = _radial(ON)
    b = command_bound(THETA, s.controller.compensation, (1.2, 5.236), (0.55, 1.1), (0.5, 1.0))
    bound = np.array([float(b.v), float(b.omega)])
    steps = np.array([0.5, 1.0]) / p.control_hz + 1e-12
    exceeded = 0
    for i in range(24):
        one = SweepPlan(24, 0, s, fixed_gains=True).scenario(i)
        run = simulate(at_camera_rate(one, p), compiled=True)
        assert np.all(np.abs(run.signals["mu_r"]) <= bound)
        assert np.all(np.abs(run.signals["mu_f"]) <= [0.55 + 1e-12, 1.1 + 1e-12])
        assert np.all(np.abs(np.diff(run.signals["mu_f"], axis=0)) <= steps)
        plain = simulate(at_camera_rate(one.with_(controller={k: 0.0 for k in ON}), p),
                         compiled=True)
        exceeded += bool(np.any(np.abs(plain.signals["mu_r"]) > bound))
    assert exceeded > 0


# ------------------------------------------------------------------- the exact bound

def test_interval_arithmetic_encloses_the_values_and_refuses_what_it_cannot():
    x, y, z = sp.symbols("x y z", real=True)
    expr = 3 * x * y - z ** 2 + sp.Rational(1, 3) * sp.tanh(5 * z)
    half, one, two = sp.Rational(1, 2), sp.Integer(1), sp.Integer(2)
    box = {x: Interval(-half, two), y: Interval(-one, one), z: Interval(-half, two)}
    enclosure = interval_of(expr, box)
    assert enclosure == Interval(-6 - 4 - sp.Rational(1, 3), 6 + sp.Rational(1, 3))
    f = sp.lambdify((x, y, z), expr)
    rng = np.random.default_rng(1)
    values = [f(rng.uniform(-0.5, 2), rng.uniform(-1, 1), rng.uniform(-0.5, 2))
              for _ in range(4000)]
    assert enclosure.low <= min(values) and max(values) <= enclosure.high
    assert max(values) > float(enclosure.high) - 1.0      # close: each symbol once but z
    with pytest.raises(ValueError, match="no interval"):
        interval_of(x + sp.Symbol("z"), box)
    with pytest.raises(ValueError, match="no interval rule"):
        interval_of(sp.exp(x), box)


def test_the_command_bound_holds_on_the_box_and_not_beyond_it():
    comp = dict(PAPER_COMPENSATION)
    box, ref, rates = (1.2, 5.236), (0.55, 1.1), (0.5, 1.0)
    b = command_bound(THETA, comp, box, ref, rates)
    fn = functions()
    theta, gains = np.array(THETA), np.array([comp[k] for k in PAPER_COMPENSATION])
    rng = np.random.default_rng(2)

    def largest(scale):
        worst = np.zeros(2)
        for _ in range(3000):
            mu = rng.uniform(-1, 1, 2) * box
            mu_f, rate = rng.choice([-1, 1], 2) * ref, rng.choice([-1, 1], 2) * rates
            out = np.abs(np.asarray(fn.compensation(mu, scale * mu_f, scale * rate, theta,
                                                    gains)).ravel())
            worst = np.maximum(worst, out)
        return worst

    inside = largest(1.0)
    assert inside[0] <= float(b.v) and inside[1] <= float(b.omega)
    assert inside[0] > 0.95 * float(b.v) and inside[1] > 0.95 * float(b.omega)   # tight
    outside = largest(1.2)                              # a reference beyond the prefilter's
    assert outside[0] > float(b.v) or outside[1] > float(b.omega)


def test_the_reachable_box_is_kept_and_a_small_one_is_not():
    b = command_bound(THETA, PAPER_COMPENSATION, (1.2, 5.236), (0.55, 1.1), (0.5, 1.0))
    assert reachable_speeds(THETA, (b.v, b.omega), (1.2, 5.236))
    assert not reachable_speeds(THETA, (b.v, b.omega), (0.5, 1.0))


def test_the_dynamic_closed_loop_holds_with_mu_f_and_fails_with_another_difference():
    """(33) is derived for any reference as free symbols, so for mu_f too; T fed another
    difference than mu - (the reference tracked) is caught."""
    from derivations import dynamics, paper
    from derivations.symbols import mu_t1

    assert dynamics.check_dynamic_closed_loop().status == "pass"
    shifted = paper.T_32.subs(mu_t1, mu_t1 + sp.Rational(1, 10))

    def wrong(ref, rate):
        return dynamics.compensation_law(ref, rate, T=shifted)

    assert dynamics.check_dynamic_closed_loop(law=wrong).status == "fail"


# -------------------------------------------------------------------------- the claim

def test_the_claim_fails_for_the_radial_controller_without_the_prefilter():
    v = commands_bounded(_radial(), 0.7, 1.5, family_ranges())
    assert v.id == COMMANDS_BOUNDED and v.status == "fail", v
    assert "counterexample" in v.detail


def test_the_claim_passes_for_the_prefiltered_one_and_fails_for_loose_bounds():
    v = commands_bounded(_radial(ON), 0.7, 1.5, family_ranges())
    assert v.status == "pass", v
    loose = commands_bounded(_radial({**ON, "prefilter_v": 0.7}), 0.7, 1.5, family_ranges())
    assert loose.status == "fail" and "corner" in loose.summary, loose
    tight_spec = commands_bounded(_radial(ON), 0.6, 1.5, family_ranges())
    assert tight_spec.status == "fail", tight_spec


# ---------------------------------------------------------------------- repair and C

def test_the_prefiltered_structure_adds_the_claim_to_its_obligations_only():
    assert COMMANDS_BOUNDED not in spec_from({}).proof.claims
    pre = spec_from({"structure": {"controller": "radial_prefiltered"}})
    assert pre.proof.claims[-1] == COMMANDS_BOUNDED and "l_v" not in pre.search.gains
    own = spec_from({"structure": {"controller": "radial_prefiltered"},
                     "proof": {"claims": ["kinematic.storage"]}})
    assert own.proof.claims == ("kinematic.storage",)
    with pytest.raises(SpecError, match="unknown claim"):
        spec_from({"proof": {"claims": ["kinematic.commands_bound"]}})
    base = structure_base(pre)
    assert base.controller.prefiltered
    scaled = with_gains(base, pre.with_(search={"gains": ["prefilter_v"]}), [math.log10(0.5)])
    assert scaled.controller.prefilter_v == pytest.approx(0.275)


def test_the_obligations_keep_the_spec_order_and_decide_the_claim():
    spec = spec_from({"structure": {"controller": "radial"},
                      "proof": {"claims": [COMMANDS_BOUNDED, "kinematic.closed_loop"]}})
    verdicts = obligations(_radial(), spec.proof, spec.performance)
    assert [v.id for v in verdicts] == [COMMANDS_BOUNDED, "kinematic.closed_loop"]
    assert verdicts[0].status == "fail"


def test_the_generated_c_reproduces_the_prefiltered_closed_loop(tmp_path):
    """The closed-loop program in C with pvs_prefilter agrees with the Python loop; the same C
    against another prefilter's Python loop does not; a controller without the prefilter
    generates no pvs_prefilter."""
    s = on_experiment(_radial(ON), 2).with_(robot={"limits": True}, duration=20.0, **SAMPLED)
    record = reproduce_generated(s, tmp_path / "c")
    if record["agree"] is None:
        pytest.skip(record["message"])                      # no C compiler here
    assert record["agree"] is True, record
    assert "pvs_prefilter(" in (tmp_path / "c" / "pvs_controller.h").read_text()
    other = s.with_(controller={"prefilter_a_v": 0.3})
    assert reproduce(other, tmp_path / "c")["agree"] is False
    paths = generate(str(tmp_path / "plain"), Scenario())
    assert "pvs_prefilter" not in open(paths["h"]).read()
    assert "PVS_PREFILTER" not in open(paths["params"]).read()
    path = tmp_path / "s.toml"
    path.write_text(to_toml(Scenario().with_(controller=ON)))
    assert main(["codegen", "--scenario", str(path), "--out", str(tmp_path / "o")],
                out=io.StringIO()) == 0
    assert "#define PVS_PREFILTERED 1" in (tmp_path / "o" / "pvs_params.h").read_text()
