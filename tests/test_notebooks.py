"""The notebooks: paired with their py:percent sources, committed without outputs, and every
cell executes (an error in any cell fails the test)."""

from pathlib import Path

import jupytext
import nbformat
import pytest
from nbclient import NotebookClient

NOTEBOOKS = Path(__file__).resolve().parents[1] / "notebooks"
NAMES = sorted(p.stem for p in NOTEBOOKS.glob("*.py"))


def test_there_are_five_notebooks():
    assert NAMES == ["01_vision_model", "02_kinematic_passivity", "03_dynamic_compensation",
                     "04_robustness_l2", "05_experiments"]


@pytest.mark.parametrize("name", NAMES)
def test_paired_and_committed_without_outputs(name):
    ipynb = nbformat.read(NOTEBOOKS / f"{name}.ipynb", as_version=4)
    source = jupytext.read(NOTEBOOKS / f"{name}.py")
    assert [(c.cell_type, c.source) for c in ipynb.cells] == \
        [(c.cell_type, c.source) for c in source.cells], "run: jupytext --sync notebooks/*.py"
    for cell in ipynb.cells:
        if cell.cell_type == "code":
            assert cell.outputs == [] and cell.execution_count is None, "outputs committed"


@pytest.mark.parametrize("name", NAMES)
def test_notebook_executes_and_shows_figures(name, tmp_path, monkeypatch):
    # The kernel's inline backend renders figures to PNG outputs (non-interactive, no screen).
    monkeypatch.delenv("MPLBACKEND", raising=False)
    nb = nbformat.read(NOTEBOOKS / f"{name}.ipynb", as_version=4)
    client = NotebookClient(nb, timeout=600, kernel_name="python3",
                            resources={"metadata": {"path": str(tmp_path)}})
    client.execute()                      # raises CellExecutionError on an error in any cell
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    pngs = [o for o in outputs if o.output_type == "display_data" and "image/png" in o.data]
    assert pngs, "the notebook shows no figure"
    assert any("pass" in o.get("text", "") or "fail" in o.get("text", "") for o in outputs), \
        "the notebook shows no verdict"
