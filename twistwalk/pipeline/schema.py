"""The JSON schema of ``summary.json`` (:data:`SUMMARY_SCHEMA`) and its version.

Re-exported by :mod:`twistwalk.pipeline.report`.
"""

from __future__ import annotations

from typing import Any

__all__ = ["SUMMARY_SCHEMA", "SUMMARY_SCHEMA_VERSION"]

#: Version 2 (issue 12): the settling is the tolerance settling; the time into the
#: layer is ``settling_into_layer_s``; ``settling_times_s`` is gone.
SUMMARY_SCHEMA_VERSION = 2

_STEP_ITEM = {
    "type": "object",
    "required": ["index", "tolerance_settling_s", "settled_within_Td", "settling_into_layer_s",
                 "layer_left", "tol_q_rad", "tol_v_rad_s", "min_zmp_margin_m"],
    "properties": {
        "tolerance_settling_s": {"type": "array", "minItems": 6, "maxItems": 6,
                                 "items": {"type": ["number", "null"]}},
        "settled_within_Td": {"type": "array", "items": {"type": "boolean"}},
        "settling_into_layer_s": {"type": ["array", "null"]},
        "layer_left": {"type": ["array", "null"], "items": {"type": "boolean"}},
        "min_zmp_margin_m": {"type": ["number", "null"]},
    },
}  # fmt: skip
_PER_JOINT = {"type": "array", "minItems": 6, "maxItems": 6, "items": {"type": ["number", "null"]}}
_COUNT_OR_NULL = {"type": ["integer", "null"], "minimum": 0}

#: JSON schema of ``summary.json`` (the required keys and their types).
SUMMARY_SCHEMA: dict[str, Any] = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "title": "twistwalk simulate summary",
    "type": "object",
    "required": [
        "schema_version", "steps_completed", "fell", "fall_reason", "gains", "N",
        "tol_q_rad", "tol_v_rad_s", "tolerance_settling_s", "tolerance_settling_max_s",
        "tolerance_settling_max_per_joint_s", "settling_into_layer_s", "all_settled_within_Td",
        "settling_failures", "layer_left_any", "twisting_branch_note", "impact_times_s",
        "step_times_s", "step_lengths_m", "max_stance_foot_slip_m",
        "max_stance_foot_rotation_rad", "torque_peaks_Nm", "saturation_counts",
        "torque_total_variation_Nm_per_s", "min_zmp_margin_m", "projection_infeasible_count",
        "scuff_count", "pgs", "steps", "verdict",
    ],
    "properties": {
        "schema_version": {"const": SUMMARY_SCHEMA_VERSION},
        "steps_completed": {"type": "integer", "minimum": 0},
        "fell": {"type": "boolean"},
        "fall_reason": {"type": ["string", "null"]},
        "gains": {"type": "object", "required": ["mu1", "mu2"],
                  "properties": {"mu1": {"type": "number"}, "mu2": {"type": "number"}}},
        "N": {"type": "number", "minimum": 0},
        "tol_q_rad": {"type": "number", "exclusiveMinimum": 0},
        "tol_v_rad_s": {"type": "number", "exclusiveMinimum": 0},
        "tolerance_settling_s": {"type": "array", "items": _PER_JOINT},
        "tolerance_settling_max_s": {"type": ["number", "null"]},
        "tolerance_settling_max_per_joint_s": _PER_JOINT,
        "settling_into_layer_s": {"type": "array", "items": _PER_JOINT},
        "all_settled_within_Td": {"type": "boolean"},
        "settling_failures": {"type": "array", "items": {
            "type": "object",
            "required": ["impact", "joint", "tolerance_settling_s", "settling_into_layer_s"]}},
        "layer_left_any": {"type": ["boolean", "null"]},
        "twisting_branch_note": {"type": ["string", "null"]},
        "impact_times_s": {"type": "array", "items": {"type": "number"}},
        "step_times_s": {"type": "array", "items": {"type": ["number", "null"]}},
        "step_lengths_m": {"type": "array", "items": {"type": "number"}},
        "max_stance_foot_slip_m": {"type": "number"},
        "max_stance_foot_rotation_rad": {"type": "number"},
        "torque_peaks_Nm": {"type": ["array", "null"]},
        "saturation_counts": {"type": "array", "items": {"type": "integer"}},
        "torque_total_variation_Nm_per_s": {"type": ["array", "null"],
                                            "items": {"type": "number", "minimum": 0}},
        "min_zmp_margin_m": {"type": ["number", "null"]},
        "projection_infeasible_count": _COUNT_OR_NULL,
        "scuff_count": _COUNT_OR_NULL,
        "pgs": {"type": "object"},
        "steps": {"type": "array", "items": _STEP_ITEM},
        "verdict": {"type": "string"},
    },
}  # fmt: skip
