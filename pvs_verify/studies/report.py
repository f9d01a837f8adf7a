"""A self-contained HTML report a reviewer reads: first a table of what holds in the paper (one
row per topic, for the controller the row is about), then the controllers and experiments
defined, how to read a verdict, the claims grouped by the controller they are about (with the
derived against the printed formulas as MathML, both sides of each failing inequality over time,
and for every counterexample its scenario file and the one command that reproduces it), the
experiment figures with captions, a sweep's worst cases, and the provenance. No script, no
network: everything is in the one file."""

from __future__ import annotations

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
import tomllib
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import TYPE_CHECKING, Any

from derivations.verdict import Verdict, summarize
from derivations.controller_choices import Variant
from ..runtime.atomic import write_text
from ..model.numeric_claims import BY_ID, SETTINGS
from ..outputs.typeset import formula_html, formula_mathml, plain, pretty
from ..outputs.verdict_guide import ICONS, guide_html
from ..version import __version__

if TYPE_CHECKING:
    from ..model.scenario import Scenario
    from ..numeric.simulation import Result

__all__ = ["write_report", "make_report", "report_steps", "WORK", "render_html", "formula_mathml",
           "pretty", "claim_summaries", "provenance", "TOPICS", "topic_rows", "controller_of"]

STYLE = """
body { font-family: sans-serif; margin: 0.6em auto; padding: 0 1em; max-width: 75em;
       line-height: 1.4; }
h1 { font-size: 1.45em; margin: 0.3em 0; } h2 { margin-top: 1.6em; }
math { font-family: 'STIX Two Math', 'STIX Math', 'Latin Modern Math', 'Cambria Math', math; }
math[display="block"] { overflow-x: auto; max-width: 100%; padding: 0.2em 0; }
.scroll { max-width: 100%; }
table { border-collapse: collapse; margin: 0.6em 0; max-width: 100%; }
th, td { border: 1px solid #ccc; padding: 0.3em 0.5em; vertical-align: top; font-size: 0.9em;
         overflow-wrap: break-word; }
th { background: #f0f0f0; text-align: left; }
#what-holds td, #what-holds th { font-size: 0.86em; padding: 0.2em 0.45em; }
#what-holds td:nth-child(2), #what-holds td:nth-child(3) { white-space: nowrap; }
@media (max-width: 1000px) { .figures { grid-template-columns: 1fr; } }
.legend { font-size: 0.85em; color: #444; margin-top: 0; }
.pass, .v-pass { background: #e6f4e6; } .conditional, .v-conditional { background: #fdf6dc; }
.fail, .v-fail { background: #fbe3e3; }
.inconclusive, .error, .v-inconclusive, .v-error { background: #ececec; }
.consequence { background: #f3ecf7; }
code, pre { font-size: 0.85em; overflow-wrap: anywhere; white-space: pre-wrap; }
figure { margin: 0.5em 0; } figcaption { font-size: 0.85em; max-width: 48em; }
img { max-width: 100%; width: 40em; border: 1px solid #ddd; }
.figures { display: grid; grid-template-columns: repeat(auto-fill, minmax(22em, 1fr));
           gap: 0.6em; } .figures img { width: 100%; }
.forms { display: flex; flex-wrap: wrap; gap: 0 2.5em; align-items: flex-start; }
.forms > div { max-width: 100%; min-width: 0; }
table.runs td:first-child, table.runs td:nth-child(3) { white-space: nowrap; }
#verdicts td { overflow-wrap: anywhere; }
table.detail { table-layout: fixed; width: 100%; } table.detail th { width: 8em; }
.wide { overflow-x: auto; max-width: 100%; }
details { margin: 0.3em 0 0.8em; } summary { cursor: pointer; }
.provenance { color: #555; font-size: 0.85em; }
.premise { border-left: 4px solid #a080c0; padding: 0.3em 0.8em; background: #faf7fc; }
.reconcile { border-left: 4px solid #c0a040; padding: 0.2em 0.8em; }
.reproduce { font-size: 0.9em; }
.mark { font-weight: bold; }
"""

#: The overall status of a claim from its verdicts' statuses, most severe first.
_SEVERITY = ("fail", "error", "inconclusive", "conditional", "pass")

#: Symbolic claims about the printed v_xi of (56) (the rest are about the proof's controller
#: or, for the vision model and the dynamics, about no controller).
_PRINTED_CLAIMS = ("kinematic.v_printed",)

#: The rows of the opening table: (topic, controller, claim ids). ``None`` as controller: the
#: model, the same for every controller; "printed": the row takes every numeric claim of the
#: printed controller; a controller of no row (repaired, a user's) gets a row of its own.
TOPICS = (
    ("vision model (3)-(16)", None, ("vision.",)),
    ("storage (19), K of (55); (20)-(26)", "proof",
     ("kinematic.storage", "kinematic.passivity_identity", "kinematic.closed_loop", "ineq.22",
      "ineq.26")),
    ("(56) and what follows from it", "printed",
     ("kinematic.v_printed", "ineq.", "conv.", "l2.")),
    ("convergence by the run's end (28), (44)", "proof",
     ("kinematic.v_bounded", "kinematic.v_zero_implies_error_zero", "conv.error")),
    ("dynamics (29)-(43)", "proof", ("dynamics.", "ineq.43")),
    ("robustness bound (53)", "proof", ("robustness.eq53", "ineq.53", "ineq.53.corrected")),
    ("error bound (54)", "proof", ("robustness.eq54", "ineq.54", "ineq.54.corrected")),
    ("L2 gain gamma and (45)", "proof", ("robustness.gamma", "l2.gain")),
)


