"""Building the compiled constants (:class:`SimModel`) and state (:class:`SimData`) of a run.

:func:`build_sim_model` reads the planar kinematic constants off the floating
Pinocchio model and checks the compiled kinematics against Pinocchio
(:func:`check_kinematics`); :func:`new_sim_data` allocates one run's state.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from twistwalk.errors import ModelError, SimulationError
from twistwalk.model.conventions import CONTACT_FRAMES, SIDES
from twistwalk.sim._kernels.kinematics import joint_frames, point_kinematics
from twistwalk.sim._kernels.layout import DYN_WORK_ROWS, N_STATS, NV, SimData, SimModel
from twistwalk.sim._kernels.modes import NONE
from twistwalk.sim._kernels.stages import problem_size, scratch_sizes
from twistwalk.sim.options import SimOptions

__all__ = ["build_sim_model", "check_kinematics", "new_sim_data"]


def _joint_constants(mdl: pin.Model) -> dict[str, np.ndarray]:
    """Per-column parent, kind, placement, body mass and CoM lever (see :class:`SimModel`)."""
    parent = np.zeros(NV, dtype=np.int64)
    kind = np.zeros(NV, dtype=np.int64)
    placement = np.zeros((NV, 2))
    mass = np.zeros(NV)
    lever = np.zeros((NV, 2))
    for jid in range(1, mdl.njoints):
        i0, nv = mdl.idx_vs[jid], mdl.nvs[jid]
        par = mdl.parents[jid]
        parent_col = mdl.idx_vs[par] + mdl.nvs[par] - 1 if par > 0 else -1
        pl = mdl.jointPlacements[jid]
        if not np.allclose(pl.rotation, np.eye(3), atol=1e-12):
            raise ModelError(f"joint {mdl.names[jid]!r} has a rotated placement")
        # the root is the composite PX.PZ.RY of Biped, the other joints RY
        kinds = (0, 1, 2) if nv == 3 else (2,)
        for k in range(nv):
            col = i0 + k
            parent[col] = parent_col if k == 0 else col - 1
            kind[col] = kinds[k]
            if k == 0:
                placement[col] = (pl.translation[0], pl.translation[2])
        inertia = mdl.inertias[jid]
        last = i0 + nv - 1
        mass[last] = inertia.mass
        lever[last] = (inertia.lever[0], inertia.lever[2])
    return {
        "parent": parent,
        "kind": kind,
        "placement_xz": placement,
        "body_mass_kg": mass,
        "com_lever_xz": lever,
    }


def _contact_constants(mdl: pin.Model, frames: tuple[str, ...]) -> dict[str, np.ndarray]:
    """Per-contact body column, offset and chain mask; the feet's corner indices."""
    for name in frames:
        if not isinstance(name, str) or not mdl.existFrame(name):
            raise SimulationError(
                f"at step 0 (t = 0 s): unknown contact frame {name!r}; the floating model "
                f"has e.g. {list(CONTACT_FRAMES)}",
                step=0,
                time_s=0.0,
            )
    m = len(frames)
    cols = np.zeros(m, dtype=np.int64)
    masks = np.zeros((m, NV))
    offsets = np.zeros((m, 2))
    for i, name in enumerate(frames):
        frame = mdl.frames[mdl.getFrameId(name)]
        jid = frame.parentJoint
        if jid == 0:
            raise ModelError(f"contact frame {name!r} is fixed to the world, not to a body")
        cols[i] = mdl.idx_vs[jid] + mdl.nvs[jid] - 1
        for s in mdl.supports[jid]:
            if s > 0:
                masks[i, mdl.idx_vs[s] : mdl.idx_vs[s] + mdl.nvs[s]] = 1.0
        t = frame.placement.translation
        offsets[i] = (t[0], t[2])
    feet = np.full((2, 2), -1, dtype=np.int64)
    for s, side in enumerate(SIDES):
        for c, corner in enumerate(("heel", "toe")):
            if f"{side}_{corner}" in frames:
                feet[s, c] = frames.index(f"{side}_{corner}")
    return {"contact_col": cols, "contact_offset_xz": offsets, "contact_mask": masks,
            "foot_corners": feet}  # fmt: skip


