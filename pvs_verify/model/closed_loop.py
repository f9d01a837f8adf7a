"""The continuous closed loop as one casadi ODE, and the object that carries it for a scenario.

:func:`system` assembles, once per :class:`~pvs_verify.model.choices.Structure`, the unicycle (1),
the dynamic model (29), the camera (4), the kinematic law (23), the dynamic compensation (30) with
mu_ref_dot by automatic differentiation along the closed loop, and the target-velocity source
(exact, or a continuous alpha-beta observer). Every formula is a Function of
:mod:`pvs_verify.model.casadi_functions`; all numbers enter as the parameter vector, so sweeps
reuse the same compiled objects.

:func:`build_loop` turns a scenario into a :class:`ClosedLoop`: the system, its initial state, its
parameter vector and output grid, built once and handed down to the integrators and the checker.
:func:`parameters` is the one conversion of a scenario's numbers into the Functions' inputs;
:class:`ParameterLayout` (:data:`PARAMETER_LAYOUT`, :func:`layout`) is the one description of
where each of them sits in the parameter vector, read by this loop, the sampled loop and the
generated C.
"""

from __future__ import annotations

import functools
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import TYPE_CHECKING, Any, NamedTuple

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from derivations.paper_numbers import COMPENSATION_NAMES, GAIN_NAMES, PIONEER_PARAMETERS
from derivations.controller_choices import UserLaw
from . import target_motion
from .choices import CameraModel, Dynamics, Integrator, Structure
from .casadi_functions import functions

if TYPE_CHECKING:
    from derivations.controller_choices import Variant
    from .scenario import Scenario

__all__ = ["ClosedLoop", "build_loop", "loop_of", "system", "plant", "structure", "parameters",
           "parameter_vector", "initial_state", "ParameterLayout", "LoopSystem", "Plant",
           "Integrals", "PARAMETER_LAYOUT", "PLANT_LAYOUT", "FUNCTION_BLOCKS", "layout",
           "layout_problems", "gain_names", "OUTPUT_NAMES", "GEOMETRY_NAMES", "INTEGRAL_NAMES"]


