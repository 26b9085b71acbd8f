"""Building an atlas: continuation over the grid, one verified reference file per cell, resumable.

Layout of an atlas directory:

* ``atlas.json`` — the index: format, the grid (:meth:`AtlasGrid.to_dict`),
  and one entry per finished cell (status, the numbers of
  :func:`~twistwalk.atlas.metrics.gait_metrics`, IPOPT's status and
  iterations per attempt, times, warm or cold start). Rewritten atomically
  (temporary file + ``os.replace``) after every cell, so an interruption loses
  at most the cell being solved.
* ``<cell>.npz`` — the reference of each solved cell (:meth:`Reference.save`),
  written before its entry; only cells whose IPOPT status is Solve_Succeeded
  *and* whose :meth:`Reference.verify` passes (``status == "ok"``) have one.
* ``<cell>.lam.npz`` — IPOPT's multipliers (lam_x, lam_g) at that solution,
  for the warm starts of its neighbours (also after a resume).

Continuation: cells are solved in :func:`~twistwalk.atlas.grid.continuation_order`
(breadth first from the cell nearest the default gait). A cell with a solved
4-neighbour is warm-started from it: its motion (:func:`warm_guess`) and, with
``dual=True`` (default), its multipliers with IPOPT's warm-start options
(:meth:`GaitProblem.solve`'s ``multipliers``, at most
:data:`DUAL_MAX_ITERATIONS` iterations; if that fails, the motion alone); if
the warm start fails, the cell is solved again from the plain default guess
(cold). A cell that fails both keeps IPOPT's status and the binding constraint group named by
:meth:`GaitProblem.diagnose`.

Resume: a cell with an entry is finished and not solved again (failed cells
included), unless its entry says ``ok`` and its file is gone. A directory
whose index records another grid or other options is refused unless
``new=True``, which deletes the old index and the files it lists.
"""

from __future__ import annotations

import json
import os
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from twistwalk.atlas.grid import AtlasGrid, Cell, continuation_order, nearest_solved
from twistwalk.atlas.metrics import gait_metrics
from twistwalk.errors import ParameterError, ReferenceFileError
from twistwalk.gaitopt.initial_guess import InitialGuess
from twistwalk.gaitopt.problem import GaitProblem
from twistwalk.gaitopt.reference import Reference

INDEX_NAME = "atlas.json"
FORMAT_NAME = "twistwalk-atlas"
FORMAT_VERSION = 1

#: Iteration limit of a warm start with the neighbour's multipliers: past it, the motion
#: alone is tried (on the default atlas such solves take 21-39 iterations; near the edge
#: of the feasible region some wander for 130-270, where the motion alone needs 40-60).
DUAL_MAX_ITERATIONS = 60

#: Called after every finished cell with its entry.
CellCallback = Callable[[dict[str, Any]], None]


@dataclass(frozen=True, eq=False)
class Solved:
    """A solved cell as a warm start: its name, gait and IPOPT multipliers (lam_x, lam_g)."""

    name: str
    ref: Reference
    multipliers: tuple[np.ndarray, np.ndarray] | None = None


def multipliers_path(out: Path, entry: dict[str, Any]) -> Path:
    """Path of the multipliers file of an ok cell."""
    return out / f"{entry['name']}.lam.npz"


def _save_multipliers(path: Path, lam: tuple[np.ndarray, np.ndarray]) -> None:
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, lam_x=lam[0], lam_g=lam[1])
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _load_multipliers(path: Path) -> tuple[np.ndarray, np.ndarray] | None:
    """Return the multipliers of ``path``, or None if it is missing or unreadable."""
    try:
        with np.load(path) as z:
            return np.array(z["lam_x"]), np.array(z["lam_g"])
    except (OSError, KeyError, ValueError):
        return None


