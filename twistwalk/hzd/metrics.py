"""Settling of the outputs after every impact, measured so that it can fail.

Per step and output: the settling time is the time from the impact (the step's start)
to the first control sample after which ``|y_i| <= tol_y`` and ``|dy_i| <= tol_dy`` hold at
every later sample of the step; ``nan`` if the last sample violates them (the output never
settled in that step). A step settles within ``T^d`` when every output does. The samples
are the controller's (every control period), so the time is resolved to one period.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from twistwalk.control._checks import positive
from twistwalk.hzd.simulate import StepLog, WalkResult


@dataclass(frozen=True)
class StepSettling:
    """Settling of one step.

    Attributes
    ----------
    index : int
        Step number (0 first).
    start_s, duration_s : float
        Start (impact) time and duration of the step.
    settling_time_s : numpy.ndarray
        Per output (4), nan where it never settled.
    max_abs_y_rad : numpy.ndarray
        ``max |y_i|`` over the step.
    final_abs_y_rad : numpy.ndarray
        ``|y_i|`` at the last sample before the touchdown.
    within_target : bool
        Every output settled within ``T^d``.
    """

    index: int
    start_s: float
    duration_s: float
    settling_time_s: np.ndarray
    max_abs_y_rad: np.ndarray
    final_abs_y_rad: np.ndarray
    within_target: bool

    def as_dict(self) -> dict:
        """JSON-ready (nan becomes None)."""
        return {
            "step": self.index,
            "start_s": self.start_s,
            "duration_s": self.duration_s,
            "settling_time_s": [None if np.isnan(t) else float(t) for t in self.settling_time_s],
            "max_abs_y_rad": [float(v) for v in self.max_abs_y_rad],
            "final_abs_y_rad": [float(v) for v in self.final_abs_y_rad],
            "within_target": self.within_target,
        }


def step_settling(
    log: StepLog, index: int, settling_time_s: float, tol_y: float = 1e-3, tol_dy: float = 1e-2
) -> StepSettling:
    """Measure one step (see the module docstring)."""
    positive("settling_time_s", settling_time_s)
    positive("tol_y", tol_y)
    positive("tol_dy", tol_dy)
    ok = (np.abs(log.y_rad) <= tol_y) & (np.abs(log.dy_rad_s) <= tol_dy)
    times = np.full(4, np.nan)
    for i in range(4):
        bad = np.flatnonzero(~ok[:, i])
        if bad.size == 0:
            times[i] = 0.0
        elif bad[-1] + 1 < ok.shape[0]:
            times[i] = float(log.t_s[bad[-1] + 1] - log.start_s)
    complete = log.touchdown and ok.shape[0] > 0
    within = bool(complete and np.all(times <= settling_time_s + 1e-12))
    empty = np.full(4, np.nan)
    return StepSettling(
        index=int(index),
        start_s=float(log.start_s),
        duration_s=float(log.duration_s),
        settling_time_s=times,
        max_abs_y_rad=np.max(np.abs(log.y_rad), axis=0) if ok.shape[0] else empty,
        final_abs_y_rad=np.abs(log.y_rad[-1]) if ok.shape[0] else empty,
        within_target=within,
    )


def walk_settling(
    result: WalkResult, settling_time_s: float, tol_y: float = 1e-3, tol_dy: float = 1e-2
) -> tuple[StepSettling, ...]:
    """Measure every step of a run."""
    return tuple(
        step_settling(log, k, settling_time_s, tol_y, tol_dy) for k, log in enumerate(result.steps)
    )