class ParameterLayout:
    """Ordered named blocks of a parameter vector: the one description of where each number
    sits, read by the continuous loop (:func:`system`), the sampled loop
    (:mod:`pvs_verify.compiled.sampled_loop`, which appends its own block) and the generated C
    (``pvs_params.h`` writes its offsets and sizes as defines). Read-only; equal to another
    of the same blocks.

    Attributes
    ----------
    blocks : tuple of (str, int)
        (name, length) of each block, in vector order; names are unique, lengths positive.
    names : tuple of str
        The block names, in vector order.
    lengths : tuple of int
        The block lengths, in vector order.
    size : int
        The length of the whole vector.
    slices : mapping of slice
        Each block's place in the vector, by name.
    """

    __slots__ = ("blocks", "names", "lengths", "size", "slices")
    blocks: tuple[tuple[str, int], ...]
    names: tuple[str, ...]
    lengths: tuple[int, ...]
    size: int
    slices: Mapping[str, slice]

    def __init__(self, blocks: Iterable[tuple[str, int]]) -> None:
        blocks = tuple((str(name), n) for name, n in blocks)
        names = tuple(name for name, _ in blocks)
        if len(set(names)) != len(names):
            raise ValueError(f"a parameter layout names a block twice: {list(names)}")
        bad = [f"{name} ({n})" for name, n in blocks if not (isinstance(n, int) and n > 0)]
        if bad:
            raise ValueError(f"a parameter block's length must be a positive integer: "
                             f"{', '.join(bad)}")
        ends = np.cumsum([0, *(n for _, n in blocks)]).tolist()
        for name, value in (("blocks", blocks), ("names", names),
                            ("lengths", tuple(n for _, n in blocks)), ("size", ends[-1]),
                            ("slices", MappingProxyType({
                                name: slice(a, b)
                                for name, a, b in zip(names, ends[:-1], ends[1:])}))):
            object.__setattr__(self, name, value)

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError(f"a ParameterLayout is read-only ({name})")

    def __reduce__(self) -> tuple[Any, ...]:
        return ParameterLayout, (self.blocks,)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, ParameterLayout) and other.blocks == self.blocks

    def __hash__(self) -> int:
        return hash(self.blocks)

    def __repr__(self) -> str:
        return f"ParameterLayout({self.blocks!r})"

    def __iter__(self) -> Iterator[tuple[str, int]]:
        return iter(self.blocks)

    def offset(self, name: str) -> int:
        """Where block ``name`` starts in the vector."""
        return int(self.slices[name].start)

    def length(self, name: str) -> int:
        """The length of block ``name``."""
        return dict(self.blocks)[name]

    def extended(self, *blocks: tuple[str, int]) -> ParameterLayout:
        """This layout with ``blocks`` appended."""
        return ParameterLayout((*self.blocks, *blocks))

    def with_length(self, name: str, n: int) -> ParameterLayout:
        """This layout with block ``name`` of length ``n``."""
        if name not in self.names:
            raise KeyError(name)
        return ParameterLayout(tuple((b, n if b == name else m) for b, m in self.blocks))

    def symbol(self, name: str = "p", kind: Any = ca.SX) -> Any:
        """A casadi symbol (``kind``: ``casadi.SX`` or ``casadi.MX``) of the whole vector."""
        return kind.sym(name, self.size)

    def pack(self, parts: Mapping[str, ArrayLike]) -> NDArray[np.float64]:
        """The numeric vector of ``parts`` ({block name: numbers}), in layout order.
        ``ValueError`` if a block is missing, unknown or of another length."""
        if len(parts) != len(self.names) or not all(name in parts for name in self.names):
            unknown = sorted(set(parts) - set(self.names))
            missing = [name for name in self.names if name not in parts]
            raise ValueError(f"parameter blocks do not match the layout: missing {missing}, "
                             f"unknown {unknown}")
        out = [np.asarray(parts[name], dtype=float).ravel() for name in self.names]
        for name, n, values in zip(self.names, self.lengths, out):
            if values.size != n:
                raise ValueError(f"parameter block {name!r} has {values.size} numbers, its "
                                 f"layout {n}")
        return np.concatenate(out)

    def pack_symbols(self, parts: Mapping[str, Any]) -> Any:
        """The casadi column of ``parts`` ({block name: SX or MX expression}), in layout
        order; ``ValueError`` as :meth:`pack`."""
        if set(parts) != set(self.names):
            raise ValueError(f"parameter blocks do not match the layout: {sorted(parts)}, "
                             f"expected {list(self.names)}")
        wrong = [f"{name} ({parts[name].numel()}, its layout {n})" for name, n in self.blocks
                 if parts[name].numel() != n]
        if wrong:
            raise ValueError(f"parameter blocks of another length: {', '.join(wrong)}")
        return ca.vertcat(*(parts[name] for name in self.names))

    def unpack(self, p: Any) -> dict[str, Any]:
        """The blocks of ``p`` (a numpy vector, or a casadi SX/MX column) by name: views or
        casadi slices. ``ValueError`` if ``p`` has another length."""
        n = p.numel() if hasattr(p, "numel") else len(p)
        if n != self.size:
            raise ValueError(f"a parameter vector of {n} numbers, its layout {self.size}")
        return {name: p[where] for name, where in self.slices.items()}


#: The parameter vector p of the built-in controllers; a user's controller has its own gains
#: after the paper's eight (:func:`layout`).
PARAMETER_LAYOUT = ParameterLayout((
    ("camera", 2), ("xi_d", 2), ("gains", 8), ("Kc", 2), ("theta", 6), ("compensation", 4),
    ("target", target_motion.N_PARAMETERS), ("observer", 2), ("t0", 1)))

#: The blocks passed to the Functions' inputs of the same name (:func:`layout_problems`).
FUNCTION_BLOCKS = ("camera", "xi_d", "gains", "Kc", "theta", "compensation", "mu_r")

#: The parameter vector of the robot alone (:func:`plant`): the command held, mu_r of (29), and
#: theta of (29).
PLANT_LAYOUT = ParameterLayout((("mu_r", 2), ("theta", 6)))


def layout(law: Variant | UserLaw) -> ParameterLayout:
    """The parameter layout of a controller (a Variant or a UserLaw): :data:`PARAMETER_LAYOUT`
    with ``gains`` of length 8 plus the user's own gains."""
    return _with_gains(PARAMETER_LAYOUT, len(gain_names(law)))


