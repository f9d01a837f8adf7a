"""The clairvoyant ceiling of a repair: the Clopper-Pearson interval against known values; a
scenario a command sequence can meet is found feasible, one whose target no reachable view
holds is found infeasible; commands that miss the spec are caught when re-run; the ceiling is
kept in the cache; a stop counts what its journal (and the confirmation's) holds; and a spec
above the ceiling is reported not met, naming it."""

import functools
import glob
import json
import math

import numpy as np
import pytest

from pvs_verify.runtime import stopping
from pvs_verify.runtime.journal import Journal
from pvs_verify.model.repair_spec import RepairSpec, SpecError, spec_from
from pvs_verify.model.scenario import Scenario
from pvs_verify.studies import ceiling as ceiling_module
from pvs_verify.studies.ceiling import (Ceiling, ceiling_of, clopper_pearson,
                                        decide_scenario)
from pvs_verify.outputs.formats import format_repair
from pvs_verify.studies.repair import at_camera_rate, confirm, repair, write_outputs

#: A short run (6 s, settled from 3 s on) so that one clairvoyant problem takes a second.
SHORT = Scenario(duration=6.0)
SPEC = RepairSpec().with_(performance={"settle_s": 3.0, "experiments": [1]})


def _at_rate(spec):
    return functools.partial(at_camera_rate, p=spec.performance)


def test_the_clopper_pearson_interval_has_its_known_values():
    # k = 0 and k = n have closed forms: 1 - (a/2)^(1/n) and (a/2)^(1/n).
    assert clopper_pearson(0, 10) == (0.0, pytest.approx(1 - 0.025 ** 0.1, abs=1e-12))
    assert clopper_pearson(10, 10) == (pytest.approx(0.025 ** 0.1, abs=1e-12), 1.0)
    # Tabulated exact intervals (Clopper and Pearson 1934; e.g. R's binom.test).
    assert clopper_pearson(5, 10) == pytest.approx((0.187086, 0.812914), abs=1e-6)
    # Its definition, by the binomial tails: at the lower end P(X >= k) = a/2, at the upper
    # end P(X <= k) = a/2.
    from scipy.stats import binom

    for k, n in ((1, 3), (92, 100), (199, 200)):
        low, high = clopper_pearson(k, n)
        assert binom.sf(k - 1, n, low) == pytest.approx(0.025, rel=1e-9)
        assert binom.cdf(k, n, high) == pytest.approx(0.025, rel=1e-9)
    assert math.isnan(clopper_pearson(0, 0)[0])
    with pytest.raises(ValueError):
        clopper_pearson(11, 10)


def test_a_reachable_view_is_found_feasible_and_an_unreachable_one_infeasible():
    p = SPEC.performance
    near = at_camera_rate(SHORT.with_(target={"position": (1.0, 0.1)}), p)
    found = decide_scenario(near, p)
    assert found.outcome == "feasible", found
    # Moving away at 1 m/s, faster than the 0.7 m/s the robot may command: from 3 s on no
    # command sequence keeps the target at the goal's distance (d_m within 5 px of 270 px).
    away = at_camera_rate(SHORT.with_(target={"position": (1.0, 0.0),
                                              "velocity": (1.0, 0.0)}), p)
    lost = decide_scenario(away, p)
    assert lost.outcome == "infeasible", lost
    assert "Infeasible_Problem_Detected" in lost.why


