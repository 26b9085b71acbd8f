"""RABBIT, the five-link planar biped with point feet: Pinocchio and CasADi models.

Conventions
-----------
Sagittal plane, x forward, z up; every angle is positive about +y (a positive rotation
turns +z toward +x, i.e. pitches forward). All angles are zero with the torso upright
and both legs hanging straight down.

Floating model (7 DOF), Pinocchio's own ordering for a ``PX, PZ, RY`` composite root::

    q_e = (x_hip, z_hip, pitch_torso, q_left_hip, q_left_knee, q_right_hip, q_right_knee)

``x_hip, z_hip`` is the hip (torso frame origin) in the world, ``pitch_torso`` the torso's
absolute pitch; the joint angles are URDF relative angles (child minus parent). Generalised
velocities are the time derivatives of ``q_e`` (the prismatic joints come before the
rotation, so their axes stay world-aligned).

Stance model (5 DOF), *torso-rooted* convention, stance foot pinned at the world origin::

    q_s = (pitch_torso, q_stance_hip, q_stance_knee, q_swing_hip, q_swing_knee)

The stance leg is the *left* leg of the floating model: ``q_e = (-p_foot(q_s), q_s)``,
where ``p_foot(q_s)`` is the left foot point relative to the hip. Only the two joint pairs
swap at impact, so the relabelling is the permutation :data:`RELABEL` (its own inverse),
applied to positions and velocities alike. The motors act on ``q_s[1:]``; ``q_s[0]`` is the
unactuated coordinate (it rotates the whole robot about the stance foot), so the input
matrix is ``B = [0; I_4]``.

Because femur and tibia have the same length ``l``, the stance leg's absolute angle (the
line from the hip to the stance foot, measured like a link pitch) is linear in ``q_s``::

    theta = pitch_torso + q_stance_hip + q_stance_knee / 2,   leg length 2 l cos(q_knee / 2)

``theta`` increases while the hip passes over the stance foot; it is the HZD phase variable.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import casadi as ca
import numpy as np
import pinocchio as pin

from twistwalk.errors import ModelError, ShapeError
from twistwalk.robots.declarations import RABBIT

GRAVITY_M_S2 = 9.81
#: Joint names of the floating model, in Pinocchio's (and ``q_e[3:]``'s) order.
JOINT_NAMES: tuple[str, ...] = RABBIT.joints
#: Point-foot frames of the URDF.
FOOT_FRAMES: tuple[str, ...] = RABBIT.contact_frames
#: Stance-model coordinate names.
STANCE_COORDS: tuple[str, ...] = RABBIT.stance_coordinates
#: Relabelling at impact in stance coordinates (old swing leg becomes the stance leg).
RELABEL = np.array(RABBIT.relabel, dtype=float)
#: Row vector c with theta = c @ q_s (valid when femur and tibia have equal lengths).
THETA_ROW = np.array([1.0, 1.0, 0.5, 0.0, 0.0])
#: Input matrix of the stance model: torques of (stance hip, stance knee, swing hip, swing knee).
INPUT_MATRIX = np.vstack([np.zeros((1, 4)), np.eye(4)])


def default_rabbit_urdf() -> Path:
    """Return the path of RABBIT's URDF.

    The source tree's ``urdf/rabbit.urdf`` is preferred; an installed wheel would need it
    shipped as ``twistwalk/data/rabbit.urdf`` (``pyproject.toml`` force-includes it).

    Returns
    -------
    pathlib.Path
        The URDF path.

    Raises
    ------
    ModelError
        If neither file exists.
    """
    here = Path(__file__).resolve()
    candidates = (
        here.parents[2] / "urdf" / "rabbit.urdf",
        here.parents[1] / "data" / "rabbit.urdf",
    )
    for path in candidates:
        if path.is_file():
            return path
    raise ModelError(f"rabbit URDF not found at {' or '.join(map(str, candidates))}")


@dataclass(frozen=True)
class PlanarBody:
    """One rigid body of the planar chain.

    Attributes
    ----------
    name : str
        Link name.
    joint : int
        Index in ``q_e`` of the angle that rotates this body relative to its parent
        (2 for the torso, whose angle is the absolute pitch).
    parent : int
        Index into the body list of the parent (-1 for the torso).
    offset_m : tuple of float
        Joint position (x, z) in the parent's frame.
    com_m : tuple of float
        Centre of mass (x, z) in the body's frame.
    mass_kg : float
        Mass.
    inertia_yy_kg_m2 : float
        Inertia about the centre of mass, y axis.
    """

    name: str
    joint: int
    parent: int
    offset_m: tuple[float, float]
    com_m: tuple[float, float]
    mass_kg: float
    inertia_yy_kg_m2: float

    def __post_init__(self) -> None:
        if not (self.mass_kg > 0 and self.inertia_yy_kg_m2 > 0):
            raise ModelError(f"body {self.name}: mass and inertia must be positive")


def _rot(angle, p):
    """Rotate a planar (x, z) vector by a pitch ``angle`` (about +y)."""
    lib = ca if isinstance(angle, ca.SX) else np
    c, s = lib.cos(angle), lib.sin(angle)
    return (c * p[0] + s * p[1], -s * p[0] + c * p[1])


def _floating_model(urdf: Path) -> pin.Model:
    root = pin.JointModelComposite()
    root.addJoint(pin.JointModelPX())
    root.addJoint(pin.JointModelPZ())
    root.addJoint(pin.JointModelRY())
    model = pin.buildModelFromUrdf(str(urdf), root)
    model.gravity.linear = np.array([0.0, 0.0, -GRAVITY_M_S2])
    names = tuple(model.names[2:])
    if names != JOINT_NAMES:
        raise ModelError(f"{urdf}: joints {names}, expected {JOINT_NAMES}")
    for f in FOOT_FRAMES:
        if not model.existFrame(f):
            raise ModelError(f"{urdf}: frame {f} missing")
    return model


def _bodies(model: pin.Model) -> tuple[PlanarBody, ...]:
    """Read the planar chain from the Pinocchio model (joint placements must be planar)."""
    bodies = []
    body_of_joint = {}
    for j in range(1, model.njoints):
        plc = model.jointPlacements[j]
        inertia = model.inertias[j]
        if not np.allclose(plc.rotation, np.eye(3)) or abs(plc.translation[1]) > 0:
            raise ModelError(f"joint {model.names[j]}: placement is not planar/aligned")
        if abs(inertia.lever[1]) > 0:
            raise ModelError(f"joint {model.names[j]}: centre of mass off the sagittal plane")
        parent = body_of_joint.get(model.parents[j], -1)
        body_of_joint[j] = len(bodies)
        bodies.append(
            PlanarBody(
                name=model.names[j] if j > 1 else RABBIT.root_link,
                joint=2 if j == 1 else j + 1,
                parent=parent,
                offset_m=(float(plc.translation[0]), float(plc.translation[2])),
                com_m=(float(inertia.lever[0]), float(inertia.lever[2])),
                mass_kg=float(inertia.mass),
                inertia_yy_kg_m2=float(inertia.inertia[1, 1]),
            )
        )
    return tuple(bodies)


def _foot_offset(model: pin.Model, frame: str) -> tuple[int, tuple[float, float]]:
    fr = model.frames[model.getFrameId(frame)]
    t = fr.placement.translation
    return int(fr.parentJoint), (float(t[0]), float(t[2]))


def planar_kinematics(bodies, feet, q):
    """Absolute angles, CoM positions and foot points of the chain for ``q_e`` (SX or numpy).

    Parameters
    ----------
    bodies : tuple of PlanarBody
        The chain, parents before children.
    feet : dict
        ``{name: (body index, (x, z) offset in that body)}``.
    q : casadi.SX or numpy.ndarray
        The floating coordinates ``q_e`` (7).

    Returns
    -------
    angles, coms, foot_points : list, list, dict
        Body pitches, body CoM (x, z), and foot points (x, z) in the world.
    """
    angles, origins, coms = [], [], []
    for b in bodies:
        if b.parent < 0:
            a, o = q[2], (q[0], q[1])
        else:
            pa, po = angles[b.parent], origins[b.parent]
            a = pa + q[b.joint]
            d = _rot(pa, b.offset_m)
            o = (po[0] + d[0], po[1] + d[1])
        c = _rot(a, b.com_m)
        angles.append(a)
        origins.append(o)
        coms.append((o[0] + c[0], o[1] + c[1]))
    points = {}
    for name, (ib, off) in feet.items():
        d = _rot(angles[ib], off)
        points[name] = (origins[ib][0] + d[0], origins[ib][1] + d[1])
    return angles, coms, points


def lagrangian_terms(bodies, angles, coms, q, dq):
    """Mass matrix, Coriolis/centrifugal vector and gravity of a planar chain (CasADi SX).

    Returns
    -------
    M, Cdq, G : casadi.SX
        ``M(q)``, ``C(q, dq) dq`` and ``G(q)`` with ``M ddq + C dq + G = tau``.
    """
    n = q.shape[0]
    M = ca.SX.zeros(n, n)
    V = 0
    for b, a, c in zip(bodies, angles, coms, strict=True):
        pc = ca.vertcat(c[0], c[1])
        Jv = ca.jacobian(pc, q)
        Jw = ca.jacobian(a, q)
        M += b.mass_kg * (Jv.T @ Jv) + b.inertia_yy_kg_m2 * (Jw.T @ Jw)
        V += b.mass_kg * GRAVITY_M_S2 * c[1]
    M = ca.simplify(M)
    Cdq = ca.jacobian(M @ dq, q) @ dq - 0.5 * ca.gradient(dq.T @ M @ dq, q)
    G = ca.gradient(V, q)
    return M, Cdq, G


class RabbitModel:
    """RABBIT's floating and stance models, numeric (Pinocchio) and symbolic (CasADi).

    Parameters
    ----------
    urdf : path-like, optional
        The URDF (default ``urdf/rabbit.urdf``).

    Notes
    -----
    The CasADi functions are derived from a planar Lagrangian written here (not from
    Pinocchio); tests check them against Pinocchio's numeric algorithms.
    """

    def __init__(self, urdf: str | Path | None = None) -> None:
        self.urdf = Path(urdf) if urdf is not None else default_rabbit_urdf()
        self.pin_model = _floating_model(self.urdf)
        self.pin_data = self.pin_model.createData()
        self.bodies = _bodies(self.pin_model)
        self.mass_kg = float(sum(b.mass_kg for b in self.bodies))
        self.foot_frame_ids = tuple(self.pin_model.getFrameId(f) for f in FOOT_FRAMES)
        feet = {}
        for name in FOOT_FRAMES:
            j, off = _foot_offset(self.pin_model, name)
            feet[name] = (j - 1, off)
        self.feet = feet
        femur = self.bodies[2].offset_m  # knee offset in the femur
        tibia = feet[FOOT_FRAMES[0]][1]
        if abs(np.hypot(*femur) - np.hypot(*tibia)) > 1e-12 or femur[0] or tibia[0]:
            raise ModelError("theta = c q needs straight femur and tibia of equal lengths")
        self.segment_m = float(np.hypot(*femur))

    # ----------------------------------------------------------------- CasADi functions
    @cached_property
    def floating(self) -> ca.Function:
        """``(q_e, v_e) -> (M, Cv_plus_g, p_left, J_left, p_right, J_right, com, L_origin)``.

        Foot points and Jacobians are (x, z) rows; ``L_origin`` is the angular momentum
        (y) about the world origin.
        """
        q = ca.SX.sym("q", 7)
        dq = ca.SX.sym("dq", 7)
        angles, coms, points = planar_kinematics(self.bodies, self.feet, q)
        M, Cdq, G = lagrangian_terms(self.bodies, angles, coms, q, dq)
        pl = ca.vertcat(*points[FOOT_FRAMES[0]])
        pr = ca.vertcat(*points[FOOT_FRAMES[1]])
        com = (
            sum(b.mass_kg * ca.vertcat(*c) for b, c in zip(self.bodies, coms, strict=True))
            / self.mass_kg
        )
        mom = 0
        for b, a, c in zip(self.bodies, angles, coms, strict=True):
            v = ca.jacobian(ca.vertcat(*c), q) @ dq
            w = ca.jacobian(a, q) @ dq
            mom += b.mass_kg * (c[1] * v[0] - c[0] * v[1]) + b.inertia_yy_kg_m2 * w
        return ca.Function(
            "rabbit_floating",
            [q, dq],
            [M, Cdq + G, pl, ca.jacobian(pl, q), pr, ca.jacobian(pr, q), com, mom],
            ["q", "v"],
            ["M", "h", "p_left", "J_left", "p_right", "J_right", "com", "L_origin"],
        )

    @cached_property
    def stance(self) -> ca.Function:
        """``(q_s, v_s) -> (M, Cv, G, p_swing, J_swing, com, J_com, p_hip)``, stance foot at 0."""
        qs = ca.SX.sym("q", 5)
        dqs = ca.SX.sym("dq", 5)
        q0 = ca.vertcat(0, 0, qs)
        _, _, pts = planar_kinematics(self.bodies, self.feet, q0)
        foot = pts[FOOT_FRAMES[0]]
        qe = ca.vertcat(-foot[0], -foot[1], qs)
        angles, coms, points = planar_kinematics(self.bodies, self.feet, qe)
        M, Cdq, G = lagrangian_terms(self.bodies, angles, coms, qs, dqs)
        psw = ca.vertcat(*points[FOOT_FRAMES[1]])
        com = (
            sum(b.mass_kg * ca.vertcat(*c) for b, c in zip(self.bodies, coms, strict=True))
            / self.mass_kg
        )
        return ca.Function(
            "rabbit_stance",
            [qs, dqs],
            [M, Cdq, G, psw, ca.jacobian(psw, qs), com, ca.jacobian(com, qs), qe[:2]],
            ["q", "v"],
            ["M", "Cv", "G", "p_swing", "J_swing", "com", "J_com", "p_hip"],
        )

    # ----------------------------------------------------------------- Pinocchio numerics
    def stance_to_floating(self, q_s, v_s=None):
        """Floating state of the stance configuration (left foot pinned at the origin).

        Parameters
        ----------
        q_s, v_s : array_like
            Stance coordinates (5) and velocities (5, optional).

        Returns
        -------
        q_e, v_e, J_phi : numpy.ndarray
            Floating coordinates (7), velocities (7, zeros if ``v_s`` is None) and the
            7 x 5 map ``v_e = J_phi v_s``.
        """
        q_s = _vec(q_s, 5, "q_s")
        v_s = np.zeros(5) if v_s is None else _vec(v_s, 5, "v_s")
        m, d = self.pin_model, self.pin_data
        q0 = np.concatenate([[0.0, 0.0], q_s])
        pin.framesForwardKinematics(m, d, q0)
        foot = d.oMf[self.foot_frame_ids[0]].translation
        q_e = np.concatenate([[-foot[0], -foot[2]], q_s])
        pin.computeJointJacobians(m, d, q_e)
        pin.updateFramePlacements(m, d)
        J = pin.getFrameJacobian(m, d, self.foot_frame_ids[0], pin.LOCAL_WORLD_ALIGNED)
        J_phi = np.vstack([-J[[0, 2], 2:], np.eye(5)])
        return q_e, J_phi @ v_s, J_phi

    def stance_dynamics_pinocchio(self, q_s, v_s):
        """Stance-model ``M_s`` and ``C v + G`` by projecting Pinocchio's floating dynamics.

        Returns
        -------
        M_s, h_s : numpy.ndarray
            5 x 5 mass matrix and the 5-vector ``C(q, v) v + G(q)``.
        """
        q_e, v_e, J_phi = self.stance_to_floating(q_s, v_s)
        m, d = self.pin_model, self.pin_data
        M = pin.crba(m, d, q_e)
        M = np.triu(M) + np.triu(M, 1).T
        h = pin.nonLinearEffects(m, d, q_e, v_e)
        pin.forwardKinematics(m, d, q_e, v_e, np.zeros(7))
        pin.updateFramePlacements(m, d)
        drift = pin.getFrameClassicalAcceleration(
            m, d, self.foot_frame_ids[0], pin.LOCAL_WORLD_ALIGNED
        ).linear[[0, 2]]
        a_drift = np.concatenate([-drift, np.zeros(5)])
        return J_phi.T @ M @ J_phi, J_phi.T @ (h + M @ a_drift)

    def angular_momentum_pinocchio(self, q_e, v_e, point_m):
        """Angular momentum (y) about a world point (x, z), from Pinocchio's centroidal momentum."""
        m, d = self.pin_model, self.pin_data
        h = pin.computeCentroidalMomentum(m, d, _vec(q_e, 7, "q_e"), _vec(v_e, 7, "v_e"))
        r = d.com[0] - np.array([point_m[0], 0.0, point_m[1]])
        return float(h.angular[1] + np.cross(r, h.linear)[1])


