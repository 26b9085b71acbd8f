"""RABBIT's gait atlas: HZD gaits on a speed x step-length grid, by continuation, verified.

``twistwalk atlas --robot rabbit`` (:func:`build_rabbit_atlas`) solves the HZD gait
problem (:class:`~twistwalk.hzd.gait.HzdProblem`, :func:`~twistwalk.hzd.design.design_gait`)
in every cell of a grid of speeds x step lengths, in biped7's continuation order
(:func:`twistwalk.atlas.grid.continuation_order`, breadth first from the cell nearest
RABBIT's default gait, 0.5 m/s and 0.4 m): a cell with a solved 4-neighbour starts IPOPT
from that gait (:func:`warm_start`: its Bézier coefficients, impact phase and
``dtheta^2`` at the nodes), and from the plain symmetric guess when that fails.

Every gait is verified by the independent integration of :mod:`twistwalk.hzd.verify`
(``design_gait`` does it); a cell is ``ok`` when the verified orbit is periodic
(error below :data:`PERIODICITY_TOL`), stable (``|lambda| < 1``) and walks the cell's
speed and step length (within :data:`TARGET_TOL`). The directory is biped7's layout:
``atlas.json`` (the index, ``"robot": "rabbit"``, rewritten atomically after every
cell), one ``<cell>.npz`` gait per ok cell (written atomically, before its entry),
and the figure ``atlas_maps.png`` (J, the friction ratio and lambda over the grid).
A cell that is not ok says why in its entry (``reason``; no silent holes). Resumable:
a cell with an entry is not solved again (unless ok and its file is gone).

Cost: about 13 s of CPU a cell at 20 intervals (the default 3 x 3 grid: 115 s of CPU,
measured; its wall time on a loaded shared machine was 750 s).
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from twistwalk.atlas.grid import AXES, Cell, continuation_order, nearest_solved
from twistwalk.errors import ParameterError, TwistwalkError
from twistwalk.hzd.gait import HzdProblem

__all__ = [
    "DEFAULT_INTERVALS",
    "DEFAULT_SPEEDS",
    "DEFAULT_STEP_LENGTHS",
    "FIGURE_NAME",
    "PERIODICITY_TOL",
    "ROBOT",
    "TARGET_TOL",
    "HzdAtlasGrid",
    "build_rabbit_atlas",
    "cell_reason",
    "plot_rabbit_atlas",
    "rabbit_summary",
    "solve_rabbit_cell",
    "warm_start",
]

ROBOT = "rabbit"
#: The grid of ``twistwalk atlas --robot rabbit`` without arguments: 3 x 3 at 20 intervals.
DEFAULT_SPEEDS = "0.4:0.6:3"
DEFAULT_STEP_LENGTHS = "0.35:0.45:3"
DEFAULT_INTERVALS = 20
#: A verified gait is periodic when the independent map's fixed point closes to this.
PERIODICITY_TOL = 1e-8
#: ... and walks the cell's speed and step length within this relative error.
TARGET_TOL = 1e-2
#: The figure of the atlas.
FIGURE_NAME = "atlas_maps.png"
#: The continuation's seed: RABBIT's default gait (speed, step length).
SEED = (0.5, 0.4)


@dataclass(frozen=True)
class HzdAtlasGrid:
    """Speeds x step lengths over one HZD problem (its speed and step length are the cell's).

    Every cell's problem is built (and so checked, by :class:`HzdProblem`) here.
    """

    speeds_m_s: tuple[float, ...]
    values: tuple[float, ...]
    base: HzdProblem = field(default_factory=HzdProblem)
    axis: str = "step_length"

    def __post_init__(self) -> None:
        if self.axis != "step_length":
            raise ParameterError(f"axis={self.axis!r}: RABBIT's atlas is speed x step_length")
        for name in ("speeds_m_s", "values"):
            vals = tuple(float(v) for v in getattr(self, name))
            if not vals or not all(np.isfinite(v) and v > 0 for v in vals):
                raise ParameterError(f"{name}={vals!r} must be non-empty, finite and > 0")
            if len(set(vals)) != len(vals):
                raise ParameterError(f"{name}={vals!r}: values repeat")
            object.__setattr__(self, name, tuple(sorted(vals)))
        if not isinstance(self.base, HzdProblem):
            raise ParameterError(f"base={self.base!r} must be an HzdProblem")
        self.cells()  # every cell's problem checks itself

    @property
    def shape(self) -> tuple[int, int]:
        """(number of speeds, number of step lengths)."""
        return len(self.speeds_m_s), len(self.values)

    def cell(self, i: int, j: int) -> Cell:
        """Return cell (i, j): its name (biped7's convention) and its HZD problem."""
        v, length = self.speeds_m_s[i], self.values[j]
        name = f"v{v:.3f}_{AXES[self.axis]}{length:.3f}"
        problem = HzdProblem(**{**asdict(self.base), "speed_m_s": v, "step_length_m": length})
        return Cell(i, j, name, problem)

    def cells(self) -> list[Cell]:
        """Every cell, speed-major."""
        n, m = self.shape
        return [self.cell(i, j) for i in range(n) for j in range(m)]

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON form (what the index records and compares)."""
        base = {
            k: v for k, v in asdict(self.base).items() if k not in ("speed_m_s", "step_length_m")
        }
        return json.loads(json.dumps({"robot": ROBOT, "speeds_m_s": list(self.speeds_m_s),
                                      "axis": self.axis, "values": list(self.values),
                                      "base": base}))  # fmt: skip

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> HzdAtlasGrid:
        """Inverse of :meth:`to_dict`."""
        base = {k: tuple(v) if isinstance(v, list) else v for k, v in data["base"].items()}
        return cls(tuple(data["speeds_m_s"]), tuple(data["values"]), HzdProblem(**base))


def warm_start(gait: Any, problem: HzdProblem) -> tuple[np.ndarray, float, np.ndarray]:
    """Return a neighbour's gait as IPOPT's start for ``problem`` (``gait.initial_vector``).

    Its Bézier coefficients (the free columns), its impact phase, and ``dtheta^2`` of its
    verified orbit at the problem's nodes (uniform in theta over the neighbour's range).
    """
    if gait.alpha_rad.shape[1] != problem.degree + 1:
        raise ParameterError(
            f"warm start from a gait of degree {gait.alpha_rad.shape[1] - 1} for a problem of "
            f"degree {problem.degree}"
        )
    nodes = np.linspace(gait.theta_plus_rad, gait.theta_minus_rad, problem.intervals + 1)
    w = np.interp(nodes, gait.orbit_theta_rad, gait.orbit_theta_dot_rad_s**2)
    return np.array(gait.alpha_rad[:, 2:]), float(gait.theta_minus_rad), w


def cell_reason(gait: Any, problem: HzdProblem) -> str | None:
    """Return why a designed gait is not a verified cell (None when it is)."""
    why = []
    if not gait.periodicity_error < PERIODICITY_TOL:
        why.append(f"periodicity error {gait.periodicity_error:.2e} >= {PERIODICITY_TOL:g}")
    if not abs(gait.poincare_eigenvalue) < 1.0:
        why.append(f"|lambda| = {abs(gait.poincare_eigenvalue):.4f} >= 1 (unstable orbit)")
    targets = (("speed", gait.speed_m_s, problem.speed_m_s),
               ("step length", gait.step_length_m, problem.step_length_m))  # fmt: skip
    for what, got, want in targets:
        if not abs(got - want) <= TARGET_TOL * want:
            why.append(f"verified {what} {got:.4f}, not {want:.4f}")
    return "; ".join(why) or None


def _gait_numbers(gait: Any) -> dict[str, float]:
    keys = ("cost_n2_m_s", "speed_m_s", "step_length_m", "step_time_s",
            "friction_ratio_required", "friction_ratio_step", "friction_ratio_impact",
            "normal_force_min_n", "torque_max_n_m", "joint_speed_max_rad_s", "clearance_mid_m",
            "periodicity_error", "poincare_eigenvalue", "poincare_eigenvalue_design")  # fmt: skip
    out = {f"verified_{k}" if k in ("speed_m_s", "step_length_m") else k: float(getattr(gait, k))
           for k in keys}  # fmt: skip
    out["J"] = out["cost_n2_m_s"]
    return out


def _attempt(cell: Cell, model: Any, label: str, initial: Any, samples: int):
    """One solve and verification: (gait or None, the attempt's record)."""
    from twistwalk.errors import InfeasibleGaitError
    from twistwalk.hzd.design import design_gait

    t0 = time.perf_counter()
    gait, record = None, {"guess": label}
    try:
        gait = design_gait(cell.options, model, samples=samples, initial=initial)
        record.update(status="Solve_Succeeded", reason=cell_reason(gait, cell.options))
    except InfeasibleGaitError as exc:
        record.update(status=exc.status or "failed", violated=exc.violated or None,
                      reason=" ".join(str(exc).split()))  # fmt: skip
    except TwistwalkError as exc:  # e.g. a non-finite design
        record.update(status="error", reason=f"{type(exc).__name__}: {' '.join(str(exc).split())}")
    record["solve_time_s"] = time.perf_counter() - t0
    return gait, record


def solve_rabbit_cell(
    cell: Cell, neighbour: tuple[str, Any] | None, model: Any, samples: int = 200
) -> tuple[dict[str, Any], Any]:
    """Solve one cell: warm from ``neighbour`` (name, gait), else or on failure cold; verify.

    Returns the cell's index entry and its gait (None unless the status is ``"ok"``).
    A cell whose last attempt designed a gait that fails the checks is
    ``verify_failed``; one that IPOPT (or the verification's integration) could not
    design is ``failed``; either way ``reason`` says why.
    """
    t0 = time.perf_counter()
    tries = [] if neighbour is None else [("warm", warm_start(neighbour[1], cell.options))]
    attempts, gait = [], None
    for label, initial in [*tries, ("cold", None)]:
        gait, record = _attempt(cell, model, label, initial, samples)
        if label == "warm":
            record["from"] = neighbour[0]
        attempts.append(record)
        if gait is not None and record["reason"] is None:
            break
    last = attempts[-1]
    status = "ok" if gait is not None and last["reason"] is None else (
        "verify_failed" if gait is not None else "failed")  # fmt: skip
    entry: dict[str, Any] = {
        "name": cell.name, "i": cell.i, "j": cell.j, "speed_m_s": cell.options.speed_m_s,
        "step_length_m": cell.options.step_length_m, "status": status,
        "ipopt_status": last["status"], "start": last["guess"],
        "warm_from": attempts[0].get("from"), "attempts": attempts,
        "solve_time_s": sum(a["solve_time_s"] for a in attempts), "file": None,
        "reason": last["reason"], "binding_constraint": last.get("violated"), "J": None,
        **({} if gait is None else _gait_numbers(gait)),
    }  # fmt: skip
    entry["wall_time_s"] = time.perf_counter() - t0
    if status != "ok":
        return entry, None
    entry["file"] = f"{cell.name}.npz"
    return entry, gait


def _neighbour(grid: HzdAtlasGrid, cell: Cell, index: dict, out: Path, gaits: dict):
    """Return ``(name, gait)`` of the solved 4-neighbour nearest in (log v, log L), or None."""
    from twistwalk.hzd.design import HzdGait

    name = nearest_solved(grid, cell, index, out, "step_length_m")
    if name is None:
        return None
    if name not in gaits:
        gaits[name] = HzdGait.load(out / index["cells"][name]["file"])
    return name, gaits[name]


def build_rabbit_atlas(
    grid: HzdAtlasGrid,
    out_dir: str | Path,
    new: bool = False,
    on_cell: Callable[[dict[str, Any]], None] | None = None,
    samples: int = 200,
) -> dict[str, Any]:
    """Solve every unfinished cell of ``grid`` by continuation into ``out_dir``; return the index.

    Raises
    ------
    ParameterError
        ``out_dir`` is not a directory, or holds an atlas of another grid (without ``new``).
    ReferenceFileError
        ``out_dir`` holds an atlas of another robot.
    """
    from twistwalk.atlas.build import _open_index, index_path, write_json_atomic
    from twistwalk.hzd.campaign import save_gait
    from twistwalk.hzd.model import RabbitModel

    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ParameterError(f"--out {str(out)!r} exists and is not a directory")
    out.mkdir(parents=True, exist_ok=True)
    index = _open_index(grid, out, new, ROBOT)
    write_json_atomic(index_path(out), index)
    model, gaits = RabbitModel(), {}
    for i, j in continuation_order(grid, SEED):
        cell = grid.cell(i, j)
        e = index["cells"].get(cell.name)
        if e is not None and (e["status"] != "ok" or (out / e["file"]).is_file()):
            continue
        entry, gait = solve_rabbit_cell(cell, _neighbour(grid, cell, index, out, gaits), model,
                                        samples)  # fmt: skip
        if gait is not None:
            save_gait(gait, out / entry["file"])
            gaits[cell.name] = gait
        index["cells"][cell.name] = entry
        write_json_atomic(index_path(out), index)
        if on_cell is not None:
            on_cell(entry)
    return index


def rabbit_summary(index: dict[str, Any]) -> dict[str, Any]:
    """Return the counts, times and every cell that is not ok with its reason (JSON-ready)."""
    grid = index["grid"]
    n = len(grid["speeds_m_s"]) * len(grid["values"])
    cells = list(index["cells"].values())
    ok = [e for e in cells if e["status"] == "ok"]
    return {
        "robot": ROBOT, "cells": n, "finished": len(cells), "ok": len(ok),
        "solved_verified_fraction": len(ok) / n if n else 0.0,
        "warm": sum(1 for e in ok if e["start"] == "warm"),
        "cold": sum(1 for e in ok if e["start"] == "cold"),
        "warm_fallbacks": sum(1 for e in cells if e["start"] == "cold" and e.get("warm_from")),
        "wall_time_total_s": float(sum(e["wall_time_s"] for e in cells)),
        "not_ok": [{"cell": e["name"], "status": e["status"], "reason": e["reason"]}
                   for e in cells if e["status"] != "ok"],
    }  # fmt: skip


def _panel(fig: Any, ax: Any, index: dict, key: str, title: str) -> None:
    grid = HzdAtlasGrid.from_dict(index["grid"])
    data = np.full(grid.shape, np.nan)
    for c in grid.cells():
        e = index["cells"].get(c.name)
        if e is not None and e["status"] == "ok":
            data[c.i, c.j] = abs(e[key]) if key == "poincare_eigenvalue" else e[key]
    im = ax.imshow(data, origin="lower", aspect="auto", cmap="viridis")
    for c in grid.cells():
        e = index["cells"].get(c.name)
        text = "not solved" if e is None else (
            f"{data[c.i, c.j]:.3g}" if e["status"] == "ok" else e["status"])  # fmt: skip
        bad = e is None or e["status"] != "ok"
        ax.text(c.j, c.i, text, ha="center", va="center", fontsize=7, color="r" if bad else "k",
                bbox={"facecolor": "w", "alpha": 0.7, "edgecolor": "none"})  # fmt: skip
    ax.set_xticks(range(grid.shape[1]), [f"{v:g}" for v in grid.values], fontsize=7)
    ax.set_yticks(range(grid.shape[0]), [f"{v:g}" for v in grid.speeds_m_s], fontsize=7)
    ax.set_xlabel("step length L (m)")
    ax.set_ylabel("speed v (m/s)")
    ax.set_title(title, fontsize=9)
    if np.isfinite(data).any():
        fig.colorbar(im, ax=ax, shrink=0.85)


def plot_rabbit_atlas(index: dict[str, Any], out_dir: str | Path) -> list[Path]:
    """Write ``atlas_maps.png``: J, the required friction ratio and |lambda| over the grid.

    Cells that are not ok are blank, labelled with their status (red).
    """
    import os
    import tempfile

    from matplotlib.figure import Figure

    fig = Figure(figsize=(15.0, 4.2), constrained_layout=True)
    axes = fig.subplots(1, 3)
    for ax, (key, title) in zip(axes, (
        ("J", "J = (1/L) int |u|^2 dt (N^2 m s)"),
        ("friction_ratio_required", "required friction ratio |F_x/F_z| (step, impact)"),
        ("poincare_eigenvalue", "|lambda|, restricted Poincare map (verified)"),
    ), strict=True):  # fmt: skip
        _panel(fig, ax, index, key, title)
    fig.suptitle(f"RABBIT's HZD atlas ({index['grid']['base']['intervals']} intervals)")
    path = Path(out_dir) / FIGURE_NAME
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=".png", dir=path.parent)
    os.close(fd)
    try:
        fig.savefig(tmp, dpi=110)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return [path]
