"""RABBIT's MJCF for MuJoCo, written from its Pinocchio model and checked against it.

The root is two slides (x, z) and a hinge (pitch about y), so MuJoCo's ``qpos``/``qvel`` are
the floating model's ``q_e``/``v_e`` in the same order (x, z, pitch, left hip, left knee,
right hip, right knee). Each body carries the inertia of the Pinocchio joint that moves it.
The text is written by the toolkit's one MJCF writer, :func:`twistwalk.sim.mjcf.robot_mjcf`,
from RABBIT's description (the seven-link biped's writer too). Each point foot is a small
sphere named as its contact frame, whose centre sits ``radius`` above the foot point along
the tibia (its lowest point is the foot point when the tibia is vertical; with the tibia
at 0.3 rad the contact moves by ``r * 0.3``, 1.5 mm for r = 5 mm) and a site at the foot
point itself. The ground is a plane at ``z = 0``.

:func:`check_rabbit_mjcf` compares MuJoCo's mass matrix, bias forces and the foot sites'
positions and Jacobians with Pinocchio's at given states, to ``1e-9``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from twistwalk.control._checks import positive
from twistwalk.errors import ModelError
from twistwalk.hzd.model import FOOT_FRAMES, RabbitModel
from twistwalk.robots.declarations import RABBIT
from twistwalk.sim.mjcf import MjcfSettings, robot_mjcf

#: Largest accepted difference in :func:`check_rabbit_mjcf`.
MJCF_CHECK_TOL = 1e-9


@dataclass(frozen=True)
class RabbitMujocoOptions:
    """MuJoCo's contact settings for RABBIT's point feet.

    Attributes
    ----------
    timeconst_s, dampratio : float
        ``solref`` of the feet (time constant at least twice the time step).
    friction_coefficient : float
        Coulomb coefficient (the hybrid engine's 0.7).
    sphere_radius_m : float
        Radius of each foot's sphere.
    """

    timeconst_s: float = 0.005
    dampratio: float = 1.0
    friction_coefficient: float = 0.7
    sphere_radius_m: float = 0.005

    def __post_init__(self) -> None:
        for name in ("timeconst_s", "dampratio", "friction_coefficient", "sphere_radius_m"):
            positive(name, getattr(self, name))


def rabbit_mjcf(model: RabbitModel, dt_s: float, options: RabbitMujocoOptions) -> str:
    """Return the MJCF text of RABBIT (:func:`twistwalk.sim.mjcf.robot_mjcf`, module docstring)."""
    positive("dt_s", dt_s)
    if options.timeconst_s < 2 * dt_s:
        raise ModelError(f"timeconst_s={options.timeconst_s} must be >= 2 dt_s = {2 * dt_s}")
    o = options
    settings = MjcfSettings(
        dt_s=dt_s,
        friction_coefficient=o.friction_coefficient,
        timeconst_s=o.timeconst_s,
        dampratio=o.dampratio,
        sphere_radius_m=o.sphere_radius_m,
    )
    return robot_mjcf(RABBIT, model.pin_model, settings)


def check_rabbit_mjcf(mujoco: Any, mj_model: Any, model: RabbitModel, qs, vs) -> float:
    """Compare MuJoCo's M, C v + g and the foot sites with Pinocchio's; return the worst.

    Raises
    ------
    ModelError
        If a difference exceeds :data:`MJCF_CHECK_TOL`.
    """
    fm, fd = model.pin_model, model.pin_model.createData()
    data = mujoco.MjData(mj_model)
    M = np.zeros((mj_model.nv, mj_model.nv))
    jac = np.zeros((3, mj_model.nv))
    worst = 0.0
    for q, v in zip(np.atleast_2d(qs), np.atleast_2d(vs), strict=True):
        data.qpos[:], data.qvel[:] = q, v
        mujoco.mj_forward(mj_model, data)
        mujoco.mj_fullM(mj_model, data, M)
        Mp = pin.crba(fm, fd, q)
        checks = {
            "mass matrix": (M, np.triu(Mp) + np.triu(Mp, 1).T),
            "bias forces": (np.array(data.qfrc_bias), pin.nonLinearEffects(fm, fd, q, v)),
        }
        pin.computeJointJacobians(fm, fd, q)
        pin.updateFramePlacements(fm, fd)
        for name in FOOT_FRAMES:
            sid = mujoco.mj_name2id(mj_model, mujoco.mjtObj.mjOBJ_SITE, name)
            fid = fm.getFrameId(name)
            mujoco.mj_jacSite(mj_model, data, jac, None, sid)
            J6 = pin.getFrameJacobian(fm, fd, fid, pin.LOCAL_WORLD_ALIGNED)
            checks[f"Jacobian of {name}"] = (jac[[0, 2]].copy(), J6[[0, 2]])
            checks[f"position of {name}"] = (data.site_xpos[sid].copy(), fd.oMf[fid].translation)
        for what, (a, b) in checks.items():
            err = float(np.max(np.abs(a - b)))
            worst = max(worst, err)
            if err > MJCF_CHECK_TOL:
                raise ModelError(f"MuJoCo's {what} differs from Pinocchio's by {err:.3g}")
    return worst