def controller_of(v: Verdict) -> str | None:
    """The controller a verdict is about: its variant (numeric), "printed" for the symbolic
    claims of (56), ``None`` for the model (vision, dynamics), else "proof"."""
    if v.kind == "numeric":
        return v.variant
    if v.id in _PRINTED_CLAIMS:
        return "printed"
    return None if v.id.startswith(("vision.", "dynamics.")) else "proof"


def _selects(prefixes, claim_id):
    return any(claim_id == p or (p.endswith(".") and claim_id.startswith(p)) for p in prefixes)


def _worst(statuses):
    return next(s for s in _SEVERITY if s in statuses)


def _mark(status):
    return f'<span class="mark">{ICONS[status]}</span> {status}'


def _cell(text):
    return html.escape(str(text)) if text is not None else ""


def topic_rows(verdicts: Sequence[Verdict]) -> list[dict[str, Any]]:
    """The rows of the opening table: per topic of :data:`TOPICS` (and one per other
    controller present), the controller, the most severe status of the row's verdicts (its
    claims for that controller, and the model's claims it names, which hold for every
    controller), and the verdicts themselves; topics with no verdict are left out."""
    rows = []
    for topic, controller, prefixes in TOPICS:
        if controller == "printed":
            vs = [v for v in verdicts if controller_of(v) == "printed"]
        else:
            vs = [v for v in verdicts if _selects(prefixes, v.id)
                  and controller_of(v) in (controller, None)]
        if vs:
            rows.append({"topic": topic, "controller": controller, "verdicts": vs,
                         "status": _worst([v.status for v in vs])})
    known = {"proof", "printed", None}
    for label in dict.fromkeys(controller_of(v) for v in verdicts):
        if label not in known:
            vs = [v for v in verdicts if controller_of(v) == label]
            rows.append({"topic": f"the {label} controller", "controller": label,
                         "verdicts": vs, "status": _worst([v.status for v in vs])})
    return rows[:10]


def _items(vs):
    """One line: the non-passing symbolic claims by equation, how many others pass, and the
    numeric claims by their statuses over the runs (claims with the same counts together)."""
    symbolic = [v for v in vs if v.kind == "symbolic"]
    parts = [f"{ICONS[v.status]} {v.paper_ref}" for v in symbolic if v.status != "pass"]
    passed = sum(v.status == "pass" for v in symbolic)
    if passed:
        parts.append(f"{ICONS['pass']} {passed} more" if parts else f"{ICONS['pass']} all {passed}")
    numeric = {}
    for v in vs:
        if v.kind == "numeric":
            numeric.setdefault(v.paper_ref, []).append(v.status)
    same = {}
    for ref, statuses in numeric.items():
        counts = " ".join(f"{ICONS[s]}\u00a0{statuses.count(s)}" for s in _SEVERITY if s in statuses)
        same.setdefault(counts, []).append(ref)
    parts += [f"{', '.join(refs)}: {counts}" for counts, refs in same.items()]
    return "; ".join(parts)


def _row_items(row):
    """The claims of a row in one line; for the printed controller its symbolic claims, then
    its runs said to be consequences of (56), not tests of the statements."""
    vs = row["verdicts"]
    if row["controller"] != "printed":
        return pretty(_items(vs))
    symbolic = [v for v in vs if v.kind == "symbolic"]
    runs = [v for v in vs if v.kind == "numeric"]
    parts = [pretty(_items(symbolic))] if symbolic else []
    if runs:
        parts.append("its runs, which the proof does not cover ((56) is not "
                     + pretty("J^T K xi~") + "): " + pretty(_items(runs)))
    return "; ".join(parts)


def _printed_fails(verdicts):
    """How many fails are the printed controller's runs of claims built on the passive
    output (consequences of (56), not tests of the statements)."""
    return sum(v.status == "fail" and v.kind == "numeric" and controller_of(v) == "printed"
               and v.id in BY_ID and BY_ID[v.id].needs_passive_output for v in verdicts)


def _opening(verdicts):
    rows = []
    for r in topic_rows(verdicts):
        who = {None: "any", "proof": "proof's"}.get(r["controller"], r["controller"])
        anchor = f"group-{r['controller'] or 'model'}"
        claims = " ".join(dict.fromkeys(v.id for v in r["verdicts"]))
        rows.append(f'<tr class="v-{r["status"]}" data-claims="{_cell(claims)}"><td>'
                    f'<a href="#{_cell(anchor)}">'
                    f'{pretty(r["topic"])}</a></td><td>{_cell(who)}</td>'
                    f'<td>{_mark(r["status"])}</td><td>{_row_items(r)}</td></tr>')
    legend = " ".join(f"{ICONS[s]} {s}" for s in _SEVERITY[::-1])
    runs = sorted({v.scenario for v in verdicts if v.kind == "numeric"})
    return ('<table id="what-holds"><tr><th>topic</th><th>for</th><th>verdict</th>'
            "<th>its claims: symbolic by equation; numeric by how many runs have each status"
            f"</th></tr>{''.join(rows)}</table><p class=\"legend\">{legend}; \u2714 2 ? 1: "
            "holds on 2 runs, inconclusive on 1"
            + (f" (the runs: {', '.join(runs)})" if runs else "") + ".</p>")


