"""The specification of ``pvs-verify repair`` (docs/repair.md): its sections and
defaults (:data:`DEFAULT_SPEC`), the structures it can name (built-in variants, ``radial``, a
scenario's controller, or a list of them), reading and checking a TOML file (a bad key or value
is a :class:`SpecError` naming it), and the base scenario and gain vector of a structure.
"""

import copy
import math
import os
from collections.abc import Iterable
from typing import Any

from derivations.paper_numbers import COMPENSATION_NAMES
from derivations.controller_choices import Variant
from ..runtime.inputs import InputError, read_toml
from .numeric_claims import NUMERIC_IDS
from .ranges import shown
from .scenario import Scenario

__all__ = ["DEFAULT_SPEC", "STRUCTURES", "SEARCH_GAINS", "OTHER_PARAMETERS", "SpecError",
           "spec_from", "load_spec", "structures", "for_structure", "structure_base",
           "unknown_gains", "with_gains", "searched_values"]


#: Structures besides the built-in variants, as a user's controller (formulas, own gains):
#: ``radial``, K = k1 diag(1/s1^2, 1/s2^2) / (a1 + (xi~1/s1)^2 + (xi~2/s2)^2)^1.5, a function
#: of one weighted norm of xi~ (examples/radial_controller.toml): (19) is a storage function
#: of xi~ and v_xi is bounded over all features, so it meets the proof obligations.
STRUCTURES: dict[str, dict[str, Any]] = {
    "radial": {"K11": "k1/(s1**2*(a1 + (xi_tilde_1/s1)**2 + (xi_tilde_2/s2)**2)**1.5)",
               "K22": "k1/(s2**2*(a1 + (xi_tilde_1/s1)**2 + (xi_tilde_2/s2)**2)**1.5)",
               "gains": {"s1": 100.0, "s2": 50.0}, "name": "radial"},
}

#: The gains a search scales where the spec names none: for ``radial`` its K's, Kc_1 and the
#: velocity compensation's; for the others the paper's k1, k2.
SEARCH_GAINS = {"radial": ["k1", "a1", "s1", "s2", "Kc_1", "l_v", "k_v"]}
_OTHER_SEARCH_GAINS = ["k1", "k2"]

#: Every key of a repair specification, with its default.
DEFAULT_SPEC: dict[str, dict[str, Any]] = {
    "structure": {"controller": "radial"},
    "proof": {"claims": ["kinematic.storage", "kinematic.passivity_identity",
                         "kinematic.v_bounded", "kinematic.closed_loop"]},
    "performance": {"experiments": [1, 2, 3], "camera_fps": 30.0, "control_hz": 10.0,
                    "noise_px": 1.0, "settle_s": 15.0, "error_px": 5.0, "max_v": 0.7,
                    "max_omega": 1.5, "seed": 0},
    "search": {"gains": SEARCH_GAINS["radial"], "decades": 3.0, "seed": 0, "maxiter": 20,
               "popsize": 8, "scenarios": 32, "margin": 0.1},
    "robustness": {"n": 1000, "seed": 0, "share": 0.99,
                   "claims": ["ineq.22", "ineq.26", "ineq.43", "ineq.53.corrected",
                              "ineq.54.corrected"]},
}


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


def _typed(key, value, default):
    if isinstance(default, list):
        if not isinstance(value, list) or not value:
            raise SpecError(key, f"must be a non-empty array, got {shown(value)}")
        return [_typed(f"{key}[{i}]", v, default[0]) for i, v in enumerate(value)]
    if isinstance(default, str):
        if not isinstance(value, str):
            raise SpecError(key, f"must be a string, got {shown(value)}")
        return value
    if isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise SpecError(key, f"must be a non-negative integer, got {shown(value)}")
        return value
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not _finite(value):
        raise SpecError(key, f"must be a finite number, got {shown(value)}")
    if key.endswith(("seed", "margin")):
        if value < 0:
            raise SpecError(key, f"must be >= 0, got {shown(value)}")
    elif value <= 0:
        raise SpecError(key, f"must be > 0, got {shown(value)}")
    return float(value)


def spec_from(doc: object) -> dict[str, Any]:
    """A full specification from a parsed TOML document (missing keys take their defaults).

    Raises
    ------
    SpecError
        Naming the first bad key (unknown section or key, wrong type, out of range).
    """
    if not isinstance(doc, dict):
        raise SpecError("<file>", "must be a TOML table")
    spec = copy.deepcopy(DEFAULT_SPEC)
    for section, table in doc.items():
        if section not in DEFAULT_SPEC:
            raise SpecError(section, f"unknown section (expected one of "
                                     f"{', '.join(DEFAULT_SPEC)})")
        if not isinstance(table, dict):
            raise SpecError(section, f"must be a table, got {table!r}")
        for key, value in table.items():
            if key not in DEFAULT_SPEC[section]:
                raise SpecError(f"{section}.{key}", "unknown key (expected one of "
                                f"{', '.join(DEFAULT_SPEC[section])})")
            if (section, key) == ("structure", "controller") and isinstance(value, list):
                value = [_typed(f"structure.controller[{i}]", v, "")
                         for i, v in enumerate(value)]           # several: the best is kept
                if not value or len(set(value)) != len(value):
                    raise SpecError("structure.controller", "a list of structures must be "
                                    "non-empty, each named once")
                spec[section][key] = value
                continue
            spec[section][key] = _typed(f"{section}.{key}", value, DEFAULT_SPEC[section][key])
    if "gains" not in doc.get("search", {}):
        spec["search"]["gains"] = None                  # each structure's own (SEARCH_GAINS)
    _check(spec)
    return for_structure(spec) if isinstance(spec["structure"]["controller"], str) else spec


