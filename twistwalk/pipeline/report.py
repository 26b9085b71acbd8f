"""The report of a walking run: ``summary.json`` and its verdict, as pure functions.

:func:`analyse_run` turns a :class:`~twistwalk.pipeline.records.RunRecord`
into the JSON-ready summary (schema :data:`SUMMARY_SCHEMA`) through the
:class:`~twistwalk.pipeline.analysis.StepReport` of every step;
:func:`summarise` builds it from the step reports, :func:`verdict` is the
one-sentence reading of a summary and :func:`comparison_entry` its few
numbers shown side by side with another run. :func:`format_summary_table`
is the printed report of ``twistwalk simulate``; :func:`walking_table_row`
and :func:`format_walking_table` the README's side-by-side walking table.

Settling, measured so that it can fail
--------------------------------------
The settling of the verdict, of ``all_settled_within_Td``, of the step table
and of ``settling_failures`` is the *tolerance settling*: per step and joint,
the time from the impact until ``|e1_i| <= tol_q_rad`` and
``|e2_i| <= tol_v_rad_s`` hold and keep holding until the next impact (the
impact phase counts as not settled). The time into the boundary layer
(``settling_into_layer_s``) is reported beside it, never in its place. When no
sample outside the impact phase left the layer (``layer_left_any`` False), the
discontinuous twisting branch never acted: the controller was a linear PD all
along, and the report says that the run is no evidence of finite-time
convergence.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict
from typing import TYPE_CHECKING, Any

import numpy as np

from twistwalk.errors import ParameterError
from twistwalk.model.conventions import STANCE_JOINTS
from twistwalk.pipeline.analysis import (
    StepReport,
    fall_step,
    first_saturation,
    layer_left_per_step,
    min_zmp_margin_m,
    projection_counts,
    scuff_count,
    settling_failures,
    stance_foot_problems,
    step_lengths_m,
    step_reports,
    torque_variation_per_s,
)
from twistwalk.pipeline.schema import _COUNT_OR_NULL as _COUNT_OR_NULL
from twistwalk.pipeline.schema import _PER_JOINT as _PER_JOINT
from twistwalk.pipeline.schema import _STEP_ITEM as _STEP_ITEM
from twistwalk.pipeline.schema import (
    SUMMARY_SCHEMA,
    SUMMARY_SCHEMA_VERSION,
)
from twistwalk.pipeline.walking_table import (
    WALKING_TABLE_COLUMNS,
    format_walking_table,
    summary_table_row,
    walking_table_row,
)
from twistwalk.pipeline.walking_table import _cell as _cell

if TYPE_CHECKING:
    from twistwalk.gaitopt.reference import Reference
    from twistwalk.pipeline.records import RunRecord
    from twistwalk.pipeline.scenario import ScenarioOptions, ScenarioResult
    from twistwalk.sim.result import SimResult

__all__ = [
    "AUTHORITY_NOT_COMPUTED",
    "NO_TWISTING_NOTE",
    "SUMMARY_SCHEMA",
    "SUMMARY_SCHEMA_VERSION",
    "WALKING_TABLE_COLUMNS",
    "analyse_run",
    "authority_lines",
    "comparison_entry",
    "format_summary_table",
    "format_walking_table",
    "has_boundary_layer",
    "initial_error_least_time_s",
    "initial_error_lines",
    "summarise",
    "summary_authority",
    "summary_table_row",
    "verdict",
    "walking_table_row",
]

#: The statement of a run whose errors never left the boundary layer.
NO_TWISTING_NOTE = (
    "no sample outside the impact phase left the boundary layer, so the twisting branch "
    "never acted (the law was a linear PD throughout): this run is no evidence of "
    "finite-time convergence"
)


def has_boundary_layer(options: ScenarioOptions) -> bool:
    """Whether the scenario's law has a boundary layer (the paper's (10))."""
    # Transitional: ScenarioOptions gains `law` with the ctl branch (issue 12); before
    # that every run is the boundary-layer law.
    return getattr(options, "law", "boundary-layer") == "boundary-layer"


def analyse_run(
    run: RunRecord,
    sim: SimResult,
    options: ScenarioOptions,
    tuning: dict[str, Any],
    reference: Reference,
) -> dict[str, Any]:
    """Return the report of a run as a JSON-ready dict (schema: :data:`SUMMARY_SCHEMA`)."""
    steps = step_reports(
        run, options.dt_s, options.settling_time_s, options.tol_q_rad, options.tol_v_rad_s,
        has_layer=has_boundary_layer(options),
    )  # fmt: skip
    return summarise(run, steps, sim, options, tuning, reference)


def _controller_entry(options: ScenarioOptions) -> dict[str, Any]:
    return {
        "law": options.law,
        "boundary_layer": options.boundary_layer,
        "zmp_margin_m": options.zmp_margin_m,
        "contact_feasible": options.contact_feasible,
        "remedy": _remedy_label(options),
        "dcm_barrier": options.dcm_barrier,
        "dcm_band_m": options.dcm_band_m if options.dcm_barrier else None,
        "dcm_rate_1_s": options.dcm_rate_1_s if options.dcm_barrier else None,
        "law_time_constant_s": options.law_time_constant_s,
        "law_time_constant_scope": options.law_time_constant_scope,
        "law_step_s": options.law_step_s,
        "landing_pitch_max_rad": options.landing_pitch_max_rad,
    }


def _engine_entry(options: ScenarioOptions, sim: SimResult) -> dict[str, Any]:
    """Which engine made the run, with its contact settings (MuJoCo: its metadata)."""
    meta = getattr(sim, "metadata", None) or {}
    if meta.get("engine") == "mujoco":
        keys = ("mujoco_version", "timeconst_s", "dampratio", "friction_coefficient",
                "sphere_radius_m", "solver", "cone", "integrator", "start_depth_m",
                "mjcf_check_max_error")  # fmt: skip
        return {"name": "mujoco", **{k: meta.get(k) for k in keys}}
    return {
        "name": options.engine,
        "friction_coefficient": meta.get("friction_coefficient", options.friction_coefficient),
        "contact_margin_m": meta.get("contact_margin_m"),
        "contact_method": meta.get("contact_method"),
    }


def _remedy_label(options: ScenarioOptions) -> str | None:
    if not options.contact_feasible:
        return None
    if options.dcm_barrier:
        return (
            f"contact-feasible projection with the balance barrier (band "
            f"{options.dcm_band_m:g} m, rate {options.dcm_rate_1_s:g} 1/s)"
        )
    return "contact-feasible projection"


def _pgs_entry(sim: SimResult) -> dict[str, Any]:
    return {
        "iterations_mean": float(np.mean(sim.pgs_iterations)) if sim.pgs_iterations.size else 0,
        "iterations_max": int(np.max(sim.pgs_iterations, initial=0)),
        "residual_max": float(np.max(sim.pgs_residual, initial=0.0)),
        "not_converged_steps": int(np.sum(~sim.pgs_converged)),
    }


def _fall_entries(run: RunRecord, sim: SimResult) -> dict[str, Any]:
    return {
        "fell": bool(sim.fell),
        "fall_reason": sim.fall_reason or None,
        "fall_time_s": None if not sim.fell else float(sim.fall_time_s),
        "fall_step": fall_step(run.impact_times_s, sim.fall_time_s) if sim.fell else None,
    }


def _max_or_none(values: list[float | None]) -> float | None:
    """Largest value; ``None`` if there is none or one is ``None`` (never settled)."""
    if not values or any(v is None for v in values):
        return None
    return max(v for v in values if v is not None)


def _settling_entries(counted: tuple[StepReport, ...], options: ScenarioOptions) -> dict[str, Any]:
    failures = settling_failures(counted, options.settling_time_s)
    post_errors = [s.post_impact_error for s in counted]
    table = [list(s.tolerance_settling_s) for s in counted]
    per_joint = [_max_or_none([row[i] for row in table]) for i in range(len(STANCE_JOINTS))]
    return {
        "settling_time_s_requested": options.settling_time_s,
        "tol_q_rad": options.tol_q_rad,
        "tol_v_rad_s": options.tol_v_rad_s,
        "tolerance_settling_s": table,
        "tolerance_settling_max_per_joint_s": per_joint,
        "tolerance_settling_max_s": _max_or_none(per_joint),
        "settling_into_layer_s": [list(s.settling_into_layer_s or ()) for s in counted],
        "all_settled_within_Td": len(counted) == options.steps and not failures,
        "settling_failures": failures,
        "post_impact_error_max": max((e for e in post_errors if e is not None), default=None),
        "r0": options.r0,
        "r0_assumption_holds": all(e is None or e <= options.r0 for e in post_errors),
    }


def _layer_entries(run: RunRecord, options: ScenarioOptions) -> dict[str, Any]:
    """Whether the twisting branch acted: ``layer_left_any`` (None for a law without layer)."""
    if not has_boundary_layer(options):
        return {"layer_left_any": None, "twisting_branch_note": None}
    left = bool(np.any(layer_left_per_step(run)))
    return {"layer_left_any": left, "twisting_branch_note": None if left else NO_TWISTING_NOTE}


def _check_steps(steps: tuple[StepReport, ...], options: ScenarioOptions) -> None:
    """Refuse step reports built with other tolerances (or layer) than the options'."""
    layer = has_boundary_layer(options)
    for s in steps[:1]:
        if (s.tol_q_rad, s.tol_v_rad_s) != (options.tol_q_rad, options.tol_v_rad_s) or (
            s.layer_left is not None
        ) != layer:
            raise ParameterError(
                f"steps were built with tol_q_rad={s.tol_q_rad}, tol_v_rad_s={s.tol_v_rad_s} "
                f"and layer {'on' if s.layer_left is not None else 'off'}, but the options say "
                f"{options.tol_q_rad}, {options.tol_v_rad_s} and {'on' if layer else 'off'}; "
                "build them with step_reports(run, options.dt_s, options.settling_time_s, "
                "options.tol_q_rad, options.tol_v_rad_s, has_layer=has_boundary_layer(options))"
            )


