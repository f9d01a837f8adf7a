"""The ``pvs-verify`` command line.

Exit codes (contract): 0 every verdict is pass or conditional; 1 some claim fails; 2 usage or
input error; 3 some check could not run (error) or stayed inconclusive (3 wins over 1: the run is
incomplete); 4 internal error (a bug or an unexpected fault: one line, never a result); 130
interrupted.
"""

import argparse
import atexit
import contextlib
import gc
import io
import os
import sys
import time
import traceback
from collections.abc import Sequence
from types import FrameType
from typing import TYPE_CHECKING, NoReturn, TextIO


from derivations.verdict import exit_code, exit_code_of
from derivations.controller_choices import Variant
from derivations.quoting import number
from .version import __version__
from .outputs.formats import FORMATS, render, strict_json
from .model.choices import EstimatorKind, Mode
from .runtime.progress import Progress
from .model.ranges import FLAG_RANGES, RangeError
from .model.ranges import check_range

if TYPE_CHECKING:
    from .model.scenario import Scenario

EXIT_HELP = """\
exit codes:
  0  every verdict is pass or conditional
  1  some claim of the paper fails (the table says which, and the corrected form)
  2  usage or input error (bad flag, bad scenario file)
  3  some check could not run (error) or stayed inconclusive
  4  internal error (a bug or an unexpected fault; --debug shows the traceback)
"""

#: Exit code of an internal error (contract: one documented code, never a result code).
EXIT_INTERNAL = 4
#: Exit code of a run stopped by SIGINT/SIGTERM (the shell's 128 + SIGINT).
EXIT_INTERRUPTED = 130


#: Controller variants (the typed values of :mod:`pvs_verify.model.choices`, a light module).
VARIANT_CHOICES = tuple(Variant)

SIMULATE_EXITS = """\
exit codes:
  0  the run reached the end of the simulated time
  1  the run stopped early: target left the view, got behind the camera, or was reached
  2  usage or input error (bad flag, bad scenario file)
  3  the integration failed
  4  internal error (a bug or an unexpected fault; --debug shows the traceback)
"""


#: Each subcommand's one-line summary, description, examples (and exit codes, if not
#: :data:`EXIT_HELP`).
SUBCOMMANDS = {
    "symbolic": (
        "derive the models with sympy and check every printed formula",
        "Derive J1, J2, J0, J, J_T and the proof steps from the geometry and compare them with "
        "the paper's printed formulas.",
        ["pvs-verify symbolic", "pvs-verify symbolic --id kinematic.v_printed --verbose",
         "pvs-verify symbolic --format json",
         "pvs-verify symbolic --scenario examples/user_controller.toml"]),
    "simulate": (
        "simulate experiment 1, 2 or 3 (or a scenario file) and plot it",
        "Simulate the closed loop: continuous (the setting of the theorems) or sampled-data "
        "(camera frames, zero-order hold, alpha-beta filter, noise).",
        ["pvs-verify simulate --experiment 1 --variant printed --plot out/",
         "pvs-verify simulate --experiment 3 --mode sampled --estimator alpha-beta",
         "pvs-verify simulate --scenario my.toml --format json"],
        SIMULATE_EXITS),
    "check": (
        "test the paper's inequalities along simulated trajectories",
        "Integrate the storage and supply functions along simulated trajectories and test (22), "
        "(26), (43), (53), (54), the convergence (28)/(44) and the L2 gain (45), each in the "
        "setting the paper states it in.",
        ["pvs-verify check", "pvs-verify check --experiment 2 --variant proof --verbose",
         "pvs-verify check --scenario worst.toml --format json"]),
    "sweep": (
        "check random scenarios, or search for a counterexample",
        "Check N random scenarios (target distance 0.8-2.5 m and bearing +-0.3 rad at t = 0, "
        "speed 0-0.15 m/s, heading +-0.6 rad, lateral sinusoid 0-0.3 m, gains and Kc scaled by "
        "0.5-2): counts per claim and status, the worst margins, and each worst case as a "
        "scenario file. With --search, minimise one claim's margin by differential evolution.",
        ["pvs-verify sweep --n 20 --seed 1 --out sweep/",
         "pvs-verify check --scenario sweep/worst_ineq.22.toml",
         "pvs-verify sweep --search ineq.22 --variant printed --out search/",
         "pvs-verify sweep --n 1000 --out big/   (Ctrl-C keeps what is done)",
         "pvs-verify sweep --resume big/",
         "pvs-verify sweep --n 100 --dask tcp://127.0.0.1:8786"]),
    "report": (
        "write a self-contained HTML report of every verdict, with figures",
        "Run every check on the paper's defaults and write DIR/report.html: the verdict table, "
        "the derived against the printed formulas (MathML), the figures of experiments 1-3 for "
        "both variants, and a sweep's worst cases. Each step is journaled in DIR/work as it "
        "finishes: stopped, the same command with --resume continues.",
        ["pvs-verify sweep --n 20 --out sweep/", "pvs-verify report --out report/ --sweep sweep/",
         "pvs-verify report --out report/ --resume"]),
    "repair": (
        "search gains for a controller that meets a specification at camera rate, then "
        "prove and test it",
        "Decide the proof obligations of the structure symbolically, search its gains by "
        "differential evolution for the performance spec on experiments 1-3 in the sampled "
        "mode, confirm the best on a seeded sweep with the gains fixed, and write the "
        "controller as a scenario, its verdicts, generated C and figures.",
        ["pvs-verify repair --out repair/",
         "pvs-verify repair --spec my_spec.toml --scenario my_controller.toml --out repair/"],
        "exit codes:\n  0  the spec is met\n  1  it is not met (the binding requirements are "
        "listed)\n  2  usage or input error (bad spec or scenario)\n  4  internal error\n"
        "  130  interrupted\n"),
    "cache": (
        "show where the cache of compiled code, derived Functions and decided verdicts is, what "
        "it holds, or clear it",
        "The cache folder holds what pvs-verify builds once per machine: the compiled closed "
        "loops (native), the compiled sampled loops (sampled) and the casadi Functions derived "
        "from the sympy model (functions), and the symbolic verdicts decided on a controller's "
        "formulas (verdicts). Every entry is keyed by everything it is built from "
        "and checked against its digest when loaded; --clear removes them all (they are built "
        "again when next needed).",
        ["pvs-verify cache", "pvs-verify cache --clear", "pvs-verify cache --format json"],
        "exit codes:\n  0  shown (or cleared)\n  2  usage error\n  4  internal error\n"),
    "codegen": (
        "write the controller as C99 source and header",
        "Generate pvs_controller.c/.h and pvs_params.h from the casadi Functions the simulator "
        "uses (gains and parameters are run-time inputs).",
        ["pvs-verify codegen --out build/c",
         "gcc -std=c99 -Wall -Wextra -Werror -pedantic -O2 -fPIC -shared "
         "build/c/pvs_controller.c -o build/c/libpvs_controller.so -lm",
         "pvs-verify codegen --out build/c --cortex-m4"],
        "exit codes:\n  0  written (and with --cortex-m4: it builds and calls nothing outside "
        "math.h)\n  1  --cortex-m4: the object calls a function outside math.h and the "
        "compiler's helpers\n  2  usage or input error (also: no arm-none-eabi-gcc for "
        "--cortex-m4)\n  4  internal error\n"),
}


