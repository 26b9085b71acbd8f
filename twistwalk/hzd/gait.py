"""The HZD gait problem of RABBIT: Bézier virtual constraints, hybrid invariance, IPOPT.

Outputs ``y = q_a - h_d(s)`` with ``q_a = q_s[1:]`` (stance hip, stance knee, swing hip,
swing knee), the phase ``theta = c q_s`` (the stance leg's absolute angle, increasing over
the step) and ``s = (theta - theta_plus) / (theta_minus - theta_plus)``; ``h_d`` is a Bézier
polynomial of degree ``M`` (coefficients ``alpha``, 4 x (M + 1)).

On the zero dynamics surface ``q = q(theta)``, ``dq = sigma(theta) dtheta``, and the
unactuated row of ``M ddq + C dq + G = B u`` reads ``a ddtheta + b dtheta^2 + g = 0``, i.e.
with ``w = dtheta^2``::

    dw/dtheta = -2 (b w + g) / a       (linear in w)

The problem integrates ``w`` with RK4 on a fixed grid in ``theta`` (multiple shooting:
``w`` at the nodes is a decision variable), together with its sensitivity (for the
restricted Poincaré eigenvalue), the time and the torque-squared integral.

Hybrid invariance: the decision variables are ``alpha[:, 2:]`` and ``theta_minus``; the
pre-impact configuration is ``q_-`` (from ``alpha[:, M]`` and ``theta_minus``), its velocity
direction ``sigma(theta_minus)`` (from ``alpha[:, M-1:]``); the impact map then fixes
``alpha[:, 0] = q_a+`` and ``alpha[:, 1] = alpha[:, 0] + (Delta theta / M) dq_a+ / dtheta+``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from twistwalk.errors import InfeasibleGaitError, ParameterError
from twistwalk.hzd.bezier import bezier, bezier_derivative_coefficients
from twistwalk.hzd.impact import impact_casadi
from twistwalk.hzd.model import GRAVITY_M_S2, THETA_ROW, RabbitModel
from twistwalk.robots.declarations import RABBIT

#: Stance coordinates of the two knees (the knee bounds).
KNEE_ROWS = [RABBIT.stance_index(role, "knee") for role in ("stance", "swing")]


@dataclass(frozen=True)
class HzdProblem:
    """Parameters of the HZD gait problem.

    Attributes
    ----------
    speed_m_s : float
        Mean forward speed (step length over step duration).
    step_length_m : float
        Distance from the stance foot to the landing swing foot.
    degree : int
        Bézier degree M (>= 4).
    intervals : int
        RK4 intervals of the zero dynamics in theta.
    min_normal_force_ratio : float
        Lower bound on the stance normal force, as a fraction of ``m g``.
    friction_ratio_max : float
        Upper bound on ``|F_x / F_z|`` along the step and for the impact impulse.
    clearance_m : float
        Swing-foot height envelope ``clearance_m sin^2(pi s)`` (its value at mid-step).
    torque_limit_n_m : float
        Bound on every joint torque.
    joint_speed_limit_rad_s : float
        Bound on every joint speed at the nodes. The default, 11.8, keeps a margin below the
        URDF's 12 rad/s for the speed between nodes and the RK4 error of the fixed point.
    min_theta_dot_sq_rad2_s2 : float
        Lower bound on ``w = dtheta^2`` (the phase must keep advancing).
    max_poincare_eigenvalue : float
        Upper bound on the restricted Poincaré eigenvalue (stability margin).
    pitch_bounds_rad : tuple of float
        Bounds on the torso pitch along the step.
    knee_bounds_rad : tuple of float
        Bounds on both knees (positive = human-like flexion).
    foot_speed_margin_m_rad : float
        Lift-off ``dz/dtheta >= margin`` at s = 0 and landing ``dz/dtheta <= -margin`` at 1.
    max_iter : int
        IPOPT iteration limit.
    """

    speed_m_s: float = 0.5
    step_length_m: float = 0.4
    degree: int = 5
    intervals: int = 30
    min_normal_force_ratio: float = 0.2
    friction_ratio_max: float = 0.6
    clearance_m: float = 0.03
    torque_limit_n_m: float = 150.0
    joint_speed_limit_rad_s: float = 11.8
    min_theta_dot_sq_rad2_s2: float = 0.05
    max_poincare_eigenvalue: float = 0.9
    pitch_bounds_rad: tuple[float, float] = (-0.1, 0.4)
    knee_bounds_rad: tuple[float, float] = (0.02, 1.5)
    foot_speed_margin_m_rad: float = 0.05
    max_iter: int = 1000

    def __post_init__(self) -> None:
        positive = (
            "speed_m_s",
            "step_length_m",
            "friction_ratio_max",
            "torque_limit_n_m",
            "joint_speed_limit_rad_s",
            "min_theta_dot_sq_rad2_s2",
            "max_poincare_eigenvalue",
        )
        for name in positive:
            if not (np.isfinite(getattr(self, name)) and getattr(self, name) > 0):
                raise ParameterError(f"{name} must be a positive finite number")
        if int(self.degree) != self.degree or self.degree < 4:
            raise ParameterError(f"degree must be an integer >= 4, got {self.degree}")
        if int(self.intervals) != self.intervals or self.intervals < 8:
            raise ParameterError(f"intervals must be an integer >= 8, got {self.intervals}")
        if not 0 <= self.min_normal_force_ratio < 1:
            raise ParameterError("min_normal_force_ratio must be in [0, 1)")
        if self.clearance_m < 0 or self.foot_speed_margin_m_rad < 0:
            raise ParameterError("clearance_m and foot_speed_margin_m_rad must be >= 0")
        if self.step_length_m >= 1.2:
            raise ParameterError("step_length_m must be below 1.2 m (legs are 0.8 m)")
        for name in ("pitch_bounds_rad", "knee_bounds_rad"):
            lo, hi = getattr(self, name)
            if not lo < hi:
                raise ParameterError(f"{name} must be (low, high) with low < high")


@dataclass(frozen=True)
class HzdSolution:
    """Raw optimiser output (see :class:`twistwalk.hzd.design.HzdGait` for the checked gait).

    Attributes
    ----------
    alpha_rad : numpy.ndarray
        Bézier coefficients, 4 x (M + 1).
    theta_plus_rad, theta_minus_rad : float
        Phase at the start and end of the step.
    w_nodes_rad2_s2 : numpy.ndarray
        ``dtheta^2`` at the RK4 nodes.
    cost_n2_m_s : float
        ``(1 / L) int |u|^2 dt`` (N^2 m s).
    step_time_s : float
        Step duration from the RK4 quadrature.
    poincare_eigenvalue : float
        Restricted Poincaré eigenvalue from the RK4 sensitivity.
    status : str
        IPOPT return status.
    """

    alpha_rad: np.ndarray
    theta_plus_rad: float
    theta_minus_rad: float
    w_nodes_rad2_s2: np.ndarray
    cost_n2_m_s: float
    step_time_s: float
    poincare_eigenvalue: float
    status: str = field(default="")


def phase_functions(alpha, theta_plus, delta_theta, s):
    """Return the configuration on the surface and its first two theta derivatives.

    Parameters
    ----------
    alpha : numpy.ndarray or casadi matrix, 4 x (M + 1)
        Bézier coefficients.
    theta_plus, delta_theta : float or casadi scalar
        Start of the step and ``theta_minus - theta_plus``.
    s : float or casadi scalar
        Normalised phase.

    Returns
    -------
    q, dq_dtheta, d2q_dtheta2
        Stance coordinates (5) and derivatives (numpy vectors or CasADi columns).
    """
    d1 = bezier_derivative_coefficients(alpha)
    d2 = bezier_derivative_coefficients(d1)
    qa, qa1, qa2 = bezier(alpha, s), bezier(d1, s) / delta_theta, bezier(d2, s) / delta_theta**2
    theta = theta_plus + delta_theta * s
    cat = np.concatenate if isinstance(alpha, np.ndarray) else ca.vertcat

    def full(head, v):
        return cat([np.atleast_1d(head), v]) if cat is np.concatenate else cat(head, v)

    q = full(theta - qa[0] - qa[1] / 2, qa)
    dq = full(1 - qa1[0] - qa1[1] / 2, qa1)
    ddq = full(-qa2[0] - qa2[1] / 2, qa2)
    return q, dq, ddq


def zero_dynamics_node(model: RabbitModel) -> ca.Function:
    """``(q, sigma, sigma') -> (a, b, g, U1, U2, U0, K1, K2, p_swing, dp_swing)``.

    ``a ddtheta + b w + g = 0``; torques ``u = U1 ddtheta + U2 w + U0``; CoM acceleration
    ``K1 ddtheta + K2 w``; swing foot position and its theta derivative.
    """
    q, sg, sgp = ca.SX.sym("q", 5), ca.SX.sym("sigma", 5), ca.SX.sym("sigma_p", 5)
    M, Cv, G, psw, Jsw, _com, Jcom, _ = model.stance(q, sg)
    Ms, Msp = M @ sg, M @ sgp
    K2 = Jcom @ sgp + ca.jacobian(Jcom @ sg, q) @ sg
    outs = [
        Ms[0],
        Msp[0] + Cv[0],
        G[0],
        Ms[1:],
        (Msp + Cv)[1:],
        G[1:],
        Jcom @ sg,
        K2,
        psw,
        Jsw @ sg,
    ]
    return ca.Function("zd_node", [q, sg, sgp], outs)


class _Terms:
    """CasADi expressions of the zero dynamics at a phase (helper of :func:`solve_hzd`)."""

    def __init__(self, node, mass, alpha, th_plus, dth):
        self.node, self.mass, self.alpha, self.th_plus, self.dth = node, mass, alpha, th_plus, dth

    def at(self, s, w):
        q, sg, sgp = phase_functions(self.alpha, self.th_plus, self.dth, s)
        a, b, g, U1, U2, U0, K1, K2, psw, dpsw = self.node(q, sg, sgp)
        thdd = -(b * w + g) / a
        u = U1 * thdd + U2 * w + U0
        force = self.mass * (K1 * thdd + K2 * w) + ca.vertcat(0, self.mass * GRAVITY_M_S2)
        return {
            "q": q,
            "sigma": sg,
            "a": a,
            "b": b,
            "g": g,
            "u": u,
            "F": force,
            "p_sw": psw,
            "dp_sw": dpsw,
        }

    def rhs(self, s, y):
        """d/dtheta of (w, sensitivity, time, torque-squared integral)."""
        t = self.at(s, y[0])
        rt = 1 / ca.sqrt(ca.fmax(y[0], 1e-6))
        return ca.vertcat(
            -2 * (t["b"] * y[0] + t["g"]) / t["a"],
            -2 * t["b"] / t["a"] * y[1],
            rt,
            ca.sumsqr(t["u"]) * rt,
        )

    def rk4(self, s, h_s, y):
        h = h_s * self.dth
        k1 = self.rhs(s, y)
        k2 = self.rhs(s + h_s / 2, y + h / 2 * k1)
        k3 = self.rhs(s + h_s / 2, y + h / 2 * k2)
        k4 = self.rhs(s + h_s, y + h * k3)
        return y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def hybrid_alpha(model, impact, alpha_free, theta_minus, degree):
    """Complete the Bézier coefficients by hybrid invariance (CasADi MX or SX).

    Returns
    -------
    alpha, theta_plus, delta_theta, impact_outputs, delta_ratio
        Full coefficients, phase range, the impact outputs at unit ``dtheta-`` and
        ``dtheta+ / dtheta-``.
    """
    c = ca.DM(THETA_ROW).T
    a_m, a_m1 = alpha_free[:, -1], alpha_free[:, -2]
    q_minus = ca.vertcat(theta_minus - a_m[0] - a_m[1] / 2, a_m)
    q_plus = ca.vertcat(q_minus[0], a_m[2], a_m[3], a_m[0], a_m[1])
    theta_plus = c @ q_plus
    dth = theta_minus - theta_plus
    qa_d = degree * (a_m - a_m1) / dth
    sigma_minus = ca.vertcat(1 - qa_d[0] - qa_d[1] / 2, qa_d)
    imp = impact(q_minus, sigma_minus)
    delta = c @ imp[1]
    a0 = imp[0][1:]
    a1 = a0 + dth / degree * imp[1][1:] / delta
    return ca.horzcat(a0, a1, alpha_free), theta_plus, dth, imp, delta


def initial_alpha(problem: HzdProblem, segment_m: float) -> tuple[np.ndarray, float]:
    """Return a symmetric guess: constant lean and stance knee, swing knee bent mid-step."""
    knee, pitch = 0.25, 0.1
    leg = 2 * segment_m * np.cos(knee / 2)
    th0 = float(np.arcsin(problem.step_length_m / (2 * leg)))
    s = np.linspace(0, 1, problem.degree + 1)
    theta = -th0 + 2 * th0 * s
    phi_sw = -theta
    knee_sw = knee + 0.9 * np.sin(np.pi * s)
    alpha = np.vstack(
        [
            theta - pitch - knee / 2,
            np.full_like(s, knee),
            phi_sw - pitch - knee_sw / 2,
            knee_sw,
        ]
    )
    return alpha, th0


class _Nlp:
    """Accumulates constraints ``lb <= g <= ub`` with group names (for error messages)."""

    def __init__(self) -> None:
        self.g, self.lb, self.ub, self.names = [], [], [], []

    def add(self, name, expr, lb, ub):
        expr = ca.vec(expr)
        n = expr.shape[0]
        self.g.append(expr)
        self.lb += [lb] * n
        self.ub += [ub] * n
        self.names += [name] * n


def _step_constraints(nlp, problem, terms, w_nodes, mass):
    """Constraints at the RK4 nodes; returns the final RK4 state (w, v, t, E)."""
    n = problem.intervals
    h = 1.0 / n
    y = ca.vertcat(w_nodes[0], 1, 0, 0)
    mg = mass * GRAVITY_M_S2
    umax = problem.torque_limit_n_m
    for k in range(n + 1):
        s = k * h
        t = terms.at(s, w_nodes[k])
        fx, fz = t["F"][0], t["F"][1]
        nlp.add("normal force", fz - problem.min_normal_force_ratio * mg, 0, ca.inf)
        mu = problem.friction_ratio_max
        nlp.add("friction", ca.vertcat(mu * fz - fx, mu * fz + fx), 0, ca.inf)
        nlp.add("torque", t["u"], -umax, umax)
        vmax = problem.joint_speed_limit_rad_s
        nlp.add("joint speed", t["sigma"][1:] ** 2 * w_nodes[k] - vmax**2, -ca.inf, 0)
        nlp.add("torso pitch", _torso_pitch(t["q"]), *problem.pitch_bounds_rad)
        nlp.add("knees", t["q"][KNEE_ROWS], *problem.knee_bounds_rad)
        if 0 < k < n:
            env = problem.clearance_m * np.sin(np.pi * s) ** 2
            nlp.add("swing clearance", t["p_sw"][1] - env, 0, ca.inf)
        if k < n:
            y = terms.rk4(s, h, ca.vertcat(w_nodes[k], y[1:]))
            nlp.add("zero dynamics (RK4)", y[0] - w_nodes[k + 1], 0, 0)
    return y


def _torso_pitch(q):
    """Return the torso's pitch: the sum of the description's ``root_pitch_sum`` coordinates."""
    rows = RABBIT.root_pitch_indices
    pitch = q[rows[0]]
    for i in rows[1:]:
        pitch = pitch + q[i]
    return pitch


def _boundary_constraints(nlp, problem, terms, w, imp, delta, dth, y_end):
    """Impact surface, landing and lift-off, impulse cone, periodicity, speed and stability."""
    end, start = terms.at(1.0, w[-1]), terms.at(0.0, w[0])
    L, mu = problem.step_length_m, problem.friction_ratio_max
    nlp.add("impact surface: swing foot on the ground", end["p_sw"][1], 0, 0)
    nlp.add("step length", end["p_sw"][0] - L, 0, 0)
    nlp.add(
        "landing: swing foot descends", end["dp_sw"][1], -ca.inf, -problem.foot_speed_margin_m_rad
    )
    nlp.add(
        "lift-off: old stance foot rises",
        start["dp_sw"][1],
        problem.foot_speed_margin_m_rad,
        ca.inf,
    )
    Fi = imp[2]
    nlp.add("impact impulse: no rebound", Fi[1], 1e-3, ca.inf)
    nlp.add(
        "impact impulse: no slip", ca.vertcat(mu * Fi[1] - Fi[0], mu * Fi[1] + Fi[0]), 0, ca.inf
    )
    nlp.add("phase advances through impact", delta, 0.1, ca.inf)
    nlp.add("periodic orbit", w[0] - delta**2 * w[-1], 0, 0)
    nlp.add("speed", y_end[2] * problem.speed_m_s - L, 0, 0)
    nlp.add(
        "Poincaré eigenvalue",
        delta**2 * y_end[1],
        -problem.max_poincare_eigenvalue,
        problem.max_poincare_eigenvalue,
    )
    nlp.add("phase range", dth, 0.1, ca.inf)


def initial_vector(problem: HzdProblem, initial=None, segment_m: float = 0.4) -> np.ndarray:
    """Return IPOPT's start: the symmetric guess, or ``initial`` checked against the problem.

    ``initial`` is ``(alpha_free, theta_minus, w_nodes)``: ``alpha[:, 2:]`` (4 x (M - 1)),
    the phase at impact and ``dtheta^2`` at the ``intervals + 1`` nodes (e.g. a
    neighbouring gait's, for a continuation).
    """
    n, M = problem.intervals, problem.degree
    if initial is None:
        a_guess, th0 = initial_alpha(problem, segment_m)
        w0 = (problem.speed_m_s / (2 * segment_m)) ** 2
        return np.concatenate([a_guess[:, 2:].ravel(order="F"), [th0], np.full(n + 1, w0)])
    alpha_free, theta_minus, w_nodes = initial
    alpha_free, w_nodes = np.asarray(alpha_free, dtype=float), np.asarray(w_nodes, dtype=float)
    if alpha_free.shape != (4, M - 1) or w_nodes.shape != (n + 1,):
        raise ParameterError(
            f"initial guess: alpha_free {alpha_free.shape} and w_nodes {w_nodes.shape} must be "
            f"(4, {M - 1}) and ({n + 1},) for degree {M} and {n} intervals"
        )
    x0 = np.concatenate([alpha_free.ravel(order="F"), [float(theta_minus)], w_nodes])
    if not np.all(np.isfinite(x0)):
        raise ParameterError("initial guess: every value must be finite")
    return x0


def _run_ipopt(problem, model, nlp, x, cost, print_level, initial=None):
    """Solve from the initial guess; raise InfeasibleGaitError on failure."""
    n = problem.intervals
    x0 = initial_vector(problem, initial, model.segment_m)
    lbx = np.full(x.shape[0], -np.inf)
    lbx[-(n + 1) :] = problem.min_theta_dot_sq_rad2_s2
    opts = {
        "ipopt.print_level": print_level,
        "ipopt.sb": "yes",  # no banner: stdout stays the command's (--json)
        "print_time": False,
        "ipopt.max_iter": problem.max_iter,
        "ipopt.tol": 1e-10,
        "ipopt.constr_viol_tol": 1e-10,
    }
    solver = ca.nlpsol("hzd", "ipopt", {"x": x, "f": cost, "g": ca.vertcat(*nlp.g)}, opts)
    sol = solver(x0=x0, lbx=lbx, ubx=np.inf, lbg=nlp.lb, ubg=nlp.ub)
    status = solver.stats()["return_status"]
    if not solver.stats()["success"]:
        g = np.asarray(sol["g"]).ravel()
        viol = np.maximum(np.asarray(nlp.lb) - g, g - np.asarray(nlp.ub))
        worst = nlp.names[int(np.argmax(viol))]
        raise InfeasibleGaitError(
            f"HZD gait: IPOPT {status}; worst constraint: {worst} (violation {viol.max():.3g})",
            status=status,
            violated=worst,
        )
    return sol, status


def solve_hzd(
    problem: HzdProblem, model: RabbitModel | None = None, print_level: int = 0, initial=None
) -> HzdSolution:
    """Design a periodic HZD walking gait with IPOPT.

    Parameters
    ----------
    problem : HzdProblem
        Targets and bounds.
    model : RabbitModel, optional
        The robot (default: ``urdf/rabbit.urdf``).
    print_level : int
        IPOPT verbosity (0 silent).
    initial : tuple, optional
        IPOPT's start ``(alpha_free, theta_minus, w_nodes)`` (:func:`initial_vector`);
        default: the symmetric hand-made guess.

    Returns
    -------
    HzdSolution
        The coefficients and phase range, the zero-dynamics nodes, cost and eigenvalue.

    Raises
    ------
    InfeasibleGaitError
        If IPOPT does not converge; ``violated`` names the worst constraint group.
    """
    model = RabbitModel() if model is None else model
    M, n = problem.degree, problem.intervals
    node, impact = zero_dynamics_node(model), impact_casadi(model)
    af = ca.MX.sym("alpha_free", 4, M - 1)
    th_m = ca.MX.sym("theta_minus")
    w = ca.MX.sym("w", n + 1)
    alpha, th_p, dth, imp, delta = hybrid_alpha(model, impact, af, th_m, M)
    terms = _Terms(node, model.mass_kg, alpha, th_p, dth)
    nlp = _Nlp()
    y_end = _step_constraints(nlp, problem, terms, w, model.mass_kg)
    _boundary_constraints(nlp, problem, terms, w, imp, delta, dth, y_end)
    L = problem.step_length_m
    x = ca.vertcat(ca.vec(af), th_m, w)
    cost = y_end[3] / L
    sol, status = _run_ipopt(problem, model, nlp, x, cost, print_level, initial)
    post = ca.Function("post", [x], [alpha, th_p, th_m, y_end, delta])
    a_v, thp, thm, ye, dl = (np.asarray(v) for v in post(sol["x"]))
    ye, thp, thm, dl = ye.ravel(), thp.item(), thm.item(), dl.item()
    return HzdSolution(
        alpha_rad=a_v,
        theta_plus_rad=thp,
        theta_minus_rad=thm,
        w_nodes_rad2_s2=np.asarray(sol["x"]).ravel()[-(n + 1) :],
        cost_n2_m_s=float(sol["f"]),
        step_time_s=float(ye[2]),
        poincare_eigenvalue=float(dl**2 * ye[1]),
        status=status,
    )
