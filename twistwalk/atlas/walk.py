"""Walking every atlas gait in closed loop: the default controller, 8 steps, the hip push.

Each verified gait is walked by :func:`twistwalk.pipeline.run_scenario` with
``featured_options()`` (the defaults of ``twistwalk simulate``: implicit twisting
law, contact-feasible projection, authority-adapted ankle gains, h = 2e-4 s;
8 steps, the 50 N / 2.5 N hip push at 1.08 s for 0.07 s, T^d = 0.5 s, gains
tuned for each gait by the rules). Rows are kept in ``walking.json`` after
every gait (a rerun walks only the gaits without a row) and the table is
written to ``walking.md`` (:func:`walking_markdown`, a pure function of the rows).
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from twistwalk.atlas.build import load_index, write_json_atomic

WALKING_JSON = "walking.json"
WALKING_MD = "walking.md"


def walk_row(name: str, entry: dict[str, Any], summary: dict[str, Any], wall_s: float) -> dict:
    """One table row from a cell's index entry and its run's summary."""
    peaks = summary.get("torque_peaks_Nm")
    table = summary.get("tolerance_settling_s") or []
    times = [x for row in table for x in row]
    settled = [x for x in times if x is not None]
    td = summary["settling_time_s_requested"]
    return {
        "cell": name,
        "file": entry["file"],
        "speed_m_s": entry["speed_m_s"],
        "step_time_s": entry["step_time_s"],
        "step_length_m": entry["step_length_m"],
        "fell": bool(summary["fell"]),
        "fall_step": summary.get("fall_step"),
        "fall_reason": summary.get("fall_reason"),
        "steps_completed": summary["steps_completed"],
        "tolerance_settling_max_s": summary["tolerance_settling_max_s"],
        "settlings": len(times),
        "settled_within_Td": sum(1 for x in settled if x <= td),
        "never_settled": len(times) - len(settled),
        "settled_max_s": max(settled) if settled else None,
        "settling_failures": len(summary.get("settling_failures") or ()),
        "torque_peaks_Nm": peaks,
        "torque_peak_max_Nm": None if not peaks else max(peaks),
        "mu1": summary["gains"]["mu1"],
        "mu2": summary["gains"]["mu2"],
        "wall_time_s": wall_s,
    }


def walk_atlas(
    atlas_dir: str | Path,
    biped=None,
    on_row: Callable[[dict[str, Any]], None] | None = None,
) -> list[dict[str, Any]]:
    """Walk every verified gait of the atlas not walked yet; write the JSON rows and the table."""
    from twistwalk.gaitopt.reference import Reference
    from twistwalk.pipeline import featured_options, run_scenario

    if biped is None:
        from twistwalk.model import load_biped

        biped = load_biped()
    out = Path(atlas_dir)
    index = load_index(out)
    path = out / WALKING_JSON
    rows: dict[str, Any] = json.loads(path.read_text()) if path.is_file() else {}
    options = featured_options()
    for name, e in sorted(index["cells"].items()):
        if e["status"] != "ok" or name in rows:
            continue
        t0 = time.perf_counter()
        result = run_scenario(biped, Reference.load(out / e["file"]), options)
        rows[name] = walk_row(name, e, result.summary, time.perf_counter() - t0)
        write_json_atomic(path, rows)
        if on_row is not None:
            on_row(rows[name])
    ordered = [rows[k] for k in sorted(rows, key=lambda k: (rows[k]["speed_m_s"], k))]
    (out / WALKING_MD).write_text(walking_markdown(ordered))
    return ordered


def _num(x: float | None, fmt: str) -> str:
    return "—" if x is None else format(x, fmt)


def walking_markdown(rows: list[dict[str, Any]]) -> str:
    """Markdown table of the walking rows (one line per gait) with its legend."""
    lines = [
        "| gait | v (m/s) | T (s) | L (m) | fell? | steps | settled within T^d | never settled | "
        "tol. settling max (s) | peak abs torque per joint (N m) | μ1, μ2 |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        fell = f"yes (step {r['fall_step']})" if r["fell"] else "no"
        p = r["torque_peaks_Nm"]
        peaks = "—" if not p else ", ".join(f"{x:.0f}" for x in p)
        settle = _num(r["tolerance_settling_max_s"], ".3f")
        if r["tolerance_settling_max_s"] is None and r["settled_max_s"] is not None:
            settle += f" (of those settled: {r['settled_max_s']:.3f})"
        lines.append(
            f"| {r['cell']} | {r['speed_m_s']:g} | {r['step_time_s']:.3g} | "
            f"{r['step_length_m']:.3f} | {fell} | {r['steps_completed']} | "
            f"{r['settled_within_Td']}/{r['settlings']} | {r['never_settled']} | {settle} | "
            f"{peaks} | {r['mu1']:.3g}, {r['mu2']:.3g} |"
        )
    walked = len(rows)
    fell = sum(r["fell"] for r in rows)
    lines += [
        "",
        f"{walked} gaits walked, {fell} fell. Controller: implicit twisting law with the "
        "contact-feasible projection and its balance barrier (the `twistwalk simulate` "
        "defaults: "
        "twistwalk.featured.FEATURED, h = 2e-4 s), 8 steps, hip push 50 N / 2.5 N at 1.08 s "
        "for 0.07 s, T^d = 0.5 s, gains (μ1, μ2 column) by the tuning rules for each gait, the "
        "stance ankle's adapted to the foot's authority (measured, not certified). "
        "Tolerance settling (twistwalk.pipeline): after each impact, per joint, the time until "
        "|e1| <= 1e-3 rad and |e2| <= 1e-2 rad/s hold until the next impact; 'settled within "
        "T^d' counts the (impact, joint) pairs that settle within T^d = 0.5 s, 'never settled' "
        "those never within tolerance for good; 'tol. settling max' is the largest over all "
        "pairs (— when some pair never settled; then the largest of those that did). Peak abs "
        "torque of the run per stance joint (q1..q6 order).",
        "",
    ]
    return "\n".join(lines)


__all__ = ["WALKING_JSON", "WALKING_MD", "walk_atlas", "walk_row", "walking_markdown"]
