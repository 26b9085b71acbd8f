"""The same closed loop in MuJoCo: soft point-foot contacts instead of the pin and impact map.

MuJoCo (optional: ``pip install mujoco``) integrates the 7-DOF floating model
(:mod:`twistwalk.hzd.mjcf`) with its own contact solver; nothing of the hybrid engine's
model is used but the controller. Every control period the floating state is read,
turned into stance coordinates (the leg in stance decides the relabelling), the
:class:`twistwalk.hzd.control.OutputController` is evaluated and its torques held for the
period. The push is applied at the hip (``mj_applyFT``). A step ends when the swing foot's
sphere touches the ground past mid-step (phase ``s > 0.5``): the legs swap roles and the
controller's clock restarts; MuJoCo's contact resolves the impact itself (no impact map).

The landing: the soft contact needs several milliseconds to stop the new stance foot, and
the joints keep moving meanwhile, so every landing leaves an output error of about
0.035 rad that the rigid impact map would not. Fed to the twisting law, that error made it
saturate the point-foot projection exactly while the pinned model's force prediction does
not hold, and the foot slid (docs/rabbit.md, issue #22). By default the virtual constraints
are therefore updated at the landing (:meth:`OutputController.update_at_landing`): until
the new stance foot is at rest they are re-anchored on the measured state every sample,
then the deformation blends back to the design over ``landing_blend_phase`` of the step.

Falls: the hip below the height, the torso pitched beyond the bound, a step longer than
the limit (the hybrid engine's thresholds), the stance foot without contact for 20 ms
(lift-off), the stance foot sliding faster than 0.05 m/s after the landing's first 30 ms
(slipping), a touchdown behind or at the stance foot (scuff).
"""

from __future__ import annotations

import numpy as np

from twistwalk.errors import EngineUnavailableError
from twistwalk.hzd.mjcf import RabbitMujocoOptions, check_rabbit_mjcf, rabbit_mjcf
from twistwalk.hzd.model import RELABEL, THETA_ROW
from twistwalk.hzd.simulate import HipPush, HybridEngine, StepLog, WalkResult

#: Lift-off: the stance foot without contact force for this long (s).
LIFT_OFF_S = 0.02
#: Slipping: the stance foot's horizontal speed above this (m/s).
SLIP_SPEED_M_S = 0.05
#: The landing: no slip check in the first LANDING_S of a step, while MuJoCo's soft contact
#: resolves the impact (it takes a few contact time constants).
LANDING_S = 0.03
#: The landing is over when the new stance foot slides slower than this (m/s).
LANDING_REST_M_S = 0.01
#: The constraints are updated only while the measured phase advances faster than this.
LANDING_THETA_DOT_MIN = 0.1
#: Default blend of the landing correction back to the design (fraction of the phase).
LANDING_BLEND_PHASE = 0.3


def _import_mujoco():
    try:
        import mujoco
    except ImportError as exc:
        raise EngineUnavailableError(
            "the MuJoCo engine needs the mujoco package: pip install mujoco "
            "(or pip install 'twistwalk[mujoco]')"
        ) from exc
    return mujoco


