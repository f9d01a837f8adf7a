"""The generated parts of the docs, written into ``docs/generated/`` when a build starts and
included by the pages: the scenario keys (from the fields' rules, :mod:`pvs_verify.model.
scenario`), the command line's numeric flags, how to read a verdict, the claims of each paper
section with their verdicts on the paper's defaults, the benchmark figures (from the committed
JSON of ``benchmarks/results/``), and the executed notebooks (:mod:`notebook_store`).

The functions that write text take what they render as arguments, so the tests call them on
the package's own tables and on wrong ones."""

import dataclasses
import enum
import inspect
import json
import re
import shutil
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"
GENERATED = DOCS / "generated"
RESULTS = ROOT / "benchmarks" / "results"
SECTIONS = ("vision", "kinematic", "dynamics", "robustness")

_SPECIAL = re.compile(r"([\\`*_<>|$])")


def escaped(text: str) -> str:
    """``text`` as literal Markdown: every character Markdown (and MyST's dollar math) reads as
    markup is escaped, and newlines become spaces (a table cell is one line)."""
    return _SPECIAL.sub(r"\\\1", re.sub(r"\s+", " ", str(text)))


_TAG = re.compile(r"(<[^>]*>)")
_CELL_SPECIAL = re.compile(r"([\\`*_|$\[\]])")


def typeset_cell(text: str) -> str:
    """``text`` (a verdict's summary or detail, a claim's statement, in the verdicts' ASCII
    notation) typeset as :func:`pvs_verify.outputs.typeset.pretty` typesets it for the report
    (HTML: Greek letters, sub- and superscripts, relations, norms), made safe for one line of
    Markdown (a table cell, a list item): outside the tags every character that Markdown or
    MyST's dollar maths reads as markup (| * _ $ ` \\ [ ]) is escaped, and newlines become
    spaces."""
    from pvs_verify.outputs.typeset import pretty

    parts = _TAG.split(pretty(re.sub(r"\s+", " ", str(text))))
    return "".join(part if i % 2 else _CELL_SPECIAL.sub(r"\\\1", part)
                   for i, part in enumerate(parts))


_RST_CODE = re.compile(r"``(.+?)``|:[a-z]+:`~?([^`]+)`")


def from_docstring(text: str) -> str:
    """A docstring's reStructuredText fragment as Markdown: literals and roles (``x``,
    :data:`X`) as code spans, the rest typeset (:func:`typeset_cell`: its ASCII maths, such as
    ``x_m [px]``, as the report shows it)."""
    out, last = [], 0
    for m in _RST_CODE.finditer(text):
        out.append(typeset_cell(text[last:m.start()]) if m.start() > last else "")
        code = m.group(1) if m.group(1) is not None else m.group(2).split(".")[-1]
        out.append(f"`{code}`")
        last = m.end()
    out.append(typeset_cell(text[last:]))
    return "".join(out).strip()


# --- the scenario keys -------------------------------------------------------------------------

def attribute_texts(cls: type) -> dict:
    """{name: text} of the ``Attributes`` section of a class's numpydoc docstring (a line
    ``a, b : type`` names several)."""
    doc = inspect.cleandoc(cls.__doc__ or "")
    part = doc.split("Attributes\n----------\n", 1)
    if len(part) < 2:
        return {}
    out, names = {}, []
    for line in part[1].splitlines():
        if line and not line.startswith(" "):
            if re.fullmatch(r"[A-Z][a-z]+", line.strip()):
                break
            names = [n.strip() for n in line.split(":", 1)[0].split(",")]
            for n in names:
                out[n] = ""
        elif line.strip() and names:
            for n in names:
                out[n] = (out[n] + " " + line.strip()).strip()
    return out


def _leaves(obj, prefix=""):
    """(dotted key, field, value, class docs) of every field of a scenario that is no section."""
    docs = attribute_texts(type(obj))
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value):
            yield from _leaves(value, f"{prefix}{f.name}.")
        else:
            yield prefix + f.name, f, value, docs.get(f.name, "")


