"""The step stages of the simulator, compiled, and the stage sequences the loop calls.

A step from the state ``(q, v)`` (see :mod:`twistwalk.sim.stepper` for the
scheme) runs, in order:

1. :func:`observe` -- kinematics, feet, record of the state, fall check;
2. :func:`free_velocity` -- generalised force, Cholesky of ``M``,
   ``v_free``; :func:`find_candidates` -- the contacts that may touch;
3. :func:`delassus` -- ``W = J M^-1 J^T``, ``c = J v_free + bias``;
4. :func:`solve_contacts` -- mode warm start and PGS, statistics;
5. :func:`integrate` -- ``v+``, ``q+`` (theta-method); :func:`conclude_contacts` -- each
   contact's impulse and mode; :func:`record_step`.

:func:`step` runs them all; :func:`observe_state` only the first;
:func:`assemble` the first three (for the exact solver, run in Python) and
:func:`conclude` the last. Each returns a :class:`StepStatus` code.
"""

from __future__ import annotations

import math
from enum import IntEnum

import numpy as np
from numba import njit

from twistwalk.sim._kernels.kinematics import joint_frames, kinetic_energy, point_kinematics
from twistwalk.sim._kernels.layout import N_STATS, NJ, NV, SimData, SimModel, SimTrace, SolverStat
from twistwalk.sim._kernels.linalg import (
    back_substitute,
    cho_solve,
    cholesky,
    forward_substitute_columns,
)
from twistwalk.sim._kernels.modes import (
    MODE_REL,
    NONE,
    SEPARATE,
    classify,
    mode_warm_start_into,
    warm_start_size,
)
from twistwalk.sim._kernels.pgs import pgs_solve
from twistwalk.sim.events import fall_code

__all__ = [
    "StepStatus",
    "advance",
    "assemble",
    "conclude",
    "conclude_contacts",
    "delassus",
    "find_candidates",
    "free_velocity",
    "integrate",
    "observe",
    "observe_state",
    "problem_size",
    "problem_views",
    "scratch_sizes",
    "record_step",
    "solve_contacts",
    "step",
]


class StepStatus(IntEnum):
    """Outcome of a compiled stage sequence (messages: :data:`twistwalk.sim.stepper`)."""

    OK = 0
    BAD_TORQUE = 1  # non-finite generalised force
    BAD_STATE = 2  # non-finite state
    NOT_PD = 3  # mass matrix not positive definite


OK = int(StepStatus.OK)
BAD_TORQUE = int(StepStatus.BAD_TORQUE)
BAD_STATE = int(StepStatus.BAD_STATE)
NOT_PD = int(StepStatus.NOT_PD)

#: A contact is active (touching) when its normal impulse exceeds this and ``MODE_REL max|p|``.
ACTIVE_ABS_NS = 1e-12

_ITER = int(SolverStat.ITERATIONS)
_RES = int(SolverStat.RESIDUAL)
_COMP = int(SolverStat.COMPLEMENTARITY)
_CONE = int(SolverStat.CONE)
_PEN = int(SolverStat.PENETRATION)
_CONV = int(SolverStat.CONVERGED)
_NCAND = int(SolverStat.CANDIDATES)


def problem_size(m: int) -> int:
    """Length of :attr:`SimData.work` for ``m`` contacts."""
    return NV * 2 * m + 4 * m * m + 3 * 2 * m + m


def scratch_sizes(m: int) -> tuple[int, int]:
    """Lengths of :attr:`SimData.scratch` and ``scratch_i`` for ``m`` contacts.

    The PGS's (:func:`~twistwalk.sim._kernels.pgs.pgs_solve`: ``3 n`` floats and ``m``
    integers for ``n = 2 m`` rows) followed by the mode warm start's
    (:func:`~twistwalk.sim._kernels.modes.mode_warm_start_into`).
    """
    return 6 * m + warm_start_size(m), 5 * m


