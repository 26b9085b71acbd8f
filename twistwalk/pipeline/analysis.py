"""The analysis of a walking run: one :class:`StepReport` per step, and the run's findings.

Every function here is a pure function of a :class:`~twistwalk.pipeline.records.RunRecord`
(and the scenario's numbers); the definitions (impact, tolerance settling,
settling into the layer, stance-foot slip and rotation, ZMP margin, torque
variation, post-impact error) are those of :mod:`twistwalk.pipeline`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from twistwalk.control.metrics import (
    layer_left,
    tolerance_settling_times,
    torque_total_variation_per_s,
)
from twistwalk.errors import ParameterError
from twistwalk.model.biped import ROBOT
from twistwalk.model.conventions import SIDES, STANCE_JOINTS
from twistwalk.model.feet import foot_pitch_rad

if TYPE_CHECKING:
    from twistwalk.pipeline.records import RunRecord

__all__ = [
    "DEFAULT_TOL_Q_RAD",
    "DEFAULT_TOL_V_RAD_S",
    "MAX_ROTATION_RAD",
    "MAX_SLIP_M",
    "StepReport",
    "fall_step",
    "first_saturation",
    "layer_left_per_step",
    "min_zmp_margin_m",
    "projection_counts",
    "scuff_count",
    "settling_failures",
    "settling_into_layer_times",
    "stance_foot_problems",
    "stance_zmp_margin_m",
    "step_lengths_m",
    "step_reports",
    "tolerance_settling_per_step",
    "torque_variation_per_s",
]

#: Tolerances of the per-step checks of the report.
MAX_SLIP_M = 1e-3
MAX_ROTATION_RAD = 0.01

#: Default tolerances of the tolerance settling (|e1_i| rad, |e2_i| rad/s).
DEFAULT_TOL_Q_RAD = 1e-3
DEFAULT_TOL_V_RAD_S = 1e-2


@dataclass(frozen=True)
class StepReport:
    """The findings of one step (single-support phase k, 0-based; module docstring).

    Attributes
    ----------
    index : int
        k: the phase from impact k (or t = 0) to impact k + 1.
    stance : {'left', 'right'}
        The stance leg of the step.
    start_s : float
        Start of the step (its impact's time, 0 for step 0).
    end_s, duration_s : float or None
        End and length of the step; ``None`` if no impact ended it.
    ended_by_impact : bool
        Whether the next impact was detected.
    stance_foot_slip_m, stance_foot_rotation_rad : float or None
        Largest horizontal heel displacement and largest |pitch| of the stance
        foot after the landing; ``None`` if the step has no such state.
    post_impact_error : float or None
        ``max_i |(e1_i, e2_i)|`` at the first state after the landing (steps >= 1).
    tolerance_settling_s : tuple of (float or None)
        Per joint, the time from the step's start (its impact, or t = 0 for
        step 0) until ``|e1_i| <= tol_q_rad`` and ``|e2_i| <= tol_v_rad_s`` for
        good (until the step ends); ``None``: never within tolerance for good.
    settled_within_Td : tuple of bool
        Whether each joint's tolerance settling is shorter than T^d.
    settling_into_layer_s : tuple of (float or None) or None
        Per joint, the time into the boundary layer (``settling_into_layer_times``;
        steps >= 1). Reported beside the tolerance settling, never in its place.
    layer_left : tuple of bool or None
        Per joint, whether a sample of the step (outside the impact phase) lay
        outside the boundary layer; ``None`` for a law without a layer.
    tol_q_rad, tol_v_rad_s : float
        The tolerances of ``tolerance_settling_s``.
    min_zmp_margin_m : float or None
        Smallest stance-foot ZMP margin of the step (:func:`stance_zmp_margin_m`).
    torque_peak_Nm : tuple of float
        Largest |torque| per stance joint over the step.
    saturation_counts : tuple of int
        Saturated calls per stance joint.
    zmp_bounded_count : int
        Calls in which the ZMP-aware bound changed the command.
    """

    index: int
    stance: str
    start_s: float
    end_s: float | None
    duration_s: float | None
    ended_by_impact: bool
    stance_foot_slip_m: float | None
    stance_foot_rotation_rad: float | None
    post_impact_error: float | None
    tolerance_settling_s: tuple[float | None, ...]
    settled_within_Td: tuple[bool, ...]
    settling_into_layer_s: tuple[float | None, ...] | None
    layer_left: tuple[bool, ...] | None
    tol_q_rad: float
    tol_v_rad_s: float
    min_zmp_margin_m: float | None
    torque_peak_Nm: tuple[float, ...]
    saturation_counts: tuple[int, ...]
    zmp_bounded_count: int

    def __post_init__(self) -> None:
        if self.index < 0:
            raise ParameterError(f"index={self.index!r} must be >= 0")
        if self.stance not in SIDES:
            raise ParameterError(f"stance={self.stance!r} must be 'left' or 'right'")
        n = len(self.tolerance_settling_s)
        if len(self.settled_within_Td) != n:
            raise ParameterError(
                "tolerance_settling_s and settled_within_Td must be of equal length"
            )
        for name in ("settling_into_layer_s", "layer_left"):
            value = getattr(self, name)
            if value is not None and len(value) != n:
                raise ParameterError(f"{name} must be None or of length {n}")
        for name in ("tol_q_rad", "tol_v_rad_s"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ParameterError(f"{name}={value!r} must be a finite number > 0")
        if self.ended_by_impact != (self.end_s is not None):
            raise ParameterError("end_s must be given exactly when the step ended by an impact")

    def to_dict(self) -> dict[str, Any]:
        """Return the JSON-ready entry of ``summary.json``'s ``steps`` list."""
        return {
            "index": self.index,
            "step": self.index + 1,
            "stance": self.stance,
            "start_s": self.start_s,
            "end_s": self.end_s,
            "duration_s": self.duration_s,
            "ended_by_impact": self.ended_by_impact,
            "stance_foot_slip_m": self.stance_foot_slip_m,
            "stance_foot_rotation_rad": self.stance_foot_rotation_rad,
            "post_impact_error": self.post_impact_error,
            "tolerance_settling_s": list(self.tolerance_settling_s),
            "settled_within_Td": list(self.settled_within_Td),
            "settling_into_layer_s": _list_or_none(self.settling_into_layer_s),
            "layer_left": _list_or_none(self.layer_left),
            "tol_q_rad": self.tol_q_rad,
            "tol_v_rad_s": self.tol_v_rad_s,
            "min_zmp_margin_m": self.min_zmp_margin_m,
            "torque_peak_Nm": list(self.torque_peak_Nm),
            "saturation_counts": list(self.saturation_counts),
            "zmp_bounded_count": self.zmp_bounded_count,
        }


