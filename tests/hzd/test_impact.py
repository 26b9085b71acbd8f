import numpy as np
import pytest

from twistwalk.hzd.impact import impact_casadi, impact_pinocchio
from twistwalk.hzd.model import RELABEL

RNG = np.random.default_rng(7)
CASES = [(RNG.uniform(-0.6, 0.6, 5), RNG.uniform(-2.0, 2.0, 5)) for _ in range(5)]


@pytest.mark.parametrize("q, v", CASES)
def test_angular_momentum_about_the_impact_point_is_conserved(rabbit, q, v):
    imp = impact_pinocchio(rabbit, q, v)
    p = imp.new_stance_point_m
    before = rabbit.angular_momentum_pinocchio(imp.q_floating, imp.v_floating_minus, p)
    after = rabbit.angular_momentum_pinocchio(imp.q_floating, imp.v_floating_plus, p)
    assert after == pytest.approx(before, abs=1e-10)
    # ...but not about the old stance foot: the test discriminates
    old_b = rabbit.angular_momentum_pinocchio(imp.q_floating, imp.v_floating_minus, (0, 0))
    old_a = rabbit.angular_momentum_pinocchio(imp.q_floating, imp.v_floating_plus, (0, 0))
    assert abs(old_a - old_b) > 1e-3


@pytest.mark.parametrize("q, v", CASES)
def test_impact_sticks_dissipates_and_relabels(rabbit, q, v):
    imp = impact_pinocchio(rabbit, q, v)
    _, _, _, _, _, J_right, _, _ = (
        np.array(x) for x in rabbit.floating(imp.q_floating, imp.v_floating_plus)
    )
    np.testing.assert_allclose(J_right @ imp.v_floating_plus, 0.0, atol=1e-12)
    M = np.array(rabbit.floating(imp.q_floating, imp.v_floating_plus)[0])
    ke = [0.5 * x @ M @ x for x in (imp.v_floating_minus, imp.v_floating_plus)]
    assert ke[1] < ke[0]
    np.testing.assert_array_equal(imp.q_plus, RELABEL @ q)
    np.testing.assert_allclose(imp.v_plus, RELABEL @ imp.v_floating_plus[2:], atol=0)
    # the relabelled state's (new) stance foot is the impact point, at rest
    q_e, v_e, _ = rabbit.stance_to_floating(imp.q_plus, imp.v_plus)
    np.testing.assert_allclose(imp.new_stance_point_m - imp.q_floating[:2], -q_e[:2], atol=1e-12)


@pytest.mark.parametrize("q, v", CASES)
def test_casadi_impact_matches_pinocchio(rabbit, q, v):
    f = impact_casadi(rabbit)
    qp, vp, F, v_old = (np.array(x).ravel() for x in f(q, v))
    imp = impact_pinocchio(rabbit, q, v)
    np.testing.assert_allclose(qp, imp.q_plus, atol=1e-12)
    np.testing.assert_allclose(vp, imp.v_plus, atol=1e-10)
    np.testing.assert_allclose(F, imp.impulse_n_s, atol=1e-9)
    np.testing.assert_allclose(v_old, imp.old_stance_foot_velocity_m_s, atol=1e-10)
