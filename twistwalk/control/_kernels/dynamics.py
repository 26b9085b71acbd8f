"""Planar kinematics and dynamics of a :class:`~.layout.PlanarChain` (CRBA, RNEA at a = 0).

For a planar tree (prismatic x / z and revolute-y columns, pure-translation
placements) every body's CoM ``c_b`` has the Jacobian ``J_b`` (2, n) and the
pitch rate ``w_b = Jw_b v``; with the bias acceleration ``a_b`` of the CoM
(the acceleration at ``qdd = 0``, from the forward recursion; a planar chain has no
angular bias acceleration):

* ``D = sum_b m_b J_b^T J_b + I_b Jw_b^T Jw_b`` (the mass matrix, CRBA's);
* ``C = sum_b m_b J_b^T a_b`` and ``G = -sum_b m_b J_b^T g`` (RNEA at ``qdd = 0``
  is ``C + G``): virtual work of the bodies' inertial and gravity forces;
* the force the chain needs from its base at ``qdd = 0``, ``sum_b m_b (a_b - g)``,
  and its moment about the origin.

Checked against Pinocchio when a compiled controller is built
(:func:`twistwalk.control.compiled.check_chain`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from twistwalk.control._kernels.layout import PlanarChain

__all__ = [
    "chain_dynamics",
    "chain_frames",
    "com_x_at_frames",
    "com_x_state",
    "cos_sin",
    "point_state",
]


@njit(cache=True, error_model="numpy", inline="always")
def cos_sin(th: float) -> tuple[float, float]:
    """``(cos th, sin th)``, without the library calls at ``th = +-0`` (the same bits).

    The pitch of a planar tree's root columns is exactly zero (a floating base's
    prismatic columns), and ``cos(+-0) = 1``, ``sin(+-0) = +-0``.
    """
    if th == 0.0:
        return 1.0, th
    return math.cos(th), math.sin(th)


# rows of the frames scratch (8, n): origin x, z, pitch, pitch rate, origin velocity x, z,
# origin bias acceleration x, z
_X, _Z, _TH, _W, _VX, _VZ, _AX, _AZ = range(8)


@njit(cache=True, error_model="numpy")
def chain_frames(chain: PlanarChain, q: np.ndarray, v: np.ndarray, f: np.ndarray) -> None:
    """Forward recursion: each column's frame origin, pitch, rates and bias acceleration.

    ``f`` (8, n) receives per column ``j`` the origin (x, z), the pitch, the
    pitch rate, the origin's velocity and its acceleration at ``qdd = 0``.
    """
    n = q.shape[0]
    parents, kinds, placement = chain.parent, chain.kind, chain.placement_xz
    for j in range(n):
        p = parents[j]
        if p < 0:
            x = z = th = w = vx = vz = ax = az = 0.0
        else:
            x, z, th, w = f[_X, p], f[_Z, p], f[_TH, p], f[_W, p]
            vx, vz, ax, az = f[_VX, p], f[_VZ, p], f[_AX, p], f[_AZ, p]
        c, s = cos_sin(th)
        tx = placement[j, 0]
        tz = placement[j, 1]
        kind = kinds[j]
        if kind == 0:
            tx += q[j]
        elif kind == 1:
            tz += q[j]
        dx = c * tx + s * tz
        dz = -s * tx + c * tz
        # w x (dx, dz) = w (dz, -dx) for a pitch rate w about +y
        vx += w * dz
        vz -= w * dx
        ax -= w * w * dx
        az -= w * w * dz
        if kind == 2:
            th += q[j]
            w += v[j]
        else:
            ex, ez = (c, -s) if kind == 0 else (s, c)
            vx += ex * v[j]
            vz += ez * v[j]
            ax += 2.0 * w * v[j] * ez
            az -= 2.0 * w * v[j] * ex
        f[_X, j], f[_Z, j], f[_TH, j], f[_W, j] = x + dx, z + dz, th, w
        f[_VX, j], f[_VZ, j], f[_AX, j], f[_AZ, j] = vx, vz, ax, az


@njit(cache=True, error_model="numpy")
def _jacobian_column(
    kinds: np.ndarray, parents: np.ndarray, f: np.ndarray, k: int, px: float, pz: float
):  # fmt: skip
    """d(px, pz)/dq_k and d(pitch)/dq_k of a point moved by column ``k``.

    ``kinds``, ``parents``: the chain's ``kind`` and ``parent`` (not the chain: a call
    that receives a record converts each of its arrays).
    """
    kind = kinds[k]
    if kind == 2:
        return pz - f[_Z, k], f[_X, k] - px, 1.0
    p = parents[k]
    tp = f[_TH, p] if p >= 0 else 0.0
    c, s = cos_sin(tp)
    if kind == 0:
        return c, -s, 0.0
    return s, c, 0.0


@njit(cache=True, error_model="numpy")
def point_state(
    chain: PlanarChain, f: np.ndarray, i: int, v: np.ndarray, J: np.ndarray, out: np.ndarray
) -> None:
    """Point ``i`` of the chain: ``out`` = (x, z, vx, vz, pitch); its Jacobian into ``J`` (2, n)."""
    support, kinds, parents = chain.support, chain.kind, chain.parent
    col = chain.point_col[i]
    ox = chain.point_offset_xz[i, 0]
    oz = chain.point_offset_xz[i, 1]
    th = f[_TH, col]
    c = math.cos(th)
    s = math.sin(th)
    px = f[_X, col] + c * ox + s * oz
    pz = f[_Z, col] - s * ox + c * oz
    vx = 0.0
    vz = 0.0
    for k in range(v.shape[0]):
        if support[col, k] == 0:
            J[0, k] = 0.0
            J[1, k] = 0.0
            continue
        jx, jz, _ = _jacobian_column(kinds, parents, f, k, px, pz)
        J[0, k] = jx
        J[1, k] = jz
        vx += jx * v[k]
        vz += jz * v[k]
    out[0], out[1], out[2], out[3], out[4] = px, pz, vx, vz, th


@njit(cache=True, error_model="numpy", inline="always")
def _body_com(lever_xz: np.ndarray, f: np.ndarray, b: int) -> tuple[float, float, float, float]:
    """Lever of body ``b``'s centre of mass in the world ``(dx, dz)`` and its position."""
    th = f[_TH, b]
    c = math.cos(th)
    s = math.sin(th)
    lx = lever_xz[b, 0]
    lz = lever_xz[b, 1]
    dx = c * lx + s * lz
    dz = -s * lx + c * lz
    return dx, dz, f[_X, b] + dx, f[_Z, b] + dz