@njit(cache=True, error_model="numpy")
def problem_views(work: np.ndarray, kc: int) -> tuple:
    """Y (9, 2k), W (2k, 2k), c, p, u (2k), mu (k) of ``kc`` candidates in ``work``."""
    nr = 2 * kc
    o = 0
    Y = work[o : o + NV * nr].reshape((NV, nr))
    o += NV * nr
    W = work[o : o + nr * nr].reshape((nr, nr))
    o += nr * nr
    c = work[o : o + nr]
    o += nr
    p = work[o : o + nr]
    o += nr
    u = work[o : o + nr]
    o += nr
    muc = work[o : o + kc]
    return Y, W, c, p, u, muc


# The stages read the fields they use into locals first (shorter loops to read).


@njit(cache=True, error_model="numpy", inline="always")
def _update_feet(model: SimModel, d: SimData) -> tuple[int, int]:
    """Feet pitch, slip since flat (heel and toe active); returns (left, right) touching."""
    corners, cols = model.foot_corners, model.contact_col
    pitch, slip, anchor = d.foot_pitch, d.foot_slip, d.foot_anchor_x
    active, position, frame_pitch = d.active, d.position, d.frame_pitch
    touching = (0, 0)
    for s in range(2):
        hi = corners[s, 0]
        ti = corners[s, 1]
        pitch[s] = 0.0
        slip[s] = np.nan
        if hi < 0 or ti < 0:
            anchor[s] = np.nan
            continue
        pitch[s] = frame_pitch[cols[hi]]
        ah = active[hi] != 0
        at = active[ti] != 0
        if ah or at:
            touching = (1, touching[1]) if s == 0 else (touching[0], 1)
        if ah and at:
            if anchor[s] != anchor[s]:
                anchor[s] = position[hi, 0]
            slip[s] = abs(position[hi, 0] - anchor[s])
        else:
            anchor[s] = np.nan
    return touching


@njit(cache=True, error_model="numpy", inline="always")
def _record_state(d: SimData, trace: SimTrace, row: int, pe: float) -> None:
    q, v, position, velocity = d.q, d.v, d.position, d.velocity
    rq, rv, rpos, rvel = trace.q9, trace.v9, trace.corner_position, trace.corner_velocity
    for j in range(q.shape[0]):
        rq[row, j] = q[j]
        rv[row, j] = v[j]
    for i in range(position.shape[0]):
        for t in range(2):
            rpos[row, i, t] = position[i, t]
            rvel[row, i, t] = velocity[i, t]
    trace.kinetic_energy[row] = kinetic_energy(d.M, v)
    trace.potential_energy[row] = pe
    trace.foot_slip[row, 0] = d.foot_slip[0]
    trace.foot_slip[row, 1] = d.foot_slip[1]


@njit(cache=True, error_model="numpy", inline="always")
def observe(model: SimModel, d: SimData, trace: SimTrace, row: int) -> tuple[int, float]:
    """Kinematics, feet, record and fall check of the current state.

    Returns ``(fall code, value)``; code -1 for a non-finite state.
    """
    q, v = d.q, d.v
    for j in range(q.shape[0]):
        if not (math.isfinite(q[j]) and math.isfinite(v[j])):
            return -1, 0.0
    fx, fz, fth = d.frame_x, d.frame_z, d.frame_pitch
    pe = joint_frames(q, model, fx, fz, fth)
    point_kinematics(v, model, fx, fz, fth, d.position, d.velocity, d.gap, d.jacobian)
    touching = _update_feet(model, d)
    _record_state(d, trace, row, pe)
    return fall_code(q, d.foot_pitch, touching, d.foot_slip, model.fall_thresholds)


@njit(cache=True, error_model="numpy", inline="always")
def free_velocity(model: SimModel, d: SimData, torque: np.ndarray) -> int:
    """Generalised force, Cholesky of ``M`` and ``v_free = v + h M^-1 (Q - b)``."""
    force, ext, v_free, nle, v = d.force, d.external_force, d.v_free, d.nle, d.v
    L, inv = d.chol_L, d.chol_inv_diag
    n = force.shape[0]
    h = model.dt_s
    for j in range(n):
        force[j] = ext[j]
    for j in range(NJ):
        force[n - NJ + j] += torque[j]
    for j in range(n):
        if not math.isfinite(force[j]):
            return BAD_TORQUE
    if not cholesky(d.M, L, inv, n, False):
        return NOT_PD
    for j in range(n):
        v_free[j] = h * (force[j] - nle[j])
    cho_solve(L, inv, v_free, n, False)
    for j in range(n):
        v_free[j] += v[j]
    return OK


