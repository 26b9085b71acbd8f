"""Command-line interface: ``twistwalk optimize | tune | simulate | view``.

One parser, one function per subcommand, :func:`main` as the console script.
Errors derived from :class:`twistwalk.errors.TwistwalkError` are printed on one
line (``twistwalk: error: ...``). Exit codes (:class:`ExitCode`, one meaning
each): 0 ok, 1 bad input or failure, 2 usage error (argparse), 3 the robot fell
(``simulate``) or the gains are not certified (``tune``).

One module per subcommand (:mod:`twistwalk.cli.optimize`, ``atlas``, ``tune``,
``simulate``, ``view``, ``campaign``), the shared checks and exit codes in
:mod:`twistwalk.cli.common`; every name of the former one-module ``cli.py`` is
still importable from here.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from twistwalk import __version__

# The names of the one-module cli.py, kept importable from twistwalk.cli.
from twistwalk.cli.atlas import _add_atlas as _add_atlas
from twistwalk.cli.atlas import _atlas_walk as _atlas_walk
from twistwalk.cli.atlas import _cmd_atlas as _cmd_atlas
from twistwalk.cli.campaign import _add_campaign as _add_campaign
from twistwalk.cli.campaign import _cmd_campaign as _cmd_campaign
from twistwalk.cli.common import EPILOG as EPILOG
from twistwalk.cli.common import EXIT_MESSAGES as EXIT_MESSAGES
from twistwalk.cli.common import ExitCode as ExitCode
from twistwalk.cli.common import _flag_message as _flag_message
from twistwalk.cli.common import _NotImplementedYet as _NotImplementedYet
from twistwalk.cli.common import _number as _number
from twistwalk.cli.common import _reference_arg as _reference_arg
from twistwalk.cli.optimize import _IPOPT_LIMITS as _IPOPT_LIMITS
from twistwalk.cli.optimize import _add_optimize as _add_optimize
from twistwalk.cli.optimize import _cmd_optimize as _cmd_optimize
from twistwalk.cli.optimize import _optimize_options as _optimize_options
from twistwalk.cli.optimize import _optimize_text as _optimize_text
from twistwalk.cli.optimize import _solve_gait as _solve_gait
from twistwalk.cli.simulate import _DEFAULTS as _DEFAULTS
from twistwalk.cli.simulate import _SIMULATE_FLAGS as _SIMULATE_FLAGS
from twistwalk.cli.simulate import _add_simulate as _add_simulate
from twistwalk.cli.simulate import _add_simulate_controller as _add_simulate_controller
from twistwalk.cli.simulate import _add_simulate_engine as _add_simulate_engine
from twistwalk.cli.simulate import _add_simulate_outputs as _add_simulate_outputs
from twistwalk.cli.simulate import _add_simulate_parasitic as _add_simulate_parasitic
from twistwalk.cli.simulate import _add_simulate_scenario as _add_simulate_scenario
from twistwalk.cli.simulate import _barrier_wanted as _barrier_wanted
from twistwalk.cli.simulate import _check_simulate_work as _check_simulate_work
from twistwalk.cli.simulate import _cmd_simulate as _cmd_simulate
from twistwalk.cli.simulate import _law_timing as _law_timing
from twistwalk.cli.simulate import _rules_warning as _rules_warning
from twistwalk.cli.simulate import _run_name as _run_name
from twistwalk.cli.simulate import _simulate_options as _simulate_options
from twistwalk.cli.simulate import _simulate_report as _simulate_report
from twistwalk.cli.simulate import _simulate_table as _simulate_table
from twistwalk.cli.tune import _SEARCH_KEYS as _SEARCH_KEYS
from twistwalk.cli.tune import _TUNE_FLAGS as _TUNE_FLAGS
from twistwalk.cli.tune import _TUNE_KEYS as _TUNE_KEYS
from twistwalk.cli.tune import _add_tune as _add_tune
from twistwalk.cli.tune import _authority_text as _authority_text
from twistwalk.cli.tune import _certified as _certified
from twistwalk.cli.tune import _cmd_tune as _cmd_tune
from twistwalk.cli.tune import _tune_authority as _tune_authority
from twistwalk.cli.tune import _tune_integer as _tune_integer
from twistwalk.cli.tune import _tune_json as _tune_json
from twistwalk.cli.tune import _tune_number as _tune_number
from twistwalk.cli.view import _add_view as _add_view
from twistwalk.cli.view import _cmd_view as _cmd_view
from twistwalk.cli.view import _view_subject as _view_subject
from twistwalk.errors import TwistwalkError

__all__ = ["EXIT_MESSAGES", "ExitCode", "build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    """Return the one argument parser of the ``twistwalk`` command."""
    parser = argparse.ArgumentParser(
        prog="twistwalk",
        description="Finite-time twisting control of a fully actuated planar biped.",
        epilog=EPILOG,
    )
    parser.add_argument("--version", action="version", version=f"twistwalk {__version__}")
    sub = parser.add_subparsers(title="subcommands", dest="command", metavar="COMMAND")
    _add_optimize(sub)
    _add_tune(sub)
    _add_simulate(sub)
    _add_view(sub)
    _add_campaign(sub)
    _add_atlas(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``twistwalk`` command line and return its exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    try:
        return int(args.func(args) or 0)
    except TwistwalkError as exc:
        msg = " ".join(str(exc).split())
        print(f"twistwalk: error: {msg}", file=sys.stderr)
        return int(ExitCode.FAILURE)
