"""The claims of (19)-(24) re-derived for a controller, under the contract's ids: whether (19)
is a storage function, the passivity identity, whether v_xi is bounded, the closed loop (24).

For a user's controller (a scenario's ``[controller]`` formulas, read into (K, v_xi) by
:func:`.controllers.matrices`) and for the built-in variants alike. The paper's gain names stay
symbols over the physical domain, exactly as in the paper's checks (so K of (55) typed in
reproduces them); gains a user declares under their own names are taken at their values.
"""

import dataclasses
import functools
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any, Protocol, cast

import sympy as sp

from .controller_choices import UserLaw, Variant
from .paper_numbers import PAPER_GAINS
from . import kinematic
from .checks import run_all
from .claims import symbolic
from .controllers import formula_symbols, matrices
from .verdict import Verdict

__all__ = ["CONTROLLER_CLAIM_IDS", "ControllerMatrices", "controller", "checks", "verdicts",
           "BUDGET", "MORE_TIME"]

#: Seconds of symbolic work each claim on a user's formulas may take (``pvs-verify symbolic
#: --budget``); past it, the claim is inconclusive and says so.
BUDGET = 120.0

#: The ``condition`` of a verdict left undecided by the budget: what would decide it.
MORE_TIME = "more time (pvs-verify symbolic --budget SECONDS)"

#: The symbolic claims re-derived for a user's controller, in report order.
CONTROLLER_CLAIM_IDS = ("kinematic.storage", "kinematic.passivity_identity",
                        "kinematic.v_bounded", "kinematic.closed_loop")

#: What each built-in variant's K is called in the verdicts.
_K_NAMES = {Variant.PROOF: "K from (55)", Variant.PRINTED: "K from (55)",
            Variant.REPAIRED: "K of (55) frozen at the goal"}


# What the claims read of a scenario (a pvs_verify.model.scenario.Scenario, which this package
# does not import): its controller and its camera.
class _Controller(Protocol):
    @property
    def law(self) -> Variant | UserLaw: ...
    @property
    def custom(self) -> bool: ...
    @property
    def gains(self) -> Mapping[str, float]: ...
    @property
    def xi_d(self) -> Sequence[float]: ...
    @property
    def label(self) -> str: ...
    @property
    def variant(self) -> Variant: ...


class _Camera(Protocol):
    @property
    def f(self) -> float: ...
    @property
    def D(self) -> float: ...


class _Scenario(Protocol):
    @property
    def controller(self) -> _Controller: ...
    @property
    def camera(self) -> _Camera: ...

#: ``within(seconds, fn)`` -> (done, value): runs ``fn`` under a budget.
_Runner = Callable[[float, Callable[[], Verdict]], tuple[bool, Any]]


@dataclasses.dataclass(frozen=True)
class ControllerMatrices:
    """A controller as its claims see it: the verdicts' ``label``, ``K`` (2x2), the output
    ``v_xi`` (2x1), ``values`` {name: number} of the gains, f, D and xi_d it is evaluated
    with (None: the paper's), and ``what``, the name of its K in the summaries."""

    label: str
    K: sp.ImmutableMatrix
    v_xi: sp.ImmutableMatrix
    values: dict[str, float] | None
    what: str