def claim_summaries(verdicts: Iterable[Verdict]) -> list[dict[str, Any]]:
    """One record per claim (in report order): id, paper reference, overall status (the most
    severe), what it says in words, and the corrected statement where the derivation gives
    one."""
    groups: dict[str, list[Verdict]] = {}
    for v in verdicts:
        groups.setdefault(v.id, []).append(v)
    out = []
    for claim_id, vs in groups.items():
        statuses = [v.status for v in vs]
        status = _worst(statuses)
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


# -- the controllers and the experiments ------------------------------------------------------

def _definitions(scenarios, files):
    """The controller variants (from :class:`Variant`) and the experiments (from the scenarios
    checked), each experiment with its scenario files to download."""
    variants = "".join(f"<dt><b>{v.value}</b></dt><dd>{pretty(v.description)}; K: "
                       f"{pretty(v.gain.value)}, output: {pretty(v.output.value)}.</dd>"
                       for v in Variant)
    rows, seen = [], set()
    for s in scenarios:
        if s.name in seen:
            continue
        seen.add(s.name)
        t = s.target
        moving = (f"moves at ({t.velocity[0]:g}, {t.velocity[1]:g}) m/s"
                  + (f" with a lateral sinusoid of {t.amplitude:g} m amplitude and "
                     f"{t.period:g} s period" if t.amplitude else "")
                  if any(t.velocity) or t.amplitude else "static")
        downloads = " ".join(files[(x.name, x.controller.label)][1] for x in scenarios
                             if x.name == s.name and (x.name, x.controller.label) in files)
        x, y, heading = s.robot.pose
        rows.append(
            f"<tr><td>{_cell(s.name)}</td><td>({x:g}, {y:g}) m, heading {heading:g} rad</td>"
            f"<td>at ({t.position[0]:g}, {t.position[1]:g}) m, {moving}</td>"
            f"<td>({s.controller.xi_d[0]:g}, {s.controller.xi_d[1]:g}) px</td>"
            f"<td>{s.duration:g} s</td><td>{downloads}</td></tr>")
    settings = "".join(
        f"<li><b>{name}</b>: dynamics {_cell(o['robot']['dynamics'])}, target velocity "
        f"{_cell(o['estimator']['kind'])}; claims "
        + ", ".join(c.ref for c in BY_ID.values() if c.setting.name == name) + "</li>"
        for name, o in ((n, st.overrides) for n, st in SETTINGS.items()))
    return (f"<dl>{variants}</dl>"
            "<p>The experiments (Section 5; the paper gives \u03be<sub>d</sub> and the gains, "
            "the poses and the target's motion are this tool's choices):</p>"
            '<div class="scroll"><table><tr><th>experiment</th><th>robot at t = 0</th>'
            "<th>target</th><th>\u03be<sub>d</sub></th><th>duration</th>"
            f"<th>scenario files</th></tr>{''.join(rows)}</table></div>"
            "<p>Each numeric claim is checked in the setting of its section (the other values "
            f"are the scenario's):</p><ul>{settings}</ul>")


def _toml_link(name, text):
    data = base64.b64encode(text.encode("utf-8")).decode("ascii")
    return (f'<a download="{_cell(name)}" href="data:application/toml;base64,{data}">'
            f"{_cell(name)}</a>")


def scenario_files(scenarios: Iterable[Scenario]) -> dict[tuple[str, str], tuple[str, str]]:
    """{(scenario name, variant): (file name, download link)} of the scenarios checked: the
    scenario files that ``pvs-verify check --scenario`` reads back."""
    from ..model.scenario import to_toml

    out = {}
    for s in scenarios:
        name = f"{s.name}-{s.controller.label}.toml"
        out[(s.name, s.controller.label)] = (name, _toml_link(name, to_toml(s)))
    return out


def _command(file_name, claim_id, variant):
    return f"pvs-verify check --scenario {file_name} --variant {variant} --id {claim_id}"


# -- the claims, grouped by controller --------------------------------------------------------

def _margin(v):
    return "" if v.margin is None else f"{v.margin:.3e} \u00b1 {v.error_bound:.1e}"


def _margin_cell(v, storage):
    """The margin with its bound and unit, and for claims scaled by V(0) the margin in V(0)."""
    if v.margin is None:
        return ""
    claim = BY_ID.get(v.id)
    text = _margin(v)
    V0 = storage.get((v.scenario, v.variant))
    if claim is not None and claim.in_V0 and V0:
        text += f"<br>= {v.margin / V0:.3g} V(0)"
    if claim is not None and claim.units in ("px",):
        text += " px"
    return text


