"""The Verdict record every check returns (a contract: its fields are what scripts rely on)."""

from dataclasses import asdict, dataclass, field

__all__ = ["Verdict", "STATUSES", "exit_code", "exit_code_of", "summarize"]

#: Allowed statuses, in order of severity for the exit code.
STATUSES = ("pass", "conditional", "fail", "inconclusive", "error")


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
    detail: dict = field(default_factory=dict)
    scenario: str = None
    variant: str = None
    margin: float = None
    error_bound: float = None

    def __post_init__(self):
        if self.status not in STATUSES:
            raise ValueError(f"status must be one of {STATUSES}, got {self.status!r}")
        if self.kind not in ("symbolic", "numeric"):
            raise ValueError(f"kind must be 'symbolic' or 'numeric', got {self.kind!r}")

    def to_dict(self):
        out = asdict(self)
        if self.kind == "symbolic":
            for key in ("scenario", "variant", "margin", "error_bound"):
                out.pop(key)
        return out


def summarize(verdicts):
    """``{status: count}`` over every status (zeros included)."""
    counts = {s: 0 for s in STATUSES}
    for v in verdicts:
        counts[v.status] += 1
    return counts


def exit_code(verdicts):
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


def exit_code_of(statuses):
    """The exit code of a run whose verdicts have these statuses (the rule of every command)."""
    statuses = set(statuses)
    if statuses & {"error", "inconclusive"}:
        return 3
    if "fail" in statuses:
        return 1
    return 0
