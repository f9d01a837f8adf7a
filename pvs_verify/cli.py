"""The ``pvs-verify`` command line.

Exit codes (contract): 0 every verdict is pass or conditional; 1 some claim fails; 2 usage or
input error; 3 some check could not run (error) or stayed inconclusive (3 wins over 1: the run is
incomplete).
"""

import argparse
import sys
import time

from . import __version__
from .output import FORMATS, render
from .verdict import exit_code

EXIT_HELP = """\
exit codes:
  0  every verdict is pass or conditional
  1  some claim of the paper fails (the table says which, and the corrected form)
  2  usage or input error (bad flag, bad scenario file)
  3  some check could not run (error) or stayed inconclusive
"""


class Progress:
    """Progress lines on stderr, only when stderr is a terminal (json/junit stay clean)."""

    def __init__(self, stream=None):
        self.stream = stream or sys.stderr
        self.live = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.start = time.perf_counter()

    def __call__(self, i, n, label):
        if self.live:
            self.stream.write(f"\r\033[K[{i + 1}/{n}] {label} "
                              f"({time.perf_counter() - self.start:.1f} s)")
            self.stream.flush()

    def done(self):
        if self.live:
            self.stream.write(f"\r\033[Kdone in {time.perf_counter() - self.start:.1f} s\n")


def _add_output_flags(p):
    p.add_argument("--format", choices=FORMATS, default="text",
                   help="text table (default), JSON per the contract, or JUnit XML; on stdout")
    p.add_argument("-v", "--verbose", action="store_true",
                   help="show every detail of every non-passing verdict")


def build_parser():
    parser = argparse.ArgumentParser(
        prog="pvs-verify",
        description="Check, claim by claim, the paper 'Passivity based visual servoing of mobile "
                    "robots with dynamics compensation'. With no subcommand: every check on the "
                    "paper's defaults.",
        epilog=EXIT_HELP + "\nexample:\n  pvs-verify --format json > verdicts.json",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"pvs-verify {__version__}")
    _add_output_flags(parser)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    sym = sub.add_parser(
        "symbolic", help="derive the models with sympy and check every printed formula",
        description="Derive J1, J2, J0, J, J_T and the proof steps from the geometry and compare "
                    "them with the paper's printed formulas.",
        epilog=EXIT_HELP + "\nexamples:\n  pvs-verify symbolic\n"
               "  pvs-verify symbolic --id kinematic.v_printed --verbose\n"
               "  pvs-verify symbolic --format json",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    _add_output_flags(sym)
    sym.add_argument("--id", action="append", metavar="CLAIM",
                     help="run only this claim id (repeatable); see --list")
    sym.add_argument("--list", action="store_true", help="list the claim ids and exit")
    return parser


def _symbolic(args, out):
    from derivations.verdicts import CLAIM_IDS, run_all

    if args.list:
        out.write("\n".join(CLAIM_IDS) + "\n")
        return 0
    ids = args.id
    if ids:
        unknown = [i for i in ids if i not in CLAIM_IDS]
        if unknown:
            raise UsageError(f"--id: unknown claim id {unknown[0]!r} (see pvs-verify symbolic --list)")
    progress = Progress()
    verdicts = run_all(ids, progress=progress)
    progress.done()
    out.write(render(verdicts, args.format, args.verbose))
    return exit_code(verdicts)


class UsageError(Exception):
    """A bad flag value or input file: one line on stderr, exit code 2."""


def main(argv=None, out=None):
    out = out or sys.stdout
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        if args.command in (None, "symbolic"):
            if args.command is None:
                args.id, args.list = None, False
            return _symbolic(args, out)
        parser.error(f"unknown command {args.command}")
    except UsageError as exc:
        sys.stderr.write(f"pvs-verify: error: {exc}\n")
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
