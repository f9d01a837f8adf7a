"""The Verdict record every check returns (a contract: its fields are what scripts rely on)."""

from collections.abc import Iterable
from dataclasses import asdict, dataclass, field
from typing import Any

__all__ = ["Verdict", "STATUSES", "MEANINGS", "FIELDS", "exit_code", "exit_code_of", "summarize"]

#: Allowed statuses, in order of severity for the exit code.
STATUSES = ("pass", "conditional", "fail", "inconclusive", "error")

#: What each status means (the contract's words; the reading guide is generated from them).
MEANINGS = {
    "pass": "proved (symbolic), or holds on the run with a margin larger than its error bound "
            "(numeric)",
    "conditional": "holds only under the condition stated in the verdict's detail",
    "fail": "disproved: a nonzero residual against the derived form (symbolic), or a run on "
            "which the inequality is violated by more than its error bound (numeric)",
    "inconclusive": "not decided, for example a margin inside its error bound or a run that "
                    "stopped early; never a pass",
    "error": "the check could not run (bad input, a failed integration, NaN in a run); never a "
             "pass",
}

#: The fields of a numeric verdict a reader meets, and what they mean.
FIELDS = {
    "margin": "the smallest value over the run of (right side \u2212 left side) of the inequality "
              "written as left \u2264 right, in the units of its sides: positive holds, negative "
              "is violated",
    "error bound": "how far the margin can be from its exact value: the change of the minimum "
                   "between two integrator tolerances, the quadrature error of V(0) carried "
                   "through, and the rounding of the two sides; a margin within \u00b1 bound is "
                   "inconclusive",
    "certified": "a fail rerun with an independent integrator at tighter tolerances: "
                 "confirmed if it fails there too; a fail not confirmed becomes inconclusive",
    "condition": "for a conditional verdict, the premise (a range of speeds, a sign of the "
                 "gains, ...) under which the claim holds",
}


@dataclass(frozen=True)
class Verdict:
    """Outcome of one check.

    ``detail`` maps short keys (``compared``, ``derived``, ``printed``, ``residual``, ``point``,
    ``condition``, ``corrected``, ...) to strings or numbers. Numeric checks also fill
    ``scenario``, ``variant``, ``margin`` (min over t of rhs - lhs) and ``error_bound``.
    """

    id: str
    paper_ref: str
    kind: str
    status: str
    summary: str
    detail: dict[str, Any] = field(default_factory=dict)
    scenario: str | None = None
    variant: str | None = None
    margin: float | None = None
    error_bound: float | None = None

    def __post_init__(self) -> None:
        if self.status not in STATUSES:
            raise ValueError(f"status must be one of {STATUSES}, got {self.status!r}")
        if self.kind not in ("symbolic", "numeric"):
            raise ValueError(f"kind must be 'symbolic' or 'numeric', got {self.kind!r}")

    def to_dict(self) -> dict[str, Any]:
        out = asdict(self)
        if self.kind == "symbolic":
            for key in ("scenario", "variant", "margin", "error_bound"):
                out.pop(key)
        return out


def summarize(verdicts: Iterable["Verdict"]) -> dict[str, int]:
    """``{status: count}`` over every status (zeros included)."""
    counts = {s: 0 for s in STATUSES}
    for v in verdicts:
        counts[v.status] += 1
    return counts


def exit_code(verdicts: Iterable[Verdict]) -> int:
    """The command-line exit code of a list of verdicts.

    Parameters
    ----------
    verdicts : list of Verdict

    Returns
    -------
    int
        0 every verdict pass or conditional; 1 some fail; 3 some error or inconclusive (3 wins
        over 1).
    """
    return exit_code_of(v.status for v in verdicts)


def exit_code_of(statuses: Iterable[str]) -> int:
    """The exit code of a run whose verdicts have these statuses (the rule of every command)."""
    statuses = set(statuses)
    if statuses & {"error", "inconclusive"}:
        return 3
    if "fail" in statuses:
        return 1
    return 0
