"""Verdicts shown in a notebook: a table rendered as HTML, with the formulas typeset (Greek
letters, norms, sub- and superscripts) instead of raw sympy text."""

import html

from .report import pretty

__all__ = ["VerdictTable", "verdict_table"]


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
            extra = "".join(f"<br><i>{html.escape(k)}</i>: {pretty(v.detail[k])}"
                            for k in self.details if k in v.detail)
            colour = {"pass": "#e6f4e6", "fail": "#fbe3e3", "conditional": "#fdf6dc"}.get(
                v.status, "#ececec")
            rows.append(f'<tr style="background:{colour}"><td>{html.escape(v.id)}</td>'
                        f"<td>{html.escape(v.paper_ref)}</td><td>{html.escape(where)}</td>"
                        f"<td>{margin}</td><td><b>{v.status}</b></td>"
                        f"<td>{pretty(v.summary)}{extra}</td></tr>")
        return ("<table><tr><th>claim</th><th>paper</th><th>scenario</th><th>margin</th>"
                f"<th>status</th><th>what the check found</th></tr>{''.join(rows)}</table>")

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