class _Parser(argparse.ArgumentParser):
    """An argument parser whose usage errors are a :class:`UsageError` (one line on stderr, exit
    code 2, as every usage error): the problem and where the help is (``see pvs-verify sweep
    --help``) instead of argparse's usage lines. Its subcommands' parsers are its kind too; an
    argument no parser knows is reported by the subcommand it was given to."""

    #: The subcommands' parsers by name (set on the top parser by :func:`build_parser`).
    commands: dict[str, "_Parser"]

    def error(self, message):
        problem = " ".join(_clipped(word) for word in str(message).split())
        raise UsageError(f"{problem} (see {self.prog} --help)")

    def parse_args(self, args=None, namespace=None):
        args, extra = self.parse_known_args(args, namespace)
        if extra:
            commands = getattr(self, "commands", {})
            commands.get(getattr(args, "command", None), self).error(
                f"unrecognized arguments: {' '.join(extra)}")
        return args


def _clipped(text, width=40):
    """A user's word as a message quotes it: cut to ``width`` characters."""
    return text if len(text) <= width else text[:width - 3] + "..."


def _choice(values):
    """``type`` and ``choices`` of a flag taking one of ``values`` (typed members of
    :mod:`pvs_verify.model.choices`, or words): the member itself, and a bad word refused with the
    words a user
    types (argparse would list the members' reprs)."""
    def parse(text):
        for value in values:
            if text == value:
                return value
        raise argparse.ArgumentTypeError(f"invalid choice: {_clipped(repr(text))} (choose from "
                                         f"{', '.join(values)})")
    return {"type": parse, "choices": values}


def _add_number(p, flag, help, **kwargs):
    """A numeric flag: its value parsed and checked against its range in
    :data:`pvs_verify.model.ranges.FLAG_RANGES` while the arguments are parsed (before any
    computing), the range stated at the end of its help."""
    r = FLAG_RANGES[flag]

    def parse(text):
        try:
            value = int(text) if r.integer else float(text)
        except ValueError:
            digits = text.strip().lstrip("+-")
            if not (r.integer and digits.isdigit()):
                raise argparse.ArgumentTypeError(
                    f"invalid {'int' if r.integer else 'float'} value: "
                    f"{_clipped(repr(text))}") from None
            # More digits than int() converts: an integer of that many digits all the same.
            value = (-1 if text.strip().startswith("-") else 1) * 10 ** (len(digits) - 1)
        try:
            return check_range(flag, value, r)
        except RangeError as exc:
            raise argparse.ArgumentTypeError(exc.reason) from None
    p.add_argument(flag, type=parse, **kwargs,
                   help=f"{help}; {r.interval}{' ' + r.unit if r.unit else ''}")


