"""The same closed loop in MuJoCo: soft point-foot contacts instead of the pin and impact map.

MuJoCo (optional: ``pip install mujoco``) integrates the 7-DOF floating model
(:mod:`twistwalk.hzd.mjcf`) with its own contact solver; nothing of the hybrid engine's
model is used but the controller. Every control period the floating state is read,
turned into stance coordinates (the leg in stance decides the relabelling), the
:class:`twistwalk.hzd.control.OutputController` is evaluated and its torques held for the
period. The push is applied at the hip (``mj_applyFT``). A step ends when the swing foot's
sphere reaches the ground past mid-step (phase ``s > 0.5``): that MuJoCo step is redone,
from a copy of MuJoCo's full state, with the length that stops the sphere just above the
ground, the legs swap roles and the controller's sampling restarts there (as the hybrid
engine's restarts at the impact); MuJoCo's contact resolves the impact itself (no impact
map). The same state copies serve the Poincaré map's section (:mod:`twistwalk.hzd.poincare`).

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
from twistwalk.hzd.model import THETA_ROW
from twistwalk.hzd.simulate import HipPush, HybridEngine, StepLog, WalkResult
from twistwalk.robots.declarations import RABBIT

#: The legs, the first in stance at the start.
SIDES = tuple(leg.side for leg in RABBIT.legs)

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
#: A located touchdown stops the swing sphere this far above the ground (m): MuJoCo's
#: contact then starts with the next step but one, at a fixed place in the step grid.
TOUCHDOWN_GAP_M = 1e-9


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
    """MuJoCo model and data with the stance bookkeeping.

    The feet's contact forces are read in one pass over MuJoCo's contacts and kept until
    the data change (:meth:`changed`, called by whatever steps, sets or restores ``d``);
    the Jacobian and the push's wrench use preallocated buffers.
    """

    def __init__(self, mujoco, engine: HybridEngine, options: RabbitMujocoOptions) -> None:
        self.mj, self.engine = mujoco, engine
        xml = rabbit_mjcf(engine.model, engine.settings.dt_s, options)
        self.m = mujoco.MjModel.from_xml_string(xml)
        self.d = mujoco.MjData(self.m)
        obj = mujoco.mjtObj
        feet = {s: RABBIT.leg(s).contact_frames[0] for s in SIDES}
        self.geom = {s: mujoco.mj_name2id(self.m, obj.mjOBJ_GEOM, feet[s]) for s in SIDES}
        self.site = {s: mujoco.mj_name2id(self.m, obj.mjOBJ_SITE, feet[s]) for s in SIDES}
        self._geoms = [self.geom[s] for s in SIDES]
        self.torso = mujoco.mj_name2id(self.m, obj.mjOBJ_BODY, RABBIT.root_link)
        self.stance = SIDES[0]
        self.scratch = mujoco.MjData(self.m)  # fresh kinematics, leaving d's untouched
        # views of d's pitch and joints (d's buffers live as long as d)
        self.q_joints, self.v_joints = self.d.qpos[2:], self.d.qvel[2:]
        index, sign = RABBIT.relabel_permutation
        self._relabel, self._sign = np.array(index), np.array(sign)
        # the motors (left leg's, then right leg's) from the stance model's torques with the
        # right leg in stance: the relabelling restricted to the actuated coordinates
        act = [
            i for i, c in enumerate(RABBIT.stance_coordinates) if c not in RABBIT.unactuated_stance
        ]
        self._ctrl_swap = np.array([act.index(int(index[i])) for i in act])
        self._forces: np.ndarray | None = None
        self._f6, self._jac = np.zeros(6), np.zeros((3, self.m.nv))
        self._push_f, self._zero3, self._applied = np.zeros(3), np.zeros(3), True

    def changed(self) -> None:
        """Forget what was read from ``d`` (after a step, a set or a restored state)."""
        self._forces, self._applied = None, True

    def step(self) -> None:
        """One ``mj_step``."""
        self.mj.mj_step(self.m, self.d)
        self._forces = None

    @property
    def swing(self) -> str:
        """The leg in swing."""
        return SIDES[1] if self.stance == SIDES[0] else SIDES[0]

    def relabel(self, a: np.ndarray) -> np.ndarray:
        """``RELABEL @ a`` (a permutation with signs: the same numbers)."""
        return a[self._relabel] * self._sign

    def sphere_height(self, side: str) -> float:
        """Height of the bottom of the foot's sphere at the current ``qpos`` (m)."""
        k = self.scratch
        k.qpos[:] = self.d.qpos
        self.mj.mj_kinematics(self.m, k)
        g = self.geom[side]
        return float(k.geom_xpos[g][2] - self.m.geom_size[g][0])

    def foot_gap_x(self) -> float:
        """Swing foot point's x ahead of the stance foot point at the current ``qpos`` (m)."""
        k = self.scratch
        k.qpos[:] = self.d.qpos
        self.mj.mj_kinematics(self.m, k)
        return float(k.site_xpos[self.site[self.swing]][0] - k.site_xpos[self.site[self.stance]][0])

    def stance_state(self) -> np.ndarray:
        q, v = self.q_joints, self.v_joints
        if self.stance != SIDES[0]:
            q, v = self.relabel(q), self.relabel(v)
        return np.concatenate([q, v])

    def set_torque(self, u) -> None:
        u = np.asarray(u, dtype=float)
        self.d.ctrl[:] = u if self.stance == SIDES[0] else u[self._ctrl_swap]

    def _read_forces(self) -> np.ndarray:
        """World (F_x, F_z) on each foot's sphere (rows: SIDES), one pass over the contacts."""
        d, f6 = self.d, self._f6
        total = np.zeros((len(SIDES), 3))
        n = d.ncon
        if n:
            con = d.contact
            frames = con.frame
            for i, pair in enumerate(con.geom.tolist()):
                for k, g in enumerate(self._geoms):
                    if g in pair:
                        self.mj.mj_contactForce(self.m, d, i, f6)
                        w = frames[i].reshape(3, 3).T @ f6[:3]
                        total[k] += w if w[2] >= 0 else -w
        return total[:, ::2]

    def foot_force(self, side: str) -> np.ndarray:
        """World (F_x, F_z) of the ground on the foot's sphere."""
        if self._forces is None:
            self._forces = self._read_forces()
        return self._forces[SIDES.index(side)]

    def foot_velocity_x(self, side: str) -> float:
        self.mj.mj_jacSite(self.m, self.d, self._jac, None, self.site[side])
        return float(self._jac[0] @ self.d.qvel)

    def push(self, push: HipPush | None, t: float) -> None:
        if push is not None and push.start_s <= t < push.end_s:
            self.d.qfrc_applied[:] = 0.0
            F = self._push_f
            F[0], F[2] = push.force_n
            hip = self.d.xpos[self.torso]
            self.mj.mj_applyFT(self.m, self.d, F, self._zero3, hip, self.torso, self.d.qfrc_applied)
            self._applied = True
        elif self._applied:
            self.d.qfrc_applied[:] = 0.0
            self._applied = False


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