@njit(cache=True, error_model="numpy", inline="always")
def find_candidates(model: SimModel, d: SimData) -> int:
    """Store the contacts whose gap ``g`` or predicted gap ``g + h J_n v_free`` is <= the margin.

    Into ``candidates``; returns their number. The current gap admits every
    point on, under or just above the ground, whatever its free motion: the
    torques that hold a flat foot on the ground can, without the ground, lift a
    resting corner by more than the margin within one step (``h J_n v_free``
    grows as ``h^2``; 1.3 mm at h = 2e-3 s in the featured walk), and a resting
    corner left out of the problem sinks into the ground. The predicted gap
    admits the points that reach the ground within the step. A candidate with
    ``g > 0`` cannot act early: its row carries the speculative bias ``g / h``
    (:func:`delassus`), and the solver gives it no impulse if it moves away.
    """
    gap, jac, v_free, cand = d.gap, d.jacobian, d.v_free, d.candidates
    h = model.dt_s
    margin = model.contact_margin_m
    kc = 0
    for i in range(gap.shape[0]):
        vn = 0.0
        for j in range(v_free.shape[0]):
            vn += jac[2 * i, j] * v_free[j]
        if gap[i] <= margin or gap[i] + h * vn <= margin:
            cand[kc] = i
            kc += 1
    return kc


@njit(cache=True, error_model="numpy", inline="always")
def _gram(Y: np.ndarray, W: np.ndarray, nr: int, n: int) -> None:
    """``W = Y^T Y`` (the first ``nr`` columns, ``n`` rows), both triangles.

    Each entry is the sum over ``j = 0 .. n-1`` in that order; four entries of a row
    at a time (independent sums, so the processor overlaps them: the same bits).
    """
    for r in range(nr):
        r2 = r
        while r2 + 4 <= nr:
            s0 = 0.0
            s1 = 0.0
            s2 = 0.0
            s3 = 0.0
            for j in range(n):
                y = Y[j, r]
                s0 += y * Y[j, r2]
                s1 += y * Y[j, r2 + 1]
                s2 += y * Y[j, r2 + 2]
                s3 += y * Y[j, r2 + 3]
            W[r, r2] = W[r2, r] = s0
            W[r, r2 + 1] = W[r2 + 1, r] = s1
            W[r, r2 + 2] = W[r2 + 2, r] = s2
            W[r, r2 + 3] = W[r2 + 3, r] = s3
            r2 += 4
        while r2 < nr:
            s = 0.0
            for j in range(n):
                s += Y[j, r] * Y[j, r2]
            W[r, r2] = W[r2, r] = s
            r2 += 1


