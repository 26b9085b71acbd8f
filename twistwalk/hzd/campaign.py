"""RABBIT's campaigns: pushed walks on the hybrid engine, through the campaign machinery.

``twistwalk campaign push-map --robot rabbit [--reference GAIT] --out DIR`` runs the
same store, Dask execution, resume and report as biped7's campaigns
(:mod:`twistwalk.campaign`); this module is RABBIT's backend
(:mod:`twistwalk.campaign.robots`): its kinds (:data:`PRESETS`), axes (:data:`AXES`),
controllers (:data:`CONTROLLERS`), and the function that runs one run
(:func:`run_task`) and returns its row (:func:`metric_columns`).

One run: the gait's post-impact orbit state with ``initial_error_rad`` on the four
joints (:func:`twistwalk.hzd.scenario.orbit_post_impact_state`), ``steps`` steps of the
rigid hybrid engine (:class:`~twistwalk.hzd.simulate.HybridEngine`) under the twisting
control of the virtual constraints, and a hip push of ``(push_fx_N, push_fz_N)`` for
``push_duration_s`` from ``push_phase`` of the gait's step time into step
``push_step + 1`` (``push_step`` counts from 0). The gains are tuned once for the spec's
design push (``design_push_force_N``, RABBIT's (50, 2.5) N): the campaign asks which
pushes a given controller survives. The settings are a
:class:`~twistwalk.hzd.scenario.RabbitScenario` (checked by it), without the Poincaré
map.

The row: the verdict (``walked`` / ``fell``, the step of the fall, numbered from 1,
and the engine's reason), the worst settling time of the four outputs after every
impact (step 1: after the start) against ``T^d``, the torque peak of each motor (named
from the robot description, :func:`twistwalk.robots.get_robot`), the largest friction
ratio ``|F_x / F_z|`` of the stance foot, the smallest normal force, and the gains.

A worker builds the robot, the outputs of each gait and the tuning of each
(controller, ``T^d``, r0) once; every run builds its own controller and engine (no
state is carried from one run to the next, so the rows do not depend on how the runs
are spread over the workers). Cost: about 1-1.5 s of one core per walked step today.
"""

from __future__ import annotations

import hashlib
import os
import socket
import time
import traceback
from dataclasses import dataclass, fields
from functools import lru_cache
from typing import Any

import numpy as np

from twistwalk.campaign.errors import SpecError

__all__ = [
    "AXES",
    "CONTROLLERS",
    "NOT_APPLICABLE",
    "PRESETS",
    "GAIT_NAME",
    "ROBOT",
    "RabbitController",
    "check_runs",
    "default_gait",
    "gait_digest",
    "metric_columns",
    "run_scenario",
    "run_task",
    "save_gait",
    "validate_spec",
    "walk_metrics",
    "warm_worker",
]

ROBOT = "rabbit"


@dataclass(frozen=True)
class RabbitController:
    """A controller of RABBIT's campaigns: the law, the gains' source, the projection."""

    name: str
    law: str
    gains: str
    projection: bool
    description: str

    def __post_init__(self) -> None:
        if self.law not in ("implicit", "boundary_layer", "twisting"):
            raise SpecError(f"controller {self.name!r}: law {self.law!r} is not RABBIT's")
        if self.gains not in ("rules", "certified"):
            raise SpecError(f"controller {self.name!r}: gains {self.gains!r}: rules or certified")


#: RABBIT's controllers by name (the law of ``simulate --robot rabbit`` is ``implicit``).
CONTROLLERS: dict[str, RabbitController] = {
    c.name: c
    for c in (
        RabbitController("implicit", "implicit", "rules", True,
                         "implicit twisting with the point-foot projection, the rules' gains"),
        RabbitController("implicit-certified", "implicit", "certified", True,
                         "implicit twisting with the projection, the certificate's gains"),
        RabbitController("boundary-layer", "boundary_layer", "rules", True,
                         "boundary-layer twisting (10) with the projection, the rules' gains"),
        RabbitController("implicit-free", "implicit", "rules", False,
                         "implicit twisting without the point-foot projection"),
    )
}  # fmt: skip

#: The axes of a RABBIT spec (their names and kinds are biped7's: ``spec.AXIS_KINDS``).
AXES: tuple[str, ...] = (
    "push", "push_fx_N", "push_fz_N", "push_phase", "push_start_s", "push_duration_s",
    "initial_error_rad", "settling_time_s", "r0",
)  # fmt: skip