def _shown(value) -> str:
    if isinstance(value, enum.Enum):
        value = value.value
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'"{value}"'
    return repr(value)


def scenario_rows(scenario, ranges: dict, choices: dict) -> list:
    """[(key, range, unit, default, meaning)] of every key of ``scenario``'s file: a number's
    row per entry of ``ranges`` under its key (a vector's ``key[i]``, a table's ``key.name``
    and patterns ``key.*``), a choice's allowed values, any other key its type."""
    rows = []
    for key, f, value, text in _leaves(scenario):
        numbered = [k for k in ranges if k == key or k.startswith((key + "[", key + "."))]
        for k in numbered:
            r = ranges[k]
            if k == key:
                default = _shown(value)
            elif k.startswith(key + "["):
                default = _shown(value[int(k[len(key) + 1:-1])])
            else:
                name = k[len(key) + 1:]
                default = _shown(value[name]) if name in value else "-"
            rows.append((k, r.interval, r.unit or "-", default, text))
        if not numbered:
            if key in choices:
                allowed = "one of " + ", ".join(f"`{_shown(c)}`" for c in choices[key])
            else:
                allowed = type(value).__name__ if value is not None else "-"
                allowed = {"bool": "true or false", "str": "text", "dict": "table"}.get(
                    allowed, allowed)
            rows.append((key, allowed, "-", _shown(value) if value not in ("", {}) else "-",
                         text))
    return rows


def scenario_table(rows: list) -> str:
    """The rows of :func:`scenario_rows` as a Markdown table."""
    out = ["| key | range | unit | default | meaning |", "|---|---|---|---|---|"]
    for key, rng, unit, default, text in rows:
        rng = rng if rng.startswith("one of") else escaped(rng)
        out.append(f"| `{key}` | {rng} | {escaped(unit)} | `{default}` | {from_docstring(text)} |")
    return "\n".join(out) + "\n"


def flag_table(flag_ranges: dict) -> str:
    """The command line's numeric flags that are no scenario key, with their ranges."""
    out = ["| flag | range | unit |", "|---|---|---|"]
    out += [f"| `{flag}` | {escaped(r.interval)} | {escaped(r.unit or '-')} |"
            for flag, r in flag_ranges.items()]
    return "\n".join(out) + "\n"


# --- the claims of one section ----------------------------------------------------------------

_DETAIL_KEYS = ("corrected", "condition", "counterexample", "paper")


def claims_page(section: str, symbolic: list, numeric_claims: list, numeric: list) -> str:
    """The claims of one paper section: each symbolic verdict (status, summary, and for one
    that is not a plain pass its corrected form, condition or counterexample), then the
    numeric claims that rest on the section's proof steps, with their verdicts on the paper's
    defaults; summaries, details and statements typeset (:func:`typeset_cell`)."""
    mine = [v for v in symbolic if v.id.split(".")[0] == section]
    lines = [f"| claim | paper | status | summary |", "|---|---|---|---|"]
    lines += [f"| `{v.id}` | {escaped(v.paper_ref)} | **{v.status}** | {typeset_cell(v.summary)} |"
              for v in mine]
    for v in mine:
        shown = [(k, v.detail[k]) for k in _DETAIL_KEYS if v.status != "pass" and k in v.detail]
        if shown:
            lines += ["", f"`{v.id}` ({v.status}):", ""]
            lines += [f"- {k}: {typeset_cell(text)}" for k, text in shown]
    claims = [c for c in numeric_claims if c.symbolic.split(".")[0] == section]
    if claims:
        lines += ["", "Numeric claims resting on this section, with their verdicts on "
                  "experiments 1-3 for both default variants:", "",
                  "| claim | paper | statement | verdicts |", "|---|---|---|---|"]
        for c in claims:
            got = [v for v in numeric if v.id == c.id]
            counts = {}
            for v in got:
                counts[v.status] = counts.get(v.status, 0) + 1
            told = ", ".join(f"{n} {s}" for s, n in sorted(counts.items())) or "not run"
            lines.append(f"| `{c.id}` | {escaped(c.ref)} | {typeset_cell(c.statement)} | {told} |")
    return "\n".join(lines) + "\n"


