import importlib

import numpy as np
import pytest

from twistwalk.errors import InfeasibleGaitError, ParameterError, ShapeError
from twistwalk.gaitopt import GaitOptions, double_support_posture, initial_guess
from twistwalk.model import relabel


def test_defaults_are_the_spec_values():
    o = GaitOptions()
    assert (o.speed_m_s, o.step_time_s, o.intervals) == (0.5, 0.53, 20)
    assert o.step_length_m == pytest.approx(0.265)
    assert o.impact_mode == "toe-held"
    assert (o.friction_coefficient, o.zmp_margin_m, o.clearance_m) == (0.5, 0.01, 0.03)
    assert (o.min_normal_force_N, o.torso_max_rad) == (10.0, 0.2)
    assert (o.landing_speed_min_m_s, o.landing_speed_max_m_s) == (0.1, 0.3)
    assert o.torque_limit_Nm is None and o.speed_limit_rad_s is None  # from the URDF


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("speed_m_s", 0.0, "speed_m_s=0.0 must be a finite number > 0"),
        ("step_time_s", float("nan"), "step_time_s=nan must be a finite number > 0"),
        ("intervals", 1, "intervals=1 must be an integer >= 2"),
        ("intervals", 20.0, "intervals=20.0 must be an integer >= 2"),
        ("impact_mode", "bounce", "impact_mode='bounce' is not an impact mode"),
        ("zmp_margin_m", -0.01, "zmp_margin_m=-0.01 must be a finite number >= 0"),
        ("landing_speed_min_m_s", 0.4, "landing_speed_min_m_s=0.4 exceeds landing_speed_max_m_s"),
        ("torque_limit_Nm", (1.0, 2.0), "torque_limit_Nm=(1.0, 2.0) must be one number or 6"),
        ("torque_limit_Nm", -1.0, "torque_limit_Nm=-1.0 must be a finite number > 0"),
        ("max_iterations", 0, "max_iterations=0 must be an integer >= 1"),
    ],
)
def test_invalid_options_name_the_field(field, value, message):
    with pytest.raises(ParameterError) as err:
        GaitOptions(**{field: value})
    assert str(err.value).startswith(message)


def test_options_round_trip_through_json_form():
    o = GaitOptions(torque_limit_Nm=[100.0] * 6, hip_height_min_m=0.78, impact_mode="released")
    assert o.torque_limit_Nm == (100.0,) * 6
    assert GaitOptions.from_dict(o.to_dict()) == o
    assert o.replace(speed_m_s=0.6).speed_m_s == 0.6
    with pytest.raises(ParameterError, match=r"unknown gait option\(s\) \['speed'\]"):
        GaitOptions.from_dict({"speed": 1.0})


def test_double_support_posture_has_both_feet_flat_a_step_apart(biped):
    q = double_support_posture(biped, 0.3, torso_rad=-0.1, stance_knee_flex_rad=0.25)
    kin = biped.stance_kinematics(q)
    assert kin["swing_ankle"].position_m[0] == pytest.approx(0.3, abs=1e-10)
    for corner in ("swing_heel", "swing_toe"):
        assert kin[corner].position_m[1] == pytest.approx(0.0, abs=1e-10)
    assert q[0] + q[1] + q[2] == pytest.approx(-0.1, abs=1e-10)
    assert q[1] == -0.25
    with pytest.raises(
        InfeasibleGaitError, match="no double-support posture with step_length_m=2.0"
    ):
        double_support_posture(biped, 2.0)


def _posture_residual(biped, q, step_length_m, torso_rad, stance="left"):
    ankle = biped.stance_kinematics(q, None, stance)["swing_ankle"].position_m
    return np.array(
        [
            ankle[0] - step_length_m,
            ankle[1] - biped.sole_depth_m,
            q.sum(),
            q[0] + q[1] + q[2] - torso_rad,
        ]
    )


