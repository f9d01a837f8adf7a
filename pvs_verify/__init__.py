"""pvs-verify: derive, check and run the passivity-based visual servoing controller of
Morales, Roberti, Toibero and Carelli.

The public API, ``import pvs_verify as pv``::

    s = pv.experiment(2).with_(controller={"variant": "printed"})
    result = pv.simulate(s)                       # trajectories, status, signals
    verdicts = pv.check_scenario(s)               # the numeric claims on this scenario
    symbolic = pv.symbolic_verdicts()             # the symbolic claims (sympy)
    print(pv.render(verdicts, "text"))

Scenarios: :class:`Scenario`, :func:`load_scenario`, :func:`from_dict`, :func:`to_toml`,
:func:`experiment`, and the typed choices (:class:`Variant`, :class:`Dynamics`,
:class:`Estimator`, :class:`CameraModel`, :class:`Mode`, :class:`Integrator`).
Running: :func:`build_loop`, :func:`simulate`, :func:`summary`, :func:`convergence_time`, and
the casadi Functions of every formula (:func:`casadi_functions.functions`).
Checking: :func:`symbolic_verdicts`, :func:`controller_verdicts` (the claims of (19)-(24)
for one controller, a user's or a built-in one), :func:`controller_matrices` (its K and v_xi
as sympy),
:func:`check_scenario`, :func:`run_checks`,
:func:`default_verdicts`, :func:`storage_at_start`, :func:`trajectory_sides`,
:data:`NUMERIC_CLAIMS`, :data:`CLAIM_IDS`, :data:`NUMERIC_IDS`; sweeps :func:`run_sweep`,
:func:`search`, :func:`random_scenario`; the repair :func:`repair`, :func:`load_spec`,
:data:`STRUCTURES` (its named structures), and its parts as modules: :mod:`repair_spec` (the
specification and the structures), :mod:`repair_steps` (performance at camera rate, the proof
obligations, the confirmation) and :mod:`ceiling` (the clairvoyant bound); linear analysis :func:`feature_loop`,
:func:`state_space` (python-control), :func:`hinf_norm`, :func:`closed_loop_hinf_norm`. Output: :func:`render`, :func:`write_report`, :func:`make_report`,
:func:`generate_c`, :func:`plot_run`, :func:`inequality_figure`, :func:`show_figure` (a figure in a
notebook, with its alt text), :func:`guide_markdown` (how to read a verdict). The sympy derivations, one module
per paper section: :mod:`vision`, :mod:`kinematic`, :mod:`dynamics`, :mod:`robustness`, the
printed forms :mod:`paper` and the shared :mod:`symbols`.

Every name is imported on first use, so ``import pvs_verify`` loads neither casadi nor sympy.
"""

import importlib
from typing import TYPE_CHECKING, Any

from .version import __version__
from .runtime.derived import install as _install_keeper

# The derivation's costly expressions (the image Jacobian) are kept in the cache folder, checked
# when read, rather than derived again in every process (pvs_verify.runtime.derived).
_install_keeper()

if TYPE_CHECKING:
    # What a type checker sees of the table below (the package ships py.typed): each name
    # imported as :data:`_API` says (tests/test_types.py keeps the two equal).
    from .model.scenario import Scenario
    from .model.scenario import ScenarioError
    from .model.scenario import load_scenario
    from .model.scenario import from_dict
    from .model.scenario import to_toml
    from .model.experiments import experiment
    from .model.experiments import EXPERIMENTS
    from derivations.controller_choices import Variant
    from .model.choices import Dynamics
    from .model.choices import EstimatorKind as Estimator
    from .model.choices import CameraModel
    from .model.choices import Mode
    from .model.choices import Integrator
    from .model.closed_loop import build_loop
    from .model.closed_loop import ClosedLoop
    from .numeric.simulation import simulate
    from .numeric.simulation import summary
    from .numeric.simulation import convergence_time
    from .numeric.simulation import Result
    from .model import casadi_functions as functions
    from derivations.checks import run_all as symbolic_verdicts
    from .studies.commands import controller_verdicts
    from derivations.controller_claims import controller as controller_matrices
    from .studies.repair import repair
    from .model.repair_spec import load_spec
    from .model.repair_spec import STRUCTURES
    from .model import repair_spec
    from .studies import repair as repair_steps
    from .studies import ceiling
    from derivations.checks import CLAIM_IDS
    from .numeric.checker import check_scenario
    from .numeric.checker import run_checks
    from .numeric.checker import storage_at_start
    from .numeric.checker import trajectory_sides
    from .model.numeric_claims import NUMERIC_CLAIMS
    from .model.numeric_claims import NUMERIC_IDS
    from .model.numeric_claims import SETTINGS
    from .studies.commands import default_verdicts
    from .studies.commands import check_scenarios
    from .studies.sweep import run_sweep
    from .studies.sweep import falsify as search
    from .studies.sweep import random_scenario
    from .numeric.linearised import feature_loop
    from .numeric.linearised import state_space
    from .numeric.linearised import hinf_norm
    from .numeric.linearised import closed_loop_hinf_norm
    from derivations.verdict import Verdict
    from derivations.verdict import exit_code
    from .outputs.formats import render
    from .studies.report import write_report
    from .studies.report import make_report
    from .compiled.codegen import generate as generate_c
    from .outputs.plots import plot_run
    from .outputs.plots import inequality_figure
    from .display import verdict_table
    from .display import show_figure
    from .outputs.verdict_guide import guide_markdown
    from .model.geometry import ROBOT_RADIUS
    from .outputs.plots import run_figures
    from derivations import vision
    from derivations import kinematic
    from derivations import dynamics
    from derivations import robustness
    from derivations import paper_numbers as numbers
    from derivations import paper
    from derivations import symbols

