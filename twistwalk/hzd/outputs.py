"""The virtual constraints of an HZD gait as outputs, and their decoupling pre-feedback.

Outputs (relative degree two)::

    y = q_a - h_d(theta),     theta = c q,   q_a = q[1:] (the four motor angles)
    dy = H v,                 H = [0 | I_4] - h_d'(theta) c
    ddy = H a - h_d''(theta) (c v)^2

With the stance dynamics ``M a + h = B u`` the outputs' accelerations are affine in the
torques, ``ddy = L_g u + L_f`` with the decoupling matrix ``L_g = H M^-1 B`` (4 x 4) and
``L_f = -H M^-1 h - h_d'' (c v)^2``; the pre-feedback ``u = L_g^-1 (v - L_f)`` gives
``ddy = v`` exactly on the model. A hip force ``F`` adds ``w = H M^-1 J_hip^T F`` to
``ddy``: the disturbance the twisting law must dominate (the analogue of the paper's (13)).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from twistwalk.errors import ModelError, ParameterError
from twistwalk.hzd.gait import phase_functions
from twistwalk.hzd.model import GRAVITY_M_S2, INPUT_MATRIX, THETA_ROW
from twistwalk.hzd.stance import StanceTerms

_SELECT = np.hstack([np.zeros((4, 1)), np.eye(4)])


@dataclass(frozen=True)
class OutputState:
    """The outputs at one state.

    Attributes
    ----------
    y_rad, dy_rad_s : numpy.ndarray
        ``y`` and ``dy/dt`` (4 each).
    H : numpy.ndarray
        4 x 5, ``dy = H v``.
    curvature_rad_s2 : numpy.ndarray
        ``h_d''(theta) (c v)^2`` (4).
    theta_rad, theta_dot_rad_s, phase : float
        Phase variable, its rate and the normalised phase ``s``.
    """

    y_rad: np.ndarray
    dy_rad_s: np.ndarray
    H: np.ndarray
    curvature_rad_s2: np.ndarray
    theta_rad: float
    theta_dot_rad_s: float
    phase: float


@dataclass(frozen=True)
class LandingCorrection:
    """A deformation ``h_c(theta)`` of the constraints that starts on the measured state.

    The update of the virtual constraints at impact (Morris & Grizzle, IEEE TAC 2009;
    Westervelt et al., *Feedback Control of Dynamic Bipedal Robot Locomotion*, 2007): where
    the landing does not put the robot on the surface ``q_a = h_d(theta)`` (a soft contact
    lets the joints move during its few milliseconds), the outputs are measured from
    ``h_d + h_c`` instead, with ``h_c`` the cubic in ``theta`` that equals the measured
    error ``y+`` with the slope ``dy+/dtheta`` at ``theta_start`` and vanishes with zero
    slope at ``theta_end``; beyond it the designed surface is back. ``y = 0`` and
    ``dy = 0`` at the update, so the twisting law does not slam the torques.

    Attributes
    ----------
    offset_rad, slope_rad : numpy.ndarray
        ``h_c`` and ``dh_c/dtheta`` at ``theta_start_rad`` (4 each).
    theta_start_rad, theta_end_rad : float
        Where the deformation starts and where it has vanished (``end > start``).
    """

    offset_rad: np.ndarray
    slope_rad: np.ndarray
    theta_start_rad: float
    theta_end_rad: float

    def __post_init__(self) -> None:
        for name in ("offset_rad", "slope_rad"):
            a = np.array(getattr(self, name), dtype=float)
            if a.shape != (4,) or not np.all(np.isfinite(a)):
                raise ParameterError(f"{name} must be four finite numbers, got {a!r}")
            a.flags.writeable = False
            object.__setattr__(self, name, a)
        if not float(self.theta_end_rad) > float(self.theta_start_rad):
            raise ParameterError("theta_end_rad must exceed theta_start_rad")

    def offset(self, theta: float):
        """``(h_c, dh_c/dtheta, d2h_c/dtheta2)`` at ``theta`` (4 each; zero past the end)."""
        span = float(self.theta_end_rad - self.theta_start_rad)
        sig = (float(theta) - self.theta_start_rad) / span
        if sig >= 1.0:
            z = np.zeros(4)
            return z, z, z
        a, m = self.offset_rad, self.slope_rad * span
        p0, p1 = 2 * sig**3 - 3 * sig**2 + 1, sig**3 - 2 * sig**2 + sig
        d0, d1 = 6 * sig**2 - 6 * sig, 3 * sig**2 - 4 * sig + 1
        dd0, dd1 = 12 * sig - 6, 6 * sig - 4
        return a * p0 + m * p1, (a * d0 + m * d1) / span, (a * dd0 + m * dd1) / span**2


@dataclass(frozen=True)
class VirtualConstraints:
    """``q_a = h_d(theta)``: Bézier virtual constraints of a gait.

    Attributes
    ----------
    alpha_rad : numpy.ndarray
        Bézier coefficients, 4 x (M + 1).
    theta_plus_rad, theta_minus_rad : float
        Phase at the start and at the end of the step.
    """

    alpha_rad: np.ndarray
    theta_plus_rad: float
    theta_minus_rad: float

    def __post_init__(self) -> None:
        alpha = np.array(self.alpha_rad, dtype=float)
        if alpha.ndim != 2 or alpha.shape[0] != 4 or alpha.shape[1] < 2:
            raise ParameterError(f"alpha_rad must be 4 x (M + 1); got {alpha.shape}")
        if not np.all(np.isfinite(alpha)):
            raise ParameterError("alpha_rad must be finite")
        if not float(self.theta_minus_rad) > float(self.theta_plus_rad):
            raise ParameterError("theta_minus_rad must exceed theta_plus_rad")
        alpha.flags.writeable = False
        object.__setattr__(self, "alpha_rad", alpha)

    @classmethod
    def of(cls, gait) -> VirtualConstraints:
        """Return the constraints of an :class:`twistwalk.hzd.design.HzdGait`."""
        return cls(gait.alpha_rad, gait.theta_plus_rad, gait.theta_minus_rad)

    @property
    def delta_theta_rad(self) -> float:
        """``theta_minus - theta_plus``."""
        return float(self.theta_minus_rad - self.theta_plus_rad)

    def surface(self, theta: float):
        """``(q, dq/dtheta, d2q/dtheta2)`` on the constraint surface at ``theta``."""
        s = (theta - self.theta_plus_rad) / self.delta_theta_rad
        return phase_functions(self.alpha_rad, self.theta_plus_rad, self.delta_theta_rad, s)

    def evaluate(self, q, v, correction: LandingCorrection | None = None) -> OutputState:
        """Return the outputs and their Jacobian at the stance state ``(q, v)``.

        With ``correction`` the outputs are taken from the deformed surface
        ``q_a = h_d(theta) + h_c(theta)`` (see :class:`LandingCorrection`).
        """
        q = np.asarray(q, dtype=float)
        v = np.asarray(v, dtype=float)
        theta, dtheta = float(THETA_ROW @ q), float(THETA_ROW @ v)
        qd, sg, sgp = self.surface(theta)
        qd, hd1, hd2 = qd[1:], sg[1:], sgp[1:]
        if correction is not None:
            c0, c1, c2 = correction.offset(theta)
            qd, hd1, hd2 = qd + c0, hd1 + c1, hd2 + c2
        H = _SELECT - np.outer(hd1, THETA_ROW)
        return OutputState(
            y_rad=q[1:] - qd,
            dy_rad_s=H @ v,
            H=H,
            curvature_rad_s2=hd2 * dtheta**2,
            theta_rad=theta,
            theta_dot_rad_s=dtheta,
            phase=(theta - self.theta_plus_rad) / self.delta_theta_rad,
        )


@dataclass(frozen=True)
class Decoupling:
    """``ddy = L_g u + L_f`` at one state, and the maps to torques and reactions.

    Attributes
    ----------
    L_g : numpy.ndarray
        4 x 4 decoupling matrix ``H M^-1 B``.
    L_f : numpy.ndarray
        Drift ``-H M^-1 h - h_d'' (c v)^2`` (4).
    torque_gain, torque_offset : numpy.ndarray
        ``u = torque_gain v + torque_offset`` (the pre-feedback).
    accel_gain, accel_offset : numpy.ndarray
        ``a = accel_gain v + accel_offset`` (stance accelerations).
    reaction_gain, reaction_offset : numpy.ndarray
        ``F = reaction_gain v + reaction_offset`` (ground reaction without push).
    """

    L_g: np.ndarray
    L_f: np.ndarray
    torque_gain: np.ndarray
    torque_offset: np.ndarray
    accel_gain: np.ndarray
    accel_offset: np.ndarray
    reaction_gain: np.ndarray
    reaction_offset: np.ndarray

    def torque(self, v) -> np.ndarray:
        """Return the pre-feedback torques (N m) giving ``ddy = v``."""
        return self.torque_gain @ np.asarray(v, dtype=float) + self.torque_offset


def decoupling(terms: StanceTerms, out: OutputState) -> Decoupling:
    """Build the decoupling pre-feedback at one state.

    Raises
    ------
    ModelError
        If the decoupling matrix is singular (the outputs lose relative degree two).
    """
    Minv_B = np.linalg.solve(terms.M, INPUT_MATRIX)
    Minv_h = np.linalg.solve(terms.M, terms.h)
    L_g = out.H @ Minv_B
    L_f = -out.H @ Minv_h - out.curvature_rad_s2
    try:
        T_gain = np.linalg.inv(L_g)
    except np.linalg.LinAlgError:
        raise ModelError(f"decoupling matrix singular at theta={out.theta_rad:.4f} rad") from None
    T_off = -T_gain @ L_f
    A_gain = Minv_B @ T_gain
    A_off = Minv_B @ T_off - Minv_h
    m = terms.mass_kg
    R_gain = m * terms.J_com @ A_gain
    R_off = m * (terms.J_com @ A_off + terms.dJv_com) + np.array([0.0, m * GRAVITY_M_S2])
    return Decoupling(L_g, L_f, T_gain, T_off, A_gain, A_off, R_gain, R_off)


def push_disturbance(terms: StanceTerms, out: OutputState, force_n) -> np.ndarray:
    """``w = H M^-1 J_hip^T F``: the hip force's share of ``ddy`` (rad/s^2)."""
    return out.H @ np.linalg.solve(terms.M, terms.J_hip.T @ np.asarray(force_n, dtype=float))