class MujocoLoop:
    """The closed loop in MuJoCo, one control period at a time.

    :func:`run_mujoco` walks with it; :mod:`twistwalk.hzd.poincare` uses it for the
    section map (:meth:`state` / :meth:`restore`, :meth:`period` with a section).
    """

    def __init__(
        self,
        engine: HybridEngine,
        options: RabbitMujocoOptions | None = None,
        landing_blend_phase: float | None = LANDING_BLEND_PHASE,
        locate_touchdown: bool = True,
    ) -> None:
        self.mujoco = mujoco = _import_mujoco()
        self.locate = bool(locate_touchdown)
        if options is None:
            options = RabbitMujocoOptions(friction_coefficient=engine.settings.friction_mu)
        self.engine, self.r = engine, _Robot(mujoco, engine, options)
        self.ctl = engine.controller
        self.landing = _Landing(self.ctl, landing_blend_phase)
        self.t, self.t0, self.no_contact = 0.0, 0.0, 0.0
        self.spec = mujoco.mjtState.mjSTATE_INTEGRATION
        self._before = np.empty(mujoco.mj_stateSize(self.r.m, self.spec))

    def place(self, x0) -> None:
        """Put the robot at the stance state ``x0`` (left leg in stance), t = 0."""
        e, r = self.engine, self.r
        q_e, v_e, _ = e.model.stance_to_floating(x0[:5], x0[5:])
        check_rabbit_mjcf(self.mujoco, r.m, e.model, q_e, v_e)
        r.d.qpos[:], r.d.qvel[:] = q_e, v_e
        r.d.qpos[1] -= 1e-4  # a soft contact carries load only when penetrated
        self.mujoco.mj_forward(r.m, r.d)
        r.changed()
        r.stance, self.t, self.t0, self.no_contact = SIDES[0], 0.0, 0.0, 0.0
        self.ctl.clear_correction()
        self.landing.active = False

    def state(self) -> np.ndarray:
        """MuJoCo's full integration state (time, qpos, qvel, warm start, ctrl, forces)."""
        m, d = self.r.m, self.r.d
        out = np.empty_like(self._before)
        self.mujoco.mj_getState(m, d, out, self.spec)
        return out

    def restore(self, state, stance: str, t0: float) -> None:
        """Set MuJoCo's state (from :meth:`state`) and the loop's: a step begun at ``t0``."""
        self.mujoco.mj_setState(self.r.m, self.r.d, np.asarray(state, dtype=float), self.spec)
        self.r.changed()
        self.r.stance, self.t, self.t0, self.no_contact = stance, float(self.r.d.time), t0, 0.0
        self.ctl.clear_correction()
        self.landing.active = False

    def theta(self) -> float:
        """Return the phase of the leg in stance, from MuJoCo's ``qpos``."""
        r = self.r
        return float(THETA_ROW @ (r.q_joints if r.stance == SIDES[0] else r.relabel(r.q_joints)))

    def period(self, push: HipPush | None, rec: dict | None, section: float | None = None):
        """One control period: returns ``(touchdown, reason, at_section)``.

        With ``section`` (a phase value, rad), the period stops where the stance leg's
        phase reaches it (the last MuJoCo step shortened to land on it, see
        :meth:`_shorten`); the caller checks ``at_section`` and that the loop is past
        the landing.
        """
        r, ctl = self.r, self.ctl
        x = r.stance_state()
        self.landing.before_control(r, x, self.t - self.t0)
        c = ctl.control(x[:5], x[5:])
        r.set_torque(c.torque_n_m)
        if rec is not None:
            for key, val in (
                ("t", self.t),
                ("x", x),
                ("y", c.y_rad + c.correction_rad),
                ("dy", c.dy_rad_s + c.correction_rate_rad_s),
                ("u", c.torque_n_m),
                ("F", r.foot_force(r.stance)),
                ("st", int(c.status)),
            ):
                rec[key].append(val)
        dt, save = self.engine.settings.dt_s, section is not None or self.locate
        before = self._before if save else None
        for _ in range(self.engine.substeps):
            r.push(push, self.t)
            if save:
                self.mujoco.mj_getState(r.m, r.d, before, self.spec)
            r.step()
            self.t += dt
            if section is not None and self.theta() >= section:
                self._shorten(before, lambda: self.theta() - section)
                return False, "", True
            if self.locate and self._landing(before):
                reason = _fall_reason(r, self.engine, self.t, self.t0, self.no_contact, True)
                gap = r.foot_gap_x()
                if not reason and gap < self.engine.settings.touchdown_min_x_m:
                    reason = f"swing foot strikes the ground at x={gap:.3f} m"
                return not reason, reason, False
        return (*self._after_period(c), False)

    def _landing(self, before) -> bool:
        """Return whether, past mid-step, the swing sphere reached the ground in the last step.

        If so, the step is redone to stop ``TOUCHDOWN_GAP_M`` above the ground.
        """
        vc, r = self.ctl.constraints, self.r
        if (self.theta() - vc.theta_plus_rad) / vc.delta_theta_rad <= 0.5:
            return False
        if r.sphere_height(r.swing) > 0.0:
            return False
        self._shorten(before, lambda: r.sphere_height(r.swing) - TOUCHDOWN_GAP_M)
        return True

    def _after_period(self, c) -> tuple[bool, str]:
        r, e = self.r, self.engine
        swing = r.swing
        loaded = r.foot_force(r.stance)[1] > 0.0
        self.no_contact = 0.0 if loaded else self.no_contact + self.ctl.settings.period_s
        touchdown = (not self.locate) and c.phase > 0.5 and r.foot_force(swing)[1] > 0.0
        reason = _fall_reason(r, e, self.t, self.t0, self.no_contact, touchdown)
        if not reason and touchdown:
            gap = float(r.d.site_xpos[r.site[swing]][0] - r.d.site_xpos[r.site[r.stance]][0])
            if gap < e.settings.touchdown_min_x_m:
                reason = f"swing foot strikes the ground at x={gap:.3f} m"
        return touchdown and not reason, reason

    def touchdown(self) -> None:
        """Swap the legs' roles and restart the step's clock (the landing update starts)."""
        r = self.r
        r.stance = r.swing
        self.t0 = self.t
        self.landing.start()

    def _shorten(self, before, miss) -> None:
        """Redo the last MuJoCo step with the length that makes ``miss()`` vanish.

        ``miss()`` changes sign over the step (the section: the phase's excess; the
        touchdown: the swing sphere's height above the gap); if it does not (a foot already
        on the ground), the step is kept whole. From the same
        state MuJoCo's step is a fixed function of its length (Euler: the positions are
        quadratic in it), so Brent's method on the length, every trial from the restored
        state, lands on the event to about 1e-15.
        """
        from scipy.optimize import brentq

        m, dt = self.r.m, self.engine.settings.dt_s

        def trial(tau: float) -> float:
            self.mujoco.mj_setState(m, self.r.d, before, self.spec)
            m.opt.timestep = tau
            self.r.step()
            return miss()

        try:
            if trial(0.0) * trial(dt) > 0.0:
                return
            tau = brentq(trial, 0.0, dt, xtol=1e-15, rtol=4 * np.finfo(float).eps)
            trial(tau)
        finally:
            m.opt.timestep = dt
            self.t = float(self.r.d.time)