@pytest.mark.parametrize(
    ("step_m", "torso_rad", "stance_flex", "swing_flex", "stance"),
    [
        (0.265, 0.0, 0.2, 0.2, "left"),  # the default guess's landing posture
        (0.265, 0.0, 0.0, 0.0, "right"),  # straight
        (0.265, 0.0, 1.4, 1.4, "left"),  # crouched
        (0.6, -0.1, 0.3, 0.1, "left"),
        (0.05, 0.15, 0.1, 0.4, "right"),
    ],
)
def test_a_reachable_posture_is_newtons_root_without_the_least_squares_fallback(
    biped, monkeypatch, step_m, torso_rad, stance_flex, swing_flex, stance
):
    """CasADi's Newton (exact Pinocchio Jacobian) converges alone, to round-off.

    The scipy fallback is disabled: a wrong Jacobian or tolerance would otherwise be
    hidden by it (same answer, 0.55 s more start-up).
    """
    module = importlib.import_module("twistwalk.gaitopt.initial_guess")

    def no_fallback(*args):
        raise AssertionError("Newton found no root: the least-squares fallback ran")

    monkeypatch.setattr(module, "_closest_posture", no_fallback)
    q = double_support_posture(biped, step_m, torso_rad, stance_flex, swing_flex, stance)
    assert (q[1], q[4]) == (-stance_flex, swing_flex)
    r = _posture_residual(biped, q, step_m, torso_rad, stance)
    assert np.max(np.abs(r)) < 1e-15


def test_an_unreachable_step_gives_the_least_squares_posture_when_not_strict(biped):
    q = double_support_posture(biped, 1.7, strict=False)
    r = _posture_residual(biped, q, 1.7, 0.0)
    J = biped.stance_kinematics(q)["swing_ankle"].jacobian[:, [0, 2, 3, 5]]
    J = np.vstack([J, np.ones(4), [1.0, 1.0, 0.0, 0.0]])
    assert np.max(np.abs(r)) > 1e-3  # no exact posture
    assert np.max(np.abs(J.T @ r)) < 1e-6  # a least-squares stationary point
    assert np.all(np.abs(q) < np.pi)  # the branch of the start, legs stretched forward


@pytest.mark.parametrize("kind", ["default", "straight", "crouched"])
def test_initial_guesses_walk_from_lift_off_to_landing_with_the_swing_foot_flat(biped, kind):
    o = GaitOptions(intervals=10)
    g = initial_guess(biped, o, kind)
    assert g.q.shape == g.v.shape == g.a.shape == (21, 6)
    np.testing.assert_allclose(g.q[0], relabel(g.q[-1]), atol=1e-9)
    np.testing.assert_allclose(g.q.sum(axis=1), 0.0, atol=1e-9)
    kin = biped.stance_kinematics(g.q[-1])
    assert kin["swing_ankle"].position_m[0] == pytest.approx(o.step_length_m, abs=1e-9)
    hip = kin["hip"].position_m[1]
    if kind == "straight":
        np.testing.assert_array_equal(g.q[:, [1, 4]], 0.0)
        assert hip > 0.83
    elif kind == "crouched":
        assert hip < 0.7
    # derivatives are consistent: v integrates to q
    dq = np.gradient(g.q, g.t_s, axis=0)
    np.testing.assert_allclose(dq[1:-1], g.v[1:-1], atol=0.05)


def test_perturbed_guesses_are_seeded(biped):
    g = initial_guess(biped, GaitOptions(intervals=4))
    a, b, c = g.perturbed(1), g.perturbed(1), g.perturbed(2)
    np.testing.assert_array_equal(a.q, b.q)
    assert not np.array_equal(a.q, c.q)
    assert 0 < np.max(np.abs(a.q - g.q)) <= 0.05


def test_a_guess_of_the_wrong_size_is_rejected(default_problem, biped):
    g = initial_guess(biped, GaitOptions(intervals=10))
    with pytest.raises(ShapeError, match=r"guess.q has shape \(21, 6\), expected \(41, 6\)"):
        default_problem.solve(g)
    with pytest.raises(ParameterError, match="kind='hover' is not an initial guess"):
        initial_guess(biped, GaitOptions(), "hover")
