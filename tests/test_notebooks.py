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
    tables = [o.data["text/html"] for o in outputs if o.output_type == "display_data"
              and "text/html" in o.get("data", {}) and "<th>status</th>" in o.data["text/html"]]
    assert any("<b>pass</b>" in h or "<b>fail</b>" in h for h in tables), \
        "the notebook shows no verdict table"
    # Verdicts and formulas are rendered, never raw sympy text.
    for o in outputs:
        text = o.get("text", "") if o.output_type == "stream" else \
            o.get("data", {}).get("text/plain", "") if "text/latex" not in o.get("data", {}) \
            and "text/html" not in o.get("data", {}) else ""
        assert "Abs(" not in text and "**" not in text, text[:200]


@pytest.mark.parametrize("name", NAMES)
def test_every_figure_axis_of_a_notebook_is_labelled(name, monkeypatch):
    """Each notebook's code run as a script (Agg backend): at every plt.show every axis of
    every open figure has a y label, and the bottom one an x label."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    def show(*args, **kwargs):
        for number in plt.get_fignums():
            fig = plt.figure(number)
            axes = [a for a in fig.axes if a.get_visible()]
            for ax in axes:
                assert ax.get_ylabel(), f"{name}: an axis without a y label"
            assert axes[-1].get_xlabel(), f"{name}: the bottom axis has no x label"
        plt.close("all")

    monkeypatch.setattr(plt, "show", show)
    monkeypatch.setattr("IPython.display.display", lambda *a, **k: None)
    code = jupytext.writes(jupytext.read(NOTEBOOKS / f"{name}.py"), fmt="py:percent")
    monkeypatch.chdir(NOTEBOOKS)
    exec(compile(code, f"{name}.py", "exec"), {"__name__": "__main__"})
    show()

