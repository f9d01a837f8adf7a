"""The structural choices of a scenario besides its controller, as typed values (a leaf
module: no sympy, no casadi): the robot's dynamics, the estimator of the target's velocity, the
camera model, the mode, the integrator, and the :class:`Structure` of one closed loop. The
controller choices are :mod:`derivations.controller_choices`.

A scenario file names them as strings; :mod:`pvs_verify.model.scenario` turns each string into
one of these members once, at the boundary, and nothing downstream compares strings. Every
member is a ``str`` (``enum.StrEnum``), so it is written to TOML and JSON as its name.
"""

import enum
from typing import Any

from derivations.controller_choices import UserLaw, Variant

__all__ = ["Dynamics", "EstimatorKind", "CameraModel", "Mode", "Integrator", "Structure",
           "COMPILED_METHODS"]


class Dynamics(enum.StrEnum):
    """The robot's velocity dynamics."""

    PIONEER3DX = "pioneer3dx"             #: the dynamic model (29), states v and omega
    IDEAL = "ideal"                       #: mu = mu_ref (perfect velocity tracking)

    @property
    def n_states(self) -> int:
        """States of the velocity dynamics: (v, omega) for (29), none for the ideal robot."""
        return 2 if self is Dynamics.PIONEER3DX else 0


class EstimatorKind(enum.StrEnum):
    """The source of the target velocity v_T used by the controller."""

    EXACT = "exact"                       #: the true v_T
    ALPHA_BETA = "alpha-beta"             #: an alpha-beta filter on the reconstructed position

    @property
    def n_states(self) -> int:
        """Observer states: position and velocity of the target (world) for the filter."""
        return 4 if self is EstimatorKind.ALPHA_BETA else 0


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
    def compiled(self) -> bool:
        """Whether the method is one of our compiled C integrators."""
        return self in COMPILED_METHODS


#: The compiled methods, in the order ``auto`` prefers them.
COMPILED_METHODS = (Integrator.BDF, Integrator.DOP853)


class Structure(tuple):
    """The structural choices that select one closed-loop system (and compiled library):
    (variant or :class:`UserLaw`, dynamics, estimator, camera model)."""

    __slots__ = ()

    def __new__(cls, variant: Variant | UserLaw | str = Variant.PROOF,
                dynamics: Dynamics | str = Dynamics.PIONEER3DX,
                estimator: EstimatorKind | str = EstimatorKind.EXACT,
                camera_model: CameraModel | str = CameraModel.PAPER) -> "Structure":
        law = variant if isinstance(variant, UserLaw) else Variant(variant)
        return super().__new__(cls, (law, Dynamics(dynamics), EstimatorKind(estimator),
                                     CameraModel(camera_model)))

    def __getnewargs__(self) -> tuple[Any, ...]:

        return tuple(self)

    variant = property(lambda self: self[0])
    dynamics = property(lambda self: self[1])
    estimator = property(lambda self: self[2])
    camera_model = property(lambda self: self[3])
