"""The controller of each :class:`pvs_verify.choices.Variant` as sympy expressions: its gain
matrix K and its output v_xi. The casadi Functions (:mod:`pvs_verify.functions`) and the
independent scipy loop (:mod:`pvs_verify.reference`) both take them from here.
"""

import functools

from ..choices import Gain, Output, Variant
from . import kinematic, paper

__all__ = ["gain_matrix", "passivity_output"]


@functools.cache
def gain_matrix(gain):
    """K(xi_tilde) of a :class:`~pvs_verify.choices.Gain`: (55) as printed, or (55) with the
    measured features frozen at xi_d (``kinematic.repaired_gain_matrix``)."""
    return {Gain.PRINTED: paper.K_55, Gain.AT_GOAL: kinematic.repaired_gain_matrix()}[Gain(gain)]


@functools.cache
def passivity_output(variant):
    """v_xi of a variant: J^T K xi~ (21) with its K, or (56) exactly as printed."""
    variant = Variant(variant)
    if variant.output is Output.PRINTED:
        return paper.v_56
    return kinematic.passivity_output(gain_matrix(variant.gain))