def _stance_foot_entries(steps: tuple[StepReport, ...]) -> dict[str, Any]:
    return {
        "max_stance_foot_slip_m": max((s.stance_foot_slip_m or 0.0) for s in steps),
        "max_stance_foot_rotation_rad": max((s.stance_foot_rotation_rad or 0.0) for s in steps),
        "stance_foot_problems": stance_foot_problems(steps),
    }


def _torque_entries(run: RunRecord) -> dict[str, Any]:
    return {
        "torque_peaks_Nm": [float(x) for x in np.max(np.abs(run.torque_stance_Nm), axis=0)]
        if run.calls
        else None,
        "saturation_counts": [int(x) for x in run.saturated.sum(axis=0)],
        "first_saturation": first_saturation(run),
        "zmp_bounded_count": int(run.zmp_bounded.sum()),
        "torque_total_variation_Nm_per_s": torque_variation_per_s(run),
    }


def _contact_entries(run: RunRecord) -> dict[str, Any]:
    counts = projection_counts(run)
    return {
        "min_zmp_margin_m": min_zmp_margin_m(run),
        "projection_infeasible_count": counts["infeasible"],
        "projection_solver_failed_count": counts["solver_failed"],
        "scuff_count": scuff_count(run),
    }


def _gains_entry(tuning: dict[str, Any]) -> dict[str, Any]:
    out = {"mu1": tuning["mu1"], "mu2": tuning["mu2"], "source": tuning["source"]}
    if "mu1_per_joint" in tuning:  # adapted to the authority (scenario.with_authority_gains)
        out["mu1_per_joint"] = list(tuning["mu1_per_joint"])
        out["mu2_per_joint"] = list(tuning["mu2_per_joint"])
        out["adapted_joints"] = list(tuning["adapted_joints"])
        out["raised_joints"] = list(tuning.get("raised_joints", []))
        out["raise_fraction"] = tuning.get("raise_fraction")
        out["note"] = tuning["gains_note"]
    return out


