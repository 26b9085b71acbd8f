"""Contact modes: the codes (defined once), their classification, the mode systems.

A contact's *mode* says which of its equations hold at a solution:

* ``SEPARATE``: no impulse (``p = 0``);
* ``STICK``: both velocity rows zero (``v_n = v_t = 0``);
* ``SLIDE_POS`` / ``SLIDE_NEG``: normal velocity zero and the impulse on the
  cone edge, ``p_t = -mu p_n`` (sliding towards +x) or ``p_t = +mu p_n``
  (towards -x), see :func:`slide_coefficient`;
* ``NONE`` (simulator only): not a candidate contact in the step.

The stick/slide equations are written here once, by :func:`mode_unknowns`
(which impulses are unknown and which velocity rows vanish) and
:func:`slide_coefficient`; the Newton polish of the PGS
(:func:`newton_system`, all impulses unknown) and the simulator's mode warm
start (:func:`reduced_system`, only the impulses of touching contacts
unknown) assemble their linear systems from them.
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np
from numba import njit

from twistwalk.sim._kernels.linalg import cho_solve, cholesky

__all__ = [
    "MODE_REL",
    "NONE",
    "SEPARATE",
    "SLIDE_NEG",
    "SLIDE_POS",
    "STICK",
    "ContactMode",
    "classify",
    "mode_unknowns",
    "mode_warm_start",
    "mode_warm_start_into",
    "newton_system",
    "reduced_system",
    "slide_coefficient",
    "warm_start_size",
]


class ContactMode(IntEnum):
    """Contact mode codes (of the solver and of :attr:`SimResult.contact_mode`)."""

    NONE = -1  # not a candidate (gap and predicted gap above the margin)
    SEPARATE = 0  # candidate, no normal impulse
    STICK = 1  # impulse, zero tangential velocity
    SLIDE_POS = 2  # impulse, sliding towards +x (p_t = -mu p_n)
    SLIDE_NEG = 3  # impulse, sliding towards -x (p_t = +mu p_n)


# plain ints for the compiled code (numba freezes module globals as constants)
NONE = int(ContactMode.NONE)
SEPARATE = int(ContactMode.SEPARATE)
STICK = int(ContactMode.STICK)
SLIDE_POS = int(ContactMode.SLIDE_POS)
SLIDE_NEG = int(ContactMode.SLIDE_NEG)

#: Relative thresholds of the mode classification of a solution: a contact
#: carries an impulse if ``p_n > MODE_REL max|p|`` and slides if
#: ``|v_t| > MODE_REL`` times the velocity scale.
MODE_REL = 1e-9


@njit(cache=True)
def classify(pn: float, vt: float, p_tol: float, v_tol: float) -> int:
    """Mode of a contact with normal impulse ``pn`` and tangential velocity ``vt``.

    ``SEPARATE`` if ``pn <= p_tol``; else ``SLIDE_POS`` / ``SLIDE_NEG`` if
    ``vt`` is above ``v_tol`` / below ``-v_tol``; else ``STICK``.
    """
    if not pn > p_tol:
        return SEPARATE
    if vt > v_tol:
        return SLIDE_POS
    if vt < -v_tol:
        return SLIDE_NEG
    return STICK


@njit(cache=True)
def slide_coefficient(mode: int, mu: float) -> float:
    """``k`` of a sliding contact's impulse ``p_t = k p_n``: ``-mu`` (slide+), ``+mu`` (slide-)."""
    return -mu if mode == SLIDE_POS else mu


