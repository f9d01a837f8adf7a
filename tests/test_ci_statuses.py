"""`.ci/same_statuses.py`, which CI uses to compare the default run across Pythons, passes equal
statuses and fails on any difference, a missing verdict or an empty run."""

import json
import subprocess
import sys
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[1] / ".ci" / "same_statuses.py"


def _doc(path, checks):
    path.write_text(json.dumps({"tool": "pvs-verify", "checks": checks}))
    return str(path)


def _run(a, b):
    return subprocess.run([sys.executable, str(SCRIPT), a, b], capture_output=True, text=True,
                          timeout=60)


def test_equal_statuses_pass_and_differences_fail(tmp_path):
    base = [{"id": "vision.J1", "status": "pass"},
            {"id": "ineq.22", "scenario": "exp2", "variant": "proof", "status": "fail"}]
    a = _doc(tmp_path / "a.json", base)
    assert _run(a, _doc(tmp_path / "b.json", base)).returncode == 0
    changed = [base[0], dict(base[1], status="inconclusive")]
    proc = _run(a, _doc(tmp_path / "c.json", changed))
    assert proc.returncode == 1 and "ineq.22/exp2/proof: fail" in proc.stdout
    assert _run(a, _doc(tmp_path / "d.json", base[:1])).returncode == 1       # one missing
    empty = _doc(tmp_path / "e.json", [])
    assert _run(empty, empty).returncode == 1
