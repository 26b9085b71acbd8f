"""The stance terms, the decoupling pre-feedback and the point-foot projection."""

import numpy as np
import pytest

from twistwalk.control.projection import ProjectionStatus
from twistwalk.errors import ParameterError
from twistwalk.hzd.control import RabbitControlSettings, push_bound, tune_rabbit
from twistwalk.hzd.feasible import PointFootLimits, feasible_set, project_outputs
from twistwalk.hzd.model import stance_reaction_pinocchio
from twistwalk.hzd.outputs import VirtualConstraints, decoupling, push_disturbance
from twistwalk.hzd.stance import StanceModel


@pytest.fixture(scope="module")
def stance(rabbit):
    return StanceModel(rabbit)


@pytest.fixture(scope="module")
def constraints(gait):
    return VirtualConstraints.of(gait)


def _state(constraints, gait, seed):
    """A state near the orbit at mid-step (positions and rates perturbed)."""
    rng = np.random.default_rng(seed)
    q, dq, _ = constraints.surface(0.5 * (gait.theta_plus_rad + gait.theta_minus_rad))
    v = dq * np.sqrt(gait.w_plus_rad2_s2)
    return q + 0.02 * rng.standard_normal(5), v + 0.2 * rng.standard_normal(5)


def test_stance_terms_and_reaction_match_pinocchio(rabbit, stance, constraints, gait):
    q, v = _state(constraints, gait, 1)
    t = stance.terms(q, v)
    M, h = rabbit.stance_dynamics_pinocchio(q, v)
    np.testing.assert_allclose(t.M, M, atol=1e-12)
    np.testing.assert_allclose(t.h, h, atol=1e-11)
    u = np.array([10.0, -20.0, 5.0, 3.0])
    a = t.acceleration(u)
    F_pin = stance_reaction_pinocchio(rabbit, q, v, a)
    np.testing.assert_allclose(t.reaction(a), F_pin, atol=1e-9)
    fwd = stance.forward(np.r_[q, v], u, np.zeros(2))
    np.testing.assert_allclose(fwd[5:10], a, atol=1e-10)
    np.testing.assert_allclose(fwd[10:12], F_pin, atol=1e-9)


def _ddy_numeric(constraints, q, v, a, eps=1e-6):
    """d/dt of dy along the motion with acceleration ``a``, by a central difference."""
    fwd = constraints.evaluate(q + eps * v + 0.5 * eps**2 * a, v + eps * a)
    bwd = constraints.evaluate(q - eps * v + 0.5 * eps**2 * a, v - eps * a)
    return (fwd.dy_rad_s - bwd.dy_rad_s) / (2 * eps)


def test_prefeedback_gives_the_commanded_output_acceleration(stance, constraints, gait):
    q, v = _state(constraints, gait, 2)
    terms, out = stance.terms(q, v), constraints.evaluate(q, v)
    dec = decoupling(terms, out)
    v_cmd = np.array([3.0, -7.0, 11.0, -2.5])
    a = terms.acceleration(dec.torque(v_cmd))
    np.testing.assert_allclose(_ddy_numeric(constraints, q, v, a), v_cmd, atol=1e-5)
    np.testing.assert_allclose(dec.accel_gain @ v_cmd + dec.accel_offset, a, atol=1e-10)
    # a hip push adds exactly w = H M^-1 J^T F
    F = np.array([50.0, 2.5])
    a_push = terms.acceleration(dec.torque(v_cmd), F)
    w = push_disturbance(terms, out, F)
    np.testing.assert_allclose(_ddy_numeric(constraints, q, v, a_push), v_cmd + w, atol=1e-5)
    assert np.max(np.abs(w)) > 1.0


def test_push_bound_and_gains(stance, constraints):
    per = push_bound(stance, constraints, (50.0, 2.5), samples=21)
    assert per.shape == (4,) and np.all(per > 0)
    tun = tune_rabbit(stance, constraints, 0.4, 0.05, certificate=False)
    assert tun.N == pytest.approx(np.max(tun.N_per_output))
    assert tun.N >= np.max(per) - 1e-9  # the finer grid only finds more
    assert tun.rules.satisfies_rules and tun.rules.mu1 > tun.N
    s = tun.settings()
    assert (s.mu1, s.mu2) == (tun.rules.mu1, tun.rules.mu2)


