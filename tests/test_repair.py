"""pvs-verify repair: a bad specification is exit 2 in one line; a spec that cannot be met is
reported as not met with what binds; a spec that can be met is met; and the repaired
controller's TOML reproduces its verdicts and performance."""

import io
import json

import pytest

from pvs_verify.cli import main
from pvs_verify.numeric.checker import check_scenario
from pvs_verify.studies.repair import experiments_performance, repair
from pvs_verify.model.repair_spec import SpecError, spec_from
from pvs_verify.model.scenario import load_scenario

#: A small search and sweep, so that a test takes seconds.
QUICK = {"search": {"maxiter": 4, "popsize": 4, "scenarios": 4},
         "robustness": {"n": 6, "share": 0.5}}


def _spec(**sections):
    doc = {k: dict(v) for k, v in QUICK.items()}
    for k, v in sections.items():
        doc.setdefault(k, {}).update(v)
    return doc


@pytest.mark.parametrize("doc, says", [
    ({"search": {"bogus": 1}}, "search.bogus: unknown key"),
    ({"nonsense": {}}, "nonsense: unknown section"),
    ({"performance": {"max_v": -1.0}}, "performance.max_v: must be in (0, 100] m/s, got -1"),
    ({"performance": {"max_v": 10 ** 1900}},
     "performance.max_v: must be a finite number, got an integer of 1901 digits"),
    ({"performance": {"experiments": [4]}}, "experiments are 1, 2, 3"),
    ({"proof": {"claims": ["vision.J1"]}}, "proof.claims: unknown claim"),
    ({"structure": {"controller": "magic"}}, "structure.controller: must be one of"),
    ({"search": {"gains": "k1"}}, "search.gains: must be a non-empty array"),
    ({"search": {"margin": 1.0}}, "search.margin: must be in [0, 1)"),
    ({"search": {"margin": -0.1}}, "search.margin: must be in [0, 1), got -0.1"),
    ({"robustness": {"n": 0}}, "robustness.n: must be an integer >= 1, got 0"),
    ({"search": {"popsize": 1}}, "search.popsize: must be an integer >= 2"),
    ({"search": {"seed": 1.5}}, "search.seed: must be an integer >= 0, got 1.5"),
    ({"performance": {"seed": True}}, "performance.seed: must be an integer >= 0"),
    ({"robustness": {"share": 0}}, "robustness.share: must be in (0, 1], got 0"),
    ({"proof": {"claims": ["kinematic.storage", "kinematic.storage"]}}, "names an entry twice"),
    ({"robustness": {"claims": [1]}}, "robustness.claims: must hold strings, got 1"),
])
def test_a_bad_spec_names_the_key(doc, says):
    with pytest.raises(SpecError) as info:
        spec_from(doc)
    assert says in str(info.value)


def test_a_bad_spec_file_is_exit_2_in_one_line(tmp_path, capsys):
    bad = tmp_path / "spec.toml"
    bad.write_text("[search]\ngains = ['k9']\n")
    assert main(["repair", "--spec", str(bad), "--out", str(tmp_path / "o")],
                out=io.StringIO()) == 2
    err = capsys.readouterr().err
    assert "search.gains: no gain 'k9'" in err and err.count("\n") == 1
    assert main(["repair", "--out", str(tmp_path / "empty"), "--resume"],
                out=io.StringIO()) == 2
    err = capsys.readouterr().err
    assert "--resume: no repair to resume in" in err and err.count("\n") == 1


