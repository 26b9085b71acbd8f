"""One campaign run = one walking scenario, returned as a flat result row.

:func:`run_task` is what a Dask worker executes. The biped, the reference and
the tunings are built once per worker process (``functools.lru_cache`` in this
module: a worker process imports it once and keeps it), not once per run.

Tuning: the gains are those of the tuning rules for the spec's *design* push
(``design_push_force_N``, the paper's 50 N by default), the same for every run
of a controller whatever push the run applies, as a controller on a robot
would be: the campaign asks what pushes a given controller survives.

Batches: :func:`run_chunk` runs several runs in one Dask task (one row per
run, in the given order; a run that fails is that run's error row).
:func:`warm_worker` builds a worker's state (imports, robot, reference, the
tunings of the spec's controllers) once, before its first chunk.

What a row does not need is not computed: the foot's authority report
(:func:`~twistwalk.pipeline.scenario.authority_report`, about 0.16 s per
contact-limit and tuning key) is only computed when the run's gains depend on
it (``authority_gains``) or the scenario reads it (an initial error); the row's
columns (:data:`METRIC_COLUMNS`) never read it (see :func:`row_authority`).
"""

from __future__ import annotations

import os
import socket
import time
import traceback
from dataclasses import replace
from functools import lru_cache
from typing import Any

import numpy as np

from twistwalk.campaign.controllers import PAPER_LAYER, controller
from twistwalk.campaign.robots import backend
from twistwalk.campaign.spec import MODEL_AXES, RunSpec
from twistwalk.robots.registry import DEFAULT_ROBOT

__all__ = [
    "METRIC_COLUMNS",
    "axis_options",
    "metrics_from_result",
    "model_scales",
    "nominal_tuning",
    "row_authority",
    "run_chunk",
    "run_options",
    "run_task",
    "sim_biped",
    "warm_worker",
    "worker_state",
]

#: The compared result columns of a row, in CSV order (no wall time among them).
METRIC_COLUMNS: tuple[str, ...] = (
    "fell", "fall_time_s", "fall_reason", "fall_step", "steps_completed", "steps_requested",
    "all_settled_within_Td", "settling_max_s", "unsettled_count", "settling_into_layer_max_s",
    "post_impact_error_max",
    *(f"torque_peak_{i}_Nm" for i in range(1, 7)),
    "torque_tv_max_Nm_per_s", "saturation_count", "zmp_bounded_count", "min_zmp_margin_m",
    "projection_infeasible_count", "scuff_count", "max_stance_foot_slip_m",
    "max_stance_foot_rotation_rad", "law", "contact_feasible", "mu1", "mu2", "N",
    "boundary_layer", "zmp_margin_m", "push_fx_N_applied", "push_start_s_applied",
)  # fmt: skip


@lru_cache(maxsize=1)
def worker_state() -> tuple[Any, Any]:
    """Return ``(biped, reference)``, built once per process."""
    from twistwalk.gaitopt.reference import load_default_reference
    from twistwalk.model import load_biped

    return load_biped(), load_default_reference()


def model_scales(run: RunSpec) -> tuple[float, float]:
    """Return ``(mass_scale, inertia_scale)`` of the run's simulated robot (1.0 if unset)."""
    values = {**dict(run.base), **run.params}
    return float(values.get("mass_scale", 1.0)), float(values.get("inertia_scale", 1.0))


@lru_cache(maxsize=16)
def sim_biped(mass_scale: float, inertia_scale: float) -> Any:
    """Return the simulated robot with scaled masses and inertias (cached per process).

    ``None`` for the nominal robot (both factors 1): the run then simulates the
    controller's own model, exactly as without the axes. Otherwise the URDF
    with scaled ``<mass>`` / ``<inertia>`` (:func:`twistwalk.model.urdf.scaled_urdf_text`)
    is written to a file of a per-process temporary directory (``load_biped``
    reads a path; the biped keeps the path) and loaded.
    """
    from twistwalk.model import load_biped
    from twistwalk.model.urdf import scaled_urdf_text

    if mass_scale == 1.0 and inertia_scale == 1.0:
        return None
    path = _scaled_dir() / f"biped7_m{mass_scale!r}_i{inertia_scale!r}.urdf"
    path.write_text(scaled_urdf_text(mass_scale, inertia_scale), encoding="utf-8")
    return load_biped(path)


@lru_cache(maxsize=1)
def _scaled_dir() -> Any:
    """Return the temporary directory of this process for the scaled URDFs (removed at exit)."""
    import atexit
    import shutil
    import tempfile
    from pathlib import Path

    path = Path(tempfile.mkdtemp(prefix="twistwalk-scaled-"))
    atexit.register(shutil.rmtree, path, ignore_errors=True)
    return path


#: The ScenarioOptions fields that tune_for_scenario reads (the tuning cache's key).
_TUNING_FIELDS = ("push_force_N", "settling_time_s", "r0", "gains", "certified",
                  "boundary_layer", "seed")  # fmt: skip


