"""Runs to show: discover the run directories under a directory and read each one.

``twistwalk simulate --out DIR`` writes either one run into ``DIR`` (``DIR/run.npz``,
``DIR/summary.json``) or one run per subdirectory (``DIR/<name>/run.npz``, ...,
with a top-level ``DIR/summary.json`` comparing them). :func:`find_runs` finds
them; :func:`select_runs` applies ``--run NAME``; :func:`load_shown_run` reads
a run and what its ``summary.json`` says about a fall.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from twistwalk.errors import ReferenceFileError
from twistwalk.viz.motion import WalkMotion, load_run, read_run_arrays

if TYPE_CHECKING:  # pragma: no cover
    from twistwalk.model.biped import Biped

__all__ = ["ShownRun", "find_runs", "load_shown_run", "select_runs"]

_WRITE_HINT = "write one with 'twistwalk simulate --out DIR'"


@dataclass(frozen=True)
class ShownRun:
    """A run as the 3D view shows it: the motion and what happened in it.

    Attributes
    ----------
    name : str
        Label of the run (its directory name).
    motion : WalkMotion
        The walk.
    step_index : np.ndarray or None
        0-based step of each sample of ``motion`` (shape (n,)); None if unknown.
    fell : bool or None
        Whether the run fell (``summary.json``'s ``fell``); None if unknown.
    fall_time_s : float or None
        When the fall was detected (s); None if it did not fall or is unknown.
    fall_reason : str
        Why (``summary.json``'s ``fall_reason``), empty if it did not fall.
    """

    name: str
    motion: WalkMotion
    step_index: np.ndarray | None = None
    fell: bool | None = None
    fall_time_s: float | None = None
    fall_reason: str = ""

    def __post_init__(self) -> None:
        n = self.motion.time_s.size
        if self.step_index is not None:
            steps = np.asarray(self.step_index)
            if steps.shape != (n,) or not np.issubdtype(steps.dtype, np.integer):
                raise ReferenceFileError(
                    f"{self.motion.source}: step_index has shape {steps.shape} and dtype "
                    f"{steps.dtype}, expected ({n},) integers"
                )
            object.__setattr__(self, "step_index", steps.astype(np.int64))
        if self.fall_time_s is not None and not math.isfinite(self.fall_time_s):
            raise ReferenceFileError(
                f"{self.motion.source}: fall_time_s={self.fall_time_s!r} must be finite"
            )


def find_runs(directory: str | os.PathLike[str]) -> tuple[tuple[str, Path], ...]:
    """Find the runs in ``directory``: itself if it holds ``run.npz``, else its subdirectories.

    Returns
    -------
    tuple of (name, path)
        Sorted by name; the name is the directory's name.

    Raises
    ------
    ReferenceFileError
        If ``directory`` does not exist, is not a directory, or holds no run.
    """
    d = Path(directory)
    if not d.exists():
        raise ReferenceFileError(f"run directory {str(d)!r} does not exist ({_WRITE_HINT})")
    if not d.is_dir():
        raise ReferenceFileError(f"run directory {str(d)!r} is not a directory")
    if (d / "run.npz").exists():
        return ((d.resolve().name or str(d), d),)
    subs = sorted(p for p in d.iterdir() if p.is_dir() and (p / "run.npz").exists())
    if not subs:
        raise ReferenceFileError(
            f"run directory {str(d)!r} holds no run: neither {str(d / 'run.npz')!r} nor "
            f"a subdirectory with a run.npz ({_WRITE_HINT})"
        )
    return tuple((p.name, p) for p in subs)


def select_runs(
    directory: str | os.PathLike[str], run_name: str | None = None
) -> tuple[tuple[str, Path], ...]:
    """Return the runs of ``directory`` to show: all, or the one named ``run_name``.

    Raises
    ------
    ReferenceFileError
        From :func:`find_runs`, or if no run is named ``run_name`` (the message
        lists the names).
    """
    runs = find_runs(directory)
    if run_name is None:
        return runs
    chosen = tuple(r for r in runs if r[0] == run_name)
    if not chosen:
        names = ", ".join(name for name, _ in runs)
        raise ReferenceFileError(
            f"--run {run_name!r}: no run of that name in {str(directory)!r}; choose one of: {names}"
        )
    return chosen


def _read_summary(path: Path) -> dict:
    """Fall fields of ``summary.json`` (empty if the file is absent)."""
    if not path.is_file():
        return {}
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise ReferenceFileError(
            f"cannot read summary file {str(path)!r} ({type(exc).__name__}); "
            "re-run 'twistwalk simulate --out' to write it again"
        ) from None
    if not isinstance(data, dict):
        raise ReferenceFileError(
            f"summary file {str(path)!r} is not a JSON object; "
            "re-run 'twistwalk simulate --out' to write it again"
        )
    return data


def _fall_fields(summary: dict, path: Path) -> tuple[bool | None, float | None, str]:
    fell = summary.get("fell")
    time_s = summary.get("fall_time_s")
    reason = summary.get("fall_reason") or ""
    bad = (
        (fell is not None and not isinstance(fell, bool))
        or (time_s is not None and not isinstance(time_s, (int, float)))
        or not isinstance(reason, str)
    )
    if bad:
        raise ReferenceFileError(
            f"summary file {str(path)!r}: fell={fell!r}, fall_time_s={time_s!r}, "
            f"fall_reason={reason!r} are not a bool, a number and a text; "
            "re-run 'twistwalk simulate --out' to write it again"
        )
    if not fell:
        return fell, None, ""
    return True, None if time_s is None else float(time_s), reason


def load_shown_run(
    run_dir: str | os.PathLike[str], name: str | None = None, biped: Biped | None = None
) -> ShownRun:
    """Read the run in ``run_dir`` (:func:`~twistwalk.viz.motion.load_run`) and its fall.

    ``step_index`` comes from ``run.npz``; ``fell``, ``fall_time_s`` and
    ``fall_reason`` from ``summary.json`` next to it (unknown if absent).
    """
    d = Path(run_dir)
    motion = load_run(d, biped)
    arrays = read_run_arrays(d / "run.npz")
    steps = arrays.get("step_index")
    if steps is not None and steps.shape == (motion.time_s.size - 1,):
        steps = np.concatenate([steps, steps[-1:]])
    fell, fall_time_s, reason = _fall_fields(_read_summary(d / "summary.json"), d / "summary.json")
    return ShownRun(
        name=name if name is not None else (d.resolve().name or str(d)),
        motion=motion,
        step_index=steps,
        fell=fell,
        fall_time_s=fall_time_s,
        fall_reason=reason,
    )
