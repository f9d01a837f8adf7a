"""The specification of ``pvs-verify repair`` (docs/repair.md), resolved once, at
load time, into frozen records: :class:`RepairSpec` of one structure and its sections
(:class:`ProofSpec`, :class:`PerformanceSpec`, :class:`SearchSpec`, :class:`RobustnessSpec`),
each field carrying its rule (type, range and unit) as metadata; a file naming several
structures gives one spec per structure. Also the structures it can name (built-in variants,
``radial``, a scenario's controller), and the base scenario and gain vector of a structure.
A bad key or value is a :class:`SpecError` naming it.
"""

import dataclasses
import math
import os
from collections.abc import Callable, Iterable, Mapping
from typing import Any

from derivations.paper_numbers import COMPENSATION_NAMES
from derivations.controller_choices import Variant
from ..runtime.inputs import InputError, read_toml
from .numeric_claims import NUMERIC_IDS
from .ranges import shown
from .scenario import Scenario

__all__ = ["COMMANDS_BOUNDED", "DEFAULT_SPEC", "STRUCTURES", "SEARCH_GAINS", "EXTRA_CLAIMS", "PREFILTER_PARAMETERS",
           "OTHER_PARAMETERS", "SpecError",
           "RepairSpec", "ProofSpec", "PerformanceSpec", "SearchSpec", "RobustnessSpec",
           "spec_from", "load_spec", "as_list", "structure_base", "unknown_gains", "with_gains",
           "searched_values"]


#: The id of the claim that the commands of (30) stay within the spec's limits by construction
#: (decided by :mod:`pvs_verify.numeric.commands_bounded`): a repair's proof obligation, not
#: one of the default run's claims.
COMMANDS_BOUNDED = "kinematic.commands_bounded"

#: Structures besides the built-in variants, as a user's controller (formulas, own gains):
#: ``radial``, K = k1 diag(1/s1^2, 1/s2^2) / (a1 + (xi~1/s1)^2 + (xi~2/s2)^2)^1.5, a function
#: of one weighted norm of xi~ (examples/radial_controller.toml): (19) is a storage function
#: of xi~ and v_xi is bounded over all features, so it meets the proof obligations.
STRUCTURES: dict[str, dict[str, Any]] = {
    "radial": {"K11": "k1/(s1**2*(a1 + (xi_tilde_1/s1)**2 + (xi_tilde_2/s2)**2)**1.5)",
               "K22": "k1/(s2**2*(a1 + (xi_tilde_1/s1)**2 + (xi_tilde_2/s2)**2)**1.5)",
               "gains": {"s1": 100.0, "s2": 50.0}, "name": "radial"},
}
#: ``radial_prefiltered``: ``radial`` with the reference prefilter on, its bounds chosen so
#: that the exact bound of (30) on |mu_r| fits the default spec (kinematic.commands_bounded:
#: |v_r| <= 0.684 m/s, |omega_r| <= 1.472 rad/s with the paper's l_v = 0.01).
STRUCTURES["radial_prefiltered"] = {
    **STRUCTURES["radial"], "name": "radial_prefiltered",
    "prefilter_v": 0.55, "prefilter_omega": 1.1, "prefilter_a_v": 0.5, "prefilter_a_omega": 1.0}
#: The prefilter's parameters, which a search may scale or the structure fixes.
PREFILTER_PARAMETERS = ("prefilter_v", "prefilter_omega", "prefilter_a_v", "prefilter_a_omega")


_RADIAL_GAINS = ("k1", "a1", "s1", "s2", "Kc_1", "l_v", "k_v")
_OTHER_GAINS = ("k1", "k2")
#: The gains a search scales where the spec names none: for ``radial`` its K's, Kc_1 and the
#: velocity compensation's; for the others the paper's k1, k2.
#: For ``radial_prefiltered`` the same without l_v: |l_v| enters the bound of |v_r| whole.
_PREFILTERED_GAINS = tuple(g for g in _RADIAL_GAINS if g != "l_v")
SEARCH_GAINS = {"radial": list(_RADIAL_GAINS), "radial_prefiltered": list(_PREFILTERED_GAINS)}
#: Proof obligations a structure adds to the default ones where the spec names none: the
#: prefiltered structure's commands bounded by construction.
EXTRA_CLAIMS = {"radial_prefiltered": (COMMANDS_BOUNDED,)}


