"""Campaign analysis (pure functions of the stored rows) and the markdown report.

Definitions
-----------
* **Cell** of the spec's first two axes (x, y): the runs of one controller
  with those two values (averaged over any further axis or random sample).
* **Fall fraction** of a cell: runs that did not recover / runs. A run did not
  recover if it fell, errored, or walked fewer steps than requested without a
  detected fall (e.g. a swing foot that scuffs and never lands).
* **Settling** of a run: the largest tolerance settling time (``|e1_i| <=
  tol_q_rad`` and ``|e2_i| <= tol_v_rad_s`` until the next impact) over every
  joint and counted impact (``settling_max_s``, the summary's
  ``tolerance_settling_max_s``); ``None`` when some joint never settled. Shown
  only for runs that did not fall and settled.
* **Recovery boundary** at a value y of the second axis, per controller and
  direction of the first axis (its values <= 0 when it has negative ones, and
  its values >= 0): walking outward from the value nearest 0, the largest
  ``|x|`` up to which every cell recovered (fall fraction 0); ``None`` if the
  first cell (the push nearest 0) already fails.
* **Engines**: when ``engine`` is an axis, every table is per controller *and*
  engine (the rows are relabelled ``controller [engine]`` and the ``engine``
  axis leaves the cell axes, :func:`split_by_engine`), and
  :func:`marginal_table` gives, per engine and per value of each other axis, the
  runs that recovered: where each engine's walk ends.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from twistwalk.campaign.errors import CampaignError
from twistwalk.campaign.store import STORE_NAME, ResultStore

__all__ = [
    "REPORT_NAME",
    "cell_table",
    "controller_table",
    "marginal_table",
    "markdown_report",
    "recovery_boundary",
    "split_by_engine",
    "write_report",
]

REPORT_NAME = "report.md"


def _failed(row: dict[str, Any]) -> bool:
    """Whether a run did not recover: error, fall, or fewer steps than requested."""
    m = row["metrics"]
    return (
        row["status"] != "ok"
        or bool(m.get("fell"))
        or (m.get("steps_completed") or 0) < (m.get("steps_requested") or 0)
    )


def split_by_engine(
    rows: list[dict[str, Any]], axes: tuple[str, ...]
) -> tuple[list[dict[str, Any]], tuple[str, ...]]:
    """Rows relabelled ``controller [engine]`` and the axes without ``engine`` (else as given)."""
    if "engine" not in axes:
        return rows, axes
    out = [{**r, "controller": f"{r['controller']} [{r['params'].get('engine')}]"} for r in rows]
    return out, tuple(a for a in axes if a != "engine")


def marginal_table(rows: list[dict[str, Any]], axes: tuple[str, ...]) -> dict[str, dict]:
    """Per axis, per controller (and engine), per value: ``[recovered, runs]``."""
    out: dict[str, dict] = {}
    for axis in axes:
        table: dict[str, dict] = {}
        for r in rows:
            cell = table.setdefault(r["controller"], {}).setdefault(r["params"].get(axis), [0, 0])
            cell[0] += 0 if _failed(r) else 1
            cell[1] += 1
        out[axis] = table
    return out


def cell_table(rows: list[dict[str, Any]], axes: tuple[str, ...]) -> dict[str, dict]:
    """Per controller, per (x, y) cell: runs, fall fraction, mean settling of the survivors.

    ``y`` is ``None`` when the spec has one axis; ``x`` too when it has none.
    """
    ax = axes[0] if axes else None
    ay = axes[1] if len(axes) > 1 else None
    out: dict[str, dict] = {}
    for r in rows:
        key = (r["params"].get(ax) if ax else None, r["params"].get(ay) if ay else None)
        cell = out.setdefault(r["controller"], {}).setdefault(
            key, {"runs": 0, "failed": 0, "settling": []}
        )
        cell["runs"] += 1
        if _failed(r):
            cell["failed"] += 1
        elif r["metrics"].get("settling_max_s") is not None:
            cell["settling"].append(r["metrics"]["settling_max_s"])
    for cells in out.values():
        for cell in cells.values():
            s = cell.pop("settling")
            cell["fall_fraction"] = cell["failed"] / cell["runs"]
            cell["settling_mean_s"] = sum(s) / len(s) if s else None
    return out


def recovery_boundary(rows: list[dict[str, Any]], axes: tuple[str, ...]) -> dict[str, list]:
    """Per controller: ``[{"y", "direction", "largest_recovered", "first_failed"}]`` (docstring)."""
    if not axes:
        return {}
    cells = cell_table(rows, axes)
    out: dict[str, list] = {}
    for ctl, table in cells.items():
        xs = sorted({k[0] for k in table})
        ys = sorted({k[1] for k in table}, key=lambda v: (v is None, v))
        entries = []
        for y in ys:
            neg = [x for x in xs if x <= 0] if any(x < 0 for x in xs) else []
            halves = (("-", neg), ("+", [x for x in xs if x >= 0]))
            for direction, sel in halves:
                if not sel:
                    continue
                sel = sorted(sel, key=abs)
                best, first_bad = None, None
                for x in sel:
                    cell = table.get((x, y))
                    if cell is None:
                        continue
                    if cell["fall_fraction"] > 0:
                        first_bad = x
                        break
                    best = x
                entries.append({"y": y, "direction": direction, "largest_recovered": best,
                                "first_failed": first_bad})  # fmt: skip
        out[ctl] = entries
    return out


def controller_table(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per controller: runs, falls, not recovered, errors, settled, worst settling and peak."""
    out = []
    for ctl in sorted({r["controller"] for r in rows}):
        mine = [r for r in rows if r["controller"] == ctl]
        ok = [r for r in mine if r["status"] == "ok"]
        settle = [r["metrics"]["settling_max_s"] for r in ok if not r["metrics"]["fell"]
                  and r["metrics"].get("settling_max_s") is not None]  # fmt: skip
        peaks = [max(v for k, v in r["metrics"].items() if k.startswith("torque_peak_")
                     and v is not None) for r in ok]  # fmt: skip
        out.append({
            "controller": ctl, "runs": len(mine), "errors": len(mine) - len(ok),
            "fell": sum(1 for r in ok if r["metrics"]["fell"]),
            "not_recovered": sum(1 for r in mine if _failed(r)),
            "all_settled": sum(1 for r in ok if r["metrics"]["all_settled_within_Td"]),
            "settling_max_s": max(settle) if settle else None,
            "torque_peak_max_Nm": max(peaks) if peaks else None,
            "wall_time_s_total": sum(r["wall_time_s"] or 0.0 for r in mine),
        })  # fmt: skip
    return out


