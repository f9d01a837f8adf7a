"""Formulas and the ASCII notation of verdicts typeset for a page: sympy text as MathML (matrices,
fractions, the norm inequalities of Section 4.6), and prose with formulas in it as HTML (Greek
letters, norms, sub- and superscripts, |x| for Abs(x), intervals, infinity), so that no plain-text
maths (``*``, ``->``, ``!=``, ``Abs(``, ``oo``) reaches a reader."""

import html
import re
import xml.etree.ElementTree as ET

import sympy as sp

__all__ = ["plain", "core_mathml", "formula_mathml", "formula_html", "pretty", "PLAIN_MATHS"]

#: Plain-text maths a typeset page must not show, as regular expressions on whole tokens.
PLAIN_MATHS = (r"\*", r"->", r"!=", r"\bAbs\(", r"\bInterval\b", r"\boo\b", r"_ref\b", r"\bV0\b",
               r"\bNw\b", r"\bgrad\b", r"\bsqrt\(", r"\*\*")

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


def _norm(base, window=True):
    """MathML of ||base||^2 (over [0, T] with ``window``)."""
    bars = f"<mrow><mo>\u2016</mo>{base}<mo>\u2016</mo></mrow>"
    return (f"<msubsup>{bars}<mrow><mn>2</mn><mi>T</mi></mrow><mn>2</mn></msubsup>" if window
            else f"<msup>{bars}<mn>2</mn></msup>")


_V_XI = "<msub><mi>\u03bd</mi><mi>\u03be</mi></msub>"
_XI_T = "<mover accent=\"true\"><mi>\u03be</mi><mo>~</mo></mover>"

#: The placeholders of the norm notation of (49)-(54) and the MathML each one stands for.
_PLACEHOLDERS = {
    "NORMVXI": _norm(_V_XI), "NORMXI": _norm(_XI_T), "NORMW": _norm("<mi>w</mi>"),
    "VZERO": "<mrow><mi>V</mi><mo>(</mo><mn>0</mn><mo>)</mo></mrow>",
}
#: The notation, in the order it is replaced by the placeholders (sympy text after it).
_NOTATION = (
    (r"\|\|v(?:_xi)?\|\|(?:_2T)?\^2", " NORMVXI "), (r"\|\|xi~\|\|(?:_2T)?\^2", " NORMXI "),
    (r"\|\|w\|\|(?:_2T)?\^2", " NORMW "), (r"\bNw\b", " NORMW "), (r"\bV\(0\)|\bV0\b", " VZERO "),
    (r"\beps\b", "epsilon"), (r"\^", "**"), (r"(?<=[\d)])\s+(?=[A-Za-z(])", "*"),
)


def core_mathml(body: str) -> str:
    """``body`` (presentation MathML) with every ``<mfenced>`` written as MathML Core writes it:
    an ``<mrow>`` of the opening ``<mo>``, the children separated by their ``<mo>`` separators,
    and the closing ``<mo>``. sympy before 1.13 prints matrices, arguments and parentheses as
    ``<mfenced>``, which MathML Core (Chromium, Firefox) does not draw: no brackets at all."""
    if "<mfenced" not in body:
        return body
    # Named entities (&InvisibleTimes;) are not XML's: held as a private-use mark meanwhile.
    root = ET.fromstring("<root>" + re.sub(r"&(?!(?:amp|lt|gt|quot|apos);)([A-Za-z]\w*);",
                                           "\ue000\\1;", body) + "</root>")
    for parent in list(root.iter()):
        for i, child in enumerate(list(parent)):
            if child.tag != "mfenced":
                continue
            row = ET.Element("mrow")
            opening = ET.SubElement(row, "mo")
            opening.text = child.get("open", "(")
            separators = "".join(child.get("separators", ",").split())
            for k, item in enumerate(list(child)):
                if k and separators:
                    ET.SubElement(row, "mo").text = separators[min(k - 1, len(separators) - 1)]
                row.append(item)
            ET.SubElement(row, "mo").text = child.get("close", ")")
            row.tail = child.tail
            parent.remove(child)
            parent.insert(i, row)
    text = re.sub("\ue000(\\w+);", r"&\1;", ET.tostring(root, encoding="unicode"))
    return text[len("<root>"):-len("</root>")]


def _mathml(expr):
    expr = expr.xreplace({x: sp.Symbol(_display(x.name)) for x in expr.free_symbols
                          if isinstance(x, sp.Symbol) and _display(x.name) != x.name})
    body = core_mathml(sp.mathml(expr, printer="presentation"))
    for name, shown in _PLACEHOLDERS.items():
        body = body.replace(f"<mi>{name}</mi>", shown)
    return f'<math xmlns="http://www.w3.org/1998/Math/MathML" display="block">{body}</math>'