class SpecError(ValueError):
    """A bad specification: ``key`` and a one-line message."""

    def __init__(self, key: str, message: str) -> None:
        super().__init__(f"{key}: {message}")


def _finite(x):
    """Whether a number is a finite float (an integer too large for a float is not)."""
    try:
        return math.isfinite(x)
    except OverflowError:
        return False


# ------------------------------------------------------------------ the rules of the fields
# Each field of a section carries its rule as metadata: "count" (an integer from ``low``),
# "number" (a finite number in an interval, with its unit), "names" (a non-empty array of
# words, each one of ``known()`` where it is given: a structure's gains are checked against
# its base, unknown_gains), "experiments" (a non-empty array of experiment numbers), "choices"
# (one of a tuple of words).

def _count(low: int, doc: str) -> dict[str, Any]:
    return {"kind": "count", "low": low, "doc": doc}


def _number(doc: str, unit: str = "", low: float = 0.0, low_closed: bool = False,
            high: float = math.inf, high_closed: bool = False) -> dict[str, Any]:
    return {"kind": "number", "low": low, "low_closed": low_closed, "high": high,
            "high_closed": high_closed, "unit": unit, "doc": doc}


def _names(known: Callable[[], Iterable[str]] | None, what: str, doc: str) -> dict[str, Any]:
    return {"kind": "names", "known": known, "what": what, "doc": doc}


def _choices(words: tuple[str, ...], doc: str) -> dict[str, Any]:
    return {"kind": "choices", "choices": words, "doc": doc}


def _interval(m):
    left = "[" if m["low_closed"] else "("
    right = "]" if m["high_closed"] else ")"
    high = "inf" if m["high"] == math.inf else f"{m['high']:g}"
    return f"{left}{m['low']:g}, {high}{right}"


def _resolved(key: str, value: object, m: Mapping[str, Any]) -> Any:
    """``value`` of the field ``key`` with rule ``m``, checked and in its resolved type."""
    kind = m["kind"]
    if kind == "choices":
        if not isinstance(value, str) or value not in m["choices"]:
            raise SpecError(key, f"must be one of {', '.join(map(repr, m['choices']))}, got "
                                 f"{shown(value)}")
        return value
    if kind in ("names", "experiments"):
        if isinstance(value, (list, tuple)) and value and all(
                (isinstance(v, str) if kind == "names" else
                 isinstance(v, int) and not isinstance(v, bool)) for v in value):
            items = tuple(value)
        elif not isinstance(value, (list, tuple)) or not value:
            raise SpecError(key, f"must be a non-empty array, got {shown(value)}")
        else:
            bad = next(v for v in value if not (isinstance(v, str) if kind == "names" else
                                               isinstance(v, int) and not isinstance(v, bool)))
            raise SpecError(key, f"must hold {'strings' if kind == 'names' else 'integers'}, "
                                 f"got {shown(bad)}")
        if kind == "experiments":
            for n in items:
                if n not in (1, 2, 3):
                    raise SpecError(key, f"experiments are 1, 2, 3; got {n!r}")
        elif m["known"] is not None:
            known = tuple(m["known"]())
            for name in items:
                if name not in known:
                    raise SpecError(key, f"unknown {m['what']} {name!r} (one of "
                                         f"{', '.join(known)})")
        if len(set(items)) != len(items):
            raise SpecError(key, "names an entry twice")
        return items
    if kind == "count":
        if isinstance(value, bool) or not isinstance(value, int) or value < m["low"]:
            raise SpecError(key, f"must be an integer >= {m['low']}, got {shown(value)}")
        return value
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not _finite(value):
        raise SpecError(key, f"must be a finite number, got {shown(value)}")
    low_ok = value >= m["low"] if m["low_closed"] else value > m["low"]
    high_ok = value <= m["high"] if m["high_closed"] else value < m["high"]
    if not (low_ok and high_ok):
        unit = f" {m['unit']}" if m["unit"] else ""
        if m["high"] == math.inf:
            raise SpecError(key, f"must be {'>=' if m['low_closed'] else '>'} {m['low']:g}"
                                 f"{unit}, got {shown(value)}")
        raise SpecError(key, f"must be in {_interval(m)}{unit}, got {shown(value)}")
    return float(value)