def _vec(x, n: int, name: str) -> np.ndarray:
    a = np.asarray(x, dtype=float).reshape(-1)
    if a.shape != (n,) or not np.all(np.isfinite(a)):
        raise ShapeError(f"{name} must be {n} finite numbers, got shape {np.shape(x)}")
    return a


def stance_reaction_pinocchio(model: RabbitModel, q_s, v_s, a_s) -> np.ndarray:
    """Ground reaction (F_x, F_z) on the stance foot from Pinocchio's floating dynamics.

    The floating base rows of ``M_e a_e + h_e = B_e u + J_foot^T F`` carry no motor torque
    and ``J_foot``'s base columns are the identity, so ``F = (M_e a_e + h_e)[:2]`` with
    ``a_e = J_phi a_s + (drift)``.

    Parameters
    ----------
    model : RabbitModel
        The robot.
    q_s, v_s, a_s : array_like
        Stance coordinates, velocities and accelerations (5 each).

    Returns
    -------
    numpy.ndarray
        (F_x, F_z) in N.
    """
    q_e, v_e, J_phi = model.stance_to_floating(q_s, v_s)
    m, d = model.pin_model, model.pin_data
    pin.forwardKinematics(m, d, q_e, v_e, np.zeros(7))
    pin.updateFramePlacements(m, d)
    drift = pin.getFrameClassicalAcceleration(
        m, d, model.foot_frame_ids[0], pin.LOCAL_WORLD_ALIGNED
    ).linear[[0, 2]]
    a_e = J_phi @ _vec(a_s, 5, "a_s") + np.concatenate([-drift, np.zeros(5)])
    tau = pin.rnea(m, d, q_e, v_e, a_e)
    return np.asarray(tau[:2], dtype=float)
