"""The structural choices of a scenario as typed values (a leaf module: no sympy, no casadi).

A scenario file names them as strings; :mod:`pvs_verify.model.scenario` turns each string into one
of these members once, at the boundary, and nothing downstream compares strings. Every member is a
``str`` (``enum.StrEnum``), so it is written to TOML and JSON as its name.

A controller :class:`Variant` is data: which gain matrix K it uses (:class:`Gain`) and which
output v_xi (:class:`Output`). Code below the boundary asks a variant for these, never for its
name.
"""

import enum
import hashlib

__all__ = ["Gain", "Output", "Variant", "UserLaw", "Dynamics", "Estimator", "CameraModel", "Mode",
           "Integrator", "Structure", "COMPILED_METHODS"]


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

    def __new__(cls, value, gain, output, description):
        member = str.__new__(cls, value)
        member._value_ = value
        member.gain = gain
        member.output = output
        member.description = description
        return member

    PROOF = ("proof", Gain.PRINTED, Output.PASSIVE,
             "v_xi = J^T K xi~ (21) with K of (55): the controller of the proof")
    PRINTED = ("printed", Gain.PRINTED, Output.PRINTED,
               "v_xi of (56) exactly as printed")
    REPAIRED = ("repaired", Gain.AT_GOAL, Output.PASSIVE,
                "v_xi = J^T K_r xi~ with K_r = K of (55) frozen at xi_d, for which (19) is a "
                "storage function")

    @property
    def is_passive_output(self):
        """Whether v_xi is the passive output J^T K xi~, the identity behind (22)."""
        return self.output is Output.PASSIVE


class UserLaw(str):
    """A user's controller as a structural choice beside the :class:`Variant` members: the
    formulas of K (and of v_xi, if given) and the names of the gains the user declared (in
    declared order: after the paper's eight, they make its ``gains`` input), under a name
    ``user_<digest>`` of both (the key of its Functions and compiled libraries). Its ``label``
    (the verdicts' variant) takes no part in the name, nor do the gains' values (inputs)."""

    def __new__(cls, formulas, gain_names=(), label="custom"):
        formulas = {k: str(v) for k, v in sorted(dict(formulas).items())}
        gain_names = tuple(str(n) for n in gain_names)
        text = repr((sorted(formulas.items()), gain_names))
        law = super().__new__(cls, "user_" + hashlib.sha256(text.encode()).hexdigest()[:16])
        law.formulas, law.gain_names, law.label = formulas, gain_names, str(label)
        return law

    def __reduce__(self):
        return (UserLaw, (self.formulas, self.gain_names, self.label))

    @property
    def is_passive_output(self):
        """Whether v_xi is J^T K xi~ (no v_xi of the user's own)."""
        return "v_xi_1" not in self.formulas


class Dynamics(enum.StrEnum):
    """The robot's velocity dynamics."""

    PIONEER3DX = "pioneer3dx"             #: the dynamic model (29), states v and omega
    IDEAL = "ideal"                       #: mu = mu_ref (perfect velocity tracking)

    @property
    def n_states(self):
        """States of the velocity dynamics: (v, omega) for (29), none for the ideal robot."""
        return 2 if self is Dynamics.PIONEER3DX else 0


class Estimator(enum.StrEnum):
    """The source of the target velocity v_T used by the controller."""

    EXACT = "exact"                       #: the true v_T
    ALPHA_BETA = "alpha-beta"             #: an alpha-beta filter on the reconstructed position

    @property
    def n_states(self):
        """Observer states: position and velocity of the target (world) for the filter."""
        return 4 if self is Estimator.ALPHA_BETA else 0


class CameraModel(enum.StrEnum):
    """How the image features are measured."""

    PAPER = "paper"                       #: (4): end points of the diameter at the centre's depth
    SILHOUETTE = "silhouette"             #: the cylinder's true occluding edges


class Mode(enum.StrEnum):
    """Continuous time (the theorems' setting) or sampled data (camera frames)."""

    CONTINUOUS = "continuous"
    SAMPLED = "sampled"


class Integrator(enum.StrEnum):
    """The integration method of the continuous mode."""

    AUTO = "auto"                         #: bdf, else cvodes (no working C compiler)
    BDF = "bdf"                           #: our variable-order NDF/BDF, compiled C
    DOP853 = "dop853"                     #: our Dormand-Prince 8(5,3), compiled C
    CVODES = "cvodes"                     #: casadi's SUNDIALS CVODES

    @property
    def compiled(self):
        """Whether the method is one of our compiled C integrators."""
        return self in COMPILED_METHODS


#: The compiled methods, in the order ``auto`` prefers them.
COMPILED_METHODS = (Integrator.BDF, Integrator.DOP853)


class Structure(tuple):
    """The structural choices that select one closed-loop system (and compiled library):
    (variant or :class:`UserLaw`, dynamics, estimator, camera model)."""

    __slots__ = ()

    def __new__(cls, variant=Variant.PROOF, dynamics=Dynamics.PIONEER3DX,
                estimator=Estimator.EXACT, camera_model=CameraModel.PAPER):
        law = variant if isinstance(variant, UserLaw) else Variant(variant)
        return super().__new__(cls, (law, Dynamics(dynamics), Estimator(estimator),
                                     CameraModel(camera_model)))

    def __getnewargs__(self):
        return tuple(self)

    variant = property(lambda self: self[0])
    dynamics = property(lambda self: self[1])
    estimator = property(lambda self: self[2])
    camera_model = property(lambda self: self[3])