class _Robot:
    """MuJoCo model and data with the stance bookkeeping."""

    def __init__(self, mujoco, engine: HybridEngine, options: RabbitMujocoOptions) -> None:
        self.mj, self.engine = mujoco, engine
        xml = rabbit_mjcf(engine.model, engine.settings.dt_s, options)
        self.m = mujoco.MjModel.from_xml_string(xml)
        self.d = mujoco.MjData(self.m)
        obj = mujoco.mjtObj
        self.geom = {
            s: mujoco.mj_name2id(self.m, obj.mjOBJ_GEOM, f"{s}_foot_point")
            for s in ("left", "right")
        }
        self.site = {
            s: mujoco.mj_name2id(self.m, obj.mjOBJ_SITE, f"{s}_foot_point")
            for s in ("left", "right")
        }
        self.torso = mujoco.mj_name2id(self.m, obj.mjOBJ_BODY, "torso")
        self.stance = "left"

    def stance_state(self) -> np.ndarray:
        q, v = np.array(self.d.qpos[2:]), np.array(self.d.qvel[2:])
        if self.stance == "right":
            q, v = RELABEL @ q, RELABEL @ v
        return np.concatenate([q, v])

    def set_torque(self, u) -> None:
        u = np.asarray(u, dtype=float)
        self.d.ctrl[:] = u if self.stance == "left" else np.r_[u[2:], u[:2]]

    def foot_force(self, side: str) -> np.ndarray:
        """World (F_x, F_z) of the ground on the foot's sphere."""
        f6, total = np.zeros(6), np.zeros(3)
        for i in range(self.d.ncon):
            c = self.d.contact[i]
            if self.geom[side] in (c.geom1, c.geom2):
                self.mj.mj_contactForce(self.m, self.d, i, f6)
                w = c.frame.reshape(3, 3).T @ f6[:3]
                total += w if w[2] >= 0 else -w
        return total[[0, 2]]

    def foot_velocity_x(self, side: str) -> float:
        jac = np.zeros((3, self.m.nv))
        self.mj.mj_jacSite(self.m, self.d, jac, None, self.site[side])
        return float(jac[0] @ self.d.qvel)

    def push(self, push: HipPush | None, t: float) -> None:
        self.d.qfrc_applied[:] = 0.0
        if push is not None and push.start_s <= t < push.end_s:
            F = np.array([push.force_n[0], 0.0, push.force_n[1]])
            hip = self.d.xpos[self.torso]
            self.mj.mj_applyFT(self.m, self.d, F, np.zeros(3), hip, self.torso, self.d.qfrc_applied)


def _new_log(t0: float, stance_x: float) -> dict:
    return {"t0": t0, "x_m": stance_x, **{k: [] for k in ("t", "x", "y", "dy", "u", "F", "st")}}


def _close(rec: dict, t: float, touchdown: bool) -> StepLog:
    return StepLog.from_record(rec, rec["t0"], rec["x_m"], t, None, touchdown)


def _fall_reason(r: _Robot, engine: HybridEngine, t, t0, no_contact_s, touchdown=False) -> str:
    """Return the fall, if any (at a ``touchdown`` sample the old stance foot may leave)."""
    st = engine.settings
    hip_z, pitch = float(r.d.qpos[1]), float(r.d.qpos[2])
    if hip_z < st.hip_height_min_m:
        return f"hip at {hip_z:.3f} m < {st.hip_height_min_m} m at t={t:.4f} s"
    if abs(pitch) > st.pitch_max_rad:
        return f"torso pitch {pitch:.3f} rad beyond {st.pitch_max_rad} at t={t:.4f} s"
    if t - t0 > st.step_time_max_s:
        return f"step did not end within {st.step_time_max_s} s (t={t:.4f} s)"
    if no_contact_s > LIFT_OFF_S:
        return f"stance foot lifted off for {no_contact_s:.3f} s at t={t:.4f} s"
    if touchdown:
        return ""
    if t - t0 > LANDING_S and abs(r.foot_velocity_x(r.stance)) > SLIP_SPEED_M_S:
        return f"stance foot slips at t={t:.4f} s"
    return ""


class _Landing:
    """The update of the virtual constraints at a landing (see the module's docstring)."""

    def __init__(self, ctl, blend_phase: float | None) -> None:
        self.ctl, self.blend, self.active = ctl, blend_phase, False

    def start(self) -> None:
        self.active = self.blend is not None

    def before_control(self, r: _Robot, x, t_in_step: float) -> None:
        """Re-anchor the correction on ``x`` until the new stance foot is at rest."""
        if not self.active:
            return
        rest = (
            abs(r.foot_velocity_x(r.stance)) < LANDING_REST_M_S and r.foot_force(r.stance)[1] > 0.0
        )
        if float(THETA_ROW @ x[5:]) > LANDING_THETA_DOT_MIN:
            self.ctl.update_at_landing(x[:5], x[5:], self.blend)
        if rest or t_in_step >= LANDING_S:
            self.active = False


