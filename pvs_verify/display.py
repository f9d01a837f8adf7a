"""What a notebook shows: verdicts as a left-aligned HTML table whose formulas are typeset as
the report typesets them (:func:`pvs_verify.outputs.typeset.pretty`: Greek letters, norms, |x|,
intervals, sub- and superscripts, products without ``*``), and figures shown with their alt
text."""

from __future__ import annotations

import html
from collections.abc import Iterable
from typing import TYPE_CHECKING

from .outputs.typeset import pretty

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from derivations.verdict import Verdict

__all__ = ["VerdictTable", "verdict_table", "show_figure"]

#: Left-aligned cells: Jupyter's stylesheets right-align table cells, which breaks long text.
_CELL = 'style="text-align:left;vertical-align:top"'


class VerdictTable:
    """A list of verdicts that Jupyter shows as an HTML table (``_repr_html_``) and a terminal
    as aligned text (``__repr__``)."""

    def __init__(self, verdicts: Iterable[Verdict],
                 details: Iterable[str] = ("corrected", "counterexample", "condition")) -> None:
        self.verdicts, self.details = list(verdicts), tuple(details)

    def _repr_html_(self) -> str:
        rows = []
        for v in self.verdicts:
            where = f"{v.scenario}/{v.variant}" if v.kind == "numeric" else ""
            margin = "" if v.margin is None else f"{v.margin:.3e} &plusmn; {v.error_bound:.1e}"
            extra = "".join(f"<br><i>{html.escape(k)}</i>: {pretty(v.detail[k])}"
                            for k in self.details if k in v.detail)
            colour = {"pass": "#e6f4e6", "fail": "#fbe3e3", "conditional": "#fdf6dc"}.get(
                v.status, "#ececec")
            cells = (html.escape(v.id), html.escape(v.paper_ref), html.escape(where), margin,
                     f"<b>{v.status}</b>", pretty(v.summary) + extra)
            rows.append(f'<tr style="background:{colour}">'
                        + "".join(f"<td {_CELL}>{c}</td>" for c in cells) + "</tr>")
        head = "".join(f"<th {_CELL}>{h}</th>" for h in (
            "claim", "paper", "scenario", "margin", "status", "what the check found"))
        return f"<table><tr>{head}</tr>{''.join(rows)}</table>"

    def __repr__(self) -> str:
        return "\n".join(f"{v.id:36s} {v.status:12s} {v.summary}" for v in self.verdicts)


def verdict_table(verdicts: Iterable[Verdict],
                  details: Iterable[str] = ("corrected", "counterexample", "condition")
                  ) -> VerdictTable:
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


def show_figure(fig: Figure, alt: str) -> None:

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