def controller(s: _Scenario) -> ControllerMatrices:
    """The :class:`ControllerMatrices` of a scenario: its built-in variant's or its user's (K, v_xi)
    (:func:`.controllers.matrices`), with the scenario's gains, camera and goal.

    Parameters
    ----------
    s : Scenario

    Returns
    -------
    ControllerMatrices
        ``label``, ``K`` (2x2) and ``v_xi`` (2x1) as sympy (a user's own gains at their exact
        decimal values, the paper's gain names as symbols), ``values`` {name: number} of the
        gains, f, D and xi_d (None: the paper's), ``what`` (K's name in summaries).
    """
    c = s.controller
    K, v_xi = matrices(c.law)
    if c.custom:                          # a user's own gains are taken at their values
        names = formula_symbols(c.gains)
        own = {names[k]: sp.Rational(repr(float(c.gains[k])))
               for k in cast(UserLaw, c.law).gain_names}           # custom: a UserLaw
        K, v_xi = K.subs(own), v_xi.subs(own)
    values: dict[str, float] | None = {**c.gains, "f": s.camera.f, "D": s.camera.D,
                                       "xi_d1": c.xi_d[0], "xi_d2": c.xi_d[1]}
    if values == {**PAPER_GAINS, **kinematic.PAPER_NUMBERS}:
        values = None                                  # the paper's: said so in the verdicts
    what = f"the scenario's K ({c.label})" if c.custom else _K_NAMES[c.variant]
    return ControllerMatrices(c.label, K, v_xi, values, what)


def checks(uc: ControllerMatrices, budget: float | None = None,
           within: _Runner | None = None) -> dict[str, Callable[[], Verdict]]:
    """{claim id: check} of :data:`CONTROLLER_CLAIM_IDS` for a :class:`ControllerMatrices`, for
    :func:`derivations.checks.run_all` (``checks=``); each verdict carries the controller's
    label as its variant. ``budget``: seconds each check may take, enforced by ``within``
    (``within(seconds, fn)`` -> (done, value), such as ``pvs_verify.runtime.processes.within``,
    which runs it in a child process); past it the verdict is ``inconclusive`` (None: no limit,
    in this process)."""
    if budget is not None and within is None:
        raise TypeError("a budget needs a runner: within(seconds, fn) -> (done, value)")
    K, v_xi = sp.Matrix(uc.K), sp.Matrix(uc.v_xi)
    bound = {
        "kinematic.storage": functools.partial(kinematic.check_storage, K, values=uc.values,
                                               what=uc.what),
        "kinematic.passivity_identity": functools.partial(
            kinematic.check_passivity_identity, v_xi, K, what=uc.what),
        "kinematic.v_bounded": functools.partial(kinematic.check_v_bounded, v_xi,
                                                 values=uc.values),
        "kinematic.closed_loop": kinematic.check_kinematic_closed_loop,
    }

    def labelled(claim, fn):
        @functools.wraps(fn)
        def run():
            if budget is None:
                return dataclasses.replace(fn(), variant=uc.label)
            done, verdict = within(budget, fn)
            if not done:
                verdict = symbolic(claim, "inconclusive",
                                   f"not decided: the symbolic work on {uc.what} did not "
                                   f"finish within the budget of {budget:g} s",
                                   condition=MORE_TIME)
            return dataclasses.replace(verdict, variant=uc.label)
        return run

    return {claim: labelled(claim, fn) for claim, fn in bound.items()}


def verdicts(s: _Scenario, ids: Iterable[str] | None = None,
             progress: Callable[[int, int, str], object] | None = None,
             budget: float | None = None, within: _Runner | None = None) -> list[Verdict]:

    """The claims of :data:`CONTROLLER_CLAIM_IDS` re-derived for a scenario's controller: a
    user's (its ``K11``, ``K22``, ... formulas) or its built-in variant's.

    Parameters
    ----------
    s : Scenario
    ids : iterable of str, optional
        Claim ids of :data:`CONTROLLER_CLAIM_IDS`; default all of them.
    progress : callable, optional
        ``progress(i, n, claim_id)``, called before each check.
    budget : float or None
        Seconds of symbolic work per claim on a user's formulas (:data:`BUDGET` is the
        command's default); past it the claim is ``inconclusive`` and says why. None: no limit.
    within : callable, optional
        ``within(seconds, fn)`` -> (done, value): what enforces ``budget`` (needed with one).

    Returns
    -------
    list of Verdict
        Under the contract's ids, each with the controller's label as its variant.
    """
    return run_all(list(ids) if ids else list(CONTROLLER_CLAIM_IDS), progress=progress,
                   checks=checks(controller(s), budget if s.controller.custom else None,
                                 within))