def _list_or_none(values: tuple[Any, ...] | None) -> list[Any] | None:
    return None if values is None else list(values)


def settling_into_layer_times(
    time_s: np.ndarray,
    e1: np.ndarray,
    e2: np.ndarray,
    epsilon: np.ndarray,
    start_s: float,
    end_s: float,
) -> list[float | None]:
    """Per-joint time into the layer Ω_ε over the window [start_s, end_s) (module docstring).

    Returns, for each joint, the time from ``start_s`` of the first sample from
    which the error stays inside its layer up to the last sample of the window,
    or ``None`` if that last sample is outside. This is *not* the settling of
    the report (:func:`tolerance_settling_per_step`): a layer larger than the
    errors is entered at the first sample.
    """
    sel = (time_s >= start_s - 1e-12) & (time_s < end_s - 1e-12)
    t = time_s[sel]
    out: list[float | None] = []
    if t.size == 0:
        return [None] * e1.shape[1]
    inside = 0.5 * (e1[sel] ** 2 + e2[sel] ** 2) <= np.asarray(epsilon)[None, :]
    for i in range(e1.shape[1]):
        col = inside[:, i]
        if not col[-1]:
            out.append(None)
            continue
        outside = np.flatnonzero(~col)
        first = 0 if outside.size == 0 else outside[-1] + 1
        out.append(float(t[first] - start_s))
    return out


def tolerance_settling_per_step(
    run: RunRecord, tol_q_rad: float, tol_v_rad_s: float
) -> list[list[float | None]]:
    """Tolerance settling of every step (rows: step 0 from t = 0, then each impact).

    :func:`twistwalk.control.metrics.tolerance_settling_times` over the record
    with its impact phase (which counts as not settled); ``None`` where a joint
    is not within tolerance at the step's last sample. Empty for an empty record.
    """
    if not run.calls:
        return []
    res = tolerance_settling_times(
        run.time_s, run.e1, run.e2, _impacts_after_start(run), tol_q_rad, tol_v_rad_s,
        impact_phase=np.asarray(run.impact_phase, dtype=bool), first_segment=True,
    )  # fmt: skip
    return res.per_step_lists()


