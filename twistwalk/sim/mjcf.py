"""The robot's MJCF for MuJoCo, written from the Pinocchio model and checked against it.

:func:`mjcf_from_biped` writes the planar floating biped as MuJoCo bodies: the
root is two slides (x, z) and a hinge (pitch about y), so MuJoCo's ``qpos`` and
``qvel`` are the toolkit's ``q9`` and ``v9`` in the same order; each body carries
the inertia of the Pinocchio joint that moves it (mass, centre of mass, full
inertia tensor), at the Pinocchio joint placements. Each contact corner is a
sphere of radius ``sphere_radius_m`` whose lowest point is the corner when the
foot is flat, and a site at the corner itself (the point whose Jacobian is
checked). The ground is a plane at ``z = 0``.

:func:`check_mjcf` compares MuJoCo's mass matrix, bias forces, potential energy
and the corner sites' positions and Jacobians with Pinocchio's at given states, to ``1e-9``
(:data:`MJCF_CHECK_TOL`): a wrong placement, inertia or axis shows there.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from twistwalk.errors import ModelError
from twistwalk.model.conventions import CONTACT_FRAMES, URDF_JOINTS

if TYPE_CHECKING:
    from twistwalk.model.biped import Biped
    from twistwalk.sim.mujoco_engine import MujocoOptions

__all__ = ["MJCF_CHECK_TOL", "check_mjcf", "mjcf_from_biped"]

#: Largest difference of M, C v + g and the corner Jacobians accepted by :func:`check_mjcf`.
MJCF_CHECK_TOL = 1e-9

_BODIES = (("hip", "femur"), ("knee", "tibia"), ("ankle", "foot"))


def _inertial(fm: pin.Model, jid: int) -> str:
    inertia = fm.inertias[jid]
    c, J = inertia.lever, inertia.inertia
    return (
        f'<inertial pos="{c[0]:.17g} {c[1]:.17g} {c[2]:.17g}" mass="{inertia.mass:.17g}" '
        f'fullinertia="{J[0, 0]:.17g} {J[1, 1]:.17g} {J[2, 2]:.17g} {J[0, 1]:.17g} '
        f'{J[0, 2]:.17g} {J[1, 2]:.17g}"/>'
    )


def _leg(biped: Biped, side: str, radius_m: float) -> str:
    fm = biped.floating_model
    out = ""
    for joint, body in _BODIES:
        jid = fm.getJointId(f"{side}_{joint}")
        p = fm.jointPlacements[jid].translation
        out += (
            f'<body name="{side}_{body}" pos="{p[0]:.17g} {p[1]:.17g} {p[2]:.17g}">'
            f'<joint name="{side}_{joint}" type="hinge" axis="0 1 0"/>{_inertial(fm, jid)}'
        )
    for corner in ("heel", "toe"):
        name = f"{side}_{corner}"
        placement = fm.frames[biped.frame_ids[name]].placement
        if not np.allclose(placement.rotation, np.eye(3)):
            raise ModelError(f"contact frame {name!r} is rotated in its parent: not supported")
        c = placement.translation
        out += (
            f'<geom name="{name}" type="sphere" size="{radius_m:.17g}" '
            f'pos="{c[0]:.17g} 0 {c[2] + radius_m:.17g}" contype="1" conaffinity="0"/>'
            f'<site name="{name}" pos="{c[0]:.17g} {c[1]:.17g} {c[2]:.17g}"/>'
        )
    return out + "</body>" * len(_BODIES)


def mjcf_from_biped(
    biped: Biped, dt_s: float, options: MujocoOptions, *, energy: bool = True
) -> str:
    """Return the MJCF text of the planar biped for MuJoCo (see the module docstring).

    Parameters
    ----------
    biped : Biped
        The robot (its floating Pinocchio model).
    dt_s : float
        MuJoCo's time step (s).
    options : MujocoOptions
        Contact (time constant, damping ratio, friction, sphere radius) and solver settings.
    energy : bool
        Let MuJoCo compute the energies at every step (the engine records them; a speed
        benchmark of MuJoCo alone leaves them off).
    """
    fm = biped.floating_model
    for name in URDF_JOINTS:
        if not fm.existJointName(name):
            raise ModelError(f"the floating model has no joint {name!r}: not the biped7 layout")
    g = np.asarray(fm.gravity.linear)
    o = options
    mu = o.friction_coefficient
    motors = "".join(f'<motor name="{j}" joint="{j}" gear="1"/>' for j in URDF_JOINTS)
    legs = _leg(biped, "left", o.sphere_radius_m) + _leg(biped, "right", o.sphere_radius_m)
    return f"""<mujoco model="biped7">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <option timestep="{dt_s:.17g}" gravity="{g[0]:.17g} {g[1]:.17g} {g[2]:.17g}"
          integrator="{o.integrator}" solver="{o.solver}" cone="{o.cone}"
          iterations="{o.iterations}" tolerance="{o.tolerance:.17g}">
    <flag energy="{'enable' if energy else 'disable'}"/>
  </option>
  <default><geom contype="0" conaffinity="0" friction="{mu:.17g} 0.005 0.0001"
                 solref="{o.timeconst_s:.17g} {o.dampratio:.17g}"/></default>
  <worldbody>
    <geom name="floor" type="plane" size="0 0 1" contype="1" conaffinity="1"/>
    <body name="torso" pos="0 0 0">
      <joint name="root_x" type="slide" axis="1 0 0"/>
      <joint name="root_z" type="slide" axis="0 0 1"/>
      <joint name="root_pitch" type="hinge" axis="0 1 0"/>
      {_inertial(fm, 1)}
      {legs}
    </body>
  </worldbody>
  <actuator>{motors}</actuator>