def formula_mathml(text: object) -> str | None:
    """MathML of a formula stored as sympy text in a verdict: an expression, a matrix (nested
    lists), or an inequality in the norm notation of Section 4.6 (``||v||^2 <= Nw/epsilon**2 +
    2*V0/epsilon``); ``None`` if it does not parse."""
    text = str(text)
    relational = "<=" in text
    if relational:
        for pattern, repl in _NOTATION:
            text = re.sub(pattern, repl, text)
    try:
        expr = sp.sympify(text, evaluate=False)
    except (sp.SympifyError, SyntaxError, TypeError, ValueError, AttributeError):
        return None
    if isinstance(expr, (list, tuple)):
        try:
            expr = sp.Matrix(expr)
        except (ValueError, TypeError):
            return None
    if not isinstance(expr, (sp.Basic, sp.MatrixBase)) or (
            relational and not isinstance(expr, sp.Rel)):
        return None
    try:
        return _mathml(expr)
    except Exception:  # noqa: BLE001  (a printer gap is a display fallback, not an error)
        return None


#: Where the formula of a stored form ends and words about it begin.
_PROSE = re.compile(r"\s+(?=\(from\b|with\b|iff\b|for\b|where\b)")


def formula_html(text: object) -> str:
    """A derived, printed or corrected form as HTML: its formula as MathML, words after it
    (``with lambda_M = ...``, ``(from printed (53))``) typeset by :func:`pretty`; the whole
    text typeset by :func:`pretty` where no part of it parses as a formula."""
    text = str(text)
    math = formula_mathml(text)
    if math:
        return math
    parts = _PROSE.split(text, maxsplit=1)
    if len(parts) == 2:
        math = formula_mathml(parts[0])
        if math:
            return math + f"<p>{pretty(parts[1])}</p>"
    return f'<p class="formula">{pretty(text)}</p>'


def _calls(text, name, render):
    """Replace every ``name(args)`` in ``text`` by ``render(args)``, brackets matched."""
    out, start = [], 0
    pattern = re.compile(rf"\b{re.escape(name)}\(")
    while (match := pattern.search(text, start)):
        depth, i = 1, match.end()
        while i < len(text) and depth:
            depth += {"(": 1, ")": -1}.get(text[i], 0)
            i += 1
        if depth:
            break
        out.append(text[start:match.start()] + render(text[match.end():i - 1]))
        start = i
    return "".join(out) + text[start:]


#: Interval kinds of sympy's printed sets and their brackets.
_INTERVALS = (("Interval.open", "(", ")"), ("Interval.Lopen", "(", "]"),
              ("Interval.Ropen", "[", ")"), ("Interval", "[", "]"))

#: A time derivative's mark while the name it dots is typeset (``mu_dot_ref``: mu, dotted,
#: with its subscript ref; ``mu_ref_dot`` the same): a private character, written as the
#: combining dot on the name's last letter at the end, before the name's subscript.
_DOT = "\x01"

def _greek_index(match):
    """xi1, eta2: the letter with its index as a subscript."""
    letter = "\u03be" if match.group(0).startswith("xi") else "\u03b7"
    return f"{letter}<sub>{match.group(1)}</sub>"


#: ASCII notation of the statements and details, and its typeset form (applied in order).
_PRETTY = (
    (r"_dot(?![A-Za-z0-9])", _DOT), (r"\b([lk])_omega\b", "\\1<sub>\u03c9</sub>"),
    (r"int_0\^xi_i", "\u222b<sub>0</sub><sup>\u03be<sub>i</sub></sup>"),
    (r"int_0\^T", "\u222b<sub>0</sub><sup>T</sup>"), (r"\bsum_i\b", "\u03a3<sub>i</sub>"),
    (r"\|\|", "\u2016"), (r"\bNw\b", "\u2016w\u2016<sub>2T</sub><sup>2</sup>"),
    (r"\bV0\b", "V(0)"), (r"\bgrad V_line\b", "\u2207V<sub>line</sub>"),
    (r"\bV_line\b", "V<sub>line</sub>"), (r"\bmu_ref\b", "\u03bc<sub>ref</sub>"),
    (r"\bmu_r\b", "\u03bc<sub>r</sub>"), (r"_ref\b", "<sub>ref</sub>"),
    (r"xi_tilde_(\d)", "\u03be\u0303<sub>\\1</sub>"), (r"xitilde_(\d)", "\u03be\u0303<sub>\\1</sub>"),
    (r"\bxi_tilde\b", "\u03be\u0303"), (r"xi~", "\u03be\u0303"), (r"mu~", "\u03bc\u0303"),
    (r"v_xi", "\u03bd<sub>\u03be</sub>"), (r"\bxi_d(\d)\b", "\u03be<sub>d\\1</sub>"),
    (r"lambda_min", "\u03bb<sub>min</sub>"), (r"lambda_M", "\u03bb<sub>M</sub>"),
    (r"\beps\b|\bepsilon\b", "\u03b5"), (r"\bgamma\b", "\u03b3"), (r"\brho\b", "\u03c1"),
    (r"\bvarphi\b|\bphi(?![A-Za-z0-9])", "\u03c6"), (r"\bmu(?![A-Za-z0-9])", "\u03bc"),
    (r"\bomega(?![A-Za-z0-9])", "\u03c9"),
    (r"\beta\b", "\u03b7"), (r"\btheta(\d)\b", "\u03b8<sub>\\1</sub>"),
    (r"\bxi_d\b", "\u03be<sub>d</sub>"), (r"\b(?:xi|eta)(\d)\b", _greek_index),
    (r"\bxi(?![A-Za-z0-9])", "\u03be"),
    (r"_2T\^2", "<sub>2T</sub><sup>2</sup>"), (r"_2T", "<sub>2T</sub>"),
    (r"\*\*\((-?\d+)\)", "<sup>\\1</sup>"), (r"\*\*(\d+)", "<sup>\\1</sup>"),
    (r"\^2", "<sup>2</sup>"), (r"\^-1", "<sup>\u22121</sup>"), (r"\^T", "<sup>T</sup>"),
    (r"!=", "\u2260"), (r"\bsqrt\(", "\u221a("), (r"\+-", "\u00b1"),
    (r"(?<=\d)\*(?=\d)", "\u00b7"), (r"\s*\*\s*", "\u2009"),
    (r"\bJ_T\b", "J<sub>T</sub>"), (r"\bv_T\b", "v<sub>T</sub>"), (r"\bKc\b", "K<sub>c</sub>"),
    (r"\bJ([0-2])\b", "J<sub>\\1</sub>"),
    (r"\b([xd])_m\b", "\\1<sub>m</sub>"), (r"\bK(\d\d)\b", "K<sub>\\1</sub>"),
    (r"\boo\b", "\u221e"),
    (r"(?<![.\w])([A-Za-z])_([A-Za-z0-9]{1,4})\b", "\\1<sub>\\2</sub>"),
    (r"(?<=[\u0370-\u03ff\u0303\x01])_([A-Za-z0-9]{1,4})\b", "<sub>\\1</sub>"),
    (r"(?<![.\w])([a-z])(\d)\b", "\\1<sub>\\2</sub>"),
)


