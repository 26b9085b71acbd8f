"""Projected Gauss-Seidel contact solver, compiled (the algorithm: :mod:`twistwalk.sim.contact`).

``pgs_kernel`` is the unchecked entry point of the simulator's hot loop;
:func:`twistwalk.sim.contact.solve_contact` is the checked one. The sweeps
(block and row-wise), the exact 2 x 2 local solve, the natural-map residual
and the active-set (Newton) polish live here.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from twistwalk.sim._kernels.linalg import solve_min_norm
from twistwalk.sim._kernels.modes import (
    MODE_REL,
    SEPARATE,
    SLIDE_NEG,
    SLIDE_POS,
    STICK,
    newton_system,
)

__all__ = [
    "SCHEMES",
    "local_solve",
    "natural_map",
    "newton",
    "pgs_kernel",
    "pgs_solve",
    "physical_residuals",
    "project_cone",
    "sweep",
    "sweep_rows",
    "velocity",
]

# Relative round-off allowance of the mode checks of the local 2x2 solver.
_LOCAL_EPS = 1e-12
# A 2x2 block is treated as singular below this relative determinant.
_SINGULAR_REL = 1e-13
# Sweep schemes of the PGS kernel.
_SCHEME_BLOCK, _SCHEME_ROWS, _SCHEME_AUTO = 0, 1, 2
SCHEMES = {"block": _SCHEME_BLOCK, "rows": _SCHEME_ROWS, "auto": _SCHEME_AUTO}
# Scheme "auto": block sweeps up to this many, then row-wise sweeps.
_AUTO_SWITCH = 128
# PGS sweeps between two attempts of the active-set refinement.
_WINDOW = 16
# Active-set (Newton) steps per refinement attempt.
_NEWTON_STEPS = 8
# A window of sweeps whose net displacement of the impulse is below this
# fraction of the path length of its steps (the iterate oscillates or cycles)
# halves the relaxation factor, down to the minimum.
_OSCILLATION = 0.5
_MIN_RELAXATION = 1.0 / 64.0


@njit(cache=True)
def project_cone(pn: float, pt: float, mu: float) -> tuple[float, float]:
    """Euclidean projection of ``(pn, pt)`` onto ``{|pt| <= mu pn}``."""
    apt = abs(pt)
    if apt <= mu * pn:
        return pn, pt
    if pn + mu * apt <= 0.0:
        return 0.0, 0.0
    t = (pn + mu * apt) / (1.0 + mu * mu)
    if pt >= 0.0:
        return t, mu * t
    return t, -mu * t


@njit(cache=True)
def local_solve(
    a: float, c: float, d: float, rn: float, rt: float, mu: float, pn0: float, pt0: float
) -> tuple[float, float, int]:
    """Solve one contact's problem ``v = [[a, c], [c, d]] p + r`` exactly.

    Returns ``(p_n, p_t, mode)``. Every mode (separate, stick, slide+,
    slide-) is tried; if several are valid (possible when ``mu |c| >= a``),
    the one nearest to the current impulse ``(pn0, pt0)`` is returned, so a
    contact that already solves its local problem stays put and the fixed
    points of the Gauss-Seidel sweep are exactly the solutions. A rank-one
    block is handled by the frictionless normal impulse when that leaves the
    tangential velocity at zero. A zero normal diagonal (the contact cannot
    act on its own normal velocity) gives a zero impulse, never NaN.
    """
    best_n = 0.0
    best_t = 0.0
    best_mode = SEPARATE
    best_dist = math.inf
    if rn >= 0.0:
        best_dist = pn0 * pn0 + pt0 * pt0
    if not a > 0.0:
        return 0.0, 0.0, SEPARATE
    det = a * d - c * c
    if d > 0.0 and det > _SINGULAR_REL * a * d:
        pn = (c * rt - d * rn) / det
        pt = (c * rn - a * rt) / det
        if pn >= 0.0 and abs(pt) <= mu * pn * (1.0 + _LOCAL_EPS):
            if pt > mu * pn:
                pt = mu * pn
            elif pt < -mu * pn:
                pt = -mu * pn
            dist = (pn - pn0) ** 2 + (pt - pt0) ** 2
            if dist < best_dist:
                best_n, best_t, best_mode, best_dist = pn, pt, STICK, dist
    for k in range(2):
        s = 1.0 if k == 0 else -1.0
        den = a - s * mu * c
        if abs(den) > _SINGULAR_REL * (a + mu * abs(c)):
            pn = -rn / den
            if pn >= 0.0:
                pt = -s * mu * pn
                vt = (c - s * mu * d) * pn + rt
                if s * vt >= -_LOCAL_EPS * (abs(rt) + abs(c * pn) + abs(d * pt)):
                    dist = (pn - pn0) ** 2 + (pt - pt0) ** 2
                    if dist < best_dist:
                        mode = SLIDE_POS if k == 0 else SLIDE_NEG
                        best_n, best_t, best_mode, best_dist = pn, pt, mode, dist
    if best_dist < math.inf:
        return best_n, best_t, best_mode
    # Rank-one block (W_ii = w w^T / a, w = (a, c)): the frictionless normal
    # impulse also zeroes v_t when r lies in the range of W_ii.
    pn = -rn / a
    vt = c * pn + rt
    if abs(vt) <= _LOCAL_EPS * (abs(rt) + abs(c * pn)) or not d > 0.0:
        return pn, 0.0, STICK
    # Last resort (round-off at a mode boundary of an ill-conditioned block):
    # row-wise projected Gauss-Seidel sweeps of the 2x2 problem.
    pt = 0.0
    for _ in range(64):
        pt = pt - (c * pn + d * pt + rt) / d
        lim = mu * pn
        if pt > lim:
            pt = lim
        elif pt < -lim:
            pt = -lim
        pn = pn - (a * pn + c * pt + rn) / a
        if pn < 0.0:
            pn = 0.0
    lim = mu * pn
    if pn == 0.0:
        return 0.0, 0.0, SEPARATE
    if pt >= lim:
        return pn, lim, SLIDE_NEG
    if pt <= -lim:
        return pn, -lim, SLIDE_POS
    return pn, pt, STICK


@njit(cache=True)
def velocity(W: np.ndarray, b: np.ndarray, p: np.ndarray, v: np.ndarray) -> None:
    """``v = W p + b`` in place."""
    n = b.shape[0]
    for k in range(n):
        s = b[k]
        for j in range(n):
            s += W[k, j] * p[j]
        v[k] = s


@njit(cache=True)
def natural_map(
    W: np.ndarray, mu: np.ndarray, p: np.ndarray, v: np.ndarray, modes: np.ndarray
) -> float:
    """Block-Jacobi natural-map residual at ``p`` (``v = W p + b`` given).

    Also stores each contact's local mode in ``modes``.
    """
    m = p.shape[0] // 2
    change = 0.0
    pmax = 0.0
    for i in range(m):
        r0 = 2 * i
        r1 = r0 + 1
        a = W[r0, r0]
        c = W[r0, r1]
        d = W[r1, r1]
        pn = p[r0]
        pt = p[r1]
        rn = v[r0] - a * pn - c * pt
        rt = v[r1] - c * pn - d * pt
        qn, qt, mode = local_solve(a, c, d, rn, rt, mu[i], pn, pt)
        modes[i] = mode
        change = max(change, abs(qn - pn), abs(qt - pt))
        pmax = max(pmax, abs(pn), abs(pt))
    if change == 0.0:
        return 0.0
    if pmax == 0.0:
        return math.inf
    return change / pmax


@njit(cache=True)
def physical_residuals(mu: np.ndarray, p: np.ndarray, v: np.ndarray) -> tuple[float, float, float]:
    """Complementarity, cone and penetration residuals (module docstring)."""
    m = p.shape[0] // 2
    comp = 0.0
    cone = 0.0
    pen = 0.0
    for i in range(m):
        pn = p[2 * i]
        pt = p[2 * i + 1]
        vn = v[2 * i]
        vt = v[2 * i + 1]
        comp = max(comp, abs(pn * vn), abs(mu[i] * pn * abs(vt) + pt * vt))
        cone = max(cone, -pn, abs(pt) - mu[i] * pn)
        pen = max(pen, -vn)
    return comp, cone, pen


@njit(cache=True)
def state_modes(q: np.ndarray, mu: np.ndarray, modes: np.ndarray) -> None:
    """Overwrite ``modes`` of the contacts in contact by the modes read off ``q``."""
    pmax = 0.0
    for k in range(q.shape[0]):
        pmax = max(pmax, abs(q[k]))
    for i in range(q.shape[0] // 2):
        pn = q[2 * i]
        pt = q[2 * i + 1]
        if pn <= MODE_REL * pmax:
            continue
        if abs(pt) >= mu[i] * pn * (1.0 - MODE_REL):
            modes[i] = SLIDE_POS if pt < 0.0 else SLIDE_NEG
        else:
            modes[i] = STICK


@njit(cache=True)
def newton(
    W: np.ndarray,
    b: np.ndarray,
    mu: np.ndarray,
    q: np.ndarray,
    w: np.ndarray,
    tolerance: float,
    max_steps: int,
    rule: int,
) -> float:
    """Active-set (semismooth Newton) refinement of ``q`` in place.

    Each step picks a mode per contact, solves those modes' linear equations
    (separate: ``p_i = 0``; stick: ``v_i = 0``; slide: ``v_n = 0`` and
    ``p_t = -s mu p_n``) for the minimal-norm correction
    (:func:`~twistwalk.sim._kernels.linalg.solve_min_norm`, so a rank-deficient ``W`` is fine), and
    projects the result onto the cones.
    Modes: ``rule`` 0, those of the block-Jacobi local solutions at ``q``;
    ``rule`` 1, for contacts with ``p_n > 1e-9 max|q|`` the mode read off
    ``q`` itself (slide if ``|p_t|`` is on the cone edge, else stick), the
    local solution's mode for the others. Stops when the natural-map residual
    is ``<= tolerance`` or after ``max_steps`` steps; ``w`` holds ``W q + b``
    on exit. Returns the natural-map residual at ``q``.
    """
    n = q.shape[0]
    m = n // 2
    modes = np.empty(m, dtype=np.int64)
    A = np.zeros((n, n))
    rhs = np.zeros(n)
    delta = np.zeros(n)
    nm = natural_map(W, mu, q, w, modes)
    for _ in range(max_steps):
        if nm <= tolerance:
            break
        if rule == 1:
            state_modes(q, mu, modes)
        A[:, :] = 0.0
        newton_system(W, w, q, mu, modes, A, rhs)
        solve_min_norm(A, rhs, delta)
        for i in range(m):
            q[2 * i], q[2 * i + 1] = project_cone(
                q[2 * i] + delta[2 * i], q[2 * i + 1] + delta[2 * i + 1], mu[i]
            )
        velocity(W, b, q, w)
        nm = natural_map(W, mu, q, w, modes)
    return nm


@njit(cache=True)
def sweep(
    W: np.ndarray, b: np.ndarray, mu: np.ndarray, p: np.ndarray, relaxation: float
) -> tuple[float, float]:
    """One block Gauss-Seidel sweep in place.

    Returns ``(max |L_i - p_i| / max |p|, max |step|)``: the largest change of
    the unrelaxed block update relative to the impulse size (the stopping
    measure) and the largest absolute step actually taken.
    """
    n = b.shape[0]
    m = n // 2
    change = 0.0
    step = 0.0
    pmax = 0.0
    for i in range(m):
        r0 = 2 * i
        r1 = r0 + 1
        a = W[r0, r0]
        c = W[r0, r1]
        d = W[r1, r1]
        pn = p[r0]
        pt = p[r1]
        rn = b[r0]
        rt = b[r1]
        for j in range(n):
            rn += W[r0, j] * p[j]
            rt += W[r1, j] * p[j]
        rn -= a * pn + c * pt
        rt -= c * pn + d * pt
        qn, qt, _ = local_solve(a, c, d, rn, rt, mu[i], pn, pt)
        change = max(change, abs(qn - pn), abs(qt - pt))
        if relaxation != 1.0:
            qn = pn + relaxation * (qn - pn)
            qt = pt + relaxation * (qt - pt)
            if relaxation > 1.0:
                qn, qt = project_cone(qn, qt, mu[i])
        step = max(step, abs(qn - pn), abs(qt - pt))
        p[r0] = qn
        p[r1] = qt
        pmax = max(pmax, abs(qn), abs(qt))
    if change == 0.0:
        return 0.0, step
    if pmax == 0.0:
        return math.inf, step
    return change / pmax, step


@njit(cache=True)
def sweep_rows(
    W: np.ndarray, b: np.ndarray, mu: np.ndarray, p: np.ndarray, relaxation: float
) -> tuple[float, float]:
    """One row-wise projected SOR sweep in place (normal row, then tangential).

    Normal: ``p_n <- max(0, p_n - omega v_n / W_nn)``; tangential:
    ``p_t <- clip(p_t - omega v_t / W_tt, -mu p_n, mu p_n)``, each with the
    velocity updated by the rows before it. A zero diagonal entry leaves the
    row's impulse at the projection of its current value. Returns the same
    pair as :func:`sweep` (the change measured as the step divided by
    ``omega``).
    """
    n = b.shape[0]
    m = n // 2
    step = 0.0
    pmax = 0.0
    for i in range(m):
        r0 = 2 * i
        r1 = r0 + 1
        a = W[r0, r0]
        d = W[r1, r1]
        pn = p[r0]
        pt = p[r1]
        vn = b[r0]
        for j in range(n):
            vn += W[r0, j] * p[j]
        qn = pn - relaxation * vn / a if a > 0.0 else pn
        if qn < 0.0:
            qn = 0.0
        p[r0] = qn
        vt = b[r1]
        for j in range(n):
            vt += W[r1, j] * p[j]
        qt = pt - relaxation * vt / d if d > 0.0 else pt
        lim = mu[i] * qn
        if qt > lim:
            qt = lim
        elif qt < -lim:
            qt = -lim
        p[r1] = qt
        step = max(step, abs(qn - pn), abs(qt - pt))
        pmax = max(pmax, abs(qn), abs(qt))
    change = step / relaxation
    if change == 0.0:
        return 0.0, step
    if pmax == 0.0:
        return math.inf, step
    return change / pmax, step


@njit(cache=True)
def pgs_kernel(
    W: np.ndarray,
    b: np.ndarray,
    mu: np.ndarray,
    p: np.ndarray,
    v: np.ndarray,
    max_iterations: int,
    tolerance: float,
    relaxation: float,
    polish: bool,
    scheme: int = 2,
) -> tuple[int, bool, bool, float, float, float, float, float, bool]:
    """Projected Gauss-Seidel contact solve, compiled; no input checking.

    The algorithm is described in the module docstring; :func:`solve_contact`
    is the checked entry point. Allocates only a few ``2m`` work arrays.

    Parameters
    ----------
    W : numpy.ndarray
        Delassus matrix, float64, C-contiguous, shape ``(2m, 2m)``, symmetric
        PSD.
    b : numpy.ndarray
        Free velocity, float64, shape ``(2m,)``.
    mu : numpy.ndarray
        Friction coefficients, float64, shape ``(m,)``, ``>= 0``.
    p : numpy.ndarray
        Float64, shape ``(2m,)``: the warm start on entry (projected onto the
        cones first), the impulse on exit.
    v : numpy.ndarray
        Float64, shape ``(2m,)``: output, ``W p + b`` at the returned ``p``.
    max_iterations : int
        Cap on the number of sweeps.
    tolerance : float
        Stop when the largest change of the unrelaxed update over a sweep is
        ``<= tolerance * max|p|``.
    relaxation : float
        Initial over-relaxation factor ``omega`` in ``(0, 2)``.
    polish : bool
        Try the active-set refinement every 16 sweeps (kept if it solves the
        problem to ``tolerance``) and after an unconverged last sweep (kept if
        it lowers the residuals).
    scheme : int
        0 block sweeps, 1 row-wise sweeps, 2 block then row-wise after 128
        sweeps (the default of :func:`solve_contact`).

    Returns
    -------
    tuple
        ``(iterations, converged, polished, residual, complementarity_residual,
        cone_residual, penetration_residual, final_relaxation,
        last_sweep_was_rowwise)``.
    """
    n = b.shape[0]
    return pgs_solve(W, b, mu, p, v, max_iterations, tolerance, relaxation, polish, scheme,
                     np.empty(3 * n), np.empty(n // 2, dtype=np.int64))  # fmt: skip


# One function of ~80 lines, on purpose: split into helpers (window end, polish
# attempts) it measured about 35 % slower (numba/LLVM optimise it as one loop).
@njit(cache=True)
def pgs_solve(
    W: np.ndarray,
    b: np.ndarray,
    mu: np.ndarray,
    p: np.ndarray,
    v: np.ndarray,
    max_iterations: int,
    tolerance: float,
    relaxation: float,
    polish: bool,
    scheme: int,
    scratch: np.ndarray,
    modes: np.ndarray,
) -> tuple[int, bool, bool, float, float, float, float, float, bool]:
    """:func:`pgs_kernel` in the given scratch: ``scratch`` (>= 3 n floats), ``modes`` (>= m ints).

    ``n = 2 m`` rows; nothing allocated unless the polish runs.
    """
    n = b.shape[0]
    m = n // 2
    for i in range(m):
        p[2 * i], p[2 * i + 1] = project_cone(p[2 * i], p[2 * i + 1], mu[i])
    iterations = 0
    converged = False
    polished = False
    trial = scratch[:n]
    trial_v = scratch[n : 2 * n]
    omega = relaxation
    window_start = scratch[2 * n : 3 * n]
    window_start[:] = p
    path = 0.0
    while iterations < max_iterations:
        iterations += 1
        if scheme == _SCHEME_AUTO and iterations == _AUTO_SWITCH + 1:
            omega = relaxation  # the block sweeps stalled: continue row-wise
        if scheme == _SCHEME_BLOCK or (scheme == _SCHEME_AUTO and iterations <= _AUTO_SWITCH):
            change, step = sweep(W, b, mu, p, omega)
        else:
            change, step = sweep_rows(W, b, mu, p, omega)
        if change <= tolerance:
            converged = True
            break
        path += step
        if iterations % _WINDOW != 0:
            continue
        displacement = 0.0
        for k in range(n):
            displacement = max(displacement, abs(p[k] - window_start[k]))
            window_start[k] = p[k]
        if displacement < _OSCILLATION * path:
            omega = max(0.5 * omega, _MIN_RELAXATION)
        path = 0.0
        if polish:
            for rule in range(2):
                trial[:] = p
                velocity(W, b, trial, trial_v)
                if newton(W, b, mu, trial, trial_v, tolerance, _NEWTON_STEPS, rule) <= tolerance:
                    p[:] = trial
                    polished = True
                    converged = True
                    break
            if converged:
                break
    velocity(W, b, p, v)
    residual = natural_map(W, mu, p, v, modes[:m])
    for rule in range(2):
        if not polish or converged or n == 0:
            break
        trial[:] = p
        trial_v[:] = v
        res_new = newton(W, b, mu, trial, trial_v, tolerance, _NEWTON_STEPS, rule)
        if res_new <= residual:
            c_old, k_old, e_old = physical_residuals(mu, p, v)
            c_new, k_new, e_new = physical_residuals(mu, trial, trial_v)
            if max(c_new, k_new, e_new) <= max(c_old, k_old, e_old):
                p[:] = trial
                v[:] = trial_v
                residual = res_new
                polished = True
                converged = res_new <= tolerance
    comp, cone, pen = physical_residuals(mu, p, v)
    rowwise = scheme == _SCHEME_ROWS or (scheme == _SCHEME_AUTO and iterations > _AUTO_SWITCH)
    return iterations, converged, polished, residual, comp, cone, pen, omega, rowwise