def structures(spec: dict[str, Any]) -> list[str]:
    """The structures a spec names: one, or several to choose the best from."""
    controller = spec["structure"]["controller"]
    return [controller] if isinstance(controller, str) else list(controller)


def for_structure(spec: dict[str, Any], name: str | None = None) -> dict[str, Any]:
    """The spec for one structure (default: its only one), with that structure's default
    search gains where the spec names none."""
    out = copy.deepcopy(spec)
    name = name or structures(spec)[0]
    out["structure"]["controller"] = name
    if out["search"]["gains"] is None:
        out["search"]["gains"] = list(SEARCH_GAINS.get(name, _OTHER_SEARCH_GAINS))
    return out


def _check(spec):
    from derivations.controller_claims import CONTROLLER_CLAIM_IDS

    for controller in structures(spec):
        if controller not in (*STRUCTURES, *map(str, Variant), "scenario"):
            raise SpecError("structure.controller", "must be one of "
                            f"{', '.join([*STRUCTURES, *map(str, Variant)])} or 'scenario' (or "
                            f"a list of them), got {controller!r}")
    for claim in spec["proof"]["claims"]:
        if claim not in CONTROLLER_CLAIM_IDS:
            raise SpecError("proof.claims", f"unknown claim {claim!r} (one of "
                            f"{', '.join(CONTROLLER_CLAIM_IDS)})")
    for claim in spec["robustness"]["claims"]:
        if claim not in NUMERIC_IDS:
            raise SpecError("robustness.claims", f"unknown claim {claim!r}")
    for n in spec["performance"]["experiments"]:
        if n not in (1, 2, 3):
            raise SpecError("performance.experiments", f"experiments are 1, 2, 3; got {n!r}")
    if not 0 < spec["robustness"]["share"] <= 1:
        raise SpecError("robustness.share", "must be in (0, 1]")
    if not 0 <= spec["search"]["margin"] < 1:
        raise SpecError("search.margin", "must be in [0, 1)")
    if spec["search"]["popsize"] < 2:
        raise SpecError("search.popsize", "must be at least 2")


def load_spec(path: str | os.PathLike[str] | None) -> dict[str, Any]:
    """A repair specification from a TOML file.

    Parameters
    ----------
    path : str or None
        The file; None: the defaults (:data:`DEFAULT_SPEC`).

    Returns
    -------
    dict
        Every section and key, the file's values over the defaults (:func:`spec_from`).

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


def structure_base(spec: dict[str, Any], scenario: Scenario | None = None) -> Scenario:
    """The controller section searched: the built-in variant of the spec, or the controller of
    ``scenario`` (``structure.controller = "scenario"``), on the paper's defaults otherwise."""
    base = scenario or Scenario()
    name = spec["structure"]["controller"]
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
OTHER_PARAMETERS = ("Kc_1", "Kc_2", *COMPENSATION_NAMES)


def unknown_gains(spec: dict[str, Any], base: Scenario) -> None:
    """A :class:`SpecError` where ``search.gains`` names a gain the structure does not have."""
    names = spec["search"]["gains"]
    known = (*base.controller.gains, *OTHER_PARAMETERS)
    missing = [g for g in names if g not in known]
    if missing:
        raise SpecError("search.gains", f"no gain {missing[0]!r} in the controller (its gains: "
                        f"{', '.join(known)})")


def with_gains(base: Scenario, spec: dict[str, Any], x: Iterable[float]) -> Scenario:

    """``base`` with the searched gains (of K, or Kc_1, Kc_2, or a compensation parameter)
    multiplied by 10**x."""
    c = base.controller
    gains, Kc, comp = dict(c.gains), list(c.Kc), dict(c.compensation)
    for name, exponent in zip(spec["search"]["gains"], x):
        factor = 10.0 ** exponent
        if name in ("Kc_1", "Kc_2"):
            Kc[int(name[-1]) - 1] = float(Kc[int(name[-1]) - 1] * factor)
        elif name in comp:
            comp[name] = float(comp[name] * factor)
        else:
            gains[name] = float(gains[name] * factor)
    return base.with_(controller={"gains": gains, "Kc": tuple(Kc), "compensation": comp})


def searched_values(s: Scenario, spec: dict[str, Any]) -> dict[str, float]:

    """{name: value} of the searched gains in scenario ``s``."""
    c = s.controller
    values = {**c.gains, "Kc_1": c.Kc[0], "Kc_2": c.Kc[1], **c.compensation}
    return {name: values[name] for name in spec["search"]["gains"]}
