"""A user's controller as sympy, and its symbolic claims re-derived under the contract's ids.

A scenario's ``[controller]`` may give the gain matrix K (``K11``, ``K22``, optionally ``K12``,
``K21``) and the passive output v_xi (``v_xi_1``, ``v_xi_2``) as formulas
(:mod:`pvs_verify.expressions` reads them against a whitelist). Without v_xi the output is
J^T K xi~ (21), as for the built-in ``proof`` variant. The paper's gain names stay symbols over
the physical domain, exactly as in the paper's checks (so K of (55) typed in reproduces them);
gains a user declares under their own names are taken at their values.
"""

import dataclasses
import functools

import sympy as sp

from ..expressions import to_sympy
from ..numbers import PAPER_GAINS
from . import kinematic, symbols
from .checks import run_all

__all__ = ["CLAIMS", "UserController", "formula_symbols", "law_matrices", "user_controller",
           "checks", "verdicts"]

#: The symbolic claims re-derived for a user's controller, in report order.
CLAIMS = ("kinematic.storage", "kinematic.passivity_identity", "kinematic.v_bounded",
          "kinematic.closed_loop")

_FIXED = {"x_m": symbols.x_m, "d_m": symbols.d_m, "xi_tilde_1": symbols.e1,
          "xi_tilde_2": symbols.e2, "xi_d1": symbols.xd1, "xi_d2": symbols.xd2, "f": symbols.f,
          "D": symbols.D}
_PAPER_GAIN_SYMBOLS = dict(zip(PAPER_GAINS, symbols.kinematic_gains()))


def formula_symbols(gain_names):
    """{name: sympy Symbol} of everything a controller formula may use: the features, errors,
    goal, f and D, and the gains ``gain_names`` (the paper's by their symbols, a user's as new
    positive symbols)."""
    return {**_FIXED, **{name: _PAPER_GAIN_SYMBOLS.get(name) or sp.Symbol(name, positive=True)
                         for name in gain_names}}


@dataclasses.dataclass(frozen=True)
class UserController:
    """A user's controller: ``K`` (2x2), the output ``v_xi`` (2x1: J^T K xi~ unless given),
    whether the output was given, the verdicts' ``label``, and ``values`` {name: number} of the
    gains, f, D and xi_d it is evaluated with."""

    label: str
    K: sp.ImmutableMatrix
    v_xi: sp.ImmutableMatrix
    output_given: bool
    values: dict

    @property
    def what(self):
        return f"the scenario's K ({self.label})"


def law_matrices(law):
    """(K, v_xi) of a :class:`~pvs_verify.choices.UserLaw` as sympy matrices (2x2, 2x1), its own
    gains at their values; v_xi is J^T K xi~ (21) unless the law gives one."""
    names = formula_symbols([*PAPER_GAINS, *law.own_gains])
    own = {names[k]: v for k, v in law.own_gains.items()}

    def parse(key):
        text = law.formulas.get(key)
        return to_sympy(text, names).subs(own) if text else sp.Integer(0)

    K = sp.ImmutableMatrix([[parse("K11"), parse("K12")], [parse("K21"), parse("K22")]])
    v_xi = (sp.ImmutableMatrix([parse("v_xi_1"), parse("v_xi_2")])
            if not law.is_passive_output
            else sp.ImmutableMatrix(kinematic.passivity_output(sp.Matrix(K))))
    return K, v_xi


def user_controller(controller, camera):
    """The :class:`UserController` of a scenario's ``controller`` section (with a user's K) and
    ``camera`` section."""
    if not controller.custom:
        raise ValueError("the controller has no user K (controller.K11, controller.K22)")
    law = controller.law
    K, v_xi = law_matrices(law)
    values = {**controller.gains, "f": camera.f, "D": camera.D,
              "xi_d1": controller.xi_d[0], "xi_d2": controller.xi_d[1]}
    return UserController(controller.label, K, v_xi, not law.is_passive_output, values)


def checks(uc):
    """{claim id: check} of :data:`CLAIMS` for a :class:`UserController`, for
    :func:`pvs_verify.derivations.checks.run_all` (``checks=``); each verdict carries the
    controller's label as its variant."""
    K, v_xi = sp.Matrix(uc.K), sp.Matrix(uc.v_xi)
    bound = {
        "kinematic.storage": functools.partial(kinematic.check_storage, K, values=uc.values,
                                               what=uc.what),
        "kinematic.passivity_identity": functools.partial(
            kinematic.check_passivity_identity, v_xi, K, what=uc.what),
        "kinematic.v_bounded": functools.partial(kinematic.check_v_bounded, v_xi,
                                                 values=uc.values),
        "kinematic.closed_loop": kinematic.check_closed_loop,
    }

    def labelled(fn):
        @functools.wraps(fn)
        def run():
            return dataclasses.replace(fn(), variant=uc.label)
        return run

    return {claim: labelled(fn) for claim, fn in bound.items()}


def verdicts(s, ids=None, progress=None):
    """The symbolic claims of :data:`CLAIMS` re-derived for a scenario's user controller.

    Parameters
    ----------
    s : Scenario
        With a user's K in ``controller`` (``K11``, ``K22``, ...).
    ids : iterable of str, optional
        Claim ids of :data:`CLAIMS`; default all of them.
    progress : callable, optional
        ``progress(i, n, claim_id)``, called before each check.

    Returns
    -------
    list of Verdict
        Under the contract's ids, each with the controller's label as its variant.
    """
    return run_all(list(ids) if ids else list(CLAIMS), progress=progress,
                   checks=checks(user_controller(s.controller, s.camera)))
