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

import weakref
from dataclasses import dataclass

import casadi as ca
import numpy as np

from twistwalk.errors import ModelError, ParameterError
from twistwalk.hzd.gait import phase_functions
from twistwalk.hzd.model import GRAVITY_M_S2, INPUT_MATRIX, THETA_ROW
from twistwalk.hzd.stance import StanceModel, StanceTerms, _Buffered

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


#: Layout of :func:`output_terms_function`'s flat output: (name, size), in order. ``G`` and
#: ``h`` are the point-foot rows of :func:`twistwalk.hzd.feasible.feasible_set`.
OUTPUT_TERMS_LAYOUT = (
    ("y", 4), ("dy", 4), ("theta", 1), ("theta_dot", 1), ("phase", 1),
    ("torque_gain", 16), ("torque_offset", 4), ("reaction_gain", 8), ("reaction_offset", 2),
    ("G", 44), ("h", 11),
    ("v_implicit", 4), ("torque_implicit", 4), ("reaction_implicit", 2), ("violation_implicit", 1),
    ("sum", 1),
)  # fmt: skip


def _layout_slices() -> dict[str, slice]:
    out, k = {}, 0
    for name, n in OUTPUT_TERMS_LAYOUT:
        out[name] = slice(k, k + n)
        k += n
    return out


#: Where each term lies in the flat output.
OUTPUT_TERMS_SLICES: dict[str, slice] = _layout_slices()

_COMPILED: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def output_terms_function(stance: StanceModel, degree: int) -> ca.Function:
    """Return one CasADi function of everything the controller needs at a sample.

    ``(q, v, c, p) -> flat`` (:data:`OUTPUT_TERMS_LAYOUT`, matrices column-major): the
    outputs (:meth:`VirtualConstraints.evaluate`), the pre-feedback's affine maps
    (:func:`decoupling`), the point-foot rows (:func:`twistwalk.hzd.feasible.feasible_set`),
    the implicit twisting law's command (:func:`implicit_law_symbolic`) with its torques,
    its predicted reaction and its largest row violation ``max(G v - h)``, and the sum of
    all (non-finite when anything is). ``c = (h_c, h_c', h_c'')`` (12) is the landing
    correction at theta (zeros: none) and ``p = (alpha (4 (degree + 1), column-major),
    theta+, theta- - theta+, mu, f_min, u_max, mu1, mu2, h, c_h)``. The formulas are the
    numpy functions'; the solves differ from numpy's in rounding only.
    """
    nalpha = 4 * (int(degree) + 1)
    q, v, c = ca.SX.sym("q", 5), ca.SX.sym("v", 5), ca.SX.sym("c", 12)
    p = ca.SX.sym("p", nalpha + 9)
    alpha = ca.reshape(p[:nalpha], 4, int(degree) + 1)
    th_plus, d_th, mu, fmin, umax, mu1, mu2, h_s, c_h = (p[nalpha + i] for i in range(9))
    row = ca.DM(THETA_ROW).T
    theta, dtheta = row @ q, row @ v
    phase = (theta - th_plus) / d_th
    qd, sg, sgp = phase_functions(alpha, th_plus, d_th, phase)
    qd, hd1, hd2 = qd[1:] + c[0:4], sg[1:] + c[4:8], sgp[1:] + c[8:12]
    H = ca.DM(_SELECT) - hd1 @ row
    M, h, _, _, J_com, dJv_com, _, _, _ = stance.function(q, v)
    sol = ca.solve(M, ca.horzcat(ca.DM(INPUT_MATRIX), h))
    Minv_B, Minv_h = sol[:, :4], sol[:, 4]
    L_g = H @ Minv_B
    L_f = -H @ Minv_h - hd2 * dtheta**2
    T_gain = ca.solve(L_g, ca.DM.eye(4))
    T_off = -T_gain @ L_f
    m = stance.mass_kg
    R_gain = m * J_com @ (Minv_B @ T_gain)
    R_off = m * (J_com @ (Minv_B @ T_off - Minv_h) + dJv_com) + ca.DM([0.0, m * GRAVITY_M_S2])
    G = ca.vertcat(
        -R_gain[1, :], R_gain[0, :] - mu * R_gain[1, :], -R_gain[0, :] - mu * R_gain[1, :],
        T_gain, -T_gain,
    )  # fmt: skip
    h_rows = ca.vertcat(
        R_off[1] - fmin, -(R_off[0] - mu * R_off[1]), R_off[0] + mu * R_off[1],
        umax - T_off, umax + T_off,
    )  # fmt: skip
    y, dy = q[1:] - qd, H @ v
    v_law = implicit_law_symbolic(y, dy, mu1, mu2, h_s, c_h)
    parts = [y, dy, theta, dtheta, phase, T_gain, T_off, R_gain, R_off, G, h_rows]
    parts += [v_law, T_gain @ v_law + T_off, R_gain @ v_law + R_off, ca.mmax(G @ v_law - h_rows)]
    flat = ca.vertcat(*[ca.vec(ca.densify(x)) for x in parts])
    flat = ca.vertcat(flat, ca.sum1(flat))
    return ca.Function(f"rabbit_output_terms_{int(degree)}", [q, v, c, p], [flat])


