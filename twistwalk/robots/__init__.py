"""Robot descriptions: one object per robot, read from its URDF and a small declaration.

``get_robot("biped7")`` and ``get_robot("rabbit")`` return a
:class:`~twistwalk.robots.description.RobotDescription`: the joint order, the
actuated and unactuated coordinates, the feet and their contact frames, the
stance coordinates and their relabelling at impact, the torque limits.
"""

from __future__ import annotations

from twistwalk.robots.description import (
    BASE_COORDINATES,
    FOOT_KINDS,
    HIP_POINT,
    LEG_ROLES,
    Leg,
    RobotDeclaration,
    RobotDescription,
    StancePoints,
    describe,
)
from twistwalk.robots.registry import (
    DEFAULT_ROBOT,
    UnknownRobotError,
    get_robot,
    robot_names,
    urdf_path_of,
)

__all__ = [
    "BASE_COORDINATES",
    "DEFAULT_ROBOT",
    "FOOT_KINDS",
    "HIP_POINT",
    "LEG_ROLES",
    "Leg",
    "RobotDeclaration",
    "RobotDescription",
    "StancePoints",
    "UnknownRobotError",
    "describe",
    "get_robot",
    "robot_names",
    "urdf_path_of",
]
