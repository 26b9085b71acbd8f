"""The facts the stages read from a description instead of naming one robot's joints."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from twistwalk.errors import ParameterError
from twistwalk.robots import HIP_POINT, get_robot
from twistwalk.robots.declarations import BIPED7, RABBIT


def test_role_names_replace_the_side():
    assert BIPED7.role_name("swing", "left_toe") == "swing_toe"
    assert BIPED7.role_name("stance", "right_foot") == "stance_foot"
    assert RABBIT.role_name("swing", "right_knee") == "swing_knee"
    with pytest.raises(ParameterError, match="role='lead'"):
        BIPED7.role_name("lead", "left_toe")
    with pytest.raises(ParameterError, match="no leg joint, link or frame 'torso'"):
        BIPED7.role_name("stance", "torso")


def test_stance_indices_of_joint_roles():
    assert BIPED7.stance_index("stance", "knee") == 1
    assert BIPED7.stance_index("swing", "knee") == 4
    assert BIPED7.stance_index("swing", "ankle") == 5
    assert RABBIT.stance_index("stance", "hip") == 1
    assert RABBIT.stance_index("swing", "knee") == 4
    with pytest.raises(ParameterError, match="no 'ankle' joint"):
        RABBIT.stance_index("stance", "ankle")


def test_root_pitch_is_the_declared_sum():
    assert BIPED7.root_pitch_indices == (0, 1, 2)
    assert RABBIT.root_pitch_indices == (0,)
    with pytest.raises(ParameterError, match="declare root_pitch_sum"):
        dataclasses.replace(BIPED7, root_pitch_sum=())
    with pytest.raises(ParameterError, match=r"root_pitch_sum \['pitch'\]"):
        dataclasses.replace(BIPED7, root_pitch_sum=("pitch",))


def test_biped7_root_pitch_matches_the_model():
    """The declared sum is the torso pitch of the 9-DOF state the model builds."""
    from twistwalk.model import load_biped

    biped = load_biped()
    q = np.random.default_rng(5).normal(0.0, 0.3, 6)
    q9, _ = biped.stance_to_floating(q, np.zeros(6), "right")
    assert q9[2] == pytest.approx(sum(q[i] for i in BIPED7.root_pitch_indices), abs=1e-15)
    _, _, _, foot_pitch = biped.floating_to_stance(q9, np.zeros(9), "right")
    assert foot_pitch == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("decl", [BIPED7, RABBIT], ids=lambda d: d.name)
def test_relabel_permutation_is_the_matrix(decl):
    index, sign = decl.relabel_permutation
    q = np.random.default_rng(1).normal(size=len(decl.stance_coordinates))
    np.testing.assert_array_equal(np.array(sign) * q[list(index)], np.array(decl.relabel) @ q)


def test_a_relabel_that_mixes_coordinates_is_refused():
    c, s = np.cos(0.3), np.sin(0.3)
    reflection = np.eye(6)
    reflection[:2, :2] = [[c, s], [s, -c]]  # R R = I, but not a signed permutation
    with pytest.raises(ParameterError, match="one \\+1 or -1 in each row"):
        dataclasses.replace(BIPED7, relabel=tuple(map(tuple, reflection)))


def test_stance_points_and_their_frames():
    from twistwalk.model.biped import STANCE_POINTS

    robot = get_robot("biped7")
    assert robot.stance_points == STANCE_POINTS
    assert STANCE_POINTS == (
        "stance_heel", "stance_toe", "swing_heel", "swing_toe", "swing_ankle", HIP_POINT,
    )  # fmt: skip
    assert robot.stance_point_frames("right") == (
        "right_heel", "right_toe", "left_heel", "left_toe", "left_foot", "torso",
    )  # fmt: skip
    assert RABBIT.stance_points == ("stance_foot_point", "swing_foot_point", "swing_knee", "hip")
    assert RABBIT.stance_point_frames("left") == ("left_foot_point", "right_foot_point",
                                                  "right_tibia", "torso")  # fmt: skip


def test_biped7_stance_points_are_the_models_frames():
    """Each stance point sits where its floating-model frame is (same state, both models)."""
    from twistwalk.model import load_biped

    biped = load_biped()
    q = np.random.default_rng(2).normal(0.0, 0.3, 6)
    for side in ("left", "right"):
        kin = biped.stance_kinematics(q, None, side)
        q9, _ = biped.stance_to_floating(q, np.zeros(6), side)
        biped.floating_points(q9)  # updates every frame's placement
        fd = biped.floating_data
        for point, frame in zip(
            BIPED7.stance_points, BIPED7.stance_point_frames(side), strict=True
        ):
            where = fd.oMf[biped.frame_ids[frame]].translation[[0, 2]]
            np.testing.assert_allclose(kin[point].position_m, where, atol=1e-12)


def test_stance_points_by_role():
    pts = BIPED7.points
    assert (pts.swing_heel, pts.swing_toe, pts.stance_toe) == ("swing_heel", "swing_toe",
                                                               "stance_toe")  # fmt: skip
    assert (pts.swing_foot, pts.hip) == ("swing_ankle", HIP_POINT)
    assert [pts.index(n) for n in pts.names] == list(range(6))
    with pytest.raises(ParameterError, match="'swing_knee' is not a stance point"):
        pts.index("swing_knee")
    with pytest.raises(ParameterError, match="point feet"):
        _ = RABBIT.points.swing_heel
    with pytest.raises(ParameterError, match="repeat a name"):
        dataclasses.replace(pts, swing_foot="hip")


def test_floating_leg_swap_exchanges_the_legs_joints():
    assert RABBIT.floating_leg_swap == (0, 1, 2, 5, 6, 3, 4)
    assert BIPED7.floating_leg_swap == (0, 1, 2, 6, 7, 8, 3, 4, 5)
    names = ("x", "z", "pitch", *BIPED7.joints)
    swapped = [names[i] for i in BIPED7.floating_leg_swap]
    assert swapped[3:] == ["right_hip", "right_knee", "right_ankle", "left_hip", "left_knee",
                           "left_ankle"]  # fmt: skip
    lame = dataclasses.replace(
        RABBIT,
        joints=("left_hip", "left_knee", "right_hip", "right_ankle"),
        actuated=(),
        legs=(RABBIT.legs[0], dataclasses.replace(RABBIT.legs[1], joints=("right_hip",
                                                                          "right_ankle"))),
    )  # fmt: skip
    with pytest.raises(ParameterError, match="'left_knee' has no twin in the right leg"):
        _ = lame.floating_leg_swap