#: Public name -> (module, attribute); attribute None: the module itself. A module path that starts
#: with a dot is relative to this package; the others are absolute (the derivations).
_API = {
    # scenarios and choices
    "Scenario": (".model.scenario", "Scenario"),
    "ScenarioError": (".model.scenario", "ScenarioError"),
    "load_scenario": (".model.scenario", "load_scenario"),
    "from_dict": (".model.scenario", "from_dict"),
    "to_toml": (".model.scenario", "to_toml"), "experiment": (".model.experiments", "experiment"),
    "EXPERIMENTS": (".model.experiments", "EXPERIMENTS"),
    "Variant": ("derivations.controller_choices", "Variant"),
    "Dynamics": (".model.choices", "Dynamics"),
    "Estimator": (".model.choices", "EstimatorKind"),
    "CameraModel": (".model.choices", "CameraModel"),
    "Mode": (".model.choices", "Mode"), "Integrator": (".model.choices", "Integrator"),
    # running
    "build_loop": (".model.closed_loop", "build_loop"),
    "ClosedLoop": (".model.closed_loop", "ClosedLoop"),
    "simulate": (".numeric.simulation", "simulate"), "summary": (".numeric.simulation", "summary"),
    "convergence_time": (".numeric.simulation", "convergence_time"),
    "Result": (".numeric.simulation", "Result"),
    "functions": (".model.casadi_functions", None),
    # checking
    "symbolic_verdicts": ("derivations.checks", "run_all"),
    "controller_verdicts": (".studies.commands", "controller_verdicts"),
    "controller_matrices": ("derivations.controller_claims", "controller"),
    "repair": (".studies.repair", "repair"), "load_spec": (".model.repair_spec", "load_spec"),
    "STRUCTURES": (".model.repair_spec", "STRUCTURES"),
    "repair_spec": (".model.repair_spec", None), "repair_steps": (".studies.repair", None),
    "ceiling": (".studies.ceiling", None),
    "CLAIM_IDS": ("derivations.checks", "CLAIM_IDS"),
    "check_scenario": (".numeric.checker", "check_scenario"),
    "run_checks": (".numeric.checker", "run_checks"),
    "storage_at_start": (".numeric.checker", "storage_at_start"),
    "trajectory_sides": (".numeric.checker", "trajectory_sides"),
    "NUMERIC_CLAIMS": (".model.numeric_claims", "NUMERIC_CLAIMS"),
    "NUMERIC_IDS": (".model.numeric_claims", "NUMERIC_IDS"),
    "SETTINGS": (".model.numeric_claims", "SETTINGS"),
    "default_verdicts": (".studies.commands", "default_verdicts"),
    "check_scenarios": (".studies.commands", "check_scenarios"),
    "run_sweep": (".studies.sweep", "run_sweep"), "search": (".studies.sweep", "falsify"),
    "random_scenario": (".studies.sweep", "random_scenario"),
    "feature_loop": (".numeric.linearised", "feature_loop"),
    "state_space": (".numeric.linearised", "state_space"),
    "hinf_norm": (".numeric.linearised", "hinf_norm"),
    "closed_loop_hinf_norm": (".numeric.linearised", "closed_loop_hinf_norm"),
    "Verdict": ("derivations.verdict", "Verdict"),
    "exit_code": ("derivations.verdict", "exit_code"),
    # output
    "render": (".outputs.formats", "render"), "write_report": (".studies.report", "write_report"),
    "make_report": (".studies.report", "make_report"),
    "generate_c": (".compiled.codegen", "generate"), "plot_run": (".outputs.plots", "plot_run"),
    "inequality_figure": (".outputs.plots", "inequality_figure"),
    "verdict_table": (".display", "verdict_table"), "show_figure": (".display", "show_figure"),
    "guide_markdown": (".outputs.verdict_guide", "guide_markdown"),
    "ROBOT_RADIUS": (".model.geometry", "ROBOT_RADIUS"),
    "run_figures": (".outputs.plots", "run_figures"),
    # the sympy derivations
    "vision": ("derivations.vision", None), "kinematic": ("derivations.kinematic", None),
    "dynamics": ("derivations.dynamics", None), "robustness": ("derivations.robustness", None),
    "numbers": ("derivations.paper_numbers", None),
    "paper": ("derivations.paper", None), "symbols": ("derivations.symbols", None),
}

__all__ = ["__version__", *_API]


def __getattr__(name: str) -> Any:
    try:
        module, attribute = _API[name]
    except KeyError:
        raise AttributeError(f"module 'pvs_verify' has no attribute {name!r}") from None
    value = importlib.import_module(module, __name__)
    if attribute is not None:
        value = getattr(value, attribute)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_API))