def _summary_text(v):
    """A numeric verdict's summary, saying what a smallest margin at T = 0 is: at T = 0 every
    integral is 0, so the margin there is the V(0) term of the right side."""
    if v.status == "pass" and v.detail.get("worst_time") == "0.000 s":
        return ("holds at every T of the grid; its smallest margin is at T = 0, where every "
                "integral is 0 and the margin is only the V(0) term of the right side")
    return v.summary


def _sweep_row(sweep, claim_id):
    if not sweep:
        return None
    return next((r for r in sweep["claims"] if r["id"] == claim_id), None)


def _reconcile(claim_id, vs, symbolic, sweep, controller):
    """One sentence where the symbolic verdict of an equation and its numeric verdicts
    differ, saying why; with the sweep's counts where a sweep of this controller was given."""
    claim = BY_ID.get(claim_id)
    sym = symbolic.get(claim.symbolic) if claim else None
    # The symbolic claims are about the printed statements and the proof's controller: a
    # corrected statement, or another controller's run, is no conflict with them.
    if sym is None or controller != "proof" or claim_id.endswith(".corrected"):
        return ""
    statuses = {v.status for v in vs}
    if statuses == {sym.status}:
        return ""
    n = len(vs)
    counts = ", ".join(f"{s} on {sum(v.status == s for v in vs)} of {n}"
                       for s in _SEVERITY if s in statuses)
    parts = [f"The symbolic check {_cell(claim.symbolic)} says {sym.status}: {sym.summary}.",
             "The numeric check tests the printed inequality itself along these runs "
             f"({counts}): a pass shows that it held on that run, not that it follows from the "
             "proof."]
    if sym.status in ("fail", "conditional") and "pass" in statuses:
        parts.append("A statement that does not follow in general can still hold on particular "
                     "trajectories and fail on others.")
    if "inconclusive" in statuses:
        stopped = sorted(v.scenario for v in vs if v.status == "inconclusive")
        parts.append(f"Inconclusive on {', '.join(stopped)}: " + next(
            v.summary for v in vs if v.status == "inconclusive") + ".")
    if "fail" in statuses and sym.status in ("pass", "conditional"):
        assumption = next((v.detail.get("assumption") for v in vs if v.status == "fail"), "")
        parts.append("A fail on a run means a premise of the symbolic statement does not hold "
                     "there" + (f": {assumption}" if assumption else "") + ".")
    return f'<p class="reconcile">{pretty(" ".join(parts))}</p>'


def _reproduce(v, files):
    entry = files.get((v.scenario, v.variant))
    if entry is None:
        return ""
    name, link = entry
    return (f'<div class="reproduce">Reproduce: download {link} and run '
            f"<code>{_cell(_command(name, v.id, v.variant))}</code></div>")


def _claim_block(claim_id, vs, ctx, controller):
    """One claim for one controller: statement or summary, forms, verdicts over the runs (margin
    with unit and scale, the command that reproduces each fail), the reconciling sentence, the
    sides figure of its worst fail, the details collapsed."""
    first = vs[0]
    status = _worst([v.status for v in vs])
    consequence = (controller == "printed" and first.kind == "numeric"
                   and BY_ID[claim_id].needs_passive_output)
    head = (f'<section id="claim-{_cell(claim_id)}-{_cell(controller or "model")}">'
            f"<h4>{_mark(status)}: {_cell(claim_id)} {_cell(first.paper_ref)}"
            + (" <small>(a consequence of (56), not a test of the statement)</small>"
               if consequence and status == "fail" else "") + "</h4>")
    parts = [head]
    if first.kind == "symbolic":
        parts.append(f"<p>{pretty(first.summary)}</p>")
        forms = {label: first.detail[label] for label in ("derived", "printed", "corrected")
                 if label in first.detail}
        if forms.get("derived") is not None and forms.get("derived") == forms.get("printed"):
            forms = {"derived = printed (the same text)": forms.pop("derived"),
                     **{k: x for k, x in forms.items() if k != "printed"}}
        if forms:
            parts.append('<div class="forms">' + "".join(
                f"<div><p><b>{label}</b></p>{formula_html(text)}</div>"
                for label, text in forms.items()) + "</div>")
        rest = {k: x for k, x in first.detail.items()
                if k not in ("derived", "printed", "corrected")}
        if rest:
            parts.append(f"<details><summary>details</summary>{_detail_table(rest)}</details>")
        return "\n".join(parts) + "</section>"
    claim = BY_ID[claim_id]
    parts.append(f"<p>Tested: {pretty(claim.statement)} (setting {claim.setting.name}). "
                 f"Units: {pretty(claim.units)}.</p>")
    rows = "".join(
        f'<tr class="v-{v.status}"><td>{_cell(v.scenario)}</td>'
        f"<td>{_margin_cell(v, ctx['storage'])}</td><td>{_mark(v.status)}</td>"
        f"<td>{pretty(_summary_text(v))}"
        + (f"<br>{_reproduce(v, ctx['files'])}" if v.status == "fail" else "") + "</td></tr>"
        for v in vs)
    parts.append('<div class="scroll"><table class="runs"><tr><th>run</th><th>margin \u00b1 bound</th>'
                 f"<th>status</th><th>what the check found</th></tr>{rows}</table></div>")
    if consequence and status == "fail":
        parts.append("<p>Why: " + pretty(next(v.detail["assumption"] for v in vs
                                             if "assumption" in v.detail)) + ".</p>")
    elif status == "fail":
        assumption = next((v.detail["assumption"] for v in vs if "assumption" in v.detail), "")
        if assumption:
            parts.append(f"<p>What breaks in the proof: {pretty(assumption)}.</p>")
    parts.append(_reconcile(claim_id, vs, ctx["symbolic"], ctx["sweep"], controller))
    for caption, path in ctx["sides"].get((claim_id, controller), ()):
        parts.append(_figure(caption, path))
    row = _sweep_row(ctx["sweep"], claim_id)
    if row is not None and ctx["sweep"].get("variant") == controller:
        parts.append(_sweep_case(row, ctx["sweep"], ctx["sweep_dir"]))
    shared = ("statement", "setting")
    details = "".join(
        f"<details><summary>{_cell(v.scenario)}: {_cell(v.status)}, details</summary>"
        f"{_detail_table({k: x for k, x in v.detail.items() if k not in shared})}</details>"
        for v in vs)
    parts.append(details)
    return "\n".join(parts) + "</section>"