def summarise(
    run: RunRecord,
    steps: tuple[StepReport, ...],
    sim: SimResult,
    options: ScenarioOptions,
    tuning: dict[str, Any],
    reference: Reference,
) -> dict[str, Any]:
    """Return the JSON-ready summary of a run from its record and step reports."""
    _check_steps(steps, options)
    t = run.time_s
    counted = [float(x) for x in run.impact_times_s][: options.steps]
    counted_steps = steps[1 : len(counted) + 1]
    settling = _settling_entries(counted_steps, options)
    summary: dict[str, Any] = {
        "schema_version": SUMMARY_SCHEMA_VERSION,
        "steps_requested": options.steps,
        "steps_completed": len(counted),
        **_fall_entries(run, sim),
        "gains": _gains_entry(tuning),
        "N": tuning["N"],
        "tuning": tuning,
        "controller": _controller_entry(options),
        "engine": _engine_entry(options, sim),
        "scenario": {
            k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(options).items()
        },
        **{k: v for k, v in settling.items() if k not in _SETTLING_LATER},
        "tolerance_settling_from_start_s": list(steps[0].tolerance_settling_s) if steps else None,
        "initial_error_direction": [float(x) for x in run.initial_error_direction],
        **_layer_entries(run, options),
        "impact_times_s": counted,
        "step_times_s": [s.duration_s for s in steps if s.ended_by_impact][: options.steps],
        "step_lengths_m": step_lengths_m(run, steps)[: options.steps],
        **_stance_foot_entries(steps),
        "post_impact_error_max": settling["post_impact_error_max"],
        "r0": settling["r0"],
        "r0_assumption_holds": settling["r0_assumption_holds"],
        **_torque_entries(run),
        **_contact_entries(run),
        "pgs": _pgs_entry(sim),
        "steps": [s.to_dict() for s in steps],
        "simulated_time_s": float(t[-1]) if t.size else 0.0,
        "dt_s": options.dt_s,
        "reference": {
            "cost": reference.cost,
            "step_time_s": reference.step_time_s,
            "step_length_m": reference.options.step_length_m,
        },
    }
    summary["verdict"] = verdict(summary)
    return summary


