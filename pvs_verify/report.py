"""A self-contained HTML report a reviewer reads: a plain-words summary of what in the paper holds
and what fails (with the corrected statements), every claim with its verdicts over the
scenarios, the derived against the printed formulas as MathML (rendered by the browser, no
script or network), collapsible details, the experiment figures as embedded PNG images, a
sweep's worst cases with their bounds, and the provenance (versions, date, command)."""

import base64
import datetime
import html
import importlib.metadata
import json
import os
import platform
import re
import sys
import tempfile

import sympy as sp

from .atomic import write_text
from .numeric_claims import BY_ID
from .verdict import summarize
from .version import __version__

__all__ = ["write_report", "make_report", "report_steps", "WORK", "render_html", "formula_mathml", "pretty", "claim_summaries",
           "provenance"]

STYLE = """
body { font-family: sans-serif; margin: 1em auto; padding: 0 1em; max-width: 75em;
       line-height: 1.4; }
.scroll { overflow-x: auto; max-width: 100%; }
table { border-collapse: collapse; margin: 0.6em 0; }
th, td { border: 1px solid #ccc; padding: 0.3em 0.5em; vertical-align: top; font-size: 0.9em; }
th { background: #f0f0f0; text-align: left; }
.pass, .v-pass { background: #e6f4e6; } .conditional, .v-conditional { background: #fdf6dc; }
.fail, .v-fail { background: #fbe3e3; }
.inconclusive, .error, .v-inconclusive, .v-error { background: #ececec; }
code { font-size: 0.85em; overflow-wrap: anywhere; } figure { display: inline-block; margin: 0.5em; }
img { max-width: 100%; width: 36em; border: 1px solid #ddd; }
details { margin: 0.3em 0 0.8em; } summary { cursor: pointer; }
.provenance { color: #555; font-size: 0.85em; }
math { overflow-x: auto; max-width: 100%; }
"""

#: Display names of the derivations' symbols (sympy's MathML printer knows no ``varphi``).
_DISPLAY = {"varphi": "\u03c6", "omega": "\u03c9", "vtilde": "v\u0303",
            "omegatilde": "\u03c9\u0303", "epsilon": "\u03b5", "lambda_M": "\u03bb_M",
            "l_omega": "l_\u03c9", "k_omega": "k_\u03c9", "rho": "\u03c1", "theta": "\u03b8"}


def _display(name):
    if name in _DISPLAY:
        return _DISPLAY[name]
    if name.startswith("xitilde"):
        return "\u03be\u0303" + name[len("xitilde"):]
    match = re.fullmatch(r"theta(\d)", name)
    return f"\u03b8_{match.group(1)}" if match else name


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
    try:
        expr = expr.xreplace({x: sp.Symbol(_display(x.name)) for x in expr.free_symbols
                              if isinstance(x, sp.Symbol) and _display(x.name) != x.name})
        body = sp.mathml(expr, printer="presentation")
    except Exception:  # noqa: BLE001  (a printer gap is a display fallback, not an error)
        return None
    return f'<math xmlns="http://www.w3.org/1998/Math/MathML" display="block">{body}</math>'


#: ASCII notation of the statements and details, and its typeset form (applied in order).
_PRETTY = (
    (r"int_0\^T", "\u222b<sub>0</sub><sup>T</sup>"), (r"\|\|", "\u2016"),
    (r"xi_tilde_(\d)", "\u03be\u0303<sub>\\1</sub>"), (r"xitilde_(\d)", "\u03be\u0303<sub>\\1</sub>"),
    (r"\bxi_tilde\b", "\u03be\u0303"), (r"xi~", "\u03be\u0303"), (r"mu~", "\u03bc\u0303"), (r"v_xi", "\u03bd<sub>\u03be</sub>"),
    (r"lambda_min", "\u03bb<sub>min</sub>"), (r"lambda_M", "\u03bb<sub>M</sub>"),
    (r"\beps\b|\bepsilon\b", "\u03b5"), (r"\bgamma\b", "\u03b3"),
    (r"\bvarphi\b|\bphi\b", "\u03c6"), (r"\bmu\b", "\u03bc"), (r"\bomega\b", "\u03c9"),
    (r"\bxi_d\b", "\u03be<sub>d</sub>"), (r"\bxi\b", "\u03be"),
    (r"_2T\^2", "<sub>2T</sub><sup>2</sup>"), (r"_2T", "<sub>2T</sub>"), (r"\^2", "<sup>2</sup>"),
    (r"\^-1", "<sup>\u22121</sup>"), (r"\^T", "<sup>T</sup>"), (r"<=", "\u2264"),
    (r">=", "\u2265"), (r"sqrt", "\u221a"), (r"\+-", "\u00b1"), (r"J_T", "J<sub>T</sub>"),
    (r"v_T", "v<sub>T</sub>"), (r"\*\*(\d+)", "<sup>\\1</sup>"), (r"_dot\b", "\u0307"),
    (r"\b([xd])_m\b", "\\1<sub>m</sub>"), (r"\bK(\d\d)\b", "K<sub>\\1</sub>"),
)