@functools.lru_cache(maxsize=64)
def _with_gains(blocks: ParameterLayout, n: int) -> ParameterLayout:
    return blocks.with_length("gains", n)


def layout_problems(blocks: ParameterLayout, fns: Iterable[ca.Function],
                    names: Iterable[str] = FUNCTION_BLOCKS) -> list[str]:
    """Where ``blocks`` disagrees with the Functions ``fns`` (one line each; empty: nothing):
    an input of a Function named like one of the blocks ``names`` (those the loops pass to the
    Functions' inputs of the same name) whose length differs from the block's. A block resized
    in one place is caught here before anything runs on it."""
    sizes = {name: n for name, n in blocks.blocks if name in set(names)}
    return [f"{f.name()}: input {f.name_in(i)!r} has {f.numel_in(i)} numbers, the parameter "
            f"layout {sizes[f.name_in(i)]}"
            for f in fns for i in range(f.n_in())
            if f.name_in(i) in sizes and f.numel_in(i) != sizes[f.name_in(i)]]


def gain_names(law: Variant | UserLaw) -> tuple[str, ...]:
    """The names of a controller's ``gains`` input, in order: the paper's eight, then a
    user's own in declared order."""
    return (*GAIN_NAMES, *(law.gain_names if isinstance(law, UserLaw) else ()))


OUTPUT_NAMES = ("xi", "xi_tilde", "mu", "mu_ref", "mu_r", "v_xi", "v_T", "v_T_used", "target",
                "camera_xz", "mu_ref_dot", "lambda_M")
#: The signals the geometry checks and the inequality checker need (lambda_M: lambda_min(M)).
GEOMETRY_NAMES = ("xi", "xi_tilde", "camera_xz", "lambda_M")


class Integrals(Mapping[str, NDArray[np.float64]]):
    """The running integrals of a continuous run from 0 to each output time (the integrands
    ``quad`` of :func:`system`, integrated with the state: extra states of the compiled
    integrators, or cvodes quadratures); what the passivity and L2 checks read. Also a
    read-only mapping {name: array} in the order of :data:`INTEGRAL_NAMES`. Read-only; made
    from the seven arrays in that order, or by :meth:`of_columns`.

    Attributes
    ----------
    supply : ndarray
        int v_xi^T (mu + J^-1 J_T v_T) dt, the supplied energy of (35).
    v_sq : ndarray
        int |v_xi|^2 dt.
    mu_tilde_sq : ndarray
        int |mu~|^2 dt, mu~ = mu - mu_ref (31).
    v_mu_tilde : ndarray
        int v_xi^T mu~ dt.
    xi_tilde_sq : ndarray
        int |xi~|^2 dt [px^2 s].
    w_sq : ndarray
        int |w|^2 dt, w = mu~ + J^-1 J_T (v_T - v_T used) (Section 4.6).
    v_w : ndarray
        int v_xi^T w dt.
    """

    # The seven arrays are made when first read (a run made of the compiled call's array
    # holds that array; a sweep reads most runs' integrals from the batch's arrays instead).
    __slots__ = ("_columns", "_table")
    _columns: tuple[NDArray[np.float64], ...] | None
    _table: NDArray[np.float64] | None
    supply: NDArray[np.float64]
    v_sq: NDArray[np.float64]
    mu_tilde_sq: NDArray[np.float64]
    v_mu_tilde: NDArray[np.float64]
    xi_tilde_sq: NDArray[np.float64]
    w_sq: NDArray[np.float64]
    v_w: NDArray[np.float64]

    def __init__(self, *columns: NDArray[np.float64]) -> None:
        if len(columns) != len(INTEGRAL_NAMES):
            raise TypeError(f"Integrals takes {len(INTEGRAL_NAMES)} arrays "
                            f"({', '.join(INTEGRAL_NAMES)}), got {len(columns)}")
        object.__setattr__(self, "_columns", columns)
        object.__setattr__(self, "_table", None)

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError(f"Integrals are read-only ({name})")

    def __reduce__(self) -> tuple[Any, ...]:
        return Integrals, self._all()

    def _all(self) -> tuple[NDArray[np.float64], ...]:
        """The seven arrays (the columns of the table it was made of, made on first read)."""
        columns = self._columns
        if columns is None:
            assert self._table is not None
            columns = tuple(self._table.T)
            object.__setattr__(self, "_columns", columns)
        return columns

    @classmethod
    def of_columns(cls, Q: ArrayLike) -> Integrals:
        """The record of an array whose columns are the integrals in :data:`INTEGRAL_NAMES`
        order (one row per output time)."""
        Q = np.asarray(Q, dtype=float)
        if Q.ndim != 2 or Q.shape[1] != len(INTEGRAL_NAMES):
            raise ValueError(f"integrals: {len(INTEGRAL_NAMES)} columns expected, got shape "
                             f"{Q.shape}")
        new = object.__new__(cls)
        object.__setattr__(new, "_columns", None)
        object.__setattr__(new, "_table", Q)
        return new

    def columns(self) -> NDArray[np.float64]:
        """The integrals as columns, in :data:`INTEGRAL_NAMES` order."""
        return np.column_stack(self._all())

    def __getitem__(self, name: str) -> NDArray[np.float64]:
        i = _INTEGRAL_INDEX.get(name)
        if i is None:
            raise KeyError(name)
        return self._all()[i]

    def __iter__(self) -> Iterator[str]:
        return iter(INTEGRAL_NAMES)

    def __len__(self) -> int:
        return len(INTEGRAL_NAMES)