#: Settling entries placed after the stance-foot block of the summary (key order).
_SETTLING_LATER = ("post_impact_error_max", "r0", "r0_assumption_holds")


def comparison_entry(result: ScenarioResult) -> dict[str, Any]:
    """Return the few numbers of a run shown side by side with another one."""
    s = result.summary
    return {k: s[k] for k in (
        "steps_completed", "fell", "fall_reason", "fall_time_s", "all_settled_within_Td",
        "tolerance_settling_s", "tolerance_settling_max_s", "layer_left_any",
        "min_zmp_margin_m", "projection_infeasible_count", "max_stance_foot_slip_m",
        "max_stance_foot_rotation_rad",
        "saturation_counts", "zmp_bounded_count", "verdict", "controller",
    )}  # fmt: skip


def _tolerance_text(summary: dict[str, Any]) -> str:
    return f"|e1| <= {summary['tol_q_rad']:g} rad and |e2| <= {summary['tol_v_rad_s']:g} rad/s"


def _settling_parts(summary: dict[str, Any]) -> list[str]:
    n, req = summary["steps_completed"], summary["steps_requested"]
    td = summary["settling_time_s_requested"]
    fails = summary["settling_failures"]
    if fails:
        first = fails[0]
        took = (
            "never within tolerance for good"
            if first["tolerance_settling_s"] is None
            else f"{first['tolerance_settling_s']:.3f} s"
        )
        return [
            f"{len(fails)} joint settling(s) to {_tolerance_text(summary)} missed T^d = {td} s "
            f"(first: joint {first['joint']} after impact {first['impact']}: {took})"
        ]
    if not summary["fell"] and n == req:
        return [
            f"every joint settled to {_tolerance_text(summary)} within T^d = {td} s after every "
            f"impact (longest {summary['tolerance_settling_max_s']:.3f} s)"
        ]
    return []


