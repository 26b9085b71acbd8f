"""Independent verification of an HZD gait: the restricted dynamics, integrated with scipy.

The design (:mod:`twistwalk.hzd.gait`) integrates the 1-DOF zero dynamics in ``theta`` with
a fixed RK4 grid on CasADi expressions derived by hand. This module instead integrates the
*full* 5-DOF stance dynamics, with Pinocchio's numeric ``M`` and ``C v + G`` (projected from
the floating model), under the computed torque that keeps the outputs ``y = q_a - h_d`` at
zero (``ddot y = -K_p y - K_d dot y``, whose feedback terms vanish on the surface and only
hold the integration error in check); ``solve_ivp`` (DOP853, tight tolerances) stops on
``theta = theta_minus``, and Pinocchio's impact map and the relabelling close the step.

The restricted Poincaré map in ``w = dtheta+^2`` is affine on the exact zero dynamics,
``P(w) = lambda w + beta``; two steps give ``lambda`` (by a finite difference) and the exact
fixed point, a third step measures the periodicity error of the full state there.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy.integrate import solve_ivp

from twistwalk.errors import InfeasibleGaitError, ParameterError
from twistwalk.hzd.gait import phase_functions
from twistwalk.hzd.impact import PointImpact, impact_pinocchio
from twistwalk.hzd.model import (
    INPUT_MATRIX,
    THETA_ROW,
    RabbitModel,
    stance_reaction_pinocchio,
)

#: Output feedback gains of the restricted dynamics (they act only on integration error).
KP_1_S2, KD_1_S = 400.0, 40.0


@dataclass(frozen=True)
class StepRecord:
    """One integrated step of the restricted dynamics.

    Attributes
    ----------
    t_s : numpy.ndarray
        Sample times (from the step's start).
    x : numpy.ndarray
        Samples of ``(q_s, v_s)``, shape (n, 10).
    torque_n_m, reaction_n, swing_foot_m : numpy.ndarray
        Torques (n, 4), stance reaction (F_x, F_z) (n, 2), swing foot (x, z) (n, 2).
    impact : PointImpact
        The impact that ends the step.
    max_output_error_rad : float
        ``max |y|`` over the samples (should be ~0).
    """

    t_s: np.ndarray
    x: np.ndarray
    torque_n_m: np.ndarray
    reaction_n: np.ndarray
    swing_foot_m: np.ndarray
    impact: PointImpact
    max_output_error_rad: float

    def __post_init__(self) -> None:
        if self.x.shape != (self.t_s.size, 10):
            raise ParameterError("StepRecord: x must have one (q, v) row per sample")

    @property
    def duration_s(self) -> float:
        """Step duration."""
        return float(self.t_s[-1])

    @property
    def step_length_m(self) -> float:
        """Swing foot x at impact (the stance foot is at 0)."""
        return float(self.impact.new_stance_point_m[0])


class RestrictedDynamics:
    """The stance dynamics under the output-zeroing computed torque of a Bézier gait.

    Parameters
    ----------
    model : RabbitModel
        The robot (Pinocchio numerics are used).
    alpha_rad : numpy.ndarray
        Bézier coefficients, 4 x (M + 1).
    theta_plus_rad, theta_minus_rad : float
        Phase range of the step.
    """

    def __init__(self, model: RabbitModel, alpha_rad, theta_plus_rad, theta_minus_rad) -> None:
        if not theta_minus_rad > theta_plus_rad:
            raise ParameterError("theta_minus_rad must exceed theta_plus_rad")
        self.model = model
        self.alpha = np.asarray(alpha_rad, dtype=float)
        self.th_p, self.th_m = float(theta_plus_rad), float(theta_minus_rad)
        self.dth = self.th_m - self.th_p

    def surface(self, theta: float):
        """``(q, dq/dtheta, d2q/dtheta2)`` on the zero-dynamics surface."""
        return phase_functions(self.alpha, self.th_p, self.dth, (theta - self.th_p) / self.dth)

    def control(self, x):
        """Return the computed torque, acceleration and output error at the state ``x = (q, v)``."""
        q, v = x[:5], x[5:]
        theta, dtheta = THETA_ROW @ q, THETA_ROW @ v
        qd, sg, sgp = self.surface(theta)
        hd1, hd2 = sg[1:], sgp[1:]
        y = q[1:] - qd[1:]
        dy = v[1:] - hd1 * dtheta
        H = np.hstack([np.zeros((4, 1)), np.eye(4)]) - np.outer(hd1, THETA_ROW)
        M, h = self.model.stance_dynamics_pinocchio(q, v)
        Minv_B = np.linalg.solve(M, INPUT_MATRIX)
        Minv_h = np.linalg.solve(M, h)
        target = hd2 * dtheta**2 - KP_1_S2 * y - KD_1_S * dy
        u = np.linalg.solve(H @ Minv_B, H @ Minv_h + target)
        return u, Minv_B @ u - Minv_h, y

    def rhs(self, _t, x):
        """``d(q, v)/dt``."""
        _, a, _ = self.control(x)
        return np.concatenate([x[5:], a])

    def post_impact_state(self, w_plus: float) -> np.ndarray:
        """Return the state on the surface at ``theta_plus`` with ``dtheta+^2 = w_plus``."""
        if not w_plus > 0:
            raise ParameterError(f"w_plus must be positive, got {w_plus}")
        q, sg, _ = self.surface(self.th_p)
        return np.concatenate([q, sg * np.sqrt(w_plus)])

    def step(self, x0, samples: int = 0, rtol: float = 1e-12, atol: float = 1e-12) -> StepRecord:
        """Integrate one step from ``x0`` to ``theta = theta_minus`` and apply the impact.

        Parameters
        ----------
        x0 : numpy.ndarray
            Initial ``(q, v)`` (10).
        samples : int
            Extra uniformly spaced samples to record (0: the two ends only).
        rtol, atol : float
            ``solve_ivp`` tolerances.

        Returns
        -------
        StepRecord
            The samples and the impact.

        Raises
        ------
        InfeasibleGaitError
            If the phase does not reach ``theta_minus`` within 5 s.
        """

        def event(_t, x):
            return THETA_ROW @ x[:5] - self.th_m

        event.terminal, event.direction = True, 1.0
        sol = solve_ivp(
            self.rhs,
            (0.0, 5.0),
            x0,
            method="DOP853",
            rtol=rtol,
            atol=atol,
            events=event,
            dense_output=samples > 0,
        )
        if sol.status != 1:
            raise InfeasibleGaitError(
                "restricted dynamics: theta never reached theta_minus",
                status=str(sol.message),
                violated="phase advances",
            )
        t_end, x_end = float(sol.t_events[0][0]), sol.y_events[0][0]
        ts = np.linspace(0.0, t_end, samples + 2) if samples > 0 else np.array([0.0, t_end])
        xs = sol.sol(ts).T if samples > 0 else np.vstack([x0, x_end])
        xs[-1] = x_end
        torque, reaction, foot, yerr = [], [], [], 0.0
        for x in xs:
            u, a, y = self.control(x)
            torque.append(u)
            reaction.append(stance_reaction_pinocchio(self.model, x[:5], x[5:], a))
            q_e, _, _ = self.model.stance_to_floating(x[:5])
            foot.append(swing_foot_position(self.model, q_e))
            yerr = max(yerr, float(np.max(np.abs(y))))
        return StepRecord(
            ts,
            xs,
            np.array(torque),
            np.array(reaction),
            np.array(foot),
            impact_pinocchio(self.model, x_end[:5], x_end[5:]),
            yerr,
        )


def swing_foot_position(model: RabbitModel, q_e) -> np.ndarray:
    """World (x, z) of the swing (right) foot point for floating coordinates ``q_e``."""
    pin.framesForwardKinematics(model.pin_model, model.pin_data, q_e)
    return model.pin_data.oMf[model.foot_frame_ids[1]].translation[[0, 2]].copy()


@dataclass(frozen=True)
class Verification:
    """Result of :func:`verify_gait`.

    Attributes
    ----------
    w_plus_fixed_rad2_s2 : float
        Fixed point ``dtheta+^2`` of the independent Poincaré map.
    w_plus_design_rad2_s2 : float
        The optimiser's ``dtheta+^2`` (RK4 discretisation).
    periodicity_error : float
        ``max |x_next - x|`` over the 10 stance states at the fixed point (rad, rad/s).
    periodicity_error_design : float
        The same, starting from the optimiser's state.
    poincare_eigenvalue : float
        ``dP/dw`` by a central finite difference.
    record : StepRecord
        The step at the fixed point, finely sampled.
    """

    w_plus_fixed_rad2_s2: float
    w_plus_design_rad2_s2: float
    periodicity_error: float
    periodicity_error_design: float
    poincare_eigenvalue: float
    record: StepRecord

    def __post_init__(self) -> None:
        if not np.isfinite(self.periodicity_error):
            raise ParameterError("Verification: periodicity error is not finite")


def verify_gait(
    model,
    alpha_rad,
    theta_plus_rad,
    theta_minus_rad,
    w_plus_design,
    samples: int = 400,
    rel_step: float = 1e-4,
) -> Verification:
    """Find the fixed point of the independent restricted Poincaré map and check it.

    Parameters
    ----------
    model : RabbitModel
        The robot.
    alpha_rad, theta_plus_rad, theta_minus_rad
        The gait (see :class:`RestrictedDynamics`).
    w_plus_design : float
        The optimiser's post-impact ``dtheta^2`` (start of the search).
    samples : int
        Samples of the recorded step at the fixed point.
    rel_step : float
        Relative finite-difference step in ``w``.

    Returns
    -------
    Verification
        Fixed point, periodicity errors and eigenvalue.
    """
    rd = RestrictedDynamics(model, alpha_rad, theta_plus_rad, theta_minus_rad)

    def pmap(w):
        rec = rd.step(rd.post_impact_state(w))
        return float((THETA_ROW @ rec.impact.v_plus) ** 2), rec

    dw = rel_step * w_plus_design
    p_lo, _ = pmap(w_plus_design - dw)
    p_hi, _ = pmap(w_plus_design + dw)
    lam = (p_hi - p_lo) / (2 * dw)
    p0, rec0 = pmap(w_plus_design)
    x0 = rd.post_impact_state(w_plus_design)
    err_design = _periodicity(x0, rec0)
    w_star = w_plus_design + (p0 - w_plus_design) / (1 - lam)
    x_star = rd.post_impact_state(w_star)
    rec = rd.step(x_star, samples=samples)
    return Verification(
        w_star, float(w_plus_design), _periodicity(x_star, rec), err_design, float(lam), rec
    )


def _periodicity(x0, rec: StepRecord) -> float:
    nxt = np.concatenate([rec.impact.q_plus, rec.impact.v_plus])
    return float(np.max(np.abs(nxt - x0)))


def iterate_steps(
    model, alpha_rad, theta_plus_rad, theta_minus_rad, w_plus, steps: int = 4, samples: int = 100
) -> list[StepRecord]:
    """Walk ``steps`` steps of the restricted dynamics from ``dtheta+^2 = w_plus``.

    Each step starts on the surface at ``theta_plus`` with the post-impact speed of the
    previous one, so the list shows the restricted Poincaré map's convergence.

    Returns
    -------
    list of StepRecord
        The steps, in order.
    """
    if int(steps) != steps or steps < 1:
        raise ParameterError(f"steps must be a positive integer, got {steps}")
    rd = RestrictedDynamics(model, alpha_rad, theta_plus_rad, theta_minus_rad)
    records, w = [], float(w_plus)
    for _ in range(steps):
        rec = rd.step(rd.post_impact_state(w), samples=samples)
        records.append(rec)
        w = float((THETA_ROW @ rec.impact.v_plus) ** 2)
    return records