class _Section:
    """A section of the specification: frozen, every field checked and resolved when made
    (``dataclasses.replace`` and :meth:`RepairSpec.with_` check again)."""

    #: The section's name in the TOML file.
    NAME = ""

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):              # type: ignore[arg-type]
            if f.metadata:
                value = _resolved(f"{self.NAME}.{f.name}", getattr(self, f.name), f.metadata)
                object.__setattr__(self, f.name, value)

    def to_dict(self) -> dict[str, Any]:
        """The section as its TOML table (arrays as lists)."""
        return {f.name: list(v) if isinstance(v := getattr(self, f.name), tuple) else v
                for f in dataclasses.fields(self)}      # type: ignore[arg-type]


def _controller_claims():
    from derivations.controller_claims import CONTROLLER_CLAIM_IDS

    return (*CONTROLLER_CLAIM_IDS, COMMANDS_BOUNDED)


@dataclasses.dataclass(frozen=True)
class ProofSpec(_Section):
    """The proof obligations.

    Attributes
    ----------
    claims : tuple of str
        Claims of (19)-(24) (:data:`derivations.controller_claims.CONTROLLER_CLAIM_IDS`),
        decided symbolically for the structure, and ``kinematic.commands_bounded`` (the exact
        bound of the commands of (30) within ``performance.max_v`` and ``max_omega`` over the
        family's stated ranges): each must ``pass``. In a file naming none, a structure of
        :data:`EXTRA_CLAIMS` adds its own to the default ones.
    """

    NAME = "proof"
    claims: tuple[str, ...] = dataclasses.field(
        default=("kinematic.storage", "kinematic.passivity_identity", "kinematic.v_bounded",
                 "kinematic.closed_loop"),
        metadata=_names(_controller_claims, "claim", "claims of (19)-(24) that must pass"))


@dataclasses.dataclass(frozen=True)
class PerformanceSpec(_Section):
    """The performance at camera rate, judged on the true features of sampled runs (camera
    fps, control rate with zero-order hold, pixel noise, alpha-beta estimate, Pioneer 3-DX
    dynamics, the robot's command limits).

    Attributes
    ----------
    experiments : tuple of int
        The experiments (1, 2, 3) each candidate must meet.
    camera_fps : float
        Camera frames per second [1/s].
    control_hz : float
        Control rate [Hz].
    noise_px : float
        Standard deviation of the pixel noise [px].
    settle_s : float
        From this time on every |xi~_i| <= ``error_px`` [s].
    error_px : float
        The settled feature error [px].
    max_v : float
        Bound of the linear command |v| [m/s].
    max_omega : float
        Bound of the angular command |omega| [rad/s].
    seed : int
        Seed of the pixel noise: of the experiments' runs, and with the sweep's seed and the
        index, of each family scenario's own stream (:func:`pvs_verify.studies.repair.noise_seed`).
    """

    NAME = "performance"
    experiments: tuple[int, ...] = dataclasses.field(
        default=(1, 2, 3), metadata={"kind": "experiments", "doc": "experiments to meet"})
    camera_fps: float = dataclasses.field(default=30.0, metadata=_number(
        "camera frames per second", "1/s", high=10000.0, high_closed=True))
    control_hz: float = dataclasses.field(default=10.0, metadata=_number(
        "control rate", "Hz", high=10000.0, high_closed=True))
    noise_px: float = dataclasses.field(default=1.0, metadata=_number(
        "pixel noise (standard deviation)", "px", low_closed=True, high=100.0,
        high_closed=True))
    settle_s: float = dataclasses.field(default=15.0, metadata=_number(
        "settling time", "s", high=1000.0, high_closed=True))
    error_px: float = dataclasses.field(default=5.0, metadata=_number(
        "settled feature error", "px", high=1000.0, high_closed=True))
    max_v: float = dataclasses.field(default=0.7, metadata=_number(
        "bound of |v|", "m/s", high=100.0, high_closed=True))
    max_omega: float = dataclasses.field(default=1.5, metadata=_number(
        "bound of |omega|", "rad/s", high=100.0, high_closed=True))
    seed: int = dataclasses.field(default=0, metadata=_count(0, "seed of the pixel noise"))


