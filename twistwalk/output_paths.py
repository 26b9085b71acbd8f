"""Checks that an output path can be written, before any work (no heavy imports).

:func:`check_output_file` and :class:`OutputDirError`, with the two helpers that
:mod:`twistwalk.pipeline.outputs` (the run directories) shares. Kept apart from the
pipeline so that a command that writes one file (``optimize``) checks it without
importing the closed loop (the controller, the simulator and numba).
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from twistwalk.errors import ParameterError

__all__ = ["OutputDirError", "check_output_file"]


class OutputDirError(ParameterError):
    """The output directory cannot take the results (checked before any work)."""


def _writable(d: Path) -> bool:
    """Whether files can be made in the directory ``d`` (permissions, read-only mounts)."""
    if not os.access(d, os.W_OK | os.X_OK):
        return False
    try:  # root passes os.access on any mode; a read-only file system still refuses
        with tempfile.TemporaryFile(dir=d):
            pass
    except OSError:
        return False
    return True


def _first_existing(path: Path) -> Path:
    p = path
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def check_output_file(path: str | Path, flag: str = "--out") -> None:
    """Check that the file ``path`` can be written (its directory made); raise if not."""
    path = Path(path)
    name = str(path)
    if path.is_dir():
        raise OutputDirError(f"{flag} {name!r} is a directory; give a file name")
    base = _first_existing(path.parent)
    if not base.is_dir():
        raise OutputDirError(
            f"{flag} {name!r} cannot be created: {str(base)!r} is a file; give another path"
        )
    if not _writable(base):
        raise OutputDirError(
            f"{flag} {name!r} cannot be written: {str(base)!r} is not writable; choose a "
            f"writable directory with {flag}"
        )
    if path.exists() and not os.access(path, os.W_OK) and not os.access(base, os.W_OK):
        raise OutputDirError(f"{flag} {name!r} is not writable; choose another {flag}")