@njit(cache=True)
def mode_unknowns(
    modes: np.ndarray, cand: np.ndarray, kc: int, mu: np.ndarray, rows: np.ndarray,
    base: np.ndarray, coef: np.ndarray,
) -> int:  # fmt: skip
    """Unknowns and equations of the contacts' modes; returns their number ``nz``.

    Contact ``a < kc`` (rows ``2a``, ``2a + 1``) with mode ``modes[cand[a]]``: sticking,
    two unknowns ``p_n, p_t`` and the equations ``v_n = v_t = 0``; sliding,
    one unknown ``p_n`` (``p_t = coef p_n``) and ``v_n = 0``; otherwise none.
    Unknown ``j`` is the impulse on row ``base[j]`` (plus ``coef[j]`` times it
    on the next row), equation ``j`` sets velocity row ``rows[j]`` to zero.
    """
    nz = 0
    for a in range(kc):
        md = modes[cand[a]]
        if md == STICK:
            for t in range(2):
                rows[nz] = 2 * a + t
                base[nz] = 2 * a + t
                coef[nz] = 0.0
                nz += 1
        elif md == SLIDE_POS or md == SLIDE_NEG:
            rows[nz] = 2 * a
            base[nz] = 2 * a
            coef[nz] = slide_coefficient(md, mu[a])
            nz += 1
    return nz


@njit(cache=True)
def reduced_system(
    W: np.ndarray, c: np.ndarray, rows: np.ndarray, base: np.ndarray, coef: np.ndarray,
    nz: int, A: np.ndarray, rhs: np.ndarray,
) -> None:  # fmt: skip
    """Assemble ``A z = rhs`` (nz x nz) of the :func:`mode_unknowns` for ``u = W p + c``."""
    for i in range(nz):
        r = rows[i]
        rhs[i] = -c[r]
        for j in range(nz):
            bj = base[j]
            A[i, j] = W[r, bj] + coef[j] * W[r, bj + 1] if coef[j] != 0.0 else W[r, bj]