def test_settings_check_themselves():
    with pytest.raises(ParameterError, match="mu2"):
        RabbitControlSettings(mu1=2.0, mu2=1.0)
    with pytest.raises(ParameterError, match="law"):
        RabbitControlSettings(mu1=1.0, mu2=2.0, law="pid")
    with pytest.raises(ParameterError, match="weights"):
        PointFootLimits(weights=(1.0, 1.0, 0.0, 1.0))


def test_projection_keeps_the_point_foot_rows(stance, constraints, gait):
    q, v = _state(constraints, gait, 3)
    terms, out = stance.terms(q, v), constraints.evaluate(q, v)
    dec = decoupling(terms, out)
    lim = PointFootLimits(normal_force_min_n=30.0, friction_mu=0.6, torque_limit_n_m=150.0)
    fset = feasible_set(dec, lim)
    # a feasible command is returned unchanged
    inside = project_outputs(dec, lim, np.zeros(4))
    if np.all(fset.residual(np.zeros(4)) <= 0):
        assert inside.status == ProjectionStatus.UNCHANGED
    # a violent command must be cut: every row holds afterwards
    v_cmd = np.array([400.0, -400.0, 400.0, 400.0])
    assert np.max(fset.residual(v_cmd)) > 0
    proj = project_outputs(dec, lim, v_cmd)
    assert proj.status == ProjectionStatus.PROJECTED
    v_ok = proj.acceleration
    u = dec.torque(v_ok)
    # the rows checked on the true dynamics, not on the set's own maps
    F = stance.forward(np.r_[q, v], u, np.zeros(2))[10:12]
    tol = 1e-6
    assert F[1] >= lim.normal_force_min_n - tol
    assert abs(F[0]) <= lim.friction_mu * F[1] + tol
    assert np.max(np.abs(u)) <= lim.torque_limit_n_m + tol
    assert proj.active  # some row binds


def _orthogonal(a, b):
    """The part of ``a`` orthogonal to ``b``."""
    return a - (a @ b) / (b @ b) * b


@pytest.mark.parametrize("row", ["friction_forward", "friction_backward", "normal_force_min"])
def test_projection_acts_on_each_contact_row(stance, constraints, gait, row):
    q, v = _state(constraints, gait, 4)
    x = np.r_[q, v]
    dec = decoupling(stance.terms(q, v), constraints.evaluate(q, v))
    lim = PointFootLimits()
    Rg, (fx0, fz0) = dec.reaction_gain, dec.reaction_offset
    mu, fmin = lim.friction_mu, lim.normal_force_min_n
    # a command that breaks exactly this row by 20 N, the other force unchanged
    if row == "normal_force_min":
        d = _orthogonal(-Rg[1], Rg[0])
        v_cmd = (fz0 - fmin + 20.0) / (-Rg[1] @ d) * d
    else:
        sign = 1.0 if row == "friction_forward" else -1.0
        d = _orthogonal(sign * Rg[0], Rg[1])
        v_cmd = (mu * fz0 - sign * fx0 + 20.0) / (sign * Rg[0] @ d) * d
    F_cmd = stance.forward(x, dec.torque(v_cmd), np.zeros(2))[10:12]
    violated = {
        "normal_force_min": fmin - F_cmd[1],
        "friction_forward": F_cmd[0] - mu * F_cmd[1],
        "friction_backward": -F_cmd[0] - mu * F_cmd[1],
    }
    assert violated[row] == pytest.approx(20.0, abs=1e-6)
    proj = project_outputs(dec, lim, v_cmd)
    assert proj.status == ProjectionStatus.PROJECTED and row in proj.active
    F = stance.forward(x, dec.torque(proj.acceleration), np.zeros(2))[10:12]
    after = {
        "normal_force_min": fmin - F[1],
        "friction_forward": F[0] - mu * F[1],
        "friction_backward": -F[0] - mu * F[1],
    }
    assert after[row] == pytest.approx(0.0, abs=1e-6)  # binding, on the true dynamics
    assert all(val <= 1e-6 for val in after.values())