# --- the benchmarks ---------------------------------------------------------------------------

def benchmark_results(folder: Path = RESULTS) -> list:
    """The committed benchmark results, each a dict with ``benchmark``, ``date``, ``machine``
    and ``figures`` ({label: seconds}), sorted by name; a file without them is an error."""
    out = []
    for path in sorted(folder.glob("*.json")):
        doc = json.loads(path.read_text(encoding="utf-8"))
        missing = [k for k in ("benchmark", "date", "machine", "figures") if k not in doc]
        if missing or not doc["figures"]:
            raise ValueError(f"{path.name}: no {', '.join(missing) or 'figures'}")
        out.append(doc)
    return out


def bar_number(v: float) -> str:
    """``v`` to three significant digits as a reader writes it: 1,711, 31.8, 0.735, 0 (powers of
    ten only outside 0.001 to a million)."""
    import math

    if v == 0 or not math.isfinite(v):
        return f"{v:g}"
    if not 1e-3 <= abs(v) < 1e6:
        return f"{v:.3g}"
    return f"{v:,.{max(0, 2 - math.floor(math.log10(abs(v))))}f}"


def benchmark_figure(doc: dict, path: Path) -> None:
    """A horizontal bar chart of one result's figures (log scale: they span decades), each bar
    labelled with its number (a zero has no bar on a log scale, its label says so); the axis
    spans whole decades, labelled at each, and the title gives the machine on a line of its
    own, so that nothing is cut at the figure's width."""
    import math

    from matplotlib.figure import Figure
    from matplotlib.ticker import LogLocator, NullFormatter

    labels = list(doc["figures"])
    values = [doc["figures"][k] for k in labels]
    positive = [v for v in values if v > 0] or [1.0]
    low = 10.0 ** math.floor(math.log10(min(positive)))
    high = 10.0 ** math.ceil(math.log10(max(positive)) + 0.35)   # room for the labels
    fig = Figure(figsize=(7, 0.45 * len(labels) + 1.4), layout="constrained")
    ax = fig.subplots()
    bars = ax.barh(labels[::-1], [max(v, 0.0) for v in values[::-1]], color="#4c72b0")
    ax.set_xscale("log")
    ax.set_xlim(low, high)
    ax.xaxis.set_major_locator(LogLocator(base=10.0))
    ax.xaxis.set_minor_formatter(NullFormatter())
    for bar, v in zip(bars, values[::-1]):
        ax.text(max(v, low), bar.get_y() + bar.get_height() / 2, " " + bar_number(v),
                va="center", fontsize=8)
    ax.set_xlabel(f"{doc.get('unit', 'time [s]')} (log scale)")
    ax.set_ylabel("what was timed")
    fig.suptitle(f"{doc['benchmark']}: {doc['date']}\n{doc['machine']}", fontsize=9)
    fig.savefig(path, dpi=110)


def benchmarks_page(results: list) -> str:
    """Each result's figure and its numbers."""
    lines = []
    for doc in results:
        name = doc["benchmark"]
        lines += [f"## `{name}`", "", typeset_cell(doc.get("what", "")), "",
                  f"Measured {doc['date']} on {escaped(doc['machine'])}"
                  + (f", load average {doc['load_average']}" if "load_average" in doc else "")
                  + f" (`{doc.get('command', 'benchmarks/' + name + '.py')}`).", "",
                  f"```{{image}} /generated/{name}.png", f":alt: {escaped(name)}: "
                  + ", ".join(f"{k} {v:.3g}" for k, v in doc["figures"].items()), "```", "",
                  "| what | " + escaped(doc.get("unit", "time [s]")) + " |", "|---|---|"]
        lines += [f"| {escaped(k)} | {v:.4g} |" for k, v in doc["figures"].items()]
        lines.append("")
    return "\n".join(lines)


