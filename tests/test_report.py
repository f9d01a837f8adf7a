"""The HTML report: every verdict and figure present, formulas as MathML; a real browser too."""

import base64
import html.parser
import io
import json
import re
import subprocess

import numpy as np
import pytest

from pvs_verify.studies.report import formula_mathml, render_html, write_report
from derivations.verdict import Verdict
from pvs_verify.outputs.verdict_guide import ICONS


class Collector(html.parser.HTMLParser):
    def __init__(self):
        super().__init__()
        self.rows, self.images, self.math, self._row = [], [], 0, None

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if tag == "tr" and "class" in attrs:
            self._row = [attrs["class"]]
        elif tag == "img":
            self.images.append(attrs)
        elif tag == "math":
            self.math += 1

    def handle_endtag(self, tag):
        if tag == "tr" and self._row is not None:
            self.rows.append(self._row)
            self._row = None

    def handle_data(self, data):
        if self._row is not None and data.strip():
            self._row.append(data.strip())


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    from derivations.checks import run_all
    from pvs_verify.model.experiments import experiment
    from pvs_verify.numeric.checker import check_scenario
    from pvs_verify.numeric.simulation import simulate

    verdicts = run_all(["vision.J", "kinematic.v_printed", "robustness.eq53"])
    s = experiment(2).with_(duration=10.0)
    verdicts += check_scenario(s, ["ineq.22", "conv.error"])
    out = tmp_path_factory.mktemp("report")
    sweep_dir = tmp_path_factory.mktemp("sweep")
    (sweep_dir / "sweep.json").write_text(json.dumps({
        "n": 3, "seed": 1, "variant": "proof", "errors": [],
        "claims": [{"id": "ineq.22", "pass": 2, "fail": 1, "inconclusive": 0, "error": 0,
                    "worst_margin": -1e-4, "worst_scenario": "sweep/worst_ineq.22.toml"}]}))
    path = write_report(out, verdicts, [simulate(s)], sweep_dir)
    return verdicts, path


@pytest.mark.slow
def test_every_verdict_and_figure_is_in_the_report(report):
    verdicts, path = report
    parser = Collector()
    text = open(path, encoding="utf-8").read()
    parser.feed(text)
    table = [r for r in parser.rows if r[0] in ("pass", "fail", "conditional", "inconclusive",
                                                "error")]
    assert [(r[1], r[0]) for r in table] == [(v.id, v.status) for v in verdicts]
    assert len(parser.images) == 4
    assert all(img["src"].startswith("data:image/png;base64,") for img in parser.images)
    assert parser.math >= 4                     # derived and printed of at least two formulas
    assert "worst_ineq.22.toml" in text and "<script" not in text and "http://" not in text.replace(
        "http://www.w3.org/1998/Math/MathML", "")


def test_formula_mathml_and_fallback():
    assert formula_mathml("[[f*tan(varphi)], [D*f/(d*cos(varphi))]]").startswith("<math")
    assert formula_mathml("||v||^2 <= Nw/epsilon**2 + 2*V0/epsilon").startswith("<math")
    assert formula_mathml("not (a formula") is None


def test_formulas_are_mathml_core():
    """MathML Core (what Chromium and Firefox draw) has no <mfenced>: sympy before 1.13 prints
    matrices and parentheses with it, and a page showed matrices without brackets. Whatever
    sympy is installed, the typeset formula has none; sympy 1.12's own output is rewritten
    into brackets as <mo>, nested fences and separators included, named entities kept."""
    from pvs_verify.outputs.typeset import core_mathml

    for text in ("[[f*tan(varphi)], [D*f/(d*cos(varphi))]]", "sin(x + y)*(x + 1)",
                 "Matrix([[x*y, 1], [2, 1/2]])"):
        assert "mfenced" not in formula_mathml(text), text
    old = ('<mfenced close="]" open="["><mtable><mtr><mtd><mrow><mi>x</mi><mo>&InvisibleTimes;'
           '</mo><mi>f</mi><mfenced><mi>a</mi><mi>b</mi></mfenced></mrow></mtd></mtr></mtable>'
           '</mfenced>')
    assert core_mathml(old) == (
        '<mrow><mo>[</mo><mtable><mtr><mtd><mrow><mi>x</mi><mo>&InvisibleTimes;</mo><mi>f</mi>'
        '<mrow><mo>(</mo><mi>a</mi><mo>,</mo><mi>b</mi><mo>)</mo></mrow></mrow></mtd></mtr>'
        '</mtable><mo>]</mo></mrow>')
    assert core_mathml("<mi>x</mi>") == "<mi>x</mi>"


