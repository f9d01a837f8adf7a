"""Every shell command of the README and of the docs pages (:data:`PAGES`), run as written,
page by page (one test per page, so that a parallel run spreads them), each page in order on a
fresh copy of the repository; where a page shows output, every line it shows must be a line of
the real output, and the exit code must be the one it states (``# exit N`` on the command line;
0 otherwise). The copies share the suite's venv where it is current (:func:`shared_venv`: the
pages' ``make run`` then finds it installed); a fresh venv made by the Makefile is what CI's
``make test`` on a fresh clone and ``make wheel-test`` start from.

The commands share the suite's cache folder: an entry is keyed by every file of the packages
(the copy's are the suite's) and checked against its seal, so an entry the suite built is the
one the copy would build; each entry is built from nothing at least once by the suite itself
(a new tree has new keys), and tests/test_cache_trust.py builds them in empty folders.

Conventions the pages follow (and this parser reads):
- in ```sh blocks every line is a command (``\\`` continues it); a following line that starts
  with ``#`` is output the command prints;
- in ```text blocks a line starting with ``$ `` is a command, the lines after it its output;
- the harness's marks are HTML comments outside the blocks, which a rendered page does not
  show: ``<!-- docs-test skip: COMMAND -- reason -->`` skips the command of the page written
  ``COMMAND`` (without its ``#`` comment), ``<!-- docs-test slow: COMMAND -- reason -->`` gives
  it :data:`SLOW_TIMEOUT` seconds instead of :data:`TIMEOUT`; a mark that names no command of
  its page is an error;
- output lines ``...``, lines containing ``...`` and ``wall time`` lines (speed of the machine)
  are not compared.
"""

import os
import re
import shutil
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
ACTIVATE = ". .venv/bin/activate"
#: The pages whose commands run, in this order (the README first: its ``make run`` makes the
#: ``.venv`` the others use). Every page of docs/ is listed here or in :data:`WITHOUT_COMMANDS`.
PAGES = ("README.md", "docs/getting-started.md", "docs/default-run.md",
         "docs/controller.md", "docs/repair.md", "docs/simulate.md", "docs/scenario-format.md",
         "docs/check.md", "docs/sweep.md", "docs/report.md", "docs/python-api.md",
         "docs/dependencies.md", "docs/faults.md", "docs/notebooks.md", "docs/codegen.md")
WITHOUT_COMMANDS = ("docs/index.md", "docs/verdicts.md", "docs/api.md", "docs/cli.md", "docs/changelog.md",
                    "docs/architecture.md", "docs/benchmarks.md", "docs/citation.md",
                    "docs/layout.md", "docs/conventions.md", "docs/claims/vision.md",
                    "docs/claims/kinematic.md", "docs/claims/dynamics.md",
                    "docs/claims/robustness.md")
#: Seconds a command may take; one marked slow may take :data:`SLOW_TIMEOUT`.
TIMEOUT = 240
SLOW_TIMEOUT = 900
_MARK = re.compile(r"<!-- docs-test (skip|slow): (.+?) -- (.+?) -->")


@dataclass
class Command:
    text: str
    expected: list = field(default_factory=list)
    exit_code: int = 0
    line: int = 0
    mark: str = ""          # "skip", "slow" or ""

    @property
    def skipped(self):
        return self.mark == "skip"

    @property
    def shown(self):
        """The command as a mark names it: without its ``#`` comment."""
        return self.text.split(" #")[0].strip()


def _exit_code(text):
    match = re.search(r"#\s*exit (\d+)", text)
    return int(match.group(1)) if match else 0


def marks(text):
    """{command: "skip" or "slow"} of the marks of a page."""
    return {m.group(2).strip(): m.group(1) for m in _MARK.finditer(text)}