#: Claim ids and file names, kept as they are (``robustness.gamma`` is a name, not gamma).
_NAMES = re.compile(r"\b(?:vision|kinematic|dynamics|robustness|ineq|conv|l2)\.[\w.]*\w"
                    r"|\b[\w.-]+\.(?:toml|json|png|html)\b")


def pretty(text: object) -> str:
    """A statement or detail written in ASCII (``||v_xi||_2T^2 <= V(0) / eps``, sympy text in
    words) as HTML with Greek letters, norms, sub- and superscripts, |x| for Abs(x), intervals
    and infinity; the text is escaped first, claim ids and file names are left as they are."""
    out = html.escape(str(text), quote=False)
    names = []

    def keep(match):
        names.append(match.group(0))
        return f"\x00{len(names) - 1}\x00"
    out = _NAMES.sub(keep, out)
    # Relations become their signs before any tag is written (a tag's ">" next to "=" is
    # no relation).
    out = (out.replace("&lt;=", "\u2264").replace("&gt;=", "\u2265").replace("-&gt;", "\u2192")
           .replace("=&gt;", "\u21d2"))
    out = _calls(out, "Abs", lambda inner: f"|{inner}|")
    out = _calls(out, "sign", lambda inner: f"sgn({inner})")
    for name, left, right in _INTERVALS:
        out = _calls(out, name, lambda inner, a=left, b=right: f"{a}{inner}{b}")
    for pattern, repl in _PRETTY:
        out = re.sub(pattern, repl, out)
    out = re.sub(f"((?:<sub>[^<]*</sub>)+){_DOT}", f"{_DOT}\\1", out).replace(_DOT, "\u0307")
    out = re.sub("\x00(\\d+)\x00", lambda m: names[int(m.group(1))], out)
    return out


#: Unicode sub- and superscripts for figure labels (matplotlib draws text, not HTML).
_SUB = dict(zip("0123456789+-\u2212aeoxhklmnpstijr", "\u2080\u2081\u2082\u2083\u2084\u2085\u2086\u2087\u2088\u2089\u208a\u208b\u208b\u2090\u2091\u2092\u2093\u2095\u2096\u2097\u2098\u2099\u209a\u209b\u209c\u1d62\u2c7c\u1d63"))
_SUP = dict(zip("0123456789+-\u2212Tn", "\u2070\u00b9\u00b2\u00b3\u2074\u2075\u2076\u2077\u2078\u2079\u207a\u207b\u207b\u1d40\u207f"))


def plain(text: object) -> str:

    """A statement in ASCII notation as plain Unicode text (for figure labels): as
    :func:`pretty`, with sub- and superscripts as Unicode characters where they exist (else
    ``_x`` and ``^x``) and no tags."""
    out = pretty(text)

    def script(table, mark):
        def repl(match):
            inner = match.group(1)
            return ("".join(table[c] for c in inner) if all(c in table for c in inner)
                    else f"{mark}{inner}")
        return repl
    out = re.sub(r"<sub>([^<]*)</sub>", script(_SUB, "_"), out)
    out = re.sub(r"<sup>([^<]*)</sup>", script(_SUP, "^"), out)
    return html.unescape(re.sub(r"<[^>]+>", "", out))
