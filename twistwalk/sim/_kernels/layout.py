"""The kernels' two records: :class:`SimModel` (constants) and :class:`SimData` (state).

Both are NamedTuples of numpy arrays and scalars, which numba passes to the
compiled stages as they are and whose fields the stages read by name (after
MuJoCo's ``mjModel`` / ``mjData``). :class:`SimTrace` holds the per-state and
per-step records of a run. They are built by :mod:`twistwalk.sim.simmodel`.
"""

from __future__ import annotations

from enum import IntEnum
from typing import NamedTuple

import numpy as np

__all__ = ["DYN_WORK_ROWS", "NJ", "NV", "SimData", "SimModel", "SimTrace", "SolverStat"]

#: Velocity dimension of the floating planar model and number of actuated joints.
NV = 9
NJ = 6


class SolverStat(IntEnum):
    """Entries of the per-step contact-solver statistics (:attr:`SimData.stats`)."""

    ITERATIONS = 0
    RESIDUAL = 1
    COMPLEMENTARITY = 2
    CONE = 3
    PENETRATION = 4
    CONVERGED = 5
    CANDIDATES = 6


N_STATS = len(SolverStat)


class SimModel(NamedTuple):
    """Immutable compiled constants of a simulator (never written by the kernels).

    Per column ``j`` of the floating model: ``parent[j]`` (-1 for the world),
    ``kind[j]`` (0 PX, 1 PZ, 2 RY), ``placement_xz[j]`` in the parent frame and
    the body carried by the joint (``body_mass_kg[j]``, ``com_lever_xz[j]``,
    zero on the inner columns of the composite root). Per contact ``i``: the
    column ``contact_col[i]`` of its body, ``contact_offset_xz[i]`` in that
    frame, ``contact_mask[i]`` (1 on the columns of its supporting chain) and
    ``friction[i]``. ``foot_corners[side]`` = (heel, toe) contact indices (-1:
    absent). ``fall_thresholds``: see :meth:`FallDetector.thresholds`. ``theta``:
    the position weight of the integration stage (:attr:`SimOptions.theta`).
    """

    parent: np.ndarray
    kind: np.ndarray
    placement_xz: np.ndarray
    body_mass_kg: np.ndarray
    com_lever_xz: np.ndarray
    gravity_xz: np.ndarray
    contact_col: np.ndarray
    contact_offset_xz: np.ndarray
    contact_mask: np.ndarray
    friction: np.ndarray
    foot_corners: np.ndarray
    fall_thresholds: np.ndarray
    dt_s: float
    theta: float
    contact_margin_m: float
    gap_correction: float
    ground_height_m: float
    pgs_max_iterations: int
    pgs_tolerance: float
    pgs_relaxation: float
    pgs_polish: bool
    pgs_mode_warm_start: bool


class SimData(NamedTuple):
    """Mutable state and work arrays of one run (written by the kernels).

    ``M`` and ``nle`` (``C v + g``) are filled at every state by the planar CRBA /
    RNEA of :func:`twistwalk.sim._kernels.closed_loop.mass_and_bias`, whose
    scratch is ``dyn_work`` (:data:`DYN_WORK_ROWS` rows: C v, g, the chain's
    ``sum m J`` (2 rows), its base reaction, the joint frames (8 rows, also read by
    the external forces' Jacobians), a body Jacobian (3 rows)). ``jacobian`` rows
    ``2i`` / ``2i + 1`` are the normal (z) and tangential (x) rows of contact ``i``.
    ``work`` holds the candidates' problem ``Y = L^-1 J^T``, ``W``, ``c``, ``p``, ``u``, ``mu`` (see
    :func:`twistwalk.sim._kernels.stages.problem_views`); ``scratch`` (floats) and
    ``scratch_i`` (integers) the contact solver's scratch (sizes:
    :func:`twistwalk.sim._kernels.stages.scratch_sizes`), so that a step allocates nothing.
    """

    q: np.ndarray
    v: np.ndarray
    force: np.ndarray
    external_force: np.ndarray
    v_free: np.ndarray
    tmp: np.ndarray
    frame_x: np.ndarray
    frame_z: np.ndarray
    frame_pitch: np.ndarray
    M: np.ndarray
    nle: np.ndarray
    chol_L: np.ndarray
    chol_inv_diag: np.ndarray
    impulse: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    gap: np.ndarray
    jacobian: np.ndarray
    active: np.ndarray
    mode: np.ndarray
    candidates: np.ndarray
    work: np.ndarray
    foot_anchor_x: np.ndarray
    foot_pitch: np.ndarray
    foot_slip: np.ndarray
    stats: np.ndarray
    dyn_work: np.ndarray
    scratch: np.ndarray
    scratch_i: np.ndarray


#: Rows of :attr:`SimData.dyn_work` (each of length NV).
DYN_WORK_ROWS = 16


class SimTrace(NamedTuple):
    """Records of a run: per state (``n + 1`` rows, NaN until written) and per step (``n``)."""

    q9: np.ndarray
    v9: np.ndarray
    corner_position: np.ndarray
    corner_velocity: np.ndarray
    kinetic_energy: np.ndarray
    potential_energy: np.ndarray
    foot_slip: np.ndarray
    torque: np.ndarray
    impulse: np.ndarray
    stats: np.ndarray
    mode: np.ndarray

    @classmethod
    def empty(cls, n_steps: int, n_contacts: int) -> SimTrace:
        """Allocate the records of a run of ``n_steps`` steps with ``n_contacts`` contacts."""
        s, m = n_steps + 1, n_contacts
        return cls(
            q9=np.full((s, NV), np.nan),
            v9=np.full((s, NV), np.nan),
            corner_position=np.full((s, m, 2), np.nan),
            corner_velocity=np.full((s, m, 2), np.nan),
            kinetic_energy=np.full(s, np.nan),
            potential_energy=np.full(s, np.nan),
            foot_slip=np.full((s, 2), np.nan),
            torque=np.zeros((n_steps, NJ)),
            impulse=np.zeros((n_steps, m, 2)),
            stats=np.zeros((n_steps, N_STATS)),
            mode=np.full((n_steps, m), -1, dtype=np.int8),
        )