def commands(readme_text):
    """A page's commands, in order, with the output lines it shows for each and the mark
    given to each; a mark that names no command of the page raises ValueError."""
    given = marks(readme_text)
    out, lang, pending = [], None, None
    lines = readme_text.splitlines()
    i = 0
    while i < len(lines):
        line = lines[i]
        if line.startswith("```"):
            lang = None if lang is not None else (line[3:].strip() or "text")
            pending = None
            i += 1
            continue
        if lang == "sh":
            if line.startswith("#"):
                if pending is not None:
                    pending.expected.append(line[1:].strip())
            elif line.strip():
                start = i
                while line.endswith("\\"):
                    i += 1
                    line = line[:-1] + " " + lines[i].strip()
                pending = Command(line, exit_code=_exit_code(line), line=start + 1)
                out.append(pending)
        elif lang == "text":
            if line.startswith("$ "):
                pending = Command(line[2:], exit_code=_exit_code(line), line=i + 1)
                out.append(pending)
            elif pending is not None:
                pending.expected.append(line)
        i += 1
    for cmd in out:
        cmd.mark = given.get(cmd.shown, "")
    unused = set(given) - {c.shown for c in out}
    if unused:
        raise ValueError(f"a docs-test mark names no command of the page: {sorted(unused)}")
    return out


def compared(expected):
    """The shown output lines that must appear in the real output."""
    return [e.rstrip() for e in expected
            if e.strip() and "..." not in e and not e.lstrip().startswith("wall time")]


def missing_lines(expected, actual):
    """Shown lines that the real output does not contain (as whole lines, trailing blanks
    ignored)."""
    have = {a.rstrip() for a in actual.splitlines()}
    return [e for e in compared(expected) if e not in have]


def test_parser_reads_commands_outputs_exit_codes_and_marks():
    text = ("<!-- docs-test skip: make test -- recursive -->\n"
            "<!-- docs-test slow: tool two -- long -->\n\n"
            "```sh\nmake run\nmake test   # the suite\n```\n"
            "```text\n$ tool --x \\\n$ tool two      # exit 3\nline a\n...\nwall time 1 s\n```\n"
            "```sh\ngcc a.c \\\n    -o a\nhead -1 f\n# first line\n```\n")
    cmds = commands(text)
    assert [c.shown for c in cmds] == [
        "make run", "make test", "tool --x \\", "tool two", "gcc a.c  -o a", "head -1 f"]
    assert [c.mark for c in cmds] == ["", "skip", "", "slow", "", ""]
    assert cmds[3].exit_code == 3 and compared(cmds[3].expected) == ["line a"]
    assert cmds[5].expected == ["first line"]


def test_a_mark_that_names_no_command_is_an_error():
    with pytest.raises(ValueError, match="make tset"):
        commands("<!-- docs-test skip: make tset -- typo -->\n```sh\nmake test\n```\n")


def test_every_page_is_listed_and_no_harness_note_is_shown():
    """Every Markdown page of docs/ is in PAGES or WITHOUT_COMMANDS (those have no command),
    and no shown block carries a note for the harness."""
    pages = {str(p.relative_to(ROOT)) for p in (ROOT / "docs").rglob("*.md")
             if "generated" not in p.parts and "_build" not in p.parts}
    assert pages == set(PAGES[1:]) | set(WITHOUT_COMMANDS)
    for page in WITHOUT_COMMANDS:
        assert commands((ROOT / page).read_text(encoding="utf-8")) == [], page
    for page in PAGES:
        text = (ROOT / page).read_text(encoding="utf-8")
        assert commands(text), page
        assert "README test" not in text and "docs test:" not in text, page


def test_a_wrong_shown_line_is_reported():
    assert missing_lines(["status 0: done", "x = (0.00, 0.00)"], "status 0: done\nx = (-0.00, 0.00)\n") \
        == ["x = (0.00, 0.00)"]
    assert missing_lines(["a", "wall time 9 s", "..."], "a\n") == []


def _fresh_copy(dest):
    files = subprocess.run(["git", "ls-files", "--cached", "--others", "--exclude-standard"],
                           cwd=ROOT, capture_output=True, text=True, check=True).stdout.split()
    for name in files:
        src = ROOT / name
        if src.is_file():
            (dest / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / name)


def shared_venv():
    """The suite's own venv, where the commands can run in it: made by ``make`` (its install
    stamp is there) and current (the stamp newer than ``pyproject.toml``, so that the pages'
    ``make run`` finds nothing to install and never installs into it); else None."""
    prefix = Path(sys.prefix)
    version = "%d.%d" % sys.version_info[:2]
    stamp = prefix / f".installed-{version}"
    if prefix == Path(sys.base_prefix) or not stamp.exists():
        return None
    if stamp.stat().st_mtime < (ROOT / "pyproject.toml").stat().st_mtime:
        return None
    return prefix