def run_mujoco(
    engine: HybridEngine,
    x0,
    steps: int,
    push: HipPush | None = None,
    options: RabbitMujocoOptions | None = None,
    landing_blend_phase: float | None = LANDING_BLEND_PHASE,
    locate_touchdown: bool = True,
) -> WalkResult:
    """Walk ``steps`` steps in MuJoCo from the stance state ``x0`` (left leg in stance).

    The controller, the time step ``dt`` and the fall thresholds are the hybrid engine's;
    ``options`` sets the contact (default: time constant 5 ms, friction 0.7).
    ``landing_blend_phase``: at every landing the virtual constraints are updated on the
    measured state and blend back to the design over this fraction of the step's phase
    (None: no update, the outputs' landing error goes to the twisting law). The logged
    ``y_rad`` / ``dy_rad_s`` are the errors from the *designed* surface either way.
    ``locate_touchdown``: the touchdown is the MuJoCo step where the swing sphere reaches
    the ground past mid-step, redone to stop just above it, and the controller's sampling
    restarts there (as the hybrid engine's restarts at the impact); False: the first
    control sample at which the swing sphere carries load (up to one period late).
    """
    loop = MujocoLoop(engine, options, landing_blend_phase, locate_touchdown)
    loop.place(x0)
    r = loop.r
    logs, reason = [], ""
    rec = _new_log(0.0, float(r.d.site_xpos[r.site[SIDES[0]]][0]))
    while len(logs) < steps and not reason:
        touchdown, reason, _ = loop.period(push, rec)
        if touchdown:
            logs.append(_close(rec, loop.t, True))
            loop.touchdown()
            rec = _new_log(loop.t, float(r.d.site_xpos[r.site[r.stance]][0]))
    if reason:
        logs.append(_close(rec, loop.t, False))
    loop.ctl.clear_correction()
    return WalkResult(tuple(logs), bool(reason), reason, r.stance_state())
