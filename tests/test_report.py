"""The HTML report: every verdict and figure present, formulas as MathML; a real browser too."""

import html.parser
import io
import json
import re
import subprocess

import numpy as np
import pytest

from pvs_verify.report import formula_mathml, render_html, write_report
from pvs_verify.verdict import Verdict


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
    from pvs_verify.derivations.checks import run_all
    from pvs_verify.experiments import experiment
    from pvs_verify.passivity import check_scenario
    from pvs_verify.simulation import simulate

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
    assert formula_mathml("||v||^2 <= Nw") is None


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


@pytest.mark.parametrize("width", [800, 1400])
def test_report_screenshots_at_two_widths(report, chromium, width, tmp_path):
    """Rendered by a real browser at 800 and 1400 px (the screenshots are kept in the test's
    folder for a person to look at)."""
    import struct

    _, path = report
    shot = tmp_path / f"report_{width}.png"
    proc = subprocess.run([chromium, "--headless", "--no-sandbox", "--disable-gpu",
                           "--hide-scrollbars", "--no-first-run", f"--window-size={width},1800",
                           f"--screenshot={shot}", f"file://{path}"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and shot.exists(), proc.stderr[-2000:]
    head = shot.read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n"
    assert struct.unpack(">II", head[16:24]) == (width, 1800)


def test_report_reads_as_a_document(report):
    """Opening summary generated from the verdicts, claims with their verdicts, collapsible
    details, rendered math (no "varphi", no raw Abs( in the summary), provenance, viewport."""
    verdicts, path = report
    text = open(path, encoding="utf-8").read()
    opening = text[text.index('<table id="summary">'):text.index("<h2>Claims</h2>")]
    for v in verdicts:
        assert f'href="#claim-{v.id}"' in opening and f'<section id="claim-{v.id}">' in text
    assert "corrected statement" in opening and "Abs(" not in opening
    assert "varphi" not in text and "\u03c6" in text
    assert text.count("<details>") >= len(verdicts)
    assert '<meta name="viewport"' in text and ".scroll" in text
    for word in ("pvs-verify 0.1.0", "python", "sympy", "casadi", "numpy", "UTC"):
        assert word in text[:text.index("<h2>")]
    assert "-1.000e-04" in text                        # the sweep's worst margin, formatted


def test_report_claim_summary_counts_the_runs():
    from pvs_verify.report import claim_summaries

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
    from pvs_verify.report import pretty

    assert pretty("||xi~||_2T^2 <= V(0) / eps") == \
        "\u2016\u03be\u0303\u2016<sub>2T</sub><sup>2</sup> \u2264 V(0) / \u03b5"
    assert pretty("a < b & c") == "a &lt; b &amp; c"


def test_every_figure_axis_is_labelled():
    from pvs_verify.experiments import experiment
    from pvs_verify.plots import inequality_figure, run_figures
    from pvs_verify.simulation import simulate

    r = simulate(experiment(1).with_(duration=5.0))
    for name, fig in run_figures(r).items():
        for ax in fig.axes:
            assert ax.get_ylabel(), name
        assert fig.axes[-1].get_xlabel(), name
    t = [0.0, 1.0, 2.0]
    fig = inequality_figure(t, [1.0, 10.0, 1e5], [2.0, 20.0, 2e5], "wide")
    assert fig.axes[0].get_yscale() == "log" and "log scale" in fig.axes[0].get_ylabel()


def _small_steps():
    from pvs_verify.experiments import experiment

    s = experiment(2).with_(duration=6.0)
    return [("symbolic", "vision.J"), ("symbolic", "kinematic.v_printed"), ("check", s),
            ("figures", s)]


def _without_provenance(html_text):
    return re.sub(r'<p class="provenance">.*?</p>', "", html_text, flags=re.S)


def test_an_interrupted_report_keeps_its_steps_and_resumes_to_the_same_report(tmp_path,
                                                                              monkeypatch):
    from pvs_verify import passivity, report as report_module
    from pvs_verify.report import make_report
    from pvs_verify.journal import JournalError, JournalExists
    from pvs_verify.sweep import SweepInterrupted, stopping

    monkeypatch.setattr(report_module, "report_steps", _small_steps)
    whole_path, whole = make_report(str(tmp_path / "whole"))
    real = passivity.check_scenario

    def stop_before(*args, **kwargs):
        stopping.set()                    # as SIGTERM does: the running step is not kept
        raise KeyboardInterrupt

    monkeypatch.setattr(passivity, "check_scenario", stop_before)
    out = tmp_path / "stopped"
    with pytest.raises(KeyboardInterrupt):
        make_report(str(out))
    lines = (out / "work" / "journal.jsonl").read_text().splitlines()
    assert len(lines) == 1 + 2             # the metadata and the two symbolic steps
    assert not (out / "report.html").exists()
    with pytest.raises(SweepInterrupted):   # still stopping: nothing more is done
        make_report(str(out), resume=True)
    stopping.clear()
    monkeypatch.setattr(passivity, "check_scenario", real)
    ran = []
    path, resumed = make_report(str(out), resume=True,
                                progress=lambda i, n, label: ran.append(label))
    assert ran == ["check exp2/proof", "figures exp2/proof"]    # only what was not kept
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
    from pvs_verify.report import report_steps

    assert len(journal.read_text().splitlines()) == 1 + len(report_steps())


def test_figures_flag_command_peaks_and_draw_the_desired_posture():
    """The printed controller's omega_r peak above the robot's 5.236 rad/s is flagged (in words
    and on the figure), the proof's commands are not; the desired posture is (6) inverted at
    the goal features; every caption says what to look at."""
    import sympy as sp

    from pvs_verify.derivations import symbols as sy
    from pvs_verify.derivations.vision import features_from_projection
    from pvs_verify.experiments import experiment
    from pvs_verify.plots import FIGURES, caption, command_peaks, desired_posture, run_figures
    from pvs_verify.simulation import simulate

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
    from pvs_verify.plots import sides_figure

    t = np.linspace(0.0, 4.0, 5)
    failing = sides_figure(t, [0.0, 1.0, 3.0, 1.0, 0.0], [1.0, 1.5, 2.0, 2.0, 2.0], "f", 2.0)
    ax = failing.axes[0]
    assert [c.get_label() for c in ax.collections] == ["violated (left > right)"]
    (note,) = ax.texts
    assert "right \u2212 left = -1 = -0.5 V(0)" in note.get_text() and "T = 2.00 s" in note.get_text()
    holding = sides_figure(t, [0.0] * 5, [1.0] * 5, "h", 2.0)
    assert holding.axes[0].collections == [] or not any(
        c.get_label().startswith("violated") for c in holding.axes[0].collections)
