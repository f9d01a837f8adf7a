"""A self-contained HTML report: every verdict, the derived against the printed formulas as
MathML (rendered by the browser, no script or network), the experiment figures as embedded PNG
images, and the worst cases of a sweep if one is given."""

import base64
import html
import json
import os
import tempfile

import sympy as sp

from .version import __version__
from .atomic import write_text
from .verdict import summarize

__all__ = ["write_report", "render_html", "formula_mathml"]

STYLE = """
body { font-family: sans-serif; margin: 2em; max-width: 80em; }
table { border-collapse: collapse; margin: 1em 0; }
th, td { border: 1px solid #ccc; padding: 0.3em 0.6em; vertical-align: top; font-size: 0.9em; }
th { background: #f0f0f0; }
.pass { background: #e6f4e6; } .conditional { background: #fdf6dc; }
.fail { background: #fbe3e3; } .inconclusive, .error { background: #ececec; }
code { font-size: 0.85em; } figure { display: inline-block; margin: 0.5em; }
img { max-width: 36em; border: 1px solid #ddd; }
"""


def formula_mathml(text):
    """MathML of a formula stored as sympy text in a verdict (``None`` if it does not parse)."""
    try:
        expr = sp.sympify(text, evaluate=False)
    except (sp.SympifyError, SyntaxError, TypeError, ValueError):
        return None
    if isinstance(expr, (list, tuple)):
        try:
            expr = sp.Matrix(expr)
        except (ValueError, TypeError):
            return None
    # Show the feature errors as the paper writes them (xi with a tilde).
    expr = expr.subs({x: sp.Symbol(x.name.replace("xitilde", "\u03be\u0303"))
                      for x in expr.free_symbols if x.name.startswith("xitilde")})
    try:
        body = sp.mathml(expr, printer="presentation")
    except Exception:  # noqa: BLE001  (a printer gap is a display fallback, not an error)
        return None
    return f'<math xmlns="http://www.w3.org/1998/Math/MathML" display="block">{body}</math>'


def _cell(text):
    return html.escape(str(text)) if text is not None else ""


def _verdict_rows(verdicts):
    rows = []
    for v in verdicts:
        where = f"{v.scenario}/{v.variant}" if v.kind == "numeric" else ""
        margin = "" if v.margin is None else f"{v.margin:.3e} ± {v.error_bound:.1e}"
        rows.append(
            f'<tr class="{v.status}" id="{_cell(v.id)}-{_cell(where)}"><td>{_cell(v.id)}</td>'
            f"<td>{_cell(v.paper_ref)}</td><td>{_cell(where)}</td><td>{_cell(margin)}</td>"
            f"<td>{_cell(v.status)}</td><td>{_cell(v.summary)}</td></tr>")
    return "\n".join(rows)


def _formulas(verdicts):
    parts = []
    for v in verdicts:
        if v.kind != "symbolic" or "derived" not in v.detail or "printed" not in v.detail:
            continue
        derived, printed = (formula_mathml(v.detail[k]) for k in ("derived", "printed"))
        render = [f'<h3 id="formula-{_cell(v.id)}">{_cell(v.id)} {_cell(v.paper_ref)}: '
                  f"{_cell(v.status)}</h3>"]
        for label, math, raw in (("derived", derived, v.detail["derived"]),
                                 ("printed", printed, v.detail["printed"])):
            shown = math or f"<code>{_cell(raw)}</code>"
            render.append(f"<p><b>{label}</b></p>{shown}")
        parts.append("\n".join(render))
    return "\n".join(parts)


def _details(verdicts):
    parts = []
    for v in verdicts:
        if v.status == "pass":
            continue
        where = f" {v.scenario}/{v.variant}" if v.kind == "numeric" else ""
        items = "".join(f"<li><b>{_cell(k)}</b>: {_cell(x)}</li>" for k, x in v.detail.items())
        parts.append(f"<h3>{_cell(v.id)}{_cell(where)} [{_cell(v.status)}]</h3><ul>{items}</ul>")
    return "\n".join(parts)