@pytest.mark.slow
def test_a_spec_that_cannot_be_met_is_reported_not_met_with_what_binds(tmp_path):
    path = tmp_path / "spec.toml"
    path.write_text("[structure]\ncontroller = 'repaired'\n"
                    "[search]\nmaxiter = 2\npopsize = 3\nscenarios = 0\n"
                    "[robustness]\nn = 6\n")
    out = io.StringIO()
    assert main(["repair", "--spec", str(path), "--out", str(tmp_path / "o")], out=out) == 1
    text = out.getvalue()
    assert "spec NOT met" in text and "binding              kinematic.v_bounded: fail" in text
    doc = json.loads((tmp_path / "o" / "repair.json").read_text())
    assert doc["met"] is False and any("v_bounded" in b for b in doc["binding"])
    assert (tmp_path / "o" / "experiment1.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.slow
def test_a_spec_that_can_be_met_is_met_and_its_toml_reproduces_it(tmp_path):
    # Without the v_xi bound, and with the robot's own speed limit as the command bound.
    spec = spec_from(_spec(structure={"controller": "repaired"},
                           proof={"claims": ["kinematic.storage",
                                             "kinematic.passivity_identity"]},
                           performance={"max_v": 1.3}))
    result = repair(spec, out_dir=str(tmp_path))
    assert result.met, result.binding
    assert all(r.met for r in result.performance.values())
    from pvs_verify.studies.repair import write_outputs

    paths = write_outputs(result, tmp_path)
    # The repaired controller's closed loop, reproduced in C on each experiment by repair().
    assert tuple(sorted(result.c_closed_loop)) == spec.performance.experiments
    assert all(r["agree"] is True for r in result.c_closed_loop.values())
    assert "#define PVS_STEP pvs_step_repaired" in (tmp_path / "c" / "pvs_params.h").read_text()
    again = load_scenario(paths["toml"])
    assert again.controller == result.scenario.controller
    assert experiments_performance(again, spec.performance) == result.performance
    ids = ["ineq.26", "conv.error"]
    assert [(v.status, v.margin) for v in check_scenario(again, ids)] == \
        [(v.status, v.margin) for v in check_scenario(result.scenario, ids)]


@pytest.mark.slow
def test_an_interrupted_repair_keeps_its_work_and_resumes_to_the_same_result(tmp_path,
                                                                            monkeypatch):
    from pvs_verify.studies import repair as repair_module

    # Two gains and one experiment: a search of a few generations, interrupted in its first.
    spec = spec_from(_spec(robustness={"n": 4}, search={"gains": ["k1", "Kc_1"]},
                           performance={"experiments": [1]}))
    whole = repair(spec)
    assert whole.candidates > 8                            # more than the first generation
    calls = {"n": 0}
    real = repair_module.performance

    def interrupting(s, sp):
        calls["n"] += 1
        if calls["n"] == 23:
            raise KeyboardInterrupt
        return real(s, sp)

    monkeypatch.setattr(repair_module, "performance", interrupting)
    out = tmp_path / "r"
    from pvs_verify.runtime.stopping import Stopped

    with pytest.raises(Stopped) as info:                   # one process: the calls are counted
        repair(spec, out_dir=str(out), workers=1)
    assert info.value.unit == "candidates" and info.value.done >= 1
    kept = (out / "search" / "journal.jsonl").read_text().splitlines()
    assert len(kept) > 1                                   # meta + finished candidates
    calls["n"] = -10**9                                    # no more interruptions
    resumed = repair(spec, out_dir=str(out), resume=True, workers=1)
    assert resumed.scenario.controller == whole.scenario.controller
    assert resumed.binding == whole.binding and resumed.candidates == whole.candidates
    runs_after = calls["n"] + 10**9
    per_candidate = len(spec.performance.experiments) + spec.search.scenarios
    assert runs_after < whole.candidates * per_candidate      # the kept ones were not rerun
    other = spec_from(_spec(robustness={"n": 4}, search={"gains": ["k1", "Kc_1"], "seed": 1},
                            performance={"experiments": [1]}))
    with pytest.raises(repair_module.JournalError, match="other work"):
        repair(other, out_dir=str(out), resume=True)


@pytest.mark.slow
def test_sigterm_stops_the_command_with_exit_130_and_resume_finishes_it(tmp_path):
    import subprocess
    import sys

    from conftest import sigterm_after

    spec = tmp_path / "spec.toml"
    spec.write_text("[search]\nmaxiter = 4\npopsize = 4\nscenarios = 4\ngains = ['k1', 'Kc_1']\n"
                    "[robustness]\nn = 4\nshare = 0.5\n[proof]\nclaims = ['kinematic.storage']\n"
                    "[performance]\nexperiments = [1]\n")
    out = tmp_path / "r"
    cmd = [sys.executable, "-m", "pvs_verify.cli", "repair", "--spec", str(spec), "--out",
           str(out)]
    code, err = sigterm_after(cmd, out / "search" / "journal.jsonl", 3)
    assert code == 130, err
    assert "--resume" in err and err.count("\n") == 1
    done = subprocess.run([*cmd, "--resume"], capture_output=True, text=True, timeout=300)
    assert done.returncode in (0, 1), done.stderr
    assert "repair of the radial structure" in done.stdout


def test_a_closed_loop_not_reproduced_in_c_binds(tmp_path, monkeypatch):
    """The C requirement can fail: a C run that differs from the Python one is a binding
    requirement of the result (and of repair.json)."""
    from pvs_verify.numeric import c_closed_loop
    from pvs_verify.studies.repair import RepairResult, reproduce_in_c, write_outputs

    spec = spec_from(_spec(structure={"controller": "repaired"}, performance={"experiments": [2]}))
    monkeypatch.setattr(c_closed_loop, "reproduce", lambda s, folder: {
        "agree": False, "message": "state differs by 0.5"})
    from pvs_verify.model.scenario import Scenario

    found = RepairResult(Scenario(), (), {}, 0.0, 0, spec=spec)
    assert found.met
    result = reproduce_in_c(found, tmp_path)
    assert found.met and not result.met                  # a new result; the one given is kept
    assert result.binding == ("C: experiment 2's closed loop in C: state differs by 0.5",)
    write_outputs(result, tmp_path)
    doc = json.loads((tmp_path / "repair.json").read_text())
    assert doc["met"] is False and doc["c_closed_loop"]["2"]["agree"] is False


@pytest.mark.slow
def test_the_radial_structure_is_the_examples_controller_and_meets_its_obligations():
    from pvs_verify.studies.repair import obligations
    from pvs_verify.model.repair_spec import STRUCTURES, structure_base

    example = load_scenario("examples/radial_controller.toml").controller
    base = structure_base(spec_from({}))
    preset = STRUCTURES["radial"]
    assert (base.controller.K11, base.controller.K22) == (example.K11, example.K22) \
        == (preset["K11"], preset["K22"])
    assert {k: base.controller.gains[k] for k in ("s1", "s2")} == preset["gains"]
    spec = spec_from({})
    assert spec.search.gains == ("k1", "a1", "s1", "s2", "Kc_1", "l_v", "k_v")
    assert spec_from({"structure": {"controller": "repaired"}}).search.gains == ("k1", "k2")
    assert [v.status for v in obligations(base, spec.proof)] == ["pass"] * 4


def test_kc_and_the_compensation_are_searched_like_gains():
    from pvs_verify.model.repair_spec import searched_values, with_gains
    from pvs_verify.model.scenario import Scenario

    spec = spec_from({"search": {"gains": ["k1", "Kc_2", "l_omega"]}})
    s = with_gains(Scenario(), spec, [1.0, -1.0, 0.5])
    paper = Scenario().controller
    assert s.controller.gains["k1"] == pytest.approx(10 * paper.gains["k1"])
    assert s.controller.Kc == pytest.approx((paper.Kc[0], paper.Kc[1] / 10))
    assert s.controller.compensation["l_omega"] == pytest.approx(
        10 ** 0.5 * paper.compensation["l_omega"])
    assert list(searched_values(s, spec)) == ["k1", "Kc_2", "l_omega"]
    with pytest.raises(SpecError, match="no gain 'Kc_3'"):
        repair(spec_from({"search": {"gains": ["Kc_3"]}}))


def test_the_requirements_a_run_misses_are_named():
    from pvs_verify.studies.repair import RunPerformance

    p = spec_from({}).performance
    ok = RunPerformance(True, 4.9, 0.69, 1.4, True, "", 60.0, 60.0)
    assert ok.missed(p) == [] and ok.violation(p) == 0.0
    bad = RunPerformance(False, 5.1, 0.71, 1.4, False, "target lost", 30.0, 60.0)
    assert bad.missed(p) == ["in view", "|xi~| settled", "|v|"]
    assert "target lost at t = 30.0 s" in bad.why(p) and bad.violation(p) > 15.0


@pytest.mark.slow
def test_several_structures_are_searched_and_the_best_is_kept(tmp_path):
    """A structure that fails an obligation is rejected unsearched, with the reason; of the
    others the one that passes every obligation wins over one that does not."""
    path = tmp_path / "spec.toml"
    path.write_text("[structure]\ncontroller = ['printed', 'repaired', 'radial']\n"
                    "[search]\nmaxiter = 1\npopsize = 2\nscenarios = 0\n[robustness]\nn = 4\n")
    out = io.StringIO()
    code = main(["repair", "--spec", str(path), "--out", str(tmp_path / "o")], out=out)
    text = out.getvalue()
    assert code == 1 and text.startswith("repair of the radial structure: spec NOT met")
    assert "structure printed    rejected, not searched: kinematic.storage fail" in text
    assert "structure repaired   rejected, not searched: kinematic.v_bounded fail" in text
    assert "structure radial     spec NOT met" in text
    doc = json.loads((tmp_path / "o" / "repair.json").read_text())
    assert doc["structure"] == "radial"
    assert [s["structure"] for s in doc["structures"]] == ["printed", "repaired", "radial"]
    assert (tmp_path / "o" / "radial" / "search" / "journal.jsonl").exists()
    assert not (tmp_path / "o" / "printed").exists()
    # Without the v_xi obligation both are searched, and the ranking decides.
    path.write_text(path.read_text() + "[proof]\nclaims = ['kinematic.storage']\n")
    out = io.StringIO()
    main(["repair", "--spec", str(path), "--out", str(tmp_path / "p")], out=out)
    text = out.getvalue()
    assert "structure repaired   spec NOT met" in text and "structure radial     spec" in text
    assert (tmp_path / "p" / "repaired" / "search" / "journal.jsonl").exists()


@pytest.mark.parametrize("controller, says", [
    ("['radial', 'radial']", "each named once"), ("[]", "must be non-empty"),
    ("['radial', 'magic']", "or a list of them), got 'magic'"),
])
def test_a_bad_list_of_structures_is_exit_2(tmp_path, capsys, controller, says):
    path = tmp_path / "spec.toml"
    path.write_text(f"[structure]\ncontroller = {controller}\n")
    assert main(["repair", "--spec", str(path), "--out", str(tmp_path / "o")],
                out=io.StringIO()) == 2
    err = capsys.readouterr().err
    assert says in err and err.count("\n") == 1


@pytest.mark.slow
def test_when_every_structure_fails_an_obligation_the_first_is_searched_and_not_met(tmp_path):
    from pvs_verify.studies.repair import repair

    spec = spec_from(_spec(structure={"controller": ["printed", "repaired"]},
                           search={"maxiter": 1, "popsize": 2, "scenarios": 0}))
    result = repair(spec)
    assert not result.met and result.structure == "printed"
    assert [n for n, _ in result.structures] == ["printed", "repaired"]
    assert all(o.startswith("rejected") for _, o in result.structures)
    assert any(b.startswith("kinematic.storage: fail") for b in result.binding)


@pytest.mark.slow
def test_the_obligations_are_decided_again_for_the_gains_found(monkeypatch):
    from pvs_verify.studies import repair as repair_module
    from pvs_verify.studies.repair import obligations
    from pvs_verify.model.repair_spec import structure_base

    spec = spec_from(_spec(search={"maxiter": 1, "popsize": 2, "scenarios": 0},
                           robustness={"n": 2}))
    result = repair(spec)
    found = obligations(result.scenario, spec.proof)
    assert [v.to_dict() for v in result.proof] == [v.to_dict() for v in found]
    at_base = obligations(structure_base(spec), spec.proof)
    assert found[2].summary != at_base[2].summary        # the bound of the gains found
    # Where the gains found break an obligation the base passed, it binds.
    real = repair_module.obligations
    calls = []

    def second_fails(s, sp, performance=None):
        calls.append(s)
        verdicts = real(s, sp, performance)
        if len(calls) == 2:
            import dataclasses
            verdicts[0] = dataclasses.replace(verdicts[0], status="fail", summary="broken")
        return verdicts

    monkeypatch.setattr(repair_module, "obligations", second_fails)
    result = repair(spec)
    assert "kinematic.storage: fail with the gains found: broken" in result.binding


def test_each_scenario_of_the_family_sees_its_own_pixel_noise():
    """The family's runs at camera rate draw independent noise (one stream per scenario, from
    the spec's seed, the sweep's seed and the index), the experiments the spec's seed; the
    confirmation judges each scenario on its own stream. One sequence shared by every run made
    them all meet, or all miss, on the same bursts of it."""
    import numpy as np

    from pvs_verify.numeric.simulation import simulate
    from pvs_verify.studies import repair as repair_module
    from pvs_verify.studies.sweep import SweepPlan

    p = spec_from({}).performance
    seeds = {repair_module.noise_seed(p, (0, i)) for i in range(50)}
    assert len(seeds) == 50 and p.seed not in seeds
    assert repair_module.noise_seed(p, (0, 7)) == repair_module.noise_seed(p, (0, 7))
    assert repair_module.noise_seed(p, (1, 7)) != repair_module.noise_seed(p, (0, 7))
    other = spec_from({"performance": {"seed": 5}}).performance
    assert repair_module.noise_seed(other, (0, 7)) != repair_module.noise_seed(p, (0, 7))
    base = load_scenario("examples/repaired_prefiltered.toml")
    assert repair_module.at_camera_rate(base, p, 1).camera.seed == p.seed   # an experiment
    plan = SweepPlan(2, 0, base.with_(duration=3.0), fixed_gains=True)
    runs = [repair_module.at_camera_rate(plan.scenario(i), p, draw=(0, i)) for i in range(2)]
    noise = [simulate(s).signals["xi_meas"] - simulate(s).signals["xi"] for s in runs]
    assert not np.allclose(noise[0][:20], noise[1][:20])      # not the same sequence
    same = runs[0].with_(camera={"seed": runs[1].camera.seed})
    assert np.allclose(simulate(same).signals["xi_meas"] - simulate(same).signals["xi"],
                       noise[1])                              # the stream is the seed's
    judged = repair_module._missed_in(plan, p, [0, 1])
    assert judged == [(i, repair_module.performance(runs[i], p).missed(p)) for i in range(2)]


def test_the_family_drawn_together_is_the_family_drawn_one_by_one():
    """``families_at_camera_rate`` (the search's and the confirmation's draw: the family's
    geometry at t = 0 checked in one call) gives each scenario that ``family_at_camera_rate``
    gives alone, its own noise stream included; a different plan gives other scenarios."""
    from pvs_verify.studies import repair as repair_module
    from pvs_verify.studies.sweep import SweepPlan

    p = spec_from({}).performance
    plan = SweepPlan(40, 0, load_scenario("examples/repaired_prefiltered.toml"), fixed_gains=True)
    indices = [5, 0, 33, 2]
    together = repair_module.families_at_camera_rate(plan, indices, p)
    alone = [repair_module.family_at_camera_rate(plan, i, p) for i in indices]
    assert together == alone
    assert len({s.camera.seed for s in together}) == len(indices)
    other = SweepPlan(40, 1, plan.base, fixed_gains=True)
    assert repair_module.families_at_camera_rate(other, indices, p) != together


def test_the_searchs_progress_counts_up_to_the_candidates_it_runs():
    """The search's progress total is the most candidates it can run: the population's size
    (for a Sobol population scipy rounds popsize x gains up to a power of two) times the
    generations. It was popsize x gains x generations, which the count then passed."""
    import math

    from pvs_verify.model.repair_spec import structure_base
    from pvs_verify.studies import repair as repair_module

    spec = spec_from({"structure": {"controller": "repaired"},
                      "search": {"maxiter": 1, "popsize": 3, "scenarios": 0},
                      "performance": {"experiments": [2]}})
    seen = []
    _, _, n = repair_module.search_gains(structure_base(spec), spec,
                                         progress=lambda done, total: seen.append((done, total)),
                                         workers=1)
    assert seen and all(done <= total for done, total in seen), seen
    gains = len(spec.search.gains)
    population = 2 ** math.ceil(math.log2(3 * gains))
    assert population != 3 * gains                      # the case the old total got wrong
    assert {total for _, total in seen} == {2 * population}
    assert seen[-1][0] == n