@njit(cache=True, error_model="numpy", inline="always")
def delassus(
    model: SimModel, d: SimData, kc: int, Y: np.ndarray, W: np.ndarray, c: np.ndarray,
    p: np.ndarray, muc: np.ndarray,
) -> None:  # fmt: skip
    """Build the candidates' problem: ``Y = L^-1 J^T``, ``W = Y^T Y``, ``c``, warm start ``p``."""
    jac, cand, v_free, gap, impulse = d.jacobian, d.candidates, d.v_free, d.gap, d.impulse
    friction = model.friction
    n = v_free.shape[0]
    h = model.dt_s
    nr = 2 * kc
    for r in range(nr):
        jrow = 2 * cand[r // 2] + (r % 2)
        for j in range(n):
            Y[j, r] = jac[jrow, j]
    forward_substitute_columns(d.chol_L, d.chol_inv_diag, Y)
    _gram(Y, W, nr, n)
    beta = model.gap_correction
    for a in range(kc):
        i = cand[a]
        for t in range(2):
            s = 0.0
            for j in range(n):
                s += jac[2 * i + t, j] * v_free[j]
            c[2 * a + t] = s
        g = gap[i]
        c[2 * a] += g / h if g > 0.0 else beta * g / h
        p[2 * a] = impulse[i, 0]
        p[2 * a + 1] = impulse[i, 1]
        muc[a] = friction[i]


@njit(cache=True, error_model="numpy", inline="always")
def solve_contacts(
    model: SimModel, d: SimData, kc: int, W: np.ndarray, c: np.ndarray, p: np.ndarray,
    u: np.ndarray, muc: np.ndarray,
) -> None:  # fmt: skip
    """PGS solve (warm-started from the previous modes if enabled); statistics into ``stats``."""
    st = d.stats
    if kc > 0:
        cap = model.pgs_max_iterations
        tol = model.pgs_tolerance
        relax = model.pgs_relaxation
        sf, si = d.scratch, d.scratch_i
        m = d.mode.shape[0]
        predicted = False
        if model.pgs_mode_warm_start:
            predicted = mode_warm_start_into(W, c, muc, p, d.mode, d.candidates, kc, si[m:],
                                             sf[6 * m :])  # fmt: skip
        if predicted:
            out = pgs_solve(W, c, muc, p, u, 1, tol, relax, False, 2, sf, si)
            iterations = out[0]
            if not out[1] and iterations < cap:
                out = pgs_solve(W, c, muc, p, u, cap - iterations, tol, relax, model.pgs_polish,
                                2, sf, si)  # fmt: skip
                iterations += out[0]
        else:
            out = pgs_solve(W, c, muc, p, u, cap, tol, relax, model.pgs_polish, 2, sf, si)
            iterations = out[0]
        st[_ITER] = iterations
        st[_CONV] = 1.0 if out[1] else 0.0
        st[_RES] = out[3]
        st[_COMP] = out[4]
        st[_CONE] = max(out[5], 0.0)
        st[_PEN] = max(out[6], 0.0)
    else:
        for r in range(N_STATS):
            st[r] = 0.0
        st[_CONV] = 1.0
    st[_NCAND] = kc


@njit(cache=True, error_model="numpy", inline="always")
def integrate(model: SimModel, d: SimData, kc: int, Y: np.ndarray, p: np.ndarray) -> None:
    """``v+ = v_free + M^-1 J^T p`` (``= v_free + L^-T Y p``), ``q+ = q + h v_theta``.

    ``v_theta = (1 - theta) v + theta v+`` (Moreau-Jean's theta-method for the
    positions, ``theta = model.theta``); ``theta = 1`` is ``q+ = q + h v+``,
    computed as such (bit for bit the first-order scheme).
    """
    q, v, v_free, tmp = d.q, d.v, d.v_free, d.tmp
    n = q.shape[0]
    h = model.dt_s
    th = model.theta
    nr = 2 * kc
    for j in range(n):
        tmp[j] = 0.0
    if kc > 0:
        for j in range(n):
            s = 0.0
            for r in range(nr):
                s += Y[j, r] * p[r]
            tmp[j] = s
        back_substitute(d.chol_L, d.chol_inv_diag, tmp, n, False)
    if th == 1.0:
        for j in range(n):
            s = v_free[j] + tmp[j]
            v[j] = s
            q[j] += h * s
        return
    for j in range(n):
        s = v_free[j] + tmp[j]
        q[j] += h * ((1.0 - th) * v[j] + th * s)
        v[j] = s


@njit(cache=True, error_model="numpy", inline="always")
def conclude_contacts(d: SimData, kc: int, c: np.ndarray, p: np.ndarray, u: np.ndarray) -> None:
    """Each contact's impulse, active flag and mode (``NONE`` if not a candidate)."""
    impulse, active, mode, cand = d.impulse, d.active, d.mode, d.candidates
    for i in range(active.shape[0]):
        impulse[i, 0] = 0.0
        impulse[i, 1] = 0.0
        active[i] = 0
        mode[i] = NONE
    if kc == 0:
        return
    pmax = 0.0
    vscale = 0.0
    for r in range(2 * kc):
        pmax = max(pmax, abs(p[r]))
        vscale = max(vscale, abs(u[r]), abs(c[r]))
    ptol = max(ACTIVE_ABS_NS, MODE_REL * pmax)
    vtol = MODE_REL * vscale
    for a in range(kc):
        i = cand[a]
        impulse[i, 0] = p[2 * a]
        impulse[i, 1] = p[2 * a + 1]
        md = classify(p[2 * a], u[2 * a + 1], ptol, vtol)
        mode[i] = md
        active[i] = 0 if md == SEPARATE else 1


@njit(cache=True, error_model="numpy", inline="always")
def record_step(d: SimData, trace: SimTrace, row: int) -> int:
    """Record torques, impulses, statistics and modes of the step; check the new state."""
    q, v, force, impulse, mode, stats = d.q, d.v, d.force, d.impulse, d.mode, d.stats
    r_tau, r_imp, r_mode, r_stats = trace.torque, trace.impulse, trace.mode, trace.stats
    n = q.shape[0]
    for j in range(NJ):
        r_tau[row, j] = force[n - NJ + j]
    for i in range(mode.shape[0]):
        r_imp[row, i, 0] = impulse[i, 0]
        r_imp[row, i, 1] = impulse[i, 1]
        r_mode[row, i] = mode[i]
    for r in range(N_STATS):
        r_stats[row, r] = stats[r]
    for j in range(n):
        if not (math.isfinite(q[j]) and math.isfinite(v[j])):
            return BAD_STATE
    return OK


# ---------------------------------------------------------------- stage sequences


@njit(cache=True, error_model="numpy", inline="always")
def observe_state(model: SimModel, d: SimData, trace: SimTrace, row: int) -> tuple[int, int, float]:
    """Record and check the state only: ``(status, fall code, value)``."""
    code, value = observe(model, d, trace, row)
    if code < 0:
        return BAD_STATE, 0, 0.0
    return OK, code, value


@njit(cache=True, error_model="numpy", inline="always")
def assemble(
    model: SimModel, d: SimData, trace: SimTrace, torque: np.ndarray, row: int
) -> tuple[int, int, float, int]:
    """Observe, then (no fall) build the contact problem: ``(status, code, value, kc)``."""
    code, value = observe(model, d, trace, row)
    if code < 0:
        return BAD_STATE, 0, 0.0, 0
    if code > 0:
        return OK, code, value, 0
    status = free_velocity(model, d, torque)
    if status != OK:
        return status, 0, 0.0, 0
    kc = find_candidates(model, d)
    Y, W, c, p, u, muc = problem_views(d.work, kc)
    delassus(model, d, kc, Y, W, c, p, muc)
    return OK, 0, 0.0, kc


@njit(cache=True, error_model="numpy")
def conclude(model: SimModel, d: SimData, trace: SimTrace, kc: int, row: int) -> int:
    """Integrate with the solved impulses (in ``work``), conclude and record the step."""
    Y, W, c, p, u, muc = problem_views(d.work, kc)
    integrate(model, d, kc, Y, p)
    conclude_contacts(d, kc, c, p, u)
    return record_step(d, trace, row)


@njit(cache=True, error_model="numpy", inline="always")
def step(
    model: SimModel, d: SimData, trace: SimTrace, torque: np.ndarray, row: int
) -> tuple[int, int, float]:
    """Observe the state and, unless it falls, take one step with the PGS solver.

    Returns ``(status, fall code, value)``; no step is taken if the state is
    non-finite (``BAD_STATE``) or a fall is detected (code > 0).
    """
    status, code, value, kc = assemble(model, d, trace, torque, row)
    if status != OK or code > 0:
        return status, code, value
    Y, W, c, p, u, muc = problem_views(d.work, kc)
    solve_contacts(model, d, kc, W, c, p, u, muc)
    integrate(model, d, kc, Y, p)
    conclude_contacts(d, kc, c, p, u)
    return record_step(d, trace, row), 0, 0.0


@njit(cache=True, error_model="numpy", inline="always")
def advance(model: SimModel, d: SimData, trace: SimTrace, torque: np.ndarray, row: int) -> int:
    """:func:`step` after :func:`observe_state` found no fall: the same stages, the same operations.

    The compiled closed loop observes the state before the controller is called
    (to leave the kernel at a fall before the call); the rest of the step is this.
    """
    status = free_velocity(model, d, torque)
    if status != OK:
        return status
    kc = find_candidates(model, d)
    Y, W, c, p, u, muc = problem_views(d.work, kc)
    delassus(model, d, kc, Y, W, c, p, muc)
    solve_contacts(model, d, kc, W, c, p, u, muc)
    integrate(model, d, kc, Y, p)
    conclude_contacts(d, kc, c, p, u)
    return record_step(d, trace, row)