@dataclasses.dataclass(frozen=True)
class SearchSpec(_Section):
    """The gain search: differential evolution over log10 factors of ``gains``.

    Attributes
    ----------
    gains : tuple of str
        The gains searched (of K, ``Kc_1``, ``Kc_2`` or a compensation parameter); in a
        file, where none are named, the structure's own (:data:`SEARCH_GAINS`).
    decades : float
        Each factor lies in [10**-decades, 10**decades].
    seed : int
        Seed of the search (and, apart, of its training scenarios).
    maxiter : int
        Generations after the first.
    popsize : int
        Candidates per generation per gain.
    scenarios : int
        Random scenarios of the family in the objective, besides the experiments.
    margin : float
        The search aims inside the spec: each bound times 1 - margin.
    """

    NAME = "search"
    gains: tuple[str, ...] = dataclasses.field(
        default=_RADIAL_GAINS, metadata=_names(None, "gain", "gains searched"))
    decades: float = dataclasses.field(default=3.0, metadata=_number(
        "log10 range of each factor", "decades", high=12.0, high_closed=True))
    seed: int = dataclasses.field(default=0, metadata=_count(0, "seed of the search"))
    maxiter: int = dataclasses.field(default=20, metadata=_count(0, "generations"))
    popsize: int = dataclasses.field(default=8, metadata=_count(2, "candidates per gain"))
    scenarios: int = dataclasses.field(default=32, metadata=_count(
        0, "random scenarios in the objective"))
    margin: float = dataclasses.field(default=0.1, metadata=_number(
        "aim inside the spec", low_closed=True, high=1.0))


@dataclasses.dataclass(frozen=True)
class RobustnessSpec(_Section):
    """The confirmation: a seeded sweep of ``n`` random scenarios of the family with the gains
    held fixed.

    Attributes
    ----------
    n : int
        Scenarios of the confirmation sweep.
    seed : int
        Seed of the sweep.
    share : float
        Share of the scenarios on which the performance must hold, in (0, 1].
    claims : tuple of str
        Numeric claims that must be ``pass`` or ``inconclusive`` on every scenario.
    share_of : str
        What ``share`` is a share of: ``"family"`` (every scenario of the sweep) or
        ``"feasible"`` (the scenarios of the ceiling's sample that a clairvoyant controller
        can meet, :mod:`pvs_verify.studies.ceiling`).
    """

    NAME = "robustness"
    n: int = dataclasses.field(default=1000, metadata=_count(1, "scenarios"))
    seed: int = dataclasses.field(default=0, metadata=_count(0, "seed of the sweep"))
    share: float = dataclasses.field(default=0.99, metadata=_number(
        "share where the performance holds", high=1.0, high_closed=True))
    claims: tuple[str, ...] = dataclasses.field(
        default=("ineq.22", "ineq.26", "ineq.43", "ineq.53.corrected", "ineq.54.corrected"),
        metadata=_names(lambda: NUMERIC_IDS, "claim", "numeric claims"))
    share_of: str = dataclasses.field(default="family", metadata=_choices(
        ("family", "feasible"), "what share is a share of"))


_SECTIONS: dict[str, Any] = {
    c.NAME: c for c in (ProofSpec, PerformanceSpec, SearchSpec, RobustnessSpec)}


def _structures() -> tuple[str, ...]:
    return (*STRUCTURES, *map(str, Variant), "scenario")


