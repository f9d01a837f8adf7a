"""Scenarios: the parameter object, its TOML file format (contract) and validation at the boundary.

Every key is optional; the defaults are the paper's Section 5 numbers and experiment 1. Units are
SI, pixels for image quantities, radians for angles. Every number must lie in its range of
:data:`pvs_verify.model.ranges.RANGES`. Every bad value raises :class:`ScenarioError` naming the
key, which the CLI prints as one line with exit code 2.

Choices the paper does not fix are marked "choice" below and listed in the README.
"""

import ast
import functools
import math
import os
import sys
from dataclasses import asdict, dataclass, field, fields, replace
from typing import Any

import numpy as np
import tomli_w

from derivations.user_formulas import ExpressionError
from derivations.user_formulas import check_formula
from derivations.user_formulas import to_sympy
from derivations.paper_numbers import (FORMULA_NAMES, GAIN_KEYS, OUTPUT_KEYS, PAPER_CAMERA,
                                       PAPER_COMPENSATION, PAPER_GAINS, PAPER_KC, PAPER_XI_D,
                                       PIONEER_MAX_SPEED, PIONEER_MAX_TURN_RATE,
                                       PIONEER_PARAMETERS)
from derivations.controller_choices import UserLaw, Variant
from derivations.quoting import number
from . import choices
from .choices import CameraModel, Dynamics, Integrator, Mode
from .geometry import STOP_MESSAGES, first_stop
from ..runtime.inputs import InputError, read_toml
from .ranges import RangeError, shown
from .ranges import check_range

__all__ = ["Scenario", "Camera", "Robot", "Target", "Controller", "Estimator", "Simulation",
           "ScenarioError", "load_scenario", "from_dict", "to_toml", "validate_initial_geometry",
           "SECTIONS", "CHOICES", "MAX_GRID_POINTS"]

class ScenarioError(ValueError):
    """A bad scenario value: ``key`` is the dotted key, the message says why."""

    def __init__(self, key: str, reason: str) -> None:
        super().__init__(f"{key}: {reason}")
        self.key = key


def _typed(section, **kinds):
    """Turn the named fields of a section into their typed values (a ``ValueError`` names the
    allowed ones), however the section was made: from a file, ``with_`` or the constructor."""
    for name, kind in kinds.items():
        object.__setattr__(section, name, kind(getattr(section, name)))


@dataclass(frozen=True)
class Camera:
    f: float = PAPER_CAMERA["f"]      # px (paper)
    D: float = PAPER_CAMERA["D"]      # m (paper: 270 * 0.63 / 850)
    image_width: float = 640.0        # px (choice): half-FOV atan(320 / 850) = 20.6 deg
    model: CameraModel = CameraModel.PAPER    # "paper" (diameter end points) or "silhouette"
    noise: float = 0.0                # px, std of Gaussian pixel noise (sampled mode)
    period: float = 1 / 30            # s, camera frame period (choice: 30 fps)
    seed: int = 0                     # noise seed

    def __post_init__(self) -> None:
        _typed(self, model=CameraModel)


@dataclass(frozen=True)
class Robot:
    pose: tuple = (0.0, 0.0, 0.0)     # x m, y m, heading rad
    velocity: tuple = (0.0, 0.0)      # v m/s, omega rad/s at t = 0
    dynamics: Dynamics = Dynamics.PIONEER3DX  # or "ideal" (mu = mu_ref)
    parameters: str = "martins2009"   # identified set of (29), see docs/conventions.md
    limits: bool = False              # saturate commands at max_v, max_omega (sampled mode)
    max_v: float = PIONEER_MAX_SPEED          # m/s (Pioneer 3-DX specification)
    max_omega: float = PIONEER_MAX_TURN_RATE  # rad/s (300 deg/s, Pioneer 3-DX specification)

    def __post_init__(self) -> None:
        _typed(self, dynamics=Dynamics)


@dataclass(frozen=True)
class Target:
    position: tuple = (1.5, 0.4)      # world m at t = 0
    velocity: tuple = (0.0, 0.0)      # world m/s, constant part
    amplitude: float = 0.0            # m, lateral sinusoid (left of the velocity) for curved paths
    period: float = 20.0              # s, period of that sinusoid