def _detail_table(detail):
    rows = []
    for key, value in detail.items():
        shown = (formula_html(value) if key in ("derived", "printed", "corrected")
                 else (formula_mathml(value) if key in ("K", "curl", "det") else None))
        rows.append(f"<tr><th>{pretty(key).replace('_', ' ')}</th><td><div class=\"wide\">{shown or pretty(value)}"
                    "</div></td></tr>")
    return f'<table class="detail">{"".join(rows)}</table>'


_GROUPS = {
    None: ("The model, the same for every controller",
           "The vision model (3)-(16) and the robot's dynamics (29)-(40) with its compensation, "
           "derived from the geometry and the dynamic model; the choice of v_xi (proof, printed, "
           "...) does not enter them."),
    "proof": ("The proof's controller (proof)",
              "v_xi = J^T K(xi~) xi~ of (21) with K of (55): the controller Section 4 proves "
              "things about. Its claims: (19)-(28), (41)-(45), (49)-(54)."),
    "printed": ("The printed controller (printed)",
                "v_xi exactly as printed in (56)."),
}


def _premise(verdicts):
    """The printed controller's premise, said once: (56) is not the passive output."""
    v = next((v for v in verdicts if v.id == "kinematic.v_printed"), None)
    found = f" ({_mark(v.status)}: {pretty(v.summary)})" if v is not None else ""
    return ('<p class="premise"><b>Premise.</b> (56) is not J<sup>T</sup> K \u03be\u0303, the '
            f"passive output of the vision system{found}, so the identity behind (22) does not "
            "hold for this controller, and (22)-(54) and (45), which all rest on it, do not "
            "apply to it. Its fails of (22)-(53) below are consequences of (56), not tests of "
            "the paper's statements (those are about the proof's controller, above); its passes "
            "of (54) and (45) prove nothing about it either.</p>")


def _groups(verdicts, ctx):
    order = list(dict.fromkeys([None, "proof", "printed",
                                *(controller_of(v) for v in verdicts)]))
    parts = []
    for controller in order:
        vs = [v for v in verdicts if controller_of(v) == controller]
        if not vs:
            continue
        title, words = _GROUPS.get(controller, (
            f"The {controller} controller", next(
                (x.description for x in Variant if x.value == controller),
                f"a controller of a scenario file (its verdicts are labelled {controller})")))
        parts.append(f'<section id="group-{_cell(controller or "model")}">'
                     f"<h2>{_cell(title)}</h2><p>{pretty(words)}</p>")
        if controller == "printed":
            parts.append(_premise(verdicts))
        by_claim = {}
        for v in vs:
            by_claim.setdefault(v.id, []).append(v)
        parts += [_claim_block(cid, cvs, ctx, controller) for cid, cvs in by_claim.items()]
        parts.append("</section>")
    return "\n".join(parts)


# -- figures, sweep, provenance ----------------------------------------------------------------

def _figure(caption, path):
    with open(path, "rb") as fh:
        data = base64.b64encode(fh.read()).decode("ascii")
    return (f'<figure><img alt="{_cell(caption)}" src="data:image/png;base64,{data}">'
            f"<figcaption>{pretty(caption)}</figcaption></figure>")


def _figures(figures):
    return ('<div class="figures">' + "\n".join(_figure(caption, path) for caption, path in figures)
            + "</div>")


def _sweep_scenario(row, sweep_dir):
    """(file name, TOML text) of a sweep's worst case: the path in sweep.json, else the file of
    that name in the sweep's folder; ``None`` when neither is there."""
    path = row.get("worst_scenario")
    if not path or not sweep_dir:
        return None
    for candidate in (path, os.path.join(sweep_dir, os.path.basename(path))):
        if os.path.isfile(candidate):
            with open(candidate, encoding="utf-8") as fh:
                return os.path.basename(candidate), fh.read()
    return None