#: ``summary.json``'s ``authority`` when the report was not wanted and the run did not
#: need it (``run_scenario(..., report_authority=False)``).
AUTHORITY_NOT_COMPUTED = "not computed"


def summary_authority(summary: dict[str, Any]) -> dict[str, Any]:
    """Return the summary's authority report; ``{}`` when there is none (not computed)."""
    auth = summary.get("authority")
    return auth if isinstance(auth, dict) else {}


def _guarantee_parts(summary: dict[str, Any]) -> list[str]:
    """Return where the foot's authority leaves T^d unguaranteed (none without the authority)."""
    auth = summary_authority(summary)
    rules = (auth.get("smallest_settling_time") or {}).get("rules")
    if not rules or not rules.get("none_feasible_joints"):
        return []
    return [
        f"no T^d can be guaranteed on {', '.join(rules['none_feasible_joints'])} inside the "
        "foot's acceleration authority (tuning rules): their settling is measured, not "
        "promised"
    ]


def _initial_error_parts(summary: dict[str, Any]) -> list[str]:
    """Return the settling from t = 0 of a run started with an initial error (none without)."""
    rad = summary["scenario"].get("initial_error_rad") or 0.0
    start = summary.get("tolerance_settling_from_start_s")
    if rad <= 0.0 or not start:
        return []
    td = summary["settling_time_s_requested"]
    late = [(n, t) for n, t in zip(STANCE_JOINTS, start, strict=True) if t is None or t > td]
    text = (
        f"from the initial error of {rad:g} rad, {len(start) - len(late)} of {len(start)} joints "
        f"settled to tolerance within T^d = {td} s"
    )
    if late:
        text += (
            " (not: "
            + ", ".join(
                f"{n} {'never before the first impact' if t is None else f'{t:.3f} s'}"
                for n, t in late
            )
            + ")"
        )
    least = summary.get("initial_error_least_time_s")
    if least:
        over = [
            (n, t) for n, t in zip(STANCE_JOINTS, least, strict=True) if t is not None and t > td
        ]
        if over:
            text += (
                "; inside the foot's authority box it takes at least "
                + ", ".join(f"{t:.3f} s on {n}" for n, t in over)
                + " (2 sqrt(|e1(0)| / b))"
            )
    return [text]


def verdict(summary: dict[str, Any]) -> str:
    """One plain sentence on the run (settling: the tolerance settling, module docstring)."""
    n, req = summary["steps_completed"], summary["steps_requested"]
    parts = []
    if summary["fell"]:
        parts.append(
            f"FELL in step {summary['fall_step']} at t = "
            f"{summary['fall_time_s']:.3f} s ({summary['fall_reason']}) after {n} of "
            f"{req} impacts"
        )
    elif n < req:
        parts.append(f"walked only {n} of {req} steps (no fall detected)")
    else:
        parts.append(f"walked all {req} steps")
    parts += _settling_parts(summary)
    parts += _guarantee_parts(summary)
    parts += _initial_error_parts(summary)
    adapted = summary["gains"].get("adapted_joints")
    if adapted:
        parts.append(
            f"the gains of {', '.join(adapted)} were adapted to the foot's authority "
            "(mu2 - mu1 = b/2, outside the tuning rules): their settling is measured, not "
            "guaranteed by the rules"
        )
    if summary["layer_left_any"] is False:
        parts.append(summary["twisting_branch_note"])
    if summary["stance_foot_problems"]:
        p = summary["stance_foot_problems"][0]
        parts.append(
            f"stance foot slipped {p['slip_m']:.2g} m / rotated {p['rotation_rad']:.2g} "
            f"rad in step {p['step']}"
        )
    if summary.get("post_impact_error_max") is not None and not summary["r0_assumption_holds"]:
        parts.append(
            f"the post-impact error reached {summary['post_impact_error_max']:.3g} > "
            f"r0 = {summary['r0']} (assumption 2 of the tuning did not hold)"
        )
    if summary["first_saturation"]:
        s = summary["first_saturation"]
        parts.append(
            f"torque saturated first at t = {s['time_s']:.3f} s on joint {s['joint']} "
            f"({s['joint_name']})"
        )
    if summary.get("projection_infeasible_count"):
        parts.append(
            f"the contact-feasible projection was INFEASIBLE in "
            f"{summary['projection_infeasible_count']} call(s)"
        )
    if summary.get("scuff_count"):
        parts.append(
            f"{summary['scuff_count']} scuff(s) (swing-foot touches not taken as a landing)"
        )
    return "; ".join(parts) + "."


