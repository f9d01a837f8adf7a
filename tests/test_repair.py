"""pvs-verify repair: a bad specification is exit 2 in one line; a spec that cannot be met is
reported as not met with what binds; a spec that can be met is met; and the repaired
controller's TOML reproduces its verdicts and performance."""

import io
import json

import pytest

from pvs_verify.cli import main
from pvs_verify.passivity import check_scenario
from pvs_verify.repair import SpecError, experiments_performance, repair, spec_from
from pvs_verify.scenario import load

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
    ({"performance": {"max_v": -1.0}}, "performance.max_v: must be > 0"),
    ({"performance": {"experiments": [4]}}, "experiments are 1, 2, 3"),
    ({"proof": {"claims": ["vision.J1"]}}, "proof.claims: unknown claim"),
    ({"structure": {"controller": "magic"}}, "structure.controller: must be one of"),
    ({"search": {"gains": "k1"}}, "search.gains: must be a non-empty array"),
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


def test_a_spec_that_cannot_be_met_is_reported_not_met_with_what_binds(tmp_path):
    path = tmp_path / "spec.toml"
    path.write_text("[search]\nmaxiter = 2\npopsize = 3\nscenarios = 0\n"
                    "[robustness]\nn = 6\n")
    out = io.StringIO()
    assert main(["repair", "--spec", str(path), "--out", str(tmp_path / "o")], out=out) == 1
    text = out.getvalue()
    assert "spec NOT met" in text and "binding              kinematic.v_bounded: fail" in text
    doc = json.loads((tmp_path / "o" / "repair.json").read_text())
    assert doc["met"] is False and any("v_bounded" in b for b in doc["binding"])
    assert (tmp_path / "o" / "experiment1.png").read_bytes()[:4] == b"\x89PNG"


def test_a_spec_that_can_be_met_is_met_and_its_toml_reproduces_it(tmp_path):
    # Without the v_xi bound, and with the robot's own speed limit as the command bound.
    spec = spec_from(_spec(proof={"claims": ["kinematic.storage",
                                             "kinematic.passivity_identity"]},
                           performance={"max_v": 1.3}))
    result = repair(spec)
    assert result.met, result.binding
    assert all(r["met"] for r in result.performance.values())
    from pvs_verify.repair import write_outputs

    paths = write_outputs(result, tmp_path, spec)
    again = load(paths["toml"])
    assert again.controller == result.scenario.controller
    assert experiments_performance(again, spec) == result.performance
    ids = ["ineq.26", "conv.error"]
    assert [(v.status, v.margin) for v in check_scenario(again, ids)] == \
        [(v.status, v.margin) for v in check_scenario(result.scenario, ids)]