def _sweep_case(row, sweep, sweep_dir):
    """A sweep's counts of one claim (k of n) and its worst case: seed, index and gains drawn,
    the scenario file and the command that reproduces its verdict."""
    total = sum(row.get(s, 0) for s in _SEVERITY)
    counts = (f'<p class="reproduce">The sweep given ({sweep["n"]} random scenarios of the '
              f"{_cell(sweep['variant'])} controller): " + ", ".join(
                  f"{s} on {row[s]} of {total}" for s in _SEVERITY if row.get(s)) + ".</p>")
    found = _sweep_scenario(row, sweep_dir)
    if found is None:
        return counts
    name, text = found
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError:
        return ""
    c = doc.get("controller", {})
    match = re.fullmatch(r"sweep-(\d+)-(\d+)", str(doc.get("name", "")))
    drawn = ", ".join(f"{k} = {x:.4g}" for k, x in c.get("gains", {}).items())
    kc = ", ".join(f"{x:.4g}" for x in c.get("Kc", ()))
    where = (f"seed {match.group(1)}, index {match.group(2)}" if match
             else f"scenario {_cell(doc.get('name'))}")
    worst = row.get("worst_margin")
    return counts + (f'<p class="reproduce">The sweep\'s worst case: {where} (the scenario drawn from '
            f"numpy's default_rng([seed, index])), margin "
            + (f"{worst:.3e}" if worst is not None else "none")
            + f" ({_cell(row.get('worst_status'))}); gains drawn: {pretty(drawn)}; "
            f"Kc = [{kc}]. Download {_toml_link(name, text)} and run "
            f"<code>{_cell(_command(name, row['id'], sweep['variant']))}</code></p>")


def _sweep_section(sweep, sweep_dir=None):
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

    def file_cell(r):
        found = _sweep_scenario(r, sweep_dir)
        return _toml_link(*found) if found else _cell(r.get("worst_scenario"))

    rows = "".join(
        f'<tr class="v-{"fail" if r["fail"] else "pass"}"><td>{_cell(r["id"])}</td>'
        f"<td>{r['pass']}</td><td>{r['fail']}</td><td>{r['inconclusive']}</td>"
        f"<td>{r['error']}</td><td>{_cell(worst(r))}</td>"
        f"<td>{file_cell(r)}</td><td>{_cell(certified(r))}</td></tr>"
        for r in sweep["claims"])
    command = sweep.get("command")
    made = (f" Made by <code>{_cell(command)}</code>." if command
            else " (This sweep.json does not record its command.)")
    return (f"<p>{sweep['n']} random scenarios, seed {sweep['seed']}, controller "
            f"{_cell(sweep['variant'])}.{made} Each worst case reproduces with "
            "<code>pvs-verify check --scenario FILE --id CLAIM</code>.</p>"
            '<div class="scroll"><table><tr><th>id</th>'
            "<th>pass</th><th>fail</th><th>incon&shy;clusive</th><th>error</th>"
            "<th>worst margin \u00b1 bound (status)</th><th>scenario file</th>"
            f"<th>fails certified</th></tr>{rows}</table></div>")


def provenance(command: str | None = None) -> dict[str, str]:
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


def _verdict_rows(verdicts):
    rows = []
    for v in verdicts:
        where = f"{v.scenario}/{v.variant}" if v.kind == "numeric" else ""
        rows.append(
            f'<tr class="{v.status}" id="{_cell(v.id)}-{_cell(where)}"><td>{_cell(v.id)}</td>'
            f"<td>{_cell(v.paper_ref)}</td><td>{_cell(where)}</td><td>{_margin(v)}</td>"
            f"<td>{_cell(v.status)}</td><td>{pretty(_summary_text(v))}</td></tr>")
    return "\n".join(rows)


def _storage(verdicts):
    """{(scenario, variant): V(0)} from the numeric verdicts' details (V(0) is a detail of every
    run, a number first)."""
    out = {}
    for v in verdicts:
        match = re.match(r"\s*([-+0-9.eE]+)", str(v.detail.get("V0", ""))) if (
            v.kind == "numeric") else None
        if match:
            try:
                out.setdefault((v.scenario, v.variant), float(match.group(1)))
            except ValueError:
                pass
    return out


def _fails_note(verdicts):
    n = _printed_fails(verdicts)
    return (f" ({n} of the fails are runs of the printed controller, to which the inequalities "
            "do not apply: consequences of (56))") if n else ""


