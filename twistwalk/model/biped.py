"""The biped: Pinocchio models built from the URDF, dynamics and kinematics.

:func:`load_biped` returns a :class:`Biped` holding

* the 9-DOF planar floating model (root x, z, pitch of the torso at the hip, then
  the six URDF joints), used by the simulator;
* the 6-DOF single-support model for either stance leg, built with Pinocchio's
  model-building API by re-rooting the URDF tree at the stance foot, in the
  spec's stance coordinates (:mod:`twistwalk.model.conventions`).

World frame: x forward, z up; the stance model has its stance ankle at x = 0 and
the sole on the ground z = 0.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
import pinocchio as pin

from twistwalk.errors import ModelError
from twistwalk.model.conventions import (
    CONTACT_FRAMES,
    GRAVITY_M_S2,
    URDF_JOINTS,
    Side,
    as_vector,
    check_side,
    other_side,
    root_pitch,
    stance_to_urdf_matrix,
)
from twistwalk.model.urdf import UrdfInfo, read_urdf
from twistwalk.robots.declarations import BIPED7
from twistwalk.robots.description import BASE_COORDINATES, HIP_POINT

#: The robot this model is built for (joint order, legs, feet: its declaration).
ROBOT = BIPED7

#: Planar rows (x, z, pitch) of a 6D spatial quantity (linear x, y, z, angular x, y, z).
PLANAR_ROWS = (0, 2, 4)

#: Named points of the stance model's kinematics (the description's
#: :attr:`~twistwalk.robots.RobotDeclaration.stance_points`: ``stance_heel``,
#: ``stance_toe``, ``swing_heel``, ``swing_toe``, ``swing_ankle``, ``hip``).
STANCE_POINTS: tuple[str, ...] = ROBOT.stance_points

#: Sizes of the stance and floating models' configurations.
NQ_STANCE = len(ROBOT.stance_coordinates)
NQ_FLOATING = len(BASE_COORDINATES) + len(URDF_JOINTS)


@dataclass(frozen=True)
class StanceReaction:
    """Ground reaction on the stance foot implied by a single-support motion.

    Attributes
    ----------
    force_x_N, force_z_N : float
        Horizontal and vertical ground force on the foot (world frame).
    moment_y_ankle_Nm : float
        Moment of the ground reaction about the stance ankle axis (+y).
    zmp_x_m : float
        ZMP (centre of pressure) on the ground, relative to the stance ankle
        (the heel corner is at a negative x, the toe at a positive one).
    """

    force_x_N: float
    force_z_N: float
    moment_y_ankle_Nm: float
    zmp_x_m: float


@dataclass(frozen=True)
class PointKinematics:
    """Position, velocity and Jacobian of a point in the sagittal plane.

    Attributes
    ----------
    position_m : np.ndarray
        (x, z) in the world frame, shape (2,).
    velocity_m_s : np.ndarray
        (ẋ, ż), shape (2,).
    jacobian : np.ndarray
        ∂(x, z)/∂q, shape (2, n) with n = 6 (stance model) or 9 (floating model).
    """

    position_m: np.ndarray
    velocity_m_s: np.ndarray
    jacobian: np.ndarray


def _sym(M: np.ndarray) -> np.ndarray:
    """Symmetrise the upper triangle that Pinocchio's CRBA fills."""
    U = np.triu(M)
    return U + np.triu(M, 1).T