_FORCES_N = [-150.0, -100.0, -50.0, 0.0, 50.0, 100.0, 150.0]
#: RABBIT's campaign kinds (TOML-shaped specs).
PRESETS: dict[str, dict[str, Any]] = {
    "push-map": {
        "name": "rabbit-push-map", "robot": ROBOT, "steps": 3, "push_step": 1,
        "controllers": ["implicit", "implicit-certified"],
        "description": "hip push F_x -150..150 N for 0.07 s x onset over step 2's phase, 3 steps "
                       "per run on the hybrid engine: 42 runs, about 3 min on 2 free cores",
        "grid": {"push_fx_N": _FORCES_N, "push_phase": [0.2, 0.5, 0.8]},
    },
    "smoke": {
        "name": "rabbit-smoke", "robot": ROBOT, "steps": 1, "push_step": 0,
        "controllers": ["implicit"],
        "description": "2 one-step runs for tests: no F_x, and 600 N that RABBIT cannot survive",
        "grid": {"push_fx_N": [0.0, 600.0], "push_phase": [0.3]},
    },
}  # fmt: skip

#: biped7's campaign kinds that do not apply to RABBIT, and why.
NOT_APPLICABLE: dict[str, str] = {
    "transfer": "it compares biped7's own time-stepping engine with MuJoCo over time steps and "
    "contact constants; RABBIT's campaigns run on its rigid hybrid model",
    "parasitic": "the delay, actuator lag and noise models are those of biped7's closed loop",
    "push-map-mujoco": "RABBIT's campaigns run on its hybrid engine only",
    "model-uncertainty": "the scaled-URDF robot is biped7's model",
    "friction": "the ground friction axis is biped7's simulator's",
    "initial-error": "not ported (give initial_error_rad as an axis of a RABBIT spec file)",
}


#: The file of a campaign directory that keeps the gait its runs walk.
GAIT_NAME = "gait.npz"


def default_gait() -> Any:
    """Design RABBIT's default HZD gait (:class:`~twistwalk.hzd.gait.HzdProblem`; about 40 s)."""
    from twistwalk.hzd.design import design_gait

    return design_gait()


def save_gait(gait: Any, path: str | os.PathLike) -> None:
    """Write ``gait`` to ``path`` through a temporary file and ``os.replace`` (never half)."""
    import tempfile
    from pathlib import Path

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=".npz", dir=path.parent)
    os.close(fd)
    try:
        gait.save(tmp)
        os.chmod(tmp, 0o644)  # mkstemp makes it private; the gait is an ordinary output
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def metric_columns() -> tuple[str, ...]:
    """Return the compared columns of a RABBIT row, in CSV order."""
    from twistwalk.robots import get_robot

    peaks = tuple(f"torque_peak_{j}_Nm" for j in get_robot(ROBOT).actuated)
    return (
        "verdict", "fell", "fall_step", "fall_time_s", "fall_reason", "steps_completed",
        "steps_requested", "all_settled_within_Td", "settling_max_s", "settling_target_s",
        "unsettled_count", *peaks, "torque_peak_max_Nm", "friction_ratio_max",
        "normal_force_min_N", "projection_active_fraction", "projection_infeasible_count",
        "law", "gains", "mu1", "mu2", "N", "push_fx_N_applied", "push_fz_N_applied",
        "push_start_s_applied",
    )  # fmt: skip


def gait_digest(gait: Any) -> str | None:
    """SHA-256 (hex, 16 digits) of every field of an HzdGait (None for no gait)."""
    if gait is None:
        return None
    h = hashlib.sha256()
    for f in fields(gait):
        h.update(f.name.encode())
        h.update(np.ascontiguousarray(getattr(gait, f.name), dtype=float).tobytes())
    return h.hexdigest()[:16]


def validate_spec(spec: Any) -> None:
    """Check a RABBIT spec's axes, controllers and gait; raise SpecError naming the field."""
    names = [*spec.axis_names, *(k for k, _ in spec.base)]
    stray = sorted(set(names) - set(AXES))
    if stray:
        raise SpecError(f"spec {spec.name!r}: {', '.join(stray)} is not an axis of robot "
                        f"{ROBOT!r} (its axes: {', '.join(AXES)})")  # fmt: skip
    unknown = [c for c in spec.controllers if c not in CONTROLLERS]
    if unknown:
        raise SpecError(f"spec {spec.name!r}: controller {unknown[0]!r} is not one of robot "
                        f"{ROBOT!r} (its controllers: {', '.join(CONTROLLERS)})")  # fmt: skip
    if spec.gait is not None:
        from twistwalk.hzd.design import HzdGait

        if not isinstance(spec.gait, HzdGait):
            raise SpecError(f"spec {spec.name!r}: the gait must be an HzdGait")


