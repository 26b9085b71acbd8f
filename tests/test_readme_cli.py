"""The documented command-line reference is the parser's help (issue 8).

The block between the cli-reference markers of docs/cli.md must equal
:func:`twistwalk.cli_reference.cli_reference_markdown`; regenerate it with
``python -m twistwalk.cli_reference --write docs/cli.md``.
"""

import argparse
import difflib
import subprocess
import sys
from pathlib import Path

import pytest

from twistwalk.cli import build_parser
from twistwalk.cli_reference import (
    END_MARKER,
    START_MARKER,
    cli_reference_markdown,
    readme_block,
    replace_readme_block,
)

README = Path(__file__).resolve().parents[1] / "docs" / "cli.md"


def test_readme_cli_reference_matches_the_parser():
    block = readme_block(README.read_text(encoding="utf-8"))
    expected = cli_reference_markdown()
    if block != expected:
        diff = "\n".join(
            difflib.unified_diff(
                block.splitlines(), expected.splitlines(), "docs/cli.md", "parser", lineterm=""
            )
        )
        pytest.fail(
            "docs/cli.md's command-line reference differs from the parser; run "
            f"'python -m twistwalk.cli_reference --write docs/cli.md'\n{diff}"
        )


def test_reference_documents_every_subcommand_and_option():
    text = cli_reference_markdown()
    parser = build_parser()
    subs = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    for name, sub in subs.choices.items():
        assert f"### `twistwalk {name}`" in text
        for action in sub._actions:
            for flag in action.option_strings:
                assert flag in text, f"{name}: {flag} missing"


def test_reference_does_not_depend_on_the_terminal(monkeypatch):
    monkeypatch.setenv("COLUMNS", "40")
    narrow = cli_reference_markdown()
    monkeypatch.setenv("COLUMNS", "250")
    assert cli_reference_markdown() == narrow
    assert max(len(line) for line in narrow.splitlines()) <= 100


def test_a_changed_parser_is_detected():
    parser = build_parser()
    subs = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    subs.choices["simulate"].add_argument("--brand-new-option", help="not in the README")
    assert cli_reference_markdown(parser) != cli_reference_markdown()


def test_replace_block_round_trip():
    text = f"intro\n{START_MARKER}\nold\n{END_MARKER}\noutro\n"
    new = replace_readme_block(text, "new block\n")
    assert readme_block(new) == "new block\n"
    assert new.startswith("intro\n") and new.endswith(f"{END_MARKER}\noutro\n")
    with pytest.raises(ValueError):
        readme_block("no markers")


def test_module_prints_the_reference():
    out = subprocess.run(
        [sys.executable, "-m", "twistwalk.cli_reference"],
        capture_output=True,
        text=True,
        check=True,
    )
    assert out.stdout == cli_reference_markdown()