def run_page(page, repo, env, activated):
    """Run the commands of ``page`` in ``repo`` in order; the failures, each with its place."""
    failures = []
    for cmd in commands((repo / page).read_text(encoding="utf-8")):
        if cmd.skipped:
            continue
        if cmd.text.strip() == ACTIVATE:
            activated = True
            continue
        script = (f"{ACTIVATE} && " if activated else "") + cmd.text
        timeout = SLOW_TIMEOUT if cmd.mark == "slow" else TIMEOUT
        where = f"{page}:{cmd.line}: {cmd.text}"
        try:
            proc = subprocess.run(["bash", "-c", script], cwd=repo, env=env,
                                  capture_output=True, text=True, timeout=timeout)
        except subprocess.TimeoutExpired:
            failures.append(f"{where}\n  took more than {timeout} s"
                            + ("" if cmd.mark == "slow" else " (mark it slow, with the reason)"))
            continue
        if proc.returncode != cmd.exit_code:
            failures.append(f"{where}\n  exit {proc.returncode}, the page says {cmd.exit_code}\n"
                            f"  stderr: {proc.stderr.strip()[-500:]}")
        missing = missing_lines(cmd.expected, proc.stdout + proc.stderr)
        if missing:
            failures.append(f"{where}\n  shown but not printed:\n    " + "\n    ".join(missing)
                            + "\n  printed:\n    " + "\n    ".join(
                                (proc.stdout + proc.stderr).splitlines()[:60]))
    return failures


@pytest.mark.skipif(shutil.which("make") is None or shutil.which("git") is None,
                    reason="needs make and git")
@pytest.mark.slow
@pytest.mark.parametrize("page", PAGES)
def test_every_shown_command_works_as_written(page, tmp_path):
    """A page's commands, in order, on a fresh copy of the repository, as a reader runs them:
    the README and getting started from the start (their ``make run`` makes or finds
    ``.venv``), every other page after getting started, so with ``.venv`` activated. The
    copies share the suite's venv where it is current (:func:`shared_venv`); elsewhere each
    copy's ``make run`` or ``make install`` makes its own."""
    repo = tmp_path / "repo"
    repo.mkdir()
    _fresh_copy(repo)
    env = {k: v for k, v in os.environ.items() if not k.startswith(("VIRTUAL_ENV", "PYTHONPATH"))}
    # The interpreter the suite runs on is the one a fresh .venv is made from.
    from pvs_verify.runtime import cache

    env.update(PVS_VERIFY_CACHE=str(cache.root()),
               PYTHON=str(Path(sys.base_prefix) / "bin" / "python3"),
               PATH=os.pathsep.join(p for p in env.get("PATH", "").split(os.pathsep)
                                    if ".venv" not in p))
    venv = shared_venv()
    if venv is not None:
        (repo / ".venv").symlink_to(venv, target_is_directory=True)
    from_start = page in ("README.md", "docs/getting-started.md")
    if not from_start and venv is None:
        subprocess.run(["make", "install"], cwd=repo, env=env, check=True,
                       capture_output=True, timeout=SLOW_TIMEOUT)
    failures = run_page(page, repo, env, activated=not from_start)
    assert not failures, "\n\n".join(failures)


def test_the_shared_venv_is_refused_where_make_would_install_into_it(tmp_path, monkeypatch):
    """A venv without the install stamp, or with one older than pyproject.toml, is not shared
    (the pages' ``make run`` would install the copy into it)."""
    prefix = tmp_path / "venv"
    prefix.mkdir()
    monkeypatch.setattr(sys, "prefix", str(prefix))
    monkeypatch.setattr(sys, "base_prefix", str(tmp_path / "base"))
    assert shared_venv() is None                               # no stamp
    stamp = prefix / (".installed-%d.%d" % sys.version_info[:2])
    stamp.touch()
    os.utime(stamp, (0, 0))
    assert shared_venv() is None                               # older than pyproject.toml
    os.utime(stamp, None)
    assert shared_venv() == prefix


def test_the_api_example_shown_is_the_file_that_runs():
    """The Python API page shows examples/api.py verbatim (its output is checked with the
    commands)."""
    example = (ROOT / "examples" / "api.py").read_text(encoding="utf-8")
    page = (ROOT / "docs" / "python-api.md").read_text(encoding="utf-8")
    assert "```python\n" + example + "```" in page