def run_scenario(run: Any) -> Any:
    """Return the run's :class:`~twistwalk.hzd.scenario.RabbitScenario` (checked by it).

    Raises
    ------
    SpecError
        The run has no gait (``push_phase`` needs its step time; every run walks it).
    ParameterError
        A value is out of range (from RabbitScenario or HipPush).
    """
    from twistwalk.hzd.scenario import RabbitScenario

    if run.gait is None:
        raise SpecError(
            "a RABBIT campaign needs its gait: give --reference GAIT (an HZD gait of "
            "'optimize --robot rabbit'), or none to design the default one"
        )
    ctl = CONTROLLERS[run.controller]
    fx, fz = RabbitScenario().push_force_n
    out: dict[str, Any] = {"steps": run.steps, "gains": ctl.gains, "law": ctl.law,
                           "projection": ctl.projection, "poincare_steps": ()}  # fmt: skip
    for key, value in {**dict(run.base), **run.params}.items():
        if key == "push_fx_N":
            fx = value
        elif key == "push_fz_N":
            fz = value
        elif key == "push_phase":
            out["push_start_s"] = (run.push_step + value) * float(run.gait.step_time_s)
        else:
            out[key] = value
    out["push_force_n"] = (float(fx), float(fz))
    return RabbitScenario(**out)


def check_runs(runs: list[Any]) -> None:
    """Build every run's scenario (in the main process) so that bad values fail before any run."""
    from twistwalk.errors import ParameterError

    for run in runs:
        try:
            run_scenario(run)
        except (ParameterError, TypeError) as exc:
            raise SpecError(f"run {run.index} ({run.params}): {exc}") from None


# --------------------------------------------------------------------------- a worker's state
_GAITS: dict[str, Any] = {}


def _register(gait: Any) -> str:
    digest = gait_digest(gait)
    if digest not in _GAITS:
        if len(_GAITS) >= 8:
            _GAITS.clear()
            _constraints.cache_clear()
            _tuning.cache_clear()
        _GAITS[digest] = gait
    return digest


@lru_cache(maxsize=1)
def _robot() -> tuple[Any, Any]:
    """``(RabbitModel, StanceModel)``, built once per process."""
    from twistwalk.hzd.model import RabbitModel
    from twistwalk.hzd.stance import StanceModel

    model = RabbitModel()
    return model, StanceModel(model)


@lru_cache(maxsize=8)
def _constraints(digest: str) -> Any:
    from twistwalk.hzd.outputs import VirtualConstraints

    return VirtualConstraints.of(_GAITS[digest])


@lru_cache(maxsize=64)
def _tuning(digest: str, gains: str, settling_time_s: float, r0: float,
            design_force_n: tuple[float, float]) -> tuple[Any, float, float]:  # fmt: skip
    """``(RabbitTuning, mu1, mu2)`` for the design push (the rules', or the certificate's)."""
    from twistwalk.hzd.scenario import tune_closed_loop

    _, stance = _robot()
    return tune_closed_loop(stance, _constraints(digest), gains, settling_time_s, r0,
                            design_force_n, certificate=False)  # fmt: skip


def _walk(run: Any, sc: Any) -> tuple[Any, Any, float, float]:
    """Walk the run: ``(WalkResult, tuning, mu1, mu2)`` (a new controller and engine)."""
    from twistwalk.hzd.scenario import build_closed_loop, scenario_push, start_state

    model, stance = _robot()
    digest = _register(run.gait)
    design = tuple(float(f) for f in run.design_push_force_N)
    tuned = _tuning(digest, sc.gains, sc.settling_time_s, sc.r0, design)
    engine, tuning, mu1, mu2 = build_closed_loop(run.gait, sc, model, stance=stance,
                                                 constraints=_constraints(digest),
                                                 tuning=tuned)  # fmt: skip
    walk = engine.run(start_state(engine, run.gait, sc), sc.steps, scenario_push(sc))
    return walk, tuning, mu1, mu2


# --------------------------------------------------------------------------- the row
def _leg_order() -> tuple[np.ndarray, tuple[str, ...]]:
    """Return the swap of the actuated rows on the other leg's steps, and the motors."""
    from twistwalk.robots import get_robot

    robot = get_robot(ROBOT)
    act = [i for i, c in enumerate(robot.stance_coordinates) if c not in robot.unactuated_stance]
    return robot.relabel_matrix[np.ix_(act, act)], robot.actuated