def layer_left_per_step(run: RunRecord) -> np.ndarray:
    """Per step and joint, whether a sample outside the impact phase left the layer.

    :func:`twistwalk.control.metrics.layer_left` with ``eps = run.epsilon``;
    shape (steps, 6) with the rows of :func:`tolerance_settling_per_step`.
    """
    if not run.calls:
        return np.zeros((0, 6), dtype=bool)
    return layer_left(
        run.time_s, run.e1, run.e2, _impacts_after_start(run), run.epsilon,
        impact_phase=np.asarray(run.impact_phase, dtype=bool), first_segment=True,
    )  # fmt: skip


def _impacts_after_start(run: RunRecord) -> np.ndarray:
    imp = np.asarray(run.impact_times_s, dtype=float)
    if imp.size and imp[0] <= run.time_s[0]:
        raise ParameterError(
            f"impact_times_s[0]={imp[0]:.6g} is not after the record's first call "
            f"(time_s[0]={run.time_s[0]:.6g}); step 0 would be empty"
        )
    return imp


def stance_zmp_margin_m(run: RunRecord) -> np.ndarray:
    """Per call, the ZMP margin (m) of the stance foot from the simulated contact impulses.

    The centre of pressure of the stance foot is
    ``x_cop = (λ_h x_h + λ_t x_t) / (λ_h + λ_t)`` with ``λ_h, λ_t >= 0`` the
    normal impulses of its heel and toe corners over the call's time step and
    ``x_h, x_t`` their horizontal positions; the margin is
    ``min(x_cop - x_h, x_t - x_cop)``. It is 0 when only one corner carries
    load (the centre of pressure sits on the sole's edge) and when neither does
    (the foot carries nothing). The landings are left out (``NaN``): the calls
    of the impact phase, and the last call before each impact, whose time step
    holds the landing foot's first impulse (the simulator's impulse of call n
    acts from ``t_n`` to ``t_{n+1}``).
    """
    out = np.full(run.calls, np.nan)
    keep = ~np.asarray(run.impact_phase, dtype=bool)
    before = np.searchsorted(run.time_s, np.asarray(run.impact_times_s) - 1e-12, side="left") - 1
    keep[before[before >= 0]] = False
    for side_code, side in enumerate(SIDES):
        heel = ROBOT.contact_frames.index(ROBOT.leg(side).heel)
        toe = ROBOT.contact_frames.index(ROBOT.leg(side).toe)
        rows = np.flatnonzero((np.asarray(run.stance) == side_code) & keep)
        lam_h = np.maximum(run.contact_impulse_Ns[rows, heel, 0], 0.0)
        lam_t = np.maximum(run.contact_impulse_Ns[rows, toe, 0], 0.0)
        x_h = run.corner_position_m[rows, heel, 0]
        x_t = run.corner_position_m[rows, toe, 0]
        total = lam_h + lam_t
        loaded = (lam_h > 0.0) & (lam_t > 0.0)
        cop = np.where(loaded, (lam_h * x_h + lam_t * x_t) / np.where(loaded, total, 1.0), x_h)
        out[rows] = np.where(loaded, np.minimum(cop - x_h, x_t - cop), 0.0)
    return out


def min_zmp_margin_m(run: RunRecord, rows: np.ndarray | None = None) -> float | None:
    """Smallest :func:`stance_zmp_margin_m` over the calls (or the given rows); None if none."""
    margin = stance_zmp_margin_m(run)
    if rows is not None:
        margin = margin[rows]
    margin = margin[np.isfinite(margin)]
    return float(np.min(margin)) if margin.size else None


def torque_variation_per_s(run: RunRecord) -> list[float] | None:
    """Total variation per second of each stance joint's torque (chattering), N m/s.

    :func:`twistwalk.control.metrics.torque_total_variation_per_s` of
    ``torque_stance_Nm`` over each run of calls with the same stance leg,
    summed and divided by the record's duration: the jump at a stance swap
    (where the stance coordinates are relabelled) is left out. ``None`` for
    fewer than 2 calls.
    """
    t = run.time_s
    if t.size < 2:
        return None
    cut = np.flatnonzero(np.diff(np.asarray(run.stance)) != 0) + 1
    total = np.zeros(run.torque_stance_Nm.shape[1])
    for rows in np.split(np.arange(t.size), cut):
        if rows.size >= 2:
            tv = torque_total_variation_per_s(t[rows], run.torque_stance_Nm[rows])
            total += tv * (t[rows[-1]] - t[rows[0]])
    return [float(x) for x in total / (t[-1] - t[0])]


