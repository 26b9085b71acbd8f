"""CasADi twin of the biped for the gait optimiser, built with adam from the same URDF.

adam (``adam-robotics[casadi]``) gives the torso-rooted floating-base dynamics
(mass matrix, bias and gravity terms, frame kinematics and Jacobians) as CasADi
expressions, in the *mixed* velocity representation: the base velocity is the
torso origin's linear velocity and the angular velocity, both in world axes.
Restricted to the sagittal rows (x, z, pitch) this is exactly the 9-DOF floating
model of :class:`~twistwalk.model.biped.Biped`.

The single-support quantities are obtained *independently* of Pinocchio's
re-rooted stance model, by projecting the floating dynamics onto the manifold
where the stance foot is flat and fixed:

* torso pose ``H(q)`` from the foot pose, ``H = X_world_foot · FK_torso→foot(q)^-1``;
* base velocity from the foot constraint ``J_b v_b + J_s q̇_urdf = 0``, so
  ``v9 = Φ(q) q̇`` with ``Φ = [-J_b^-1 J_s P; P]`` and the bias
  ``v̇9 = Φ q̈ + ψ`` with ``ψ = [-J_b^-1 J̇ v9; 0]``;
* ``D = Φᵀ M Φ``, ``G = Φᵀ g``, ``C = Φᵀ (M ψ + h) - G`` (the constraint force
  does no work on Φ, ``J Φ = 0``);
* the ground wrench on the stance foot from the base rows,
  ``f = J_b^-T (M v̇9 + h)_base``.

All functions are :class:`casadi.Function` objects of plain vectors, so the
optimiser only composes them. Gravity is set to 9.81 m/s^2 (adam's default is
9.80665).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import casadi as cs
import numpy as np

from twistwalk.model.biped import NQ_FLOATING, NQ_STANCE
from twistwalk.model.conventions import (
    GRAVITY_M_S2,
    URDF_JOINTS,
    check_side,
    other_side,
    stance_to_urdf_matrix,
)
from twistwalk.robots.description import BASE_COORDINATES

if TYPE_CHECKING:
    from twistwalk.model.biped import Biped

__all__ = ["SymbolicBiped"]

_ROWS = [0, 2, 4]  # x, z, pitch of a 6D mixed-representation quantity
# planar base columns (x, z, pitch of the 6D base) + the robot's joints
_NB = len(BASE_COORDINATES)  # x, z, pitch: the floating model's base coordinates
_COLS9 = [0, 2, 4, *range(6, 6 + len(URDF_JOINTS))]


def _planar_pose(x: cs.SX, z: cs.SX, pitch: cs.SX) -> cs.SX:
    c, s = cs.cos(pitch), cs.sin(pitch)
    H = cs.SX.eye(4)
    H[0, 0], H[0, 2], H[2, 0], H[2, 2] = c, s, -s, c
    H[0, 3], H[2, 3] = x, z
    return H


class SymbolicBiped:
    """CasADi functions of the biped (see the module docstring for the derivation).

    Attributes are :class:`casadi.Function` built once; ``stance`` selects the leg.

    * ``floating_dynamics(q9, v9) -> (M9, b9)``
    * ``floating_point(name)(q9, v9) -> (p (2,), v (2,), J (2, 9))`` for contact corners
    * ``stance_dynamics[stance](q, v) -> (D, C, G)``
    * ``stance_inverse_dynamics[stance](q, v, a) -> Γ``
    * ``stance_reaction[stance](q, v, a) -> (Fx, Fz, My_ankle, zmp_x)``
    * ``stance_points[stance](q, v) -> (p (2, 6), pdot (2, 6))``, columns in
      :data:`~twistwalk.model.biped.STANCE_POINTS` order
    * ``stance_to_floating[stance](q, v) -> (q9, v9)`` (stance ankle at x = 0)
    * ``impact[stance, mode](q, v_minus) -> (v_plus_new, impulses (5,), heel_vz, toe_vz)``
    """

    def __init__(self, biped: Biped) -> None:
        from adam.casadi import KinDynComputations

        self.biped = biped
        #: The robot's description (names of its joints, legs, frames).
        self.robot = biped.robot
        self.kd = KinDynComputations(
            str(biped.urdf_path),
            list(URDF_JOINTS),
            gravity=np.array([0.0, 0.0, -GRAVITY_M_S2, 0.0, 0.0, 0.0]),
        )
        self.sole_depth_m = biped.sole_depth_m
        self._build_floating()
        self.stance_dynamics: dict[str, cs.Function] = {}
        self.stance_inverse_dynamics: dict[str, cs.Function] = {}
        self.stance_reaction: dict[str, cs.Function] = {}
        self.stance_points: dict[str, cs.Function] = {}
        self.stance_to_floating: dict[str, cs.Function] = {}
        self.impact: dict[tuple[str, str], cs.Function] = {}
        for side in ("left", "right"):
            self._build_stance(side)

    # ------------------------------------------------------------------ helpers
    def _base(self, q9: cs.SX) -> cs.SX:
        return _planar_pose(q9[0], q9[1], q9[2])

    def _v12(self, v9: cs.SX) -> cs.SX:
        z = cs.SX(1, 1)
        return cs.vertcat(v9[0], z, v9[1], z, v9[2], z, v9[_NB:])

    def _M9_b9(self, q9: cs.SX, v9: cs.SX) -> tuple[cs.SX, cs.SX, cs.SX]:
        H, s = self._base(q9), q9[_NB:]
        v12 = self._v12(v9)
        M = self.kd.mass_matrix(H, s)[_COLS9, _COLS9]
        h = self.kd.bias_force(H, s, v12[:6], v12[6:])[_COLS9]
        g = self.kd.gravity_term(H, s)[_COLS9]
        return M, h, g

    def _frame_J9(self, frame: str, q9: cs.SX) -> cs.SX:
        J = self.kd.jacobian(frame, self._base(q9), q9[_NB:])
        return J[_ROWS, _COLS9]

    def _frame_Jdot_v9(self, frame: str, q9: cs.SX, v9: cs.SX) -> cs.SX:
        v12 = self._v12(v9)
        Jd = self.kd.jacobian_dot(frame, self._base(q9), q9[_NB:], v12[:6], v12[6:])
        return (Jd @ v12)[_ROWS]

    def _frame_xz(self, frame: str, q9: cs.SX) -> cs.SX:
        T = self.kd.forward_kinematics(frame, self._base(q9), q9[_NB:])
        return cs.vertcat(T[0, 3], T[2, 3])

    # ------------------------------------------------------------------ floating
    def _build_floating(self) -> None:
        q9, v9 = cs.SX.sym("q9", NQ_FLOATING), cs.SX.sym("v9", NQ_FLOATING)
        M, h, _ = self._M9_b9(q9, v9)
        self.floating_dynamics = cs.Function(
            "floating_dynamics", [q9, v9], [M, h], ["q9", "v9"], ["M", "b"]
        )
        self._floating_points = {}
        for name in (*self.robot.contact_frames, self.robot.root_link):
            J = self._frame_J9(name, q9)[:2, :]
            self._floating_points[name] = cs.Function(
                f"point_{name}",
                [q9, v9],
                [self._frame_xz(name, q9), J @ v9, J],
                ["q9", "v9"],
                ["p", "v", "J"],
            )
        self.foot_jacobian = {
            leg.side: cs.Function(
                f"foot_jacobian_{leg.side}", [q9], [self._frame_J9(leg.foot_link, q9)]
            )
            for leg in self.robot.legs
        }

    def floating_point(self, name: str) -> cs.Function:
        """Return the function (q9, v9) -> (p, v, J) of a contact corner or the root link."""
        return self._floating_points[name]

    # ------------------------------------------------------------------ stance
    def _build_stance(self, stance: str) -> None:
        stance = check_side(stance)
        swing = other_side(stance)
        n = NQ_STANCE
        q, v, a = cs.SX.sym("q", n), cs.SX.sym("v", n), cs.SX.sym("a", n)
        q9, v9, Jb, Phi, psi = self._stance_state(stance, q, v)
        M, h, g = self._M9_b9(q9, v9)
        D = Phi.T @ M @ Phi
        G = Phi.T @ g
        C = Phi.T @ (M @ psi + h) - G
        self.stance_to_floating[stance] = cs.Function(
            f"stance_to_floating_{stance}", [q, v], [q9, v9], ["q", "v"], ["q9", "v9"]
        )
        self.stance_dynamics[stance] = cs.Function(
            f"stance_dynamics_{stance}", [q, v], [D, C, G], ["q", "v"], ["D", "C", "G"]
        )
        tau = D @ a + C + G
        self.stance_inverse_dynamics[stance] = cs.Function(
            f"stance_inverse_dynamics_{stance}", [q, v, a], [tau], ["q", "v", "a"], ["tau"]
        )
        self._build_stance_reaction(stance, q, v, a, M, h, Jb, Phi, psi)
        self._build_stance_points(stance, swing, q, v, q9, v9)
        self._build_impact(stance, swing, q, v, q9, v9, M)

    def _stance_state(
        self, stance: str, q: cs.SX, v: cs.SX
    ) -> tuple[cs.SX, cs.SX, cs.SX, cs.SX, cs.SX]:
        """Return the flat-stance-foot floating state ``(q9, v9, J_b, Phi, psi)`` (module doc)."""
        P = cs.DM(stance_to_urdf_matrix(stance))
        s, sd = P @ q, P @ v
        # torso pose from the flat stance foot at (0, sole depth)
        foot = self.robot.leg(stance).foot_link
        T_tf = self.kd.forward_kinematics(foot, cs.SX.eye(4), s)
        R, p = T_tf[:3, :3], T_tf[:3, 3]
        X_wf = cs.SX.eye(4)
        X_wf[2, 3] = self.sole_depth_m
        Tinv = cs.SX.eye(4)
        Tinv[:3, :3] = R.T
        Tinv[:3, 3] = -R.T @ p
        H = X_wf @ Tinv
        pitch = cs.atan2(H[0, 2], H[0, 0])
        q9 = cs.vertcat(H[0, 3], H[2, 3], pitch, s)
        # velocity map v9 = Phi v
        Jf = self._frame_J9(foot, q9)
        Jb, Js = Jf[:, :3], Jf[:, 3:]
        vb = -cs.solve(Jb, Js @ sd)
        v9 = cs.vertcat(vb, sd)
        Phi = cs.jacobian(v9, v)
        Jdv = self._frame_Jdot_v9(foot, q9, v9)
        psi = cs.vertcat(-cs.solve(Jb, Jdv), cs.SX(NQ_STANCE, 1))
        return q9, v9, Jb, Phi, psi

    def _build_stance_reaction(
        self,
        stance: str,
        q: cs.SX,
        v: cs.SX,
        a: cs.SX,
        M: cs.SX,
        h: cs.SX,
        Jb: cs.SX,
        Phi: cs.SX,
        psi: cs.SX,
    ) -> None:
        """Build ``stance_reaction[stance]``: the ground wrench from the base rows."""
        acc9 = Phi @ a + psi
        w_base = (M @ acc9 + h)[:3]
        f = cs.solve(Jb.T, w_base)  # (Fx, Fz, My) at the ankle, world axes
        fx, fz, my = f[0], f[1], f[2]
        zmp = -(my + self.sole_depth_m * fx) / fz
        self.stance_reaction[stance] = cs.Function(
            f"stance_reaction_{stance}",
            [q, v, a],
            [fx, fz, my, zmp],
            ["q", "v", "a"],
            ["Fx", "Fz", "My", "zmp_x"],
        )

    def _build_stance_points(
        self, stance: str, swing: str, q: cs.SX, v: cs.SX, q9: cs.SX, v9: cs.SX
    ) -> None:
        """Build ``stance_points[stance]``: positions and velocities of the named points."""
        pos, vel = [], []
        # the frames of the description's stance points (STANCE_POINTS), in their order
        for frame in self.robot.stance_point_frames(stance):
            pos.append(self._frame_xz(frame, q9))
            vel.append(self._frame_J9(frame, q9)[:2, :] @ v9)
        self.stance_points[stance] = cs.Function(
            f"stance_points_{stance}",
            [q, v],
            [cs.horzcat(*pos), cs.horzcat(*vel)],
            ["q", "v"],
            ["p", "pdot"],
        )

    def _build_impact(
        self, stance: str, swing: str, q: cs.SX, v: cs.SX, q9: cs.SX, v9: cs.SX, M: cs.SX
    ) -> None:
        """Build ``impact[stance, mode]`` for both modes (spec section 3)."""
        Pn = cs.DM(stance_to_urdf_matrix(swing))
        vminus = cs.SX.sym("v_minus", NQ_STANCE)
        v9m = cs.substitute(v9, v, vminus)
        old = self.robot.leg(stance)
        E_land = self._frame_J9(self.robot.leg(swing).foot_link, q9)
        E_toe = self._frame_J9(old.toe, q9)[:2, :]
        heel_J = self._frame_J9(old.heel, q9)[1, :]
        toe_J = E_toe[1, :]
        for mode, E in (("toe-held", cs.vertcat(E_land, E_toe)), ("released", E_land)):
            k = E.shape[0]
            K = cs.blockcat([[M, -E.T], [E, cs.SX(k, k)]])
            sol = cs.solve(K, cs.vertcat(M @ v9m, cs.SX(k, 1)))
            v9p, imp = sol[:NQ_FLOATING], sol[NQ_FLOATING:]
            if mode == "released":
                imp = cs.vertcat(imp, cs.SX(2, 1))
            v_new = Pn.T @ v9p[_NB:]
            self.impact[(stance, mode)] = cs.Function(
                f"impact_{stance}_{mode.replace('-', '_')}",
                [q, vminus],
                [v_new, v9p, imp, heel_J @ v9p, toe_J @ v9p],
                ["q", "v_minus"],
                ["v_plus_new", "v9_plus", "impulse", "heel_vz", "toe_vz"],
            )