#: The names of :class:`Integrals`, in the order of ``quad`` of :func:`system`.
INTEGRAL_NAMES: tuple[str, ...] = ("supply", "v_sq", "mu_tilde_sq", "v_mu_tilde",
                                   "xi_tilde_sq", "w_sq", "v_w")
_INTEGRAL_INDEX = {name: i for i, name in enumerate(INTEGRAL_NAMES)}


def _integral(i: int) -> property:
    """The read-only attribute of the integral ``INTEGRAL_NAMES[i]``."""
    def read(self: Integrals) -> NDArray[np.float64]:
        return self._all()[i]
    return property(read, doc=f"``{INTEGRAL_NAMES[i]}``")


for _i, _name in enumerate(INTEGRAL_NAMES):
    setattr(Integrals, _name, _integral(_i))
del _i, _name


def structure(s: Scenario) -> Structure:
    """The structural choices of a Scenario that select its :func:`system` (and compiled
    library)."""
    return Structure(s.controller.law, s.robot.dynamics, s.estimator.kind, s.camera.model)


def parameters(s: Scenario, t0: float = 0.0) -> dict[str, NDArray[np.float64]]:
    """A scenario's numbers as the named inputs of the Functions (the one place a scenario is
    turned into vectors).

    Parameters
    ----------
    s : Scenario
    t0 : float
        Time offset [s] of the target motion (a run started at t0).

    Returns
    -------
    dict of numpy arrays
        One entry per name of :data:`PARAMETER_LAYOUT`: camera [f px, D m], xi_d [px], gains of
        (55), Kc of (23), theta of (29), compensation of (32), target motion, the continuous
        alpha-beta observer gains (alpha / T, beta / T^2) and t0.
    """
    return dict(_numbers(s, t0)[0])


def _numbers(s, t0=0.0):
    """(:func:`parameters`, the vector p packed from them) of a scenario: read-only arrays,
    made once for each set of the numbers they are made of (a scenario's three settings share
    theirs, so do the loops of a sweep's scenario)."""
    c, e, cam = s.controller, s.estimator, s.camera
    return _numbers_of(cam.f, cam.D, cam.period, c.law, c.xi_d,
                       tuple(c.gains[k] for k in gain_names(c.law)), c.Kc,
                       tuple(c.compensation[k] for k in COMPENSATION_NAMES), s.robot.parameters,
                       s.target, e.alpha, e.beta, t0)


@functools.lru_cache(maxsize=256)
def _numbers_of(f, D, T, law, xi_d, gains, Kc, compensation, robot, target, alpha, beta, t0):
    parts: dict[str, Any] = {"camera": [f, D], "xi_d": xi_d, "gains": gains, "Kc": Kc,
                             "theta": PIONEER_PARAMETERS[robot], "compensation": compensation,
                             "target": target_motion.motion_parameters(target),
                             "observer": [alpha / T, beta / T ** 2], "t0": [t0]}
    out = {name: np.asarray(parts[name], dtype=float).reshape(n) for name, n in layout(law)}
    p = layout(law).pack(out)
    for a in (*out.values(), p):
        a.setflags(write=False)
    return MappingProxyType(out), p