@njit(cache=True)
def newton_system(
    W: np.ndarray, w: np.ndarray, q: np.ndarray, mu: np.ndarray, modes: np.ndarray,
    A: np.ndarray, rhs: np.ndarray,
) -> None:  # fmt: skip
    """Assemble ``A delta = rhs``, the Newton correction of ``q`` (``w = W q + b``) for ``modes``.

    All impulses are unknown: a separating contact gets ``q + delta = 0``, the
    others the velocity rows of :func:`mode_unknowns` at ``q + delta`` and, if
    sliding, ``p_t - k p_n = 0`` (``k`` of :func:`slide_coefficient`).
    ``A`` must be zero on entry.
    """
    n = q.shape[0]
    for i in range(n // 2):
        r0 = 2 * i
        r1 = r0 + 1
        mode = modes[i]
        if mode == SEPARATE:
            A[r0, r0] = 1.0
            A[r1, r1] = 1.0
            rhs[r0] = -q[r0]
            rhs[r1] = -q[r1]
        elif mode == STICK:
            for j in range(n):
                A[r0, j] = W[r0, j]
                A[r1, j] = W[r1, j]
            rhs[r0] = -w[r0]
            rhs[r1] = -w[r1]
        else:
            k = slide_coefficient(mode, mu[i])
            for j in range(n):
                A[r0, j] = W[r0, j]
            rhs[r0] = -w[r0]
            A[r1, r1] = 1.0
            A[r1, r0] = -k
            rhs[r1] = -(q[r1] - k * q[r0])


@njit(cache=True, error_model="numpy", inline="always")
def _normal_matrix(A: np.ndarray, N: np.ndarray, nz: int, symmetric: bool) -> bool:
    """``N = A`` (symmetric) or ``A^T A``, plus ``1e-12 trace / nz`` on the diagonal.

    Returns False if the trace is not positive (a degenerate system).
    """
    trace = 0.0
    for i in range(nz):
        for j in range(i, nz):
            if symmetric:
                s = A[i, j]
            else:
                s = 0.0
                for k in range(nz):
                    s += A[k, i] * A[k, j]
            N[i, j] = s
            N[j, i] = s
        trace += N[i, i]
    if not trace > 0.0:
        return False
    lam = 1e-12 * trace / nz
    for i in range(nz):
        N[i, i] += lam
    return True


@njit(cache=True, error_model="numpy", inline="always")
def _refine(
    A: np.ndarray, N: np.ndarray, inv: np.ndarray, rhs: np.ndarray, z: np.ndarray,
    g: np.ndarray, nz: int, symmetric: bool,
) -> None:  # fmt: skip
    """Four steps of iterative refinement ``z += N^-1 A^T (rhs - A z)`` from ``z = 0``.

    (``A^T`` dropped when ``symmetric``; ``N`` is the :func:`cholesky` factor.)
    """
    for j in range(nz):
        z[j] = 0.0
    for _ in range(4):
        if symmetric:
            for i in range(nz):
                s = rhs[i]
                for j in range(nz):
                    s -= A[i, j] * z[j]
                g[i] = s
        else:
            for j in range(nz):
                g[j] = 0.0
            for i in range(nz):
                s = rhs[i]
                for j in range(nz):
                    s -= A[i, j] * z[j]
                for j in range(nz):
                    g[j] += A[i, j] * s
        cho_solve(N, inv, g, nz, True)
        for j in range(nz):
            z[j] += g[j]


@njit(cache=True, error_model="numpy", inline="always")
def mode_warm_start(
    W: np.ndarray, c: np.ndarray, mu: np.ndarray, p: np.ndarray, modes: np.ndarray,
    cand: np.ndarray, kc: int,
) -> bool:  # fmt: skip
    """Impulse solving the previous step's contact modes for ``u = W p + c`` (into ``p``).

    The equations of :func:`mode_unknowns` (separated or new contacts get no
    impulse), assembled by :func:`reduced_system`. The square system ``A z =
    b`` (singular when heel and toe of a foot both stick) is solved with
    Tikhonov regularisation (of ``A`` itself when all contacts stick, ``A``
    being then a principal block of the PSD ``W``; of the normal equations
    otherwise) and four steps of iterative refinement, which converge to the
    least-squares solution; the result is projected on the cones. Returns
    False (``p`` untouched) if no contact had an impulse or the system is
    degenerate.
    """
    nr = 2 * kc
    return mode_warm_start_into(W, c, mu, p, modes, cand, kc, np.empty(2 * nr, np.int64),
                                np.empty(warm_start_size(kc)))  # fmt: skip


@njit(cache=True, inline="always")
def warm_start_size(kc: int) -> int:
    """Length of the float scratch of :func:`mode_warm_start_into` for ``kc`` contacts."""
    nr = 2 * kc
    return 2 * nr * nr + 5 * nr


@njit(cache=True, error_model="numpy", inline="always")
def mode_warm_start_into(
    W: np.ndarray, c: np.ndarray, mu: np.ndarray, p: np.ndarray, modes: np.ndarray,
    cand: np.ndarray, kc: int, idx: np.ndarray, work: np.ndarray,
) -> bool:  # fmt: skip
    """:func:`mode_warm_start` in the given scratch: ``idx`` (>= 4 kc ints), ``work`` (floats).

    ``work`` of at least :func:`warm_start_size` entries.
    """
    nr = 2 * kc
    rows = idx[:nr]
    base = idx[nr:]
    o = 2 * nr * nr
    coef = work[o + 3 * nr : o + 4 * nr]
    nz = mode_unknowns(modes, cand, kc, mu, rows, base, coef)
    if nz == 0:
        return False
    A = work[: nz * nz].reshape((nz, nz))
    N = work[nr * nr : nr * nr + nz * nz].reshape((nz, nz))
    rhs = work[o : o + nz]
    z = work[o + nr : o + nr + nz]
    g = work[o + 2 * nr : o + 2 * nr + nz]
    inv = work[o + 4 * nr : o + 4 * nr + nz]
    reduced_system(W, c, rows, base, coef, nz, A, rhs)
    symmetric = nz == nr
    if not _normal_matrix(A, N, nz, symmetric):
        return False
    if not cholesky(N, N, inv, nz, True):
        return False
    _refine(A, N, inv, rhs, z, g, nz, symmetric)
    for k in range(nr):
        p[k] = 0.0
    for j in range(nz):
        p[base[j]] += z[j]
        if coef[j] != 0.0:
            p[base[j] + 1] += coef[j] * z[j]
    for a in range(kc):
        pn = p[2 * a]
        pt = p[2 * a + 1]
        if pn <= 0.0:
            p[2 * a] = 0.0
            p[2 * a + 1] = 0.0
        elif pt > mu[a] * pn:
            p[2 * a + 1] = mu[a] * pn
        elif pt < -mu[a] * pn:
            p[2 * a + 1] = -mu[a] * pn
    return True