# --- the API reference -----------------------------------------------------------------------

def api_page(table: dict) -> str:
    """autodoc directives for every name of the face's ``table`` ({name: (module, attribute)}):
    a module's docstring, a class or function with its docstring, a table or constant as data."""
    import importlib

    import pvs_verify

    lines = ["```{eval-rst}"]
    for name, (module, attribute) in table.items():
        path = importlib.import_module(module, "pvs_verify").__name__
        if attribute is None:
            lines += [f".. automodule:: {path}", "   :no-members:", ""]
            continue
        value = getattr(pvs_verify, name)
        target = f"{path}.{attribute}"
        if inspect.isclass(value):
            kind = "autoclass"
        elif callable(value):
            kind = "autofunction"
        else:
            kind = "autodata"
        title = name if name == attribute else f"{name} ({attribute})"
        lines += [f".. rubric:: pv.{title}", "", f".. {kind}:: {target}"]
        if kind == "autoclass":
            lines += ["   :members:"] if not issubclass(value, enum.Enum) else []
        if kind == "autodata":
            lines += ["   :no-value:"]
        lines.append("")
    lines.append("```")
    return "\n".join(lines) + "\n"


# --- the build ---------------------------------------------------------------------------------

def write_generated(app=None) -> None:
    """Write every generated part into ``docs/generated/``."""
    import sys

    sys.path.insert(0, str(ROOT))
    import notebook_store
    from pvs_verify.model import scenario as scenario_module
    from pvs_verify.model.ranges import FLAG_RANGES
    from pvs_verify.model.numeric_claims import NUMERIC_CLAIMS
    from pvs_verify.outputs.verdict_guide import guide_markdown
    from pvs_verify.studies.commands import default_verdicts

    if GENERATED.exists():
        shutil.rmtree(GENERATED)
    (GENERATED / "notebooks").mkdir(parents=True)
    write = lambda name, text: (GENERATED / name).write_text(text, encoding="utf-8")
    write("scenario-keys.md", scenario_table(scenario_rows(
        scenario_module.Scenario(), scenario_module.RANGES, scenario_module.CHOICES)))
    write("flag-ranges.md", flag_table(FLAG_RANGES))
    write("verdict-guide.md", guide_markdown())
    import pvs_verify

    write("api.md", api_page(pvs_verify._API))
    verdicts, _, _, _ = default_verdicts()
    symbolic = [v for v in verdicts if v.kind == "symbolic"]
    numeric = [v for v in verdicts if v.kind == "numeric"]
    for section in SECTIONS:
        write(f"claims-{section}.md", claims_page(section, symbolic, list(NUMERIC_CLAIMS),
                                                  numeric))
    results = benchmark_results()
    for doc in results:
        benchmark_figure(doc, GENERATED / f"{doc['benchmark']}.png")
    write("benchmarks.md", benchmarks_page(results))
    for name in notebook_store.names():
        nb = notebook_store.load(name)
        if nb is None:
            print(f"docs: notebook {name}: no current execution kept; executing it")
            nb = notebook_store.execute(name)
        import nbformat

        nbformat.write(nb, GENERATED / "notebooks" / f"{name}.ipynb")


# --- MathJax, copied into the site -------------------------------------------------------------

MATHJAX = Path("/usr/share/javascript/mathjax")
#: What the TeX-AMS_SVG configuration loads (TeX input, SVG output, their extensions).
_MATHJAX_PARTS = ("MathJax.js", "config/TeX-AMS_SVG.js", "extensions", "jax/input/TeX",
                  "jax/output/SVG", "jax/element", "localization/en")