def _subcommand(sub, name):
    """The subcommand ``name`` of :data:`SUBCOMMANDS`, whose --help ends with its exit codes and
    real examples."""
    summary, description, examples, *exits = SUBCOMMANDS[name]
    epilog = (exits or [EXIT_HELP])[0] + "\nexamples:\n" + "".join(f"  {e}\n" for e in examples)
    return sub.add_parser(name, help=summary, description=description, epilog=epilog,
                          formatter_class=argparse.RawDescriptionHelpFormatter)


def _add_output_flags(p, formats=FORMATS, verbose=True):
    """--format (where a subcommand has more than text), -v and --debug. Their defaults are
    None so that the same flag given before the subcommand applies when it is not repeated
    after it (:func:`_resolve_flags`); ``formats`` is kept as the subcommand's default
    ``offered_formats``, what a top-level --format is checked against."""
    p.set_defaults(offered_formats=formats)
    if len(formats) > 1:
        p.add_argument("--format", **_choice(formats), default=None,
                       help="text (default), " + ", ".join(formats[1:]) + "; on stdout")
    if verbose:
        p.add_argument("-v", "--verbose", action="store_true", default=None,
                       help="show every detail of every non-passing verdict")
    p.add_argument("--debug", action="store_true", default=None,
                   help="on an internal error, print the full traceback")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="pvs-verify",
        description="Check, claim by claim, the paper 'Passivity based visual servoing of mobile "
                    "robots with dynamics compensation'. With no subcommand: every check on the "
                    "paper's defaults.",
        epilog=EXIT_HELP + "\nexample:\n  pvs-verify --format json > verdicts.json",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"pvs-verify {__version__}")
    parser.add_argument("--format", dest="top_format", **_choice(FORMATS), default=None,
                        help="text table (default), JSON per the contract, or JUnit XML; on "
                             "stdout (also applies to a subcommand given after it)")
    parser.add_argument("-v", "--verbose", dest="top_verbose", action="store_true",
                        help="show every detail of every non-passing verdict")
    parser.add_argument("--debug", dest="top_debug", action="store_true",
                        help="on an internal error, print the full traceback")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    parser.commands = sub.choices

    sym = _subcommand(sub, "symbolic")
    _add_output_flags(sym)
    sym.add_argument("--id", action="append", metavar="CLAIM",
                     help="run only this claim id (repeatable); see --list")
    sym.add_argument("--list", action="store_true", help="list the claim ids and exit")
    sym.add_argument("--scenario", metavar="FILE",
                     help="a scenario file with a user's controller (controller.K11, K22, ...): "
                          "re-derive the claims of (19)-(24) for it")
    sym.add_argument("--variant", **_choice(VARIANT_CHOICES),
                     help="re-derive the claims of (19)-(24) for this built-in controller")
    _add_number(sym, "--budget", metavar="SECONDS",
                help="seconds of symbolic work each claim on a user's formulas may take "
                     "(default 120); past it the claim is inconclusive (a verdict kept in the "
                     "cache from an earlier run needs no work)")

    sim = _subcommand(sub, "simulate")
    _add_number(sim, "--experiment", "preset of the paper's experiment (default 1)", default=1,
                metavar="N")
    sim.add_argument("--variant", **_choice(VARIANT_CHOICES),
                     help="controller variant: J^T K xi~ (21), (56) as printed, or repaired "
                          "(K frozen at xi_d)")
    sim.add_argument("--scenario", metavar="FILE",
                     help="TOML scenario file; its keys override the experiment preset")
    sim.add_argument("--mode", **_choice(tuple(Mode)), help="simulation mode")
    sim.add_argument("--estimator", **_choice(tuple(EstimatorKind)), help="target velocity source")
    sim.add_argument("--plot", metavar="DIR", help="write the four figures (PNG) into DIR")
    _add_output_flags(sim, ("text", "json"), verbose=False)

    chk = _subcommand(sub, "check")
    _add_output_flags(chk)
    where = chk.add_mutually_exclusive_group()
    _add_number(where, "--experiment", "one experiment (default: all three)", metavar="N")
    where.add_argument("--scenario", metavar="FILE", help="TOML scenario file")
    chk.add_argument("--variant", **_choice(VARIANT_CHOICES),
                     help="one controller variant (default: both; with --scenario: the file's)")
    chk.add_argument("--id", action="append", metavar="CLAIM",
                     help="only this numeric claim (repeatable)")

    sw = _subcommand(sub, "sweep")
    _add_number(sw, "--n", "number of random scenarios (default 10)", metavar="N")
    _add_number(sw, "--seed", "seed of the random scenarios (default 0)", metavar="SEED")
    sw.add_argument("--resume", metavar="DIR",
                    help="continue the interrupted sweep whose --out folder is DIR (its n, "
                         "seed, variant, claims and base scenario are stored there)")
    sw.add_argument("--variant", **_choice(VARIANT_CHOICES), help="controller (default proof)")
    sw.add_argument("--scenario", metavar="FILE", help="base scenario (default: experiment 1)")
    _add_number(sw, "--duration", "simulated time per scenario (at most the grid limit of "
                                  "the base scenario)", metavar="SECONDS")
    sw.add_argument("--out", metavar="DIR", help="write worst_<id>.toml files here")
    _add_overwrite(sw)
    _add_number(sw, "--workers", "local processes (default: all cores)", metavar="K")
    sw.add_argument("--dask", metavar="ADDRESS", help="run on this Dask scheduler instead")
    sw.add_argument("--id", action="append", metavar="CLAIM", help="only this claim (repeatable)")
    sw.add_argument("--search", metavar="CLAIM",
                    help="minimise this claim's margin (differential evolution)")
    _add_number(sw, "--maxiter", "generations of the search (default 5)", default=5,
                metavar="G")
    _add_output_flags(sw, ("text", "json"), verbose=False)

    rp = _subcommand(sub, "report")
    rp.add_argument("--out", required=True, metavar="DIR", help="output folder")
    rp.add_argument("--sweep", metavar="DIR", help="a sweep's --out folder (its sweep.json)")
    rp.add_argument("--resume", action="store_true",
                    help="continue the report journaled in --out (DIR/work) after a stop")
    _add_overwrite(rp)
    _add_output_flags(rp, ("text",), verbose=False)

    rp = _subcommand(sub, "repair")
    rp.add_argument("--out", required=True, metavar="DIR", help="output folder")
    rp.add_argument("--spec", metavar="FILE", help="TOML specification (default: the one of docs/repair.md)")
    rp.add_argument("--scenario", metavar="FILE",
                    help="the base scenario (and, with structure.controller = \"scenario\", "
                         "the controller searched)")
    _add_number(rp, "--n", "scenarios of the robustness sweep (default: the spec's, 1000)",
                metavar="N")
    _add_number(rp, "--workers", "local processes of the robustness sweep (default: all "
                                 "cores)", metavar="K")
    rp.add_argument("--resume", action="store_true",
                    help="continue the repair journaled in --out (same spec and scenario)")
    _add_overwrite(rp)
    _add_output_flags(rp, ("text",), verbose=False)

    ca_ = _subcommand(sub, "cache")
    ca_.add_argument("--clear", action="store_true", help="remove every entry")
    _add_output_flags(ca_, ("text", "json"), verbose=False)

    cg = _subcommand(sub, "codegen")
    cg.add_argument("--out", required=True, metavar="DIR", help="output folder")
    cg.add_argument("--scenario", metavar="FILE",
                    help="TOML scenario whose numbers go into pvs_params.h (default: the paper's)")
    cg.add_argument("--cortex-m4", action="store_true",
                    help="also build it for a Cortex-M4 (arm-none-eabi-gcc, -Os, warnings as "
                         "errors) and report its flash size, stack use and outside symbols")
    _add_output_flags(cg, ("text",), verbose=False)
    return parser