def build_sim_model(mdl: pin.Model, options: SimOptions) -> SimModel:
    """Build the compiled constants of ``mdl`` (the floating model, gravity set) and ``options``."""
    if mdl.nq != NV or mdl.nv != NV:
        raise ModelError(f"the floating model has nq = {mdl.nq}, nv = {mdl.nv}; expected 9")
    contacts = _contact_constants(mdl, options.contact_frames)
    det = options.fall_detector
    thresholds = (
        det.thresholds() if det is not None else np.array([-np.inf, np.inf, np.inf, np.inf])
    )
    return SimModel(
        **_joint_constants(mdl),
        gravity_xz=np.array(options.gravity_m_s2),
        **contacts,
        friction=np.full(len(options.contact_frames), options.friction_coefficient),
        fall_thresholds=thresholds,
        dt_s=options.dt_s,
        theta=options.theta,
        contact_margin_m=options.contact_margin_m,
        gap_correction=options.gap_correction,
        ground_height_m=options.ground_height_m,
        pgs_max_iterations=options.pgs_max_iterations,
        pgs_tolerance=options.pgs_tolerance,
        pgs_relaxation=options.pgs_relaxation,
        pgs_polish=options.pgs_polish,
        pgs_mode_warm_start=options.pgs_mode_warm_start,
    )


def new_sim_data(model: SimModel) -> SimData:
    """Fresh state of one run (``M`` and ``nle`` filled by the loop at every state).

    The run loop uses :func:`twistwalk.sim._kernels.packed.new_packed_data` (the same
    record, made of views of two flat buffers).
    """
    m = model.contact_col.shape[0]
    n_float, n_int = scratch_sizes(m)
    return SimData(
        q=np.zeros(NV), v=np.zeros(NV), force=np.zeros(NV), external_force=np.zeros(NV),
        v_free=np.zeros(NV), tmp=np.zeros(NV), frame_x=np.zeros(NV), frame_z=np.zeros(NV),
        frame_pitch=np.zeros(NV), M=np.zeros((NV, NV)), nle=np.zeros(NV), chol_L=np.zeros((NV, NV)),
        chol_inv_diag=np.zeros(NV), impulse=np.zeros((m, 2)), position=np.zeros((m, 2)),
        velocity=np.zeros((m, 2)), gap=np.zeros(m), jacobian=np.zeros((2 * m, NV)),
        active=np.zeros(m, dtype=np.int64), mode=np.full(m, NONE, dtype=np.int64),
        candidates=np.zeros(m, dtype=np.int64), work=np.zeros(problem_size(m)),
        foot_anchor_x=np.full(2, np.nan), foot_pitch=np.zeros(2), foot_slip=np.zeros(2),
        stats=np.zeros(N_STATS), dyn_work=np.zeros((DYN_WORK_ROWS, NV)),
        scratch=np.zeros(n_float), scratch_i=np.zeros(n_int, dtype=np.int64),
    )  # fmt: skip


def check_kinematics(
    mdl: pin.Model, data: pin.Data, model: SimModel, frames: tuple[str, ...]
) -> bool:
    """Compare the compiled planar kinematics with Pinocchio's at a random state.

    Contact point positions, Jacobians and velocities, and the potential
    energy (raises :class:`~twistwalk.errors.ModelError` on a disagreement).
    Returns whether Pinocchio's CRBA fills the whole mass matrix (else the
    simulator symmetrises it).
    """
    rng = np.random.default_rng(12345)
    q = rng.uniform(-0.6, 0.6, NV)
    v = rng.uniform(-2.0, 2.0, NV)
    d = new_sim_data(model)
    pe = joint_frames(q, model, d.frame_x, d.frame_z, d.frame_pitch)
    point_kinematics(v, model, d.frame_x, d.frame_z, d.frame_pitch, d.position, d.velocity,
                     d.gap, d.jacobian)  # fmt: skip
    pin.computeAllTerms(mdl, data, q, v)
    pin.updateFramePlacements(mdl, data)
    if not math.isclose(pe, data.potential_energy, rel_tol=1e-12, abs_tol=1e-12):
        raise ModelError(
            f"planar potential energy {pe} disagrees with Pinocchio's "
            f"{data.potential_energy} (the model is not a planar x-z chain)"
        )
    for i, name in enumerate(frames):
        fid = mdl.getFrameId(name)
        J6 = pin.getFrameJacobian(mdl, data, fid, pin.LOCAL_WORLD_ALIGNED)
        ok = (
            np.allclose(d.position[i], data.oMf[fid].translation[[0, 2]], atol=1e-10)
            and np.allclose(d.jacobian[2 * i : 2 * i + 2], J6[[2, 0], :], atol=1e-10)
            and np.allclose(d.velocity[i], (J6 @ v)[[0, 2]], atol=1e-10)
            and float(np.abs(J6[[1, 3, 5], :]).max()) < 1e-12
        )
        if not ok:
            raise ModelError(
                f"contact frame {name!r}: the planar point kinematics disagree with "
                "Pinocchio's (the model is not a planar x-z chain of y rotations)"
            )
    data.M[:] = 0.0
    pin.crba(mdl, data, q)
    return bool(np.allclose(data.M, data.M.T, atol=0.0))