def parameter_vector(s: Scenario, t0: float = 0.0) -> NDArray[np.float64]:
    """The numeric parameter vector p of a Scenario: :func:`parameters` in layout order."""
    return layout(s.controller.law).pack(parameters(s, t0))


class LoopSystem(NamedTuple):
    """The continuous closed loop of one structure as casadi expressions and Functions
    (:func:`system`).

    Attributes
    ----------
    structure : Structure
        The structural choices it was built for.
    layout : ParameterLayout
        The layout of ``p`` (:func:`layout` of the structure's controller).
    t, x, p : casadi.SX
        Time [s], the state (pose (1), then (v, omega) with the dynamic model (29), then the
        observer's position and velocity with the alpha-beta estimator) and the parameter
        vector.
    ode : casadi.SX
        x_dot as an expression of (t, x, p).
    quad : casadi.SX
        The integrands of :data:`INTEGRAL_NAMES` (Section 4), in that order.
    n_state : int
        The length of ``x``.
    rhs : casadi.Function
        (t, x, p) -> x_dot.
    outputs : casadi.Function
        (t, x, p) -> the signals of :data:`OUTPUT_NAMES`.
    geometry : casadi.Function
        (t, x, p) -> the signals of :data:`GEOMETRY_NAMES` (what the stop rule and the
        checker need).
    """

    structure: Structure
    layout: ParameterLayout
    t: ca.SX
    x: ca.SX
    p: ca.SX
    ode: ca.SX
    quad: ca.SX
    n_state: int
    rhs: ca.Function
    outputs: ca.Function
    geometry: ca.Function


class Plant(NamedTuple):
    """The robot alone with its command held (:func:`plant`), for the sampled-data loop.

    Attributes
    ----------
    x : casadi.SX
        The state: pose (1), then (v, omega) with the dynamic model (29).
    p : casadi.SX
        The parameters in :data:`PLANT_LAYOUT`: the held command mu_r, then theta of (29).
    ode : casadi.SX
        x_dot as an expression of (x, p).
    """

    x: ca.SX
    p: ca.SX
    ode: ca.SX