# What a reader sees: the generated tables typeset, and no ASCII maths on a built page.

def _ext(name):
    sys.path.insert(0, str(ROOT / "docs" / "_ext"))
    import importlib

    return importlib.import_module(name)


def test_the_visible_text_check_flags_ascii_maths_in_prose_only():
    check = _ext("visible_maths")
    wrong = "<html><body><article><p>so V_dot = xi~^T K xi~_dot holds</p></article></body></html>"
    found = check.hits(wrong)
    assert {kind for kind, _ in found} == {"tilde", "time derivative", "exponent"}
    assert all("xi~" in text or "V_dot" in text for _, text in found)
    right = ("<html><head><title>xi~^T K</title><script>var a = b <= c;</script></head><body>"
             "<p>so <code>xi~^T K</code> and <span class=\"math notranslate nohighlight\">"
             "\\(\\tilde\\xi^T K \\dot{\\tilde\\xi}\\)</span> and</p>"
             "<div class=\"math notranslate nohighlight\">\\[\\|w\\|_{2T} \\le \\gamma\\]</div>"
             "<pre>|v_1| <= 0.00455</pre><dl class=\"py function\"><dt class=\"sig\">"
             "<span class=\"sig-param\">xi_d</span></dt></dl>"
             "<p>\u03be\u0303<sup>T</sup> K, the alpha-beta-gamma trackers, "
             "<code>robustness.gamma</code>, robustness.gamma, 1.28 % at d = 0.63 m</p>"
             "</body></html>")
    assert check.hits(right) == []


@pytest.mark.parametrize("text, kind", [
    ("xi_tilde", "tilde"), ("mu~", "tilde"), ("x_dot_Tmc", "time derivative"),
    ("V_dot", "time derivative"),
    ("d(mu_ref)/dt", "time derivative"), ("J^-1 J_T", "exponent"), ("a <= b", "relation"),
    ("a >= b", "relation"), ("w -> xi", "relation"), ("||w||", "norm"),
    ("Nw/epsilon**2", "sympy text"), ("Abs(x)", "sympy text"), ("lambda_min(M)", "Greek"),
    ("the L2 gain gamma", "Greek"), ("omega", "Greek"), ("d eta1", "Greek"), ("v_T", "ASCII subscript"),
    ("l_omega", "ASCII subscript"), ("x_m", "ASCII subscript")])
def test_each_ascii_maths_token_is_found(text, kind):
    check = _ext("visible_maths")
    import html

    kinds = {k for k, _ in check.hits(f"<p>a {html.escape(text)} b</p>")}
    assert any(k.startswith(kind) for k in kinds), (text, kinds)


def test_the_check_reads_every_page_of_a_built_site(tmp_path):
    check = _ext("visible_maths")
    (tmp_path / "claims").mkdir()
    (tmp_path / "claims" / "kinematic.html").write_text(
        "<p>the identity xi~^T K xi~_dot = v_xi^T w</p>", encoding="utf-8")
    (tmp_path / "index.html").write_text("<p>no maths</p>", encoding="utf-8")
    (tmp_path / "cli.html").write_text("<p>J^T K xi~ (the parser's help)</p>", encoding="utf-8")
    found = check.site_hits(tmp_path)
    assert list(found) == ["claims/kinematic.html"]
    assert any("xi~^T K" in text for _, text in found["claims/kinematic.html"])


def test_a_built_page_with_ascii_maths_fails_the_build(tmp_path):
    """The check as the build runs it: a page with ASCII maths in a paragraph is a warning
    naming the page and the text, so -W fails; the same maths as code or as dollar maths
    passes."""
    pytest.importorskip("sphinx")
    pytest.importorskip("myst_parser")
    src = tmp_path / "src"
    src.mkdir()
    (src / "conf.py").write_text(
        f"import sys\nsys.path.insert(0, {str(ROOT / 'docs' / '_ext')!r})\n"
        "extensions = ['myst_parser', 'sphinx.ext.mathjax', 'visible_maths']\n"
        "myst_enable_extensions = ['dollarmath']\n", encoding="utf-8")
    (src / "index.md").write_text("# t\n\n```{toctree}\npage\n```\n", encoding="utf-8")

    def build(text):
        (src / "page.md").write_text("# p\n\n" + text + "\n", encoding="utf-8")
        out = tmp_path / "out"
        shutil.rmtree(out, ignore_errors=True)
        return subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q",
                               "-b", "html", str(src), str(out)],
                              capture_output=True, text=True)

    wrong = build("so xi~^T K holds.")
    assert wrong.returncode != 0
    assert "page.html: ASCII maths" in wrong.stderr and "xi~^T K" in wrong.stderr
    right = build("so `xi~^T K`, that is $\\tilde\\xi^T K$, holds.")
    assert right.returncode == 0, right.stderr


