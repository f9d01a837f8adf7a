import io
import json
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from pvs_verify.cli import main


def run(argv):
    out = io.StringIO()
    code = main(argv, out=out)
    return code, out.getvalue()


def test_passing_claim_exits_0():
    code, text = run(["symbolic", "--id", "vision.J1"])
    assert code == 0
    assert "vision.J1" in text and "pass" in text and "1 verdict on 1 claim: 1 pass" in text


def test_failing_claim_exits_1_and_shows_the_derived_form():
    code, text = run(["symbolic", "--id", "kinematic.v_printed"])
    assert code == 1
    assert "difference: printed - derived" in text


def test_json_follows_the_contract():
    code, text = run(["symbolic", "--format", "json", "--id", "vision.J", "--id",
                      "robustness.eq54"])
    doc = json.loads(text)
    assert code == 1
    assert doc["tool"] == "pvs-verify" and isinstance(doc["version"], str)
    assert [c["id"] for c in doc["checks"]] == ["vision.J", "robustness.eq54"]
    assert doc["summary"]["pass"] == 1 and doc["summary"]["fail"] == 1
    for c in doc["checks"]:
        assert {"id", "paper_ref", "kind", "status", "summary", "detail"} <= set(c)


def test_junit_is_valid_xml_with_failures():
    code, text = run(["symbolic", "--format", "junit", "--id", "vision.A", "--id",
                      "kinematic.storage"])
    suite = ET.fromstring(text.split("?>", 1)[1])
    assert suite.get("tests") == "2" and suite.get("failures") == "1"
    assert [c.get("name") for c in suite] == ["vision.A", "kinematic.storage"]
    assert suite[1].find("failure") is not None and suite[0].find("failure") is None


def test_unknown_claim_id_is_a_usage_error(capsys):
    code, _ = run(["symbolic", "--id", "vision.nope"])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith("pvs-verify: error: --id: unknown claim id 'vision.nope'")
    assert "Traceback" not in err


def test_bad_format_exits_2(capsys):
    assert run(["--format", "xml"])[0] == 2
    assert "invalid choice" in capsys.readouterr().err


def test_list_prints_every_id():
    from derivations.checks import CLAIM_IDS

    code, text = run(["symbolic", "--list"])
    assert code == 0 and text.split() == list(CLAIM_IDS)


def test_help_documents_exit_codes(capsys):
    with pytest.raises(SystemExit):
        main(["symbolic", "--help"])
    text = capsys.readouterr().out
    assert "exit codes:" in text and "pvs-verify symbolic --id" in text


def test_console_script_is_installed():
    # The script lives beside the interpreter that runs the tests (the project's venv).
    exe = shutil.which("pvs-verify", path=str(Path(sys.executable).parent))
    assert exe, "pvs-verify is not installed beside this Python: run make install"
    proc = subprocess.run([exe, "symbolic", "--id", "dynamics.C_skew", "--format", "json"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["checks"][0]["status"] == "pass"


def test_check_json_has_margins_and_bounds():
    code, text = run(["check", "--experiment", "2", "--variant", "proof", "--format", "json",
                      "--id", "ineq.26", "--id", "conv.error"])
    doc = json.loads(text)
    assert code == 1                                     # conv.error fails for the proof variant
    by_id = {c["id"]: c for c in doc["checks"]}
    assert set(by_id) == {"ineq.26", "conv.error"}
    for c in doc["checks"]:
        assert c["kind"] == "numeric" and c["scenario"] == "exp2" and c["variant"] == "proof"
        assert isinstance(c["margin"], float) and isinstance(c["error_bound"], float)
    assert by_id["ineq.26"]["status"] == "pass"


def test_check_unknown_id_and_bad_scenario_exit_2(tmp_path, capsys):
    assert run(["check", "--id", "ineq.99"])[0] == 2
    bad = tmp_path / "bad.toml"
    bad.write_text("[robot]\ndynamics = 3\n")
    assert run(["check", "--scenario", str(bad)])[0] == 2
    err = capsys.readouterr().err
    assert "robot.dynamics: must be one of" in err and "Traceback" not in err


@pytest.mark.slow
def test_default_run_reports_symbolic_and_numeric_verdicts():
    code, text = run(["--format", "json"])
    doc = json.loads(text)
    kinds = {c["kind"] for c in doc["checks"]}
    assert kinds == {"symbolic", "numeric"}
    scenarios = {(c["scenario"], c["variant"]) for c in doc["checks"] if c["kind"] == "numeric"}
    assert scenarios == {(f"exp{n}", v) for n in (1, 2, 3) for v in ("proof", "printed")}
    # exp1/proof loses the target, so some verdicts stay inconclusive: exit code 3.
    assert doc["summary"]["inconclusive"] > 0 and code == 3


def test_cli_variant_choices_match_the_functions():
    from derivations.controller_choices import Variant
    from pvs_verify.cli import VARIANT_CHOICES
    from pvs_verify.model.casadi_functions import functions

    built_in = tuple(k for k in functions().kinematic if isinstance(k, Variant))  # not users'
    assert VARIANT_CHOICES == tuple(Variant) == built_in
