"""What a reader of the built site sees holds no maths written in ASCII: after the HTML build,
the visible text of every page (outside code, preformatted blocks, the TeX source that MathJax
typesets, and the signatures of the API and CLI references) is searched for the notation of the
verdicts and the paper's plain-text transcription (``xi~^T K``, ``<=``, ``||w||_2T``,
``V_dot``, ``lambda_min``); each hit is a Sphinx warning naming the page and the text around
it, so that the build's ``-W`` fails.

The tokens (:data:`TOKENS`) are the ASCII forms that have a typeset form on the site (dollar
maths in the pages, :func:`pvs_verify.outputs.typeset.pretty` in the generated tables):

- tildes and dots spelled out: ``xi~``, ``mu~``, ``v~``, ``xi_tilde``, ``xitilde``, ``_dot``,
  ``V_dot``, ``d(...)/dt``;
- exponents and relations: ``^T``, ``^-1``, ``^2``, ``<=``, ``>=``, ``!=``, ``->``, ``=>``;
- norms: ``||``, the window ``_2T``;
- sympy's text: ``**``, ``*`` between operands, ``Abs(``, ``sqrt(``, ``Interval``, ``oo``;
- Greek letters as words (``xi``, ``mu``, ``eta``, ``omega``, ``gamma``, ``eps``, ``lambda``,
  ``rho``, ``phi``, ``theta``, ``sigma``, ``nu``, ``kappa``), alone or with a subscript
  (``lambda_min``, ``omega_r``) or an index (``eta1``, ``xi2``); a Greek word inside a hyphenated name is a name
  (the "alpha-beta-gamma" trackers) and one after a dot is part of a claim id
  (``robustness.gamma``), not a letter;
- a letter with an ASCII subscript (``v_T``, ``x_m``, ``K_T``, ``l_omega``; ``xi_d1`` is a
  Greek word with one).

Words that only look like maths are not tokens: "alpha-beta filter" is the filter's name, a
hyphen is no minus sign, and a number with a unit is text.
"""

import re
from html.parser import HTMLParser
from pathlib import Path

_GREEK = r"(?:xi|mu|eta|omega|gamma|eps|epsilon|lambda|rho|varphi|phi|theta|sigma|nu|kappa)"

#: (name, pattern) of every ASCII maths token the visible text must not hold.
TOKENS = (
    ("tilde", r"\b(?:xi|mu|v|nu)~|\bxi_?tilde|\bmu_tilde"),
    ("time derivative", r"\w_dot(?![A-Za-z0-9])|\bd\([^)]*\)/dt"),
    ("exponent", r"\^(?:T\b|-1\b|\d|\()"),
    ("relation", r"<=|>=|!=|(?<!-)->|=>"),
    ("norm", r"\|\||\b_2T\b|\)_2T"),
    ("sympy text", r"\*\*|\w\*\w|\bAbs\(|\bsqrt\(|\bInterval\b|\boo\b"),
    ("Greek letter as a word", rf"(?<![\w.-]){_GREEK}(?:_\w+|\d+)?(?![\w-])"),
    ("ASCII subscript",
     rf"(?<![\w.\-/])[A-Za-z]_(?:[A-Za-z]{{1,3}}|\d{{1,2}}|[A-Za-z]\d|{_GREEK})(?![\w.\-/])"),
)
_TOKEN = re.compile("|".join(f"(?P<t{i}>{p})" for i, (_, p) in enumerate(TOKENS)))

#: Elements whose text is not prose: code, preformatted text, scripts, the TeX that MathJax
#: typesets (Sphinx writes it in ``span.math``/``div.math``), MathML, highlighted blocks, and
#: the signatures of the API reference (``dt.sig``) and the CLI reference's usage lines.
_SKIPPED_TAGS = {"pre", "code", "kbd", "samp", "script", "style", "math", "svg", "head",
                 "textarea", "tt"}
_SKIPPED_CLASSES = {"math", "highlight", "sig", "sig-name", "sig-param", "descname",
                    "literal", "MathJax", "MathJax_SVG", "MathJax_Preview"}
_VOID = {"area", "base", "br", "col", "embed", "hr", "img", "input", "link", "meta", "source",
         "track", "wbr"}


class _Visible(HTMLParser):
    """The text a reader sees, one string per run of visible text, in document order."""

    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.parts: list = []
        self._open: list = []     # (tag, skipped) of the open elements
        self._skipping = 0

    def handle_starttag(self, tag, attrs):
        if tag in _VOID:
            return
        classes = set((dict(attrs).get("class") or "").split())
        skipped = tag in _SKIPPED_TAGS or bool(classes & _SKIPPED_CLASSES)
        self._open.append((tag, skipped))
        self._skipping += skipped

    def handle_startendtag(self, tag, attrs):
        return

    def handle_endtag(self, tag):
        if tag in _VOID:
            return
        # Close up to the matching element (HTML lets some end tags be left out).
        for i in range(len(self._open) - 1, -1, -1):
            if self._open[i][0] == tag:
                for _, skipped in self._open[i:]:
                    self._skipping -= skipped
                del self._open[i:]
                return

    def handle_data(self, data):
        if not self._skipping and data.strip():
            self.parts.append(data)


def visible_text(page_html: str) -> str:
    """The visible prose of an HTML page (see :data:`_SKIPPED_TAGS`), runs joined by spaces."""
    parser = _Visible()
    parser.feed(page_html)
    parser.close()
    return " ".join(" ".join(parser.parts).split())


def hits(page_html: str, context: int = 30) -> list:
    """[(token kind, the text around it)] of every ASCII maths token in the page's visible
    text."""
    text = visible_text(page_html)
    out = []
    for m in _TOKEN.finditer(text):
        kind = TOKENS[int(m.lastgroup[1:])][0]
        out.append((kind, text[max(0, m.start() - context):m.end() + context]))
    return out


#: Pages whose text is not the site's: the search page and the indexes hold names only, and the
#: API and CLI references are the package's docstrings and the parser's help, which a terminal
#: shows (``help()``, ``--help``) and which are written in its ASCII notation.
NOT_CHECKED = ("search.html", "genindex.html", "py-modindex.html", "api.html", "cli.html")


def site_hits(folder: Path) -> dict:
    """{page (relative path): hits} of every HTML page of a built site that has any, but those
    of :data:`NOT_CHECKED`."""
    out = {}
    for page in sorted(Path(folder).rglob("*.html")):
        rel = page.relative_to(folder).as_posix()
        if rel.startswith(("_static/", "_sources/", "_modules/")) or rel in NOT_CHECKED:
            continue
        found = hits(page.read_text(encoding="utf-8"))
        if found:
            out[rel] = found
    return out


def check_built_site(app, exception) -> None:
    """Sphinx ``build-finished``: a warning per ASCII maths token on a page of the site."""
    if exception is not None or app.builder.format != "html":
        return
    from sphinx.util import logging

    logger = logging.getLogger(__name__)
    for page, found in site_hits(Path(app.outdir)).items():
        for kind, text in found:
            logger.warning("%s: ASCII maths (%s) in the visible text: ...%s...", page, kind,
                           text, type="pvs", subtype="ascii-maths")


def setup(app):
    app.connect("build-finished", check_built_site, priority=900)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