def _add_overwrite(p):
    p.add_argument("--overwrite", action="store_true",
                   help="discard the finished work journaled in the output folder and start "
                        "again (without it, a folder holding a journal is refused)")


def _resolve_flags(parser, args):
    """A top-level --format/-v/--debug applies to the subcommand unless it repeats the flag;
    a format the subcommand does not offer is a usage error."""
    sub_format = getattr(args, "format", None)
    fmt = sub_format or args.top_format or "text"
    offered = getattr(args, "offered_formats", FORMATS)
    if fmt not in offered:
        parser.commands.get(args.command, parser).error(
            f"--format {fmt}: {args.command} writes {' or '.join(offered)}")
    args.format = fmt
    args.verbose = bool(getattr(args, "verbose", None) or args.top_verbose)
    args.debug = bool(getattr(args, "debug", None) or args.top_debug)
    return args


class UsageError(Exception):
    """A bad flag (argparse's own errors too), flag value or input file: one line on stderr,
    exit code 2."""


class Interrupted(Exception):
    """SIGINT or SIGTERM stopped a command after keeping what was done: one line, exit 130."""


def _load(path, base=None, custom=False, gain_scale=None):
    """A scenario file (on ``base``), a bad one being a usage error; so is a user's controller
    where only ``symbolic`` takes one (``custom`` False), and for the numeric commands a user's
    controller that is not finite somewhere on the physical domain
    (:mod:`pvs_verify.model.domain_scan`, with
    a sweep's ``gain_scale``)."""
    from .model.scenario import ScenarioError, load_scenario

    try:
        s = load_scenario(path, base)
    except ScenarioError as exc:
        raise UsageError(f"{path}: {exc}") from None
    if not custom:
        from .model.closed_loop import structure
        from .model.domain_scan import scan

        try:
            structure(s)               # a user's K the numeric commands cannot take yet
        except ScenarioError as exc:
            raise UsageError(f"{path}: {exc}") from None
        problem = scan(s, gain_scale)
        if problem:
            raise UsageError(f"{path}: {problem}")
    return s


