"""Campaign figures: per-controller heat maps (shared colour scales), recovery boundary."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["plot_heatmaps", "plot_recovery_boundary"]


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Any, path: Path) -> Path:
    """Save ``fig`` to a temporary file beside ``path`` and rename it (never half a figure)."""
    import os
    import tempfile

    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=path.suffix, dir=path.parent)
    os.close(fd)
    try:
        fig.savefig(tmp, dpi=110)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return path


def _grid(table: dict, xs: list, ys: list, key: str) -> np.ndarray:
    out = np.full((len(ys), len(xs)), np.nan)
    for (x, y), cell in table.items():
        v = cell[key]
        if v is not None:
            out[ys.index(y), xs.index(x)] = v
    return out


def _label(v: Any) -> str:
    return "" if v is None else (f"{v:g}" if isinstance(v, float) else str(v))


def plot_heatmaps(cells: dict[str, dict], axes: tuple[str, ...], path: str | Path) -> Path:
    """Fall fraction (top) and mean settling time of the survivors (bottom) per controller.

    One column per controller, x = the spec's first axis, y = its second; each
    row of panels shares one colour scale (fall fraction, i.e. not recovered, 0-1; settling from 0
    to the largest value of any controller). Blank settling cells: no run of the
    cell both walked and settled every joint to tolerance.
    """
    plt = _pyplot()
    ctls = sorted(cells)
    xs = sorted({k[0] for t in cells.values() for k in t}, key=lambda v: (v is None, v))
    ys = sorted({k[1] for t in cells.values() for k in t}, key=lambda v: (v is None, v))
    fall = {c: _grid(cells[c], xs, ys, "fall_fraction") for c in ctls}
    settle = {c: _grid(cells[c], xs, ys, "settling_mean_s") for c in ctls}
    smax = max([float(np.nanmax(g)) for g in settle.values() if np.isfinite(g).any()] or [1.0])
    fig, ax = plt.subplots(2, len(ctls), figsize=(3.6 * len(ctls) + 1.2, 6.4), squeeze=False,
                           constrained_layout=True)  # fmt: skip
    rows = (
        ("not recovered (fell / fewer steps)", fall, "Reds", 0.0, 1.0),
        ("settling max s (survivors)", settle, "viridis", 0.0, max(smax, 1e-9)),
    )
    for i, (title, grids, cmap, lo, hi) in enumerate(rows):
        im = None
        for j, c in enumerate(ctls):
            a = ax[i, j]
            im = a.imshow(grids[c], origin="lower", aspect="auto", cmap=cmap, vmin=lo, vmax=hi)
            a.set_xticks(range(len(xs)), [_label(x) for x in xs], rotation=90, fontsize=7)
            a.set_yticks(range(len(ys)), [_label(y) for y in ys], fontsize=7)
            a.set_title(f"{c}: {title}", fontsize=9)
            a.set_xlabel(axes[0] if axes else "")
            if j == 0:
                a.set_ylabel(axes[1] if len(axes) > 1 else "")
        fig.colorbar(im, ax=list(ax[i, :]), shrink=0.9, label=title)
    path = _save(fig, Path(path))
    plt.close(fig)
    return path


def plot_recovery_boundary(bound: dict[str, list], axes: tuple[str, ...], path: str | Path) -> Path:
    """Largest recovered ``|x|`` (first axis) against the second axis, one line per controller.

    Solid: the non-negative direction, dashed: the negative one (plotted as
    ``|x|``); a missing point means the first value already failed.
    """
    plt = _pyplot()
    fig, a = plt.subplots(figsize=(7.6, 4.2), constrained_layout=True)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, ctl in enumerate(sorted(bound)):
        for direction, style in (("+", "-"), ("-", "--")):
            pts = [e for e in bound[ctl] if e["direction"] == direction]
            if not pts:
                continue
            ys = [e["y"] for e in pts]
            xs = [np.nan if e["largest_recovered"] is None else abs(e["largest_recovered"])
                  for e in pts]  # fmt: skip
            pos = range(len(ys)) if any(not isinstance(y, int | float) for y in ys) else ys
            a.plot(list(pos), xs, style, marker="osD^v"[i % 5],
                markersize=9 - 2 * (i % 3), color=colours[i % len(colours)],
                   label=f"{ctl} ({direction})")  # fmt: skip
    a.set_xlabel(axes[1] if len(axes) > 1 else "(single axis)")
    a.set_ylabel(f"largest |{axes[0]}| recovered" if axes else "")
    a.set_title("recovery boundary", fontsize=10)
    a.grid(alpha=0.3)
    a.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    path = _save(fig, Path(path))
    plt.close(fig)
    return path
