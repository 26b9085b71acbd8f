"""The reference closed-loop engine for RABBIT: the full hybrid model, fixed-step.

Stance phase: the 5-DOF stance model with the stance point pinned (a pin is exact for a
point foot that neither lifts nor slips; both are checked at every step instead of being
modelled), integrated by classical RK4 at a fixed step ``dt``; the controller is sampled
every control period ``h`` (a multiple of ``dt``) and its torques are held in between
(zero-order hold). A hip push (:class:`HipPush`) enters as ``J_hip^T F``; an RK4 step that
straddles one of its edges is split there. A control period's RK4 steps are one compiled
call (:meth:`twistwalk.hzd.stance.StanceModel.period`, the same steps bit for bit as the
numpy ones, which ``HybridEngine(fast=False)`` takes one at a time).

Touchdown: the swing foot's height crossing zero downward ahead of the stance foot, located
in time inside the RK4 step by Brent's method on the sub-step length (to 1e-13 s). Then
the impact map (:func:`twistwalk.hzd.impact.impact_pinocchio`), the relabelling, and the
next step with the controller's clock restarted at the impact.

Falls (the run stops and says which): the stance foot's normal force below zero (lift-off),
the friction ratio above the simulator's ``mu`` (slipping), the hip below a height, the
torso pitched beyond a bound, the swing foot striking the ground behind or at the stance
foot, a step that does not end within a time, and an impact that would pull the ground
(normal impulse <= 0), slip (impulse outside the cone) or push the old stance foot into
the ground (its post-impact vertical speed < 0).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from twistwalk.control._checks import nonnegative, positive
from twistwalk.errors import ParameterError, ShapeError
from twistwalk.hzd.control import OutputController
from twistwalk.hzd.impact import PointImpact, impact_pinocchio
from twistwalk.hzd.model import RabbitModel
from twistwalk.hzd.stance import StanceModel, rk4_reference


@dataclass(frozen=True)
class HipPush:
    """A constant force on the hip (the torso's joint to the femurs) over a time window.

    The paper's push on the 33.4 kg seven-link robot is (50 N, 2.5 N) from 1.08 s for
    0.07 s; RABBIT weighs 32.0 kg (the same torso and legs without the feet), so the same
    force gives nearly the same acceleration and is used unscaled.
    """

    force_n: tuple[float, float] = (50.0, 2.5)
    start_s: float = 1.08
    duration_s: float = 0.07

    def __post_init__(self) -> None:
        if len(self.force_n) != 2 or not np.all(np.isfinite(self.force_n)):
            raise ParameterError(f"force_n={self.force_n!r} must be two finite numbers")
        nonnegative("start_s", self.start_s)
        positive("duration_s", self.duration_s)

    @property
    def end_s(self) -> float:
        """End of the window."""
        return self.start_s + self.duration_s

    def force(self, t_s: float) -> np.ndarray:
        """Return the force at time ``t_s`` (window ``[start, end)``)."""
        on = self.start_s <= t_s < self.end_s
        return np.asarray(self.force_n, dtype=float) if on else np.zeros(2)


@dataclass(frozen=True)
class EngineSettings:
    """Settings of the hybrid engine.

    Attributes
    ----------
    dt_s : float
        RK4 step; the control period must be a whole multiple of it.
    friction_mu : float
        Friction coefficient of the ground (the gait is designed for 0.6).
    hip_height_min_m : float
        Fall when the hip is lower.
    pitch_max_rad : float
        Fall when ``|torso pitch|`` is larger.
    step_time_max_s : float
        Fall when a step lasts longer.
    touchdown_min_x_m : float
        A swing-foot crossing closer to (or behind) the stance foot is a scuff, a fall.
    """

    dt_s: float = 2.5e-4
    friction_mu: float = 0.7
    hip_height_min_m: float = 0.5
    pitch_max_rad: float = 1.0
    step_time_max_s: float = 2.0
    touchdown_min_x_m: float = 0.05

    def __post_init__(self) -> None:
        for name in ("dt_s", "friction_mu", "hip_height_min_m", "pitch_max_rad"):
            positive(name, getattr(self, name))
        positive("step_time_max_s", self.step_time_max_s)
        nonnegative("touchdown_min_x_m", self.touchdown_min_x_m)


@dataclass(frozen=True)
class StepLog:
    """One simulated step.

    Attributes
    ----------
    start_s : float
        World time of the step's start (the previous impact).
    stance_x_m : float
        World x of the stance foot.
    t_s : numpy.ndarray
        World times of the control samples (n).
    x : numpy.ndarray
        Stance state at the samples (n, 10).
    y_rad, dy_rad_s, torque_n_m : numpy.ndarray
        Outputs, their rates and the held torques at the samples (n, 4).
    reaction_n : numpy.ndarray
        Actual ground reaction (with push) at the samples (n, 2).
    projection_status : numpy.ndarray
        :class:`twistwalk.control.projection.ProjectionStatus` per sample (n).
    end_s : float
        Time of the touchdown (or of the fall).
    impact : PointImpact or None
        The impact ending the step (None when it ended in a fall, or in an engine whose
        contact resolves the impact itself, e.g. MuJoCo).
    touchdown : bool
        The step ended with the swing foot's touchdown (not in a fall).
    """

    start_s: float
    stance_x_m: float
    t_s: np.ndarray
    x: np.ndarray
    y_rad: np.ndarray
    dy_rad_s: np.ndarray
    torque_n_m: np.ndarray
    reaction_n: np.ndarray
    projection_status: np.ndarray
    end_s: float
    impact: PointImpact | None
    touchdown: bool

    @property
    def duration_s(self) -> float:
        """Step duration."""
        return self.end_s - self.start_s

    @classmethod
    def from_record(
        cls, rec: dict, start_s: float, stance_x_m: float, end_s: float,
        impact: PointImpact | None, touchdown: bool,
    ) -> StepLog:  # fmt: skip
        """Build the log of a step from its per-sample lists (keys t, x, y, dy, u, F, st)."""
        return cls(
            start_s=float(start_s),
            stance_x_m=float(stance_x_m),
            t_s=np.array(rec["t"]),
            x=np.array(rec["x"]).reshape(-1, 10),
            y_rad=np.array(rec["y"]).reshape(-1, 4),
            dy_rad_s=np.array(rec["dy"]).reshape(-1, 4),
            torque_n_m=np.array(rec["u"]).reshape(-1, 4),
            reaction_n=np.array(rec["F"]).reshape(-1, 2),
            projection_status=np.array(rec["st"], dtype=np.int8),
            end_s=float(end_s),
            impact=impact,
            touchdown=touchdown,
        )


@dataclass(frozen=True)
class WalkResult:
    """A closed-loop run.

    Attributes
    ----------
    steps : tuple of StepLog
        The steps, the last one possibly ended by the fall.
    fell : bool
        Whether the run ended in a fall.
    fall_reason : str
        One line ("" without a fall).
    final_state : numpy.ndarray
        Post-impact state after the last completed step (or the state at the fall).
    """

    steps: tuple[StepLog, ...]
    fell: bool
    fall_reason: str
    final_state: np.ndarray

    @property
    def completed_steps(self) -> int:
        """Steps that ended in an impact."""
        return sum(1 for s in self.steps if s.touchdown)


class _Fall(Exception):
    """Raised inside a step when the robot falls (message: the reason; ``t_s``: when)."""

    def __init__(self, reason: str, t_s: float) -> None:
        super().__init__(reason)
        self.t_s = t_s


class _TouchedDown(Exception):  # noqa: N818 (an event, not an error)
    """Raised inside a step at the touchdown: its time and state."""

    def __init__(self, t: float, x: np.ndarray) -> None:
        super().__init__("touchdown")
        self.t, self.x = t, x


class HybridEngine:
    """Closed-loop hybrid simulation of RABBIT under an :class:`OutputController`.

    Parameters
    ----------
    model : RabbitModel
        The robot (its Pinocchio model gives the impact map).
    stance : StanceModel
        The compiled stance model.
    controller : OutputController
        The controller; its period must be a whole multiple of ``settings.dt_s``.
    settings : EngineSettings
        Step size and fall thresholds.
    fast : bool
        Integrate a control period in one compiled call
        (:meth:`twistwalk.hzd.stance.StanceModel.period`: the same RK4 steps, bit for bit)
        whenever no push edge falls inside it; False: the numpy reference, one RK4 step
        and one forward call at a time (``tests/hzd/test_fast.py`` compares the two). The
        touchdown's search and the periods with a push edge take the reference's steps.
        The controller's own ``fast`` flag is separate.
    """

    def __init__(
        self,
        model: RabbitModel,
        stance: StanceModel,
        controller: OutputController,
        settings: EngineSettings | None = None,
        fast: bool = True,
    ) -> None:
        self.model, self.stance, self.controller = model, stance, controller
        self.fast = bool(fast)
        self.settings = EngineSettings() if settings is None else settings
        ratio = controller.settings.period_s / self.settings.dt_s
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ParameterError(
                f"control period {controller.settings.period_s} s must be a whole multiple "
                f"of dt_s={self.settings.dt_s} s"
            )
        self.substeps = int(round(ratio))
        n = self.substeps
        self._no_push = (np.zeros(2 * n), np.zeros(2 * n + 2), np.full(n, self.settings.dt_s))

    # ------------------------------------------------------------------ integration
    def _rk4(self, x, u, f, dt):
        # the compiled period's RK4 step is this one bit for bit: the touchdown's search and
        # the periods split at a push edge take it in numpy over the compiled forward
        return rk4_reference(self.stance.forward, x, u, f, dt)

    def _advance(self, x, u, t, dt, push):
        """RK4 from ``t`` over ``dt``, split at the push's edges."""
        if push is None:
            return self._rk4(x, u, np.zeros(2), dt)
        cuts = [e for e in (push.start_s, push.end_s) if t < e < t + dt]
        s = t
        for e in [*cuts, t + dt]:
            x = self._rk4(x, u, push.force(0.5 * (s + e)), e - s)
            s = e
        return x

    def _period_inputs(self, t, push):
        """``(F_int, F_check, dt)`` of the compiled period from ``t`` (flat), or None.

        None when a push edge falls strictly inside one of the period's RK4 steps (that
        period takes the split steps of :meth:`_advance`). The times accumulate ``t + dt``
        as the step-by-step loop does, and with a push each step's length is
        ``(t + dt) - t`` as :meth:`_advance` takes it, so the forces and the lengths are
        the ones that loop would use.
        """
        n = self.substeps
        if push is None:
            return self._no_push
        dt, (a, b) = self.settings.dt_s, (push.start_s, push.end_s)
        fx, fz = (float(f) for f in push.force_n)
        f_int, f_chk, steps = np.zeros(2 * n), np.zeros(2 * n + 2), np.zeros(n)
        if a <= t < b:
            f_chk[0:2] = fx, fz
        for k in range(n):
            t_next = t + dt
            if t < a < t_next or t < b < t_next:
                return None
            if a <= 0.5 * (t + t_next) < b:
                f_int[2 * k : 2 * k + 2] = fx, fz
            if a <= t_next < b:
                f_chk[2 * k + 2 : 2 * k + 4] = fx, fz
            steps[k] = t_next - t
            t = t_next
        return f_int, f_chk, steps

    def _fall_check(self, out, x, t, t0) -> None:
        """Raise :class:`_Fall` if the state ``x`` at ``t`` (forward terms ``out``) is a fall."""
        fx, fz = out[10], out[11]
        st = self.settings
        hip_z = out[17]
        if fz < 0.0:
            raise _Fall(f"stance foot lifts off at t={t:.4f} s (F_z={fz:.2f} N)", t)
        if abs(fx) > st.friction_mu * fz:
            raise _Fall(f"stance foot slips at t={t:.4f} s (|F_x/F_z|={abs(fx / fz):.3f})", t)
        if hip_z < st.hip_height_min_m:
            raise _Fall(f"hip at {hip_z:.3f} m < {st.hip_height_min_m} m at t={t:.4f} s", t)
        if abs(x[0]) > st.pitch_max_rad:
            raise _Fall(f"torso pitch {x[0]:.3f} rad beyond {st.pitch_max_rad} at t={t:.4f} s", t)
        if t - t0 > st.step_time_max_s:
            raise _Fall(f"step did not end within {st.step_time_max_s} s (t={t:.4f} s)", t)

    def _check(self, x, u, t, push, t0) -> np.ndarray:
        """Evaluate the state after a step; raise :class:`_Fall` on a fall; return forward."""
        f = np.zeros(2) if push is None else push.force(t)
        out = self.stance.forward(x, u, f)
        self._fall_check(out, x, t, t0)
        return out

    def _touchdown(self, x, u, t, dt, push) -> tuple[float, np.ndarray]:
        """Locate the swing foot's crossing of z = 0 inside ``(t, t + dt]``."""

        def height(tau):
            xx = x if tau <= 0 else self._advance(x, u, t, tau, push)
            return self.stance.forward(xx, u, np.zeros(2))[13]

        tau = brentq(height, 0.0, dt, xtol=1e-13, rtol=1e-15)
        return t + tau, self._advance(x, u, t, tau, push)

    # ------------------------------------------------------------------ one step
    def step(self, x0, t0: float, stance_x_m: float, push: HipPush | None = None):
        """Simulate one step from the post-impact state ``x0`` at world time ``t0``.

        Returns
        -------
        (StepLog, numpy.ndarray or None, str)
            The log, the next post-impact state (None on a fall) and the fall reason.
        """
        x = np.asarray(x0, dtype=float).copy()
        if x.shape != (10,) or not np.all(np.isfinite(x)):
            raise ShapeError(f"x0 must be 10 finite numbers, got shape {x.shape}")
        rec = {k: [] for k in ("t", "x", "y", "dy", "u", "F", "st")}
        t, reason, impact, x_next = float(t0), "", None, None
        try:
            while True:
                c = self.controller.control(x[:5], x[5:])
                u = c.torque_n_m
                forces = self._period_inputs(t, push) if self.fast else None
                if forces is None:
                    out = self._check(x, u, t, push, t0)
                else:
                    res = self._period(x, u, *forces)
                    out = res[:18]
                    self._fall_check(out, x, t, t0)
                for key, val in (
                    ("t", t),
                    ("x", x),
                    ("y", c.y_rad),
                    ("dy", c.dy_rad_s),
                    ("u", u),
                    ("F", out[10:12]),
                    ("st", int(c.status)),
                ):
                    rec[key].append(val)
                if forces is None:
                    x, t = self._substeps(x, u, t, push, t0, out)
                else:
                    x, t = self._compiled_substeps(x, u, t, push, t0, out, res)
        except _TouchedDown as td:
            t = td.t
            try:
                impact, x_next = self._impact(td.x, t)
            except _Fall as fall:
                reason = str(fall)
        except _Fall as fall:
            reason, t = str(fall), fall.t_s
        log = StepLog.from_record(rec, t0, stance_x_m, t, impact, impact is not None)
        return log, x_next, reason

    @property
    def _period(self):
        return self.stance.period(self.substeps)

    def _substeps(self, x, u, t, push, t0, out):
        """Take the period's RK4 steps one at a time (the reference; periods with a push edge)."""
        dt = self.settings.dt_s
        for _ in range(self.substeps):
            x_new = self._advance(x, u, t, dt, push)
            z_old, nxt = out[13], self.stance.forward(x_new, u, np.zeros(2))
            self._detect_touchdown(x, u, t, push, z_old, nxt)
            x, t = x_new, t + dt
            out = self._check(x, u, t, push, t0)
        return x, t

    def _compiled_substeps(self, x, u, t, push, t0, out, res):
        """Run the same loop over the compiled period's states and forward terms."""
        dt = self.settings.dt_s
        for k in range(self.substeps):
            x_new, nxt = res[18 + 28 * k : 28 + 28 * k], res[28 + 28 * k : 46 + 28 * k]
            # the swing foot's terms (12, 13, 15) do not depend on the force
            self._detect_touchdown(x, u, t, push, out[13], nxt)
            x, t, out = x_new, t + dt, nxt
            self._fall_check(out, x, t, t0)
        return x.copy(), t

    def _detect_touchdown(self, x, u, t, push, z_old, nxt) -> None:
        """Raise :class:`_TouchedDown` if the swing foot crosses the ground in this RK4 step."""
        if nxt[13] < 0.0 <= z_old and nxt[15] < 0.0:
            if nxt[12] < self.settings.touchdown_min_x_m:
                raise _Fall(f"swing foot strikes the ground at x={nxt[12]:.3f} m", t)
            raise _TouchedDown(*self._touchdown(x, u, t, self.settings.dt_s, push))

    def _impact(self, x, t) -> tuple[PointImpact, np.ndarray]:
        imp = impact_pinocchio(self.model, x[:5], x[5:])
        mu = self.settings.friction_mu
        if imp.impulse_n_s[1] <= 0.0:
            raise _Fall(f"impact impulse pulls the ground (F_z={imp.impulse_n_s[1]:.3f} N s)", t)
        if imp.friction_ratio > mu:
            raise _Fall(f"impact impulse outside the friction cone ({imp.friction_ratio:.3f})", t)
        if imp.old_stance_foot_velocity_m_s[1] < 0.0:
            raise _Fall("old stance foot pushed into the ground by the impact", t)
        return imp, np.concatenate([imp.q_plus, imp.v_plus])

    # ------------------------------------------------------------------ a walk
    def run(self, x0, steps: int, push: HipPush | None = None, t0: float = 0.0) -> WalkResult:
        """Walk ``steps`` steps from the post-impact state ``x0`` (stops at a fall)."""
        if int(steps) != steps or steps < 1:
            raise ParameterError(f"steps={steps} must be a positive integer")
        logs, x, t, foot, reason = [], np.asarray(x0, dtype=float), float(t0), 0.0, ""
        for _ in range(int(steps)):
            log, x_next, reason = self.step(x, t, foot, push)
            logs.append(log)
            if x_next is None:
                break
            foot += float(log.impact.new_stance_point_m[0])
            x, t = x_next, log.end_s
        final = x if x_next is not None else (logs[-1].x[-1] if len(logs[-1].x) else x)
        return WalkResult(tuple(logs), bool(reason), reason, np.asarray(final))
