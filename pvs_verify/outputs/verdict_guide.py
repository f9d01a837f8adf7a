"""How to read a verdict: one short text generated from the verdict contract (the statuses
and fields of :mod:`derivations.verdict`), rendered as Markdown (notebooks, the docs) or HTML
(the report)."""

import html

from derivations.verdict import FIELDS, MEANINGS, STATUSES

__all__ = ["ICONS", "guide_markdown", "guide_html"]

#: A mark per status, so that a status is never told by colour alone.
ICONS = {"pass": "\u2714", "conditional": "\u25d1", "fail": "\u2718", "inconclusive": "?",
         "error": "\u26a0"}

#: The two words, defined here once for every output and page that uses them.
_INTRO = ("A claim is one statement of the paper that pvs-verify checks, named by an id "
          "(kinematic.storage, ineq.22). A verdict is one claim checked once: a symbolic claim "
          "once, a numeric claim on one scenario and controller variant; outputs count both "
          "(\"9 verdicts on 9 claims\"). A verdict's status is one of five words:")


def guide_markdown() -> str:
    """The guide as Markdown: the statuses, then the fields of a numeric verdict.

    Returns
    -------
    str
        The guide, a paragraph and two bullet lists, ending with a newline.
    """
    lines = [_INTRO, ""]
    lines += [f"- {ICONS[s]} **{s}**: {MEANINGS[s]}." for s in STATUSES]
    lines += ["", "A numeric verdict also carries:", ""]
    lines += [f"- **{name}**: {text}." for name, text in FIELDS.items()]
    return "\n".join(lines) + "\n"


def guide_html() -> str:
    """The guide as an HTML fragment (a definition list for the statuses and the fields)."""
    def item(term, text):
        return f"<dt>{term}</dt><dd>{html.escape(text)}.</dd>"

    statuses = "".join(item(f'<span class="mark">{ICONS[s]}</span> <b>{s}</b>', MEANINGS[s])
                       for s in STATUSES)
    fields = "".join(item(f"<b>{html.escape(k)}</b>", v) for k, v in FIELDS.items())
    return (f'<div class="guide"><p>{html.escape(_INTRO)}</p><dl>{statuses}</dl>'
            f"<p>A numeric verdict also carries:</p><dl>{fields}</dl></div>")
