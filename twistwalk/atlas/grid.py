"""The grid of an atlas: speeds × step times (or × step lengths), on top of one set of options.

A cell is one gait problem, :class:`~twistwalk.gaitopt.GaitOptions` with the
base options and the cell's speed v and step time T (on a step-length grid,
T = L / v). Cells are named by their two coordinates (``v0.500_T0.530`` or
``v0.500_L0.265``), which is also the stem of their reference file.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from twistwalk.errors import ParameterError
from twistwalk.gaitopt.options import GaitOptions

#: Second axes of a grid: option name of the CLI and letter of the cell names.
AXES: dict[str, str] = {"step_time": "T", "step_length": "L"}

#: Grid of ``twistwalk atlas`` without arguments: 5 speeds × 3 step times at 20 intervals.
DEFAULT_SPEEDS = "0.3:0.7:5"
DEFAULT_STEP_TIMES = "0.45:0.61:3"


def parse_values(option: str, text: str) -> tuple[float, ...]:
    """Parse ``start:stop:count`` (inclusive, evenly spaced) or ``a,b,c`` into floats.

    Raises
    ------
    ParameterError
        Naming ``option`` if the text is neither form, a count is not an integer
        >= 1, a value is not finite and positive, or values repeat.
    """
    text = str(text).strip()
    try:
        if ":" in text:
            parts = text.split(":")
            if len(parts) != 3:
                raise ValueError
            start, stop, count = float(parts[0]), float(parts[1]), int(parts[2])
            if count < 1 or (count == 1 and start != stop):
                raise ValueError
            step = 0.0 if count == 1 else (stop - start) / (count - 1)
            values = tuple(round(start + k * step, 12) for k in range(count))
        else:
            values = tuple(float(s) for s in text.split(","))
    except ValueError:
        raise ParameterError(
            f"{option} {text!r} is not START:STOP:COUNT (COUNT an integer >= 1) "
            "nor comma-separated numbers"
        ) from None
    if not all(math.isfinite(v) and v > 0 for v in values):
        raise ParameterError(f"{option} {text!r}: every value must be finite and > 0")
    if len(set(values)) != len(values):
        raise ParameterError(f"{option} {text!r}: values repeat")
    return values


@dataclass(frozen=True)
class Cell:
    """One cell of the grid: indices (i speed, j second axis) and the gait's options."""

    i: int
    j: int
    name: str
    options: GaitOptions


