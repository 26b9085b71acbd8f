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
    "Foot",
    "RobotDeclaration",
    "RobotDescription",
    "describe",
]

#: The floating model's base coordinates, before the joints (every robot is planar).
BASE_COORDINATES: tuple[str, str, str] = ("x", "z", "pitch")
#: Kinds of feet: a flat sole with a heel and a toe corner, or one contact point.
FOOT_KINDS = ("flat", "point")
FootKind = Literal["flat", "point"]


@dataclass(frozen=True)
class Foot:
    """One foot: the side, the link that carries it and its contact frames.

    ``contact_frames`` is ``(heel, toe)`` for a flat foot, ``(point,)`` for a point foot.
    """

    side: str
    link: str
    contact_frames: tuple[str, ...]

    def __post_init__(self) -> None:
        if not self.contact_frames:
            raise ParameterError(f"foot {self.side!r}: give at least one contact frame")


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
    feet : tuple of Foot
        One per leg, left first.
    stance_coordinates : tuple of str
        The single-support model's coordinates, in order.
    unactuated_stance : tuple of str
        The stance coordinates no motor drives (empty for a fully actuated robot).
    relabel : tuple of tuple of float
        The matrix ``R`` with ``q_stance+ = R q_stance-`` when the legs swap roles at
        an impact (it maps velocities alike); ``R R = I``.
    summary : str
        One line on the robot.
    """

    name: str
    urdf_file: str
    joints: tuple[str, ...]
    actuated: tuple[str, ...]
    foot_kind: FootKind
    feet: tuple[Foot, ...]
    stance_coordinates: tuple[str, ...]
    unactuated_stance: tuple[str, ...]
    relabel: tuple[tuple[float, ...], ...]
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
        for foot in self.feet:
            if len(foot.contact_frames) != corners:
                raise ParameterError(
                    f"{where}: a {self.foot_kind} foot has {corners} contact frame(s), the "
                    f"{foot.side} foot declares {foot.contact_frames}"
                )
        if [f.side for f in self.feet] != ["left", "right"]:
            raise ParameterError(f"{where}: declare the left foot, then the right foot")
        stray = sorted(set(self.unactuated_stance) - set(self.stance_coordinates))
        if stray:
            raise ParameterError(f"{where}: unactuated {stray} are not stance coordinates")
        self._check_relabel(where)

    def _check_relabel(self, where: str) -> None:
        n = len(self.stance_coordinates)
        R = np.asarray(self.relabel, dtype=float)
        if R.shape != (n, n):
            raise ParameterError(f"{where}: relabel has shape {R.shape}, expected ({n}, {n})")
        if not np.allclose(R @ R, np.eye(n), atol=1e-12):
            raise ParameterError(f"{where}: relabelling twice must be the identity (R R = I)")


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
        return tuple(fr for foot in self.declaration.feet for fr in foot.contact_frames)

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

    def foot(self, side: str) -> Foot:
        """Return the foot of ``side``; :class:`ParameterError` names the sides otherwise."""
        for foot in self.declaration.feet:
            if foot.side == side:
                return foot
        sides = [f.side for f in self.declaration.feet]
        raise ParameterError(f"robot {self.declaration.name!r} has no {side!r} foot; sides {sides}")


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
    wanted = [f.link for f in declaration.feet] + list(
        fr for f in declaration.feet for fr in f.contact_frames
    )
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