def warm_guess(neighbour: Reference, problem: GaitProblem) -> InitialGuess:
    """Return the neighbour's solution as an initial guess of ``problem`` (same intervals).

    The motion is kept at the same phase s = t/T: q(s) unchanged, q̇ scaled by
    T_old/T_new and q̈ by (T_old/T_new)², so that the guess is the neighbour's
    gait played at the new step time (the new step length and speed are left
    to IPOPT).
    """
    if neighbour.intervals != problem.options.intervals:
        raise ParameterError(
            f"warm start from a gait of {neighbour.intervals} intervals for a problem of "
            f"{problem.options.intervals}"
        )
    r = neighbour.step_time_s / problem.options.step_time_s
    return InitialGuess(
        t_s=problem.t_s.copy(),
        q=neighbour.q.copy(),
        v=neighbour.v * r,
        a=neighbour.a * r**2,
        kind=f"warm({neighbour.options.speed_m_s:g} m/s, {neighbour.step_time_s:g} s)",
    )


# --------------------------------------------------------------------------- index
def index_path(out_dir: str | Path) -> Path:
    """Path of the index of the atlas in ``out_dir``."""
    return Path(out_dir) / INDEX_NAME


def load_index(out_dir: str | Path, robot: str = "biped7") -> dict[str, Any]:
    """Read ``out_dir/atlas.json``, an atlas of ``robot`` (its ``robot`` key; biped7 if none).

    Raises
    ------
    ReferenceFileError
        If it is missing, not an atlas index of this format, or of another robot.
    """
    path = index_path(out_dir)
    if not path.is_file():
        raise ReferenceFileError(
            f"{str(path)!r} does not exist: build the atlas first ('twistwalk atlas --out "
            f"{out_dir}')"
        )
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise ReferenceFileError(f"atlas index {str(path)!r} is unreadable: {exc}") from None
    if data.get("format") != FORMAT_NAME or data.get("format_version") != FORMAT_VERSION:
        raise ReferenceFileError(
            f"{str(path)!r} is not a {FORMAT_NAME} index of version {FORMAT_VERSION}"
        )
    stored = data.get("robot", "biped7")
    if stored != robot:
        raise ReferenceFileError(
            f"{str(path)!r} is an atlas of robot {stored!r}, not {robot!r}: give --robot "
            f"{stored}, or another directory"
        )
    return data