def render_html(verdicts: Sequence[Verdict], figures: Sequence[tuple[str, str]],
                sweep: Mapping[str, Any] | None = None, made: Mapping[str, str] | None = None,
                scenarios: Iterable[Scenario] = (),
                sides: Mapping[tuple[str, str], list[tuple[str, str]]] | None = None,
                sweep_dir: str | os.PathLike[str] | None = None) -> str:
    """The report as one HTML document (see :func:`write_report`); ``made``: its
    :func:`provenance`; ``scenarios``: the scenarios checked (defined on the page, and the
    scenario files of their counterexamples); ``sides``: {(claim id, controller): [(caption,
    PNG path)]} of the failing inequalities' figures."""
    made = made or provenance()
    counts = summarize(verdicts)
    summary = ", ".join(f"{n} {s}" for s, n in counts.items() if n)
    versions = ", ".join(f"{k} {_cell(v)}" for k, v in made.items()
                         if k not in ("date", "command"))
    files = scenario_files(scenarios)
    ctx = {"files": files, "storage": _storage(verdicts), "sweep": sweep,
           "sweep_dir": sweep_dir, "sides": sides or {},
           "symbolic": {v.id: v for v in verdicts if v.kind == "symbolic"}}
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>pvs-verify report</title><style>{STYLE}</style></head>
<body>
<h1>What holds in &ldquo;Passivity based visual servoing of mobile robots with dynamics
compensation&rdquo;</h1>
<p>Morales, Roberti, Toibero, Carelli, checked claim by claim. Each row: a topic, the controller
it is about (defined <a href="#definitions">below</a>), and the most severe verdict of its
claims.</p>
{_opening(verdicts)}
<p>{len({v.id for v in verdicts})} claims, {len(verdicts)} verdicts: {summary}{_fails_note(verdicts)}. Symbolic claims
are derived from the geometry with sympy and compared with the printed formulas; numeric claims
are tested along simulated trajectories, each margin with its error bound, each fail confirmed by
an independent integrator.</p>
<p class="provenance">Made {_cell(made["date"])} by <code>{_cell(made["command"])}</code>;
{versions}.</p>
<h2 id="definitions">The controllers and the experiments</h2>
{_definitions(scenarios, files)}
<h2>How to read a verdict</h2>
{guide_html()}
{_groups(verdicts, ctx)}
<h2>Figures of the runs</h2>
{_figures(figures)}
<h2>Sweep</h2>
{_sweep_section(sweep, sweep_dir)}
<h2>Every verdict</h2>
<div class="scroll"><table id="verdicts"><tr><th>id</th><th>paper</th><th>scenario/variant</th>
<th>margin</th><th>status</th><th>summary</th></tr>
{_verdict_rows(verdicts)}
</table></div>
</body></html>
"""


def _run_figures(result, folder):
    """A run's figures as PNG files in ``folder``, as [(caption, path)]."""
    from ..outputs.plots import caption, plot_run

    s = result.scenario
    return [(f"{s.name}, {s.controller.label} controller: {caption(kind, result)}", path)
            for kind, path in sorted(plot_run(result, folder).items())]


def _read_sweep(sweep_dir):
    if not sweep_dir:
        return None
    with open(os.path.join(sweep_dir, "sweep.json"), encoding="utf-8") as fh:
        return json.load(fh)


def _write_html(out_dir, verdicts, figures, sweep_dir, command, scenarios=(), sides=None):
    path = os.path.join(out_dir, "report.html")
    write_text(path, render_html(verdicts, figures, _read_sweep(sweep_dir), provenance(command),
                                 scenarios, sides, sweep_dir))
    return path


def write_report(out_dir: str | os.PathLike[str], verdicts: Sequence[Verdict],
                 results: Sequence[Result], sweep_dir: str | os.PathLike[str] | None = None,
                 command: str | None = None) -> str:
    """Write ``out_dir/report.html`` (atomically), self-contained, with the figures.

    Parameters
    ----------
    out_dir : str
    verdicts : list of Verdict
    results : list of Result
        The runs whose figures go in (their scenarios are defined on the page, with their
        scenario files).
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
        return _write_html(out_dir, verdicts, figures, sweep_dir, command,
                           [r.scenario for r in results])


#: The folder of ``--out`` where :func:`make_report` journals its steps.
WORK = "work"


def _sided_claims():
    return [c.id for c in BY_ID.values() if c.sides is not None]


def report_steps() -> list[tuple[str, Any]]:
    """The steps of the default run's report, in order: ("symbolic", claim id), then
    ("check", scenario) and ("figures", scenario) for each scenario of ``check``, then
    ("sides", (claim id, variant)) for every inequality and default controller (the figure of
    its worst fail among the journaled checks, or none)."""
    from derivations.checks import CLAIM_IDS
    from .commands import DEFAULT_VARIANTS, check_scenarios

    scenarios = check_scenarios()
    return ([("symbolic", cid) for cid in CLAIM_IDS] + [("check", s) for s in scenarios]
            + [("figures", s) for s in scenarios]
            + [("sides", (cid, str(v))) for cid in _sided_claims() for v in DEFAULT_VARIANTS])


def _sides_of(statement):
    """(smaller side, larger side) of a statement written ``a <= b`` or ``a >= b``: the order
    of the checker's (lhs, rhs)."""
    for sign, flip in (("<=", False), (">=", True)):
        if sign in statement:
            a, b = (part.strip() for part in statement.split(sign, 1))
            return (b, a) if flip else (a, b)
    raise ValueError(f"not an inequality: {statement!r}")


