"""The walking controller: pre-feedback (9) + a twisting law, step by step.

:class:`WalkingController` is the controller callback of the simulator
(``controller(t_s, q9, v9, contact)`` returning URDF-order joint torques). At
every call it

1. detects the landing (:meth:`WalkingController.landing_fits`): a swing-foot
   touch (``contact.foot_touching(swing)``, the simulator's contact state)
   counts as the landing only when it fits the gait:

   * it falls in the reference's landing window, ``t_ref >= (1 - w) T`` (any
     time after T included), with ``w = landing_window_fraction`` (default
     0.25: the last quarter of the step; the reference lands at ``t_ref = T``,
     and a push may shorten a step by some 10 %);
   * the swing ankle is near the step length: ``|x_swing - x_stance - L| <=
     step_length_tol_m`` (default 0.4 L), with L the reference's step length
     and x the ankles' positions (from the corner positions and the foot
     pitch);
   * the swing foot is nearly flat: ``|pitch| <= landing_pitch_max_rad``
     (default 0.15 rad; :func:`twistwalk.model.feet.foot_pitch_rad`).

   Any other touch, after the swing foot has once left the ground in this step
   (the new swing foot starts resting on it at lift-off: that is not a touch),
   is a *scuff*: logged (``scuff`` per call, :attr:`scuff_times_s` at each
   scuff's first call) and does not swap the stance. On a landing the stance
   and swing roles swap and the reference clock restarts: the reference time
   is the time since the last landing (spec section 4).

   The simulator resolves a landing over a few time steps; while the new stance
   foot's corners still move (speed above ``rest_speed_m_s``, at most
   ``impact_window_s`` after the touch, whatever the time step), the impact is
   not over and the twisting term is held at u = 0 (the paper: the impact is
   passive and the control law is defined in single support only); the
   pre-feedback still applies the reference's torque D ẋ2^d + C + G;
2. measures the stance coordinates (relative joint angles along the chain
   from the stance foot) and evaluates the reference x1^d, x2^d, ẋ2^d;
3. computes u by the chosen law (``law``):

   * ``"boundary-layer"``: the paper's (10) with per-joint ε_i;
   * ``"sign"``: the explicit twisting law (2), ``-μ1 sign(e2) - μ2 sign(e1)``;
   * ``"implicit"``: the implicit (backward-Euler, semi-implicit in e1) twisting
     law of :func:`twistwalk.control.twisting.implicit_twisting_law`, with
     ``h_s`` = the control period (the simulator's time step, which must be
     given as ``control_period_s``), or the law's time constant λ
     (``law_time_constant_s``) when given: the same backward-Euler law solved
     at step λ instead of h. Near the origin the implicit law at step h_s is a
     deadbeat law (it removes the error in one step h_s, a linear gain of order
     1/h_s² on e1 and 1/h_s on e2); at h_s = h its bandwidth grows without bound
     as h shrinks, which chatters against a compliant (soft) contact whose own
     time constant is 10-40 ms (docs/transfer.md). With λ > h the linear gain
     near the origin is bounded by ~1/λ²; far from the origin the law is still
     the explicit twisting law (2);
4. optionally (``projector`` given: the contact-feasible projection) replaces
   the commanded acceleration ẋ2^d + u by its projection onto what the stance
   foot can carry at the measured state
   (:class:`twistwalk.control.feasible.FeasibleProjector`: normal force, ZMP in
   the sole with a margin, friction, torque limits; its weights say which
   joints give way first). The status of every call is logged
   (``projection_status``, a :class:`~twistwalk.control.feasible.ProjectionStatus`
   value, -1 when off); INFEASIBLE calls are counted and their least-violation
   acceleration is applied, never silently: the count reaches the record and
   the report. With ``dcm_barrier`` (a
   :class:`~twistwalk.control.feasible.DcmBarrier`) the set also has the balance
   barrier's two rows (outside a landing's resolution, and while both stance-foot
   corners move at most ``rest_speed_m_s``: the rows are those of the flat foot at
   rest, and a rocking foot would feed them a capture point that the flat-foot
   model does not have): the capture point
   ``ξ = x_c + ẋ_c / ω`` of the centre of mass is kept near the reference's
   ``ξ^d`` (evaluated at the reference state x1^d, x2^d, ẋ2^d), so that the
   joints remove their errors no faster than the stance foot can balance; a call
   whose set with these rows is empty is projected without them and logged
   ``BALANCE_RELAXED``. The torques follow from (9) with the projected
   acceleration;
5. saturates each joint torque at the URDF limit (counted, reported).

Everything it computes is logged per call (:meth:`WalkingController.log`).

This class is the reference implementation. Its compiled drop-in,
:class:`twistwalk.control.compiled.CompiledWalkingController` (same arguments,
callback and log; equal to 1e-10 call by call), is what
:func:`twistwalk.pipeline.scenario.run_scenario` runs.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, Any

import numpy as np

from twistwalk.control.feasible import (
    DcmBarrier,
    FeasibleProjector,
    ProjectionStatus,
    com_x_state,
)
from twistwalk.control.prefeedback import prefeedback_torque
from twistwalk.control.twisting import boundary_layer_law, implicit_twisting_law, twisting_law
from twistwalk.errors import ParameterError
from twistwalk.model.conventions import (
    CONTACT_FRAMES,
    STANCE_JOINTS,
    check_side,
    other_side,
    stance_to_urdf_matrix,
)
from twistwalk.model.feet import foot_pitch_rad

if TYPE_CHECKING:
    from twistwalk.gaitopt.reference import Reference
    from twistwalk.model.biped import Biped

__all__ = [
    "DEFAULT_LANDING_PITCH_MAX_RAD",
    "DEFAULT_LANDING_WINDOW_FRACTION",
    "DEFAULT_STEP_LENGTH_TOL_FRACTION",
    "LAWS",
    "ControllerLog",
    "WalkingController",
    "check_joint_gains",
]

#: The twisting laws of the controller (module docstring, step 3).
LAWS = ("boundary-layer", "sign", "implicit")
#: Landing window: a touch may be the landing from t_ref >= (1 - w) T on.
DEFAULT_LANDING_WINDOW_FRACTION = 0.25
#: Tolerance of the landing foot's position about the step length, as a fraction of L.
DEFAULT_STEP_LENGTH_TOL_FRACTION = 0.4
#: Largest |pitch| (rad) of a landing foot.
DEFAULT_LANDING_PITCH_MAX_RAD = 0.15
#: ``projection_status`` of a call without projection.
NO_PROJECTION = -1


@dataclass(frozen=True)
class ControllerLog:
    """Per-call record of :class:`WalkingController` (arrays over the calls).

    Attributes
    ----------
    time_s, t_ref_s : np.ndarray
        Simulation time and reference time (since the last impact), (n,).
    stance : np.ndarray
        Stance leg per call, 0 = left, 1 = right, (n,).
    step_index : np.ndarray
        Number of impacts before the call, (n,).
    q, v, q_ref, v_ref, a_ref, e1, e2, u : np.ndarray
        Measured stance coordinates and rates, reference, errors, twisting
        control, (n, 6).
    torque_stance_Nm : np.ndarray
        Applied torques (after saturation), stance convention, (n, 6).
    saturated : np.ndarray
        Whether each joint torque was saturated, (n, 6) bool.
    impact_phase : np.ndarray
        Whether the call fell in the landing's resolution (u held at 0), (n,) bool.
    zmp_bounded : np.ndarray
        Whether the contact-feasible projection changed the command, (n,) bool.
    projection_status : np.ndarray
        :class:`~twistwalk.control.feasible.ProjectionStatus` value per call, -1
        when the projection is off, (n,) int.
    scuff : np.ndarray
        Whether the call saw a swing-foot touch NOT taken as the landing, (n,) bool.
    impact_times_s : np.ndarray
        Times at which an impact was detected (the first call of each new step).
    scuff_times_s : np.ndarray
        First call of each scuff (a run of consecutive scuff calls), (k,).
    """

    time_s: np.ndarray
    t_ref_s: np.ndarray
    stance: np.ndarray
    step_index: np.ndarray
    q: np.ndarray
    v: np.ndarray
    q_ref: np.ndarray
    v_ref: np.ndarray
    a_ref: np.ndarray
    e1: np.ndarray
    e2: np.ndarray
    u: np.ndarray
    torque_stance_Nm: np.ndarray
    saturated: np.ndarray
    impact_phase: np.ndarray
    zmp_bounded: np.ndarray
    projection_status: np.ndarray
    scuff: np.ndarray
    impact_times_s: np.ndarray
    scuff_times_s: np.ndarray


@dataclass(frozen=True, slots=True)
class _CallRecord:
    """What one controller call computed (one row of :class:`ControllerLog`).

    The field names are those of :class:`ControllerLog`; :data:`_COLUMNS`
    gives each one's row shape and dtype.
    """

    time_s: float
    t_ref_s: float
    stance: int
    step_index: int
    q: np.ndarray
    v: np.ndarray
    q_ref: np.ndarray
    v_ref: np.ndarray
    a_ref: np.ndarray
    e1: np.ndarray
    e2: np.ndarray
    u: np.ndarray
    torque_stance_Nm: np.ndarray
    saturated: np.ndarray
    impact_phase: bool
    zmp_bounded: bool
    projection_status: int
    scuff: bool


#: Row shape and dtype of each per-call column of :class:`ControllerLog`.
_COLUMNS: dict[str, tuple[tuple[int, ...], type]] = {
    "time_s": ((), float),
    "t_ref_s": ((), float),
    "stance": ((), int),
    "step_index": ((), int),
    **{name: ((6,), float) for name in
       ("q", "v", "q_ref", "v_ref", "a_ref", "e1", "e2", "u", "torque_stance_Nm")},
    "saturated": ((6,), bool),
    "impact_phase": ((), bool),
    "zmp_bounded": ((), bool),
    "projection_status": ((), int),
    "scuff": ((), bool),
}  # fmt: skip


def _column(rows: list[_CallRecord], name: str) -> np.ndarray:
    """Return the named field of every call as one array (empty of the row shape if none)."""
    shape, dtype = _COLUMNS[name]
    if not rows:
        return np.zeros((0, *shape), dtype=dtype)
    return np.asarray([getattr(row, name) for row in rows], dtype=dtype)


def check_joint_gains(mu1: Any, mu2: Any) -> tuple[np.ndarray, np.ndarray]:
    """Validate twisting gains given as scalars or (6,) arrays in stance order.

    Parameters
    ----------
    mu1, mu2 : float or array_like
        Gains (rad/s²); a scalar applies to every joint, a (6,) array is in the
        order of :data:`~twistwalk.model.conventions.STANCE_JOINTS`.

    Returns
    -------
    mu1, mu2 : numpy.ndarray
        (6,) float arrays (copies).

    Raises
    ------
    ParameterError
        A gain is not a scalar or 6 values, or is not finite and >= 0 (the
        message names the gain and, for arrays, the joint).
    """
    if np.ndim(mu1) == 0 and np.ndim(mu2) == 0:
        if not (np.isfinite(mu1) and np.isfinite(mu2) and mu1 >= 0 and mu2 >= 0):
            raise ParameterError(f"gains mu1={mu1}, mu2={mu2} must be finite and >= 0")
    out = []
    for name, value in (("mu1", mu1), ("mu2", mu2)):
        arr = np.asarray(value, dtype=float)
        if arr.shape not in ((), (6,)):
            raise ParameterError(
                f"{name} has shape {arr.shape}: give a scalar or 6 values in stance order "
                f"({', '.join(STANCE_JOINTS)})"
            )
        arr = np.broadcast_to(arr, (6,)).copy()
        for joint, g in zip(STANCE_JOINTS, arr, strict=True):
            if not (np.isfinite(g) and g >= 0):
                raise ParameterError(f"{name} on {joint} is {g}: it must be finite and >= 0")
        out.append(arr)
    return out[0], out[1]


class WalkingController:
    """Pre-feedback twisting controller with stance switching (module docstring).

    Parameters
    ----------
    biped : Biped
        The robot model (its stance models give D, C, G).
    reference : Reference
        The cyclic gait, written for ``reference.stance``.
    mu1, mu2 : float or array_like
        Twisting gains (rad/s²), scalar or (6,) in stance order
        (:data:`~twistwalk.model.conventions.STANCE_JOINTS`); stored as (6,)
        arrays (:func:`check_joint_gains`).
    epsilon : float or array_like
        Boundary-layer sizes ε_i, scalar or (6,) (used by ``law="boundary-layer"``).
    stance : {'left', 'right'}
        The stance leg at t = 0.
    torque_limit_Nm : array_like or None
        Saturation per URDF joint (default: the URDF limits).
    t0_s : float
        Time of the last impact before the run (the reference clock origin).
    law : {'boundary-layer', 'sign', 'implicit'}
        The twisting law (module docstring, step 3).
    control_period_s : float or None
        The control period h (s): the simulator's time step. Needed by
        ``law="implicit"`` (its h_s).
    law_time_constant_s : float or None
        λ (s): the implicit law's step h_s (module docstring, step 3); only with
        ``law="implicit"``. ``None`` (default): h_s = ``control_period_s``, the
        deadbeat law of the control period (today's controller, bit for bit).
    projector : FeasibleProjector or None
        The contact-feasible projection (module docstring, step 4); ``None``
        (default): the command is not projected.
    rest_speed_m_s, impact_window_s : float
        End of a landing's resolution (module docstring, step 1).
    landing_window_fraction : float
        w of the landing window ``t_ref >= (1 - w) T``, in (0, 1].
    step_length_tol_m : float or None
        Tolerance of the landing ankle about the step length L (default 0.4 L).
    landing_pitch_max_rad : float
        Largest |pitch| of a landing foot.
    dcm_barrier : DcmBarrier or None
        The balance barrier (module docstring, step 4): the projection also keeps
        the capture point near the reference's; needs ``projector``. ``None``
        (default): the projection's rows are the contact and torque rows only.
    """

    def __init__(
        self,
        biped: Biped,
        reference: Reference,
        mu1: float | np.ndarray,
        mu2: float | np.ndarray,
        epsilon: float | np.ndarray = 0.1,
        stance: str = "left",
        torque_limit_Nm: np.ndarray | None = None,
        t0_s: float = 0.0,
        *,
        law: str = "boundary-layer",
        control_period_s: float | None = None,
        law_time_constant_s: float | None = None,
        projector: FeasibleProjector | None = None,
        rest_speed_m_s: float = 0.01,
        impact_window_s: float = 0.01,
        landing_window_fraction: float = DEFAULT_LANDING_WINDOW_FRACTION,
        step_length_tol_m: float | None = None,
        landing_pitch_max_rad: float = DEFAULT_LANDING_PITCH_MAX_RAD,
        dcm_barrier: DcmBarrier | None = None,
    ) -> None:
        self.biped = biped
        self.reference = reference
        self.mu1, self.mu2 = check_joint_gains(mu1, mu2)
        eps = np.broadcast_to(np.asarray(epsilon, dtype=float), (6,)).copy()
        if not np.all(np.isfinite(eps) & (eps > 0)):
            raise ParameterError(f"epsilon={epsilon!r} must be > 0 (scalar or 6 values)")
        self.epsilon = eps
        lim = biped.torque_limit_Nm if torque_limit_Nm is None else torque_limit_Nm
        self.torque_limit_Nm = np.broadcast_to(np.asarray(lim, dtype=float), (6,)).copy()
        self._set_law(law, control_period_s, law_time_constant_s)
        if projector is not None and not isinstance(projector, FeasibleProjector):
            raise ParameterError(f"projector={projector!r} must be a FeasibleProjector or None")
        self.projector = projector
        if dcm_barrier is not None and not isinstance(dcm_barrier, DcmBarrier):
            raise ParameterError(f"dcm_barrier={dcm_barrier!r} must be a DcmBarrier or None")
        if dcm_barrier is not None and projector is None:
            raise ParameterError(
                "dcm_barrier needs the contact-feasible projection: give a projector as well"
            )
        self.dcm_barrier = dcm_barrier
        self._set_landing_rule(landing_window_fraction, step_length_tol_m, landing_pitch_max_rad)
        self.zmp_bounded = 0
        self.infeasible_count = 0
        self.rest_speed_m_s = float(rest_speed_m_s)
        self.impact_window_s = float(impact_window_s)
        self._landing = False
        self._swing_left_ground = False
        self._in_scuff = False
        self._idx = {name: i for i, name in enumerate(CONTACT_FRAMES)}
        self.stance = check_side(stance)
        self.t_impact_s = float(t0_s)
        self.steps = 0
        self._P = {s: stance_to_urdf_matrix(s) for s in ("left", "right")}
        self._rows: list[_CallRecord] = []
        self.impact_times_s: list[float] = []
        self.scuff_times_s: list[float] = []

    def _set_law(
        self, law: str, control_period_s: float | None, law_time_constant_s: float | None
    ) -> None:
        if law not in LAWS:
            raise ParameterError(f"law={law!r} must be one of {list(LAWS)}")
        if control_period_s is not None and not (
            np.isfinite(control_period_s) and control_period_s > 0
        ):
            raise ParameterError(f"control_period_s={control_period_s!r} must be a number > 0")
        if law == "implicit" and control_period_s is None:
            raise ParameterError(
                "law='implicit' needs control_period_s (the simulator's time step, s)"
            )
        if law_time_constant_s is not None:
            if law != "implicit":
                raise ParameterError(
                    f"law_time_constant_s={law_time_constant_s!r} is the implicit law's step: "
                    f"it needs law='implicit' (law={law!r})"
                )
            if isinstance(law_time_constant_s, bool) or not (
                np.isfinite(law_time_constant_s) and law_time_constant_s > 0
            ):
                raise ParameterError(
                    f"law_time_constant_s={law_time_constant_s!r} must be a number > 0 (s)"
                )
        self.law = law
        self.control_period_s = None if control_period_s is None else float(control_period_s)
        self.law_time_constant_s = (
            None if law_time_constant_s is None else float(law_time_constant_s)
        )

    @property
    def law_h_s(self) -> float | None:
        """The implicit law's step h_s (s): λ if given, else the control period."""
        if self.law_time_constant_s is not None:
            return self.law_time_constant_s
        return self.control_period_s

    def _set_landing_rule(self, window: float, length_tol: float | None, pitch: float) -> None:
        if not (np.isfinite(window) and 0.0 < window <= 1.0):
            raise ParameterError(f"landing_window_fraction={window!r} must be in (0, 1]")
        L = float(self.reference.options.step_length_m)
        tol = DEFAULT_STEP_LENGTH_TOL_FRACTION * L if length_tol is None else float(length_tol)
        if not (np.isfinite(tol) and tol > 0):
            raise ParameterError(f"step_length_tol_m={length_tol!r} must be a number > 0")
        if not (np.isfinite(pitch) and pitch > 0):
            raise ParameterError(f"landing_pitch_max_rad={pitch!r} must be a number > 0")
        self.landing_window_fraction = float(window)
        self.landing_window_start_s = (1.0 - float(window)) * self.reference.step_time_s
        self.step_length_m = L
        self.step_length_tol_m = tol
        self.landing_pitch_max_rad = float(pitch)

    # ------------------------------------------------------------------ events
    def _ankle_x_pitch(self, contact: Any, side: str) -> tuple[float, float]:
        """Ankle x (m) and pitch (rad) of foot ``side`` from its corner positions."""
        frames = getattr(contact, "frames", tuple(self._idx))
        pos = np.asarray(contact.position_m)
        leg = self.biped.robot.leg(side)
        heel, toe = pos[frames.index(leg.heel)], pos[frames.index(leg.toe)]
        pitch = float(foot_pitch_rad(heel, toe))
        c, s = np.cos(pitch), np.sin(pitch)
        # heel corner = ankle + R(pitch) (heel_x, -d)  (twistwalk.model.feet.point_in_world)
        x = float(heel[0] - (c * self.biped.heel_x_m - s * self.biped.sole_depth_m))
        return x, pitch

    def landing_fits(self, t_ref_s: float, contact: Any) -> tuple[bool, str]:
        """Whether a swing-foot touch at reference time ``t_ref_s`` fits the gait's landing.

        Returns ``(fits, reason)``; the reason names the first failed test ("" if it fits).
        """
        if t_ref_s < self.landing_window_start_s:
            return False, (
                f"t_ref = {t_ref_s:.3f} s is before the landing window "
                f"(t_ref >= {self.landing_window_start_s:.3f} s)"
            )
        swing = other_side(self.stance)
        x_sw, pitch = self._ankle_x_pitch(contact, swing)
        x_st, _ = self._ankle_x_pitch(contact, self.stance)
        step = x_sw - x_st
        if abs(step - self.step_length_m) > self.step_length_tol_m:
            return False, (
                f"the swing ankle is {step:.3f} m ahead of the stance ankle, not within "
                f"{self.step_length_tol_m:.3f} m of the step length {self.step_length_m:.3f} m"
            )
        if abs(pitch) > self.landing_pitch_max_rad:
            return False, (
                f"the swing foot is pitched {pitch:.3f} rad (|pitch| > "
                f"{self.landing_pitch_max_rad} rad)"
            )
        return True, ""

    def _events(self, t_s: float, contact: Any) -> bool:
        """Detect a landing (swap the stance) or a scuff; return whether this call is a scuff."""
        if contact is None:
            return False
        swing = other_side(self.stance)
        touching = bool(contact.foot_touching(swing))
        if not touching:
            self._swing_left_ground = True
            self._in_scuff = False
            return False
        fits, _ = self.landing_fits(t_s - self.t_impact_s, contact)
        if fits:
            self.stance, self.t_impact_s = swing, float(t_s)
            self.steps += 1
            self.impact_times_s.append(float(t_s))
            self._landing = True
            self._swing_left_ground = False
            self._in_scuff = False
            return False
        if not self._swing_left_ground:  # still resting at lift-off
            return False
        if not self._in_scuff:
            self.scuff_times_s.append(float(t_s))
        self._in_scuff = True
        return True

    def _stance_foot_rests(self, contact: Any) -> bool:
        """Whether both stance-foot corners move at most ``rest_speed_m_s`` (True without contact).

        The balance barrier's rows assume the flat stance foot at rest (module docstring).
        """
        if contact is None:
            return True
        frames = getattr(contact, "frames", tuple(self._idx))
        vel = contact.velocity_m_s
        corners = self.biped.robot.leg(self.stance).contact_frames
        speed = max(float(np.hypot(*vel[frames.index(c)])) for c in corners)
        return speed <= self.rest_speed_m_s

    def _landing_resolution(self, t_s: float, contact: Any) -> None:
        """Keep ``_landing`` while the new stance foot's corners still move (module docstring)."""
        if not self._landing:
            return
        if t_s - self.t_impact_s >= self.impact_window_s or contact is None:
            self._landing = False
            return
        frames = getattr(contact, "frames", tuple(self._idx))
        vel = contact.velocity_m_s
        corners = self.biped.robot.leg(self.stance).contact_frames
        speed = max(float(np.hypot(*vel[frames.index(c)])) for c in corners)
        self._landing = speed > self.rest_speed_m_s

    # ------------------------------------------------------------------ control
    def _law(self, e1: np.ndarray, e2: np.ndarray) -> np.ndarray:
        if self.law == "boundary-layer":
            return boundary_layer_law(e1, e2, self.mu1, self.mu2, self.epsilon)
        if self.law == "sign":
            return twisting_law(e1, e2, self.mu1, self.mu2)
        return implicit_twisting_law(e1, e2, self.mu1, self.mu2, self.law_h_s)

    def _balanced_projection(
        self, q: np.ndarray, v: np.ndarray, ref: tuple[np.ndarray, ...], u: np.ndarray
    ) -> tuple[Any, bool]:
        """Project with the balance barrier's rows (reference capture point at ``ref``)."""
        qd, vd, ad = ref
        xd, vxd, axd, _ = com_x_state(self.biped, qd, vd, ad, self.stance)
        w = self.dcm_barrier.omega_1_s  # type: ignore[union-attr]
        return self.projector.project_balanced(  # type: ignore[union-attr]
            q, v, ad + u, self.stance, self.dcm_barrier, xd + vxd / w, vxd + axd / w
        )

    def _project(
        self, q: np.ndarray, v: np.ndarray, ref: tuple[np.ndarray, ...], u: np.ndarray
    ) -> tuple[np.ndarray, bool, int]:
        """Return (u after the projection, whether it changed, status value).

        ``ref`` = (x1^d, x2^d, ẋ2^d). With the balance barrier (outside a landing's
        resolution, where the impact is passive, and while the stance foot rests: its
        rows are those of the flat foot at rest) a call whose set with the barrier
        gives no projection is projected onto the contact-feasible set alone and
        logged BALANCE_RELAXED.
        """
        ad = ref[2]
        if self.projector is None:
            return u, False, NO_PROJECTION
        relaxed = False
        if self.dcm_barrier is not None and not self._landing and self._foot_rests:
            out, relaxed = self._balanced_projection(q, v, ref, u)
        else:
            out = self.projector.project(q, v, ad + u, self.stance)
        status = ProjectionStatus(out.status)
        if relaxed and status in (ProjectionStatus.UNCHANGED, ProjectionStatus.PROJECTED):
            if status == ProjectionStatus.UNCHANGED:
                return u, False, int(ProjectionStatus.BALANCE_RELAXED)
            self.zmp_bounded += 1
            return (
                np.asarray(out.acceleration) - ad,
                True,
                int(ProjectionStatus.BALANCE_RELAXED),
            )
        if status == ProjectionStatus.UNCHANGED:
            return u, False, int(status)
        if status == ProjectionStatus.INFEASIBLE:
            self.infeasible_count += 1
        if status == ProjectionStatus.SOLVER_FAILED:
            return u, False, int(status)
        self.zmp_bounded += 1
        return np.asarray(out.acceleration) - ad, True, int(status)

    def __call__(
        self, t_s: float, q9: np.ndarray, v9: np.ndarray, contact: Any = None
    ) -> np.ndarray:
        """Return the joint torques (URDF order, N m) for the state at ``t_s``."""
        scuff = self._events(t_s, contact)
        self._landing_resolution(t_s, contact)
        self._foot_rests = self.dcm_barrier is None or self._stance_foot_rests(contact)
        P = self._P[self.stance]
        q = P.T @ q9[3:]
        v = P.T @ v9[3:]
        t_ref = max(0.0, t_s - self.t_impact_s)
        qd, vd, ad = self.reference.evaluate(t_ref)
        e1, e2 = q - qd, v - vd
        u = np.zeros(6) if self._landing else self._law(e1, e2)
        u, changed, status = self._project(q, v, (qd, vd, ad), u)
        D, C, G = self.biped.stance_dynamics(q, v, self.stance)
        tau_u = P @ prefeedback_torque(D, C, G, ad, u)
        lim = self.torque_limit_Nm
        sat = np.abs(tau_u) > lim
        tau_u = np.clip(tau_u, -lim, lim)
        self._rows.append(
            _CallRecord(
                time_s=t_s,
                t_ref_s=t_ref,
                stance=0 if self.stance == "left" else 1,
                step_index=self.steps,
                q=q,
                v=v,
                q_ref=qd,
                v_ref=vd,
                a_ref=ad,
                e1=e1,
                e2=e2,
                u=u,
                torque_stance_Nm=P.T @ tau_u,
                saturated=P.T @ sat.astype(float) != 0,
                impact_phase=self._landing,
                zmp_bounded=changed,
                projection_status=status,
                scuff=scuff,
            )
        )
        return tau_u

    @property
    def in_impact_phase(self) -> bool:
        """Whether the last call fell in a landing's resolution (twisting term held at 0)."""
        return self._landing

    def log(self) -> ControllerLog:
        """Return the per-call record so far."""
        columns = {f.name: _column(self._rows, f.name) for f in fields(_CallRecord)}
        return ControllerLog(
            **columns,
            impact_times_s=np.asarray(self.impact_times_s, dtype=float),
            scuff_times_s=np.asarray(self.scuff_times_s, dtype=float),
        )