def implicit_law_symbolic(e1, e2, mu1, mu2, h, c):
    """Return the implicit twisting law's ``u`` (CasADi), elementwise.

    :func:`twistwalk.control.twisting.implicit_twisting_step`'s enumeration
    (``_resolvent_zero``) written with ``if_else``, operation for operation: ``c`` is
    ``h^2`` (semi-implicit) or ``h^2 / 2`` (zoh). ``tests/hzd/test_fast.py`` checks it bit
    for bit against :func:`twistwalk.control.twisting.implicit_twisting_law`, ties included.
    """
    p1 = -(e1 + h * e2) / c
    p2 = -e2 / h
    lo, hi = ca.fmin(p1, p2), ca.fmax(p1, p2)
    s = mu1 + mu2
    c_mid = ca.if_else(p1 <= p2, mu2 - mu1, mu1 - mu2)
    left = s < lo
    at_lo = ca.logic_and(ca.logic_not(left), lo + ca.if_else(p1 == p2, s, c_mid) >= 0.0)
    rest = ca.logic_not(ca.logic_or(left, at_lo))
    mid = ca.logic_and(rest, -c_mid < hi)
    at_hi = ca.logic_and(ca.logic_and(rest, ca.logic_not(mid)), hi + s >= 0.0)
    u = ca.if_else(at_hi, hi, -s)
    u = ca.if_else(mid, -c_mid, u)
    u = ca.if_else(at_lo, lo, u)
    return ca.if_else(left, s, u)


class CompiledOutputs:
    """The compiled :func:`output_terms_function` of a gait's constraints and point-foot rows.

    The function is JIT-compiled once per stance model and Bézier degree (any gait of that
    degree reuses it); the gait and the limits are its parameters, set here once.

    Parameters
    ----------
    stance : StanceModel
        The robot (its ``jit`` flag decides the compilation).
    constraints : VirtualConstraints
        The outputs.
    limits : tuple of float
        ``(mu, f_min, u_max)`` of the point-foot rows (any values without a projection).
    law : tuple of float
        ``(mu1, mu2, h, c)`` of the implicit twisting law (see :func:`implicit_law_symbolic`).
    """

    def __init__(self, stance: StanceModel, constraints: VirtualConstraints, limits, law) -> None:
        degree = constraints.alpha_rad.shape[1] - 1
        per_stance = _COMPILED.setdefault(stance, {})
        if degree not in per_stance:
            per_stance[degree] = _Buffered(output_terms_function(stance, degree), stance._jit)
        self._fn = per_stance[degree]
        self._params = np.concatenate(
            [
                constraints.alpha_rad.reshape(-1, order="F"),
                [constraints.theta_plus_rad, constraints.delta_theta_rad],
                np.asarray(limits, dtype=float),
                np.asarray(law, dtype=float),
            ]
        )

    def __call__(self, q, v, correction) -> np.ndarray:
        """Return the flat terms at ``(q, v)`` with the correction terms ``c`` (12)."""
        return self._fn(q, v, correction, self._params)
