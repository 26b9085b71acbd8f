"""No module under twistwalk/ is over 800 lines, except the known ones below.

The limit keeps a module one concern a reader can hold; a module that grows
past it is split along its seams (as twistwalk.viz.meshcat_view and
twistwalk.gaitopt.problem were).
"""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MAX_LINES = 800

#: Modules over the limit when it was set (lines then), not split yet. Shrink this
#: set, never grow it: a module here that falls under the limit fails the test below
#: until it is removed from the set.
KNOWN_EXCEPTIONS: set[str] = set()  # every module is under the limit now


def _line_counts() -> dict[str, int]:
    return {
        p.relative_to(ROOT).as_posix(): len(p.read_text().splitlines())
        for p in sorted((ROOT / "twistwalk").rglob("*.py"))
    }


def test_no_module_over_the_limit():
    over = {m: n for m, n in _line_counts().items() if n > MAX_LINES}
    new = {m: n for m, n in over.items() if m not in KNOWN_EXCEPTIONS}
    assert not new, f"modules over {MAX_LINES} lines (split them along their seams): {new}"


def test_the_known_exceptions_are_still_exceptions():
    counts = _line_counts()
    stale = sorted(m for m in KNOWN_EXCEPTIONS if counts.get(m, 0) <= MAX_LINES)
    assert not stale, f"no longer over {MAX_LINES} lines (or gone): drop them from the set: {stale}"
