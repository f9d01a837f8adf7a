"""The HTML report: every verdict and figure present, formulas as MathML; a real browser too."""

import html.parser
import io
import json
import shutil
import subprocess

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


def test_report_opens_in_a_headless_browser(report):
    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    if not browser:
        pytest.skip("no chromium on this machine (Debian package chromium)")
    _, path = report
    proc = subprocess.run([browser, "--headless", "--no-sandbox", "--disable-gpu",
                           "--disable-background-networking", "--disable-component-update",
                           "--no-first-run", "--disable-sync", "--dump-dom", f"file://{path}"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert 'id="verdicts"' in proc.stdout and "kinematic.v_printed" in proc.stdout