</mujoco>"""


def check_mjcf(mujoco: Any, model: Any, biped: Biped, q9s: np.ndarray, v9s: np.ndarray) -> float:
    """Compare MuJoCo's M, C v + g, potential energy and corners with Pinocchio's; the worst.

    Parameters
    ----------
    mujoco : module
        The ``mujoco`` module.
    model : mujoco.MjModel
        A model built from :func:`mjcf_from_biped` (any contact settings).
    biped : Biped
        The robot it was built from.
    q9s, v9s : numpy.ndarray
        (k, 9) states at which to compare (no contact needed: the bias forces are
        compared without contact forces).

    Returns
    -------
    float
        The largest absolute difference over the states.

    Raises
    ------
    ModelError
        If a difference exceeds :data:`MJCF_CHECK_TOL`, naming the quantity and the state.
    """
    fm = pin.Model(biped.floating_model)
    g = np.asarray(model.opt.gravity)
    fm.gravity.linear = g
    fd = fm.createData()
    data = mujoco.MjData(model)
    M = np.zeros((model.nv, model.nv))
    jac_p = np.zeros((3, model.nv))
    sites = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, n) for n in CONTACT_FRAMES]
    worst = 0.0
    for q9, v9 in zip(np.atleast_2d(q9s), np.atleast_2d(v9s), strict=True):
        data.qpos[:] = q9
        data.qvel[:] = v9
        mujoco.mj_forward(model, data)
        mujoco.mj_fullM(model, data, M)
        checks = {
            "mass matrix": (M, pin.crba(fm, fd, q9)),
            "bias forces C v + g": (np.array(data.qfrc_bias), pin.nonLinearEffects(fm, fd, q9, v9)),
        }
        pin.computeJointJacobians(fm, fd, q9)
        pin.updateFramePlacements(fm, fd)
        pe = pin.computePotentialEnergy(fm, fd, q9)
        checks["potential energy"] = (np.array([data.energy[0]]), np.array([pe]))
        for name, sid in zip(CONTACT_FRAMES, sites, strict=True):
            fid = biped.frame_ids[name]
            mujoco.mj_jacSite(model, data, jac_p, None, sid)
            J6 = pin.getFrameJacobian(fm, fd, fid, pin.LOCAL_WORLD_ALIGNED)
            checks[f"Jacobian of {name}"] = (jac_p[[0, 2]].copy(), J6[[0, 2]])
            checks[f"position of {name}"] = (data.site_xpos[sid].copy(), fd.oMf[fid].translation)
        for what, (a, b) in checks.items():
            if what == "mass matrix":
                b = np.triu(b) + np.triu(b, 1).T
            err = float(np.max(np.abs(a - b)))
            worst = max(worst, err)
            if err > MJCF_CHECK_TOL:
                raise ModelError(
                    f"MuJoCo's {what} differs from Pinocchio's by {err:.3g} "
                    f"(> {MJCF_CHECK_TOL:g}) at q9 = {np.array2string(q9, precision=4)}: "
                    "the MJCF does not describe the URDF's robot"
                )
    return worst
