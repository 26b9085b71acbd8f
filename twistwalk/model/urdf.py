"""Locating, reading and validating the robot's URDF.

The URDF (``urdf/biped7.urdf``, shipped inside the package as
``twistwalk/data/biped7.urdf``) is the single source of the robot's parameters:
masses, lengths, inertias, contact corners and limits are read from it.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from twistwalk.errors import ModelError
from twistwalk.model.conventions import CONTACT_FRAMES, URDF_JOINTS
from twistwalk.robots.declarations import BIPED7 as ROBOT
from twistwalk.robots.registry import urdf_path_of

__all__ = ["REQUIRED_LINKS", "UrdfInfo", "default_urdf_path", "read_urdf", "scaled_urdf_text"]

#: Links every biped URDF must have.
REQUIRED_LINKS: tuple[str, ...] = ROBOT.links + CONTACT_FRAMES


def default_urdf_path() -> Path:
    """Path of the robot's bundled URDF (installed package data, else the source tree).

    The file the description names (``biped7.urdf``):
    :func:`twistwalk.robots.urdf_path_of`.
    """
    return urdf_path_of(ROBOT)


@dataclass(frozen=True)
class UrdfInfo:
    """What twistwalk reads directly from the URDF text (beyond what Pinocchio parses).

    Attributes
    ----------
    path : Path
        The file.
    text : str
        Its content.
    torque_limit_Nm : np.ndarray
        ``<limit effort>`` of the joints, in :data:`URDF_JOINTS` order, shape (6,).
    speed_limit_rad_s : np.ndarray
        ``<limit velocity>`` of the joints, in :data:`URDF_JOINTS` order, shape (6,).
    """

    path: Path
    text: str
    torque_limit_Nm: np.ndarray
    speed_limit_rad_s: np.ndarray


def read_urdf(urdf_path: str | Path | None = None) -> UrdfInfo:
    """Read and validate a biped URDF.

    Raises
    ------
    ModelError
        If the file is missing or not valid XML, or lacks a required link or joint,
        or a joint is not a revolute joint about +y with positive limits.
    """
    path = Path(urdf_path) if urdf_path is not None else default_urdf_path()
    if not path.is_file():
        raise ModelError(f"URDF file {str(path)!r} does not exist")
    text = path.read_text(encoding="utf-8", errors="replace")
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise ModelError(f"URDF file {str(path)!r} is not valid XML: {exc}") from None
    if root.tag != "robot":
        raise ModelError(f"URDF file {str(path)!r} has root element <{root.tag}>, expected <robot>")
    links = {el.get("name") for el in root.findall("link")}
    missing = [name for name in REQUIRED_LINKS if name not in links]
    if missing:
        raise ModelError(f"URDF file {str(path)!r} lacks the link(s) {', '.join(missing)}")
    joints = {el.get("name"): el for el in root.findall("joint")}
    effort = np.zeros(len(URDF_JOINTS))
    velocity = np.zeros(len(URDF_JOINTS))
    for i, name in enumerate(URDF_JOINTS):
        el = joints.get(name)
        if el is None:
            raise ModelError(f"URDF file {str(path)!r} lacks the joint {name!r}")
        if el.get("type") != "revolute":
            raise ModelError(
                f"URDF file {str(path)!r}: joint {name!r} has type {el.get('type')!r}, "
                "expected 'revolute'"
            )
        axis_el = el.find("axis")
        axis = np.array(
            [
                float(v)
                for v in (axis_el.get("xyz", "1 0 0") if axis_el is not None else "1 0 0").split()
            ]
        )
        if axis.shape != (3,) or not np.allclose(axis, [0.0, 1.0, 0.0]):
            raise ModelError(
                f"URDF file {str(path)!r}: joint {name!r} has axis {axis.tolist()}, "
                "expected [0, 1, 0] (planar biped, pitch about +y)"
            )
        limit = el.find("limit")
        if limit is None:
            raise ModelError(f"URDF file {str(path)!r}: joint {name!r} has no <limit>")
        effort[i] = float(limit.get("effort", "0"))
        velocity[i] = float(limit.get("velocity", "0"))
        if not (effort[i] > 0 and velocity[i] > 0):
            raise ModelError(
                f"URDF file {str(path)!r}: joint {name!r} needs positive <limit effort> and "
                f"velocity, got effort={effort[i]}, velocity={velocity[i]}"
            )
    return UrdfInfo(path=path, text=text, torque_limit_Nm=effort, speed_limit_rad_s=velocity)


def scaled_urdf_text(
    mass_scale: float = 1.0, inertia_scale: float = 1.0, urdf_path: str | Path | None = None
) -> str:
    """Return the URDF text with every link's ``<mass>`` and ``<inertia>`` scaled.

    Model uncertainty of a simulated robot: ``<mass value>`` is multiplied by
    ``mass_scale`` and the six ``<inertia>`` entries (about the link's centre of
    mass) by ``inertia_scale``; lengths, centres of mass, limits and contact
    corners are kept. Write the text to a file and load it with
    :func:`~twistwalk.model.load_biped` (which reads a path).

    Raises
    ------
    ModelError
        If a factor is not a finite number > 0, or the file cannot be read.
    """
    for name, value in (("mass_scale", mass_scale), ("inertia_scale", inertia_scale)):
        if not (np.isfinite(value) and value > 0):
            raise ModelError(f"{name}={value!r} must be a finite number > 0")
    info = read_urdf(urdf_path)
    root = ET.fromstring(info.text)
    for inertial in root.iter("inertial"):
        mass = inertial.find("mass")
        if mass is not None:
            mass.set("value", repr(float(mass.get("value", "0")) * mass_scale))
        inertia = inertial.find("inertia")
        if inertia is not None:
            for key in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"):
                inertia.set(key, repr(float(inertia.get(key, "0")) * inertia_scale))
    return ET.tostring(root, encoding="unicode")