@dataclass(frozen=True)
class AtlasGrid:
    """Speeds × step times (or step lengths) over base options.

    Attributes
    ----------
    speeds_m_s : tuple of float
        Mean walking speeds v (increasing).
    axis : {'step_time', 'step_length'}
        What the second coordinate is.
    values : tuple of float
        Step times T (s) or step lengths L (m) (increasing).
    base : GaitOptions
        Every other option of the gait problem (its speed and step time are ignored).
    """

    speeds_m_s: tuple[float, ...]
    axis: str = "step_time"
    values: tuple[float, ...] = (0.53,)
    base: GaitOptions = field(default_factory=GaitOptions)

    def __post_init__(self) -> None:
        if self.axis not in AXES:
            raise ParameterError(f"axis={self.axis!r} must be one of {tuple(AXES)}")
        for name in ("speeds_m_s", "values"):
            vals = tuple(float(v) for v in getattr(self, name))
            if not vals or not all(math.isfinite(v) and v > 0 for v in vals):
                raise ParameterError(f"{name}={vals!r} must be non-empty, finite and > 0")
            if len(set(vals)) != len(vals):
                raise ParameterError(f"{name}={vals!r}: values repeat")
            object.__setattr__(self, name, tuple(sorted(vals)))
        if not isinstance(self.base, GaitOptions):
            raise ParameterError(f"base={self.base!r} must be GaitOptions")

    @property
    def shape(self) -> tuple[int, int]:
        """(number of speeds, number of second-axis values)."""
        return len(self.speeds_m_s), len(self.values)

    def cell(self, i: int, j: int) -> Cell:
        """Return cell (i, j): its name and options."""
        v, x = self.speeds_m_s[i], self.values[j]
        T = x if self.axis == "step_time" else x / v
        name = f"v{v:.3f}_{AXES[self.axis]}{x:.3f}"
        return Cell(i, j, name, self.base.replace(speed_m_s=v, step_time_s=T))

    def cells(self) -> list[Cell]:
        """Every cell, speed-major."""
        n, m = self.shape
        return [self.cell(i, j) for i in range(n) for j in range(m)]

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON form (what an atlas directory's index records and compares)."""
        return {
            "speeds_m_s": list(self.speeds_m_s),
            "axis": self.axis,
            "values": list(self.values),
            "base": self.base.to_dict(),
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> AtlasGrid:
        """Inverse of :meth:`to_dict`."""
        return cls(
            speeds_m_s=tuple(data["speeds_m_s"]),
            axis=data["axis"],
            values=tuple(data["values"]),
            base=GaitOptions.from_dict(data["base"]),
        )


def continuation_order(
    grid: AtlasGrid, seed: tuple[float, float] | None = None
) -> list[tuple[int, int]]:
    """Cells in the order of the continuation: breadth first from the seed cell.

    The seed is the cell nearest to ``seed`` (speed, second coordinate), by default
    biped7's default gait (0.5 m/s, 0.53 s, i.e. L = 0.265 m), in grid steps; every
    later cell has a 4-neighbour earlier in the order (the grid is connected), from
    which it is warm-started. ``grid``: anything with ``shape``, ``axis``,
    ``speeds_m_s`` and ``values`` (RABBIT's grid too).
    """
    n, m = grid.shape
    ref = (0.53 if grid.axis == "step_time" else 0.265) if seed is None else seed[1]
    v0 = 0.5 if seed is None else seed[0]
    i0 = min(range(n), key=lambda i: abs(grid.speeds_m_s[i] - v0))
    j0 = min(range(m), key=lambda j: abs(grid.values[j] - ref))
    order, seen, queue = [], {(i0, j0)}, [(i0, j0)]
    while queue:
        i, j = queue.pop(0)
        order.append((i, j))
        for di, dj in ((0, 1), (0, -1), (1, 0), (-1, 0)):
            c = (i + di, j + dj)
            if 0 <= c[0] < n and 0 <= c[1] < m and c not in seen:
                seen.add(c)
                queue.append(c)
    return order


def nearest_solved(grid: Any, cell: Cell, index: dict, out: Path, second: str) -> str | None:
    """Return the name of the solved 4-neighbour of ``cell`` nearest in (log v, log second).

    ``second``: the cell options' second coordinate (``"step_time_s"`` for biped7's grid,
    ``"step_length_m"`` for RABBIT's); a neighbour counts as solved when its index entry
    is ``ok`` and its file is in ``out``. None when no neighbour is solved.
    """
    best: tuple[float, str] | None = None
    n, m = grid.shape
    for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1)):
        i, j = cell.i + di, cell.j + dj
        if not (0 <= i < n and 0 <= j < m):
            continue
        other = grid.cell(i, j)
        e = index["cells"].get(other.name)
        if e is None or e["status"] != "ok" or not (out / e["file"]).is_file():
            continue
        d = abs(np.log(other.options.speed_m_s / cell.options.speed_m_s)) + abs(
            np.log(getattr(other.options, second) / getattr(cell.options, second))
        )
        if best is None or d < best[0]:
            best = (d, other.name)
    return None if best is None else best[1]


__all__ = [
    "AXES",
    "DEFAULT_SPEEDS",
    "DEFAULT_STEP_TIMES",
    "AtlasGrid",
    "Cell",
    "continuation_order",
    "nearest_solved",
    "parse_values",
]
