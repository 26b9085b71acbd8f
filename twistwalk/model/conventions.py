"""Coordinate conventions: stance-chain coordinates vs torso-rooted URDF joints.

Spec section 2. The single-support (stance) coordinates are

    q_stance = (stance ankle, stance knee, stance hip, swing hip, swing knee, swing ankle)

each the pitch of the link farther from the stance foot minus that of the nearer
one. The URDF is rooted at the torso and its joint angles are child minus parent
away from the torso, named by side, in the order of :data:`URDF_JOINTS`. On the
stance leg the two conventions differ in sign: ``q_urdf = P q_stance`` with
``P`` a signed permutation (:func:`stance_to_urdf_matrix`). ``P`` is orthogonal,
so the same matrix maps velocities and accelerations, and ``P.T`` maps joint
torques (power is invariant: Γ_stance = Pᵀ Γ_urdf).
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from twistwalk.errors import ParameterError, ShapeError
from twistwalk.robots.declarations import BIPED7

Side = Literal["left", "right"]
SIDES: tuple[Side, Side] = ("left", "right")

#: URDF joint names in the order used by every joint-space array of the
#: floating model (after the 3 base coordinates x, z, pitch); declared in the
#: robot's description (:data:`twistwalk.robots.declarations.BIPED7`).
URDF_JOINTS: tuple[str, ...] = BIPED7.joints

#: Names of the stance coordinates, in order.
STANCE_JOINTS: tuple[str, ...] = BIPED7.stance_coordinates

#: Contact corners of the feet, frame names in the URDF.
CONTACT_FRAMES: tuple[str, ...] = BIPED7.contact_frames

#: The relabelling at impact as a signed permutation of the stance coordinates.
_RELABEL_INDEX, _RELABEL_SIGN = (np.array(x) for x in BIPED7.relabel_permutation)

#: Stance coordinates whose sum is the torso's pitch over a flat stance foot.
_ROOT_PITCH: tuple[int, ...] = BIPED7.root_pitch_indices

#: Gravity used everywhere (m/s^2), spec section 1 (Pinocchio's default).
GRAVITY_M_S2 = 9.81


def check_side(stance: str, name: str = "stance") -> Side:
    """Return ``stance`` if it is ``'left'`` or ``'right'``, else raise ParameterError."""
    if stance not in SIDES:
        raise ParameterError(f"{name}={stance!r} is not a side; expected 'left' or 'right'")
    return stance  # type: ignore[return-value]


def other_side(stance: str) -> Side:
    """Return the other leg's side."""
    return "right" if check_side(stance) == "left" else "left"


def stance_to_urdf_matrix(stance: str) -> np.ndarray:
    """Signed permutation ``P`` with ``q_urdf = P @ q_stance`` for this stance side.

    Read from the description's names: the stance coordinate ``stance_<joint>`` is the
    stance leg's ``<side>_<joint>`` angle with its sign reversed (the chain is walked
    from the foot up), ``swing_<joint>`` the swing leg's, unchanged.
    """
    stance = check_side(stance)
    lead, trail = BIPED7.leg(stance), BIPED7.leg(other_side(stance))
    P = np.zeros((len(URDF_JOINTS), len(STANCE_JOINTS)))
    for leg, role, sign in ((lead, "stance", -1.0), (trail, "swing", 1.0)):
        for joint in leg.joints:
            P[URDF_JOINTS.index(joint), STANCE_JOINTS.index(BIPED7.role_name(role, joint))] = sign
    return P


def relabel(q_stance: np.ndarray) -> np.ndarray:
    """Stance coordinates after the legs swap roles (the swing foot becomes the stance foot).

    The description's relabelling (:attr:`RobotDeclaration.relabel`): with both feet
    defining the chain, ``q' = -flip(q)``; e.g. the new stance ankle angle (new stance
    tibia minus new stance foot) is minus the old swing ankle angle. Applies equally to
    velocities. Relabelling twice is the identity.
    """
    q = as_vector(q_stance, "q_stance", len(STANCE_JOINTS))
    return _RELABEL_SIGN * q[_RELABEL_INDEX]


def root_pitch(q):  # numpy arrays or CasADi expressions
    """Return the root link's pitch (or rate) of stance coordinates, the stance foot flat.

    The sum of the description's :attr:`~twistwalk.robots.RobotDeclaration.root_pitch_sum`
    coordinates, added left to right; ``q`` is a vector, a CasADi vector, or an array
    of vectors along its last axis (e.g. ``(n, 6)``, one pitch per row).
    """
    first, *rest = _ROOT_PITCH
    if isinstance(q, np.ndarray) and q.ndim > 1:
        total = q[..., first]
        for i in rest:
            total = total + q[..., i]
        return total
    total = q[first]
    for i in rest:
        total = total + q[i]
    return total


def as_vector(x: object, name: str, size: int) -> np.ndarray:
    """Return ``x`` as a finite float vector of length ``size``, else raise ShapeError."""
    arr = np.asarray(x, dtype=float)
    if arr.shape != (size,):
        raise ShapeError(f"{name} has shape {arr.shape}, expected ({size},)")
    if not np.all(np.isfinite(arr)):
        raise ShapeError(f"{name} contains non-finite values: {arr}")
    return arr