def test_render_escapes_text():
    v = Verdict(id="x<y", paper_ref="(1)", kind="symbolic", status="fail", summary="a & b")
    text = render_html([v], [])
    assert "x&lt;y" in text and "a &amp; b" in text


def test_report_cli_rejects_a_missing_sweep(tmp_path, capsys):
    from pvs_verify.cli import main

    assert main(["report", "--out", str(tmp_path), "--sweep", str(tmp_path)],
                out=io.StringIO()) == 2
    assert "no sweep.json" in capsys.readouterr().err


def test_report_opens_in_a_headless_browser(report, chromium):
    _, path = report
    proc = subprocess.run([chromium, "--headless", "--no-sandbox", "--disable-gpu",
                           "--disable-background-networking", "--disable-component-update",
                           "--no-first-run", "--disable-sync", "--dump-dom", f"file://{path}"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert 'id="verdicts"' in proc.stdout and "kinematic.v_printed" in proc.stdout


def test_report_reads_as_a_document(report):
    """Opening summary generated from the verdicts, claims with their verdicts, collapsible
    details, rendered math (no "varphi", no raw Abs( in the summary), provenance, viewport."""
    verdicts, path = report
    text = open(path, encoding="utf-8").read()
    from pvs_verify.studies.report import controller_of

    opening = text[text.index('<table id="what-holds">'):text.index("<h2")]
    for v in verdicts:
        assert f'<section id="claim-{v.id}-{controller_of(v) or "model"}">' in text
        assert f'href="#group-{controller_of(v) or "model"}"' in opening
    assert "Abs(" not in opening
    assert "varphi" not in text and "\u03c6" in text
    assert text.count("<details>") >= len(verdicts)
    assert '<meta name="viewport"' in text and ".scroll" in text
    for word in ("pvs-verify 0.1.0", "python", "sympy", "casadi", "numpy", "UTC"):
        assert word in text[:text.index("<h2>")]
    assert "-1.000e-04" in text                        # the sweep's worst margin, formatted


def test_report_claim_summary_counts_the_runs():
    from pvs_verify.studies.report import claim_summaries

    def numeric(status, scenario):
        return Verdict(id="ineq.22", paper_ref="(22)", kind="numeric", status=status,
                       summary="s", scenario=scenario, variant="proof", margin=-1.0,
                       error_bound=0.1)
    (c,) = claim_summaries([numeric("pass", "exp1"), numeric("fail", "exp2"),
                            numeric("fail", "exp3")])
    assert c["status"] == "fail" and c["words"] == ("fail on 2 of 3, pass on 1 of 3 "
                                                   "(exp2/proof, exp3/proof)")
    assert c["statement"].startswith("int_0^T v_xi^T")


def test_pretty_typesets_the_ascii_notation():
    from pvs_verify.studies.report import pretty

    assert pretty("||xi~||_2T^2 <= V(0) / eps") == \
        "\u2016\u03be\u0303\u2016<sub>2T</sub><sup>2</sup> \u2264 V(0) / \u03b5"
    assert pretty("a < b & c") == "a &lt; b &amp; c"
    # A subscript next to "=" stays a closed tag (it became "</sub&gt;=" and "</sub≥").
    assert pretty("at xitilde_1=428.9, a1=54.3, x_m >= 2") == \
        "at ξ̃<sub>1</sub>=428.9, a<sub>1</sub>=54.3, x<sub>m</sub> ≥ 2"
    assert pretty("(27) => (28), x -> 0, a != b") == "(27) ⇒ (28), x → 0, a ≠ b"


def test_pretty_dots_a_name_before_its_subscript():
    """A time derivative dots the name, whichever side of the subscript ``_dot`` is written
    (``mu_dot_ref`` came out as "mu\u0307_ref", ``xi_dot`` as "xi\u0307"), and the letters and
    matrices of the model have their subscripts."""
    from pvs_verify.outputs.typeset import plain, pretty

    dotted_mu = "\u03bc\u0307<sub>ref</sub>"
    assert pretty("mu_dot_ref") == pretty("mu_ref_dot") == dotted_mu
    assert pretty("xi_dot = J mu + J_T v_T") == \
        "\u03be\u0307 = J \u03bc + J<sub>T</sub> v<sub>T</sub>"
    assert pretty("V_dot = xi~^T K xi~_dot") == \
        "V\u0307 = \u03be\u0303<sup>T</sup> K \u03be\u0303\u0307"
    assert pretty("x_dot_Tmc, phi_dot, omega_r") == \
        "x\u0307<sub>Tmc</sub>, \u03c6\u0307, \u03c9<sub>r</sub>"
    assert pretty("J1, J0 = A^-1, -v^T Kc v, l_omega") == \
        "J<sub>1</sub>, J<sub>0</sub> = A<sup>\u22121</sup>, -v<sup>T</sup> K<sub>c</sub> v, " \
        "l<sub>\u03c9</sub>"
    assert pretty("d(K11 eta1)/d eta2, along xi1 then xi2") == \
        "d(K<sub>11</sub> \u03b7<sub>1</sub>)/d \u03b7<sub>2</sub>, along \u03be<sub>1</sub> then " \
        "\u03be<sub>2</sub>"
    assert plain("mu_dot_ref") == "\u03bc\u0307_ref"
    assert "\x01" not in pretty("a_dot_b_dot") and "_dot" not in pretty("mu_dot")


def test_every_figure_axis_is_labelled():
    from pvs_verify.model.experiments import experiment
    from pvs_verify.outputs.plots import inequality_figure, run_figures
    from pvs_verify.numeric.simulation import simulate

    r = simulate(experiment(1).with_(duration=5.0))
    for name, fig in run_figures(r).items():
        for ax in fig.axes:
            assert ax.get_ylabel(), name
        assert fig.axes[-1].get_xlabel(), name
    t = [0.0, 1.0, 2.0]
    fig = inequality_figure(t, [1.0, 10.0, 1e5], [2.0, 20.0, 2e5], "wide")
    assert fig.axes[0].get_yscale() == "log" and "log scale" in fig.axes[0].get_ylabel()


def _small_steps():
    from pvs_verify.model.experiments import experiment

    s = experiment(2).with_(duration=6.0, controller={"variant": "printed"})
    return [("symbolic", "vision.J"), ("symbolic", "kinematic.v_printed"), ("check", s),
            ("figures", s), ("sides", ("ineq.43", "printed"))]


def _without_provenance(html_text):
    return re.sub(r'<p class="provenance">.*?</p>', "", html_text, flags=re.S)


@pytest.mark.slow
def test_an_interrupted_report_keeps_its_steps_and_resumes_to_the_same_report(tmp_path,
                                                                              monkeypatch):
    from pvs_verify.numeric import checker
    from pvs_verify.studies import report as report_module
    from pvs_verify.studies.report import make_report
    from pvs_verify.runtime.journal import JournalError, JournalExists
    from pvs_verify.runtime import stopping

    monkeypatch.setattr(report_module, "report_steps", _small_steps)
    whole_path, whole = make_report(str(tmp_path / "whole"))
    real = checker.check_scenario

    def stop_before(*args, **kwargs):
        stopping.request_stop()                # as SIGTERM does: the running step is not kept
        raise KeyboardInterrupt

    monkeypatch.setattr(checker, "check_scenario", stop_before)
    out = tmp_path / "stopped"
    with pytest.raises(stopping.Stopped) as info:
        make_report(str(out))
    assert (info.value.done, info.value.unit) == (2, "report steps")
    lines = (out / "work" / "journal.jsonl").read_text().splitlines()
    assert len(lines) == 1 + 2             # the metadata and the two symbolic steps
    assert not (out / "report.html").exists()
    with pytest.raises(stopping.Stopped):   # still stopping: nothing more is done
        make_report(str(out), resume=True)
    stopping.clear_stop()
    monkeypatch.setattr(checker, "check_scenario", real)
    ran = []
    path, resumed = make_report(str(out), resume=True,
                                progress=lambda i, n, label: ran.append(label))
    assert ran == ["check exp2/printed", "figures exp2/printed",
                   "sides ineq.43/printed"]                      # only what was not kept
    assert '<img alt="Both sides of (43)' in open(path).read()   # (43) fails at t = 0.07 s
    assert [v.to_dict() for v in resumed] == [v.to_dict() for v in whole]
    assert _without_provenance(open(path).read()) == _without_provenance(open(whole_path).read())
    # A journal of other work is refused; without resume the finished work is not discarded
    # either; once it is removed (what --overwrite does), the work starts anew.
    monkeypatch.setattr(report_module, "report_steps", lambda: _small_steps()[:2])
    with pytest.raises(JournalError, match="other work than this report"):
        make_report(str(out), resume=True)
    with pytest.raises(JournalExists):
        make_report(str(out))
    (out / "work" / "journal.jsonl").unlink()
    assert len(make_report(str(out))[1]) == 2


@pytest.mark.slow
def test_sigterm_stops_the_report_with_exit_130_and_resume_finishes_it(tmp_path):
    import subprocess
    import sys

    from conftest import sigterm_after

    out = tmp_path / "r"
    cmd = [sys.executable, "-m", "pvs_verify.cli", "report", "--out", str(out)]
    journal = out / "work" / "journal.jsonl"
    code, err = sigterm_after(cmd, journal, 5)
    assert code == 130, err
    assert "--resume" in err and err.count("\n") == 1
    kept = len(journal.read_text().splitlines())
    assert kept >= 5 and not (out / "report.html").exists()
    done = subprocess.run([*cmd, "--resume"], capture_output=True, text=True, timeout=300)
    assert done.returncode == 3, done.stderr          # the default run's verdicts
    assert done.stdout == f"{out / 'report.html'}\n"
    from pvs_verify.studies.report import report_steps

    assert len(journal.read_text().splitlines()) == 1 + len(report_steps())


def test_figures_flag_command_peaks_and_draw_the_desired_posture():
    """The printed controller's omega_r peak above the robot's 5.236 rad/s is flagged (in words
    and on the figure), the proof's commands are not; the desired posture is (6) inverted at
    the goal features; every caption says what to look at."""
    import sympy as sp

    from derivations import symbols as sy
    from derivations.vision import features_from_projection
    from pvs_verify.model.experiments import experiment
    from pvs_verify.outputs.plots import (FIGURES, caption, command_peaks, desired_posture,
                                          run_figures)
    from pvs_verify.numeric.simulation import simulate

    printed = simulate(experiment(1).with_(controller={"variant": "printed"}, duration=3.0))
    proof = simulate(experiment(1).with_(duration=3.0))
    (peak,) = command_peaks(printed)
    assert peak.startswith("|\u03c9_r (30)| peaks at 14.7 rad/s") and "5.236 rad/s" in peak
    assert command_peaks(proof) == []
    assert "peaks at 14.7 rad/s" in caption("commands", printed)
    assert "Every command stays within the limits" in caption("commands", proof)
    marks = [line for line in run_figures(printed)["commands"].axes[1].get_lines()
             if line.get_label().startswith("peak 14.7 rad/s")]
    assert len(marks) == 1
    assert not [line for ax in run_figures(proof)["commands"].axes for line in ax.get_lines()
                if line.get_label().startswith("peak")]
    s = proof.scenario
    d_d, phi_d = desired_posture(s)
    xi = features_from_projection().subs({sy.d: d_d, sy.phi: phi_d, sy.f: s.camera.f,
                                         sy.D: s.camera.D})
    assert [float(sp.N(x)) for x in xi] == pytest.approx(list(s.controller.xi_d), rel=1e-12)
    posture = run_figures(proof)["relative_posture"]
    assert any(abs(line.get_ydata()[0] - d_d) < 1e-12 for line in posture.axes[0].get_lines())
    for kind in FIGURES:
        assert "Look at" in caption(kind, proof) or "look at" in caption(kind, proof)
    with pytest.raises(ValueError, match="unknown figure"):
        caption("nothing", proof)


def test_sides_figure_marks_the_violation_and_its_worst_point():
    from pvs_verify.outputs.plots import sides_figure

    t = np.linspace(0.0, 4.0, 5)
    failing = sides_figure(t, [0.0, 1.0, 3.0, 1.0, 0.0], [1.0, 1.5, 2.0, 2.0, 2.0], "f", 2.0)
    ax = failing.axes[0]
    assert [c.get_label() for c in ax.collections] == ["violated (left > right)"]
    (note,) = ax.texts
    assert "right \u2212 left = -1 = -0.5 V(0)" in note.get_text() and "T = 2.00 s" in note.get_text()
    holding = sides_figure(t, [0.0] * 5, [1.0] * 5, "h", 2.0)
    assert holding.axes[0].collections == [] or not any(
        c.get_label().startswith("violated") for c in holding.axes[0].collections)


# -- the default run's report, built once for the tests below ---------------------------------

class Page(html.parser.HTMLParser):
    """A page's opening table, its visible text (outside <code>, <pre>, <style>), the contents
    of its <code> elements, its download links and its sections by id."""

    def __init__(self, text):
        super().__init__()
        self.visible, self.codes, self.links, self.rows = [], [], [], []
        self._skip, self._code, self._row, self._in_table = 0, None, None, False
        self.feed(text)
        self.text = " ".join(self.visible)

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if tag in ("code", "pre", "style", "title"):
            self._skip += 1
            if tag == "code":
                self._code = []
        if tag == "table" and attrs.get("id") == "what-holds":
            self._in_table = True
        if self._in_table and tag == "tr":
            self._row = {"class": attrs.get("class", ""), "cells": [], "claims": attrs.get(
                "data-claims", "")}
        if self._row is not None and tag == "td":
            self._row["cells"].append("")
        if tag == "a" and "download" in attrs:
            self.links.append(attrs)

    def handle_endtag(self, tag):
        if tag in ("code", "pre", "style", "title"):
            self._skip -= 1
            if tag == "code" and self._code is not None:
                self.codes.append("".join(self._code))
                self._code = None
        if tag == "table":
            self._in_table = False
        if tag == "tr" and self._row is not None:
            if self._row["cells"]:
                self.rows.append(self._row)
            self._row = None

    def handle_data(self, data):
        if self._code is not None:
            self._code.append(data)
        if self._skip:
            return
        self.visible.append(data)
        if self._row is not None and self._row["cells"]:
            self._row["cells"][-1] += data


def plain_maths(text):
    """The plain-text maths tokens (``*``, ``->``, ``Abs(``, ``oo``, ``V0`` ...) in the visible
    text of a page."""
    from pvs_verify.outputs.typeset import PLAIN_MATHS

    visible = Page(text).text
    return sorted({m.group(0) for pattern in PLAIN_MATHS for m in re.finditer(pattern, visible)})


def misattributed(text, verdicts):
    """Rows of the opening table whose status is not the most severe status of the verdicts
    of the claims the row names, for the controller the row is about ("proof's": the proof's
    controller and the model; a page without that column: the paper's statements, which are
    about the proof's controller)."""
    severity = ("fail", "error", "inconclusive", "conditional", "pass")
    page, bad = Page(text), []
    for row in page.rows:
        cells = [c.strip() for c in row["cells"]]
        claims = row["claims"].split() or [cells[0]]
        who = cells[1] if row["claims"] else "proof's"
        controller = {"proof's": "proof", "any": None}.get(who, who)
        shown = next(s for s in severity if s in row["class"])
        mine = [v.status for v in verdicts if v.id in claims and (
            (v.kind == "numeric" and v.variant == controller)
            or (v.kind == "symbolic" and (controller != "printed") == (v.id != "kinematic.v_printed")))]
        if mine and shown != next(s for s in severity if s in mine):
            bad.append((cells[0], shown, next(s for s in severity if s in mine)))
    return bad


@pytest.fixture(scope="module")
def default_report(tmp_path_factory):
    """The default run's report with a sweep of the proof's controller (its worst case of
    ineq.54 a real scenario file of the sweep's draw), built once."""
    from pvs_verify.studies.report import make_report
    from pvs_verify.model.scenario import Scenario, to_toml
    from pvs_verify.studies.sweep import random_scenario

    sweep_dir = tmp_path_factory.mktemp("sweep")
    worst = random_scenario(Scenario(), 7, 3)
    (sweep_dir / "worst_ineq.54.toml").write_text(to_toml(worst))
    row = {"pass": 9955, "conditional": 0, "fail": 44, "inconclusive": 1, "error": 0,
           "worst_margin": -4.2e4, "worst_error_bound": 7.3e-6, "worst_status": "fail",
           "certified": {"confirmed": 21, "checked": 21, "fails": 44}}
    (sweep_dir / "sweep.json").write_text(json.dumps({
        "n": 10000, "seed": 7, "variant": "proof", "errors": [],
        "command": "pvs-verify sweep --n 10000 --seed 7 --variant proof --out sweep/",
        "claims": [{"id": "ineq.54", **row, "worst_scenario": "sweep/worst_ineq.54.toml"}]}))
    out = tmp_path_factory.mktemp("default-report")
    path, verdicts = make_report(str(out), str(sweep_dir))
    return open(path, encoding="utf-8").read(), verdicts, path, worst


@pytest.mark.slow
def test_the_first_table_says_what_holds_per_topic_and_controller(default_report):
    text, verdicts, _, _ = default_report
    page = Page(text)
    assert 6 <= len(page.rows) <= 10
    assert text.index('id="what-holds"') < text.index("<h2")      # before any other section
    for row in page.rows:
        status = next(s for s in ("pass", "conditional", "fail", "inconclusive", "error")
                      if s in row["class"])
        assert status in row["cells"][2] and ICONS[status] in row["cells"][2]  # word and mark
    assert misattributed(text, verdicts) == []
    (printed,) = [r for r in page.rows if r["cells"][1].strip() == "printed"]
    assert "fail" in printed["class"]
    assert "which the proof does not cover" in printed["cells"][3]
    (eq53,) = [r for r in page.rows if r["cells"][0].strip() == "robustness bound (53)"]
    assert "fail" not in eq53["class"]           # the printed controller's fails are not (53)'s


def test_the_mixing_check_fails_on_a_page_that_mixes_the_controllers(default_report):
    """misattributed() catches what the earlier report did: a row of a corrected statement
    showing fail because of the printed controller's runs."""
    _, verdicts, _, _ = default_report
    from pvs_verify.studies.report import claim_summaries

    rows = "".join(f'<tr class="v-{c["status"]}"><td>{c["id"]}</td><td>{c["ref"]}</td>'
                   f'<td>{c["status"]}</td></tr>' for c in claim_summaries(verdicts))
    old = f'<table id="what-holds"><tr><th>claim</th></tr>{rows}</table>'
    assert ("ineq.53.corrected", "fail", "inconclusive") in misattributed(old, verdicts)


def test_the_claims_are_grouped_by_controller_with_the_premise_said_once(default_report):
    text, verdicts, _, _ = default_report
    proof = text[text.index('id="group-proof"'):text.index('id="group-printed"')]
    printed = text[text.index('id="group-printed"'):text.index("Figures of the runs")]
    assert "/printed" not in proof and "printed.toml" not in proof
    assert printed.count('class="premise"') == 1 and text.count('class="premise"') == 1
    assert "so the identity behind (22) does not hold" in printed
    for claim in ("ineq.22", "ineq.26", "ineq.43", "ineq.53", "ineq.53.corrected"):
        section = printed[printed.index(f'id="claim-{claim}-printed"'):]
        section = section[:section.index("</section>")]
        assert "a consequence of (56)" in section, claim


def test_the_controllers_and_experiments_are_defined_on_the_page(default_report):
    from derivations.controller_choices import Variant
    from pvs_verify.model.experiments import EXPERIMENTS
    from pvs_verify.studies.report import pretty

    text = default_report[0]
    definitions = text[text.index('id="definitions"'):text.index("How to read a verdict")]
    for v in Variant:
        assert f"<b>{v.value}</b>" in definitions and pretty(v.description) in definitions
    for s in EXPERIMENTS.values():
        x, y = s.target.position
        assert f"at ({x:g}, {y:g}) m" in definitions and f"{s.duration:g} s" in definitions
    assert "target velocity alpha-beta" in definitions


def test_the_reading_guide_is_on_the_page(default_report):
    from pvs_verify.outputs.verdict_guide import guide_html

    assert guide_html() in default_report[0]


def _downloads(text):
    out = {}
    for a in Page(text).links:
        assert a["href"].startswith("data:application/toml;base64,")
        out[a["download"]] = base64.b64decode(a["href"].split(",", 1)[1]).decode()
    return out


@pytest.mark.slow
def test_a_counterexample_reproduces_from_the_page(default_report, tmp_path):
    """The command shown beside a fail, run on the scenario file embedded in the page, gives
    the same status and margin."""
    import shlex
    import sys

    text, verdicts, _, _ = default_report
    (v,) = [v for v in verdicts if (v.id, v.scenario, v.variant) == ("ineq.22", "exp2", "printed")]
    command = next(c for c in Page(text).codes if "--id ineq.22" in c and "exp2-printed" in c)
    words = shlex.split(command)
    name = words[words.index("--scenario") + 1]
    (tmp_path / name).write_text(_downloads(text)[name])
    assert words[:2] == ["pvs-verify", "check"]
    proc = subprocess.run([sys.executable, "-m", "pvs_verify.cli", *words[1:], "--format",
                           "json"], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 1, proc.stderr
    (again,) = json.loads(proc.stdout)["checks"]
    assert again["status"] == v.status == "fail"
    assert again["margin"] == pytest.approx(v.margin, rel=1e-9)


def test_every_fail_has_its_scenario_file_and_command(default_report):
    text, verdicts, _, _ = default_report
    files, codes = _downloads(text), Page(text).codes
    for v in verdicts:
        if v.kind == "numeric" and v.status == "fail":
            name = f"{v.scenario}-{v.variant}.toml"
            assert name in files
            assert f"pvs-verify check --scenario {name} --variant {v.variant} --id {v.id}" in codes


def test_the_sweep_worst_case_shows_seed_index_gains_and_commands(default_report):
    text, _, _, worst = default_report
    sweep = text[text.index("<h2>Sweep</h2>"):]
    assert "pvs-verify sweep --n 10000 --seed 7 --variant proof --out sweep/" in sweep
    section = text[text.index('id="claim-ineq.54-proof"'):]
    section = section[:section.index("</section>")]
    assert "seed 7, index 3" in section
    assert f"Kc = [{worst.controller.Kc[0]:.4g}, {worst.controller.Kc[1]:.4g}]" in section
    assert f"k<sub>1</sub> = {worst.controller.gains['k1']:.4g}" in section
    assert "pvs-verify check --scenario worst_ineq.54.toml --variant proof --id ineq.54" in section
    from pvs_verify.model.scenario import to_toml

    assert _downloads(text)["worst_ineq.54.toml"] == to_toml(worst)
    assert "fail on 44 of 10000" in section                  # the sweep's counts, k of n
    # An older sweep.json without its command still renders, and says so.
    from pvs_verify.studies.report import _sweep_section

    assert "does not record its command" in _sweep_section(
        {"n": 1, "seed": 0, "variant": "proof", "claims": [], "errors": []})


def test_symbolic_and_numeric_verdicts_that_differ_are_reconciled(default_report):
    text = default_report[0]
    section = text[text.index('id="claim-ineq.54-proof"'):]
    section = section[:section.index("</section>")]
    assert 'class="reconcile"' in section and "robustness.eq54 says fail" in section
    assert "can still hold on particular trajectories and fail on others" in section


def test_each_failing_inequality_has_its_sides_figure_and_margins_in_V0(default_report):
    from pvs_verify.model.numeric_claims import BY_ID

    text, verdicts, _, _ = default_report
    fails = {(v.id, v.variant) for v in verdicts if v.status == "fail" and v.kind == "numeric"
             and BY_ID[v.id].sides is not None}
    assert fails                                    # the printed controller's (22)-(53)
    for claim, variant in fails:
        section = text[text.index(f'id="claim-{claim}-{variant}"'):]
        section = section[:section.index("</section>")]
        assert section.count('<img alt="Both sides of') == 1, claim
        assert "V(0)</td>" in section or " V(0)<" in section
        assert "Units:" in section
    for claim in ("ineq.53", "ineq.54"):           # printed (53), (54) add unlike terms
        start = text.index(f'id="claim-{claim}-proof"')
        assert "dimensionally inconsistent: printed" in text[start:start + 3000]
    assert "min margin at t = 0.00 s" not in text  # T = 0 is V(0), not a finding
    assert "the margin is only the V(0) term" in text


def test_figure_captions_say_what_to_look_at_and_flag_command_peaks(default_report):
    text = default_report[0]
    figures = text[text.index("Figures of the runs"):text.index("<h2>Sweep</h2>")]
    assert figures.count("<figcaption>") == 24 and "Look at" in figures
    assert re.search(r"peaks at 1\d\.\d+ rad/s .{0,80}times the robot's limit 5.236 rad/s",
                     figures)


def test_no_plain_text_maths_in_the_visible_text(default_report):
    text = default_report[0]
    assert plain_maths(text) == []
    for code in Page(text).codes:                  # <code> holds commands and file names only
        assert code.startswith("pvs-verify ") or re.fullmatch(r"[\w./ -]+", code), code
    assert "math { font-family: 'STIX Two Math'" in text


def test_the_plain_maths_check_finds_each_token():
    bad = ("<p>a * b, x -> 0, y != 1, Abs(x), Interval(2, oo), mu_ref, V0, Nw, grad V_line</p>"
           "<code>pvs-verify check --id a*b</code>")
    assert plain_maths(bad) == sorted(
        {"*", "->", "!=", "Abs(", "Interval", "oo", "_ref", "V0", "Nw", "grad"})
    assert plain_maths(render_html([Verdict(
        id="robustness.eq53", paper_ref="(53)", kind="symbolic", status="conditional",
        summary="mu = mu_ref -> 0, Abs(x) != oo",
        detail={"derived": "||v||^2 <= Nw/epsilon**2 + 2*V0/epsilon",
                "condition": "eps in Interval(2, oo); 2*V0"})], [])) == []


@pytest.mark.slow
def test_report_layout_in_a_browser(default_report, chromium, stix_math, tmp_path):
    """At 1400 x 900 px the first table ends above the fold; at 800 px nothing is wider than
    the page or its box; a matrix's brackets stretch (a math font named and installed).
    Screenshots at both widths go to $PVS_VERIFY_ARTEFACTS (default this test's folder)."""
    import os
    from pathlib import Path

    from browser import measure, screenshot

    _, _, path, _ = default_report
    wide = measure(chromium, path, tmp_path, 1400, 900)
    assert wide["firstBottom"] <= 900, wide
    narrow = measure(chromium, path, tmp_path, 800, 900)
    assert narrow["scrollWidth"] <= narrow["clientWidth"], narrow
    assert narrow["overflowing"] == [], narrow["overflowing"]
    assert narrow["bracket"] >= 1.5 * narrow["lineHeight"], narrow
    folder = Path(os.environ.get("PVS_VERIFY_ARTEFACTS") or tmp_path)
    folder.mkdir(parents=True, exist_ok=True)
    for width, height in ((800, 3000), (1400, 900)):
        shot = screenshot(chromium, path, folder / f"report_{width}.png", width, height)
        print(f"screenshot: {shot}")
    print(f"page height at 800 px: {narrow['height']} px, words in collapsed blocks: "
          f"{narrow['collapsedWords']}, first table bottom at 1400x900: {wide['firstBottom']:.0f}"
          f" px, weight {os.path.getsize(path)} bytes")


def test_the_layout_measurements_fail_on_a_bad_page(chromium, tmp_path):
    """The browser measurements of the layout test report what they guard: a first table
    below the fold, a table wider than its box, a bracket that does not stretch."""
    from browser import measure

    matrix = ("<math display='block'><mrow><mo stretchy='false'>[</mo><mtable><mtr><mtd><mn>1"
              "</mn></mtd><mtd><mn>2</mn></mtd></mtr><mtr><mtd><mn>3</mn></mtd><mtd><mn>4</mn>"
              "</mtd></mtr></mtable><mo stretchy='false'>]</mo></mrow></math>")
    page = tmp_path / "bad.html"
    page.write_text("<!DOCTYPE html><html><body style='line-height:1.4'>"
                    "<div style='height:1200px'></div><table id='what-holds'><tr><td>x</td></tr>"
                    "</table><div style='width:300px;overflow:auto' class='scroll'><table "
                    "style='width:900px'><tr><td>wide</td></tr></table></div>"
                    f"{matrix}</body></html>", encoding="utf-8")
    found = measure(chromium, page, tmp_path, 800, 900)
    assert found["firstBottom"] > 900
    assert found["overflowing"], found
    assert found["bracket"] < 1.5 * found["lineHeight"], found