def test_the_claims_tables_are_typeset_and_safe_in_a_cell():
    docs = _ext("pvs_docs")
    assert docs.typeset_cell("|v_1| <= 0.00455, a*b $x$ `c`") == \
        "\\|v<sub>1</sub>\\| \u2264 0.00455, a\u2009b \\$x\\$ \\`c\\`"
    from types import SimpleNamespace

    from derivations.verdict import Verdict

    v = Verdict(id="kinematic.storage", paper_ref="(19), (55)", kind="symbolic",
                status="fail", summary="V_dot = xi~^T K xi~_dot fails",
                detail={"corrected": "K11 = K11(xi_tilde_1) | 2"})
    claim = SimpleNamespace(id="ineq.53", ref="(53)", symbolic="kinematic.x",
                            statement="||v_xi||_2T^2 <= ||w||_2T^2 / eps^2 + V(0)")
    page = docs.claims_page("kinematic", [v], [claim], [])
    assert "V\u0307 = \u03be\u0303<sup>T</sup> K \u03be\u0303\u0307 fails" in page
    assert "K<sub>11</sub> = K<sub>11</sub>(\u03be\u0303<sub>1</sub>) \\| 2" in page
    assert "\u2016\u03bd<sub>\u03be</sub>\u2016<sub>2T</sub><sup>2</sup> \u2264" in page
    check = _ext("visible_maths")
    shown = page.replace("**", "")            # the status's bold, as the page shows it
    assert check.hits(f"<p>{shown}</p>") == []
    assert check.hits("<p>" + shown.replace("\u03be\u0303", "xi~") + "</p>") != []


def test_the_site_typesets_every_formula_of_a_page(tmp_path, chromium):
    """A page built with the site's MathJax settings (docs/conf.py) and its copied MathJax, in
    headless Chromium: every formula Sphinx wrote is typeset as SVG. MyST marks the page's
    section tex2jax_ignore, and MathJax 2 typeset none of them until told to process the
    elements of class "math"; the test fails on that configuration."""
    pytest.importorskip("sphinx")
    pytest.importorskip("myst_parser")
    docs = _ext("pvs_docs")
    if not (docs.MATHJAX / "MathJax.js").is_file():
        pytest.skip("needs Debian's libjs-mathjax")
    site = {}
    exec(compile((ROOT / "docs" / "conf.py").read_text(encoding="utf-8"), "conf.py", "exec"),
         {"__file__": str(ROOT / "docs" / "conf.py")}, site)

    def typeset(mathjax2_config):
        src, out = tmp_path / "src", tmp_path / "out"
        shutil.rmtree(src, ignore_errors=True)
        shutil.rmtree(out, ignore_errors=True)
        src.mkdir()
        settings = {k: site[k] for k in ("mathjax_path", "mathjax3_config",
                                         "myst_enable_extensions")}
        (src / "conf.py").write_text(
            f"import sys\nsys.path.insert(0, {str(ROOT / 'docs' / '_ext')!r})\n"
            "import pvs_docs\n"
            "extensions = ['myst_parser', 'sphinx.ext.mathjax']\n"
            + "".join(f"{k} = {v!r}\n" for k, v in settings.items())
            + f"mathjax2_config = {mathjax2_config!r}\n"
            "def setup(app):\n    app.connect('build-finished', pvs_docs.copy_mathjax)\n",
            encoding="utf-8")
        (src / "index.md").write_text(
            "# t\n\nThe storage $\\eta^T K(\\eta)\\,d\\eta$ and $|\\nu_1| \\le 0.00455$, "
            "a price of \\$5.\n\n$$\\dot V = \\tilde\\xi^T K \\dot{\\tilde\\xi}$$\n",
            encoding="utf-8")
        subprocess.run([sys.executable, "-m", "sphinx", "-q", "-b", "html", str(src), str(out)],
                       check=True, capture_output=True)
        page = out / "index.html"
        written = page.read_text(encoding="utf-8").count('class="math notranslate nohighlight"')
        dom = subprocess.run([chromium, "--headless=new", "--no-sandbox", "--disable-gpu",
                              "--no-first-run", "--window-size=800,900",
                              "--virtual-time-budget=20000", "--dump-dom", page.as_uri()],
                             capture_output=True, text=True, timeout=180).stdout
        return written, dom.count('class="MathJax_SVG"'), dom.count("Math Processing Error")

    written, shown, errors = typeset(site["mathjax2_config"])
    assert written == 3 and shown == 3 and errors == 0, (written, shown, errors)
    without = {"tex2jax": {k: v for k, v in site["mathjax2_config"]["tex2jax"].items()
                           if k not in ("processClass", "ignoreClass")}}
    assert typeset(without)[1] == 0