def write_json_atomic(path: Path, data: Any) -> None:
    """Write JSON to ``path`` through a temporary file and ``os.replace`` (never half a file)."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as fh:
            json.dump(data, fh, indent=1, allow_nan=True)
        os.chmod(tmp, 0o644)  # mkstemp makes it private; the index is an ordinary output
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _open_index(grid: AtlasGrid, out: Path, new: bool, robot: str = "biped7") -> dict[str, Any]:
    """Return the index to continue: the existing one of the same grid, or a fresh one.

    ``grid`` is any grid with ``to_dict`` (biped7's :class:`AtlasGrid`, RABBIT's
    :class:`twistwalk.hzd.atlas.HzdAtlasGrid`); an index of another robot is refused.
    """
    fresh = {
        "format": FORMAT_NAME,
        "format_version": FORMAT_VERSION,
        **({} if robot == "biped7" else {"robot": robot}),
        "grid": grid.to_dict(),
        "cells": {},
    }
    if not index_path(out).exists():
        return fresh
    old = load_index(out, robot)
    if old["grid"] == grid.to_dict():
        if new:
            _delete_atlas(out, old)
            return fresh
        return old
    if not new:
        diff = sorted(k for k in old["grid"] if old["grid"][k] != grid.to_dict().get(k))
        raise ParameterError(
            f"--out {str(out)!r} holds an atlas of another grid or other options (they differ "
            f"in {', '.join(diff)}); give --new to delete it and start again, or another --out"
        )
    _delete_atlas(out, old)
    return fresh


def _delete_atlas(out: Path, old: dict[str, Any]) -> None:
    for entry in old["cells"].values():
        if entry.get("file"):
            (out / entry["file"]).unlink(missing_ok=True)
            multipliers_path(out, entry).unlink(missing_ok=True)
    for name in ("walking.json", "walking.md", INDEX_NAME):
        (out / name).unlink(missing_ok=True)


def _finished(entry: dict[str, Any] | None, out: Path) -> bool:
    if entry is None:
        return False
    return entry["status"] != "ok" or (out / entry["file"]).is_file()


# --------------------------------------------------------------------------- build
def build_atlas(
    grid: AtlasGrid,
    out_dir: str | Path,
    new: bool = False,
    biped=None,
    on_cell: CellCallback | None = None,
    dual: bool = True,
) -> dict[str, Any]:
    """Solve every unfinished cell of ``grid`` by continuation into ``out_dir``; return the index.

    Parameters
    ----------
    grid : AtlasGrid
        The cells.
    out_dir : str or Path
        The atlas directory (created if needed).
    new : bool
        Delete an atlas of another grid (or this one) in ``out_dir`` and start again.
    biped : Biped, optional
        The robot (loaded if omitted).
    on_cell : callable, optional
        Called with each finished cell's entry, after the index is written.
    dual : bool
        Warm starts pass the neighbour's multipliers too (module docstring).

    Raises
    ------
    ParameterError
        If ``out_dir`` holds an atlas of another grid or options and ``new`` is False.
    """
    if biped is None:
        from twistwalk.model import load_biped

        biped = load_biped()
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ParameterError(f"--out {str(out)!r} exists and is not a directory")
    out.mkdir(parents=True, exist_ok=True)
    index = _open_index(grid, out, new)
    write_json_atomic(index_path(out), index)
    refs: dict[str, Solved] = {}
    for i, j in continuation_order(grid):
        cell = grid.cell(i, j)
        if _finished(index["cells"].get(cell.name), out):
            continue
        neighbour = _neighbour(grid, cell, index, out, refs)
        entry, solved = solve_cell(cell, neighbour, biped, dual)
        if solved is not None:
            solved.ref.save(out / entry["file"])
            if solved.multipliers is not None:
                _save_multipliers(multipliers_path(out, entry), solved.multipliers)
            refs[cell.name] = solved
        index["cells"][cell.name] = entry
        write_json_atomic(index_path(out), index)
        if on_cell is not None:
            on_cell(entry)
    return index


def _neighbour(
    grid: AtlasGrid, cell: Cell, index: dict, out: Path, refs: dict[str, Solved]
) -> Solved | None:
    """Return the solved 4-neighbour closest in (log v, log T), loaded from its file if needed."""
    name = nearest_solved(grid, cell, index, out, "step_time_s")
    if name is None:
        return None
    if name not in refs:
        e = index["cells"][name]
        ref = Reference.load(out / e["file"])
        refs[name] = Solved(name, ref, _load_multipliers(multipliers_path(out, e)))
    return refs[name]


def _attempt(
    problem: GaitProblem, guess: InitialGuess, label: str, multipliers=None, max_iter=None
):
    """Solve from ``guess``: (reference or None, the attempt's record).

    An iterate with non-finite values (IPOPT stopped on NaN) gives no reference
    and the status ``non-finite iterate`` (iterations unknown: 0).
    """
    t0 = time.perf_counter()
    try:
        ref = problem.solve(guess, check=False, multipliers=multipliers, max_iterations=max_iter)
    except ReferenceFileError as exc:
        if "non-finite" not in str(exc):
            raise
        status = f"non-finite iterate ({exc})"
        return None, {"guess": label, "status": status, "iterations": 0,
                      "solve_time_s": time.perf_counter() - t0}  # fmt: skip
    r = ref.report
    if r.status in ("User_Requested_Stop", "Interrupted"):  # Ctrl-C inside IPOPT
        raise KeyboardInterrupt
    return ref, {
        "guess": label,
        "status": r.status,
        "iterations": r.iterations,
        "solve_time_s": r.solve_time_s,
    }


def solve_cell(
    cell: Cell, neighbour: Solved | None, biped, dual: bool = True
) -> tuple[dict[str, Any], Solved | None]:
    """Solve one cell: warm from ``neighbour``, else or on failure cold; verify.

    The warm start uses the neighbour's multipliers too when ``dual`` and it has
    them. Returns the cell's index entry and the solved cell (None unless the
    status is ``"ok"``: IPOPT succeeded and :meth:`Reference.verify` passed).
    """
    t0 = time.perf_counter()
    o = cell.options
    problem = GaitProblem(o, biped)
    attempts = []
    ref = None
    if neighbour is not None:
        guess = warm_guess(neighbour.ref, problem)
        lams = [neighbour.multipliers] if dual and neighbour.multipliers is not None else []
        for lam in [*lams, None]:
            cap = DUAL_MAX_ITERATIONS if lam is not None else None
            ref, a = _attempt(problem, guess, "warm", lam, cap)
            a["from"], a["multipliers"] = neighbour.name, lam is not None
            attempts.append(a)
            if ref is not None and ref.report.success:
                break
    if ref is None or not ref.report.success:
        ref, a = _attempt(problem, problem.default_guess(), "cold")
        attempts.append(a)
    success = ref is not None and ref.report.success
    # iterations: of the final attempt; iterations_total and solve_time_s: of all attempts
    entry: dict[str, Any] = {
        "name": cell.name,
        "i": cell.i,
        "j": cell.j,
        "speed_m_s": o.speed_m_s,
        "step_time_s": o.step_time_s,
        "step_length_m": o.step_length_m,
        "ipopt_status": attempts[-1]["status"],
        "start": attempts[-1]["guess"],
        "warm_from": attempts[0].get("from"),
        "attempts": attempts,
        "iterations": attempts[-1]["iterations"],
        "iterations_total": sum(a["iterations"] for a in attempts),
        "solve_time_s": sum(a["solve_time_s"] for a in attempts),
        "build_time_s": problem.build_time_s,
        "file": None,
    }
    if success:
        check = ref.verify(biped)
        entry.update(gait_metrics(ref, check, biped))
        entry["status"] = "ok" if entry["verify_passed"] else "verify_failed"
        if entry["status"] != "ok":
            entry["binding_constraint"] = entry["verify_worst_margin"][0]
    else:
        group, detail = problem.diagnose()
        entry.update(status="failed", J=None, binding_constraint=group, binding_detail=detail)
    entry["wall_time_s"] = time.perf_counter() - t0
    if entry["status"] != "ok":
        return entry, None
    entry["file"] = f"{cell.name}.npz"
    return entry, Solved(cell.name, ref, problem.multipliers)


def cold_comparison(
    out_dir: str | Path, count: int, biped=None, on_cell: CellCallback | None = None
) -> dict[str, Any]:
    """Solve up to ``count`` warm-started ok cells again cold; record it in their entries.

    Each chosen cell (spread over the warm ones) gets ``cold_check``: the cold
    solve's status, iterations, solve time and J (the reference files are not
    touched). Cells that already have a ``cold_check`` count and are not solved again.
    """
    if biped is None:
        from twistwalk.model import load_biped

        biped = load_biped()
    out = Path(out_dir)
    index = load_index(out)
    grid = AtlasGrid.from_dict(index["grid"])
    warm = [e for e in index["cells"].values() if e["status"] == "ok" and e["start"] == "warm"]
    done = [e for e in warm if "cold_check" in e]
    todo = [e for e in warm if "cold_check" not in e]
    k = max(0, count - len(done))
    pick = []
    if k and todo:
        pick = [todo[int(x)] for x in np.unique(np.linspace(0, len(todo) - 1, k).round())]
    for e in pick:
        cell = grid.cell(e["i"], e["j"])
        problem = GaitProblem(cell.options, biped)
        ref, a = _attempt(problem, problem.default_guess(), "cold")
        a["J"] = None if ref is None else ref.report.cost
        e["cold_check"] = a
        write_json_atomic(index_path(out), index)
        if on_cell is not None:
            on_cell(e)
    return index


__all__ = [
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "INDEX_NAME",
    "DUAL_MAX_ITERATIONS",
    "CellCallback",
    "Solved",
    "build_atlas",
    "cold_comparison",
    "index_path",
    "load_index",
    "solve_cell",
    "warm_guess",
    "write_json_atomic",
]
