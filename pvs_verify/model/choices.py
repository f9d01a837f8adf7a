"""The structural choices of a scenario besides its controller, as typed values (a leaf
module: no sympy, no casadi): the robot's dynamics, the estimator of the target's velocity, the
camera model, the mode, the integrator, the table of our compiled integrators
(:data:`COMPILED_METHODS`, one :class:`CompiledMethod` record each) and the :class:`Structure` of
one closed loop. The controller choices are :mod:`derivations.controller_choices`.

A scenario file names them as strings; :mod:`pvs_verify.model.scenario` turns each string into
one of these members once, at the boundary, and nothing downstream compares strings. Every
member is a ``str`` (``enum.StrEnum``), so it is written to TOML and JSON as its name.
"""

import dataclasses
import enum
from typing import Any

from derivations.controller_choices import UserLaw, Variant

__all__ = ["Dynamics", "EstimatorKind", "CameraModel", "Mode", "Integrator", "Structure",
           "CompiledMethod", "COMPILED_METHODS"]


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


@dataclasses.dataclass(frozen=True)
class CompiledMethod:
    """One of our compiled integrators: everything the build, the run and the checker need to
    know of it, besides its C (in ``pvs_verify/compiled/csrc``).

    Attributes
    ----------
    method : Integrator
        Its member, the name a scenario's ``simulation.integrator`` gives.
    sources : tuple of str
        Its C files in ``csrc``, copied beside the generated system: the first is compiled with
        it (the driver), the others are headers the driver includes.
    entry : str
        The driver's function that integrates a loop on its output grid.
    stats : tuple of str
        The names of the counters the driver writes, in the order of its ``stats`` array.
    needs_jacobian : bool
        Whether the driver calls ``pvs_jacobian``, the Jacobian of the right-hand side compiled
        with it.
    independent : Integrator
        The compiled method that confirms a ``fail`` of this one (another algorithm, so that
        its error is not the same).
    coefficients : str
        The header of coefficients the driver includes, written by
        ``pvs_verify.compiled.integrators.tables`` (a file of that name in
        ``$PVS_VERIFY_CSRC`` replaces it); empty: none.
    """

    method: Integrator
    sources: tuple[str, ...]
    entry: str
    stats: tuple[str, ...]
    needs_jacobian: bool
    independent: Integrator
    coefficients: str = ""


#: The table of our compiled integrators: one record each, in the order ``auto`` prefers them.
#: Adding an integrator is one member of :class:`Integrator`, one record here and its C.
COMPILED_METHODS = {record.method: record for record in (
    CompiledMethod(Integrator.BDF, ("bdf.c", "pvs_hook.h", "pvs_status.h"), "pvs_integrate_bdf",
                   ("nsteps", "nfev", "njev", "nlu", "nreject", "order"), needs_jacobian=True,
                   independent=Integrator.DOP853),
    CompiledMethod(Integrator.DOP853, ("dop853.c", "pvs_hook.h", "pvs_status.h"), "pvs_integrate",
                   ("nsteps", "nfev", "nreject", "stiff"), needs_jacobian=False,
                   independent=Integrator.BDF, coefficients="dop853_tables.h"),
)}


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