@dataclass(frozen=True)
class Controller:
    variant: Variant = Variant.PROOF  # "proof" (21), "printed" (56), or "repaired" (see choices)
    xi_d: tuple = PAPER_XI_D          # px
    gains: dict = field(default_factory=lambda: dict(PAPER_GAINS))
    Kc: tuple = PAPER_KC
    compensation: dict = field(default_factory=lambda: dict(PAPER_COMPENSATION))
    period: float = 0.1               # s, control period of the sampled mode (choice: 10 Hz)
    # A user's controller (README, "Your own controller"): formulas of K and of v_xi, and the
    # name its verdicts carry; empty: the variant's built-in K and v_xi.
    K11: str = ""
    K22: str = ""
    K12: str = ""
    K21: str = ""
    v_xi_1: str = ""
    v_xi_2: str = ""
    name: str = ""

    def __post_init__(self) -> None:
        _typed(self, variant=Variant)

    @property
    def formulas(self) -> dict[str, str]:
        """{key: formula} of the user's K and v_xi entries that are given."""
        return {k: getattr(self, k) for k in (*GAIN_KEYS, *OUTPUT_KEYS) if getattr(self, k)}

    @property
    def custom(self) -> bool:
        """Whether the controller is a user's (a K formula is given)."""
        return any(getattr(self, k) for k in GAIN_KEYS)

    @property
    def law(self) -> Variant | UserLaw:
        """The structural choice of the controller: its
        :class:`~derivations.controller_choices.Variant`,
        or for a user's controller its :class:`~derivations.controller_choices.UserLaw`."""
        if not self.custom:
            return self.variant
        return UserLaw(self.formulas, tuple(k for k in self.gains
                                                    if k not in PAPER_GAINS), self.label)

    @property
    def label(self) -> str:
        """The variant name its verdicts carry: the built-in variant's, or for a user's
        controller its ``name`` (default ``custom``)."""
        return (self.name or "custom") if self.custom else str(self.variant)


@dataclass(frozen=True)
class Estimator:
    kind: choices.EstimatorKind = choices.EstimatorKind.EXACT   # or "alpha-beta"
    alpha: float = 0.5                # choice
    beta: float = 2 * (2 - 0.5) - 4 * math.sqrt(1 - 0.5)   # Kalata's relation for alpha = 0.5

    def __post_init__(self) -> None:
        _typed(self, kind=choices.EstimatorKind)


@dataclass(frozen=True)
class Simulation:
    mode: Mode = Mode.CONTINUOUS      # or "sampled"
    integrator: Integrator = Integrator.AUTO  # continuous: "auto", "bdf", "dop853", "cvodes"
    rtol: float = 1e-9
    atol: float = 1e-11
    output_step: float = 0.05         # s

    def __post_init__(self) -> None:
        _typed(self, mode=Mode, integrator=Integrator)


@dataclass(frozen=True)
class Scenario:
    name: str = "exp1"
    duration: float = 40.0            # s
    camera: Camera = field(default_factory=Camera)
    robot: Robot = field(default_factory=Robot)
    target: Target = field(default_factory=Target)
    controller: Controller = field(default_factory=Controller)
    estimator: Estimator = field(default_factory=Estimator)
    simulation: Simulation = field(default_factory=Simulation)

    def with_(self, **sections: Any) -> "Scenario":
        """A copy with some fields of some sections replaced: ``with_(controller={"variant": ...})``."""
        updates = {}
        for name, values in sections.items():
            current = getattr(self, name)
            updates[name] = replace(current, **values) if isinstance(values, dict) else values
        return replace(self, **updates)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


SECTIONS = {"camera": Camera, "robot": Robot, "target": Target, "controller": Controller,
            "estimator": Estimator, "simulation": Simulation}
#: The allowed values of each key with a fixed set of them (the typed values of
#: :mod:`pvs_verify.model.choices`, and the identified parameter sets).
CHOICES = {"camera.model": tuple(CameraModel), "robot.dynamics": tuple(Dynamics),
           "robot.parameters": tuple(PIONEER_PARAMETERS), "controller.variant": tuple(Variant),
           "estimator.kind": tuple(choices.EstimatorKind), "simulation.mode": tuple(Mode),
           "simulation.integrator": tuple(Integrator)}
#: Most points of a run's grid (output points, or camera frames in the sampled mode): each
#: costs some hundred bytes of trajectories and signals, so 10^6 stay within half a GiB.
MAX_GRID_POINTS = 1_000_000
#: Values that earlier versions wrote, read as their replacement with a one-line note.
ALIASES = {"simulation.integrator": {"lsoda": "bdf"}}
VECTORS = {"robot.pose": 3, "robot.velocity": 2, "target.position": 2, "target.velocity": 2,
           "controller.xi_d": 2, "controller.Kc": 2}


def _number(key, value):
    """A number in the range of ``key`` (:data:`pvs_verify.model.ranges.RANGES`), as a float (an
    int
    for an integer range)."""
    try:
        return check_range(key, value)
    except RangeError as exc:
        raise ScenarioError(key, exc.reason) from None


@functools.cache
def _note_alias(key, old, new):
    """Once per process: an old value is read as its replacement."""
    sys.stderr.write(f"pvs-verify: note: {key} = {old!r} is read as {new!r} (the compiled "
                     f"LSODA port was replaced by our own BDF method; see CHANGELOG.md)\n")


