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
    """Signed permutation ``P`` (6x6) with ``q_urdf = P @ q_stance`` for this stance side."""
    stance = check_side(stance)
    P = np.zeros((6, 6))
    s0 = 0 if stance == "left" else 3  # URDF index of the stance hip
    w0 = 3 - s0  # URDF index of the swing hip
    # stance leg: hip, knee, ankle (URDF) = -q3, -q2, -q1
    P[s0 + 0, 2] = -1.0
    P[s0 + 1, 1] = -1.0
    P[s0 + 2, 0] = -1.0
    # swing leg: hip, knee, ankle (URDF) = q4, q5, q6
    P[w0 + 0, 3] = 1.0
    P[w0 + 1, 4] = 1.0
    P[w0 + 2, 5] = 1.0
    return P


def relabel(q_stance: np.ndarray) -> np.ndarray:
    """Stance coordinates after the legs swap roles (the swing foot becomes the stance foot).

    With both feet defining the chain, ``q' = -flip(q)``: e.g. the new stance ankle
    angle (new stance tibia minus new stance foot) is minus the old swing ankle
    angle. Applies equally to velocities. Relabelling twice is the identity.
    """
    q = as_vector(q_stance, "q_stance", 6)
    return -q[::-1].copy()


def as_vector(x: object, name: str, size: int) -> np.ndarray:
    """Return ``x`` as a finite float vector of length ``size``, else raise ShapeError."""
    arr = np.asarray(x, dtype=float)
    if arr.shape != (size,):
        raise ShapeError(f"{name} has shape {arr.shape}, expected ({size},)")
    if not np.all(np.isfinite(arr)):
        raise ShapeError(f"{name} contains non-finite values: {arr}")
    return arr
