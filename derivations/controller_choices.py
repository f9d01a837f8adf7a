"""The controller choices: which gain matrix K a controller uses (:class:`Gain`), which
output v_xi (:class:`Output`), the built-in controllers (:class:`Variant`) and a user's
(:class:`UserLaw`). Plain values, no sympy: a scenario file names them as strings and
:mod:`pvs_verify.model.scenario` turns each string into one of these once, at the boundary.

A controller :class:`Variant` is data: which gain matrix K it uses and which output v_xi. Code
below the boundary asks a variant for these, never for its name.
"""

import enum
import hashlib
from collections.abc import Iterable, Mapping
from typing import Any

__all__ = ["Gain", "Output", "Variant", "UserLaw"]


class Gain(enum.StrEnum):
    """The gain matrix K(xi_tilde) of a controller."""

    PRINTED = "(55)"                      #: K of (55) as printed
    AT_GOAL = "(55) at xi_d"              #: (55) with the measured features frozen at xi_d


class Output(enum.StrEnum):
    """The controller's output v_xi, the input of the kinematic law (23)."""

    PASSIVE = "J^T K xi~ (21)"            #: the passive output of the vision system
    PRINTED = "(56)"                      #: the explicit form printed in Section 5


class Variant(enum.StrEnum):
    """A controller: its name (the verdicts' label), its K and its v_xi."""

    gain: Gain
    output: Output
    description: str

    # A member is made of (value, gain, output, description); a call with the value alone,
    # Variant("proof"), is a lookup, which mypy reads as a call of __new__: hence *details
    # (gain, output, description).
    def __new__(cls, value: str, *details: Any) -> "Variant":
        member = str.__new__(cls, value)
        member._value_ = value
        member.gain, member.output, member.description = details
        return member

    PROOF = ("proof", Gain.PRINTED, Output.PASSIVE,
             "v_xi = J^T K xi~ (21) with K of (55): the controller of the proof")
    PRINTED = ("printed", Gain.PRINTED, Output.PRINTED,
               "v_xi of (56) exactly as printed")
    REPAIRED = ("repaired", Gain.AT_GOAL, Output.PASSIVE,
                "v_xi = J^T K_r xi~ with K_r = K of (55) frozen at xi_d, for which (19) is a "
                "storage function")

    @property
    def is_passive_output(self) -> bool:
        """Whether v_xi is the passive output J^T K xi~, the identity behind (22)."""
        return self.output is Output.PASSIVE


class UserLaw(str):
    """A user's controller as a structural choice beside the :class:`Variant` members: the
    formulas of K (and of v_xi, if given) and the names of the gains the user declared (in
    declared order: after the paper's eight, they make its ``gains`` input), under a name
    ``user_<digest>`` of both (the key of its Functions and compiled libraries). Its ``label``
    (the verdicts' variant) takes no part in the name, nor do the gains' values (inputs)."""

    formulas: dict[str, str]
    gain_names: tuple[str, ...]
    label: str

    def __new__(cls, formulas: Mapping[str, Any], gain_names: Iterable[str] = (),
                label: str = "custom") -> "UserLaw":
        formulas = {k: str(v) for k, v in sorted(dict(formulas).items())}
        gain_names = tuple(str(n) for n in gain_names)
        text = repr((sorted(formulas.items()), gain_names))
        law = super().__new__(cls, "user_" + hashlib.sha256(text.encode()).hexdigest()[:16])
        law.formulas, law.gain_names, law.label = formulas, gain_names, str(label)
        return law

    def __reduce__(self) -> tuple[type["UserLaw"], tuple[dict[str, str], tuple[str, ...], str]]:
        return (UserLaw, (self.formulas, self.gain_names, self.label))

    @property
    def is_passive_output(self) -> bool:
        """Whether v_xi is J^T K xi~ (no v_xi of the user's own)."""
        return "v_xi_1" not in self.formulas