def projection_counts(run: RunRecord) -> dict[str, int | None]:
    """Count the calls whose contact-feasible projection was INFEASIBLE / SOLVER_FAILED.

    From ``run.projection_status`` (:class:`~twistwalk.control.feasible.ProjectionStatus`
    values, -1 when the projection is off). ``None`` values when the record has
    no such array.
    """
    from twistwalk.control.feasible import ProjectionStatus

    # Transitional: RunRecord gains projection_status with the ctl branch (issue 12);
    # until both are merged a record without it reports null, never a made-up 0.
    status = getattr(run, "projection_status", None)
    if status is None:
        return {"infeasible": None, "solver_failed": None}
    status = np.asarray(status)
    return {
        "infeasible": int(np.count_nonzero(status == int(ProjectionStatus.INFEASIBLE))),
        "solver_failed": int(np.count_nonzero(status == int(ProjectionStatus.SOLVER_FAILED))),
    }


def scuff_count(run: RunRecord) -> int | None:
    """Count the scuffs: swing-foot touches not taken as a landing (None: unrecorded).

    A scuff lasting several control calls counts once (the rising edges of the
    per-call ``scuff`` flag).
    """
    scuff = getattr(run, "scuff", None)
    if scuff is None:
        return None
    flags = np.asarray(scuff, dtype=bool)
    return int(np.count_nonzero(flags[1:] & ~flags[:-1]) + (flags.size > 0 and flags[0]))


def _corner(run: RunRecord, side: str, corner: str) -> np.ndarray:
    """Positions (n, 2) of the ``corner`` (``"heel"`` or ``"toe"``) of the ``side`` foot.

    The corner's frame is the model's robot's (:data:`twistwalk.model.biped.ROBOT`).
    """
    frame = getattr(ROBOT.leg(side), corner)
    return run.corner_position_m[:, ROBOT.contact_frames.index(frame)]


def _stance_foot_motion(
    run: RunRecord, stance: str, rows: np.ndarray
) -> tuple[float | None, float | None]:
    """(slip m, rotation rad) of the stance foot over the given rows (None if none)."""
    if not rows.size:
        return None, None
    heel = _corner(run, stance, "heel")
    slip = float(np.max(np.abs(heel[rows, 0] - heel[rows[0], 0])))
    pitch = foot_pitch_rad(heel, _corner(run, stance, "toe"))
    return slip, float(np.max(np.abs(pitch[rows])))


@dataclass(frozen=True)
class _RunSettling:
    """Per-step settling rows and settings shared by the step reports (private)."""

    tolerance: list[list[float | None]]
    layer_left: np.ndarray | None
    tol_q_rad: float
    tol_v_rad_s: float
    settling_time_s: float


def _step_report(
    run: RunRecord, k: int, start_s: float, end_s: float, complete: bool, rs: _RunSettling
) -> StepReport | None:
    """Report of step k over [start_s, end_s); ``None`` if no call fell in it."""
    t = run.time_s
    sel = (t >= start_s - 1e-12) & (t < end_s - 1e-12)
    if not sel.any():
        return None
    stance = "left" if run.stance[sel][0] == 0 else "right"
    rows = np.flatnonzero(sel & ~run.impact_phase)
    slip, rot = _stance_foot_motion(run, stance, rows)
    post = None
    if k >= 1 and rows.size:
        j = rows[0]
        post = float(np.max(np.hypot(run.e1[j], run.e2[j])))
    into = None
    if k >= 1:
        into = tuple(settling_into_layer_times(t, run.e1, run.e2, run.epsilon, start_s, end_s))
    tol = tuple(rs.tolerance[k])
    tau = run.torque_stance_Nm[sel]
    return StepReport(
        index=k,
        stance=stance,
        start_s=start_s,
        end_s=end_s if complete else None,
        duration_s=(end_s - start_s) if complete else None,
        ended_by_impact=complete,
        stance_foot_slip_m=slip,
        stance_foot_rotation_rad=rot,
        post_impact_error=post,
        tolerance_settling_s=tol,
        settled_within_Td=tuple(s is not None and s < rs.settling_time_s for s in tol),
        settling_into_layer_s=None if rs.layer_left is None else into,  # no layer: no time into it
        layer_left=None if rs.layer_left is None else tuple(bool(x) for x in rs.layer_left[k]),
        tol_q_rad=rs.tol_q_rad,
        tol_v_rad_s=rs.tol_v_rad_s,
        min_zmp_margin_m=min_zmp_margin_m(run, np.flatnonzero(sel)),
        torque_peak_Nm=tuple(float(x) for x in np.max(np.abs(tau), axis=0)),
        saturation_counts=tuple(int(x) for x in run.saturated[sel].sum(axis=0)),
        zmp_bounded_count=int(run.zmp_bounded[sel].sum()),
    )


