"""The robots' MJCF for MuJoCo, written from the Pinocchio model and checked against it.

:func:`robot_mjcf` is the one writer, driven by the robot's description
(:mod:`twistwalk.robots`): it writes the planar floating robot as MuJoCo bodies,
named as the description names the links, joints and contact frames; the root body
is the description's root link, moved by two slides (x, z) and a hinge (pitch about
y), so MuJoCo's ``qpos`` and ``qvel`` are the floating model's ``q`` and ``v`` in the
same order (base, then the description's joints); each body carries the inertia of
the Pinocchio joint that moves it (mass, centre of mass, full inertia tensor), at the
Pinocchio joint placements. Each contact frame (a flat foot's heel and toe corners,
or a point foot's point) is a sphere of radius ``sphere_radius_m`` whose lowest point
is the frame when the foot link is level, named as the frame, and a site at the frame
itself (the point whose Jacobian is checked). The ground is a plane at ``z = 0``.
:func:`mjcf_from_biped` (the seven-link biped) and
:func:`twistwalk.hzd.mjcf.rabbit_mjcf` (RABBIT) call it.

:func:`check_mjcf` compares MuJoCo's mass matrix, bias forces, potential energy
and the corner sites' positions and Jacobians with Pinocchio's at given states, to ``1e-9``
(:data:`MJCF_CHECK_TOL`): a wrong placement, inertia or axis shows there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from twistwalk.errors import ModelError, ParameterError

if TYPE_CHECKING:
    from twistwalk.model.biped import Biped
    from twistwalk.robots import RobotDeclaration, RobotDescription
    from twistwalk.sim.mujoco_engine import MujocoOptions

__all__ = ["MJCF_CHECK_TOL", "MjcfSettings", "check_mjcf", "mjcf_from_biped", "robot_mjcf"]

#: Largest difference of M, C v + g and the corner Jacobians accepted by :func:`check_mjcf`.
MJCF_CHECK_TOL = 1e-9


@dataclass(frozen=True)
class MjcfSettings:
    """What the MJCF carries besides the robot: time step, contact and solver settings.

    Attributes
    ----------
    dt_s : float
        MuJoCo's time step (s).
    friction_coefficient, timeconst_s, dampratio : float
        Coulomb coefficient and ``solref`` of every contact sphere.
    sphere_radius_m : float
        Radius of each contact frame's sphere (m).
    integrator, solver, cone : str
        MuJoCo's integrator, constraint solver and friction cone.
    iterations : int
        Solver iteration cap.
    tolerance : float
        Solver tolerance.
    energy : bool or None
        ``<flag energy>``: let MuJoCo compute the energies (True), or not (False);
        None writes no flag (MuJoCo's default: off).
    """

    dt_s: float
    friction_coefficient: float
    timeconst_s: float
    dampratio: float
    sphere_radius_m: float
    integrator: str = "Euler"
    solver: str = "Newton"
    cone: str = "elliptic"
    iterations: int = 100
    tolerance: float = 1e-10
    energy: bool | None = None

    def __post_init__(self) -> None:
        for name in ("dt_s", "friction_coefficient", "timeconst_s", "dampratio",
                     "sphere_radius_m", "tolerance"):  # fmt: skip
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ParameterError(f"MjcfSettings.{name}={value!r} must be a number")
            if not (math.isfinite(value) and value > 0):
                raise ParameterError(f"MjcfSettings.{name}={value!r} must be a finite number > 0")
        if isinstance(self.iterations, bool) or not (
            isinstance(self.iterations, int) and self.iterations > 0
        ):
            raise ParameterError(f"MjcfSettings.iterations={self.iterations!r} must be an int > 0")
        if self.energy not in (None, True, False):
            raise ParameterError(f"MjcfSettings.energy={self.energy!r} must be None or a bool")


def _inertial(fm: pin.Model, jid: int) -> str:
    inertia = fm.inertias[jid]
    c, J = inertia.lever, inertia.inertia
    return (
        f'<inertial pos="{c[0]:.17g} {c[1]:.17g} {c[2]:.17g}" mass="{inertia.mass:.17g}" '
        f'fullinertia="{J[0, 0]:.17g} {J[1, 1]:.17g} {J[2, 2]:.17g} {J[0, 1]:.17g} '
        f'{J[0, 2]:.17g} {J[1, 2]:.17g}"/>'
    )


def _leg(fm: pin.Model, leg: Any, radius_m: float) -> str:
    """One leg's bodies, hip down, with its contact frames' spheres and sites on the last."""
    out = ""
    for joint, body in zip(leg.joints, leg.links, strict=True):
        jid = fm.getJointId(joint)
        p = fm.jointPlacements[jid].translation
        out += (
            f'<body name="{body}" pos="{p[0]:.17g} {p[1]:.17g} {p[2]:.17g}">'
            f'<joint name="{joint}" type="hinge" axis="0 1 0"/>{_inertial(fm, jid)}'
        )
    for name in leg.contact_frames:
        if not fm.existFrame(name):
            raise ModelError(f"the floating model has no contact frame {name!r}")
        placement = fm.frames[fm.getFrameId(name)].placement
        if not np.allclose(placement.rotation, np.eye(3)):
            raise ModelError(f"contact frame {name!r} is rotated in its parent: not supported")
        c = placement.translation
        out += (
            f'<geom name="{name}" type="sphere" size="{radius_m:.17g}" '
            f'pos="{c[0]:.17g} 0 {c[2] + radius_m:.17g}" contype="1" conaffinity="0"/>'
            f'<site name="{name}" pos="{c[0]:.17g} {c[1]:.17g} {c[2]:.17g}"/>'
        )
    return out + "</body>" * len(leg.joints)


def _option(g: np.ndarray, s: MjcfSettings) -> str:
    head = (
        f'<option timestep="{s.dt_s:.17g}" gravity="{g[0]:.17g} {g[1]:.17g} {g[2]:.17g}"\n'
        f'          integrator="{s.integrator}" solver="{s.solver}" cone="{s.cone}"\n'
        f'          iterations="{s.iterations}" tolerance="{s.tolerance:.17g}"'
    )
    if s.energy is None:
        return head + "/>"
    return head + f'>\n    <flag energy="{"enable" if s.energy else "disable"}"/>\n  </option>'


def robot_mjcf(
    robot: RobotDeclaration | RobotDescription, fm: pin.Model, settings: MjcfSettings
) -> str:
    """Return the MJCF text of ``robot`` from its floating Pinocchio model (module docstring).

    Parameters
    ----------
    robot : RobotDeclaration or RobotDescription
        The robot's names: its joints (the actuators, in order), legs, links, contact
        frames and root link.
    fm : pinocchio.Model
        Its planar floating model (root ``(x, z, pitch)`` as joint 1, then the joints).
    settings : MjcfSettings
        Time step, contact and solver settings.

    Raises
    ------
    ModelError
        If ``fm`` lacks one of the robot's joints or contact frames, or a contact frame
        is rotated in its link.
    """
    for name in robot.joints:
        if not fm.existJointName(name):
            raise ModelError(
                f"the floating model has no joint {name!r}: not the {robot.name} layout"
            )
    g = np.asarray(fm.gravity.linear)
    s = settings
    motors = "".join(f'<motor name="{j}" joint="{j}" gear="1"/>' for j in robot.joints)
    legs = "".join(_leg(fm, leg, s.sphere_radius_m) for leg in robot.legs)
    return f"""<mujoco model="{robot.name}">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  {_option(g, s)}
  <default><geom contype="0" conaffinity="0" friction="{s.friction_coefficient:.17g} 0.005 0.0001"
                 solref="{s.timeconst_s:.17g} {s.dampratio:.17g}"/></default>
  <worldbody>
    <geom name="floor" type="plane" size="0 0 1" contype="1" conaffinity="1"/>
    <body name="{robot.root_link}" pos="0 0 0">
      <joint name="root_x" type="slide" axis="1 0 0"/>
      <joint name="root_z" type="slide" axis="0 0 1"/>
      <joint name="root_pitch" type="hinge" axis="0 1 0"/>
      {_inertial(fm, 1)}
      {legs}
    </body>
  </worldbody>
  <actuator>{motors}</actuator>
</mujoco>"""


def mjcf_from_biped(
    biped: Biped, dt_s: float, options: MujocoOptions, *, energy: bool = True
) -> str:
    """Return the MJCF text of the planar biped for MuJoCo (:func:`robot_mjcf`).

    Parameters
    ----------
    biped : Biped
        The robot (its description and floating Pinocchio model).
    dt_s : float
        MuJoCo's time step (s).
    options : MujocoOptions
        Contact (time constant, damping ratio, friction, sphere radius) and solver settings.
    energy : bool
        Let MuJoCo compute the energies at every step (the engine records them; a speed
        benchmark of MuJoCo alone leaves them off).
    """
    o = options
    settings = MjcfSettings(
        dt_s=dt_s,
        friction_coefficient=o.friction_coefficient,
        timeconst_s=o.timeconst_s,
        dampratio=o.dampratio,
        sphere_radius_m=o.sphere_radius_m,
        integrator=o.integrator,
        solver=o.solver,
        cone=o.cone,
        iterations=o.iterations,
        tolerance=o.tolerance,
        energy=bool(energy),
    )
    return robot_mjcf(biped.robot, biped.floating_model, settings)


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
    frames = biped.robot.contact_frames
    sites = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, n) for n in frames]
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
        for name, sid in zip(frames, sites, strict=True):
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
