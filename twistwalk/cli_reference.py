"""The command-line reference of the docs (``docs/cli.md``), generated from the parser.

:func:`cli_reference_markdown` renders the ``--help`` text of ``twistwalk`` and
of every subcommand (from :func:`twistwalk.cli.build_parser`, so it cannot
describe options that do not exist) as markdown: one heading and one code block
per command. The text is deterministic: it fits in :data:`WIDTH` columns
whatever the terminal (argparse formats it for a ``COLUMNS=100`` terminal, and
the usage lines are wrapped here, because argparse's wrapping of them differs
between Python versions), and colour is off.

``docs/cli.md`` holds the output between the markers :data:`START_MARKER` and
:data:`END_MARKER`; ``tests/test_readme_cli.py`` fails when they differ.
Regenerate the block with::

    python -m twistwalk.cli_reference --write docs/cli.md

(without ``--write`` the markdown is printed on stdout).
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path

#: Width (columns) at which the help text is wrapped.
WIDTH = 100

#: Markers around the generated block in docs/cli.md.
START_MARKER = "<!-- cli-reference:start -->"
END_MARKER = "<!-- cli-reference:end -->"


@contextmanager
def _fixed_terminal(width: int) -> Iterator[None]:
    """Make argparse's formatter see a ``width``-column terminal and no colour support."""
    saved = {k: os.environ.get(k) for k in ("COLUMNS", "LINES", "NO_COLOR", "FORCE_COLOR")}
    os.environ["COLUMNS"] = str(width)
    os.environ["LINES"] = "50"
    os.environ["NO_COLOR"] = "1"
    os.environ.pop("FORCE_COLOR", None)
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _subparsers(parser: argparse.ArgumentParser) -> list[tuple[str, argparse.ArgumentParser]]:
    """Return (name, parser) of every subcommand, in the order they were added."""
    out: list[tuple[str, argparse.ArgumentParser]] = []
    for action in parser._actions:  # argparse keeps no public list of subparsers
        if isinstance(action, argparse._SubParsersAction):
            seen: set[int] = set()
            for name, sub in action.choices.items():
                if id(sub) not in seen:  # aliases map to the same parser
                    seen.add(id(sub))
                    out.append((name, sub))
    return out


def _usage_tokens(usage: str) -> list[str]:
    """Split a one-line usage into words, keeping each bracketed group whole."""
    tokens: list[str] = []
    depth = 0
    current = ""
    for ch in usage:
        if ch == " " and depth == 0:
            if current:
                tokens.append(current)
            current = ""
            continue
        if ch in "[(":
            depth += 1
        elif ch in "])":
            depth -= 1
        current += ch
    if current:
        tokens.append(current)
    return tokens


def _usage(parser: argparse.ArgumentParser, width: int) -> str:
    """Return the usage lines, wrapped between whole option groups.

    argparse's own wrapping of long usages changed between Python versions
    (3.13 breaks inside mutually exclusive groups); the one-line usage did not,
    so it is wrapped here.
    """
    formatter = parser.formatter_class(prog=parser.prog, width=1_000_000)
    formatter.add_usage(parser.usage, parser._actions, parser._mutually_exclusive_groups, "")
    one_line = " ".join(formatter.format_help().split())
    head = f"usage: {parser.prog} "
    words = _usage_tokens(one_line[len(parser.prog) + 1 :])
    indent = " " * len(head)
    lines, line = [], head
    for word in words:
        if line.strip() != head.strip() and line != indent and len(line) + len(word) > width:
            lines.append(line.rstrip())
            line = indent
        line += word + " "
    lines.append(line.rstrip())
    return "\n".join(lines)


def _help_text(parser: argparse.ArgumentParser, width: int) -> str:
    if hasattr(parser, "color"):  # Python >= 3.14 colours help on a terminal
        parser.color = False
    text = parser.format_help()
    lines = [line.rstrip() for line in text.rstrip().splitlines()]
    if not lines or not lines[0].startswith("usage:"):
        raise ValueError(f"unexpected help text of {parser.prog!r}: {text[:60]!r}")
    end = lines.index("") if "" in lines else len(lines)  # usage ends at the first blank line
    return "\n".join([_usage(parser, width), *lines[end:]])


def cli_reference_markdown(parser: argparse.ArgumentParser | None = None) -> str:
    """Return the help of the ``twistwalk`` parser and of each subcommand as markdown.

    Parameters
    ----------
    parser : argparse.ArgumentParser, optional
        The parser to document (default: :func:`twistwalk.cli.build_parser`).

    Returns
    -------
    str
        Markdown ending with a newline: for the main command and then each
        subcommand, a ``###`` heading with the command line and its help text in
        a fenced code block, wrapped at :data:`WIDTH` columns.
    """
    if parser is None:
        from twistwalk.cli import build_parser

        parser = build_parser()
    with _fixed_terminal(WIDTH):
        blocks = [(parser.prog, _help_text(parser, WIDTH - 2))]
        for name, sub in _subparsers(parser):
            blocks.append((f"{parser.prog} {name}", _help_text(sub, WIDTH - 2)))
    parts = []
    for title, text in blocks:
        parts.append(f"### `{title}`\n\n```text\n{text}\n```\n")
    return "\n".join(parts)


def readme_block(text: str) -> str:
    """Return what lies between :data:`START_MARKER` and :data:`END_MARKER` in ``text``.

    Raises
    ------
    ValueError
        If the markers are missing, repeated or out of order.
    """
    if text.count(START_MARKER) != 1 or text.count(END_MARKER) != 1:
        raise ValueError(f"expected exactly one {START_MARKER!r} and one {END_MARKER!r}")
    start = text.index(START_MARKER) + len(START_MARKER)
    end = text.index(END_MARKER)
    if end < start:
        raise ValueError(f"{END_MARKER!r} comes before {START_MARKER!r}")
    return text[start:end].strip("\n") + "\n"


def replace_readme_block(text: str, markdown: str) -> str:
    """Return ``text`` with the block between the markers replaced by ``markdown``."""
    readme_block(text)  # validates the markers
    head, rest = text.split(START_MARKER, 1)
    _, tail = rest.split(END_MARKER, 1)
    return f"{head}{START_MARKER}\n{markdown.strip(chr(10))}\n{END_MARKER}{tail}"


def main(argv: Sequence[str] | None = None) -> int:
    """Print the reference, or write it into a file's marked block (``--write FILE``)."""
    ap = argparse.ArgumentParser(
        prog="python -m twistwalk.cli_reference",
        description="Print the twistwalk command-line reference as markdown, or update the "
        "block between the cli-reference markers of a file (docs/cli.md).",
    )
    ap.add_argument("--write", metavar="FILE", default=None, help="update this file in place")
    args = ap.parse_args(argv)
    markdown = cli_reference_markdown()
    if args.write is None:
        sys.stdout.write(markdown)
        return 0
    path = Path(args.write)
    path.write_text(replace_readme_block(path.read_text(encoding="utf-8"), markdown), "utf-8")
    print(f"updated the command-line reference in {path}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
