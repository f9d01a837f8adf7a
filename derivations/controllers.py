"""A controller as sympy expressions: its gain matrix K and its output v_xi. A controller is
one of the three built-in :class:`derivations.controller_choices.Variant` members (K and v_xi from
the printed forms) or a user's :class:`derivations.controller_choices.UserLaw` (from its formulas,
:mod:`.custom`); :func:`matrices` is the one place either becomes (K, v_xi), and everything
downstream (the casadi Functions of :mod:`pvs_verify.model.casadi_functions`, the generated C, the
claims of (19)-(24) re-derived by :mod:`.custom`) treats the four alike. The independent scipy loop
(:mod:`pvs_verify.numeric.scipy_reference`) takes the built-in ones from here too.
"""

import functools
from collections.abc import Iterable

import sympy as sp

from .controller_choices import Gain, Output, UserLaw, Variant
from .user_formulas import to_sympy
from .paper_numbers import PAPER_GAINS
from . import kinematic, paper, symbols

__all__ = ["gain_matrix", "variant_output", "matrices", "formula_symbols", "law_matrices"]


@functools.cache
def gain_matrix(gain: Gain | str) -> sp.Matrix:
    """K(xi_tilde) of a :class:`~derivations.controller_choices.Gain`: (55) as printed, or (55)
    with the
    measured features frozen at xi_d (``kinematic.repaired_gain_matrix``)."""
    return {Gain.PRINTED: paper.K_55, Gain.AT_GOAL: kinematic.repaired_gain_matrix()}[Gain(gain)]


@functools.cache
def variant_output(variant: Variant | str) -> sp.Matrix:
    """v_xi of a variant: J^T K xi~ (21) with its K, or (56) exactly as printed."""
    variant = Variant(variant)
    if variant.output is Output.PRINTED:
        return paper.v_56
    return kinematic.passivity_output(gain_matrix(variant.gain))


def matrices(law: Variant | UserLaw | str) -> tuple[sp.ImmutableMatrix, sp.ImmutableMatrix]:
    """(K, v_xi) of a controller, a :class:`~derivations.controller_choices.Variant` or a
    :class:`~derivations.controller_choices.UserLaw`, as sympy matrices (2x2 and 2x1)."""
    if isinstance(law, UserLaw):
        return law_matrices(law)
    variant = Variant(law)
    return sp.ImmutableMatrix(gain_matrix(variant.gain)), \
        sp.ImmutableMatrix(variant_output(variant))


_FIXED = {"x_m": symbols.x_m, "d_m": symbols.d_m, "xi_tilde_1": symbols.e1,
          "xi_tilde_2": symbols.e2, "xi_d1": symbols.xd1, "xi_d2": symbols.xd2, "f": symbols.f,
          "D": symbols.D}
_PAPER_GAIN_SYMBOLS = dict(zip(PAPER_GAINS, symbols.kinematic_gains()))


def formula_symbols(gain_names: Iterable[str]) -> dict[str, sp.Symbol]:
    """{name: sympy Symbol} of everything a controller formula may use: the features, errors,
    goal, f and D, and the gains ``gain_names`` (the paper's by their symbols, a user's as new
    positive symbols)."""
    return {**_FIXED, **{name: _PAPER_GAIN_SYMBOLS.get(name) or sp.Symbol(name, positive=True)
                         for name in gain_names}}


def law_matrices(law: UserLaw) -> tuple[sp.ImmutableMatrix, sp.ImmutableMatrix]:
    """(K, v_xi) of a :class:`~derivations.controller_choices.UserLaw` as sympy matrices (2x2,
    2x1), its own gains as positive symbols (:func:`formula_symbols`); v_xi is J^T K xi~ (21)
    unless the law
    gives one."""
    names = formula_symbols([*PAPER_GAINS, *law.gain_names])

    def parse(key: str) -> sp.Expr:
        text = law.formulas.get(key)
        return to_sympy(text, names) if text else sp.Integer(0)

    K = sp.ImmutableMatrix([[parse("K11"), parse("K12")], [parse("K21"), parse("K22")]])
    v_xi = (sp.ImmutableMatrix([parse("v_xi_1"), parse("v_xi_2")])
            if not law.is_passive_output
            else sp.ImmutableMatrix(kinematic.passivity_output(sp.Matrix(K))))
    return K, v_xi