def pretty(text):
    """A statement or detail written in ASCII (``||v_xi||_2T^2 <= V(0) / eps``) as HTML with
    Greek letters, norms, sub- and superscripts; the text is escaped first."""
    out = html.escape(str(text), quote=False)
    out = out.replace("&lt;=", "<=").replace("&gt;=", ">=")
    for pattern, repl in _PRETTY:
        out = re.sub(pattern, repl, out)
    return out.replace("<=", "&lt;=").replace(">=", "&gt;=")


def _cell(text):
    return html.escape(str(text)) if text is not None else ""


def _verdict_rows(verdicts):
    rows = []
    for v in verdicts:
        where = f"{v.scenario}/{v.variant}" if v.kind == "numeric" else ""
        rows.append(
            f'<tr class="{v.status}" id="{_cell(v.id)}-{_cell(where)}"><td>{_cell(v.id)}</td>'
            f"<td>{_cell(v.paper_ref)}</td><td>{_cell(where)}</td><td>{_margin(v)}</td>"
            f"<td>{_cell(v.status)}</td><td>{pretty(v.summary)}</td></tr>")
    return "\n".join(rows)


def _margin(v):
    return "" if v.margin is None else f"{v.margin:.3e} \u00b1 {v.error_bound:.1e}"


#: The overall status of a claim from its verdicts' statuses, most severe first.
_SEVERITY = ("fail", "error", "inconclusive", "conditional", "pass")


def claim_summaries(verdicts):
    """One record per claim (in report order) for the opening summary: id, paper reference,
    overall status (the most severe), what it says in words, and the corrected statement
    where the derivation gives one."""
    groups = {}
    for v in verdicts:
        groups.setdefault(v.id, []).append(v)
    out = []
    for claim_id, vs in groups.items():
        statuses = [v.status for v in vs]
        status = next(s for s in _SEVERITY if s in statuses)
        if vs[0].kind == "symbolic":
            words, statement = vs[0].summary, ""
        else:
            n = len(vs)
            counts = {s: statuses.count(s) for s in _SEVERITY if s in statuses}
            runs = ", ".join(f"{k} on {c} of {n}" for k, c in counts.items())
            failed = sorted({f"{v.scenario}/{v.variant}" for v in vs if v.status == "fail"})
            words = runs + (f" ({', '.join(failed)})" if failed else "")
            statement = BY_ID[claim_id].statement if claim_id in BY_ID else ""
        corrected = next((v.detail["corrected"] for v in vs if "corrected" in v.detail), "")
        out.append({"id": claim_id, "ref": vs[0].paper_ref, "kind": vs[0].kind,
                    "status": status, "statement": statement, "words": words,
                    "corrected": corrected, "verdicts": vs})
    return out


def _opening(claims):
    rows = "".join(
        f'<tr class="v-{c["status"]}"><td><a href="#claim-{_cell(c["id"])}">{_cell(c["id"])}'
        f'</a></td><td>{_cell(c["ref"])}</td><td><b>{_cell(c["status"])}</b>: '
        + (f'{pretty(c["statement"])}: ' if c["statement"] else "")
        + f'{pretty(c["words"])}</td><td>{pretty(c["corrected"])}</td></tr>' for c in claims)
    return ('<div class="scroll"><table id="summary"><tr><th>claim</th><th>paper</th>'
            "<th>verdict</th><th>corrected statement</th></tr>"
            f"{rows}</table></div>")


def _detail_table(detail):
    rows = []
    for key, value in detail.items():
        math = formula_mathml(value) if key in ("derived", "printed", "corrected") else None
        shown = math or pretty(value)
        rows.append(f"<tr><th>{_cell(key)}</th><td>{shown}</td></tr>")
    return f'<div class="scroll"><table>{"".join(rows)}</table></div>'


