"""Shared pieces of the ``twistwalk`` command: exit codes, the epilog, the number checks.

:class:`ExitCode` and :data:`EXIT_MESSAGES` (the epilog :data:`EPILOG` of every
``--help``), :func:`_number` and :func:`_flag_message` (the one-line errors of bad
flags) and :func:`_reference_arg` (the ``--reference`` of ``tune`` and ``simulate``).
"""

from __future__ import annotations

from enum import IntEnum

from twistwalk.errors import TwistwalkError


class ExitCode(IntEnum):
    """Exit codes of ``twistwalk`` (:data:`EXIT_MESSAGES` says what each means)."""

    OK = 0
    FAILURE = 1
    USAGE = 2
    FELL_OR_NOT_CERTIFIED = 3


#: What each exit code means (the epilog of every ``--help``).
EXIT_MESSAGES = {
    ExitCode.OK: "ok",
    ExitCode.FAILURE: "bad input or failure (one line 'twistwalk: error: ...' on stderr)",
    ExitCode.USAGE: "usage error (unknown option, missing argument)",
    ExitCode.FELL_OR_NOT_CERTIFIED: "simulate: the robot fell; tune: the gains are not "
    "certified (the certificate's verdict is not PASS)",
}

EPILOG = "exit codes: " + "; ".join(f"{int(c)} {m}" for c, m in EXIT_MESSAGES.items())


class _NotImplementedYet(TwistwalkError, NotImplementedError):
    """A subcommand whose stage has not landed yet."""


def _number(option: str, text: str, count: int = 1) -> float | tuple[float, ...]:
    """Parse ``count`` comma-separated numbers of a CLI option, or raise ParameterError."""
    from twistwalk.errors import ParameterError

    parts = [s.strip() for s in str(text).split(",")]
    try:
        values = tuple(float(s) for s in parts)
    except ValueError:
        values = ()
    if len(values) != count or not all(v == v and abs(v) != float("inf") for v in values):
        want = "a number" if count == 1 else f"{count} comma-separated numbers"
        raise ParameterError(f"{option} {text!r} is not {want}")
    return values[0] if count == 1 else values


def _flag_message(exc: Exception, flags: dict[str, str], texts: dict[str, str]) -> str:
    """``exc``'s message with a leading ``name=value`` replaced by ``--flag 'text'``."""
    import re

    msg = str(exc)
    m = re.match(r"(\w+)=", msg)
    if m and m.group(1) in flags:
        name = m.group(1)
        value_end = msg.find(" ", m.end())
        rest = msg[value_end:] if value_end > 0 else ""
        rest = re.sub(rf"\b{name}\b", flags[name], rest)
        rest = re.sub(r" violates 0 < \S+ < inf", " must be a number > 0", rest)
        return f"{flags[name]} {texts.get(name, msg[m.end() : value_end])!r}{rest}"
    return msg


def _reference_arg(path: str | None) -> object:
    """Load the reference of ``--reference`` (the bundled one if None); errors name the flag."""
    from twistwalk.errors import ReferenceFileError
    from twistwalk.gaitopt.reference import Reference, load_default_reference

    if path is None:
        return load_default_reference()
    try:
        return Reference.load(path)
    except ReferenceFileError as exc:
        raise ReferenceFileError(
            f"--reference: {exc}; give a file written by 'twistwalk optimize --out FILE', "
            "or leave --reference out for the bundled one"
        ) from None