def _figures(figures):
    parts = []
    for caption, path in figures:
        with open(path, "rb") as fh:
            data = base64.b64encode(fh.read()).decode("ascii")
        parts.append(f'<figure><img alt="{_cell(caption)}" src="data:image/png;base64,{data}">'
                     f"<figcaption>{_cell(caption)}</figcaption></figure>")
    return "\n".join(parts)


def _sweep_section(sweep):
    if not sweep:
        return "<p>No sweep given (<code>pvs-verify report --sweep DIR</code>).</p>"
    def certified(r):
        c = r.get("certified") or {}
        return f"{c['confirmed']} of {c['checked']}" if c.get("checked") else ""

    rows = "".join(
        f"<tr><td>{_cell(r['id'])}</td><td>{r['pass']}</td><td>{r['fail']}</td>"
        f"<td>{r['inconclusive']}</td><td>{r['error']}</td><td>{_cell(r.get('worst_margin'))}</td>"
        f"<td>{_cell(r.get('worst_scenario'))}</td><td>{_cell(certified(r))}</td></tr>"
        for r in sweep["claims"])
    return (f"<p>{sweep['n']} random scenarios, seed {sweep['seed']}, variant "
            f"{_cell(sweep['variant'])}.</p><table><tr><th>id</th><th>pass</th><th>fail</th>"
            f"<th>inconclusive</th><th>error</th><th>worst margin</th><th>scenario file</th>"
            f"<th>fails certified</th></tr>{rows}</table>")


def render_html(verdicts, figures, sweep=None):
    counts = summarize(verdicts)
    summary = ", ".join(f"{n} {s}" for s, n in counts.items() if n)
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<title>pvs-verify report</title><style>{STYLE}</style></head>
<body>
<h1>pvs-verify {__version__}: report</h1>
<p>Morales, Roberti, Toibero, Carelli, <i>Passivity based visual servoing of mobile robots with
dynamics compensation</i>: every claim checked, {len(verdicts)} verdicts: {summary}.</p>
<h2>Verdicts</h2>
<table id="verdicts"><tr><th>id</th><th>paper</th><th>scenario/variant</th><th>margin</th>
<th>status</th><th>summary</th></tr>
{_verdict_rows(verdicts)}
</table>
<h2>Derived against printed formulas</h2>
{_formulas(verdicts)}
<h2>Figures</h2>
{_figures(figures)}
<h2>Sweep</h2>
{_sweep_section(sweep)}
<h2>Details of every verdict that is not a pass</h2>
{_details(verdicts)}
</body></html>
"""


def write_report(out_dir, verdicts, results, sweep_dir=None):
    """Write ``out_dir/report.html`` (atomically), self-contained, with the figures.

    Parameters
    ----------
    out_dir : str
    verdicts : list of Verdict
    results : list of Result
        The runs whose figures go in.
    sweep_dir : str, optional
        A sweep's ``--out`` folder (its ``sweep.json``) for the worst cases.

    Returns
    -------
    str
        The report's path.
    """
    from .plots import plot_run

    os.makedirs(out_dir, exist_ok=True)
    figures = []
    with tempfile.TemporaryDirectory() as tmp:
        for r in results:
            paths = plot_run(r, tmp)
            s = r.scenario
            for kind, path in sorted(paths.items()):
                figures.append((f"{s.name} {s.controller.variant}: {kind.replace('_', ' ')}",
                                path))
        sweep = None
        if sweep_dir:
            with open(os.path.join(sweep_dir, "sweep.json"), encoding="utf-8") as fh:
                sweep = json.load(fh)
        text = render_html(verdicts, figures, sweep)
    path = os.path.join(out_dir, "report.html")
    write_text(path, text)
    return path