def _check_value(key, value, default):
    if isinstance(value, str) and value in ALIASES.get(key, {}):
        new = ALIASES[key][value]
        _note_alias(key, value, new)
        value = new
    if key in CHOICES:
        if value not in CHOICES[key]:
            raise ScenarioError(key, f"must be one of {', '.join(CHOICES[key])}, got "
                                     f"{shown(value)}")
        return value
    if key in VECTORS:
        n = VECTORS[key]
        if not isinstance(value, (list, tuple)) or len(value) != n:
            raise ScenarioError(key, f"must be an array of {n} numbers, got {shown(value)}")
        return tuple(_number(f"{key}[{i}]", x) for i, x in enumerate(value))
    if isinstance(default, dict):
        if not isinstance(value, dict):
            raise ScenarioError(key, f"must be a table, got {shown(value)}")
        unknown = set(value) - set(default)
        if key == "controller.gains":
            unknown = {k for k in unknown if not k.isidentifier() or k in FORMULA_NAMES}
        if unknown:
            raise ScenarioError(f"{key}.{sorted(unknown)[0]}",
                                f"unknown key (expected one of {', '.join(default)})")
        out = dict(default)
        for k, x in value.items():
            out[k] = _number(f"{key}.{k}", x)
        return out
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise ScenarioError(key, f"must be true or false, got {shown(value)}")
        return value
    if isinstance(default, str):
        if not isinstance(value, str):
            raise ScenarioError(key, f"must be a string, got {shown(value)}")
        return value
    return _number(key, value)


def from_dict(doc: object, base: Scenario | None = None) -> Scenario:
    """A validated :class:`Scenario` from a parsed TOML document.

    Parameters
    ----------
    doc : dict
        Sections and keys as in a scenario file.
    base : Scenario, optional
        The scenario whose values ``doc`` overrides (default: the paper's defaults).

    Returns
    -------
    Scenario
        Choices typed (:mod:`pvs_verify.model.choices`), the geometry at t = 0 checked.

    Raises
    ------
    ScenarioError
        Naming the first bad key.
    """
    base = base or Scenario()
    if not isinstance(doc, dict):
        raise ScenarioError("<file>", "must be a TOML table")
    top = {f.name for f in fields(Scenario)}
    for key in doc:
        if key not in top:
            raise ScenarioError(key, f"unknown key (expected one of {', '.join(sorted(top))})")
    updates = {}
    for key in ("name", "duration"):
        if key in doc:
            updates[key] = _check_value(key, doc[key], getattr(base, key))
    for section, cls in SECTIONS.items():
        if section not in doc:
            continue
        table = doc[section]
        if not isinstance(table, dict):
            raise ScenarioError(section, f"must be a table, got {shown(table)}")
        current = getattr(base, section)
        known = {f.name for f in fields(cls)}
        values = {}
        for k, x in table.items():
            if k not in known:
                raise ScenarioError(f"{section}.{k}",
                                    f"unknown key (expected one of {', '.join(sorted(known))})")
            values[k] = _check_value(f"{section}.{k}", x, getattr(current, k))
        updates[section] = replace(current, **values)
    scenario = replace(base, **updates)
    _check_consistency(scenario)
    validate_initial_geometry(scenario)
    return scenario


def _check_consistency(s):
    e = s.estimator                   # alpha in (0, 2) and beta > 0: their ranges
    if not (0 < e.beta < 4 - 2 * e.alpha):
        raise ScenarioError("estimator.beta",
                            f"must be in (0, 4 - 2 alpha) = (0, {number(4 - 2 * e.alpha)}) for a "
                            f"stable filter, got {number(e.beta)}")
    if s.simulation.output_step > s.duration:
        raise ScenarioError("simulation.output_step", "must not exceed duration")
    step, keys = ((s.simulation.output_step, "duration / simulation.output_step")
                  if s.simulation.mode is Mode.CONTINUOUS else
                  (s.camera.period, "duration / camera.period"))
    points = s.duration / step
    if points > MAX_GRID_POINTS:
        raise ScenarioError(keys, f"{points:.3g} grid points; at most {MAX_GRID_POINTS:,} "
                                  f"(about {MAX_GRID_POINTS * 512 / 2 ** 30:.1f} GiB of "
                                  f"trajectories), so duration <= "
                                  f"{number(MAX_GRID_POINTS * step)} s at this step: shorten the "
                                  "run or coarsen the step")
    _check_controller(s.controller)
    if abs(s.controller.xi_d[0]) >= s.camera.image_width / 2:
        raise ScenarioError("controller.xi_d", "desired x_m lies outside the image")