@dataclasses.dataclass(frozen=True)
class RepairSpec:
    """A repair specification for one structure, resolved: every key has its value and its
    type, checked once, at load time (:func:`load_spec`).

    Attributes
    ----------
    structure : str
        The structure searched: a built-in variant, a name of :data:`STRUCTURES`, or
        ``"scenario"`` (the controller of ``--scenario FILE``).
    proof : ProofSpec
    performance : PerformanceSpec
    search : SearchSpec
    robustness : RobustnessSpec
    """

    structure: str = "radial"
    proof: ProofSpec = dataclasses.field(default_factory=ProofSpec)
    performance: PerformanceSpec = dataclasses.field(default_factory=PerformanceSpec)
    search: SearchSpec = dataclasses.field(default_factory=SearchSpec)
    robustness: RobustnessSpec = dataclasses.field(default_factory=RobustnessSpec)

    def __post_init__(self) -> None:
        if self.structure not in _structures():
            raise SpecError("structure.controller", "must be one of "
                            f"{', '.join([*STRUCTURES, *map(str, Variant)])} or 'scenario' (or "
                            f"a list of them), got {self.structure!r}")

    def with_(self, **sections: Mapping[str, Any]) -> "RepairSpec":
        """This spec with some keys changed, ``section={key: value}``, checked as a file's."""
        changed = {}
        for name, keys in sections.items():
            if name not in _SECTIONS:
                raise SpecError(name, f"unknown section (expected one of {', '.join(_SECTIONS)})")
            changed[name] = dataclasses.replace(getattr(self, name), **keys)
        return dataclasses.replace(self, **changed)

    def to_dict(self) -> dict[str, Any]:
        """The spec as a TOML document's tables (``repair.json`` and the journals keep it)."""
        return {"structure": {"controller": self.structure},
                **{name: getattr(self, name).to_dict() for name in _SECTIONS}}


#: Every key of a repair specification, with its default (the TOML tables of
#: :class:`RepairSpec`'s defaults).
DEFAULT_SPEC: dict[str, dict[str, Any]] = RepairSpec().to_dict()


def spec_from(doc: object) -> RepairSpec | list[RepairSpec]:
    """The resolved specification of a parsed TOML document (missing keys take their
    defaults): one :class:`RepairSpec`, or one per structure where ``structure.controller``
    is a list of them (the best is kept), each with its own search gains where the document
    names none.

    Raises
    ------
    SpecError
        Naming the first bad key (unknown section or key, wrong type, out of range).
    """
    if not isinstance(doc, dict):
        raise SpecError("<file>", "must be a TOML table")
    tables: dict[str, dict[str, Any]] = {}
    names: list[str] = ["radial"]
    several = False
    for section, table in doc.items():
        if section not in ("structure", *_SECTIONS):
            raise SpecError(section, f"unknown section (expected one of "
                                     f"{', '.join(['structure', *_SECTIONS])})")
        if not isinstance(table, dict):
            raise SpecError(section, f"must be a table, got {shown(table)}")
        if section == "structure":
            for key, value in table.items():
                if key != "controller":
                    raise SpecError(f"structure.{key}", "unknown key (expected one of "
                                                        "controller)")
                several = isinstance(value, list)
                names = value if several else [value]
                if not names or len(set(map(repr, names))) != len(names):
                    raise SpecError("structure.controller", "a list of structures must be "
                                    "non-empty, each named once")
                if not all(isinstance(v, str) for v in names):
                    raise SpecError("structure.controller", "must be a string or an array of "
                                    f"strings, got {shown(value)}")
            continue
        known = [f.name for f in dataclasses.fields(_SECTIONS[section])]
        for key in table:
            if key not in known:
                raise SpecError(f"{section}.{key}", "unknown key (expected one of "
                                f"{', '.join(known)})")
        tables[section] = table
    sections = {name: cls(**tables.get(name, {})) for name, cls in _SECTIONS.items()}
    for name in names:                      # each name checked before any spec is made
        RepairSpec(name)
    gains_given = "gains" in tables.get("search", {})
    claims_given = "claims" in tables.get("proof", {})
    specs = [RepairSpec(name, **{**sections, "search": sections["search"] if gains_given
                                 else dataclasses.replace(sections["search"],
                                                          gains=_default_gains(name)),
                                 "proof": sections["proof"] if claims_given
                                 else dataclasses.replace(sections["proof"], claims=(
                                     *sections["proof"].claims, *EXTRA_CLAIMS.get(name, ())))})
             for name in names]
    return specs if several else specs[0]


