"""The figures and the stick figure take a robot's names from its description (issue 22)."""

import dataclasses

import numpy as np

from tests.viz.test_figure_pixels import synthetic_run
from twistwalk.robots import get_robot
from twistwalk.robots.declarations import BIPED7
from twistwalk.robots.description import Leg
from twistwalk.viz.plots import paper_corners, plot_torques
from twistwalk.viz.skeleton import skeleton_point_names, skeleton_segments


def _renamed():
    """BIPED7 with other joint, link, frame and stance names (the same shape of robot)."""
    legs = tuple(
        Leg(s, (f"{s}_j1", f"{s}_j2", f"{s}_j3"), (f"{s}_a", f"{s}_b", f"{s}_c"),
            (f"{s}_back", f"{s}_front"))
        for s in ("left", "right")
    )  # fmt: skip
    joints = tuple(j for leg in legs for j in leg.joints)
    stance = tuple(f"c{i}" for i in range(6))
    renamed = dict(zip(BIPED7.stance_coordinates, stance, strict=True))
    pitch = tuple(renamed[c] for c in BIPED7.root_pitch_sum)
    return dataclasses.replace(BIPED7, joints=joints, actuated=joints, legs=legs,
                               stance_coordinates=stance, root_pitch_sum=pitch)  # fmt: skip


def test_the_biped_keeps_the_papers_names_and_order():
    robot = get_robot()
    assert [c.label for c in paper_corners(robot)] == [
        "P1 (right toe)", "P2 (right heel)", "P3 (left toe)", "P4 (left heel)",
    ]  # fmt: skip
    assert [(c.style, c.color) for c in paper_corners(robot)] == [
        ("-", "tab:red"), ("--", "tab:red"), ("-", "tab:blue"), ("--", "tab:blue"),
    ]  # fmt: skip
    assert [robot.contact_frames[c.column] for c in paper_corners(robot)] == [
        "right_toe", "right_heel", "left_toe", "left_heel",
    ]  # fmt: skip
    assert skeleton_point_names(robot) == (
        "torso_mark", "hip", "left_knee", "left_ankle", "left_heel", "left_toe",
        "right_knee", "right_ankle", "right_heel", "right_toe",
    )  # fmt: skip
    assert skeleton_segments(robot) == (
        (0, 1, 0), (1, 2, 0), (2, 3, 0), (3, 4, 0), (4, 5, 0), (5, 3, 0),
        (1, 6, 1), (6, 7, 1), (7, 8, 1), (8, 9, 1), (9, 7, 1),
    )  # fmt: skip


def test_another_robots_names_come_from_its_description(tmp_path, monkeypatch):
    robot = _renamed()
    assert [c.label for c in paper_corners(robot)] == [
        "P1 (right front)", "P2 (right back)", "P3 (left front)", "P4 (left back)",
    ]  # fmt: skip
    assert skeleton_point_names(robot)[2:6] == ("left_j2", "left_j3", "left_back", "left_front")
    titles = []
    from matplotlib.axes import Axes

    original = Axes.set_title
    monkeypatch.setattr(
        Axes, "set_title", lambda ax, text, **kw: titles.append(text) or original(ax, text, **kw)
    )
    run = synthetic_run(n=400)
    plot_torques(run, tmp_path / "t.png", robot=robot)
    assert titles == list(robot.stance_coordinates)
    assert np.asarray(run["torque_stance_Nm"]).shape[1] == len(titles)
