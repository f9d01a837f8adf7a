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
the casadi Functions of every formula (:func:`functions.functions`).
Checking: :func:`symbolic_verdicts`, :func:`controller_verdicts` (the claims of (19)-(24)
for one controller, a user's or a built-in one), :func:`controller_matrices` (its K and v_xi
as sympy),
:func:`check_scenario`, :func:`run_checks`,
:func:`default_verdicts`, :func:`storage_at_start`, :func:`trajectory_sides`,
:data:`NUMERIC_CLAIMS`, :data:`CLAIM_IDS`, :data:`NUMERIC_IDS`; sweeps :func:`run_sweep`,
:func:`search`, :func:`random_scenario`; the repair :func:`repair`, :func:`load_spec`,
:data:`STRUCTURES` (its named structures); linear analysis :func:`feature_loop`,
:func:`hinf_norm`, :func:`closed_loop_hinf_norm`. Output: :func:`render`, :func:`write_report`, :func:`make_report`,
:func:`generate_c`, :func:`plot_run`, :func:`inequality_figure`. The sympy derivations, one module
per paper section: :mod:`vision`, :mod:`kinematic`, :mod:`dynamics`, :mod:`robustness`, the
printed forms :mod:`paper` and the shared :mod:`symbols`.

Every name is imported on first use, so ``import pvs_verify`` loads neither casadi nor sympy.
"""

import importlib

from .version import __version__

#: Public name -> (module, attribute); attribute None: the module itself.
_API = {
    # scenarios and choices
    "Scenario": ("scenario", "Scenario"), "ScenarioError": ("scenario", "ScenarioError"),
    "load_scenario": ("scenario", "load"), "from_dict": ("scenario", "from_dict"),
    "to_toml": ("scenario", "to_toml"), "experiment": ("experiments", "experiment"),
    "EXPERIMENTS": ("experiments", "EXPERIMENTS"),
    "Variant": ("choices", "Variant"), "Dynamics": ("choices", "Dynamics"),
    "Estimator": ("choices", "Estimator"), "CameraModel": ("choices", "CameraModel"),
    "Mode": ("choices", "Mode"), "Integrator": ("choices", "Integrator"),
    # running
    "build_loop": ("closed_loop", "build"), "ClosedLoop": ("closed_loop", "ClosedLoop"),
    "simulate": ("simulation", "simulate"), "summary": ("simulation", "summary"),
    "convergence_time": ("simulation", "convergence_time"), "Result": ("simulation", "Result"),
    "functions": ("functions", None),
    # checking
    "symbolic_verdicts": ("derivations.checks", "run_all"),
    "controller_verdicts": ("derivations.controller_claims", "verdicts"),
    "controller_matrices": ("derivations.controller_claims", "controller"),
    "repair": ("repair", "repair"), "load_spec": ("repair_spec", "load_spec"),
    "STRUCTURES": ("repair_spec", "STRUCTURES"),
    "CLAIM_IDS": ("derivations.checks", "CLAIM_IDS"),
    "check_scenario": ("passivity", "check_scenario"), "run_checks": ("passivity", "run_checks"),
    "storage_at_start": ("passivity", "storage_at_start"),
    "trajectory_sides": ("passivity", "trajectory_sides"),
    "NUMERIC_CLAIMS": ("numeric_claims", "CLAIMS"), "NUMERIC_IDS": ("numeric_claims", "NUMERIC_IDS"),
    "SETTINGS": ("numeric_claims", "SETTINGS"),
    "default_verdicts": ("runs", "default_verdicts"), "check_scenarios": ("runs", "check_scenarios"),
    "run_sweep": ("sweep", "run_sweep"), "search": ("sweep", "search"),
    "random_scenario": ("sweep", "random_scenario"),
    "feature_loop": ("linear", "feature_loop"), "hinf_norm": ("linear", "hinf_norm"),
    "closed_loop_hinf_norm": ("linear", "closed_loop_hinf_norm"),
    "Verdict": ("verdict", "Verdict"), "exit_code": ("verdict", "exit_code"),
    # output
    "render": ("output", "render"), "write_report": ("report", "write_report"),
    "make_report": ("report", "make_report"),
    "generate_c": ("codegen", "generate"), "plot_run": ("plots", "plot_run"),
    "inequality_figure": ("plots", "inequality_figure"),
    "verdict_table": ("display", "verdict_table"), "run_figures": ("plots", "run_figures"),
    # the sympy derivations
    "vision": ("derivations.vision", None), "kinematic": ("derivations.kinematic", None),
    "dynamics": ("derivations.dynamics", None), "robustness": ("derivations.robustness", None),
    "paper": ("derivations.paper", None), "symbols": ("derivations.symbols", None),
}

__all__ = ["__version__", *_API]


def __getattr__(name):
    try:
        module, attribute = _API[name]
    except KeyError:
        raise AttributeError(f"module 'pvs_verify' has no attribute {name!r}") from None
    value = importlib.import_module(f"{__name__}.{module}")
    if attribute is not None:
        value = getattr(value, attribute)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_API))
