"""The MuJoCo landing: the update of the virtual constraints and what it buys (issue #22)."""

import numpy as np
import pytest

from twistwalk.errors import ParameterError
from twistwalk.hzd.outputs import LandingCorrection, VirtualConstraints
from twistwalk.hzd.scenario import RabbitScenario, build_closed_loop, orbit_post_impact_state


def test_landing_correction_is_a_c1_cubic_from_the_measured_error_to_zero():
    a, m = np.array([0.03, -0.02, 0.01, 0.0]), np.array([0.1, 0.2, -0.3, 0.05])
    hc = LandingCorrection(a, m, -0.2, 0.0)
    c0, c1, c2 = hc.offset(-0.2)
    np.testing.assert_allclose(c0, a)
    np.testing.assert_allclose(c1, m)
    e = 1e-6
    for th in (-0.15, -0.05):  # derivatives against central differences
        lo, mid, hi = hc.offset(th - e), hc.offset(th), hc.offset(th + e)
        np.testing.assert_allclose(mid[1], (hi[0] - lo[0]) / (2 * e), atol=1e-7)
        np.testing.assert_allclose(mid[2], (hi[1] - lo[1]) / (2 * e), atol=1e-5)
    for th in (0.0, 0.3):
        assert np.all(hc.offset(th)[0] == 0) and np.all(hc.offset(th)[1] == 0)
    with pytest.raises(ParameterError, match="theta_end"):
        LandingCorrection(a, m, 0.0, 0.0)


def test_update_at_landing_zeroes_the_outputs_and_returns_to_the_design(gait):
    engine, *_ = build_closed_loop(gait, RabbitScenario(poincare_steps=()))
    ctl, vc = engine.controller, VirtualConstraints.of(gait)
    x = orbit_post_impact_state(gait)
    q, v = x[:5].copy(), x[5:].copy()
    q[1:] += [0.02, -0.03, 0.01, 0.015]
    v[1:] += [0.3, -0.2, 0.1, 0.0]
    try:
        assert np.abs(ctl.control(q, v).y_rad).max() > 0.01
        hc = ctl.update_at_landing(q, v, 0.3)
        c = ctl.control(q, v)
        assert np.abs(c.y_rad).max() < 1e-12 and np.abs(c.dy_rad_s).max() < 1e-12
        np.testing.assert_allclose(c.y_rad + c.correction_rad, vc.evaluate(q, v).y_rad)
        np.testing.assert_allclose(c.v_commanded, 0.0, atol=1e-12)  # the law sees no error
        assert hc.theta_end_rad == pytest.approx(hc.theta_start_rad + 0.3 * vc.delta_theta_rad)
        q2 = q.copy()
        q2[0] += hc.theta_end_rad - hc.theta_start_rad + 0.01  # past the blend: the design
        np.testing.assert_allclose(ctl.control(q2, v).y_rad, vc.evaluate(q2, v).y_rad)
        with pytest.raises(ParameterError, match="blend_phase"):
            ctl.update_at_landing(q, v, 0.0)
    finally:
        ctl.clear_correction()


def test_mujoco_landing_stays_inside_the_point_foot_set(gait):
    """The soft landing leaves |y| ~ 0.035 rad (the knees move while the contact resolves).

    Fed to the twisting law as an error, it made the law ask its full authority: the
    projection cut it on 20 % of the second step's samples, torques reached 150 N m and
    the measured friction ratio MuJoCo's 0.7 (the slip of the 30-interval gait). With the
    update at the landing the stance foot stays inside the design's cone.
    """
    pytest.importorskip("mujoco")
    from twistwalk.hzd.mujoco_engine import run_mujoco

    engine, *_ = build_closed_loop(gait, RabbitScenario(poincare_steps=()))
    walk = run_mujoco(engine, orbit_post_impact_state(gait), 2)
    assert not walk.fell, walk.fall_reason
    s = walk.steps[1]
    # the contact has resolved the landing, its rebound included (at 15-17 ms after the
    # touchdown MuJoCo's normal force dips to ~45 N and the ratio touches its 0.7)
    after = (s.t_s - s.start_s) > 0.02
    F = s.reaction_n[after]
    assert np.abs(s.y_rad).max() > 0.02  # the landing error is there (designed surface)
    assert F[:, 1].min() > 30.0
    assert np.abs(F[:, 0] / F[:, 1]).max() <= 0.6
    # the touchdown sample (the new stance foot still sliding at ~1.8 m/s, unloaded: the
    # pinned model's pre-feedback is not the truth there) asks 103 N m for 1 ms, inside
    # the 150 N m limit; every later sample stays below 100 N m
    assert np.abs(s.torque_n_m[0]).max() <= 150.0
    assert np.abs(s.torque_n_m[1:]).max() < 100.0
    assert np.mean(s.projection_status != 0) < 0.01


def test_a_stiff_landing_is_not_a_slip_of_the_leaving_foot(gait):
    """At the touchdown sample the impulse moves the old stance foot as it becomes the swing
    foot; with a 2 ms contact that was reported as 'stance foot slips' at the switch."""
    pytest.importorskip("mujoco")
    from twistwalk.hzd.mjcf import RabbitMujocoOptions
    from twistwalk.hzd.mujoco_engine import run_mujoco

    engine, *_ = build_closed_loop(gait, RabbitScenario(poincare_steps=()))
    opts = RabbitMujocoOptions(timeconst_s=0.002)
    walk = run_mujoco(engine, orbit_post_impact_state(gait), 2, None, opts)
    assert not walk.fell, walk.fall_reason
    assert walk.completed_steps == 2