def _claim_section(c):
    parts = [f'<section id="claim-{_cell(c["id"])}"><h3>{_cell(c["id"])} '
             f'{_cell(c["ref"])}: {_cell(c["status"])}</h3>']
    if c["statement"]:
        parts.append(f"<p>{pretty(c['statement'])}</p>")
    if c["kind"] == "symbolic":
        v = c["verdicts"][0]
        parts.append(f"<p>{pretty(v.summary)}</p>")
        for label in ("derived", "printed"):
            if label in v.detail:
                math = formula_mathml(v.detail[label])
                parts.append(f"<p><b>{label}</b></p>"
                             + (math or f"<code>{pretty(v.detail[label])}</code>"))
        parts.append(f"<details><summary>details</summary>{_detail_table(v.detail)}"
                     "</details>")
    else:
        rows = "".join(
            f'<tr class="v-{v.status}"><td>{_cell(v.scenario)}/{_cell(v.variant)}</td>'
            f"<td>{_margin(v)}</td><td>{_cell(v.status)}</td><td>{pretty(v.summary)}</td></tr>"
            for v in c["verdicts"])
        parts.append('<div class="scroll"><table><tr><th>scenario/variant</th><th>margin '
                     "\u00b1 bound</th><th>status</th><th>summary</th></tr>"
                     f"{rows}</table></div>")
        for v in c["verdicts"]:
            parts.append(f"<details><summary>{_cell(v.scenario)}/{_cell(v.variant)}: "
                         f"{_cell(v.status)}</summary>{_detail_table(v.detail)}</details>")
    return "\n".join(parts) + "</section>"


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

    def worst(r):
        if r.get("worst_margin") is None:
            return ""
        bound = r.get("worst_error_bound")
        return (f"{r['worst_margin']:.3e}" + (f" \u00b1 {bound:.1e}" if bound is not None else "")
                + (f" ({r['worst_status']})" if r.get("worst_status") else ""))

    rows = "".join(
        f'<tr class="v-{"fail" if r["fail"] else "pass"}"><td>{_cell(r["id"])}</td>'
        f"<td>{r['pass']}</td><td>{r['fail']}</td><td>{r['inconclusive']}</td>"
        f"<td>{r['error']}</td><td>{_cell(worst(r))}</td>"
        f"<td>{_cell(r.get('worst_scenario'))}</td><td>{_cell(certified(r))}</td></tr>"
        for r in sweep["claims"])
    return (f"<p>{sweep['n']} random scenarios, seed {sweep['seed']}, variant "
            f"{_cell(sweep['variant'])}.</p><div class=\"scroll\"><table><tr><th>id</th>"
            "<th>pass</th><th>fail</th><th>inconclusive</th><th>error</th>"
            "<th>worst margin \u00b1 bound (status)</th><th>scenario file</th>"
            f"<th>fails certified</th></tr>{rows}</table></div>")


def provenance(command=None):
    """Versions, date and command line of a report."""
    def version(name):
        try:
            return importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            return "not installed"

    return {"pvs-verify": __version__, "python": platform.python_version(),
            "sympy": version("sympy"), "casadi": version("casadi"), "numpy": version("numpy"),
            "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
            "command": command or " ".join(["pvs-verify", *sys.argv[1:]])}


def render_html(verdicts, figures, sweep=None, made=None):
    """The report as one HTML document (see :func:`write_report`); ``made``: its
    :func:`provenance`."""
    made = made or provenance()
    counts = summarize(verdicts)
    summary = ", ".join(f"{n} {s}" for s, n in counts.items() if n)
    claims = claim_summaries(verdicts)
    versions = ", ".join(f"{k} {_cell(v)}" for k, v in made.items()
                         if k not in ("date", "command"))
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>pvs-verify report</title><style>{STYLE}</style></head>
<body>
<h1>What holds in &ldquo;Passivity based visual servoing of mobile robots with dynamics
compensation&rdquo;</h1>
<p class="provenance">Morales, Roberti, Toibero, Carelli. Made {_cell(made["date"])} by
<code>{_cell(made["command"])}</code>; {versions}.</p>
<p>{len(claims)} claims, {len(verdicts)} verdicts: {summary}. Symbolic claims are derived from the
geometry with sympy and compared with the printed formulas; numeric claims are tested along
simulated trajectories, each margin with its error bound, each fail confirmed by an independent
integrator.</p>
<h2>In short</h2>
{_opening(claims)}
<h2>Claims</h2>
{"".join(_claim_section(c) for c in claims)}
<h2>Figures</h2>
{_figures(figures)}
<h2>Sweep</h2>
{_sweep_section(sweep)}
<h2>Every verdict</h2>
<div class="scroll"><table id="verdicts"><tr><th>id</th><th>paper</th><th>scenario/variant</th>
<th>margin</th><th>status</th><th>summary</th></tr>
{_verdict_rows(verdicts)}
</table></div>
</body></html>
"""


def _run_figures(result, folder):
    """A run's figures as PNG files in ``folder``, as [(caption, path)]."""
    from .plots import plot_run

    s = result.scenario
    return [(f"{s.name} {s.controller.label}: {kind.replace('_', ' ')}", path)
            for kind, path in sorted(plot_run(result, folder).items())]


def _write_html(out_dir, verdicts, figures, sweep_dir, command):
    sweep = None
    if sweep_dir:
        with open(os.path.join(sweep_dir, "sweep.json"), encoding="utf-8") as fh:
            sweep = json.load(fh)
    path = os.path.join(out_dir, "report.html")
    write_text(path, render_html(verdicts, figures, sweep, provenance(command)))
    return path