def _default_gains(structure: str) -> tuple[str, ...]:
    return tuple(SEARCH_GAINS[structure]) if structure in SEARCH_GAINS else _OTHER_GAINS


def as_list(spec: RepairSpec | Iterable[RepairSpec]) -> list[RepairSpec]:
    """The specs of a :func:`spec_from` result: one structure's, or each of several."""
    return [spec] if isinstance(spec, RepairSpec) else list(spec)


def load_spec(path: str | os.PathLike[str] | None) -> RepairSpec | list[RepairSpec]:
    """A repair specification from a TOML file.

    Parameters
    ----------
    path : str or None
        The file; None: the defaults (:class:`RepairSpec`).

    Returns
    -------
    RepairSpec or list of RepairSpec
        Every section and key resolved, the file's values over the defaults
        (:func:`spec_from`); a list where the file names several structures.

    Raises
    ------
    SpecError
        A file that cannot be read or parsed, or a bad key or value.
    """
    if path is None:
        return spec_from({})
    try:
        doc = read_toml(path)
    except InputError as exc:
        raise SpecError(str(path), str(exc)) from None
    return spec_from(doc)


def structure_base(spec: RepairSpec, scenario: Scenario | None = None) -> Scenario:
    """The controller section searched: the built-in variant of the spec, or the controller of
    ``scenario`` (``structure.controller = "scenario"``), on the paper's defaults otherwise."""
    base = scenario or Scenario()
    name = spec.structure
    if name == "scenario":
        if scenario is None:
            raise SpecError("structure.controller", "'scenario' needs --scenario FILE")
        return base
    if name in STRUCTURES:
        preset = STRUCTURES[name]
        return base.with_(controller={**preset, "gains": {**base.controller.gains,
                                                          **preset["gains"]}})
    return base.with_(controller={"variant": name})


#: Parameters besides K's gains that a search may scale: Kc of (23) and the compensation of (32).
OTHER_PARAMETERS = ("Kc_1", "Kc_2", *COMPENSATION_NAMES, *PREFILTER_PARAMETERS)


def unknown_gains(spec: RepairSpec, base: Scenario) -> None:
    """A :class:`SpecError` where ``search.gains`` names a gain the structure does not have."""
    names = spec.search.gains
    known = (*base.controller.gains, *OTHER_PARAMETERS)
    missing = [g for g in names if g not in known]
    if missing:
        raise SpecError("search.gains", f"no gain {missing[0]!r} in the controller (its gains: "
                        f"{', '.join(known)})")


def with_gains(base: Scenario, spec: RepairSpec, x: Iterable[float]) -> Scenario:
    """``base`` with the searched gains (of K, or Kc_1, Kc_2, or a compensation parameter)
    multiplied by 10**x."""
    c = base.controller
    gains, Kc, comp = dict(c.gains), list(c.Kc), dict(c.compensation)
    prefiltered = {name: getattr(c, name) for name in PREFILTER_PARAMETERS}
    for name, exponent in zip(spec.search.gains, x):
        factor = 10.0 ** exponent
        if name in prefiltered:
            prefiltered[name] = float(prefiltered[name] * factor)
        elif name in ("Kc_1", "Kc_2"):
            Kc[int(name[-1]) - 1] = float(Kc[int(name[-1]) - 1] * factor)
        elif name in comp:
            comp[name] = float(comp[name] * factor)
        else:
            gains[name] = float(gains[name] * factor)
    return base.with_(controller={"gains": gains, "Kc": tuple(Kc), "compensation": comp,
                                  **prefiltered})


def searched_values(s: Scenario, spec: RepairSpec) -> dict[str, float]:
    """{name: value} of the searched gains in scenario ``s``."""
    c = s.controller
    values = {**c.gains, "Kc_1": c.Kc[0], "Kc_2": c.Kc[1], **c.compensation,
              **{name: getattr(c, name) for name in PREFILTER_PARAMETERS}}
    return {name: values[name] for name in spec.search.gains}
