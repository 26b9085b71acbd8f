"""Command-line interface: ``twistwalk optimize | tune | simulate | view``.

One parser, one function per subcommand, :func:`main` as the console script.
Errors derived from :class:`twistwalk.errors.TwistwalkError` are printed on one
line (``twistwalk: error: ...``). Exit codes (:class:`ExitCode`, one meaning
each): 0 ok, 1 bad input or failure, 2 usage error (argparse), 3 the robot fell
(``simulate``) or the gains are not certified (``tune``).

One module per subcommand (:mod:`twistwalk.cli.optimize`, ``atlas``, ``tune``,
``simulate``, ``view``, ``campaign``; :data:`COMMANDS`), the shared checks and exit
codes in :mod:`twistwalk.cli.common`. :func:`main` imports only the module of the
command it runs (``twistwalk optimize`` loads neither the simulator nor numba);
``twistwalk --help`` and :func:`build_parser` import them all. Every name of the
former one-module ``cli.py`` is still importable from here (from its module, on
first use).
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from twistwalk import __version__
from twistwalk.cli.common import EPILOG as EPILOG
from twistwalk.cli.common import EXIT_MESSAGES as EXIT_MESSAGES
from twistwalk.cli.common import ExitCode as ExitCode
from twistwalk.cli.common import _flag_message as _flag_message
from twistwalk.cli.common import _NotImplementedYet as _NotImplementedYet
from twistwalk.cli.common import _number as _number
from twistwalk.cli.common import _reference_arg as _reference_arg
from twistwalk.cli.robots import add_robot_flag, command_for
from twistwalk.errors import TwistwalkError

__all__ = ["EXIT_MESSAGES", "ExitCode", "build_parser", "main"]

#: The subcommands, in the order of ``twistwalk --help``: each is the module
#: ``twistwalk.cli.<name>``, whose ``_add_<name>`` adds its parser.
COMMANDS = ("optimize", "tune", "simulate", "view", "campaign", "atlas")

#: The names of the one-module cli.py, still importable from twistwalk.cli: name ->
#: the subcommand module that defines it (imported on first access, :func:`__getattr__`).
_REEXPORTS = {
    **dict.fromkeys(("_add_atlas", "_atlas_walk", "_cmd_atlas"), "atlas"),
    **dict.fromkeys(("_add_campaign", "_cmd_campaign"), "campaign"),
    **dict.fromkeys(
        (
            "_IPOPT_LIMITS",
            "_add_optimize",
            "_cmd_optimize",
            "_optimize_options",
            "_optimize_text",
            "_solve_gait",
        ),
        "optimize",
    ),
    **dict.fromkeys(
        (
            "_DEFAULTS",
            "_SIMULATE_FLAGS",
            "_add_simulate",
            "_add_simulate_controller",
            "_add_simulate_engine",
            "_add_simulate_outputs",
            "_add_simulate_parasitic",
            "_add_simulate_scenario",
            "_barrier_wanted",
            "_check_simulate_work",
            "_cmd_simulate",
            "_law_timing",
            "_rules_warning",
            "_run_name",
            "_simulate_options",
            "_simulate_report",
            "_simulate_table",
        ),
        "simulate",
    ),
    **dict.fromkeys(
        (
            "_SEARCH_KEYS",
            "_TUNE_FLAGS",
            "_TUNE_KEYS",
            "_add_tune",
            "_authority_text",
            "_certified",
            "_cmd_tune",
            "_tune_authority",
            "_tune_integer",
            "_tune_json",
            "_tune_number",
        ),
        "tune",
    ),
    **dict.fromkeys(("_add_view", "_cmd_view", "_view_subject"), "view"),
}


def __getattr__(name: str) -> object:
    """Return a name of the former cli.py from its subcommand module (imported now)."""
    module = _REEXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_REEXPORTS})


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """Return the one argument parser of the ``twistwalk`` command.

    Every subcommand's module is imported and its parser built, unless ``command``
    names one: then only that one is (the others are bare names, which parse no
    command line of theirs and give no help). :func:`main` builds the parser of the
    command it runs, so that a command imports only its own module.
    """
    parser = argparse.ArgumentParser(
        prog="twistwalk",
        description="Finite-time twisting control of a fully actuated planar biped.",
        epilog=EPILOG,
    )
    parser.add_argument("--version", action="version", version=f"twistwalk {__version__}")
    sub = parser.add_subparsers(title="subcommands", dest="command", metavar="COMMAND")
    for name in COMMANDS:
        if command is None or name == command:
            module = importlib.import_module(f"{__name__}.{name}")
            getattr(module, f"_add_{name}")(sub)
            add_robot_flag(sub.choices[name])
        else:
            sub.add_parser(name, add_help=False)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``twistwalk`` command line and return its exit code."""
    argv = sys.argv[1:] if argv is None else list(argv)
    # the first word names the command (the top-level options all exit): only its module
    command = argv[0] if argv and argv[0] in COMMANDS else None
    parser = build_parser(command)
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    try:
        return int(command_for(args.command, args)(args) or 0)
    except TwistwalkError as exc:
        msg = " ".join(str(exc).split())
        print(f"twistwalk: error: {msg}", file=sys.stderr)
        return int(ExitCode.FAILURE)
