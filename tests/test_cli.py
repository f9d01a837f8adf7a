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
    assert "vision.J1" in text and "pass" in text and "1 claims: 1 pass" in text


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
    with pytest.raises(SystemExit) as exc:
        main(["--format", "xml"])
    assert exc.value.code == 2
    assert "invalid choice" in capsys.readouterr().err


def test_list_prints_every_id():
    from derivations.verdicts import CLAIM_IDS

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