def _writable(flag, path):
    """An output folder that cannot be written is a usage error, found before computing."""
    from .runtime.destinations import DestinationError, ensure_writable_folder

    if path is not None:
        try:
            ensure_writable_folder(path)
        except DestinationError as exc:
            raise UsageError(f"{flag}: {exc}") from None


def _reachable(address, timeout=3.0):
    """A Dask scheduler address that does not answer is a usage error, found in seconds."""
    import socket
    from urllib.parse import urlsplit

    parts = urlsplit(address if "://" in address else f"tcp://{address}")
    try:
        host, port = parts.hostname, parts.port
    except ValueError:
        host = port = None
    if not host or not port:
        raise UsageError(f"--dask: {address!r} is not a scheduler address (tcp://HOST:PORT)")
    try:
        with socket.create_connection((host, port), timeout=timeout):
            pass
    except OSError as exc:
        raise UsageError(f"--dask: no scheduler answers at {address} within {timeout:g} s "
                         f"({exc.strerror or exc})") from None


def _known(ids, known, flag, what, hint):
    unknown = [i for i in ids or [] if i not in known]
    if unknown:
        raise UsageError(f"{flag}: unknown {what} {unknown[0]!r} ({hint})")


def _with_variant(s: "Scenario", variant: str) -> "Scenario":
    """Scenario ``s`` with the controller ``variant`` of ``--variant`` (a usage error where
    the scenario refuses it: a user's K is the proof variant's)."""
    from .model.scenario import ScenarioError

    try:
        return s.with_(controller={"variant": variant})
    except ScenarioError as exc:
        raise UsageError(f"--variant {variant}: {exc}") from None


def _symbolic(args, out):
    from derivations.checks import CLAIM_IDS

    if args.list:
        out.write("\n".join(CLAIM_IDS) + "\n")
        return 0
    scenario = _load(args.scenario, custom=True) if args.scenario else None
    if args.variant:
        from .model.scenario import Scenario

        scenario = _with_variant(scenario or Scenario(), args.variant)
    if scenario is not None and (scenario.controller.custom or args.variant):
        from derivations import controller_claims

        ids = controller_claims.CONTROLLER_CLAIM_IDS
        _known(args.id, ids, "--id", "claim id for one controller",
               "re-derived for it: " + ", ".join(ids))
        budget = controller_claims.BUDGET if args.budget is None else args.budget
        progress = Progress()
        from .studies.commands import controller_verdicts

        verdicts = controller_verdicts(scenario, args.id, progress=progress, budget=budget)
        if args.format == "text":
            where = f" of {args.scenario}" if args.scenario else ""
            out.write(f"controller {scenario.controller.label}{where}: the claims of (19)-(24) "
                      "re-derived for its K and v_xi\n")
    else:
        _known(args.id, CLAIM_IDS, "--id", "claim id", "see pvs-verify symbolic --list")
        progress = Progress()
        from .studies.commands import symbolic_verdicts

        verdicts = symbolic_verdicts(args.id, progress=progress)
    progress.done()
    out.write(render(verdicts, args.format, args.verbose))
    return exit_code(verdicts)


def _scenario(args):
    from .model.experiments import experiment
    from .model.scenario import ScenarioError, from_dict

    s = _load(args.scenario, experiment(args.experiment)) if args.scenario else experiment(
        args.experiment)
    overrides = {}
    if args.variant:
        overrides.setdefault("controller", {})["variant"] = args.variant
    if args.mode:
        overrides.setdefault("simulation", {})["mode"] = args.mode
    if args.estimator:
        overrides.setdefault("estimator", {})["kind"] = args.estimator
    try:
        return from_dict(overrides, s) if overrides else s
    except ScenarioError as exc:
        where = f"{args.scenario}: " if args.scenario else ""
        raise UsageError(f"{where}{exc}") from None


def _simulate(args, out):
    from .outputs.formats import format_simulation
    from .numeric.simulation import exit_code_of_run, simulate, summary

    s = _scenario(args)
    _writable("--plot", args.plot)
    start = time.perf_counter()
    result = simulate(s)
    info = summary(result)
    info["wall_time_s"] = round(time.perf_counter() - start, 3)
    if args.plot:
        from .outputs.plots import plot_run

        info["plots"] = sorted(plot_run(result, args.plot).values())
    out.write(strict_json(info) if args.format == "json" else format_simulation(info))
    return exit_code_of_run(result)


def _check(args, out):
    from .model.numeric_claims import NUMERIC_IDS
    from .numeric.checker import run_checks
    from .studies.commands import check_scenarios

    _known(args.id, NUMERIC_IDS, "--id", "numeric claim id", "one of " + ", ".join(NUMERIC_IDS))
    scenario = _load(args.scenario) if args.scenario else None
    scenarios = check_scenarios(args.experiment, scenario, args.variant)
    progress = Progress()
    verdicts = run_checks(scenarios, args.id, progress)
    progress.done()
    out.write(render(verdicts, args.format, args.verbose))
    return exit_code(verdicts)