# The benchmark figures of the site: what a reader sees on each.

def test_benchmark_bar_numbers_read_as_written():
    pvs_docs = _ext("pvs_docs")
    shown = [pvs_docs.bar_number(v) for v in (1711.13, 70267.2, 0.735, 31.78, 0.0, 1e-5, 3e7)]
    assert shown == ["1,711", "70,267", "0.735", "31.8", "0", "1e-05", "3e+07"]


def test_benchmark_figures_keep_their_text_inside_and_label_each_bar(tmp_path):
    """Every committed result drawn: the title (benchmark, date, machine) inside the figure,
    one number beside each bar (a zero too, which has no bar on a log scale), no labels on the
    minor ticks (they overlapped at the page's width); a figure drawn as before (the title over
    the axes, minor labels) is caught."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    pvs_docs = _ext("pvs_docs")
    results = pvs_docs.benchmark_results()
    assert {d["benchmark"] for d in results} >= {"bench_ceiling", "bench_repair", "bench_sweep"}

    def problems(fig, doc):
        canvas = FigureCanvasAgg(fig)
        canvas.draw()
        renderer = canvas.get_renderer()
        box = fig.bbox
        texts = [t for t in (*fig.texts, *fig.axes[0].texts, fig.axes[0].title)
                 if t.get_text()]
        found = [t.get_text() for t in texts
                 if not (box.x0 - 1 <= t.get_window_extent(renderer).x0
                         and t.get_window_extent(renderer).x1 <= box.x1 + 1)]
        labels = [t.get_text() for t in fig.axes[0].texts]
        if len(labels) != len(doc["figures"]):
            found.append(f"{len(labels)} bar numbers for {len(doc['figures'])} figures")
        minor = [t.get_text() for t in fig.axes[0].xaxis.get_minorticklabels() if t.get_text()]
        if minor:
            found.append(f"minor tick labels {minor[:3]}")
        return found

    captured = []
    original = Figure.savefig

    def keep(self, *args, **kwargs):            # the figure, drawn below (not the PNG file)
        captured.append(self)

    Figure.savefig = keep
    try:
        for doc in results:
            pvs_docs.benchmark_figure(doc, tmp_path / f"{doc['benchmark']}.png")
    finally:
        Figure.savefig = original
    for fig, doc in zip(captured, results):
        assert problems(fig, doc) == [], doc["benchmark"]

    # The figure as it was drawn before: the title over the axes, no numbers, minor labels.
    doc = next(d for d in results if d["benchmark"] == "bench_sweep")
    old = Figure(figsize=(7, 0.45 * len(doc["figures"]) + 1.2), layout="constrained")
    ax = old.subplots()
    ax.barh(list(doc["figures"]), list(doc["figures"].values()))
    ax.set_xscale("log")
    ax.set_xlim(20, 500)
    ax.set_title(f"{doc['benchmark']}: {doc['date']}, {doc['machine']} " * 2, fontsize=9)
    found = problems(old, doc)
    assert any("bar numbers" in p for p in found)
    assert any("minor tick labels" in p for p in found)
    assert any(doc["machine"] in p for p in found)
