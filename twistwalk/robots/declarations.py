"""The registered robots' declarations: the seven-link biped and RABBIT.

Each is the part of a robot's description its URDF does not hold (see
:class:`~twistwalk.robots.description.RobotDeclaration`); the rest is read from the
URDF when the robot is described.
"""

from __future__ import annotations

from twistwalk.robots.description import Leg, RobotDeclaration

__all__ = ["BIPED7", "RABBIT"]


def _antidiagonal(n: int, sign: float) -> tuple[tuple[float, ...], ...]:
    return tuple(tuple(sign if j == n - 1 - i else 0.0 for j in range(n)) for i in range(n))


#: The fully actuated seven-link biped with flat feet (the paper's robot).
BIPED7 = RobotDeclaration(
    name="biped7",
    urdf_file="biped7.urdf",
    joints=("left_hip", "left_knee", "left_ankle", "right_hip", "right_knee", "right_ankle"),
    actuated=("left_hip", "left_knee", "left_ankle", "right_hip", "right_knee", "right_ankle"),
    foot_kind="flat",
    root_link="torso",
    legs=tuple(
        Leg(
            side,
            (f"{side}_hip", f"{side}_knee", f"{side}_ankle"),
            (f"{side}_femur", f"{side}_tibia", f"{side}_foot"),
            (f"{side}_heel", f"{side}_toe"),
        )
        for side in ("left", "right")
    ),
    stance_coordinates=(
        "stance_ankle",
        "stance_knee",
        "stance_hip",
        "swing_hip",
        "swing_knee",
        "swing_ankle",
    ),  # fmt: skip
    unactuated_stance=(),
    # q' = -flip(q): each coordinate is a relative angle read from the other foot
    relabel=_antidiagonal(6, -1.0),
    # the stance leg's relative angles add up to the torso's pitch over a flat foot
    root_pitch_sum=("stance_ankle", "stance_knee", "stance_hip"),
    summary="seven links, six motors, flat feet (heel and toe corners): fully actuated",
)

#: RABBIT: five links, four motors, point feet (under-actuated by one degree).
RABBIT = RobotDeclaration(
    name="rabbit",
    urdf_file="rabbit.urdf",
    joints=("left_hip", "left_knee", "right_hip", "right_knee"),
    actuated=("left_hip", "left_knee", "right_hip", "right_knee"),
    foot_kind="point",
    root_link="torso",
    legs=tuple(
        Leg(
            side,
            (f"{side}_hip", f"{side}_knee"),
            (f"{side}_femur", f"{side}_tibia"),
            (f"{side}_foot_point",),
        )
        for side in ("left", "right")
    ),
    stance_coordinates=("pitch_torso", "stance_hip", "stance_knee", "swing_hip", "swing_knee"),
    unactuated_stance=("pitch_torso",),
    # only the two legs' joint pairs swap; the torso pitch stays
    relabel=(
        (1.0, 0.0, 0.0, 0.0, 0.0),
        (0.0, 0.0, 0.0, 1.0, 0.0),
        (0.0, 0.0, 0.0, 0.0, 1.0),
        (0.0, 1.0, 0.0, 0.0, 0.0),
        (0.0, 0.0, 1.0, 0.0, 0.0),
    ),
    root_pitch_sum=("pitch_torso",),
    summary="five links, four motors, point feet: under-actuated by one degree (RABBIT)",
)
