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


def raw_sympy_text(outputs):
    """Plain-text outputs (printed, or shown without a rendered form) that hold sympy syntax."""
    found = []
    for o in outputs:
        data = o.get("data", {})
        if o.output_type == "stream":
            text = o.get("text", "")
        elif "text/latex" in data or "text/html" in data:
            continue
        else:
            text = data.get("text/plain", "")
        if "Abs(" in text or "**" in text:
            found.append(text[:200])
    return found


def unlabelled_axes(fig):
    """The axes of a figure without a y label, and the bottom one if it has no x label."""
    axes = [a for a in fig.axes if a.get_visible()]
    missing = [f"axis {i}: no y label" for i, a in enumerate(axes) if not a.get_ylabel()]
    if axes and not axes[-1].get_xlabel():
        missing.append("bottom axis: no x label")
    return missing


def test_the_output_checks_fail_on_raw_sympy_and_an_unlabelled_axis():
    from matplotlib.figure import Figure

    stream = nbformat.v4.new_output("stream", name="stdout", text="Abs(xitilde_1)**2\n")
    plain = nbformat.v4.new_output("display_data", data={"text/plain": "k1**2"})
    rendered = nbformat.v4.new_output("display_data", data={"text/plain": "Abs(x)",
                                                            "text/latex": "$|x|$"})
    assert raw_sympy_text([stream, plain, rendered]) == ["Abs(xitilde_1)**2\n", "k1**2"]
    fig = Figure()
    top, bottom = fig.subplots(2, 1)
    top.set_ylabel("a [m]")
    assert unlabelled_axes(fig) == ["axis 1: no y label", "bottom axis: no x label"]
    bottom.set_ylabel("b [s]")
    bottom.set_xlabel("t [s]")
    assert unlabelled_axes(fig) == []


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
    assert raw_sympy_text(outputs) == []          # verdicts and formulas are rendered


@pytest.mark.parametrize("name", NAMES)
def test_every_figure_axis_of_a_notebook_is_labelled(name, monkeypatch):
    """Each notebook's code run as a script (Agg backend): at every plt.show every axis of
    every open figure has a y label, and the bottom one an x label."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    def show(*args, **kwargs):
        for number in plt.get_fignums():
            assert unlabelled_axes(plt.figure(number)) == [], name
        plt.close("all")

    monkeypatch.setattr(plt, "show", show)
    monkeypatch.setattr("IPython.display.display", lambda *a, **k: None)
    code = jupytext.writes(jupytext.read(NOTEBOOKS / f"{name}.py"), fmt="py:percent")
    monkeypatch.chdir(NOTEBOOKS)
    exec(compile(code, f"{name}.py", "exec"), {"__name__": "__main__"})
    show()