def write_report(out_dir, verdicts, results, sweep_dir=None, command=None):
    """Write ``out_dir/report.html`` (atomically), self-contained, with the figures.

    Parameters
    ----------
    out_dir : str
    verdicts : list of Verdict
    results : list of Result
        The runs whose figures go in.
    sweep_dir : str, optional
        A sweep's ``--out`` folder (its ``sweep.json``) for the worst cases.
    command : str, optional
        The command line that made it, for the provenance (default: this process's).

    Returns
    -------
    str
        The report's path.
    """
    os.makedirs(out_dir, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        figures = [f for i, r in enumerate(results)
                   for f in _run_figures(r, os.path.join(tmp, str(i)))]
        return _write_html(out_dir, verdicts, figures, sweep_dir, command)


#: The folder of ``--out`` where :func:`make_report` journals its steps.
WORK = "work"


def report_steps():
    """The steps of the default run's report, in order: ("symbolic", claim id), then
    ("check", scenario) and ("figures", scenario) for each scenario of ``check``."""
    from .derivations.checks import CLAIM_IDS
    from .runs import check_scenarios

    scenarios = check_scenarios()
    return ([("symbolic", cid) for cid in CLAIM_IDS] + [("check", s) for s in scenarios]
            + [("figures", s) for s in scenarios])


def make_report(out_dir, sweep_dir=None, progress=None, resume=False, command=None):
    """Compute the default run's verdicts and figures and write ``out_dir/report.html``, each
    step journaled as it finishes (``out_dir/work/journal.jsonl``, the figures' PNG in
    ``out_dir/work/``): a run stopped at any moment (:data:`pvs_verify.sweep.stopping`, or an
    exception) keeps the finished steps, and ``resume`` continues with the rest, giving the
    report of an uninterrupted run.

    Parameters
    ----------
    out_dir : str
    sweep_dir : str, optional
        A sweep's ``--out`` folder whose worst cases go in.
    progress : callable, optional
        ``progress(i, n, label)`` before each step.
    resume : bool
        Continue the journal in ``out_dir`` (a journal of other work is ``JournalError``).
    command : str, optional
        For the provenance.

    Returns
    -------
    (str, list of Verdict)
        The report's path and its verdicts.
    """
    from .derivations.checks import run_all
    from .passivity import check_scenario
    from .simulation import simulate
    from .journal import Journal, open_journal
    from .sweep import SweepInterrupted, stopping
    from .verdict import Verdict

    work = os.path.join(out_dir, WORK)
    steps = report_steps()
    accept = _accepts(len(steps))
    journal = open_journal(work, {"kind": "pvs-verify report", "version": __version__,
                                  "steps": [f"{k} {_step_name(x)}" for k, x in steps]},
                           resume, "report", accept)
    try:
        for index, (kind, item) in enumerate(steps):
            if index in journal.records:
                continue
            if stopping.is_set():
                raise SweepInterrupted(len(journal.records), len(steps), work)
            if progress:
                progress(index, len(steps), f"{kind} {_step_name(item)}")
            if kind == "symbolic":
                record = {"verdicts": [v.to_dict() for v in run_all([item])]}
            elif kind == "check":
                record = {"verdicts": [v.to_dict() for v in check_scenario(item)]}
            else:
                folder = os.path.join(work, f"figures-{index}")
                record = {"figures": [[c, os.path.relpath(f, work)]
                                      for c, f in _run_figures(simulate(item), folder)]}
            journal.append({"index": index, **record})
    finally:
        journal.close()
    records = Journal.read(work, accept, warn=False).records   # as a resumed run reads them
    records = [records[i] for i in range(len(steps))]
    verdicts = [Verdict(**d) for r in records for d in r.get("verdicts", ())]
    figures = [(c, os.path.join(work, f)) for r in records for c, f in r.get("figures", ())]
    return _write_html(out_dir, verdicts, figures, sweep_dir, command), verdicts


def _accepts(n):
    """Whether a journal record is a step of a report of ``n`` steps: verdicts that are
    verdicts, or figures as [caption, file] pairs."""
    from .verdict import Verdict

    def accept(record):
        if record["index"] >= n:
            return False
        if "verdicts" in record:          # a record that is not a Verdict raises: not accepted
            return isinstance(record["verdicts"], list) and all(
                isinstance(Verdict(**d), Verdict) for d in record["verdicts"])
        return isinstance(record.get("figures"), list) and all(
            isinstance(f, list) and len(f) == 2 and all(isinstance(x, str) for x in f)
            for f in record["figures"])
    return accept


def _step_name(item):
    return item if isinstance(item, str) else f"{item.name}/{item.controller.label}"
