"""What a notebook shows: verdicts as a left-aligned HTML table whose formulas are typeset
(sympy text inside a summary or detail becomes MathML, the rest Greek letters, norms, sub- and
superscripts), and figures shown with their alt text."""

import html
import re

from .report import formula_mathml, pretty

__all__ = ["VerdictTable", "verdict_table", "typeset", "show_figure"]

#: Left-aligned cells: Jupyter's stylesheets right-align table cells, which breaks long text.
_CELL = 'style="text-align:left;vertical-align:top"'

# A fragment of sympy text inside a sentence: products, quotients and powers of names,
# numbers, Abs(...) and parenthesised groups, joined by + and -. A bare word is part of a
# fragment only if it looks like a symbol (at most two letters, a digit or an underscore, or a
# Greek name), so that English words ("and", "for") end it.
_GROUP = r"\((?:[^()]|\((?:[^()]|\([^()]*\))*\))*\)"
_NAME = r"[A-Za-z_][A-Za-z0-9_]*"
_ATOM = rf"(?:(?:Abs|sqrt|sec|cos|sin|tan|tanh|exp){_GROUP}|{_GROUP}|{_NAME}|\d+(?:\.\d+)?(?:e-?\d+)?)"
_TERM = rf"{_ATOM}(?:(?:\s*(?:\*\*|\*|/)\s*|(?<=[\d)])\s(?=\())_ATOM_)*".replace("_ATOM_", _ATOM)
_FRAGMENT = re.compile(rf"(?<![\w.])-?{_TERM}(?:\s+[+-]\s+{_TERM})*")
_INTERVAL = re.compile(rf"Interval(?:\.(?:open|Lopen|Ropen))?{_GROUP}")
_GREEK = {"rho", "phi", "varphi", "theta", "omega", "eps", "epsilon", "lambda_M", "mu", "xi"}
#: Names of the verdicts' ASCII text that sympy would print otherwise.
_ALIASES = {"eps": "epsilon", "Nw": "N_w", "V0": "V_0", "Nv": "N_v"}


def _symbol_like(word):
    return len(word) <= 2 or bool(re.search(r"[\d_]", word)) or word in _GREEK


def _mathml(text):
    """Inline MathML of one sympy fragment, or None if it does not parse."""
    text = re.sub(r"\b(" + "|".join(_ALIASES) + r")\b", lambda m: _ALIASES[m.group(1)], text)
    text = re.sub(r"(?<=[\d)])\s(?=\()", "*", text)          # c**2 (1 - c**2): a product
    text = re.sub(r"\d+\.\d{6,}", lambda m: f"{float(m.group()):.6g}", text)  # 6 digits
    out = formula_mathml(text)
    return None if out is None else out.replace('display="block"', 'display="inline"')


def _is_formula(fragment):
    words = re.findall(_NAME, re.sub(_GROUP, "", fragment))
    marked = ("*" in fragment or "Abs(" in fragment or re.search(r"\boo\b", fragment)
              or re.fullmatch(r"(?:theta|omega|rho|xitilde)_?\d", fragment))
    return marked and all(
        _symbol_like(w) or w in ("Abs", "sqrt", "sec", "cos", "sin", "tan", "tanh", "exp")
        for w in words)


def typeset(text):
    """A verdict's summary or detail as HTML: sympy fragments (``theta4*theta5*v``,
    ``Abs(x)``, ``Interval(2, oo)``) as inline MathML, the rest through :func:`pretty`."""
    text, out, last = str(text), [], 0
    spans = sorted([m.span() for m in _INTERVAL.finditer(text)]
                   + [m.span() for m in _FRAGMENT.finditer(text) if _is_formula(m.group())])
    for start, end in spans:
        if start < last:
            continue
        math = _mathml(text[start:end])
        if math is None:
            continue
        out += [pretty(text[last:start]), math]
        last = end
    return "".join(out) + pretty(text[last:])


class VerdictTable:
    """A list of verdicts that Jupyter shows as an HTML table (``_repr_html_``) and a terminal
    as aligned text (``__repr__``)."""

    def __init__(self, verdicts, details=("corrected", "counterexample", "condition")):
        self.verdicts, self.details = list(verdicts), tuple(details)

    def _repr_html_(self):
        rows = []
        for v in self.verdicts:
            where = f"{v.scenario}/{v.variant}" if v.kind == "numeric" else ""
            margin = "" if v.margin is None else f"{v.margin:.3e} &plusmn; {v.error_bound:.1e}"
            extra = "".join(f"<br><i>{html.escape(k)}</i>: {typeset(v.detail[k])}"
                            for k in self.details if k in v.detail)
            colour = {"pass": "#e6f4e6", "fail": "#fbe3e3", "conditional": "#fdf6dc"}.get(
                v.status, "#ececec")
            cells = (html.escape(v.id), html.escape(v.paper_ref), html.escape(where), margin,
                     f"<b>{v.status}</b>", typeset(v.summary) + extra)
            rows.append(f'<tr style="background:{colour}">'
                        + "".join(f"<td {_CELL}>{c}</td>" for c in cells) + "</tr>")
        head = "".join(f"<th {_CELL}>{h}</th>" for h in (
            "claim", "paper", "scenario", "margin", "status", "what the check found"))
        return f"<table><tr>{head}</tr>{''.join(rows)}</table>"

    def __repr__(self):
        return "\n".join(f"{v.id:36s} {v.status:12s} {v.summary}" for v in self.verdicts)


def verdict_table(verdicts, details=("corrected", "counterexample", "condition")):
    """The verdicts as a :class:`VerdictTable` for ``display`` in a notebook.

    Parameters
    ----------
    verdicts : list of Verdict
    details : tuple of str
        Detail keys shown under each summary where a verdict has them.

    Returns
    -------
    VerdictTable
    """
    return VerdictTable(verdicts, details)


def show_figure(fig, alt):
    """Show a matplotlib figure in a notebook as a PNG output carrying its alt text (the
    output's ``image/png`` metadata, which nbconvert writes as the image's ``alt``). The PNG is
    drawn here, so a figure made outside pyplot shows in any kernel, whether or not its inline
    backend is loaded; a pyplot figure is closed, so that the backend does not show it again.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    alt : str
        What the figure shows, in words, for a reader who cannot see it.

    Raises
    ------
    ValueError
        For an empty alt text.
    """
    import base64
    import io

    from IPython.display import display

    alt = str(alt).strip()
    if not alt:
        raise ValueError("a figure needs an alt text")
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=100, bbox_inches="tight")
    display({"image/png": base64.b64encode(buffer.getvalue()).decode("ascii"),
             "text/plain": f"<Figure: {alt[:60]}>"}, raw=True,
            metadata={"image/png": {"alt": alt}})
    import matplotlib.pyplot as plt

    plt.close(fig)