@functools.cache
def system(key: Structure = Structure()) -> LoopSystem:
    """The closed loop of a :class:`~pvs_verify.model.choices.Structure` (:class:`LoopSystem`):
    ``rhs`` (t, x, p) -> x_dot, ``outputs`` (t, x, p) -> the signals of :data:`OUTPUT_NAMES`,
    ``geometry`` (the signals of :data:`GEOMETRY_NAMES`), and the integrands ``quad`` of
    :data:`INTEGRAL_NAMES`; p in :func:`layout` of its controller."""
    key = Structure(*key)
    variant, dynamics, estimator, camera_model = key
    fn = functions()
    blocks = layout(variant)
    camera_fn = fn.silhouette if camera_model is CameraModel.SILHOUETTE else fn.features
    problems = layout_problems(blocks, (camera_fn, fn.kinematic[variant], fn.compensation,
                                        fn.dynamics, fn.lambda_min_M[variant]))
    if problems:
        raise ValueError("; ".join(problems))
    n_state = 3 + dynamics.n_states + estimator.n_states
    t, x = ca.SX.sym("t"), ca.SX.sym("x", n_state)
    p = blocks.symbol()
    q = blocks.unpack(p)
    pose = x[0:3]
    mu_state = x[3:3 + dynamics.n_states] if dynamics.n_states else None
    est = x[3 + dynamics.n_states:] if estimator.n_states else None

    tau = t + q["t0"]
    target = target_motion.position(tau, q["target"])
    v_world = ca.jtimes(target, t, ca.SX(1.0))                          # exact dp/dt
    xi, cam_xz = camera_fn(pose, target, q["camera"])
    v_T: Any = fn.world_to_camera(pose, v_world)                        # (10)
    est_dot: Any
    v_used: Any
    if est is not None:
        z = fn.reconstruct_target(pose, xi, q["camera"])
        est_dot = ca.vertcat(*fn.observer(est[0:2], est[2:4], z, q["observer"]))
        v_used = fn.world_to_camera(pose, est[2:4])
    else:
        est_dot, v_used = ca.SX(0, 1), v_T
    mu_ref, v_xi = fn.kinematic[variant](xi, q["xi_d"], v_used, q["camera"], q["gains"], q["Kc"])

    if mu_state is None:
        mu, mu_dot = mu_ref, ca.SX(0, 1)
        pose_dot = fn.unicycle(pose, mu)                                # (1)
        mu_ref_dot, mu_r = ca.SX.zeros(2), mu_ref
    else:
        mu = mu_state
        pose_dot = fn.unicycle(pose, mu)                                # (1)
        # d/dt mu_ref along the closed loop: mu_ref depends on the pose, the observer and t.
        observer = [] if est is None else [(est, est_dot)]
        depends = ca.vertcat(pose, *[e for e, _ in observer], t)
        rates = ca.vertcat(pose_dot, *[r for _, r in observer], ca.SX(1.0))
        mu_ref_dot = ca.jtimes(mu_ref, depends, rates)
        mu_r = fn.compensation(mu, mu_ref, mu_ref_dot, q["theta"], q["compensation"])   # (30)
        mu_dot = fn.dynamics(mu, mu_r, q["theta"])                                      # (29)
    ode = ca.vertcat(pose_dot, mu_dot, est_dot)
    lam = fn.lambda_min_M[variant](xi, q["xi_d"], q["gains"], q["camera"])
    signals = [xi, xi - q["xi_d"], mu, mu_ref, mu_r, v_xi, v_T, v_used, target, cam_xz, mu_ref_dot,
               lam]
    # Integrands of the passivity and L2 inequalities (Section 4), integrated as quadratures.
    feedforward = fn.feedforward(xi, q["camera"])                       # J^-1 J_T
    mu_tilde = mu - mu_ref                                              # (31)
    w = mu_tilde + feedforward @ (v_T - v_used)                         # Section 4.6
    xi_tilde = xi - q["xi_d"]
    quad = ca.vertcat(ca.dot(v_xi, mu + feedforward @ v_T), ca.dot(v_xi, v_xi),
                      ca.dot(mu_tilde, mu_tilde), ca.dot(v_xi, mu_tilde),
                      ca.dot(xi_tilde, xi_tilde), ca.dot(w, w), ca.dot(v_xi, w))
    return LoopSystem(
        structure=key, layout=blocks, t=t, x=x, p=p, ode=ode, quad=quad, n_state=n_state,
        rhs=ca.Function("closed_loop", [t, x, p], [ode], ["t", "x", "p"], ["x_dot"]),
        outputs=ca.Function("signals", [t, x, p], signals, ["t", "x", "p"], list(OUTPUT_NAMES)),
        geometry=ca.Function("geometry", [t, x, p], [xi, xi - q["xi_d"], cam_xz, lam],
                             ["t", "x", "p"], list(GEOMETRY_NAMES)))


@functools.cache
def plant(dynamics: Dynamics) -> Plant:
    """The robot alone with its command held, for the sampled-data loop (:class:`Plant`):
    state pose (1) (and (v, omega) with the dynamic model (29)), p in :data:`PLANT_LAYOUT`
    (mu_r, theta)."""
    fn = functions()
    problems = layout_problems(PLANT_LAYOUT, (fn.dynamics,))
    if problems:
        raise ValueError("; ".join(problems))
    x, p = ca.SX.sym("x", 3 + dynamics.n_states), PLANT_LAYOUT.symbol()
    q = PLANT_LAYOUT.unpack(p)
    mu_cmd, theta = q["mu_r"], q["theta"]
    mu = x[3:5] if dynamics.n_states else mu_cmd
    pose_dot = fn.unicycle(x[0:3], mu)                                  # (1)
    ode = ca.vertcat(pose_dot, fn.dynamics(mu, mu_cmd, theta)) if dynamics.n_states else pose_dot
    return Plant(x=x, p=p, ode=ode)


