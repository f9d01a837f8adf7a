"""Rendering results: the verdicts' text table, JSON document (contract) and JUnit XML, and the
text of a simulation, a sweep and a search."""

import json
import math
import os
import textwrap
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from typing import Any

from derivations.verdict import Verdict, summarize
from ..version import __version__

__all__ = ["render", "counted", "to_text", "to_json", "to_junit", "strict_json", "FORMATS",
           "format_simulation", "format_sweep", "format_search", "format_embedded",
           "format_repair", "format_cache"]

FORMATS = ("text", "json", "junit")


def _margin(v):
    if v.margin is None:
        return ""
    bound = f" ±{v.error_bound:.1e}" if v.error_bound is not None else ""
    return f"{v.margin:.3e}{bound}"


def counted(verdicts: Sequence[Verdict]) -> str:
    """What a list of verdicts counts, in the docs' words: ``79 verdicts on 34 claims`` (a
    claim is an id; a verdict is one claim checked once, a numeric one on one scenario and
    variant).

    Parameters
    ----------
    verdicts : list of Verdict

    Returns
    -------
    str
    """
    n, k = len(verdicts), len({v.id for v in verdicts})
    return f"{n} verdict{'' if n == 1 else 's'} on {k} claim{'' if k == 1 else 's'}"


def to_text(verdicts: Sequence[Verdict], verbose: bool = False) -> str:
    """A table (id, paper ref, scenario/variant, status, margin, summary) and a summary."""
    numeric = any(v.kind == "numeric" for v in verdicts)
    header = ["id", "paper", *(["scenario/variant", "margin"] if numeric else []), "status",
              "summary"]
    rows = []
    for v in verdicts:
        cells = [v.id, v.paper_ref]
        if numeric:
            where = "/".join(x for x in (v.scenario, v.variant) if x) if v.kind == "numeric" else ""
            cells += [where, _margin(v)]
        cells += [v.status, v.summary]
        rows.append(cells)
    widths = [max(len(str(r[i])) for r in [header, *rows]) for i in range(len(header) - 1)]
    lines = []
    for r in [header, *rows]:
        lines.append("  ".join(str(c).ljust(w) for c, w in zip(r[:-1], widths)) + "  " + r[-1])
        if r is header:
            lines.append("  ".join("-" * w for w in widths) + "  " + "-" * 7)
    counts = summarize(verdicts)
    lines.append("")
    lines.append(f"{counted(verdicts)}: " + ", ".join(f"{n} {s}" for s, n in counts.items() if n))
    troubled = [v for v in verdicts if v.status != "pass"]
    if troubled:
        lines.append("")
        lines.extend(_explanations(troubled, verbose))
    return "\n".join(lines) + "\n"


def _shown_keys(v, verbose):
    if verbose:
        return list(v.detail)
    keys = [k for k in ("corrected", "condition", "difference", "counterexample", "assumption",
                        "reason") if k in v.detail]
    if v.status == "inconclusive" and "run" in v.detail:
        keys.append("run")
    return keys


def _explanations(troubled, verbose):
    """Why each non-passing verdict is what it is. Numeric verdicts of one claim with the same
    explanation are listed once, with every scenario/variant they occur in."""
    groups = {}
    for v in troubled:
        keys = _shown_keys(v, verbose)
        shown = tuple((k, str(v.detail[k])) for k in keys)
        if v.kind == "numeric" and not verbose:
            shown = tuple((k, x) for k, x in shown if k != "run") + (
                (("run", v.detail["run"].split(" at t = ")[0]),) if "run" in keys else ())
        group_key = (v.id, v.status, v.paper_ref, shown)
        where = f"{v.scenario}/{v.variant}" if v.kind == "numeric" else ""
        groups.setdefault(group_key, []).append(where)
    lines = []
    for (claim, status, ref, shown), places in groups.items():
        where = " " + ", ".join(places) if any(places) else ""
        lines.append(f"{claim} [{status}] {ref}{where}")
        for k, x in shown:
            lines.extend(textwrap.wrap(f"{k}: {x}", width=100, initial_indent="    ",
                                       subsequent_indent="      "))
    return lines