@njit(cache=True, error_model="numpy")
def chain_dynamics(
    chain: PlanarChain, q: np.ndarray, v: np.ndarray, D: np.ndarray, C: np.ndarray,
    G: np.ndarray, mJ: np.ndarray, rho: np.ndarray, f: np.ndarray, jac: np.ndarray,
) -> None:  # fmt: skip
    """D(q), C(q, v), G(q) (module docstring), ``mJ = sum_b m_b J_b`` (2, n), base reaction.

    ``rho`` = (F_x, F_z, M_y about the origin) the base must supply at
    ``qdd = 0``. ``f`` (8, n) and ``jac`` (3, n) are scratch.
    """
    n = q.shape[0]
    chain_frames(chain, q, v, f)
    kinds, parents, support = chain.kind, chain.parent, chain.support
    masses, inertias, levers = chain.mass_kg, chain.inertia_yy, chain.lever_xz
    gx = chain.gravity_xz[0]
    gz = chain.gravity_xz[1]
    D[:, :] = 0.0
    C[:] = 0.0
    G[:] = 0.0
    mJ[:, :] = 0.0
    rho[:] = 0.0
    for b in range(n):
        m = masses[b]
        inertia = inertias[b]
        if m == 0.0 and inertia == 0.0:
            continue
        dx, dz, cx, cz = _body_com(levers, f, b)
        w = f[_W, b]
        abx = f[_AX, b] - w * w * dx
        abz = f[_AZ, b] - w * w * dz
        for k in range(n):
            if support[b, k] == 0:
                jac[0, k] = jac[1, k] = jac[2, k] = 0.0
            else:
                jac[0, k], jac[1, k], jac[2, k] = _jacobian_column(kinds, parents, f, k, cx, cz)
        for k in range(n):
            if support[b, k] == 0:
                continue
            # the upper triangle, on the supporting columns only (elsewhere jac is 0): the
            # same terms as the full product (they commute), mirrored below
            for l_ in range(k, n):
                if support[b, l_] != 0:
                    D[k, l_] += m * (jac[0, k] * jac[0, l_] + jac[1, k] * jac[1, l_]) + (
                        inertia * jac[2, k] * jac[2, l_]
                    )
            C[k] += m * (jac[0, k] * abx + jac[1, k] * abz)
            G[k] -= m * (jac[0, k] * gx + jac[1, k] * gz)
            mJ[0, k] += m * jac[0, k]
            mJ[1, k] += m * jac[1, k]
        fbx = m * (abx - gx)
        fbz = m * (abz - gz)
        rho[0] += fbx
        rho[1] += fbz
        rho[2] += cz * fbx - cx * fbz
    for k in range(n):
        for l_ in range(k):
            D[k, l_] = D[l_, k]


@njit(cache=True, error_model="numpy")
def com_x_state(
    chain: PlanarChain, q: np.ndarray, v: np.ndarray, a: np.ndarray, f: np.ndarray,
    jac: np.ndarray,
):  # fmt: skip
    """Horizontal centre of mass of the chain at ``(q, v, a)``: ``(x_c, ẋ_c, ẍ_c, m)``.

    ``m`` is the chain's mass; ``f`` (8, n) and ``jac`` (3, n) are scratch
    (:func:`twistwalk.control.feasible.com_x_state` is the Pinocchio twin).
    """
    chain_frames(chain, q, v, f)
    return com_x_at_frames(chain, v, a, f)


@njit(cache=True, error_model="numpy")
def com_x_at_frames(chain: PlanarChain, v: np.ndarray, a: np.ndarray, f: np.ndarray):
    """:func:`com_x_state` at the frames ``f`` of :func:`chain_frames` at ``(q, v)`` (given)."""
    n = v.shape[0]
    kinds, parents, support = chain.kind, chain.parent, chain.support
    masses, levers = chain.mass_kg, chain.lever_xz
    mx = mvx = max_ = mass = 0.0
    for b in range(n):
        m = masses[b]
        if m == 0.0:
            continue
        dx, dz, cx, cz = _body_com(levers, f, b)
        w = f[_W, b]
        vx = 0.0
        ax = f[_AX, b] - w * w * dx
        for k in range(n):
            if support[b, k] != 0:
                jx, _, _ = _jacobian_column(kinds, parents, f, k, cx, cz)
                vx += jx * v[k]
                ax += jx * a[k]
        mass += m
        mx += m * cx
        mvx += m * vx
        max_ += m * ax
    return mx / mass, mvx / mass, max_ / mass, mass