def _sweep(args, out):
    from .model.numeric_claims import NUMERIC_IDS
    from .outputs.formats import format_search, format_sweep
    from .studies.commands import sweep_document, sweep_statuses
    from .runtime.journal import JournalError
    from .model.scenario import Scenario, ScenarioError, from_dict
    from .studies.sweep import SPACE, falsify, run_sweep, write_worst_cases

    if args.resume:
        _resume_arguments(args)
    args.variant = args.variant or Variant.PROOF
    args.n = 10 if args.n is None else args.n
    args.seed = 0 if args.seed is None else args.seed
    hint = "one of " + ", ".join(NUMERIC_IDS)
    _known(args.id, NUMERIC_IDS, "--id", "numeric claim id", hint)
    _known([args.search] if args.search else [], NUMERIC_IDS, "--search", "numeric claim id",
           hint)
    base = args.base if args.resume else _with_variant(
        _load(args.scenario, gain_scale=SPACE["gain_scale"]) if args.scenario else Scenario(),
        args.variant)
    if args.duration is not None:           # in its range already; the grid limit is the base's
        try:
            base = from_dict({"duration": args.duration}, base)
        except ScenarioError as exc:
            raise UsageError(f"--duration {number(args.duration)}: {exc}") from None
    _writable("--out", args.out)
    if args.dask:
        _reachable(args.dask)
    if args.search:
        margin, scenario, evals = falsify(args.search, base, seed=args.seed, maxiter=args.maxiter,
                                         out_dir=args.out)
        from .numeric.checker import check_scenario

        (verdict,) = check_scenario(scenario, [args.search])     # certifies a fail
        info = {"claim": args.search, "margin": margin, "evaluations": evals,
                "status": verdict.status, "certified": verdict.detail.get("certified"),
                "scenario": scenario.to_dict()}
        path = os.path.join(args.out, f"counterexample_{args.search}.toml") if args.out else None
        out.write(strict_json(info) if args.format == "json" else format_search(info, path))
        return exit_code([verdict])
    again = f"pvs-verify sweep --resume {args.out}"
    try:
        with _workspace(args.out, bool(args.resume), args.overwrite, again, "sweep"), \
                _stoppable(args.out, again):
            result = run_sweep(args.n, args.seed, base, args.id, args.workers, args.dask,
                               out_dir=args.out, resume=bool(args.resume))
    except JournalError as exc:
        raise UsageError(str(exc)) from None
    paths = write_worst_cases(result, args.out) if args.out else {}
    doc = sweep_document(result, args.n, args.seed, args.variant, paths,
                         _sweep_command(args, base))
    if args.out:
        from .runtime.atomic import write_text

        write_text(os.path.join(args.out, "sweep.json"), strict_json(doc))
    out.write(strict_json(doc) if args.format == "json" else format_sweep(doc))
    return exit_code_of(sweep_statuses(doc))   # the rule of every command


def _sweep_command(args, base):
    """The command that runs this sweep again from the start (``None`` for a resumed sweep
    whose base scenario came from a file, which the journal does not name)."""
    from .model.scenario import Scenario, to_toml

    words = ["pvs-verify", "sweep", "--n", str(args.n), "--seed", str(args.seed), "--variant",
             str(args.variant)]
    if args.scenario:
        words += ["--scenario", args.scenario]
    elif to_toml(base) != to_toml(Scenario(duration=base.duration).with_(
            controller={"variant": args.variant})):
        return None
    if base.duration != Scenario().duration and not args.scenario:
        words += ["--duration", number(base.duration)]
    elif args.duration is not None:
        words += ["--duration", number(args.duration)]
    for claim in args.id or ():
        words += ["--id", claim]
    if args.out:
        words += ["--out", args.out]
    return " ".join(words)


def _resume_arguments(args):
    """``--resume DIR``: the sweep's own settings from its journal; a conflicting flag is a
    usage error."""
    from .runtime.journal import JournalError
    from .studies.sweep import resume_settings

    if args.search or args.scenario:
        raise UsageError("--resume: continues a sweep as it was started; --search and "
                         "--scenario do not apply")
    if args.out not in (None, args.resume):
        raise UsageError(f"--resume {args.resume}: writes into that folder, not --out {args.out}")
    try:
        plan = resume_settings(args.resume)
    except JournalError as exc:
        raise UsageError(f"--resume: {exc}") from None
    n, seed, base = plan.n, plan.seed, plan.base
    ids = None if plan.ids is None else list(plan.ids)
    for flag, given, stored in (("--n", args.n, n), ("--seed", args.seed, seed),
                                ("--id", args.id, ids),
                                ("--variant", args.variant, base.controller.variant),
                                ("--duration", args.duration, base.duration)):
        if given is not None and given != stored:
            raise UsageError(f"{flag} {_said(given)} conflicts with the sweep in {args.resume} "
                             f"({flag} {_said(stored)})")
    args.n, args.seed, args.id, args.out, args.base = n, seed, ids, args.resume, base
    args.variant, args.duration = base.controller.variant, None


def _said(value):
    """A flag's value as a message says it: a number to 6 significant digits, a list of words
    joined."""
    if value is None:
        return "not given"
    if isinstance(value, (int, float)):
        return number(value)
    return " ".join(value) if isinstance(value, list) else str(value)