def _fmt(v: Any, spec: str = ".3g") -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "—"
    return format(v, spec) if isinstance(v, int | float) and not isinstance(v, bool) else str(v)


def markdown_report(
    spec: dict[str, Any], rows: list[dict[str, Any]], axes: tuple[str, ...], figures: list[str]
) -> str:
    """Return the markdown report of a campaign (a pure function of its rows)."""
    rows, axes = split_by_engine(rows, axes)
    lines = [f"# Campaign `{spec['name']}`", "",
             f"{len(rows)} stored runs; steps per run: {spec['steps']}; controllers: "
             f"{', '.join(spec['controllers'])}; axes: {', '.join(axes) or '(none)'}; "
             f"gains tuned for the design push {spec['design_push_force_N']} N.", "",
             "## Per controller", "",
             "| controller | runs | fell | not recovered | errors | all settled "
             "| worst settling s | worst torque peak Nm | CPU s |",
             "|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for t in controller_table(rows):
        lines.append(
            f"| {t['controller']} | {t['runs']} | {t['fell']} | {t['not_recovered']} | "
            f"{t['errors']} | "
            f"{t['all_settled']} | {_fmt(t['settling_max_s'])} | "
            f"{_fmt(t['torque_peak_max_Nm'])} | {_fmt(t['wall_time_s_total'], '.1f')} |"
        )
    bound = recovery_boundary(rows, axes)
    if bound:
        yname = axes[1] if len(axes) > 1 else "-"
        lines += [
            "",
            f"## Recovery boundary: largest |{axes[0]}| recovered per {yname}",
            "",
            "Walking outward from the value nearest 0, the largest value up to which "
            "every run recovered (— : already the first value fails; (no fall in the grid): "
            "the boundary lies beyond the grid).",
            "",
        ]
        ctls = sorted(bound)
        keys = sorted(
            {(e["y"], e["direction"]) for b in bound.values() for e in b},
            key=lambda k: (k[0] is None, k[0], k[1]),
        )
        lines += [f"| {yname} | dir | " + " | ".join(ctls) + " |", "|---|---|" + "---|" * len(ctls)]
        for y, d in keys:
            vals = []
            for c in ctls:
                e = next((e for e in bound[c] if e["y"] == y and e["direction"] == d), None)
                text = _fmt(None if e is None else e["largest_recovered"])
                if e is not None and e["first_failed"] is None and text != "—":
                    text += " (no fall in the grid)"
                vals.append(text)
            lines.append(f"| {_fmt(y)} | {d} | " + " | ".join(vals) + " |")
    if len(axes) > 2 or any(" [" in t["controller"] for t in controller_table(rows)):
        lines += ["", "## Recovered runs per value of each axis", "",
                  "Runs that recovered / runs, over every other axis.", ""]  # fmt: skip
        for axis, table in marginal_table(rows, axes).items():
            ctls = sorted(table)
            values = sorted({v for t in table.values() for v in t}, key=lambda v: (v is None, v))
            lines += [f"| {axis} | " + " | ".join(ctls) + " |", "|---|" + "---|" * len(ctls)]
            for v in values:
                cells = [table[c].get(v) for c in ctls]
                lines.append(f"| {_fmt(v)} | " + " | ".join(
                    "—" if c is None else f"{c[0]}/{c[1]}" for c in cells) + " |")  # fmt: skip
            lines.append("")
    errs = [r for r in rows if r["status"] == "error"]
    if errs:
        lines += ["", f"## Error rows ({len(errs)})", ""]
        lines += [
            f"- `{r['run_id']}` {r['controller']} {r['params']}: {r['error']}" for r in errs[:20]
        ]
    if figures:
        lines += ["", "## Figures", ""] + [f"![{f}]({f})" for f in figures]
    return "\n".join(lines) + "\n"


def write_report(
    out_dir: str | Path, figures: bool = True, robot: str | None = None
) -> dict[str, Path]:
    """Redraw the report of the campaign stored in ``out_dir``; return the written paths.

    Writes ``report.md``, ``report.json`` (tables), ``results.csv`` and, with
    ``figures``, ``heatmaps.png`` and ``recovery_boundary.png``; each file is written
    to a temporary file and renamed (never half a file). ``robot``: the robot the
    caller expects the store to hold (checked; None: any).
    """
    out = Path(out_dir)
    if not (out / STORE_NAME).is_file():
        raise CampaignError(f"--report {str(out)!r} holds no campaign store ({STORE_NAME})")
    store = ResultStore(out)
    try:
        spec = store.stored_spec()
        if spec is None:
            raise CampaignError(f"--report {str(out)!r}: the store has no spec")
        stored_robot = spec.get("robot", "biped7")
        if robot is not None and stored_robot != robot:
            raise CampaignError(
                f"--report {str(out)!r} holds a campaign of robot {stored_robot!r}, not "
                f"{robot!r}: give --robot {stored_robot}"
            )
        rows = store.rows()
        axes = tuple(spec["grid"]) + tuple(spec.get("random", {}).get("ranges", {}))
        paths = {"results.csv": store.write_csv(axes)}
    finally:
        store.close()
    all_axes, store_rows = axes, rows
    rows, axes = split_by_engine(rows, axes)
    names: list[str] = []
    if figures and rows:
        from twistwalk.campaign.plots import plot_heatmaps, plot_recovery_boundary

        paths["heatmaps.png"] = plot_heatmaps(cell_table(rows, axes), axes, out / "heatmaps.png")
        paths["recovery_boundary.png"] = plot_recovery_boundary(
            recovery_boundary(rows, axes), axes, out / "recovery_boundary.png"
        )
        names = ["heatmaps.png", "recovery_boundary.png"]
    report = markdown_report(spec, store_rows, all_axes, names)
    _write_text_atomic(out / REPORT_NAME, report)
    tables = {
        "spec": spec,
        "controllers": controller_table(rows),
        "recovery_boundary": recovery_boundary(rows, axes),
        "recovered_per_axis_value": {
            axis: {c: {json.dumps(v): cell for v, cell in t.items()} for c, t in table.items()}
            for axis, table in marginal_table(rows, axes).items()
        },
    }
    _write_text_atomic(out / "report.json", json.dumps(tables, indent=2) + "\n")
    paths[REPORT_NAME] = out / REPORT_NAME
    paths["report.json"] = out / "report.json"
    return paths


def _write_text_atomic(path: Path, text: str) -> None:
    """Write ``text`` to a temporary file beside ``path`` and rename it there."""
    import os
    import tempfile

    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