def test_commands_that_miss_the_spec_are_caught_when_re_run():
    p = SPEC.performance
    s = at_camera_rate(SHORT.with_(target={"position": (1.5, 0.2)}), p)
    frames, ratio = ceiling_module._grid(s)
    nodes = -(-frames // ratio)
    still = np.zeros((2, nodes))                         # standing still: never settled
    assert "|xi~| up to" in ceiling_module._rerun(s, p, still)
    turning = np.tile([[0.0], [1.5]], (1, nodes))        # turning on the spot: target lost
    assert "target left the field of view" in ceiling_module._rerun(s, p, turning)


def test_the_ceiling_is_computed_once_and_kept(tmp_path, monkeypatch):
    monkeypatch.setenv("PVS_VERIFY_CACHE", str(tmp_path / "cache"))
    r = SPEC.robustness.__class__(n=2, seed=3)
    first = ceiling_of(SHORT, SPEC.performance, r, _at_rate(SPEC), workers=1)
    assert first.n == 2 and first.decided + len(first.undecided) == 2
    calls = []
    monkeypatch.setattr(ceiling_module, "decide_scenario",
                        lambda *a, **k: calls.append(a) or None)
    again = ceiling_of(SHORT, SPEC.performance, r, _at_rate(SPEC), workers=1)
    assert again == first and calls == []
    # Other limits are another ceiling: computed, not taken from the first.
    with pytest.raises(AttributeError):
        other = SPEC.with_(performance={"max_v": 0.5})
        ceiling_of(SHORT, other.performance, r, _at_rate(other), workers=1)
    assert calls


def test_a_larger_sample_takes_the_scenarios_a_smaller_one_decided(tmp_path, monkeypatch):
    """Scenario i of the sample is the same whatever its size: a ceiling of 3 after one of 2
    decides only the third, gives what a ceiling of 3 computed alone gives, and a ceiling of
    2 after it decides nothing."""
    kind = SPEC.robustness.__class__
    monkeypatch.setenv("PVS_VERIFY_CACHE", str(tmp_path / "alone"))
    alone = ceiling_of(SHORT, SPEC.performance, kind(n=3, seed=3), _at_rate(SPEC), workers=1)
    monkeypatch.setenv("PVS_VERIFY_CACHE", str(tmp_path / "grown"))
    small = ceiling_of(SHORT, SPEC.performance, kind(n=2, seed=3), _at_rate(SPEC), workers=1)
    decided = []
    original = ceiling_module.decide_scenario
    monkeypatch.setattr(ceiling_module, "decide_scenario",
                        lambda s, *a, **k: decided.append(s.name) or original(s, *a, **k))
    grown = ceiling_of(SHORT, SPEC.performance, kind(n=3, seed=3), _at_rate(SPEC), workers=1)
    assert decided == ["sweep-3-2"]
    assert grown == alone and grown.n == 3
    again = ceiling_of(SHORT, SPEC.performance, kind(n=2, seed=3), _at_rate(SPEC), workers=1)
    assert again == small and decided == ["sweep-3-2"]


@pytest.mark.parametrize("value, says", [
    ("all", "robustness.share_of: must be one of 'family', 'feasible', got"),
    (1, "robustness.share_of: must be one of 'family', 'feasible', got 1"),
])
def test_a_bad_share_of_names_the_key(value, says):
    with pytest.raises(SpecError) as info:
        spec_from({"robustness": {"share_of": value}})
    assert says in str(info.value)
    assert spec_from({"robustness": {"share_of": "feasible"}}).robustness.share_of == "feasible"


@pytest.mark.slow
def test_the_share_of_the_feasible_counts_only_the_feasible_scenarios(tmp_path):
    spec = SPEC.with_(robustness={"n": 3, "seed": 3, "claims": ["ineq.22"],
                                  "share_of": "feasible"})
    given = Ceiling(3, (0, 2), (1,), (), 2 / 3, clopper_pearson(2, 3))
    rb = confirm(SHORT, spec, workers=1, ceiling=given)
    assert rb.share_of == "feasible" and rb.judged == 2
    family = confirm(SHORT, spec.with_(robustness={"share_of": "family"}), workers=1)
    assert family.judged == 3 and family.share == pytest.approx(rb.performance_met)
    held = 2 - sum(f"sweep-3-{i}" in rb.performance_failures for i in (0, 2))
    assert rb.share == pytest.approx(held / 2)
    assert rb.interval == clopper_pearson(held, 2)


@pytest.mark.parametrize("when", ["before", "after"])
def test_a_stop_while_the_confirmation_journals_a_scenario_counts_what_the_journal_holds(
        tmp_path, when):
    """SIGTERM (the command line's handler) just before or just after the confirmation's
    performance journal writes its second scenario: the count the stop gives is the number
    of lines that journal holds ("before" once said one more)."""
    from conftest import sigterm_in_write

    spec = SPEC.with_(robustness={"n": 3, "seed": 3, "claims": ["ineq.22"],
                                  "share_of": "family"})
    with sigterm_in_write(b'"index": 1, "missed"', when):
        with pytest.raises(stopping.Stopped) as stop:
            confirm(SHORT, spec, workers=1, out_dir=str(tmp_path))
    kept = Journal.read(str(tmp_path / "performance"))
    assert stop.value.done == len(kept.records) == 2 and sorted(kept.records) == [0, 1]


@pytest.mark.slow
def test_a_spec_above_the_ceiling_is_reported_not_met_naming_the_ceiling(tmp_path):
    # A command bound of 0.05 m/s: no command sequence closes the distance by 3 s.
    spec = spec_from({"structure": {"controller": "repaired"},
                      "proof": {"claims": ["kinematic.storage"]},
                      "performance": {"settle_s": 3.0, "experiments": [1], "max_v": 0.05},
                      "search": {"maxiter": 0, "popsize": 2, "scenarios": 0},
                      "robustness": {"n": 3, "seed": 3}})
    found = repair(spec, SHORT, out_dir=str(tmp_path / "o"), workers=1)
    assert not found.met
    assert found.ceiling is not None and found.ceiling.interval[1] < 0.99
    assert any(b.startswith("ceiling: the spec asks for 99% of the family, above the ceiling")
               for b in found.binding), found.binding
    paths = write_outputs(found, tmp_path / "o")
    doc = json.loads((tmp_path / "o" / "repair.json").read_text())
    assert doc["met"] is False and doc["ceiling"]["n"] == 3
    assert doc["ceiling"]["share"] == found.ceiling.share
    assert doc["ceiling"]["interval"] == list(found.ceiling.interval)
    assert doc["ceiling"]["undecided"] == len(found.ceiling.undecided)
    assert "ceiling              clairvoyant bound on 3 scenarios" in format_repair(found, paths)


def test_a_ceiling_another_process_is_computing_is_waited_for(tmp_path):
    import threading
    import time

    order = []

    def second():
        with ceiling_module._held(tmp_path):
            order.append("second")

    with ceiling_module._held(tmp_path):
        other = threading.Thread(target=second)
        other.start()
        time.sleep(1.5)
        order.append("first done")
    other.join()
    assert order == ["first done", "second"]


@pytest.mark.parametrize("when", ["before", "after"])
def test_a_stop_while_a_bound_is_journaled_counts_what_the_journal_holds(
        tmp_path, monkeypatch, when):
    """SIGTERM (the command line's handler) just before or just after the ceiling's second
    scenario is written to its journal: the line is written whole and counted, the ceiling
    stops, and the count it gives is the journal's ("before" once said one more)."""
    from conftest import sigterm_in_write

    monkeypatch.setenv("PVS_VERIFY_CACHE", str(tmp_path / "cache"))
    with sigterm_in_write(b'"index": 1,', when):
        with pytest.raises(stopping.Stopped) as stop:
            ceiling_of(SHORT, SPEC.performance, SPEC.robustness.__class__(n=3, seed=3),
                       _at_rate(SPEC), workers=1)
    [folder] = glob.glob(str(tmp_path / "cache" / "**" / "ceiling_*"), recursive=True)
    kept = Journal.read(folder)
    assert stop.value.done == len(kept.records) == 2 and sorted(kept.records) == [0, 1]
