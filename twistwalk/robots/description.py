"""One robot's facts in one object: :class:`RobotDescription`.

A description is a small declaration (:class:`RobotDeclaration`: the joint order,
which joints have motors, the feet and their contact frames, the stance
coordinates and their relabelling at impact) joined with what the robot's URDF
says (the joints' types, axes and torque limits, the frames' existence), read and
checked once by :func:`describe`. Every fact a stage needs about a robot comes
from here; a stage never names a joint of one robot.

Frames and conventions shared by every registered robot: the sagittal plane, x
forward, z up, every joint a revolute about +y; the floating model's root is the
planar ``(x, z, pitch)`` of the URDF's root link (:data:`BASE_COORDINATES`).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from twistwalk.errors import ModelError, ParameterError

__all__ = [
    "BASE_COORDINATES",
    "FOOT_KINDS",
    "HIP_POINT",
    "LEG_ROLES",
    "Leg",
    "RobotDeclaration",
    "RobotDescription",
    "StancePoints",
    "describe",
]

#: The floating model's base coordinates, before the joints (every robot is planar).
BASE_COORDINATES: tuple[str, str, str] = ("x", "z", "pitch")
#: Kinds of feet: a flat sole with a heel and a toe corner, or one contact point.
FOOT_KINDS = ("flat", "point")
FootKind = Literal["flat", "point"]
#: The roles a leg takes in single support; a single-support model names a leg's joint,
#: link or contact frame by its role instead of its side (``left_toe`` -> ``swing_toe``).
LEG_ROLES = ("stance", "swing")
#: The single-support model's name of the root link's origin (the paper's "hip").
HIP_POINT = "hip"


@dataclass(frozen=True)
class Leg:
    """One leg: its side, its joints and links from the hip down, its foot's contact frames.

    ``contact_frames`` is ``(heel, toe)`` for a flat foot, ``(point,)`` for a point
    foot; the last link carries them.
    """

    side: str
    joints: tuple[str, ...]
    links: tuple[str, ...]
    contact_frames: tuple[str, ...]

    def __post_init__(self) -> None:
        if not (self.joints and self.links and self.contact_frames):
            raise ParameterError(f"leg {self.side!r}: give its joints, links and contact frames")
        if len(self.links) != len(self.joints):
            raise ParameterError(
                f"leg {self.side!r}: one link per joint (the link each joint moves), got "
                f"{len(self.joints)} joints and {len(self.links)} links"
            )

    @property
    def foot_link(self) -> str:
        """The link that carries the contact frames (the last one)."""
        return self.links[-1]

    def joint(self, role: str) -> str:
        """Return the joint of ``role`` (``"hip"``, ``"knee"``, ``"ankle"``: its name's ending)."""
        for name in self.joints:
            if name.endswith(role):
                return name
        raise ParameterError(f"leg {self.side!r} has no {role!r} joint among {self.joints}")

    @property
    def heel(self) -> str:
        """A flat foot's heel corner frame."""
        return self._corner(0)

    @property
    def toe(self) -> str:
        """A flat foot's toe corner frame."""
        return self._corner(1)

    def _corner(self, i: int) -> str:
        if len(self.contact_frames) != 2:
            raise ParameterError(f"leg {self.side!r} has a point foot: no heel or toe corner")
        return self.contact_frames[i]


@dataclass(frozen=True)
class StancePoints:
    """The single-support model's named points, by role (names from the description).

    Attributes
    ----------
    stance_contacts, swing_contacts : tuple of str
        Each foot's contact frames in its role (``stance_heel``, ``stance_toe``).
    swing_foot : str
        The swing foot link's origin, named as its joint (``swing_ankle``).
    hip : str
        The root link's origin (:data:`HIP_POINT`).
    """

    stance_contacts: tuple[str, ...]
    swing_contacts: tuple[str, ...]
    swing_foot: str
    hip: str

    def __post_init__(self) -> None:
        if len(self.stance_contacts) != len(self.swing_contacts) or not self.stance_contacts:
            raise ParameterError(f"stance points: both feet need the same contact frames, {self}")
        if len(set(self.names)) != len(self.names):
            raise ParameterError(f"stance points {self.names} repeat a name")

    @property
    def names(self) -> tuple[str, ...]:
        """Every point, in the order of the stance models' point arrays."""
        return (*self.stance_contacts, *self.swing_contacts, self.swing_foot, self.hip)

    def index(self, name: str) -> int:
        """Return the column of point ``name`` in the stance models' point arrays."""
        if name not in self.names:
            raise ParameterError(f"{name!r} is not a stance point; they are {self.names}")
        return self.names.index(name)

    @property
    def swing_heel(self) -> str:
        """A flat swing foot's heel corner."""
        return self._corner(self.swing_contacts, 0)

    @property
    def swing_toe(self) -> str:
        """A flat swing foot's toe corner."""
        return self._corner(self.swing_contacts, 1)

    @property
    def stance_heel(self) -> str:
        """A flat stance foot's heel corner."""
        return self._corner(self.stance_contacts, 0)

    @property
    def stance_toe(self) -> str:
        """A flat stance foot's toe corner."""
        return self._corner(self.stance_contacts, 1)

    def _corner(self, contacts: tuple[str, ...], i: int) -> str:
        if len(contacts) != 2:
            raise ParameterError(f"the feet are point feet {contacts}: no heel or toe corner")
        return contacts[i]


@dataclass(frozen=True)
class RobotDeclaration:
    """What a robot's URDF does not say: the order and roles of its coordinates.

    Attributes
    ----------
    name : str
        The registry key (``--robot NAME``).
    urdf_file : str
        The URDF's file name, in the source tree's ``urdf/`` (and the wheel's
        ``twistwalk/data/``).
    joints : tuple of str
        The URDF joints, in the order of every joint-space array of the floating
        model (after :data:`BASE_COORDINATES`).
    actuated : tuple of str
        The joints with a motor (a subset of ``joints``).
    foot_kind : {"flat", "point"}
        The feet's shape.
    root_link : str
        The URDF's root link (the floating model's base).
    legs : tuple of Leg
        Left first.
    stance_coordinates : tuple of str
        The single-support model's coordinates, in order.
    unactuated_stance : tuple of str
        The stance coordinates no motor drives (empty for a fully actuated robot).
    relabel : tuple of tuple of float
        The matrix ``R`` with ``q_stance+ = R q_stance-`` when the legs swap roles at
        an impact (it maps velocities alike); ``R R = I``, one ``+-1`` in each row.
    root_pitch_sum : tuple of str
        The stance coordinates whose sum is the root link's pitch when the stance foot
        is flat (the stance leg's relative angles for a flat foot, the torso pitch
        coordinate itself for RABBIT).
    summary : str
        One line on the robot.
    """

    name: str
    urdf_file: str
    joints: tuple[str, ...]
    actuated: tuple[str, ...]
    foot_kind: FootKind
    root_link: str
    legs: tuple[Leg, ...]
    stance_coordinates: tuple[str, ...]
    unactuated_stance: tuple[str, ...]
    relabel: tuple[tuple[float, ...], ...]
    root_pitch_sum: tuple[str, ...] = ()
    summary: str = ""

    def __post_init__(self) -> None:
        where = f"robot {self.name!r}"
        if len(set(self.joints)) != len(self.joints):
            raise ParameterError(f"{where}: the joints {self.joints} repeat a name")
        stray = sorted(set(self.actuated) - set(self.joints))
        if stray:
            raise ParameterError(f"{where}: actuated joints {stray} are not among {self.joints}")
        if self.foot_kind not in FOOT_KINDS:
            raise ParameterError(
                f"{where}: foot_kind={self.foot_kind!r} is not one of {FOOT_KINDS}"
            )
        corners = 2 if self.foot_kind == "flat" else 1
        for leg in self.legs:
            if len(leg.contact_frames) != corners:
                raise ParameterError(
                    f"{where}: a {self.foot_kind} foot has {corners} contact frame(s), the "
                    f"{leg.side} foot declares {leg.contact_frames}"
                )
        if [leg.side for leg in self.legs] != ["left", "right"]:
            raise ParameterError(f"{where}: declare the left leg, then the right leg")
        leg_joints = [j for leg in self.legs for j in leg.joints]
        if sorted(leg_joints) != sorted(self.joints):
            raise ParameterError(
                f"{where}: the legs' joints {leg_joints} must be the joints {self.joints}"
            )
        stray = sorted(set(self.unactuated_stance) - set(self.stance_coordinates))
        if stray:
            raise ParameterError(f"{where}: unactuated {stray} are not stance coordinates")
        if not self.root_pitch_sum:
            raise ParameterError(f"{where}: declare root_pitch_sum (the root link's pitch)")
        stray = sorted(set(self.root_pitch_sum) - set(self.stance_coordinates))
        if stray:
            raise ParameterError(f"{where}: root_pitch_sum {stray} are not stance coordinates")
        self._check_relabel(where)

    def _check_relabel(self, where: str) -> None:
        n = len(self.stance_coordinates)
        R = np.asarray(self.relabel, dtype=float)
        if R.shape != (n, n):
            raise ParameterError(f"{where}: relabel has shape {R.shape}, expected ({n}, {n})")
        if not np.allclose(R @ R, np.eye(n), atol=1e-12):
            raise ParameterError(f"{where}: relabelling twice must be the identity (R R = I)")
        if not all(np.count_nonzero(row) == 1 and abs(row).max() == 1.0 for row in R):
            raise ParameterError(f"{where}: relabel must have one +1 or -1 in each row")

    @property
    def relabel_permutation(self) -> tuple[tuple[int, ...], tuple[float, ...]]:
        """``(index, sign)`` of the relabelling: ``q+[i] = sign[i] * q-[index[i]]``."""
        index = tuple(int(np.flatnonzero(row)[0]) for row in self.relabel)
        return index, tuple(float(row[i]) for row, i in zip(self.relabel, index, strict=True))

    def role_name(self, role: str, name: str) -> str:
        """Return the single-support model's name of a leg's joint, link or frame (``swing_toe``).

        ``role`` is one of :data:`LEG_ROLES`; ``name`` one of a leg's joints, links or
        contact frames, whose side prefix the role replaces.
        """
        if role not in LEG_ROLES:
            raise ParameterError(f"role={role!r} is not one of {LEG_ROLES}")
        for leg in self.legs:
            if name in (*leg.joints, *leg.links, *leg.contact_frames):
                return f"{role}_{name.removeprefix(f'{leg.side}_')}"
        raise ParameterError(f"robot {self.name!r} has no leg joint, link or frame {name!r}")

    def stance_index(self, role: str, joint_role: str) -> int:
        """Index among ``stance_coordinates`` of the ``role`` leg's ``joint_role`` joint.

        E.g. ``stance_index("swing", "knee")``; :class:`ParameterError` names the
        coordinates when the robot has no such joint.
        """
        name = self.role_name(role, self.legs[0].joint(joint_role))
        if name not in self.stance_coordinates:
            raise ParameterError(
                f"robot {self.name!r}: {name!r} is not among its stance coordinates "
                f"{self.stance_coordinates}"
            )
        return self.stance_coordinates.index(name)

    @property
    def root_pitch_indices(self) -> tuple[int, ...]:
        """Indices of :attr:`root_pitch_sum` among the stance coordinates."""
        return tuple(self.stance_coordinates.index(c) for c in self.root_pitch_sum)

    @property
    def floating_leg_swap(self) -> tuple[int, ...]:
        """Permutation of the floating model's coordinates that exchanges the legs.

        ``q[swap]`` is the configuration with each leg's joint angles given to the
        other leg's joint of the same role (the base coordinates kept): e.g. RABBIT's
        ``(0, 1, 2, 5, 6, 3, 4)``.
        """
        nb = len(BASE_COORDINATES)
        left, right = self.legs
        twin = {}
        for leg, other in ((left, right), (right, left)):
            for joint in leg.joints:
                role = self.role_name("stance", joint)
                match = [j for j in other.joints if self.role_name("stance", j) == role]
                if len(match) != 1:
                    raise ParameterError(
                        f"robot {self.name!r}: joint {joint!r} has no twin in the {other.side} leg"
                    )
                twin[joint] = match[0]
        return (*range(nb), *(nb + self.joints.index(twin[j]) for j in self.joints))

    @property
    def points(self) -> StancePoints:
        """The single-support model's named points by role (:class:`StancePoints`)."""
        leg = self.legs[0]
        return StancePoints(
            stance_contacts=tuple(self.role_name("stance", f) for f in leg.contact_frames),
            swing_contacts=tuple(self.role_name("swing", f) for f in leg.contact_frames),
            swing_foot=self.role_name("swing", leg.joints[-1]),
            hip=HIP_POINT,
        )

    @property
    def stance_points(self) -> tuple[str, ...]:
        """Named points of the single-support model, in :meth:`stance_point_frames` order.

        The stance foot's contact frames, the swing foot's, the swing foot link's origin
        (named as its joint: ``swing_ankle``) and the hip (:data:`HIP_POINT`).
        """
        return self.points.names

    def stance_point_frames(self, stance: str) -> tuple[str, ...]:
        """Return the floating model's frames of :attr:`stance_points`, ``stance`` leg standing."""
        lead = self.leg(stance)
        trail = next(leg for leg in self.legs if leg.side != lead.side)
        return (*lead.contact_frames, *trail.contact_frames, trail.foot_link, self.root_link)

    @property
    def contact_frames(self) -> tuple[str, ...]:
        """Every contact frame, left leg first (heel then toe for flat feet)."""
        return tuple(fr for leg in self.legs for fr in leg.contact_frames)

    @property
    def links(self) -> tuple[str, ...]:
        """The root link, then each leg's links from the hip down, left leg first."""
        return (self.root_link, *(link for leg in self.legs for link in leg.links))

    def leg(self, side: str) -> Leg:
        """Return the leg of ``side``; :class:`ParameterError` names the sides otherwise."""
        for leg in self.legs:
            if leg.side == side:
                return leg
        sides = [leg.side for leg in self.legs]
        raise ParameterError(f"robot {self.name!r} has no {side!r} leg; its sides are {sides}")


@dataclass(frozen=True)
class RobotDescription:
    """A robot as every stage sees it: its :class:`RobotDeclaration` checked against its URDF.

    Build one with :func:`describe` (or :func:`twistwalk.robots.get_robot`).

    Attributes
    ----------
    declaration : RobotDeclaration
        The declared facts (also readable as attributes: ``name``, ``joints``, ...).
    urdf_path : Path
        The URDF read.
    torque_limit_Nm : tuple of float
        ``<limit effort>`` of each joint, in ``joints`` order (0 for a joint without motor).
    speed_limit_rad_s : tuple of float
        ``<limit velocity>`` of each joint, in ``joints`` order.
    """

    declaration: RobotDeclaration
    urdf_path: Path
    torque_limit_Nm: tuple[float, ...]
    speed_limit_rad_s: tuple[float, ...]

    def __getattr__(self, name: str) -> object:
        """Read the declaration's fields as attributes (``robot.joints``, ``robot.feet``)."""
        if name.startswith("_"):
            raise AttributeError(name)
        return getattr(self.__dict__["declaration"], name)

    @property
    def contact_frames(self) -> tuple[str, ...]:
        """Every contact frame, left foot first (heel then toe for flat feet)."""
        return self.declaration.contact_frames

    @property
    def nq(self) -> int:
        """Size of the floating model's configuration (base then joints)."""
        return len(BASE_COORDINATES) + len(self.declaration.joints)

    @property
    def fully_actuated_stance(self) -> bool:
        """Whether every stance coordinate has a motor (a flat foot's stance ankle counts)."""
        return not self.declaration.unactuated_stance

    @property
    def relabel_matrix(self) -> np.ndarray:
        """The relabelling at impact as a fresh array (stance coordinates)."""
        return np.array(self.declaration.relabel, dtype=float)

    def leg(self, side: str) -> Leg:
        """Return the leg of ``side`` (:meth:`RobotDeclaration.leg`)."""
        return self.declaration.leg(side)


def describe(declaration: RobotDeclaration, urdf_path: str | Path) -> RobotDescription:
    """Check ``declaration`` against the URDF at ``urdf_path``; return the description.

    Raises
    ------
    ModelError
        If the file is missing or not XML, or lacks a declared joint, link or frame,
        or a joint is not a revolute about +y, or an actuated joint has no positive
        ``<limit effort>``.
    """
    path = Path(urdf_path)
    if not path.is_file():
        raise ModelError(f"robot {declaration.name!r}: URDF {str(path)!r} does not exist")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise ModelError(
            f"robot {declaration.name!r}: URDF {str(path)!r} is not XML: {exc}"
        ) from None
    links = {el.get("name") for el in root.findall("link")}
    wanted = [*declaration.links, *declaration.contact_frames]
    missing = [name for name in wanted if name not in links]
    if missing:
        raise ModelError(
            f"robot {declaration.name!r}: URDF {str(path)!r} lacks the links {missing}"
        )
    joints = {el.get("name"): el for el in root.findall("joint")}
    effort, speed = [], []
    for name in declaration.joints:
        e, s = _joint_limits(joints.get(name), name, path, name in declaration.actuated)
        effort.append(e)
        speed.append(s)
    return RobotDescription(declaration, path, tuple(effort), tuple(speed))


def _joint_limits(
    el: ET.Element | None, name: str, path: Path, actuated: bool
) -> tuple[float, float]:
    """``(effort, velocity)`` of one joint element, checked (revolute about +y)."""
    where = f"URDF {str(path)!r}: joint {name!r}"
    if el is None:
        raise ModelError(f"{where} is missing")
    if el.get("type") != "revolute":
        raise ModelError(f"{where} has type {el.get('type')!r}, expected 'revolute'")
    axis_el = el.find("axis")
    axis = np.array([float(v) for v in (axis_el.get("xyz", "1 0 0") if axis_el is not None
                                        else "1 0 0").split()])  # fmt: skip
    if axis.shape != (3,) or not np.allclose(axis, [0.0, 1.0, 0.0]):
        raise ModelError(f"{where} has axis {axis.tolist()}, expected [0, 1, 0] (pitch about +y)")
    limit = el.find("limit")
    effort = float(limit.get("effort", "0")) if limit is not None else 0.0
    speed = float(limit.get("velocity", "0")) if limit is not None else 0.0
    if actuated and not (effort > 0.0 and speed > 0.0):
        raise ModelError(f"{where} has a motor but no positive <limit effort> and velocity")
    return effort, speed