# --------------------------------------------------------------------------- printed report
def _fmt(x: Any, spec: str, none: str = "-") -> str:
    return none if x is None else format(x, spec)


def _step_line(st: dict[str, Any]) -> str:
    tol = " ".join(_fmt(x, "7.3f", "  never") for x in st["tolerance_settling_s"])
    into = st["settling_into_layer_s"]
    into_max = "-" if not into else _fmt(_max_or_none(into), ".3f", "never")
    left = "-" if st["layer_left"] is None else ("yes" if any(st["layer_left"]) else "no")
    slip = _fmt(None if st["stance_foot_slip_m"] is None else 1e3 * st["stance_foot_slip_m"], ".3f")
    return (
        f"{st['index'] + 1:>4} {st['stance']:>6} {st['start_s']:8.3f} "
        f"{_fmt(st['duration_s'], '.3f'):>6} {slip:>8} "
        f"{_fmt(st['stance_foot_rotation_rad'], '.2g'):>8} "
        f"{_fmt(st['post_impact_error'], '.3f'):>8} {into_max:>6} {left:>5}  {tol}"
    )


def _run_lines(s: dict[str, Any]) -> list[str]:
    tv = s["torque_total_variation_Nm_per_s"]
    tv_txt = "-" if tv is None else "[" + ", ".join(f"{x:.4g}" for x in tv) + "]"
    margin = s["min_zmp_margin_m"]
    return [
        f"tolerance settling ({_tolerance_text(s)}), longest per joint (s): "
        + ", ".join(_fmt(x, ".3f", "never") for x in s["tolerance_settling_max_per_joint_s"]),
        f"torque total variation per joint (N m/s): {tv_txt}; min stance ZMP margin: "
        f"{_fmt(None if margin is None else 1e3 * margin, '.2f')} mm; QP infeasible: "
        f"{_fmt(s['projection_infeasible_count'], 'd', 'n/a')}; scuffs: "
        f"{_fmt(s['scuff_count'], 'd', 'n/a')}",
        f"saturation counts per joint: {s['saturation_counts']}; PGS: mean "
        f"{s['pgs']['iterations_mean']:.1f} it, max residual {s['pgs']['residual_max']:.1e}",
    ]


def _comparison_lines(comparison: dict[str, Any]) -> list[str]:
    a, b = comparison["this_run"], comparison["other_run"]
    na, nb = a.get("name", "this run"), b.get("name", "other run")
    lines = [f"side by side:                {na:<27} {nb}"]
    for key in (
        "steps_completed", "fell", "all_settled_within_Td", "tolerance_settling_max_s",
        "layer_left_any", "max_stance_foot_slip_m", "max_stance_foot_rotation_rad",
        "min_zmp_margin_m", "zmp_bounded_count",
    ):  # fmt: skip
        fa, fb = a.get(key), b.get(key)
        sa = f"{fa:.3g}" if isinstance(fa, float) else str(fa)
        sb = f"{fb:.3g}" if isinstance(fb, float) else str(fb)
        lines.append(f"  {key:<28} {sa:<27} {sb}")
    if "name" in b:
        lines.append(f"  {nb}: {b['verdict']}")
    else:
        other = b["controller"].get("remedy") or b["controller"].get("law") or "paper controller"
        lines.append(f"  other run ({other}): {b['verdict']}")
    return lines


def _num_list(values: Any) -> str:
    if not isinstance(values, list | tuple):
        return str(values)
    return "[" + ", ".join("-" if v is None else format(v, ".4g") if isinstance(v, float)
                           else str(v) for v in values) + "]"  # fmt: skip