def run_mujoco(
    engine: HybridEngine,
    x0,
    steps: int,
    push: HipPush | None = None,
    options: RabbitMujocoOptions | None = None,
    landing_blend_phase: float | None = LANDING_BLEND_PHASE,
) -> WalkResult:
    """Walk ``steps`` steps in MuJoCo from the stance state ``x0`` (left leg in stance).

    The controller, the time step ``dt`` and the fall thresholds are the hybrid engine's;
    ``options`` sets the contact (default: time constant 5 ms, friction 0.7).
    ``landing_blend_phase``: at every landing the virtual constraints are updated on the
    measured state and blend back to the design over this fraction of the step's phase
    (None: no update, the outputs' landing error goes to the twisting law). The logged
    ``y_rad`` / ``dy_rad_s`` are the errors from the *designed* surface either way.
    """
    mujoco = _import_mujoco()
    options = (
        RabbitMujocoOptions(friction_coefficient=engine.settings.friction_mu)
        if (options is None)
        else options
    )
    r = _Robot(mujoco, engine, options)
    q_e, v_e, _ = engine.model.stance_to_floating(x0[:5], x0[5:])
    check_rabbit_mjcf(mujoco, r.m, engine.model, q_e, v_e)
    r.d.qpos[:], r.d.qvel[:] = q_e, v_e
    r.d.qpos[1] -= 1e-4  # a soft contact carries load only when penetrated
    mujoco.mj_forward(r.m, r.d)
    logs, t, reason, no_contact = [], 0.0, "", 0.0
    rec = _new_log(0.0, float(r.d.site_xpos[r.site["left"]][0]))
    ctl, dt, tdmin = engine.controller, engine.settings.dt_s, engine.settings.touchdown_min_x_m
    ctl.clear_correction()
    landing = _Landing(ctl, landing_blend_phase)
    while len(logs) < steps and not reason:
        x = r.stance_state()
        landing.before_control(r, x, t - rec["t0"])
        c = ctl.control(x[:5], x[5:])
        r.set_torque(c.torque_n_m)
        for key, val in (
            ("t", t),
            ("x", x),
            ("y", c.y_rad + c.correction_rad),
            ("dy", c.dy_rad_s + c.correction_rate_rad_s),
            ("u", c.torque_n_m),
            ("F", r.foot_force(r.stance)),
            ("st", int(c.status)),
        ):
            rec[key].append(val)
        for _ in range(engine.substeps):
            r.push(push, t)
            mujoco.mj_step(r.m, r.d)
            t += dt
        swing = "right" if r.stance == "left" else "left"
        no_contact = (
            no_contact + engine.controller.settings.period_s
            if (r.foot_force(r.stance)[1] <= 0.0)
            else 0.0
        )
        touchdown = c.phase > 0.5 and r.foot_force(swing)[1] > 0.0
        reason = _fall_reason(r, engine, t, rec["t0"], no_contact, touchdown)
        if not reason and touchdown:
            gap = float(r.d.site_xpos[r.site[swing]][0] - r.d.site_xpos[r.site[r.stance]][0])
            if gap < tdmin:
                reason = f"swing foot strikes the ground at x={gap:.3f} m"
                break
            logs.append(_close(rec, t, True))
            r.stance = swing
            rec = _new_log(t, float(r.d.site_xpos[r.site[swing]][0]))
            landing.start()
    if reason:
        logs.append(_close(rec, t, False))
    ctl.clear_correction()
    final = r.stance_state()
    return WalkResult(tuple(logs), bool(reason), reason, final)