def walk_metrics(walk: Any, sc: Any, tuning: Any, mu1: float, mu2: float) -> dict[str, Any]:
    """Return the row's columns (:func:`metric_columns`) of a walk under scenario ``sc``.

    Step ``k`` (from 0) stands on the left leg for even ``k`` (the stance model's
    relabelling at each impact), so the odd steps' torques are relabelled to the motors.
    """
    from twistwalk.hzd.metrics import walk_settling

    settling = walk_settling(walk, sc.settling_time_s, sc.tol_y_rad, sc.tol_dy_rad_s)
    done = [s for s, log in zip(settling, walk.steps, strict=True) if log.touchdown]
    times = [float(t) for s in done for t in s.settling_time_s]
    unsettled = int(sum(np.isnan(t) for t in times))
    walked = not walk.fell and walk.completed_steps == sc.steps
    logs = [s for s in walk.steps if len(s.t_s)]
    F = np.vstack([s.reaction_n for s in logs])
    loaded = F[:, 1] > 1.0
    swap, motors = _leg_order()
    peaks = np.zeros(len(motors))
    for k, log in enumerate(walk.steps):
        if len(log.t_s):
            u = np.max(np.abs(log.torque_n_m), axis=0)
            peaks = np.maximum(peaks, swap @ u if k % 2 else u)
    status = np.concatenate([s.projection_status for s in logs])
    return {
        "verdict": "walked" if walked else "fell", "fell": bool(walk.fell),
        "fall_step": len(walk.steps) if walk.fell else None,
        "fall_time_s": float(walk.steps[-1].end_s) if walk.fell else None,
        "fall_reason": walk.fall_reason or None, "steps_completed": int(walk.completed_steps),
        "steps_requested": int(sc.steps),
        "all_settled_within_Td": bool(walked and all(s.within_target for s in done)),
        "settling_max_s": None if unsettled or not times else max(times),
        "settling_target_s": float(sc.settling_time_s), "unsettled_count": unsettled,
        **{f"torque_peak_{m}_Nm": float(p) for m, p in zip(motors, peaks, strict=True)},
        "torque_peak_max_Nm": float(peaks.max()),
        "friction_ratio_max": float(np.max(np.abs(F[loaded, 0] / F[loaded, 1]))) if loaded.any()
        else None,
        "normal_force_min_N": float(F[:, 1].min()),
        "projection_active_fraction": float(np.mean(status != 0)),
        "projection_infeasible_count": int(np.sum(status == 2)),
        "law": sc.law, "gains": sc.gains, "mu1": mu1, "mu2": mu2, "N": float(tuning.N),
        "push_fx_N_applied": float(sc.push_force_n[0]) if sc.push else 0.0,
        "push_fz_N_applied": float(sc.push_force_n[1]) if sc.push else 0.0,
        "push_start_s_applied": float(sc.push_start_s) if sc.push else None,
    }  # fmt: skip


def run_task(run: Any) -> dict[str, Any]:
    """Run one RABBIT run; return its row (``status`` "ok", or "error" with the message).

    Never raises for a failure of the run itself: the error is the row.
    """
    t0 = time.perf_counter()
    row: dict[str, Any] = {"run_id": run.run_id, "index": run.index,
                           "controller": run.controller, "params": run.params}  # fmt: skip
    try:
        sc = run_scenario(run)
        walk, tuning, mu1, mu2 = _walk(run, sc)
        row.update(status="ok", error=None, metrics=walk_metrics(walk, sc, tuning, mu1, mu2))
    except Exception as exc:  # the error is the result of this run
        msg = " ".join(f"{type(exc).__name__}: {exc}".split())
        row.update(status="error", error=msg, metrics={},
                   traceback=traceback.format_exc(limit=8))  # fmt: skip
    row["wall_time_s"] = time.perf_counter() - t0
    row["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    return row


def warm_worker(runs: tuple[Any, ...]) -> dict[str, Any]:
    """Build this process's state for ``runs`` once: the robot, the outputs, the tunings."""
    t0 = time.perf_counter()
    _robot()
    for run in runs:
        try:
            sc = run_scenario(run)
            design = tuple(float(f) for f in run.design_push_force_N)
            _tuning(_register(run.gait), sc.gains, sc.settling_time_s, sc.r0, design)
        except Exception:  # noqa: S112  (reported by the run's own task)
            continue
    return {"worker": f"{socket.gethostname()}:{os.getpid()}", "warm_s": time.perf_counter() - t0}