def step_reports(
    run: RunRecord,
    dt_s: float,
    settling_time_s: float,
    tol_q_rad: float = DEFAULT_TOL_Q_RAD,
    tol_v_rad_s: float = DEFAULT_TOL_V_RAD_S,
    has_layer: bool = True,
) -> tuple[StepReport, ...]:
    """One :class:`StepReport` per step: from t = 0 and from every impact to the next one.

    The last phase runs to the end of the record (one time step ``dt_s`` past
    its last call); ``settling_time_s`` is T^d; ``tol_q_rad``, ``tol_v_rad_s``
    the tolerances of the tolerance settling; ``has_layer`` False for a law
    without a boundary layer (``layer_left`` is then ``None``).
    """
    t = run.time_s
    impacts = [float(x) for x in run.impact_times_s]
    end = float(t[-1]) + dt_s if t.size else 0.0
    bounds = [0.0, *impacts, end]
    rs = _RunSettling(
        tolerance=tolerance_settling_per_step(run, tol_q_rad, tol_v_rad_s),
        layer_left=layer_left_per_step(run) if has_layer else None,
        tol_q_rad=float(tol_q_rad),
        tol_v_rad_s=float(tol_v_rad_s),
        settling_time_s=float(settling_time_s),
    )
    steps = []
    for k in range(len(bounds) - 1):
        complete = k + 1 < len(bounds) - 1  # ended by an impact
        step = _step_report(run, k, bounds[k], bounds[k + 1], complete, rs)
        if step is not None:
            steps.append(step)
    return tuple(steps)


def step_lengths_m(run: RunRecord, steps: tuple[StepReport, ...]) -> list[float]:
    """Horizontal distance between successive stance heels at their impacts (m)."""
    t = run.time_s
    lengths = []
    for prev, cur in zip(steps[:-1], steps[1:], strict=True):
        i0 = np.flatnonzero(t >= prev.start_s - 1e-12)[0]
        i1 = np.flatnonzero(t >= cur.start_s - 1e-12)[0]
        x0 = _corner(run, prev.stance, "heel")[i0, 0]
        x1 = _corner(run, cur.stance, "heel")[i1 + 1 if i1 + 1 < len(t) else i1, 0]
        lengths.append(float(x1 - x0))
    return lengths


def settling_failures(counted: tuple[StepReport, ...], td: float) -> list[dict[str, Any]]:
    """Every (impact, joint) of the counted steps not within tolerance for good before T^d."""
    failures = []
    for s in counted:
        into = s.settling_into_layer_s or (None,) * len(s.tolerance_settling_s)
        for i, (v, ok) in enumerate(zip(s.tolerance_settling_s, s.settled_within_Td, strict=True)):
            if not ok:
                failures.append({
                    "impact": s.index, "joint": i + 1, "joint_name": STANCE_JOINTS[i],
                    "tolerance_settling_s": v,
                    "excess_s": None if v is None else v - td,
                    "settling_into_layer_s": into[i],
                })  # fmt: skip
    return failures


def stance_foot_problems(steps: tuple[StepReport, ...]) -> list[dict[str, Any]]:
    """Return the steps whose stance foot slipped or rotated too much.

    Too much: a slip >= :data:`MAX_SLIP_M` or a rotation >= :data:`MAX_ROTATION_RAD`.
    """
    return [
        {"step": s.index + 1, "slip_m": s.stance_foot_slip_m,
         "rotation_rad": s.stance_foot_rotation_rad}
        for s in steps
        if (s.stance_foot_slip_m or 0) >= MAX_SLIP_M
        or (s.stance_foot_rotation_rad or 0) >= MAX_ROTATION_RAD
    ]  # fmt: skip


def first_saturation(run: RunRecord) -> dict[str, Any] | None:
    """Time, joint and step of the first saturated torque (``None`` if none saturated)."""
    if not run.saturated.any():
        return None
    i, j = np.argwhere(run.saturated)[0]
    return {
        "time_s": float(run.time_s[i]),
        "joint": int(j) + 1,
        "joint_name": STANCE_JOINTS[j],
        "step": int(run.step_index[i]) + 1,
    }


def fall_step(impact_times_s: np.ndarray, fall_time_s: float) -> int:
    """Step (numbered from 1, like every step number) in which a fall at ``fall_time_s`` happened.

    Step 1 runs from the start to the first impact; impact k starts step k + 1.
    """
    return int(np.searchsorted(np.asarray(impact_times_s), fall_time_s, side="right")) + 1