def _joint_values(values: list[Any], fmt_one: Callable[[Any], str]) -> str:
    """``name value`` pairs over the stance joints (``STANCE_JOINTS`` order)."""
    return ", ".join(f"{n} {fmt_one(v)}" for n, v in zip(STANCE_JOINTS, values, strict=True))


def _law_label(ctl: dict[str, Any]) -> str:
    """Name the law, with its layer ε only for the boundary-layer law (the others have none)."""
    law = ctl.get("law")
    return f"{law} (eps = {ctl.get('boundary_layer')})" if law == "boundary-layer" else str(law)


def authority_lines(authority: dict[str, Any] | None) -> list[str]:
    """Return the printed lines of ``ScenarioResult.authority`` (none when it is ``None``).

    The dict is :func:`~twistwalk.pipeline.scenario.authority_report`'s: the
    acceleration authority b_i of the foot per joint, whether the twisting
    law's peak ``μ1 + μ2`` fits inside it, and (with ``--feasible``) the
    smallest T^d per joint that the rules and the certificate can guarantee
    inside it.
    """
    if authority is None:
        return []
    auth = authority["authority"]
    b = auth["per_joint_rad_s2"]
    fits = authority["fits_per_joint"]
    lines = [
        "acceleration authority of the foot along the reference (rad/s^2): "
        + _joint_values(b, lambda v: "-" if v is None else f"{v:.3g}")
        + f"; joint box {auth['box_scale']:.3g} (binding: {auth['box_row']} at "
        f"t = {auth['box_time_s']:.3f} s)",
        f"mu1 + mu2 = {authority['peak_rad_s2']:.4g} rad/s^2 fits: "
        + _joint_values(fits, lambda v: "yes" if v else "NO")
        + ("" if authority["all_fit"] else " (the tuning's settling time is not guaranteed "
           "on the joints marked NO)"),
    ]  # fmt: skip
    for method, res in (authority.get("smallest_settling_time") or {}).items():
        td = _joint_values(res["settling_time_s"], lambda v: "none" if v is None else f"{v:.3g}")
        paper = res.get("paper_settling_time_s")
        lines.append(
            f"smallest feasible T^d per joint ({method}, s): {td}; single T^d: "
            + (f"{paper:.3g} s" if paper is not None else "none (some joint has none)")
        )
    return lines


def initial_error_least_time_s(e1_0_rad: Any, authority_rad_s2: Any) -> list[float | None]:
    """Return the least time to remove each joint's initial error from rest, in seconds.

    A joint whose error acceleration is bounded by its authority ``b_i`` (about the
    reference's acceleration) removes ``|e1_i(0)|`` with ``e2_i(0) = 0`` in no less than
    the bang-bang time ``2 sqrt(|e1_i(0)| / b_i)``: accelerate at ``b_i`` for half the
    way, brake for the other half. 0 without error, None without a finite authority
    (then no bound), ``inf`` with zero authority and an error.
    """
    e = np.abs(np.asarray(e1_0_rad, dtype=float))
    b = [None if v is None else float(v) for v in authority_rad_s2]
    if e.shape != (len(b),):
        raise ParameterError(
            f"e1_0_rad has shape {e.shape}, expected ({len(b)},) like the authority"
        )
    out: list[float | None] = []
    for ei, bi in zip(e, b, strict=True):
        if ei == 0.0:
            out.append(0.0)
        elif bi is None or not np.isfinite(bi):
            out.append(None)
        else:
            out.append(float("inf") if bi <= 0.0 else float(2.0 * np.sqrt(ei / bi)))
    return out