def initial_state(s: Scenario) -> NDArray[np.float64]:
    """Robot pose, then (v, omega) with the Pioneer dynamics, then the observer (target at its
    reconstructed position, velocity 0) with the alpha-beta estimator."""
    parts = [list(s.robot.pose)]
    if s.robot.dynamics.n_states:
        parts.append(list(s.robot.velocity))
    if s.estimator.kind.n_states:
        parts.append([*s.target.position, 0.0, 0.0])
    return np.concatenate(parts).astype(float)


@dataclass(frozen=True, eq=False)
class ClosedLoop:
    """One scenario's closed loop, built once (:func:`build_loop`) and handed to the integrators
    and the checker.

    Attributes
    ----------
    scenario : Scenario
    structure : Structure
        Selects :attr:`system` (and the compiled library).
    system : LoopSystem
        :func:`system` of the structure.
    x0 : ndarray
        Initial state (:func:`initial_state`).
    parts : dict
        The scenario's numbers by input name (:func:`parameters`).
    p : ndarray
        The parameter vector (``parts`` in layout order).
    grid : ndarray
        Output times 0, dt, ..., duration [s].
    rtol, atol : float
        Tolerances of the integration.
    resolved : (Integrator, dict) or None
        The method ``simulation.integrator`` resolves to and its note, once resolved
        (``simulation.resolve_method``); None: resolved at every run.
    """

    scenario: Scenario
    structure: Structure
    system: LoopSystem
    x0: NDArray[np.float64]
    parts: dict[str, NDArray[np.float64]]
    p: NDArray[np.float64]
    grid: NDArray[np.floating[Any]]
    rtol: float
    atol: float
    resolved: tuple[Integrator, dict[str, Any]] | None = None

    @property
    def n_state(self) -> int:
        return self.system.n_state

    def tightened(self, factor: float) -> ClosedLoop:
        """The same loop with both tolerances divided by ``factor``.

        Parameters
        ----------
        factor : float
            What rtol and atol are divided by.

        Returns
        -------
        ClosedLoop
            The tightened copy.
        """
        # The fields copied as they are (a ClosedLoop checks nothing when made): replace()
        # would run __init__, a share of a sweep's time (two loops a setting and scenario).
        new = object.__new__(type(self))
        new.__dict__.update(self.__dict__, rtol=self.rtol / factor, atol=self.atol / factor)
        return new

    def starting_at(self, t0: float) -> NDArray[np.float64]:
        """The parameter vector of the loop restarted at time ``t0`` [s].

        Parameters
        ----------
        t0 : float
            The time [s] the restarted loop starts at.

        Returns
        -------
        numpy.ndarray
            A copy of ``p`` whose last entry is ``t0``.
        """
        p = self.p.copy()
        p[self.system.layout.slices["t0"]] = t0
        return p


def loop_of(s: Scenario | ClosedLoop) -> ClosedLoop:
    """``s`` itself if it is a :class:`ClosedLoop`, else the loop of the scenario ``s``
    (:func:`build_loop`): for the functions that accept either."""
    return s if isinstance(s, ClosedLoop) else build_loop(s)


def build_loop(s: Scenario, resolved: tuple[Integrator, dict[str, Any]] | None = None
               ) -> ClosedLoop:

    """The :class:`ClosedLoop` of a scenario in the continuous mode, built once.

    Parameters
    ----------
    s : Scenario
    resolved : (Integrator, dict), optional
        ``simulation.integrator`` resolved already (``ClosedLoop.resolved``).

    Returns
    -------
    ClosedLoop
        The system of its structure (unicycle (1), camera (4), kinematic law (23), dynamics
        (29) with compensation (30), target-velocity source), initial state, parameters and
        output grid, at the scenario's tolerances.
    """
    key = structure(s)
    dt = s.simulation.output_step
    n_total = int(round(s.duration / dt))
    parts, p = _numbers(s)
    return ClosedLoop(scenario=s, structure=key, system=system(key), x0=initial_state(s),
                      parts=dict(parts), p=p, grid=_grid(n_total, dt), rtol=s.simulation.rtol,
                      atol=s.simulation.atol, resolved=resolved)


@functools.lru_cache(maxsize=64)
def _grid(n_total, dt):
    """The output grid of ``n_total`` steps of ``dt`` [s] (read-only: loops share it)."""
    grid = np.arange(n_total + 1) * dt
    grid.setflags(write=False)
    return grid