def _sides_step(item, verdicts, scenarios, folder):
    """The figure of both sides of claim ``item[0]`` for controller ``item[1]`` along its worst
    failing run among ``verdicts``: [(caption, path)], empty when it fails on no run."""
    from ..numeric.checker import trajectory_sides
    from ..outputs.plots import save_png, sides_figure

    claim_id, variant = item
    fails = [v for v in verdicts if v.id == claim_id and v.variant == variant
             and v.status == "fail" and v.margin is not None]
    if not fails:
        return []
    worst = min(fails, key=lambda v: v.margin)
    s = next(x for x in scenarios if x.name == worst.scenario and x.controller.label == variant)
    claim = BY_ID[claim_id]
    result, V0, sides, _ = trajectory_sides(s, claim.setting.name)
    lhs, rhs = sides[claim_id]
    low, high = _sides_of(claim.statement)
    fig = sides_figure(result.t, lhs, rhs, f"{claim.ref} along {s.name}, {variant} controller",
                       V0, labels=(plain(low), plain(high)),
                       ylabel="value of each side (units: see the caption)")
    os.makedirs(folder, exist_ok=True)
    path = os.path.join(folder, f"sides_{claim_id}_{variant}.png")
    save_png(fig, path)
    caption = (f"Both sides of {claim.ref}, {claim.statement}, along {s.name} with the "
               f"{variant} controller, over the upper limit T of the integrals: the solid line is "
               f"the side that must stay below ({low}), the dashed the side that must "
               f"stay above ({high}); the inequality fails where the solid line is above "
               f"the dashed (shaded). The vertical line marks the worst T, with the "
               f"margin there raw and in units of V(0) = {V0:.4g}. Units: {claim.units}.")
    return [(caption, path)]


def make_report(out_dir: str | os.PathLike[str], sweep_dir: str | os.PathLike[str] | None = None,
                progress: Callable[[int, int, str], object] | None = None, resume: bool = False,
                command: str | None = None) -> tuple[str, list[Verdict]]:
    """Compute the default run's verdicts and figures and write ``out_dir/report.html``, each
    step journaled as it finishes (``out_dir/work/journal.jsonl``, the figures' PNG in
    ``out_dir/work/``): a run stopped at any moment (:mod:`pvs_verify.runtime.stopping`, or
    an exception) keeps the finished steps, and ``resume`` continues with the rest, giving the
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
    from ..numeric.checker import check_scenario
    from .commands import symbolic_verdicts
    from ..numeric.simulation import simulate
    from ..runtime.journal import Journal, open_journal
    from ..runtime import stopping
    from derivations.verdict import Verdict

    work = os.path.join(out_dir, WORK)
    steps = report_steps()
    scenarios = [x for kind, x in steps if kind == "check"]
    accept = _accepts(len(steps))
    journal = open_journal(work, {"kind": "pvs-verify report", "version": __version__,
                                  "steps": [f"{k} {_step_name(x)}" for k, x in steps]},
                           resume, "report", accept)

    def kept_verdicts():
        return [Verdict(**d) for i in sorted(journal.records)
                for d in journal.records[i].get("verdicts", ())]
    try:
        for index, (kind, item) in enumerate(steps):
            if index in journal.records:
                continue
            stopping.stop_if_requested(len(journal.records), len(steps), work, "report steps")
            if progress:
                progress(index, len(steps), f"{kind} {_step_name(item)}")
            folder = os.path.join(work, f"figures-{index}")
            record: dict[str, Any]
            if kind == "symbolic":
                record = {"verdicts": [v.to_dict() for v in symbolic_verdicts([item])]}
            elif kind == "check":
                record = {"verdicts": [v.to_dict() for v in check_scenario(item)]}
            elif kind == "figures":
                record = {"figures": [[c, os.path.relpath(f, work)]
                                      for c, f in _run_figures(simulate(item), folder)]}
            else:
                record = {"sides": [[c, os.path.relpath(f, work)] for c, f in
                                    _sides_step(item, kept_verdicts(), scenarios, folder)]}
            journal.append({"index": index, **record})
    except KeyboardInterrupt:
        raise stopping.Stopped(len(journal.records), len(steps), work, "report steps") from None
    finally:
        journal.close()
    by_index = Journal.read(work, accept, warn=False).records   # as a resumed run reads them
    records = [by_index[i] for i in range(len(steps))]

    verdicts = [Verdict(**d) for r in records for d in r.get("verdicts", ())]
    figures = [(c, os.path.join(work, f)) for r in records for c, f in r.get("figures", ())]
    sides = {tuple(item): [(c, os.path.join(work, f)) for c, f in r["sides"]]
             for (kind, item), r in zip(steps, records) if kind == "sides" and r["sides"]}
    return _write_html(out_dir, verdicts, figures, sweep_dir, command, scenarios,
                       sides), verdicts


def _accepts(n):
    """Whether a journal record is a step of a report of ``n`` steps: verdicts that are
    verdicts, or figures as [caption, file] pairs."""
    from derivations.verdict import Verdict

    def pairs(value):
        return isinstance(value, list) and all(
            isinstance(f, list) and len(f) == 2 and all(isinstance(x, str) for x in f)
            for f in value)

    def accept(record):
        if record["index"] >= n:
            return False
        if "verdicts" in record:          # a record that is not a Verdict raises: not accepted
            return isinstance(record["verdicts"], list) and all(
                isinstance(Verdict(**d), Verdict) for d in record["verdicts"])
        if "sides" in record:
            return pairs(record["sides"])
        return pairs(record.get("figures"))
    return accept


def _step_name(item):
    if isinstance(item, tuple):
        return "/".join(item)
    return item if isinstance(item, str) else f"{item.name}/{item.controller.label}"