def _check_controller(c):
    """A user's controller: K11 and K22 together, v_xi entries both or neither and only with K,
    variant proof, every formula inside the whitelist (:mod:`derivations.user_formulas`), and
    gain names other than the paper's only for it."""
    extra = [k for k in c.gains if k not in PAPER_GAINS]
    if not c.custom:
        if extra:
            raise ScenarioError(f"controller.gains.{extra[0]}",
                                f"unknown key (expected one of {', '.join(PAPER_GAINS)}; other "
                                "gain names only with a user's K11, K22)")
        for key in (*OUTPUT_KEYS, "name"):
            if getattr(c, key):
                raise ScenarioError(f"controller.{key}", "only with a user's K11 and K22")
        return
    for key in ("K11", "K22"):
        if not getattr(c, key):
            raise ScenarioError(f"controller.{key}", "missing: a user's K needs K11 and K22")
    if bool(c.v_xi_1) != bool(c.v_xi_2):
        missing = "v_xi_2" if c.v_xi_1 else "v_xi_1"
        raise ScenarioError(f"controller.{missing}", "missing: give v_xi_1 and v_xi_2, or neither")
    if c.variant is not Variant.PROOF:
        raise ScenarioError("controller.variant", f"must be 'proof' with a user's K (v_xi = "
                            f"J^T K xi~ or the given v_xi), got {str(c.variant)!r}")
    names = (*FORMULA_NAMES, *c.gains)
    for key, text in c.formulas.items():
        try:
            tree = check_formula(text, names)        # the whitelist, before sympy is loaded
        except ExpressionError as exc:
            raise ScenarioError(f"controller.{key}", str(exc)) from None
        camera = sorted({n.id for n in ast.walk(tree) if isinstance(n, ast.Name)} & {"f", "D"})
        if key in GAIN_KEYS and camera:
            raise ScenarioError(f"controller.{key}", f"uses {' and '.join(camera)}: an entry of "
                                "K takes the features, the goal and the gains, not the "
                                "camera's f and D (v_xi may use them)")
    from derivations.controllers import formula_symbols

    symbols = formula_symbols(list(c.gains))
    for key, text in c.formulas.items():
        try:
            to_sympy(text, symbols)           # decided after sympy's automatic evaluation
        except ExpressionError as exc:
            raise ScenarioError(f"controller.{key}", str(exc)) from None


def validate_initial_geometry(s: Scenario) -> None:
    """The target in front of the camera, inside the field of view, not touching the robot at
    t = 0: the simulator's stop rule (:func:`pvs_verify.model.geometry.first_stop`) on the features
    the scenario's camera model measures (casadi, loaded here so that importing this module stays
    light)."""
    from .casadi_functions import functions

    fn = functions()
    measure = fn.features if s.camera.model is CameraModel.PAPER else fn.silhouette
    xi, camera_xz = (np.asarray(a, dtype=float).ravel() for a in measure(
        s.robot.pose, s.target.position, [s.camera.f, s.camera.D]))
    row, code = first_stop(camera_xz, xi, s.camera.D, s.camera.image_width)
    if row is None:
        return
    dist = float(np.hypot(*camera_xz))
    reason = {2: f"z_Tmc = {number(round(camera_xz[1], 3))} m",
              3: f"distance {number(round(dist, 3))} m",
              1: f"x_m = {number(round(xi[0], 1))} px, image half-width "
                 f"{number(s.camera.image_width / 2)} px"}[code]
    raise ScenarioError("target.position", f"{STOP_MESSAGES[code]} at t = 0 ({reason})")


def load_scenario(path: str | os.PathLike[str], base: Scenario | None = None) -> Scenario:
    """Read and validate a scenario TOML file.

    Parameters
    ----------
    path : str or path-like
        The file (format: README, "Scenario files").
    base : Scenario, optional
        The scenario whose values the file's keys override (default: the paper's defaults,
        experiment 1).

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        Naming the key and the reason, for a missing, unreadable or invalid file (one that is
        not a regular file or is larger than :data:`pvs_verify.runtime.inputs.MAX_INPUT_BYTES`
        included).
    """
    try:
        doc = read_toml(path)
    except InputError as exc:
        raise ScenarioError("<file>", str(exc)) from None
    return from_dict(doc, base)


def to_toml(s: Scenario) -> str:
    """The scenario as a TOML document that :func:`load_scenario` reads back to an equal Scenario.

    Parameters
    ----------
    s : Scenario

    Returns
    -------
    str
    """
    doc: dict[str, Any] = {"name": s.name, "duration": s.duration}
    doc.update({section: asdict(getattr(s, section)) for section in SECTIONS})
    for key in (*GAIN_KEYS, *OUTPUT_KEYS, "name"):      # a built-in controller writes none
        if not doc["controller"][key]:
            del doc["controller"][key]
    return tomli_w.dumps(doc)
