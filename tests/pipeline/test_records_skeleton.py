"""The skeleton and corner points of run.npz: Pinocchio's numbers, bit for bit."""

import copy

import numpy as np
import pinocchio as pin
import pytest

from twistwalk.errors import ShapeError
from twistwalk.model.conventions import CONTACT_FRAMES
from twistwalk.pipeline.records import (
    SKELETON_POINTS,
    PlanarPose,
    corner_points,
    planar_joint_poses,
    skeleton_points,
)


def _states(seed, n=400):
    """Random states, wide angles (several turns) and a few exact zeros and signs."""
    rng = np.random.default_rng(seed)
    q9 = rng.uniform(-4.0, 4.0, (n, 9))
    q9[:, 1] = rng.uniform(0.5, 1.2, n)
    q9[:5] = 0.0
    q9[5:10] = -0.0
    return q9


def _pinocchio_points(biped, q9):
    """The stick-figure points straight from Pinocchio, state by state (the reference)."""
    fm = biped.floating_model
    data = fm.createData()
    lever = fm.inertias[1].lever
    out = np.empty((len(q9), len(SKELETON_POINTS), 2))
    for k, q in enumerate(q9):
        pin.framesForwardKinematics(fm, data, q)
        out[k, 0] = data.oMi[1].act(2.0 * lever)[[0, 2]]
        out[k, 1] = data.oMi[1].translation[[0, 2]]
        for col, name in enumerate(SKELETON_POINTS[2:], start=2):
            if name.endswith(("_heel", "_toe")):
                out[k, col] = data.oMf[biped.frame_ids[name]].translation[[0, 2]]
            else:
                out[k, col] = data.oMi[fm.getJointId(name)].translation[[0, 2]]
    return out


def test_skeleton_points_are_pinocchios_bit_for_bit(biped):
    q9 = _states(1)
    got = skeleton_points(biped, q9)
    assert got.shape == (len(q9), len(SKELETON_POINTS), 2)
    assert got.tobytes() == _pinocchio_points(biped, q9).tobytes()  # signs of zero included


def test_corner_positions_and_joint_poses_are_pinocchios_bit_for_bit(biped):
    q9 = _states(2)
    fm = biped.floating_model
    data = fm.createData()
    corners = corner_points(biped, q9)
    poses = planar_joint_poses(fm, q9)
    assert poses[0] is None and len(poses) == fm.njoints
    for k, q in enumerate(q9):
        pin.framesForwardKinematics(fm, data, q)
        for i in range(1, fm.njoints):
            R, t = data.oMi[i].rotation, data.oMi[i].translation
            p = poses[i]
            got = [p.r00[k], p.r02[k], p.r20[k], p.r22[k], p.x_m[k], p.z_m[k]]
            assert np.array([R[0, 0], R[0, 2], R[2, 0], R[2, 2], t[0], t[2]]).tobytes() == (
                np.array(got).tobytes()
            ), (k, i)
        for c, name in enumerate(CONTACT_FRAMES):
            expected = data.oMf[biped.frame_ids[name]].translation[[0, 2]]
            assert corners[k, c].tobytes() == expected.tobytes(), (k, name)


def _rotated_placement_biped(biped):
    """A copy whose left knee sits on a pitched placement: no longer a plain chain."""
    other = copy.copy(biped)
    fm = biped.floating_model.copy()
    jid = fm.getJointId("left_knee")
    placement = fm.jointPlacements[jid].copy()
    placement.rotation = pin.utils.rotate("y", 0.3)
    fm.jointPlacements[jid] = placement
    other.floating_model, other.floating_data = fm, fm.createData()
    return other


def test_a_model_that_is_no_plain_chain_falls_back_to_pinocchio(biped):
    other = _rotated_placement_biped(biped)
    assert planar_joint_poses(other.floating_model, np.zeros((1, 9))) is None
    q9 = _states(3, n=50)
    expected = _pinocchio_points(other, q9)
    assert skeleton_points(other, q9).tobytes() == expected.tobytes()
    assert not np.array_equal(expected, _pinocchio_points(biped, q9))  # the copy differs
    np.testing.assert_array_equal(
        corner_points(other, q9), expected[:, [SKELETON_POINTS.index(n) for n in CONTACT_FRAMES]]
    )


def test_pose_arrays_must_share_one_shape():
    with pytest.raises(ShapeError, match=r"^PlanarPose arrays have shapes \[\(2,\), \(3,\)\]"):
        PlanarPose(np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(3), np.zeros(2))


def test_no_states(biped):
    assert skeleton_points(biped, np.zeros((0, 9))).shape == (0, len(SKELETON_POINTS), 2)
