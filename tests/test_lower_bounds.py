"""`.ci/lower_bounds.py`, which pins every declared lower bound for CI's lowest-versions jobs:
it reads the project's requirements and fails on a requirement without a lower bound."""

import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / ".ci" / "lower_bounds.py"


def _run(*args):
    return subprocess.run([sys.executable, str(SCRIPT), *map(str, args)], capture_output=True,
                          text=True, timeout=60)


def test_every_declared_requirement_is_pinned_at_its_lower_bound(tmp_path):
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    for group, extra in (("runtime", "test"), ("reference", "reference")):
        proc = _run(group, tmp_path / group)
        assert proc.returncode == 0, proc.stderr
        pins = (tmp_path / group / "constraints.txt").read_text().split()
        expected = project["dependencies"] + project["optional-dependencies"]["test"] \
            if group == "runtime" else project["optional-dependencies"]["reference"]
        expected = [r for r in expected if not r.startswith("pvs-verify[")]
        assert len(pins) == len(expected) and all("==" in p for p in pins)
    runtime = (tmp_path / "runtime" / "constraints.txt").read_text().split()
    assert "numpy==1.26" in runtime and "dask==2024.1" in runtime      # extras dropped
    tools = (tmp_path / "runtime" / "requirements.txt").read_text().split()
    assert any(t.startswith("pytest") for t in tools)
    names = {re.split(r"[<>=!~\[ ]", t)[0] for t in tools}
    assert not names & {"control", "pvs-verify", "numpy"}      # numpydoc is a tool, numpy not


@pytest.mark.parametrize("requirement", ["numpy<3", "numpy", "numpy==1.26", "numpy>=", "numpy>1"])
def test_a_requirement_without_a_lower_bound_fails(tmp_path, requirement):
    bad = tmp_path / "pyproject.toml"
    bad.write_text(f'[project]\nname = "x"\ndependencies = ["scipy>=1.11", "{requirement}"]\n')
    proc = _run("runtime", tmp_path / "out", bad)
    assert proc.returncode == 1 and "declares no lower bound" in proc.stderr
    assert not (tmp_path / "out" / "constraints.txt").exists()


def test_bad_usage_exits_2(tmp_path):
    assert _run("everything", tmp_path).returncode == 2
    assert _run().returncode == 2
