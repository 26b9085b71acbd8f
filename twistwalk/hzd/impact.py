"""Rigid, inelastic impact of a point foot (Hurmuzlu-Marghitu / Grizzle's map) and relabelling.

At impact the swing (right) foot of the stance model touches the ground. With the floating
model's mass matrix ``D``, the swing foot Jacobian ``E`` ((x, z) rows) and the impulse
``F = (F_x, F_z)`` acting on the new stance foot::

    D (v_e+ - v_e-) = E^T F,        E v_e+ = 0          (the new stance foot sticks)

The old stance foot is free (it lifts if its post-impact vertical speed is positive). The new
stance model's state is the relabelled ``q_s+ = R q_s-``, ``v_s+ = R v_e+[2:]`` with the
permutation :data:`twistwalk.hzd.model.RELABEL`.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
import pinocchio as pin

from twistwalk.errors import ShapeError
from twistwalk.hzd.model import RELABEL, RabbitModel


@dataclass(frozen=True)
class PointImpact:
    """Result of one impact.

    Attributes
    ----------
    q_plus, v_plus : numpy.ndarray
        Relabelled post-impact stance state (5 + 5).
    v_floating_minus, v_floating_plus : numpy.ndarray
        Floating velocities (7) before and after, legs not yet relabelled.
    q_floating : numpy.ndarray
        Floating configuration (7) at impact, old stance foot at the origin.
    impulse_n_s : numpy.ndarray
        Impulse (F_x, F_z) on the new stance foot.
    old_stance_foot_velocity_m_s : numpy.ndarray
        Post-impact (x, z) velocity of the lifting foot.
    new_stance_point_m : numpy.ndarray
        World (x, z) of the new stance foot.
    """

    q_plus: np.ndarray
    v_plus: np.ndarray
    v_floating_minus: np.ndarray
    v_floating_plus: np.ndarray
    q_floating: np.ndarray
    impulse_n_s: np.ndarray
    old_stance_foot_velocity_m_s: np.ndarray
    new_stance_point_m: np.ndarray

    def __post_init__(self) -> None:
        for name in ("q_plus", "v_plus", "impulse_n_s"):
            if not np.all(np.isfinite(getattr(self, name))):
                raise ShapeError(f"impact: {name} is not finite")

    @property
    def friction_ratio(self) -> float:
        """``|F_x / F_z|`` of the impulse."""
        return float(abs(self.impulse_n_s[0] / self.impulse_n_s[1]))


def impact_pinocchio(model: RabbitModel, q_s, v_s) -> PointImpact:
    """Impact map evaluated with Pinocchio's floating dynamics.

    Parameters
    ----------
    model : RabbitModel
        The robot.
    q_s, v_s : array_like
        Pre-impact stance state (5 + 5); the swing foot should be on the ground.

    Returns
    -------
    PointImpact
        The post-impact relabelled state and the impulse.
    """
    q_e, v_e, _ = model.stance_to_floating(q_s, v_s)
    m, d = model.pin_model, model.pin_data
    D = pin.crba(m, d, q_e)
    D = np.triu(D) + np.triu(D, 1).T
    pin.computeJointJacobians(m, d, q_e)
    pin.updateFramePlacements(m, d)
    left, right = model.foot_frame_ids
    E = pin.getFrameJacobian(m, d, right, pin.LOCAL_WORLD_ALIGNED)[[0, 2], :]
    E_old = pin.getFrameJacobian(m, d, left, pin.LOCAL_WORLD_ALIGNED)[[0, 2], :]
    kkt = np.block([[D, -E.T], [E, np.zeros((2, 2))]])
    sol = np.linalg.solve(kkt, np.concatenate([D @ v_e, np.zeros(2)]))
    v_plus_e, impulse = sol[:7], sol[7:]
    point = d.oMf[right].translation[[0, 2]].copy()
    return PointImpact(
        q_plus=RELABEL @ q_e[2:],
        v_plus=RELABEL @ v_plus_e[2:],
        v_floating_minus=v_e,
        v_floating_plus=v_plus_e,
        q_floating=q_e,
        impulse_n_s=impulse,
        old_stance_foot_velocity_m_s=E_old @ v_plus_e,
        new_stance_point_m=point,
    )


def impact_casadi(model: RabbitModel) -> ca.Function:
    """Build the impact map as a CasADi function (SX, symbolic KKT solve).

    Returns
    -------
    casadi.Function
        ``(q_s-, v_s-) -> (q_s+, v_s+, impulse, v_old_foot)``.
    """
    qs = ca.SX.sym("q", 5)
    vs = ca.SX.sym("v", 5)
    p_hip = model.stance(qs, ca.SX.zeros(5))[7]
    qe = ca.vertcat(p_hip, qs)
    ve = ca.jacobian(qe, qs) @ vs
    out = model.floating(qe, ve)
    D, E_old, E = out[0], out[3], out[5]
    kkt = ca.blockcat([[D, -E.T], [E, ca.SX.zeros(2, 2)]])
    sol = ca.solve(kkt, ca.vertcat(D @ ve, ca.SX.zeros(2)))
    vp = sol[:7]
    R = ca.DM(RELABEL)
    return ca.Function(
        "rabbit_impact",
        [qs, vs],
        [R @ qs, R @ vp[2:], sol[7:], E_old @ vp],
        ["q_minus", "v_minus"],
        ["q_plus", "v_plus", "impulse", "v_old_foot"],
    )