class Biped:
    """The seven-link planar biped: models, dynamics, kinematics, conversions.

    Build with :func:`load_biped`. Joint-space arrays of the floating model use the
    order ``(x, z, pitch) + URDF_JOINTS``; stance arrays use
    :data:`~twistwalk.model.conventions.STANCE_JOINTS`.
    """

    def __init__(self, info: UrdfInfo) -> None:
        #: The robot's declaration (joint order, legs, feet; :mod:`twistwalk.robots`).
        self.robot = ROBOT
        self.urdf = info
        self.urdf_path: Path = info.path
        self.torque_limit_Nm: np.ndarray = info.torque_limit_Nm.copy()
        self.speed_limit_rad_s: np.ndarray = info.speed_limit_rad_s.copy()
        self.floating_model = self._build_floating(info)
        self.floating_data = self.floating_model.createData()
        fm = self.floating_model
        self.floating_joint_ids = {name: fm.getJointId(name) for name in URDF_JOINTS}
        self.frame_ids = {}
        feet = tuple(leg.foot_link for leg in ROBOT.legs)
        for name in (*CONTACT_FRAMES, ROBOT.root_link, *feet):
            if not fm.existFrame(name):
                raise ModelError(f"URDF file {str(info.path)!r} has no frame {name!r} in Pinocchio")
            self.frame_ids[name] = fm.getFrameId(name)
        self._check_feet()
        self.stance_models = {leg.side: self._build_stance(leg.side) for leg in ROBOT.legs}
        self.stance_datas = {side: m.createData() for side, m in self.stance_models.items()}
        self.total_mass_kg = float(pin.computeTotalMass(fm))

    # ------------------------------------------------------------------ building
    @staticmethod
    def _build_floating(info: UrdfInfo) -> pin.Model:
        root = pin.JointModelComposite()
        root.addJoint(pin.JointModelPX())
        root.addJoint(pin.JointModelPZ())
        root.addJoint(pin.JointModelRY())
        try:
            model = pin.buildModelFromUrdf(str(info.path), root, "root")
        except Exception as exc:  # Pinocchio raises RuntimeError/ValueError with its text
            raise ModelError(f"Pinocchio cannot load URDF file {str(info.path)!r}: {exc}") from None
        order = [model.names[j] for j in range(2, model.njoints)]
        if order != list(URDF_JOINTS):
            raise ModelError(
                f"URDF file {str(info.path)!r}: joints {order} are not the expected chain "
                f"{list(URDF_JOINTS)} (torso root, left leg then right leg)"
            )
        model.gravity.linear = np.array([0.0, 0.0, -GRAVITY_M_S2])
        return model

    def _check_feet(self) -> None:
        fm = self.floating_model
        for leg in ROBOT.legs:
            heel = fm.frames[self.frame_ids[leg.heel]].placement.translation
            toe = fm.frames[self.frame_ids[leg.toe]].placement.translation
            foot_joint = fm.frames[self.frame_ids[leg.foot_link]].parentJoint
            for name in leg.contact_frames:
                if fm.frames[self.frame_ids[name]].parentJoint != foot_joint:
                    raise ModelError(
                        f"URDF file {str(self.urdf_path)!r}: frame {name} is not fixed "
                        f"to {leg.foot_link}"
                    )
            if not (abs(heel[2] - toe[2]) < 1e-12 and toe[0] > heel[0] and heel[2] < 0):
                raise ModelError(
                    f"URDF file {str(self.urdf_path)!r}: {leg.side} heel {heel.tolist()} and toe "
                    f"{toe.tolist()} must lie on a flat sole below the ankle, toe ahead of heel"
                )

    @cached_property
    def sole_depth_m(self) -> float:
        """Height of the ankle axis above a flat sole (from the heel frame of the URDF)."""
        fm = self.floating_model
        return float(-fm.frames[self.frame_ids[ROBOT.legs[0].heel]].placement.translation[2])

    @cached_property
    def heel_x_m(self) -> float:
        """Heel corner x in the foot frame (negative: behind the ankle)."""
        fm = self.floating_model
        return float(fm.frames[self.frame_ids[ROBOT.legs[0].heel]].placement.translation[0])

    @cached_property
    def toe_x_m(self) -> float:
        """Toe corner x in the foot frame (positive: ahead of the ankle)."""
        fm = self.floating_model
        return float(fm.frames[self.frame_ids[ROBOT.legs[0].toe]].placement.translation[0])

    def _build_stance(self, stance: Side) -> pin.Model:
        """Re-root the URDF tree at the ``stance`` foot (spec section 2 coordinates).

        URDF joint j between parent link A and child link B: X_A->B = P_j R_y(θ_j),
        the rotation happening at B's frame origin. Walking the chain backwards
        (from B to A) the same joint is X_B->A = R_y(-θ_j) P_j^-1, so a standard
        revolute-y joint with q = -θ_j located at B's origin, followed by the fixed
        placement P_j^-1 to A's frame. Forward joints (swing leg) are copied.
        """
        fm = self.floating_model
        lead, trail = ROBOT.leg(stance), ROBOT.leg(other_side(stance))
        jid = {name: fm.getJointId(name) for name in URDF_JOINTS}
        P = {name: fm.jointPlacements[jid[name]] for name in URDF_JOINTS}
        inertia = {ROBOT.root_link: fm.inertias[1]}
        for leg in ROBOT.legs:
            inertia.update(
                {link: fm.inertias[jid[j]] for j, link in zip(leg.joints, leg.links, strict=True)}
            )
        m = pin.Model()
        m.name = f"{ROBOT.name}_stance_{stance}"
        m.gravity.linear = np.array([0.0, 0.0, -GRAVITY_M_S2])
        foot_in_world = pin.SE3(np.eye(3), np.array([0.0, 0.0, self.sole_depth_m]))
        # frames fixed to the world: the stance foot and its corners
        stance_foot = _role("stance", lead.foot_link)
        m.addFrame(pin.Frame(stance_foot, 0, 0, foot_in_world, pin.FrameType.OP_FRAME))
        for corner in lead.contact_frames:
            pl = fm.frames[self.frame_ids[corner]].placement
            m.addFrame(pin.Frame(_role("stance", corner), 0, 0, foot_in_world * pl,
                                 pin.FrameType.OP_FRAME))  # fmt: skip
        # backward chain: stance ankle, knee, hip (each joint carries the link above it)
        parent, placement = 0, foot_in_world
        for i in reversed(range(len(lead.joints))):
            joint = lead.joints[i]
            body = lead.links[i - 1] if i > 0 else ROBOT.root_link
            j = m.addJoint(parent, pin.JointModelRY(), placement, _role("stance", joint))
            Pinv = P[joint].inverse()
            m.appendBodyToJoint(j, Pinv.act(inertia[body]), pin.SE3.Identity())
            frame = body if body == ROBOT.root_link else _role("stance", body)
            m.addFrame(pin.Frame(frame, j, 0, Pinv, pin.FrameType.OP_FRAME))
            parent, placement = j, Pinv
        torso_joint, torso_in_joint = parent, placement
        m.addFrame(pin.Frame(HIP_POINT, torso_joint, 0, torso_in_joint, pin.FrameType.OP_FRAME))
        # forward chain: swing hip, knee, ankle
        parent = torso_joint
        for k, (joint, body) in enumerate(zip(trail.joints, trail.links, strict=True)):
            pl = torso_in_joint * P[joint] if k == 0 else P[joint]
            j = m.addJoint(parent, pin.JointModelRY(), pl, _role("swing", joint))
            m.appendBodyToJoint(j, inertia[body], pin.SE3.Identity())
            m.addFrame(pin.Frame(_role("swing", body), j, 0, pin.SE3.Identity(),
                                 pin.FrameType.OP_FRAME))  # fmt: skip
            parent = j
        m.addFrame(pin.Frame(_role("swing", trail.joints[-1]), parent, 0,
                             pin.SE3.Identity(), pin.FrameType.OP_FRAME))  # fmt: skip
        for corner in trail.contact_frames:
            pl = fm.frames[self.frame_ids[corner]].placement
            m.addFrame(pin.Frame(_role("swing", corner), parent, 0, pl,
                                 pin.FrameType.OP_FRAME))  # fmt: skip
        return m

    # ------------------------------------------------------------------ stance model
    def stance_foot_mass_kg(self, stance: str = "left") -> float:
        """Mass of the stance foot (fixed to the ground in the stance model)."""
        stance = check_side(stance)
        ankle = ROBOT.leg(stance).joints[-1]
        return float(self.floating_model.inertias[self.floating_joint_ids[ankle]].mass)

    def stance_dynamics(
        self, q: np.ndarray, v: np.ndarray, stance: str = "left"
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Single-support dynamics D(q) q̈ + C(q, q̇) + G(q) = Γ (paper eq. (5)).

        Parameters
        ----------
        q, v : np.ndarray
            Stance coordinates (rad) and their rates (rad/s), shape (6,).
        stance : {'left', 'right'}
            The stance leg.

        Returns
        -------
        D : np.ndarray
            Inertia matrix (6, 6), by CRBA.
        C : np.ndarray
            Centrifugal and Coriolis vector (6,), by RNEA at zero acceleration minus G.
        G : np.ndarray
            Gravity vector (6,).
        """
        stance = check_side(stance)
        q = as_vector(q, "q", NQ_STANCE)
        v = as_vector(v, "v", NQ_STANCE)
        m, d = self.stance_models[stance], self.stance_datas[stance]
        D = _sym(pin.crba(m, d, q))
        G = pin.computeGeneralizedGravity(m, d, q).copy()
        C = pin.rnea(m, d, q, v, np.zeros(NQ_STANCE)) - G
        return D, C, G

    def stance_inverse_dynamics(
        self, q: np.ndarray, v: np.ndarray, a: np.ndarray, stance: str = "left"
    ) -> np.ndarray:
        """Joint torques Γ (stance convention, N m) realising (q, v, a) in single support."""
        stance = check_side(stance)
        n = NQ_STANCE
        q, v, a = as_vector(q, "q", n), as_vector(v, "v", n), as_vector(a, "a", n)
        m, d = self.stance_models[stance], self.stance_datas[stance]
        return pin.rnea(m, d, q, v, a).copy()

    def stance_reaction(
        self, q: np.ndarray, v: np.ndarray, a: np.ndarray, stance: str = "left"
    ) -> StanceReaction:
        """Ground reaction on the flat stance foot and ZMP implied by (q, v, a).

        The force the stance foot transmits to the tibia comes from Pinocchio's RNEA
        (``data.f[1]``); the ground also carries the foot's own weight.
        """
        stance = check_side(stance)
        n = NQ_STANCE
        q, v, a = as_vector(q, "q", n), as_vector(v, "v", n), as_vector(a, "a", n)
        m, d = self.stance_models[stance], self.stance_datas[stance]
        pin.rnea(m, d, q, v, a)
        # spatial force on the tibia subtree, about the world origin (joint 1's parent is the
        # world, so liMi[1], which RNEA updates, is its world placement; oMi is not updated)
        f_world = d.liMi[1].act(d.f[1])
        foot = self.floating_model.inertias[self.floating_joint_ids[ROBOT.leg(stance).joints[-1]]]
        stance_foot = m.getFrameId(_role("stance", ROBOT.leg(stance).foot_link))
        foot_com = m.frames[stance_foot].placement.act(foot.lever)
        weight = np.array([0.0, 0.0, foot.mass * GRAVITY_M_S2])
        force = f_world.linear + weight
        moment_o = f_world.angular + np.cross(foot_com, weight)
        ankle = np.array([0.0, 0.0, self.sole_depth_m])
        moment_a = moment_o - np.cross(ankle, force)
        fx, fz, my = float(force[0]), float(force[2]), float(moment_a[1])
        zmp = -(my + self.sole_depth_m * fx) / fz if fz != 0.0 else float("nan")
        return StanceReaction(force_x_N=fx, force_z_N=fz, moment_y_ankle_Nm=my, zmp_x_m=zmp)

    def stance_kinematics(
        self, q: np.ndarray, v: np.ndarray | None = None, stance: str = "left"
    ) -> dict[str, PointKinematics]:
        """Kinematics of the named points (:data:`STANCE_POINTS`) in the stance model.

        The stance ankle is at x = 0 and its sole on z = 0. Jacobians are ∂(x, z)/∂q
        (2, 6); the hip is the torso frame origin (the paper's eq. (11) point).
        """
        stance = check_side(stance)
        q = as_vector(q, "q", NQ_STANCE)
        v = np.zeros(NQ_STANCE) if v is None else as_vector(v, "v", NQ_STANCE)
        m, d = self.stance_models[stance], self.stance_datas[stance]
        pin.computeJointJacobians(m, d, q)
        pin.forwardKinematics(m, d, q, v)
        pin.updateFramePlacements(m, d)
        out = {}
        for name in STANCE_POINTS:
            fid = m.getFrameId(name)
            J = pin.getFrameJacobian(m, d, fid, pin.LOCAL_WORLD_ALIGNED)[[0, 2], :]
            p = d.oMf[fid].translation[[0, 2]].copy()
            out[name] = PointKinematics(position_m=p, velocity_m_s=J @ v, jacobian=J.copy())
        return out

    def hip_jacobian(self, q: np.ndarray, stance: str = "left") -> np.ndarray:
        """J of the paper's eq. (11): (ẋ_hip, ż_hip) = J q̇ in single support, shape (2, 6)."""
        return self.stance_kinematics(q, None, stance)[HIP_POINT].jacobian

    def swing_foot_pitch(self, q: np.ndarray) -> float:
        """Absolute pitch of the swing foot (rad) with the stance foot flat: sum of q."""
        return float(np.sum(as_vector(q, "q", NQ_STANCE)))

    # ------------------------------------------------------------------ conversions
    def stance_to_floating(
        self,
        q: np.ndarray,
        v: np.ndarray,
        stance: str = "left",
        stance_ankle_x_m: float = 0.0,
    ) -> tuple[np.ndarray, np.ndarray]:
        """9-DOF state (q9, v9) of a single-support state with the stance foot flat.

        ``stance_ankle_x_m`` is the stance ankle's horizontal position.
        """
        stance = check_side(stance)
        q = as_vector(q, "q", NQ_STANCE)
        v = as_vector(v, "v", NQ_STANCE)
        kin = self.stance_kinematics(q, v, stance)[HIP_POINT]
        P = stance_to_urdf_matrix(stance)
        nb = len(BASE_COORDINATES)
        q9 = np.empty(NQ_FLOATING)
        v9 = np.empty(NQ_FLOATING)
        q9[0] = kin.position_m[0] + float(stance_ankle_x_m)
        q9[1] = kin.position_m[1]
        q9[2] = root_pitch(q)
        q9[nb:] = P @ q
        v9[:2] = kin.velocity_m_s
        v9[2] = root_pitch(v)
        v9[nb:] = P @ v
        return q9, v9

    def floating_to_stance(
        self, q9: np.ndarray, v9: np.ndarray, stance: str = "left"
    ) -> tuple[np.ndarray, np.ndarray, float, float]:
        """Stance coordinates of a 9-DOF state: (q, v, stance ankle x (m), stance foot pitch (rad)).

        The stance angles are relative angles, so they are defined whatever the
        foot's pose; the foot pitch and ankle position tell how far the state is
        from the stance model's flat-foot manifold.
        """
        stance = check_side(stance)
        q9 = as_vector(q9, "q9", NQ_FLOATING)
        v9 = as_vector(v9, "v9", NQ_FLOATING)
        P = stance_to_urdf_matrix(stance)
        nb = len(BASE_COORDINATES)
        q = P.T @ q9[nb:]
        v = P.T @ v9[nb:]
        fm, fd = self.floating_model, self.floating_data
        pin.framesForwardKinematics(fm, fd, q9)
        foot = fd.oMf[self.frame_ids[ROBOT.leg(stance).foot_link]]
        pitch = float(np.arctan2(foot.rotation[0, 2], foot.rotation[0, 0]))
        return q, v, float(foot.translation[0]), pitch

    # ------------------------------------------------------------------ floating model
    def floating_dynamics(self, q9: np.ndarray, v9: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Mass matrix M (9, 9) and bias b (9,) = C v + g of the floating model."""
        q9 = as_vector(q9, "q9", NQ_FLOATING)
        v9 = as_vector(v9, "v9", NQ_FLOATING)
        fm, fd = self.floating_model, self.floating_data
        M = _sym(pin.crba(fm, fd, q9))
        b = pin.rnea(fm, fd, q9, v9, np.zeros(NQ_FLOATING)).copy()
        return M, b

    def floating_points(
        self, q9: np.ndarray, v9: np.ndarray | None = None
    ) -> dict[str, PointKinematics]:
        """Kinematics of the 4 contact corners and the hip in the floating model (J: (2, 9))."""
        q9 = as_vector(q9, "q9", NQ_FLOATING)
        v9 = np.zeros(NQ_FLOATING) if v9 is None else as_vector(v9, "v9", NQ_FLOATING)
        fm, fd = self.floating_model, self.floating_data
        pin.computeJointJacobians(fm, fd, q9)
        pin.forwardKinematics(fm, fd, q9, v9)
        pin.updateFramePlacements(fm, fd)
        out = {}
        for name in (*CONTACT_FRAMES, ROBOT.root_link):
            fid = self.frame_ids[name]
            J = pin.getFrameJacobian(fm, fd, fid, pin.LOCAL_WORLD_ALIGNED)[[0, 2], :]
            out[HIP_POINT if name == ROBOT.root_link else name] = PointKinematics(
                position_m=fd.oMf[fid].translation[[0, 2]].copy(),
                velocity_m_s=J @ v9,
                jacobian=J.copy(),
            )
        return out

    def foot_jacobian(self, q9: np.ndarray, side: str) -> np.ndarray:
        """Planar Jacobian (3, 9) of the foot frame (ankle): rows ẋ, ż, pitch rate."""
        side = check_side(side, "side")
        q9 = as_vector(q9, "q9", NQ_FLOATING)
        fm, fd = self.floating_model, self.floating_data
        J = pin.computeFrameJacobian(
            fm, fd, q9, self.frame_ids[ROBOT.leg(side).foot_link], pin.LOCAL_WORLD_ALIGNED
        )
        return J[list(PLANAR_ROWS), :].copy()

    def center_of_mass(
        self, q9: np.ndarray, v9: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Whole-body centre of mass (x, z) and its velocity, from the floating model."""
        q9 = as_vector(q9, "q9", NQ_FLOATING)
        v9 = np.zeros(NQ_FLOATING) if v9 is None else as_vector(v9, "v9", NQ_FLOATING)
        pin.centerOfMass(self.floating_model, self.floating_data, q9, v9)
        return (
            self.floating_data.com[0][[0, 2]].copy(),
            self.floating_data.vcom[0][[0, 2]].copy(),
        )

    def kinetic_energy(self, q9: np.ndarray, v9: np.ndarray) -> float:
        """Kinetic energy (J) of the floating model."""
        M, _ = self.floating_dynamics(q9, v9)
        return float(0.5 * v9 @ M @ v9)

    def potential_energy(self, q9: np.ndarray) -> float:
        """Gravitational potential energy (J), zero at z = 0."""
        com, _ = self.center_of_mass(q9)
        return float(self.total_mass_kg * GRAVITY_M_S2 * com[1])

    def standing_state(self) -> tuple[np.ndarray, np.ndarray]:
        """Return the all-zero posture standing on both flat feet: (q9, v9), ankles at x = 0."""
        q9 = np.zeros(NQ_FLOATING)
        q9[1] = -self._leg_bottom_z()
        return q9, np.zeros(NQ_FLOATING)

    def _leg_bottom_z(self) -> float:
        fm, fd = self.floating_model, self.floating_data
        pin.framesForwardKinematics(fm, fd, np.zeros(NQ_FLOATING))
        return float(fd.oMf[self.frame_ids[ROBOT.legs[0].heel]].translation[2])

    @cached_property
    def symbolic(self):  # -> twistwalk.model.symbolic.SymbolicBiped
        """CasADi twin of this biped (built lazily with adam from the same URDF)."""
        from twistwalk.model.symbolic import SymbolicBiped

        return SymbolicBiped(self)


def _role(role: str, name: str) -> str:
    """Return the stance model's name of a leg's joint, link or frame (``swing_toe``)."""
    return ROBOT.role_name(role, name)


def load_biped(urdf_path: str | Path | None = None) -> Biped:
    """Load the biped from ``urdf_path`` (default: the bundled ``biped7.urdf``).

    Raises
    ------
    ModelError
        If the file is missing, malformed or lacks the expected joints or frames.
    """
    return Biped(read_urdf(urdf_path))


__all__ = [
    "NQ_FLOATING",
    "NQ_STANCE",
    "Biped",
    "PointKinematics",
    "STANCE_POINTS",
    "StanceReaction",
    "load_biped",
]