def copy_mathjax(app, exception) -> None:
    """Debian's MathJax (libjs-mathjax) into the built site's ``_static/mathjax``."""
    if exception is not None or app.builder.format != "html":
        return
    if not (MATHJAX / "MathJax.js").is_file():
        raise RuntimeError(f"no MathJax at {MATHJAX}: install Debian's libjs-mathjax")
    dest = Path(app.outdir) / "_static" / "mathjax"
    for part in _MATHJAX_PARTS:
        src = MATHJAX / part
        if src.is_dir():
            shutil.copytree(src, dest / part, dirs_exist_ok=True)
        elif src.is_file():
            (dest / part).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / part)


_REPOSITORY_LINK = re.compile(r"\]\(((?:\.\./)+)(notebooks/(\w+)\.ipynb|ARCHITECTURE\.md|CHANGELOG\.md)\)")
_SITE_PAGE = {"ARCHITECTURE.md": "/architecture.md", "CHANGELOG.md": "/changelog.md"}


def site_links(text: str) -> str:
    """Links of a page to files of the repository (a notebook, ARCHITECTURE.md, CHANGELOG.md),
    which read on GitHub, as links to the site's pages of the same."""
    def page(m):
        if m.group(3):
            return f"](/generated/notebooks/{m.group(3)}.ipynb)"
        return f"]({_SITE_PAGE[m.group(2)]})"
    return _REPOSITORY_LINK.sub(page, text)


def _rewrite(app, docname, source) -> None:
    source[0] = site_links(source[0])


def _importable(path: str) -> bool:
    """Whether a dotted ``path`` names an object: a module, or an attribute of one."""
    import builtins
    import importlib

    if hasattr(builtins, path):
        return True
    parts = path.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except (ImportError, ValueError, TypeError):
            continue
        try:
            for attr in parts[i:]:
                obj = getattr(obj, attr)
        except AttributeError:
            return False
        return True
    return False


_TYPING = {"Any", "Callable", "Iterable", "Iterator", "Mapping", "Sequence", "Self", "Literal",
           "TypeVar", "ParamSpec", "Generator", "Protocol", "NDArray", "ArrayLike", "optional",
           "callable", "array", "array_like", "function", "sequence", "mapping", "iterable"}


_ALIASES = {"np": "numpy", "ca": "casadi", "sp": "sympy", "SimpleNamespace": "types.SimpleNamespace"}


def resolve_existing(app, env, node, contnode):
    """A Python reference with no target on the site, to an object that exists (an inner name
    of ours, written in full, relative to the docstring's module or class, or short from any
    module of the packages; a name of another package, with the usual aliases ``np``, ``ca``;
    a builtin or typing name): its text, unlinked. Anything else stays missing (an error)."""
    if node.get("refdomain") != "py":
        return None
    target = re.split(r"[\[,| ]", node["reftarget"].lstrip("~."))[0]
    head, _, rest = target.partition(".")
    if head in _ALIASES:
        target = _ALIASES[head] + ("." + rest if rest else "")
    module, cls = node.get("py:module") or "", node.get("py:class") or ""
    names = [target, f"{module}.{target}", f"{module}.{cls}.{target}"]
    if "." in module:
        names.append(f"{module.rsplit('.', 1)[0]}.{target}")
    names += [f"{sub}.{target}" for subs in _SUBMODULES.values() for sub in subs]
    if target in _TYPING or target.split(".")[-1] in _TYPING or any(
            _importable(n) for n in names if not n.startswith(".")):
        return contnode
    return None


def _submodules() -> dict:
    """{package: every module of it, dotted} of both packages."""
    import pkgutil

    return {package: [m.name for m in pkgutil.walk_packages([str(ROOT / package)],
                                                            prefix=package + ".")]
            for package in ("pvs_verify", "derivations")}


_SUBMODULES: dict = {}


def setup(app):
    _SUBMODULES.update(_submodules())
    app.connect("missing-reference", resolve_existing)
    app.connect("builder-inited", write_generated)
    app.connect("source-read", _rewrite)
    app.connect("build-finished", copy_mathjax)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