def _finite_or_null(x):
    """Strict JSON has no NaN or Infinity: such a number becomes null."""
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: _finite_or_null(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_finite_or_null(v) for v in x]
    return x


def strict_json(doc: object) -> str:
    """``doc`` as strict JSON text (non-finite numbers as null)."""
    return json.dumps(_finite_or_null(doc), indent=2, default=str, allow_nan=False) + "\n"


def to_json(verdicts: Sequence[Verdict]) -> str:
    return strict_json({"tool": "pvs-verify", "version": __version__,
                        "checks": [v.to_dict() for v in verdicts],
                        "summary": summarize(verdicts)})


def to_junit(verdicts: Sequence[Verdict]) -> str:
    """JUnit XML: one testcase per verdict; fail -> <failure>, error/inconclusive -> <error>."""
    counts = summarize(verdicts)
    suite = ET.Element("testsuite", name="pvs-verify", tests=str(len(verdicts)),
                       failures=str(counts["fail"]),
                       errors=str(counts["error"] + counts["inconclusive"]))
    for v in verdicts:
        name = v.id if v.kind == "symbolic" else f"{v.id}[{v.scenario}/{v.variant}]"
        case = ET.SubElement(suite, "testcase", classname=f"pvs_verify.{v.kind}", name=name)
        body = "\n".join(f"{k}: {val}" for k, val in v.detail.items())
        if v.status == "fail":
            ET.SubElement(case, "failure", message=v.summary).text = body
        elif v.status in ("error", "inconclusive"):
            ET.SubElement(case, "error", message=f"{v.status}: {v.summary}").text = body
        else:
            ET.SubElement(case, "system-out").text = f"{v.status}: {v.summary}\n{body}"
    return ET.tostring(suite, encoding="unicode", xml_declaration=True) + "\n"


def render(verdicts: Sequence[Verdict], fmt: str, verbose: bool = False) -> str:
    """Verdicts rendered for a person or a program.

    Parameters
    ----------
    verdicts : list of Verdict
    fmt : str
        "text" (a table and a summary), "json" (the contract's document) or "junit" (XML).
    verbose : bool
        Text only: every detail of every non-passing verdict.

    Returns
    -------
    str
    """
    if fmt == "text":
        return to_text(verdicts, verbose)
    if fmt == "json":
        return to_json(verdicts)
    if fmt == "junit":
        return to_junit(verdicts)
    raise ValueError(f"unknown format {fmt!r}; choose one of {', '.join(FORMATS)}")


def _steps(info):
    """The compiled integrator's step count (and, for bdf, its order at the end)."""
    stats = info.get("integrator_stats")
    if not stats:
        return ""
    order = f", order {stats['order']} at the end" if "order" in stats else ""
    return f"; {stats['nsteps']} steps{order}"


def format_simulation(info: Mapping[str, Any]) -> str:
    """The text ``pvs-verify simulate`` prints for a run's ``simulate.summary`` (with its wall
    time and, if written, its plots)."""
    lines = [f"{info['scenario']}: variant {info['variant']}, {info['mode']}, dynamics "
             f"{info['dynamics']}, estimator {info['estimator']}, camera model {info['camera']}",
             f"status {info['status']}: {info['message']} (t = {info['t_end']:.2f} s of "
             f"{info['duration']:g} s)",
             f"final feature error  xi~ = ({info['final_error'][0]:.2f}, "
             f"{info['final_error'][1]:.2f}) px",
             f"final posture        d = {info['final_d']:.4f} m, phi = {info['final_phi_deg']:.2f} deg",
             "time to converge     " + (f"{info['convergence_time']:.2f} s" if
                                        info["convergence_time"] is not None else "never")
             + f" (|xi~_i| <= {info['tolerance_px']:g} px to the end)",
             f"peak commands        |v| = {info['max_v']:.4g} m/s, |omega| = "
             f"{info['max_omega']:.4g} rad/s",
             "loop at the goal     eigenvalues of d(xi_dot)/d(xi) = "
             + ", ".join(f"{x:.4g}" for x in info["goal_eigenvalues_per_s"]) + " 1/s",
             f"integrator           {info['integrator']}"
             + (f" ({info['integrator_note']})" if info["integrator_note"] else "")
             + f", rtol {info['rtol']:g}, atol {info['atol']:g}" + _steps(info),
             f"wall time            {info['wall_time_s']:.2f} s"]
    if "plots" in info:
        lines.append("plots                " + "\n                     ".join(info["plots"]))
    return "\n".join(lines) + "\n"


