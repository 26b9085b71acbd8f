import numpy as np
import pytest

from tests.hzd.conftest import TEST_PROBLEM
from twistwalk.errors import InfeasibleGaitError, ParameterError, ReferenceFileError
from twistwalk.hzd.design import HzdGait
from twistwalk.hzd.gait import HzdProblem, solve_hzd
from twistwalk.hzd.model import GRAVITY_M_S2, THETA_ROW
from twistwalk.hzd.verify import RestrictedDynamics

TOL = 1e-9


def test_independent_integration_is_periodic(gait):
    assert gait.periodicity_error < 1e-8
    assert gait.max_output_error_rad < 1e-8
    # the design's own fixed point differs only by its RK4 discretisation
    assert gait.periodicity_error_design < 1e-4


def test_restricted_poincare_map_is_stable(gait):
    assert abs(gait.poincare_eigenvalue) < 1
    assert gait.poincare_eigenvalue == pytest.approx(gait.poincare_eigenvalue_design, abs=1e-3)


def test_eigenvalue_predicts_the_convergence_of_perturbed_steps(rabbit, gait):
    rd = RestrictedDynamics(rabbit, gait.alpha_rad, gait.theta_plus_rad, gait.theta_minus_rad)
    w_star, w = gait.w_plus_rad2_s2, 1.05 * gait.w_plus_rad2_s2
    errors = []
    for _ in range(3):
        rec = rd.step(rd.post_impact_state(w), rtol=1e-11, atol=1e-11)
        w = float((THETA_ROW @ rec.impact.v_plus) ** 2)
        errors.append(w - w_star)
    ratios = np.array(errors[1:]) / np.array(errors[:-1])
    np.testing.assert_allclose(ratios, gait.poincare_eigenvalue, atol=1e-5)


def test_targets_are_met(gait):
    assert gait.step_length_m == pytest.approx(TEST_PROBLEM.step_length_m, abs=1e-9)
    # speed: the design's step time is an RK4 quadrature, the verified one is exact
    assert gait.speed_m_s == pytest.approx(TEST_PROBLEM.speed_m_s, rel=1e-4)


def test_constraints_hold_on_the_fine_resampling(gait, rabbit):
    p = TEST_PROBLEM
    assert gait.friction_ratio_step <= p.friction_ratio_max + TOL
    assert gait.friction_ratio_impact <= p.friction_ratio_max + TOL
    assert gait.normal_force_min_n >= p.min_normal_force_ratio * rabbit.mass_kg * GRAVITY_M_S2
    assert gait.torque_max_n_m <= p.torque_limit_n_m
    assert gait.clearance_mid_m >= p.clearance_m - TOL
    assert gait.swing_foot_min_interior_m > 0
    assert gait.impulse_normal_n_s > 0  # no rebound
    assert gait.lift_off_speed_m_s > 0  # the old stance foot leaves the ground
    assert np.all(np.diff(gait.orbit_theta_rad) > 0)  # the phase is monotone
    assert gait.theta_plus_rad < 0 < gait.theta_minus_rad
    assert gait.knee_min_rad > 0  # no hyper-extension
    assert gait.joint_speed_max_rad_s <= float(rabbit.pin_model.velocityLimit[3])
    assert p.pitch_bounds_rad[0] - 1e-3 <= gait.pitch_min_rad <= gait.pitch_max_rad
    assert gait.pitch_max_rad <= p.pitch_bounds_rad[1] + 1e-3


def test_save_load_round_trip(gait, tmp_path):
    path = gait.save(tmp_path / "g.npz")
    back = HzdGait.load(path)
    np.testing.assert_array_equal(back.alpha_rad, gait.alpha_rad)
    assert back.poincare_eigenvalue == gait.poincare_eigenvalue
    assert back.summary() == gait.summary()
    with pytest.raises(ReferenceFileError):
        HzdGait.load(tmp_path / "missing.npz")


def test_gait_rejects_non_finite_fields(gait):
    import dataclasses

    with pytest.raises(ParameterError, match="cost_n2_m_s"):
        dataclasses.replace(gait, cost_n2_m_s=float("nan"))


@pytest.mark.parametrize(
    "kw", [{"degree": 3}, {"speed_m_s": -0.5}, {"intervals": 4}, {"knee_bounds_rad": (1, 0)}]
)
def test_bad_problem_parameters(kw):
    with pytest.raises(ParameterError):
        HzdProblem(**kw)


def test_failure_names_the_constraint(rabbit):
    with pytest.raises(InfeasibleGaitError) as err:
        solve_hzd(HzdProblem(intervals=8, torque_limit_n_m=1.0, max_iter=3), rabbit)
    assert err.value.status
    assert err.value.violated


def test_main_prints_the_numbers_and_saves(gait, tmp_path, monkeypatch, capsys):
    import twistwalk.hzd.design as design

    seen = {}

    def fake_design(problem):
        seen["problem"] = problem
        return gait

    monkeypatch.setattr(design, "design_gait", fake_design)
    out = tmp_path / "ref.npz"
    assert design.main(["--out", str(out), "--speed", "0.6", "--step-length", "0.45"]) == 0
    text = capsys.readouterr().out
    for key in (
        "J (1/L",
        "speed",
        "step length",
        "friction ratio required",
        "normal force min",
        "periodicity error",
        "Poincare eigenvalue",
    ):
        assert key in text
    assert seen["problem"].speed_m_s == 0.6 and seen["problem"].step_length_m == 0.45
    assert HzdGait.load(out).cost_n2_m_s == gait.cost_n2_m_s


@pytest.mark.parametrize("column", [0, 1])
def test_verification_detects_broken_hybrid_invariance(rabbit, gait, column):
    from twistwalk.hzd.verify import verify_gait

    alpha = gait.alpha_rad.copy()
    alpha[:, column] += 0.01  # post-impact position (0) or velocity (1) no longer matches
    ver = verify_gait(
        rabbit, alpha, gait.theta_plus_rad, gait.theta_minus_rad, gait.w_plus_rad2_s2, samples=0
    )
    assert ver.periodicity_error > 1e-4
