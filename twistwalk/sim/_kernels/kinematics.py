"""Planar kinematics of the floating biped: joint frames, contact points, energies.

Checked against Pinocchio when a :class:`~twistwalk.sim._kernels.layout.SimModel`
is built (:func:`twistwalk.sim.simmodel.check_kinematics`).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from twistwalk.control._kernels.dynamics import cos_sin
from twistwalk.model.feet import point_in_world
from twistwalk.sim._kernels.layout import SimModel

__all__ = ["joint_frames", "kinetic_energy", "point_kinematics", "trajectory_corners"]


@njit(cache=True, error_model="numpy", inline="always")
def joint_frames(
    q: np.ndarray, model: SimModel, fx: np.ndarray, fz: np.ndarray, fth: np.ndarray
) -> float:
    """Planar forward kinematics of the joint frames; returns the potential energy.

    Column ``j`` (``model.parent``, ``kind``: 0 = PX, 1 = PZ, 2 = RY,
    ``placement_xz`` in the parent frame) gets its frame's origin
    ``(fx[j], fz[j])`` and absolute pitch ``fth[j]`` (frame rotations are pure
    pitch, placements pure translations: checked against Pinocchio). The
    potential energy is that of the bodies' CoMs in ``model.gravity_xz``.
    """
    n = q.shape[0]
    parents, kinds, placement = model.parent, model.kind, model.placement_xz
    masses, levers = model.body_mass_kg, model.com_lever_xz
    gx = model.gravity_xz[0]
    gz = model.gravity_xz[1]
    pe = 0.0
    for j in range(n):
        parent = parents[j]
        if parent < 0:
            x, z, th = 0.0, 0.0, 0.0
        else:
            x, z, th = fx[parent], fz[parent], fth[parent]
        ct, st = cos_sin(th)
        tx = placement[j, 0]
        tz = placement[j, 1]
        kind = kinds[j]
        if kind == 0:
            tx += q[j]
        elif kind == 1:
            tz += q[j]
        else:
            th = th + q[j]
        x += ct * tx + st * tz
        z += -st * tx + ct * tz
        fx[j] = x
        fz[j] = z
        fth[j] = th
        mass = masses[j]
        if mass != 0.0:
            cx, cz = point_in_world(x, z, th, levers[j, 0], levers[j, 1])
            pe -= mass * (gx * cx + gz * cz)
    return pe


@njit(cache=True, error_model="numpy", inline="always")
def point_kinematics(
    v: np.ndarray, model: SimModel, fx: np.ndarray, fz: np.ndarray, fth: np.ndarray,
    position: np.ndarray, velocity: np.ndarray, gap: np.ndarray, jacobian: np.ndarray,
) -> None:  # fmt: skip
    """Contact point positions, velocities, gaps and Jacobians at the joint frames' state.

    Needs the frames of :func:`joint_frames`. Contact ``i`` is fixed at
    ``model.contact_offset_xz[i]`` in the frame of column
    ``model.contact_col[i]`` (:func:`twistwalk.model.feet.point_in_world`).
    Column ``j`` of its chain moves it by ``R(th_parent) e`` (prismatic, axis
    ``e``) or by ``w x (r - r_j)`` (revolute about +y at ``r_j``). Jacobian
    rows (normal z, tangential x) go to ``jacobian[2i]``, ``jacobian[2i + 1]``.
    """
    cols, offsets, masks = model.contact_col, model.contact_offset_xz, model.contact_mask
    parents, kinds = model.parent, model.kind
    m = cols.shape[0]
    n = v.shape[0]
    ground_z = model.ground_height_m
    for i in range(m):
        c = cols[i]
        px, pz = point_in_world(fx[c], fz[c], fth[c], offsets[i, 0], offsets[i, 1])
        position[i, 0] = px
        position[i, 1] = pz
        gap[i] = pz - ground_z
        vx = 0.0
        vz = 0.0
        for j in range(n):
            if masks[i, j] == 0.0:
                jacobian[2 * i, j] = 0.0
                jacobian[2 * i + 1, j] = 0.0
                continue
            kind = kinds[j]
            if kind == 2:
                jx = pz - fz[j]
                jz = fx[j] - px
            else:
                parent = parents[j]
                tp = fth[parent] if parent >= 0 else 0.0
                c, s = cos_sin(tp)
                if kind == 0:
                    jx = c
                    jz = -s
                else:
                    jx = s
                    jz = c
            jacobian[2 * i, j] = jz
            jacobian[2 * i + 1, j] = jx
            vx += jx * v[j]
            vz += jz * v[j]
        velocity[i, 0] = vx
        velocity[i, 1] = vz


@njit(cache=True, error_model="numpy", inline="always")
def kinetic_energy(M: np.ndarray, v: np.ndarray) -> float:
    """``v^T M v / 2`` from the upper triangle of ``M``."""
    n = v.shape[0]
    ke = 0.0
    for a in range(n):
        s_ = M[a, a] * v[a]
        for b in range(a + 1, n):
            s_ += 2.0 * M[a, b] * v[b]
        ke += v[a] * s_
    return 0.5 * ke


@njit(cache=True, error_model="numpy")
def trajectory_corners(
    q9: np.ndarray, v9: np.ndarray, model: SimModel, position: np.ndarray, velocity: np.ndarray
) -> None:
    """Contact point positions and velocities of every state of a trajectory, in one call.

    ``q9``, ``v9``: (n, 9); ``position``, ``velocity``: (n, m, 2), filled by
    :func:`joint_frames` and :func:`point_kinematics` at each state (the second
    engine records the corners with the own engine's definition).
    """
    nv = q9.shape[1]
    m = model.contact_col.shape[0]
    fx, fz, fth = np.zeros(nv), np.zeros(nv), np.zeros(nv)
    gap, jac = np.zeros(m), np.zeros((2 * m, nv))
    for k in range(q9.shape[0]):
        joint_frames(q9[k], model, fx, fz, fth)
        point_kinematics(v9[k], model, fx, fz, fth, position[k], velocity[k], gap, jac)
