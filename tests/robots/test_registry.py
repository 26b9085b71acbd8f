"""The robot registry: both robots described from their URDFs, bad declarations refused."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from twistwalk.errors import ModelError, ParameterError
from twistwalk.robots import (
    DEFAULT_ROBOT,
    Leg,
    UnknownRobotError,
    describe,
    get_robot,
    robot_names,
)
from twistwalk.robots.declarations import BIPED7, RABBIT


def test_both_robots_are_registered_and_read_from_their_urdfs():
    assert robot_names() == ("biped7", "rabbit")
    assert DEFAULT_ROBOT == "biped7"
    biped, rabbit = get_robot("biped7"), get_robot("rabbit")
    assert biped.nq == 9 and rabbit.nq == 7
    assert biped.contact_frames == ("left_heel", "left_toe", "right_heel", "right_toe")
    assert rabbit.contact_frames == ("left_foot_point", "right_foot_point")
    assert biped.fully_actuated_stance and not rabbit.fully_actuated_stance
    assert biped.torque_limit_Nm == (150.0,) * 6 and rabbit.torque_limit_Nm == (150.0,) * 4
    assert get_robot("rabbit") is rabbit  # read once


def test_biped7_description_is_the_one_the_model_uses():
    from twistwalk.model import load_biped
    from twistwalk.model.conventions import CONTACT_FRAMES, URDF_JOINTS, relabel

    robot, biped = get_robot("biped7"), load_biped()
    assert URDF_JOINTS == robot.joints and CONTACT_FRAMES == robot.contact_frames
    fm = biped.floating_model
    assert [fm.names[j] for j in range(2, fm.njoints)] == list(robot.joints)
    np.testing.assert_array_equal(biped.torque_limit_Nm, robot.torque_limit_Nm)
    q = np.random.default_rng(3).normal(size=6)
    np.testing.assert_array_equal(relabel(q), robot.relabel_matrix @ q)


def test_rabbit_description_is_the_one_its_model_uses():
    from twistwalk.hzd import model as hzd_model

    robot = get_robot("rabbit")
    assert hzd_model.JOINT_NAMES == robot.joints
    assert hzd_model.FOOT_FRAMES == robot.contact_frames
    np.testing.assert_array_equal(hzd_model.RELABEL, robot.relabel_matrix)
    pm = hzd_model.RabbitModel().pin_model  # the joint order Pinocchio reads from the URDF
    assert [pm.names[j] for j in range(2, pm.njoints)] == list(robot.joints)
    assert all(pm.existFrame(f) for f in robot.contact_frames)
    assert robot.unactuated_stance == ("pitch_torso",)
    # the relabelling swaps the legs' joint pairs and keeps the torso pitch
    names = robot.stance_coordinates
    swapped = [names[i] for i in np.argmax(robot.relabel_matrix, axis=1)]
    assert swapped == ["pitch_torso", "swing_hip", "swing_knee", "stance_hip", "stance_knee"]


def test_an_unknown_robot_says_so_in_one_line():
    with pytest.raises(UnknownRobotError) as info:
        get_robot("atlas", where="simulate")
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith("simulate: unknown robot 'atlas'")
    assert "biped7, rabbit" in message and "--robot" in message
    assert isinstance(info.value, ParameterError) and isinstance(info.value, ValueError)
    assert info.value.known == ("biped7", "rabbit")


@pytest.mark.parametrize(
    "change, words",
    [
        ({"actuated": ("left_hip", "left_elbow")}, "actuated joints ['left_elbow']"),
        ({"foot_kind": "round"}, "foot_kind='round'"),
        (
            {
                "legs": tuple(
                    Leg(g.side, g.joints, g.links, g.contact_frames[:1]) for g in BIPED7.legs
                )
            },
            "2 contact frame",
        ),
        ({"legs": tuple(reversed(BIPED7.legs))}, "left leg, then the right"),
        (
            {
                "legs": (
                    BIPED7.legs[0],
                    Leg("right", ("right_hip",), ("right_femur",), BIPED7.legs[1].contact_frames),
                )
            },
            "legs' joints",
        ),
        ({"unactuated_stance": ("torso_roll",)}, "unactuated ['torso_roll']"),
        ({"relabel": tuple(tuple(1.0 for _ in range(6)) for _ in range(6))}, "R R = I"),
        ({"relabel": ((1.0,),)}, "relabel has shape (1, 1)"),
    ],
)
def test_a_bad_declaration_is_refused(change, words):
    with pytest.raises(ParameterError, match=None) as info:
        dataclasses.replace(BIPED7, **change)
    assert words in str(info.value)


def test_a_urdf_that_lacks_a_declared_part_is_refused(tmp_path):
    urdf = get_robot("rabbit").urdf_path.read_text()
    bad = tmp_path / "rabbit.urdf"
    bad.write_text(urdf.replace('name="right_knee"', 'name="right_elbow"'))
    with pytest.raises(ModelError, match="joint 'right_knee' is missing"):
        describe(RABBIT, bad)
    bad.write_text(urdf.replace('<axis xyz="0 1 0"/>', '<axis xyz="1 0 0"/>', 1))
    with pytest.raises(ModelError, match="expected \\[0, 1, 0\\]"):
        describe(RABBIT, bad)
    with pytest.raises(ModelError, match="does not exist"):
        describe(RABBIT, tmp_path / "none.urdf")
