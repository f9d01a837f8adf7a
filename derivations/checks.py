"""The runner of the symbolic checks, above the section modules.

The checks are listed explicitly, section by section, from each module's tuple
(``VISION_CHECKS``, ``KINEMATIC_CHECKS``, ``DYNAMICS_CHECKS``, ``ROBUSTNESS_CHECKS``); no
import side effect fills a registry. :data:`CLAIM_IDS` is the contract's list of symbolic claim
ids in report order.
"""

from collections.abc import Callable, Iterable, Mapping

from . import dynamics, kinematic, robustness, vision
from .claims import PAPER_REFS, symbolic
from .verdict import Verdict

__all__ = ["CHECKS", "CLAIM_IDS", "run_all", "run_one"]

#: id -> check function, in report order: Section 3, 4.1-4.3, 4.4-4.5, 4.6.
CHECKS: dict[str, Callable[[], Verdict]] = {
    fn.claim_id: fn for section in (vision.VISION_CHECKS, kinematic.KINEMATIC_CHECKS,
                                    dynamics.DYNAMICS_CHECKS, robustness.ROBUSTNESS_CHECKS)
    for fn in section}
#: The symbolic claim ids (contract: never renamed), in report order.
CLAIM_IDS = tuple(CHECKS)

if set(CLAIM_IDS) != set(PAPER_REFS):             # a check without a reference, or the reverse
    raise ImportError("symbolic checks and PAPER_REFS disagree: "
                      f"{sorted(set(CLAIM_IDS) ^ set(PAPER_REFS))}")


def run_all(ids: Iterable[str] | None = None,
            progress: Callable[[int, int, str], object] | None = None,
            checks: Mapping[str, Callable[[], Verdict]] | None = None) -> list[Verdict]:
    """Run the symbolic checks (all of them, or those in ``ids``) in report order.

    Parameters
    ----------
    ids : iterable of str, optional
        Claim ids of :data:`CLAIM_IDS`; default all of them.
    progress : callable, optional
        ``progress(i, n, claim_id)``, called before each check.
    checks : dict, optional
        id -> check function to run instead of :data:`CHECKS` (same ids), e.g. a check
        replaced by one that raises.

    Returns
    -------
    list of Verdict
        One verdict per claim; a check that raises is an ``error`` verdict (:func:`run_one`).
    """
    checks = CHECKS if checks is None else checks
    wanted = list(CLAIM_IDS) if ids is None else list(ids)
    unknown = [i for i in wanted if i not in checks]
    if unknown:
        raise ValueError(f"unknown check id(s): {', '.join(unknown)}")
    out = []
    for n, claim_id in enumerate(wanted):
        if progress:
            progress(n, len(wanted), claim_id)
        out.append(run_one(claim_id, checks[claim_id]))
    return out


def run_one(claim_id: str, check_fn: Callable[[], Verdict]) -> Verdict:
    """The check's Verdict; a check that raises is an ``error`` verdict naming the exception
    (the claim could not be decided), never a crash of the whole run."""
    try:
        return check_fn()
    except Exception as exc:    # noqa: BLE001 - any failure inside sympy is reported, not raised
        first = (str(exc).splitlines() or [""])[0]
        return symbolic(claim_id, "error", f"the check raised {type(exc).__name__}; no verdict",
                        reason=f"{type(exc).__name__}: {first}")