def _tuning(options: Any) -> dict[str, Any]:
    from twistwalk.pipeline import ScenarioOptions

    return _tuning_cached(ScenarioOptions(**{k: getattr(options, k) for k in _TUNING_FIELDS}))


@lru_cache(maxsize=64)
def _tuning_cached(options: Any) -> dict[str, Any]:
    from twistwalk.pipeline import tune_for_scenario

    biped, reference = worker_state()
    return tune_for_scenario(biped, reference, options)


#: The ScenarioOptions fields that authority_report reads (with the tuning's gains and N).
_AUTHORITY_FIELDS = ("zmp_margin_m", "push_force_N", "r0")
_AUTHORITY: dict[Any, dict[str, Any]] = {}


def _authority(options: Any, tuning: dict[str, Any]) -> dict[str, Any]:
    """Return the run's :func:`~twistwalk.pipeline.scenario.authority_report` (once per key).

    It depends on the nominal robot and reference (the worker's), the contact limits
    (ZMP margin, push bound), r0 and the tuning's mu1, mu2, N; a copy is returned.
    """
    import copy

    from twistwalk.pipeline.scenario import authority_report

    key = (tuple(getattr(options, k) for k in _AUTHORITY_FIELDS), tuning["mu1"], tuning["mu2"],
           tuning["N"])  # fmt: skip
    if key not in _AUTHORITY:
        if len(_AUTHORITY) >= 256:
            _AUTHORITY.clear()
        biped, reference = worker_state()
        _AUTHORITY[key] = authority_report(biped, reference, options, tuning)
    return copy.deepcopy(_AUTHORITY[key])


def row_authority(options: Any, tuning: dict[str, Any]) -> dict[str, Any] | None:
    """Return the authority report that ``run_scenario`` gets for the run's row (or None).

    The row's columns never read ``summary["authority"]``; the report changes the
    run only through the gains (``options.authority_gains``), and
    ``run_scenario`` reads it for the least time of an initial error. In those
    cases it is the real report (:func:`_authority`, cached per key); otherwise
    None, and the row's ``run_scenario(..., report_authority=False)`` skips it: the
    summary's ``authority`` is then "not computed" and its verdict lacks the
    authority's sentence, neither of which is in the row.
    """
    if options.authority_gains or options.initial_error_rad > 0.0:
        return _authority(options, tuning)
    return None


def nominal_tuning(options: Any, design_push_force_N: tuple[float, float]) -> dict[str, Any]:
    """Return the paper's tuning (rules' gains, eps = 0.1) for the design push (cached)."""
    base = replace(options, push_force_N=tuple(design_push_force_N), gains=None,
                   boundary_layer=PAPER_LAYER, contact_feasible=False)  # fmt: skip
    return _tuning(base)


def axis_options(run: RunSpec, step_time_s: float) -> dict[str, Any]:
    """ScenarioOptions fields of the run's base and point (derived axes resolved)."""
    values = {**dict(run.base), **run.params}
    fields: dict[str, Any] = {"steps": run.steps}
    fx, fz = 50.0, 2.5
    for key, value in values.items():
        if key == "push_fx_N":
            fx = value
        elif key == "push_fz_N":
            fz = value
        elif key == "push_phase":
            fields["push_start_s"] = (run.push_step + value) * step_time_s
        elif key not in MODEL_AXES:
            fields[key] = value
    fields["push_force_N"] = (float(fx), float(fz))
    return fields


def run_options(run: RunSpec, step_time_s: float) -> tuple[Any, dict[str, Any]]:
    """Return the run's ScenarioOptions and its tuning (the controller's gains)."""
    from twistwalk.pipeline import ScenarioOptions

    opts0 = ScenarioOptions(**axis_options(run, step_time_s))
    nominal = nominal_tuning(opts0, run.design_push_force_N)
    nominal_view = {"mu1": nominal["mu1"], "mu2": nominal["mu2"], "N": nominal["N"],
                    "boundary_layer": PAPER_LAYER}  # fmt: skip
    options = replace(opts0, **controller(run.controller).overrides(nominal_view))
    tuning = _tuning(replace(options, push_force_N=tuple(run.design_push_force_N)))
    return options, tuning


