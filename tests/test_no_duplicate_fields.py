"""No class under twistwalk/ declares the same field twice.

A dataclass, a NamedTuple or any class body with two annotated assignments of
one name is valid Python: the last one silently wins (its default, its type),
so the first is dead text that a reader takes for the field.
"""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "twistwalk"


def duplicate_fields(source: str, filename: str = "<source>") -> list[str]:
    """``file:line: Class.field`` for every repeated annotated field of a class body."""
    found = []
    for node in ast.walk(ast.parse(source, filename)):
        if not isinstance(node, ast.ClassDef):
            continue
        seen: dict[str, int] = {}
        for stmt in node.body:
            if isinstance(stmt, ast.AnnAssign) and isinstance(stmt.target, ast.Name):
                name = stmt.target.id
                if name in seen:
                    found.append(
                        f"{filename}:{stmt.lineno}: {node.name}.{name} "
                        f"(first declared on line {seen[name]})"
                    )
                else:
                    seen[name] = stmt.lineno
    return found


def test_the_check_finds_a_duplicate():
    source = (
        "from dataclasses import dataclass\n"
        "@dataclass\n"
        "class Options:\n"
        "    tol: float = 1e-3\n"
        "    other: int = 0\n"
        "    tol: float = 1e-6\n"
    )
    assert duplicate_fields(source, "x.py") == ["x.py:6: Options.tol (first declared on line 4)"]


def test_no_class_declares_a_field_twice():
    files = sorted(PACKAGE.rglob("*.py"))
    assert files, f"no Python files under {PACKAGE}"
    found = [d for f in files for d in duplicate_fields(f.read_text(), str(f))]
    if found:
        pytest.fail("fields declared twice (the last one wins):\n" + "\n".join(found))
