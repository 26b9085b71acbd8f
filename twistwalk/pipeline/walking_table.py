"""The README's side-by-side walking table: one row per run, as markdown.

:func:`walking_table_row` (of a :class:`~twistwalk.pipeline.scenario.ScenarioResult`)
and :func:`summary_table_row` (of a summary) give the row, :data:`WALKING_TABLE_COLUMNS`
its columns and :func:`format_walking_table` the table. Re-exported by
:mod:`twistwalk.pipeline.report`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from twistwalk.pipeline.scenario import ScenarioResult

__all__ = [
    "WALKING_TABLE_COLUMNS",
    "format_walking_table",
    "summary_table_row",
    "walking_table_row",
]

#: Columns of :func:`walking_table_row` and their headers in :func:`format_walking_table`.
WALKING_TABLE_COLUMNS: dict[str, str] = {
    "controller": "controller",
    "contact_feasible": "projection",
    "fell": "fell",
    "tolerance_settling_max_s": "settling max (s)",
    "tolerance_settling_max_per_joint_s": "settling per joint q1..q6 (s)",
    "torque_total_variation_max_Nm_per_s": "torque TV max (N m/s)",
    "torque_total_variation_Nm_per_s": "torque TV per joint (N m/s)",
    "min_zmp_margin_m": "min ZMP margin (mm)",
    "max_stance_foot_slip_m": "slip max (mm)",
    "projection_infeasible_count": "QP infeasible",
}


def walking_table_row(result: ScenarioResult) -> dict[str, Any]:
    """Return the row of the README's walking table for one run (:func:`summary_table_row`)."""
    return summary_table_row(result.summary)


def summary_table_row(summary: dict[str, Any]) -> dict[str, Any]:
    """Return the walking-table row of a summary (``ScenarioResult.summary`` or ``summary.json``).

    Keys: :data:`WALKING_TABLE_COLUMNS` plus ``steps_completed``, ``fall_step``,
    ``fall_time_s``, ``layer_left_any``. ``tolerance_settling_max_s`` is
    ``None`` when a joint did not settle after some counted impact (or none was
    counted); ``contact_feasible`` and ``projection_infeasible_count`` are
    ``None`` for runs that do not record them.
    """
    s = summary
    sc = s["scenario"]
    law = sc.get("law", "boundary-layer")  # transitional: `law` arrives with ctl (issue 12)
    name = f"boundary-layer ε = {sc['boundary_layer']:g}" if law == "boundary-layer" else law
    tv = s["torque_total_variation_Nm_per_s"]
    return {
        "controller": name,
        "contact_feasible": sc.get("contact_feasible"),  # transitional, as `law`
        "fell": s["fell"],
        "steps_completed": s["steps_completed"],
        "fall_step": s["fall_step"],
        "fall_time_s": s["fall_time_s"],
        "tolerance_settling_max_s": s["tolerance_settling_max_s"],
        "tolerance_settling_max_per_joint_s": list(s["tolerance_settling_max_per_joint_s"]),
        "torque_total_variation_max_Nm_per_s": None if tv is None else max(tv),
        "torque_total_variation_Nm_per_s": tv,
        "min_zmp_margin_m": s["min_zmp_margin_m"],
        "max_stance_foot_slip_m": s["max_stance_foot_slip_m"],
        "projection_infeasible_count": s["projection_infeasible_count"],
        "layer_left_any": s["layer_left_any"],
    }


def _cell(key: str, row: dict[str, Any]) -> str:
    v = row[key]
    if key == "fell":
        if not v:
            return "no"
        return f"yes (step {row['fall_step']}, {row['fall_time_s']:.3f} s)"
    if key == "contact_feasible":
        return "n/a" if v is None else ("on" if v else "off")
    if key == "tolerance_settling_max_per_joint_s":
        return " / ".join("never" if x is None else f"{x:.3f}" for x in v)
    if key == "torque_total_variation_Nm_per_s":
        return "-" if v is None else " / ".join(f"{x:.3g}" for x in v)
    if key in ("min_zmp_margin_m", "max_stance_foot_slip_m"):
        return "-" if v is None else f"{1e3 * v:.2f}"
    if key == "tolerance_settling_max_s":
        return "never" if v is None else f"{v:.3f}"
    if key == "torque_total_variation_max_Nm_per_s":
        return "-" if v is None else f"{v:.3g}"
    return "n/a" if v is None else str(v)


def format_walking_table(rows: list[dict[str, Any]]) -> str:
    """Return the rows of :func:`walking_table_row` as a markdown table."""
    head = "| " + " | ".join(WALKING_TABLE_COLUMNS.values()) + " |"
    rule = "|" + "|".join("---" for _ in WALKING_TABLE_COLUMNS) + "|"
    body = ["| " + " | ".join(_cell(k, r) for k in WALKING_TABLE_COLUMNS) + " |" for r in rows]
    return "\n".join([head, rule, *body])