def metrics_from_result(result: Any) -> dict[str, Any]:
    """Return the compared columns (:data:`METRIC_COLUMNS`) of a ScenarioResult.

    ``settling_max_s`` is the summary's ``tolerance_settling_max_s``: the longest
    tolerance settling over every joint and counted impact, ``None`` when some
    joint never settled (``unsettled_count`` of them) or no impact was counted.
    ``settling_into_layer_max_s`` is the longest time into the boundary layer
    (``None`` for a law without layer, or if one never entered it).
    ``torque_tv_max_Nm_per_s`` is the largest per-joint torque total variation
    per second (chattering).
    """
    s = result.summary
    settle = [v for lst in s["tolerance_settling_s"] for v in lst]
    layer = [v for lst in s["settling_into_layer_s"] for v in lst]
    peaks = s["torque_peaks_Nm"] or [None] * 6
    tv = s["torque_total_variation_Nm_per_s"]
    opts = result.options
    row: dict[str, Any] = {
        "fell": bool(s["fell"]), "fall_time_s": s["fall_time_s"], "fall_reason": s["fall_reason"],
        "fall_step": s["fall_step"], "steps_completed": s["steps_completed"],
        "steps_requested": s["steps_requested"],
        "all_settled_within_Td": bool(s["all_settled_within_Td"]),
        "settling_max_s": s["tolerance_settling_max_s"],
        "unsettled_count": sum(v is None for v in settle),
        "settling_into_layer_max_s": max(layer) if layer and None not in layer else None,
        "post_impact_error_max": s["post_impact_error_max"],
        **{f"torque_peak_{i}_Nm": p for i, p in enumerate(peaks, start=1)},
        "torque_tv_max_Nm_per_s": max(tv) if tv else None,
        "saturation_count": int(sum(s["saturation_counts"])),
        "zmp_bounded_count": s["zmp_bounded_count"],
        "min_zmp_margin_m": s["min_zmp_margin_m"],
        "projection_infeasible_count": s["projection_infeasible_count"],
        "scuff_count": s["scuff_count"],
        "max_stance_foot_slip_m": s["max_stance_foot_slip_m"],
        "max_stance_foot_rotation_rad": s["max_stance_foot_rotation_rad"],
        "law": opts.law, "contact_feasible": bool(opts.contact_feasible),
        "mu1": s["gains"]["mu1"], "mu2": s["gains"]["mu2"], "N": s["N"],
        "boundary_layer": opts.boundary_layer, "zmp_margin_m": opts.zmp_margin_m,
        "push_fx_N_applied": opts.push_force_N[0] if opts.push else 0.0,
        "push_start_s_applied": opts.push_start_s,
    }  # fmt: skip
    return {k: _plain(v) for k, v in row.items()}


def _plain(v: Any) -> Any:
    if isinstance(v, np.generic):
        return v.item()
    return v


def run_task(run: RunSpec) -> dict[str, Any]:
    """Run one scenario; return its row (``status`` "ok", or "error" with the message).

    Never raises for a failure of the run itself: the error is the row.
    """
    from twistwalk.pipeline import run_scenario

    t0 = time.perf_counter()
    row: dict[str, Any] = {"run_id": run.run_id, "index": run.index,
                           "controller": run.controller, "params": run.params}  # fmt: skip
    try:
        biped, reference = worker_state()
        options, tuning = run_options(run, reference.step_time_s)
        scaled = sim_biped(*model_scales(run))
        result = run_scenario(biped, reference, options, tuning=tuning, sim_biped=scaled,
                              authority=row_authority(options, tuning),
                              report_authority=False)  # fmt: skip
        row.update(status="ok", error=None, metrics=metrics_from_result(result))
    except Exception as exc:  # the error is the result of this run
        msg = " ".join(f"{type(exc).__name__}: {exc}".split())
        row.update(status="error", error=msg, metrics={},
                   traceback=traceback.format_exc(limit=8))  # fmt: skip
    row["wall_time_s"] = time.perf_counter() - t0
    row["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    return row


def run_chunk(runs: tuple[RunSpec, ...]) -> list[dict[str, Any]]:
    """Run several runs in turn (one Dask task); return their rows in the same order.

    A run that fails is that run's error row (:func:`run_task`, or the run
    function of the run's robot, :mod:`twistwalk.campaign.robots`); the other runs
    of the chunk are unaffected.
    """
    return [_run_function(run.robot)(run) for run in runs]


def _run_function(robot: str) -> Any:
    """Return the function that runs one run of ``robot`` (biped7: :func:`run_task`)."""
    if robot == DEFAULT_ROBOT:
        return run_task
    return backend(robot).run_task


def warm_worker(runs: tuple[RunSpec, ...]) -> dict[str, Any]:
    """Build this process's state for ``runs`` once: imports, robot, reference, tunings.

    ``runs``: one run per controller (and per simulated robot) of the spec. What is
    built is what the caches of this module keep, so a later run finds it; a run
    whose options are bad is skipped here (its own task reports the error).
    Returns ``{"worker": host:pid, "warm_s": seconds}``.
    """
    if runs and runs[0].robot != DEFAULT_ROBOT:  # a spec's runs share one robot
        return backend(runs[0].robot).warm_worker(runs)
    t0 = time.perf_counter()
    import twistwalk.pipeline  # noqa: F401  (the imports of a run)

    _, reference = worker_state()
    for run in runs:
        try:
            options, tuning = run_options(run, reference.step_time_s)
            sim_biped(*model_scales(run))
            row_authority(options, tuning)
        except Exception:  # noqa: S112  (reported by the run's own task)
            continue
    return {"worker": f"{socket.gethostname()}:{os.getpid()}", "warm_s": time.perf_counter() - t0}