def _report(args, out):
    from .runtime.journal import JournalError
    from .studies.report import make_report

    if args.sweep and not os.path.isfile(os.path.join(args.sweep, "sweep.json")):
        raise UsageError(f"--sweep: no sweep.json in {args.sweep} (write one with "
                         "pvs-verify sweep --out DIR)")
    _writable("--out", args.out)
    progress = Progress()
    try:
        with _workspace(args.out, args.resume, args.overwrite, "--resume", "report"), \
                _stoppable(args.out, "the same command and --resume"):
            path, verdicts = make_report(args.out, args.sweep, progress, resume=args.resume)
    except JournalError as exc:
        raise UsageError(f"--resume: {exc}") from None
    finally:
        progress.done()
    out.write(path + "\n")
    return exit_code(verdicts)


@contextlib.contextmanager
def _workspace(out_dir, resume, overwrite, resume_command, command):
    """The output folder of long work held for this command (:func:`journal.workspace`): a
    folder holding finished work without --resume or --overwrite, or written by another
    process, is a usage error, found before computing."""
    from .runtime.journal import WHERE, JournalError, workspace

    with contextlib.ExitStack() as stack:
        if out_dir is not None:
            try:
                stack.enter_context(workspace(out_dir, resume, overwrite, resume_command,
                                              WHERE[command]))
            except JournalError as exc:
                raise UsageError(str(exc)) from None
        yield


def _stop_on_signal(signum: int, frame: FrameType | None) -> None:
    """The handler of SIGTERM and SIGINT while long work runs: a stop request
    (:mod:`pvs_verify.runtime.stopping`), arriving in the work as Ctrl-C does, at once or, in
    a step that must not be cut in two (a journal line written and counted), when it ends."""
    from .runtime import stopping

    stopping.request_stop()
    if not stopping.deferred():
        raise KeyboardInterrupt


@contextlib.contextmanager
def _stoppable(out_dir: str | None, resume_command: str):
    """SIGTERM and SIGINT stop the long work inside (this process's handlers are the command
    line's own; the library installs none): exit 130 in one line saying how much was done,
    where in ``out_dir`` it is kept (None: nothing is) and how to continue."""
    import signal

    from .runtime import stopping

    stopping.clear_stop()
    previous = {sig: signal.signal(sig, _stop_on_signal) for sig in (signal.SIGTERM,
                                                                     signal.SIGINT)}

    def interrupted(done: stopping.Stopped | None) -> Interrupted:
        count = f"{done}, " if done else ""
        if out_dir is None:
            return Interrupted(f"{count}nothing kept (no --out folder)")
        where = done.journal if done and done.journal else out_dir
        return Interrupted(f"{count}kept in {where}; continue with: {resume_command}")

    try:
        yield
    except stopping.Stopped as exc:
        raise interrupted(exc) from None
    except KeyboardInterrupt:
        raise interrupted(None) from None
    except Exception:
        if stopping.stop_requested():         # the stop, turned into another exception in C code
            raise interrupted(None) from None
        raise
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _everything(args, out):
    """The default run: every symbolic check, then the numeric checks, in one table."""
    from .studies.commands import default_verdicts

    progress = Progress()
    verdicts = default_verdicts(progress)[0]
    progress.done()
    out.write(render(verdicts, args.format, args.verbose))
    return exit_code(verdicts)


def _repair(args, out):
    from .outputs.formats import format_repair
    from .studies.repair import repair, write_outputs
    from .runtime.journal import JournalError
    from .model.repair_spec import SpecError, as_list, load_spec, structure_base

    try:
        specs = as_list(load_spec(args.spec))
        scenario = _load(args.scenario, custom=False) if args.scenario else None
        for one in specs:
            structure_base(one, scenario)
        if args.n is not None:
            specs = [one.with_(robustness={"n": args.n}) for one in specs]
    except SpecError as exc:
        raise UsageError(f"--spec: {exc}") from None
    _writable("--out", args.out)
    progress = Progress()
    try:
        with _workspace(args.out, args.resume, args.overwrite, "--resume", "repair"), \
                _stoppable(args.out, "the same command and --resume"):
            result = repair(specs, scenario, progress=lambda d, t, stage: progress(d, t, stage),
                            workers=args.workers, out_dir=args.out, resume=args.resume)
            progress.done()
            paths = write_outputs(result, args.out)
    except SpecError as exc:
        raise UsageError(f"--spec: {exc}") from None
    except JournalError as exc:
        raise UsageError(f"--resume: {exc}") from None
    finally:
        progress.done()
    out.write(format_repair(result, paths))
    return 0 if result.met else 1