def format_sweep(doc: Mapping[str, Any]) -> str:
    """The text table of a sweep document (:func:`pvs_verify.studies.commands.sweep_document`)."""
    lines = [f"{doc['n']} random scenarios, seed {doc['seed']}, variant {doc['variant']}",
             f"{'id':<18} {'pass':>5} {'fail':>5} {'incon':>5} {'error':>5}  worst margin"]
    for r in doc["claims"]:
        wm = "" if r["worst_margin"] is None else (
            f"{r['worst_margin']:.3e} ±{r['worst_error_bound']:.1e} ({r['worst_status']})"
            + (f" -> {r['worst_scenario']}" if r["worst_scenario"] else ""))
        lines.append(f"{r['id']:<18} {r['pass']:>5} {r['fail']:>5} {r['inconclusive']:>5} "
                     f"{r['error']:>5}  {wm}")
    certified = [f"{r['id']} {r['certified']['confirmed']} of {r['certified']['checked']}"
                 for r in doc["claims"] if r.get("certified", {}).get("checked")]
    if certified:
        lines.append("fails certified by an independent run (worst case and a seeded sample): "
                     + ", ".join(certified))
    lines += [f"error in {name}: {err}" for name, err in doc["errors"]]
    return "\n".join(lines) + "\n"


def format_search(info: Mapping[str, Any], path: str | os.PathLike[str] | None = None) -> str:
    """The text of ``pvs-verify sweep --search``: the lowest margin found, and the file."""
    text = (f"search {info['claim']} ({info['evaluations']} scenarios checked): lowest margin "
            f"{info['margin']:.4e}" + (" -> counterexample" if info["margin"] < 0 else "") + "\n")
    if info.get("certified"):
        text += f"{info['status']}: {info['certified']}\n"
    return text + (f"written: {path}\n" if path else "")


def format_embedded(report: Mapping[str, Any]) -> str:
    """The text form of :func:`pvs_verify.compiled.embedded.build_firmware`'s report."""
    frames = sorted(report["stack"].items(), key=lambda kv: -kv[1])
    largest = ", ".join(f"{name} {size} B" for name, size in frames[:3])
    math = [s for s in report["undefined"] if not s.startswith("__")]
    helpers = [s for s in report["undefined"] if s.startswith("__")]
    lines = [f"cortex-m4 object     {report['object']}",
             f"flags                {' '.join(report['flags'])}",
             f"flash                {report['flash']:,} bytes (text + data); static RAM "
             f"{report['ram']:,} bytes",
             f"largest stack frames {largest} (the work arrays are the caller's)",
             f"calls                {', '.join(math) or 'nothing'} (math.h); "
             f"{len(helpers)} compiler runtime helper(s)",
             "outside the contract " + (", ".join(report["disallowed"]) or "nothing")]
    return "\n".join(lines) + "\n"


def _bytes(n):
    """A size in B, kB or MB (decimal, 3 significant digits)."""
    for unit, scale in (("MB", 1e6), ("kB", 1e3)):
        if n >= scale:
            return f"{n / scale:.3g} {unit}"
    return f"{n} B"