def initial_error_lines(summary: dict[str, Any]) -> list[str]:
    """Return the printed lines on the initial error (none without ``--initial-error``).

    The tolerance settling from t = 0 per joint next to T^d, the certificate's worst case
    and, with the foot's authority in the summary, the least time the authority allows
    (:func:`initial_error_least_time_s`): where it exceeds T^d, no control inside the
    authority box (the acceleration every sample of the reference admits) settles that
    joint within T^d from this start.
    """
    rad = summary["scenario"].get("initial_error_rad") or 0.0
    if rad <= 0.0:
        return []
    td = summary["settling_time_s_requested"]
    direction = summary.get("initial_error_direction") or []
    cert = (summary.get("tuning") or {}).get("certificate") or {}
    worst = cert.get("worst_case_s")
    lines = [
        f"initial error: max |e1(0)| = {rad:g} rad, direction "
        + " ".join(f"{d:+g}" for d in direction) + "; tolerance settling from t = 0 per "
        "joint (s): " + _joint_values(summary["tolerance_settling_from_start_s"] or [],
                                      lambda v: "never" if v is None else f"{v:.3f}")
        + f"; T^d = {td} s"
        + ("" if worst is None else f"; the certificate's worst case from |e(0)| <= r0: "
           f"{worst:.3g} s"),
    ]  # fmt: skip
    auth = summary_authority(summary).get("authority") or {}
    b = auth.get("per_joint_rad_s2")
    if b is None or len(direction) != len(b):
        return lines
    least = summary.get("initial_error_least_time_s") or initial_error_least_time_s(
        rad * np.asarray(direction, dtype=float), b
    )
    over = [name for name, t in zip(STANCE_JOINTS, least, strict=True) if t is not None and t > td]
    lines.append(
        "least time to remove it at the foot's authority, 2 sqrt(|e1_i(0)| / b_i) (s): "
        + _joint_values(least, lambda v: "-" if v is None else f"{v:.3g}")
        + (f"; above T^d on {', '.join(over)}: no control inside the authority box settles "
           "it within T^d from this start" if over else "; within T^d on every joint")
    )  # fmt: skip
    return lines


def _adapted_gain_lines(gains: dict[str, Any]) -> list[str]:
    if "mu1_per_joint" not in gains:
        return []
    adapted = gains["adapted_joints"]
    raised = gains.get("raised_joints") or []
    return [
        f"per-joint gains mu1: {_num_list(gains['mu1_per_joint'])}; mu2: "
        f"{_num_list(gains['mu2_per_joint'])}",
        f"adapted to the authority: {', '.join(adapted) if adapted else 'none'}"
        + (" (outside the tuning rules: measured, not certified)" if adapted else "")
        + (f"; raised to its room: {', '.join(raised)} (the rules' pair of sum b_i x "
           f"{gains['raise_fraction']:g}: within the tuning rules)" if raised else ""),
    ]


def format_summary_table(
    summary: dict[str, Any],
    comparison: dict[str, Any] | None = None,
    authority: dict[str, Any] | None = None,
) -> str:
    """Return the printed report of a run (``twistwalk simulate``): header, step table, verdict.

    The per-joint columns of the step table are the tolerance settling (s;
    ``never``: not within tolerance for good before the next impact); ``layer s``
    is the longest time into the boundary layer and ``left`` whether the error
    left the layer in the step (the twisting branch acted).
    """
    s = summary
    ctl = s["controller"]
    lines = [
        f"N (eq. 13) = {s['N']:.4g} rad/s^2; gains mu1 = {s['gains']['mu1']:.4g}, "
        f"mu2 = {s['gains']['mu2']:.4g} ({s['gains']['source']}); r0 = {s['r0']}; "
        f"law: {_law_label(ctl)}; remedy: {ctl.get('remedy')}",
        *_adapted_gain_lines(s["gains"]),
        *authority_lines(authority),
        f"{'step':>4} {'stance':>6} {'start s':>8} {'dur s':>6} {'slip mm':>8} {'rot rad':>8} "
        f"{'post-imp':>8} {'layer s':>6} {'left':>5}  tolerance settling per joint (s)",
    ]
    lines += [_step_line(st) for st in s["steps"]]
    lines += initial_error_lines(s)
    lines += _run_lines(s)
    lines.append(f"verdict: {s['verdict']}")
    if comparison:
        lines += _comparison_lines(comparison)
    return "\n".join(lines)