def _codegen(args, out):
    from .compiled.codegen import generate

    scenario = _load(args.scenario) if args.scenario else None
    _writable("--out", args.out)
    if args.cortex_m4:
        from .compiled.embedded import EmbeddedError, cross_compiler

        try:
            cross_compiler()
        except EmbeddedError as exc:
            raise UsageError(f"--cortex-m4: {exc}") from None
    origin = f"scenario file {args.scenario}" if args.scenario else "the paper's defaults"
    paths = generate(args.out, scenario, origin)
    out.write("\n".join(paths[k] for k in ("c", "h", "params", "program")) + "\n")
    if not args.cortex_m4:
        return 0
    from .compiled.embedded import build_firmware
    from .outputs.formats import format_embedded

    report = build_firmware(paths["c"])
    out.write(format_embedded(report))
    return 1 if report["disallowed"] else 0


def _cache(args, out):
    from .runtime import cache
    from .outputs.formats import format_cache

    freed = cache.clear() if args.clear else None
    doc = {"folder": str(cache.root()),
           "kinds": {kind: {"entries": n, "bytes": size}
                     for kind, (n, size) in cache.contents().items()},
           **({"freed_bytes": freed} if args.clear else {})}
    out.write(strict_json(doc) if args.format == "json" else format_cache(doc))
    return 0


#: Subcommand -> handler(args, out) -> exit code; None is the default run.
COMMANDS = {None: _everything, "symbolic": _symbolic, "check": _check, "sweep": _sweep,
            "report": _report, "simulate": _simulate, "codegen": _codegen, "repair": _repair,
            "cache": _cache}


def _raised(exc, module, name):
    """Whether ``exc`` is ``pvs_verify.<module>.<name>`` (the module is loaded whenever its
    error was raised; checked without importing it)."""
    loaded = sys.modules.get(f"pvs_verify.{module}")
    return loaded is not None and isinstance(exc, getattr(loaded, name))


def _native_error(exc):
    """A scenario asking for a compiled integrator this machine cannot build is an input error
    (``auto`` falls back instead)."""
    return _raised(exc, "compiled.integrators", "NativeError")


def _internal_in_one_line(exc):
    """A cache entry that fails its check again after it was built again, or a journal line
    that cannot be written (a full disk): the documented internal-error exit, in one line."""
    return (_raised(exc, "runtime.cache", "EntryError")
            or _raised(exc, "runtime.journal", "JournalWriteError"))


def _usage_error(exc):
    sys.stderr.write(f"pvs-verify: error: {exc}\n")
    return 2


def main(argv: Sequence[str] | None = None, out: TextIO | None = None) -> int:
    """Run the command line; returns the exit code. The command's output is held until it has
    finished, so an internal error or an interruption never leaves a partial JSON or JUnit
    document on stdout."""
    out = out or sys.stdout
    parser = build_parser()
    try:
        args = _resolve_flags(parser, parser.parse_args(argv))
    except UsageError as exc:
        return _usage_error(exc)
    buffer = io.StringIO()
    try:
        code = COMMANDS[args.command](args, buffer)
    except UsageError as exc:
        return _usage_error(exc)
    except Interrupted as exc:
        sys.stderr.write(f"pvs-verify: interrupted: {exc}\n")
        return EXIT_INTERRUPTED
    except KeyboardInterrupt:
        sys.stderr.write("pvs-verify: interrupted\n")
        return EXIT_INTERRUPTED
    except Exception as exc:    # noqa: BLE001 - a crash is reported, never a result code
        if _internal_in_one_line(exc):
            sys.stderr.write(f"pvs-verify: error: {str(exc).splitlines()[0]}\n")
            return EXIT_INTERNAL
        if _native_error(exc):
            sys.stderr.write("pvs-verify: error: simulation.integrator: the compiled integrator "
                             f"cannot be built here ({str(exc).splitlines()[0]}); use \"auto\" "
                             "or \"cvodes\"\n")
            return 2
        if args.debug:
            traceback.print_exc(file=sys.stderr)
        where = traceback.extract_tb(exc.__traceback__)[-1]
        first = (str(exc).splitlines() or [""])[0]
        sys.stderr.write(f"pvs-verify: internal error: {type(exc).__name__}: {first} (at "
                         f"{os.path.basename(where.filename)}:{where.lineno}"
                         + ("" if args.debug else "; run again with --debug for the traceback")
                         + ")\n")
        return EXIT_INTERNAL
    out.write(buffer.getvalue())
    return code


def run() -> NoReturn:

    """The process entry point (the ``pvs-verify`` script, ``python -m pvs_verify.cli``): exits
    with :func:`main`'s code. An interrupted command ends the process at once with 130, its
    output flushed: Python's own shutdown would turn a KeyboardInterrupt that some extension
    saw unhandled into a death by SIGINT (-2), and the exit code must mean one thing."""
    code = main()
    if code == EXIT_INTERRUPTED:
        for stream in (sys.stdout, sys.stderr):
            stream.flush()
        os._exit(code)
    # The process ends with this command: when it shuts down, what it holds (after a sweep some
    # 100,000 objects) is frozen first, so that the collections of Python's shutdown do not
    # scan it again (0.3 s of a short sweep's process). At exit only: a caller that catches
    # the SystemExit keeps a collector as it was.
    atexit.register(gc.freeze)
    sys.exit(code)


if __name__ == "__main__":
    run()