def format_cache(doc: Mapping[str, Any]) -> str:
    """The text of ``pvs-verify cache``: the folder, then entries and size per kind."""
    lines = []
    if "freed_bytes" in doc:
        lines.append(f"cleared: {_bytes(doc['freed_bytes'])} freed")
    lines.append(f"cache folder {doc['folder']}")
    total = 0
    for kind, row in doc["kinds"].items():
        total += row["bytes"]
        lines.append(f"  {kind:<10} {row['entries']:>4} entries  {_bytes(row['bytes']):>9}")
    lines.append(f"  {'total':<10} {sum(r['entries'] for r in doc['kinds'].values()):>4} entries"
                 f"  {_bytes(total):>9}")
    return "\n".join(lines) + "\n"


# result: a pvs_verify.studies.repair.RepairResult (a higher layer, which this one does not
# import).
def format_repair(result: Any, paths: Mapping[str, str]) -> str:

    """The text form of a :class:`pvs_verify.studies.repair.RepairResult` and its files."""
    from ..model.repair_spec import searched_values

    spec = result.spec
    p = spec.performance
    gains = ", ".join(f"{k} = {v:.4g}" for k, v in searched_values(result.scenario, spec).items())
    lines = [f"repair of the {spec.structure} structure: spec "
             + ("MET" if result.met else "NOT met"),
             *(f"structure {name:<11}{outcome}" for name, outcome in result.structures),
             f"searched gains       {gains} ({result.candidates} candidates)",
             *([f"prefilter            |v_f| <= {c.prefilter_v:g} m/s, |omega_f| <= "
                f"{c.prefilter_omega:g} rad/s, rates <= {c.prefilter_a_v:g} m/s^2, "
                f"{c.prefilter_a_omega:g} rad/s^2 (between (23) and (30), sampled loop)"]
               if (c := result.scenario.controller).prefiltered else []),
             "proof obligations    " + ", ".join(f"{v.id} {v.status}" for v in result.proof),
             f"performance          {p.camera_fps:g} fps, {p.control_hz:g} Hz, "
             f"{p.noise_px:g} px noise: |xi~| <= {p.error_px:g} px from "
             f"{p.settle_s:g} s, |v| <= {p.max_v:g} m/s, |omega| <= {p.max_omega:g} "
             "rad/s"]
    for number, r in result.performance.items():
        lines.append(f"  experiment {number}       {'met' if r.met else 'NOT met'}: "
                     f"{r.message}; |xi~| <= {r.settle_error:.2f} px after "
                     f"{p.settle_s:g} s, |v| <= {r.max_v:.3f} m/s, |omega| <= "
                     f"{r.max_omega:.3f} rad/s")
    if result.robustness:
        rb, n = result.robustness, spec.robustness.n
        fails = ", ".join(f"{c} {k}" for c, k in rb.fails.items())
        lines.append(f"robustness           {n} scenarios, gains fixed: fails {fails}"
                     + (" (continuous, without the prefilter)"
                        if result.scenario.controller.prefiltered else "") + "; "
                     + rb.describe())
    if result.ceiling:
        lines.append(f"ceiling              {result.ceiling.describe()}")
    # The continuous loop of the numeric claims has no prefilter (docs/repair.md).
    unfiltered = (", without the prefilter" if result.scenario.controller.prefiltered else "")
    by_scenario: dict[str, list[Verdict]] = {}
    for v in result.verdicts:
        by_scenario.setdefault(v.scenario, []).append(v)
    for name, verdicts in by_scenario.items():
        statuses = [v.status for v in verdicts]
        counts = ", ".join(f"{statuses.count(st)} {st}" for st in dict.fromkeys(statuses))
        lines.append(f"check {name:<15}{counted(verdicts)}: {counts} "
                     f"(continuous mode{unfiltered}; all in repair.json)")
    for number, r in result.c_closed_loop.items():
        verdict = {True: "reproduced", False: "NOT reproduced", None: "not decided"}[r["agree"]]
        lines.append(f"{f'C closed loop exp{number}':<21}{verdict}: {r['message']}")
    lines += [f"binding              {b}" for b in result.binding] or ["binding              none"]
    lines += [f"wrote                {paths['toml']}", f"                     {paths['json']}",
              f"                     {paths['c_c']}"]
    lines += [f"                     {v}" for k, v in paths.items() if k.startswith("figure")]
    return "\n".join(lines) + "\n"
