"""``--robot NAME``: the robot of every command, and the commands each robot has.

Every subcommand takes ``--robot`` (default ``biped7``, :data:`DEFAULT_ROBOT`). The
name is checked against the registry (:func:`twistwalk.robots.get_robot`) before
any work: an unknown robot is one line naming the registered ones. For a robot
other than the default, a command runs the runner registered in :data:`RUNNERS`
for that pair; a pair without one, or a flag the runner does not read, is refused
in one line (nothing silently ignored).
"""

from __future__ import annotations

import argparse
import importlib
from collections.abc import Callable
from dataclasses import dataclass

from twistwalk.errors import ParameterError
from twistwalk.robots.registry import DEFAULT_ROBOT, get_robot, robot_names

__all__ = [
    "RUNNERS",
    "Runner",
    "UnsupportedRobotError",
    "add_robot_flag",
    "command_for",
    "flags_given",
    "parser_defaults",
]


class UnsupportedRobotError(ParameterError):
    """A registered robot that a command (or one of its flags) does not serve yet."""


@dataclass(frozen=True)
class Runner:
    """The function that runs ``command`` for a robot, and the flags it reads.

    ``target`` is ``"module:function"`` (imported when the command runs);
    ``flags`` are the argparse destinations it reads besides ``robot``.
    """

    target: str
    flags: tuple[str, ...]

    def load(self) -> Callable[[argparse.Namespace], int]:
        """Import and return the function."""
        module, name = self.target.split(":")
        return getattr(importlib.import_module(module), name)


#: (command, robot) -> its runner, for every robot but the default.
RUNNERS: dict[tuple[str, str], Runner] = {
    ("optimize", "rabbit"): Runner(
        "twistwalk.cli.rabbit:optimize_rabbit",
        ("speed", "intervals", "out", "json", "plot", "quiet"),
    ),
    ("simulate", "rabbit"): Runner(
        "twistwalk.cli.rabbit:simulate_rabbit",
        (
            "steps",
            "no_push",
            "engine",
            "out",
            "reference",
            "certified",
            "settling_time",
            "initial_error",
            "json",
        ),
    ),  # fmt: skip
    ("view", "rabbit"): Runner(
        "twistwalk.cli.rabbit:view_rabbit",
        ("run_dir", "html", "speed", "fps", "host", "no_open"),
    ),
    ("campaign", "rabbit"): Runner(
        "twistwalk.cli.campaign:campaign_rabbit",
        (
            "spec",
            "out",
            "workers",
            "scheduler",
            "new",
            "report",
            "no_figures",
            "quiet",
            "json",
            "reference",
        ),
    ),
    ("atlas", "rabbit"): Runner(
        "twistwalk.cli.atlas:atlas_rabbit",
        ("speeds", "step_lengths", "intervals", "out", "new", "no_figures", "json"),
    ),
    # the rules and the certificate are the error dynamics' own: no robot in them
    ("tune", "rabbit"): Runner(
        "twistwalk.cli.tune:_cmd_tune",
        (
            "N",
            "r0",
            "settling_time",
            "beta",
            "eta",
            "epsilon",
            "rho",
            "gains",
            "boundary_layer",
            "certified",
            "seed",
            "samples",
            "json",
        ),
    ),  # fmt: skip
}


def add_robot_flag(parser: argparse.ArgumentParser) -> None:
    """Add ``--robot NAME`` to a subcommand's parser (which it also records, for the defaults)."""
    parser.set_defaults(_subparser=parser)
    parser.add_argument(
        "--robot",
        default=DEFAULT_ROBOT,
        metavar="NAME",
        help=f"the robot: {', '.join(robot_names())} ({DEFAULT_ROBOT})",
    )


def command_for(command: str, args: argparse.Namespace) -> Callable[[argparse.Namespace], int]:
    """Return the function that runs ``command`` for ``args.robot`` (checked first).

    Raises
    ------
    UnknownRobotError
        ``--robot`` names no registered robot.
    UnsupportedRobotError
        The command has no runner for that robot, or a flag given is not one it reads.
    """
    name = getattr(args, "robot", DEFAULT_ROBOT)
    robot = get_robot(name, where=f"{command} --robot")
    if robot.name == DEFAULT_ROBOT:
        return args.func
    runner = RUNNERS.get((command, robot.name))
    if runner is None:
        served = sorted({DEFAULT_ROBOT} | {r for c, r in RUNNERS if c == command})
        raise UnsupportedRobotError(
            f"{command} --robot {robot.name}: not available for this robot yet; {command} "
            f"runs for {', '.join(served)}"
        )
    given = flags_given(args)
    stray = sorted(given - set(runner.flags) - {"robot"})
    if stray:
        parser = args._subparser
        flags = ", ".join(_flag(parser, f) for f in stray)
        reads = ", ".join(_flag(parser, f) for f in runner.flags)
        raise UnsupportedRobotError(
            f"{command} --robot {robot.name}: {flags} "
            f"{'does' if len(stray) == 1 else 'do'} not apply to this robot; its flags "
            f"are {reads}"
        )
    return runner.load()


def _flag(parser: argparse.ArgumentParser, dest: str) -> str:
    """How the command line spells the destination ``dest`` (its option, or its metavar)."""
    for action in parser._actions:
        if action.dest == dest:
            if action.option_strings:
                return max(action.option_strings, key=len)
            return str(action.metavar or dest).upper()
    return "--" + dest.replace("_", "-")


def flags_given(args: argparse.Namespace) -> set[str]:
    """Return the destinations whose value differs from what an empty command line gives."""
    defaults = parser_defaults(args._subparser)
    return {
        dest
        for dest, value in vars(args).items()
        if dest not in ("func", "command") and not dest.startswith("_")
        and defaults.get(dest) != value
    }  # fmt: skip


def parser_defaults(parser: argparse.ArgumentParser) -> dict[str, object]:
    """Return the namespace argparse starts from: each destination's first action's default.

    (``parser.get_default`` returns the first *non-None* default, which differs for a
    pair of flags sharing a destination, e.g. ``--dcm-barrier`` / ``--no-dcm-barrier``.)
    """
    out: dict[str, object] = {}
    for action in parser._actions:  # argparse has no public list of its actions
        if action.dest != argparse.SUPPRESS and action.dest not in out:
            if action.default is not argparse.SUPPRESS:
                out[action.dest] = action.default
    return out
