"""What each command computes, as library functions: the scenarios of ``check``, the default
run's verdicts, the sweep's summary table. The CLI only parses arguments and calls these; a
notebook or script calls them the same way (``pvs_verify.default_verdicts`` and so on).
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable, Iterable, Mapping
from typing import TYPE_CHECKING, Any

import sympy as sp

from derivations import checks, controller_claims
from derivations.checks import CLAIM_IDS
from derivations.verdict import STATUSES, Verdict
from derivations.controller_choices import Variant
from ..model.experiments import EXPERIMENTS
from ..numeric.checker import run_checks
from ..runtime import cache
from ..runtime.atomic import write_text
from ..runtime.processes import within

if TYPE_CHECKING:
    from ..model.scenario import Scenario
    from .sweep import SweepResult

__all__ = ["check_scenarios", "controller_verdicts", "default_verdicts", "DEFAULT_VARIANTS",
           "sweep_document", "sweep_statuses", "symbolic_verdicts"]

#: The controllers the default run checks on every experiment.
DEFAULT_VARIANTS = (Variant.PROOF, Variant.PRINTED)


def check_scenarios(experiment: int | None = None, scenario: Scenario | None = None,
                    variant: Variant | str | None = None) -> list[Scenario]:
    """The scenarios ``pvs-verify check`` runs.

    Parameters
    ----------
    experiment : int, optional
        One experiment preset (1, 2 or 3); default all three.
    scenario : Scenario, optional
        One scenario instead of the presets (with its own variant unless ``variant`` is given).
    variant : Variant or str, optional
        One controller; default :data:`DEFAULT_VARIANTS` for the presets.

    Returns
    -------
    list of Scenario
    """
    if scenario is not None:
        return [scenario.with_(controller={"variant": variant})] if variant else [scenario]
    numbers = [experiment] if experiment else sorted(EXPERIMENTS)
    variants = [variant] if variant else DEFAULT_VARIANTS
    return [EXPERIMENTS[n].with_(controller={"variant": v}) for n in numbers for v in variants]


def controller_verdicts(s: Scenario, ids: Iterable[str] | None = None,
                        progress: Callable[[int, int, str], object] | None = None,
                        budget: float | None = controller_claims.BUDGET) -> list[Verdict]:
    """The claims of (19)-(24) re-derived for a scenario's controller (a user's, its ``K11``,
    ``K22``, ... formulas, or its built-in variant's), each claim on a user's formulas in a child
    process stopped after ``budget`` seconds.

    Parameters
    ----------
    s : Scenario
    ids : iterable of str, optional
        Claim ids of ``derivations.controller_claims.CONTROLLER_CLAIM_IDS``; default all of them.
    progress : callable, optional
        ``progress(i, n, claim_id)``, called before each check.
    budget : float or None
        Seconds of symbolic work per claim on a user's formulas (default
        ``derivations.controller_claims.BUDGET``); past it the claim is ``inconclusive`` and
        says why. None: no limit.

    Returns
    -------
    list of Verdict
        Under the contract's ids, each with the controller's label as its variant.

    Notes
    -----
    A decided verdict is kept in the cache (``<cache>/verdicts``), keyed by the claim, the
    controller's K, v_xi, values and label, and every file of the packages
    (:func:`pvs_verify.runtime.cache.key`); it is used again only if its content matches the
    digest sealed beside it. A verdict the budget left undecided, or an error, is not kept.
    """
    wanted = list(ids) if ids else list(controller_claims.CONTROLLER_CLAIM_IDS)
    unknown = [i for i in wanted if i not in controller_claims.CONTROLLER_CLAIM_IDS]
    if unknown:
        raise ValueError(f"unknown check id(s): {', '.join(unknown)}")
    uc = controller_claims.controller(s)
    values = None if uc.values is None else sorted((k, repr(v)) for k, v in uc.values.items())
    out = []
    for n, claim in enumerate(wanted):
        if progress:
            progress(n, len(wanted), claim)
        path, entry_key = _verdict_entry("controller-verdict", claim, uc.label, sp.srepr(uc.K),
                                         sp.srepr(uc.v_xi), values, uc.what)
        verdict = _kept_verdict(path, entry_key)
        if verdict is None:
            verdict, = controller_claims.verdicts(s, [claim], budget=budget, within=within)
            if verdict.status != "error" and verdict.detail.get(
                    "condition") != controller_claims.MORE_TIME:
                _keep_verdict(path, entry_key, verdict)
        out.append(dataclasses.replace(verdict, variant=uc.label))
    return out


def symbolic_verdicts(ids: Iterable[str] | None = None,
                      progress: Callable[[int, int, str], object] | None = None
                      ) -> list[Verdict]:
    """The paper's symbolic verdicts, each decided as :func:`derivations.checks.run_all`
    decides it (``pvs-verify symbolic``, the default run's first part, the report's symbolic
    steps), a decided one kept in the cache.

    Parameters
    ----------
    ids : iterable of str, optional
        Claim ids of :data:`derivations.checks.CLAIM_IDS`; default all of them, in report
        order.
    progress : callable, optional
        ``progress(i, n, claim_id)``, called before each check.

    Returns
    -------
    list of Verdict
        One per claim; a check that raises is an ``error`` verdict.

    Notes
    -----
    A verdict is kept in ``<cache>/verdicts``, keyed by its claim, its check function and every
    file of the packages with the versions of Python, sympy and the rest
    (:func:`pvs_verify.runtime.cache.key`), and used again only if its content matches the
    digest sealed beside it. An ``error`` verdict is not kept, nor the verdict of a check
    defined outside ``derivations`` (one put in place at run time: its source is not in the
    key, so it is always run).
    """
    return checks.run_all(ids, progress, checks={claim: _kept_check(claim, fn)
                                                 for claim, fn in checks.CHECKS.items()})


def _kept_check(claim: str, fn: Callable[[], Verdict]) -> Callable[[], Verdict]:
    """Check ``fn`` of ``claim``, its verdict kept once decided (:func:`symbolic_verdicts`)."""
    where = f"{fn.__module__}.{fn.__qualname__}"
    if fn.__module__.partition(".")[0] != "derivations" or "<locals>" in where:
        return fn                             # put in place at run time: not in the key

    def kept_or_decided() -> Verdict:
        path, entry_key = _verdict_entry("paper-verdict", claim, where)
        verdict = _kept_verdict(path, entry_key)
        if verdict is None:
            verdict = fn()                    # what raises is run_all's error verdict
            if verdict.status != "error":
                _keep_verdict(path, entry_key, verdict)
        return verdict

    return kept_or_decided


def _verdict_entry(kind, claim, *parts):
    """(path, key) of the cache entry of ``claim``'s verdict of ``kind`` on ``parts``."""
    entry_key = cache.key(kind, claim, *parts)
    return cache.folder("verdicts") / f"{claim}_{entry_key}.json", entry_key


def _keep_verdict(path, entry_key, verdict):
    """Keep ``verdict`` at ``path`` under ``entry_key``, sealed."""
    write_text(str(path), json.dumps({"key": entry_key, "verdict": verdict.to_dict()}))
    cache.seal(path, entry_key)


def _kept_verdict(path, entry_key):
    """The verdict kept at ``path`` under ``entry_key``, or None where there is none, or it
    does not match its sealed digest or its key, or does not read."""
    if not path.exists() or cache.sealed(path, entry_key) is not None:
        return None
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
        if doc["key"] != entry_key:
            return None
        return Verdict(**doc["verdict"])
    except (OSError, ValueError, KeyError, TypeError):
        return None


def default_verdicts(progress: Callable[[int, int, str], object] | None = None,
                     extra_steps: int = 0) -> tuple[list[Verdict], list[Scenario], int, int]:
    """Every symbolic verdict, then the numeric ones on experiments 1-3 for both default
    variants (the default run of ``pvs-verify``).

    Parameters
    ----------
    progress : callable, optional
        ``progress(i, n, label)`` before each step.
    extra_steps : int
        Steps the caller does afterwards, counted in ``n``.

    Returns
    -------
    (verdicts, scenarios, steps done, n)
    """
    scenarios = check_scenarios()
    n = len(CLAIM_IDS) + len(scenarios) + extra_steps

    def report(offset):
        return None if progress is None else (
            lambda i, _n, label: progress(offset + i, n, label))

    verdicts = symbolic_verdicts(progress=report(0))
    verdicts += run_checks(scenarios, progress=report(len(CLAIM_IDS)))
    return verdicts, scenarios, len(CLAIM_IDS) + len(scenarios), n


def sweep_document(result: SweepResult, n: int, seed: int, variant: str,
                   paths: Mapping[str, str] | None = None,
                   command: str | None = None) -> dict[str, Any]:
    """The JSON document of a sweep (``sweep.json``): per claim its counts by status, the worst
    margin with its bound and status, and the worst case's scenario file; ``command``: the
    command that runs the sweep again (written when known)."""
    paths = paths or {}
    rows = []
    for claim, counts in result.counts.items():
        worst = result.worst.get(claim)
        confirmed, checked, fails = result.certified.get(claim, (0, 0, 0))
        rows.append({"id": claim, **counts,
                     "worst_margin": worst.margin if worst else None,
                     "worst_error_bound": worst.error_bound if worst else None,
                     "worst_status": worst.status if worst else None,
                     "worst_scenario": paths.get(claim),
                     "certified": {"confirmed": confirmed, "checked": checked,
                                   "fails": fails}})
    doc = {"n": n, "seed": seed, "variant": variant, "claims": rows, "errors": result.errors}
    if command:
        doc["command"] = command
    return doc


def sweep_statuses(doc: Mapping[str, Any]) -> set[str]:

    """The statuses a sweep document holds (an error of a scenario counts as ``error``)."""
    seen = {status for r in doc["claims"] for status in STATUSES if r.get(status)}
    return seen | ({"error"} if doc["errors"] else set())
