"""The report's initial-error lines: the least time the foot's authority allows (bang-bang)."""

import math

import pytest

from twistwalk.errors import ParameterError
from twistwalk.pipeline.report import initial_error_least_time_s, initial_error_lines


def test_least_time_is_the_bang_bang_time():
    # accelerate at b for d/2, brake for d/2: d/2 = b (t/2)^2 / 2  ->  t = 2 sqrt(d / b)
    t = initial_error_least_time_s(
        [0.05, -0.05, 0.0, 0.02, 0.01, 0.03], [0.703, 1.22, 4.0, 0.0, None, math.inf]
    )
    assert t[0] == pytest.approx(0.5333, abs=1e-4)
    assert t[1] == pytest.approx(2 * math.sqrt(0.05 / 1.22))  # the sign does not matter
    assert t[2] == 0.0  # no error, nothing to remove
    assert t[3] == math.inf  # an error and no authority: never
    assert t[4] is None and t[5] is None  # no finite authority: no bound
    with pytest.raises(ParameterError, match=r"e1_0_rad has shape \(2,\), expected \(6,\)"):
        initial_error_least_time_s([0.1, 0.1], [1.0] * 6)


def _summary(rad, b):
    return {
        "scenario": {"initial_error_rad": rad},
        "settling_time_s_requested": 0.5,
        "initial_error_direction": [1.0, -1.0, 1.0, 1.0, 1.0, -1.0],
        "tolerance_settling_from_start_s": [None, 0.29, 0.38, 0.28, 0.39, None],
        "tuning": {"certificate": {"worst_case_s": 1.715}},
        "authority": {"authority": {"per_joint_rad_s2": b}},
    }


def test_lines_name_the_joints_the_authority_cannot_settle_within_Td():
    lines = initial_error_lines(_summary(0.05, [0.703, 1.22, 4.02, 39.1, 98.9, 1828.0]))
    assert lines[0].startswith(
        "initial error: max |e1(0)| = 0.05 rad, direction +1 -1 +1 +1 +1 -1;"
    )
    assert "stance_ankle never, stance_knee 0.290" in lines[0]
    assert lines[0].endswith("T^d = 0.5 s; the certificate's worst case from |e(0)| <= r0: 1.72 s")
    assert lines[1].endswith(
        "above T^d on stance_ankle: no control inside the authority box settles it within T^d "
        "from this start"
    )
    small = initial_error_lines(_summary(0.01, [0.703, 1.22, 4.02, 39.1, 98.9, 1828.0]))
    assert small[1].endswith("; within T^d on every joint")  # 2 sqrt(0.01 / 0.703) = 0.24 s


def test_no_lines_without_an_initial_error_and_no_bound_without_the_authority():
    assert initial_error_lines(_summary(0.0, [1.0] * 6)) == []
    no_auth = _summary(0.05, None)
    assert len(initial_error_lines(no_auth)) == 1


def test_the_verdict_says_where_the_authority_leaves_Td_unguaranteed():
    import copy

    from twistwalk.model import load_biped
    from twistwalk.pipeline import featured_options, run_scenario
    from twistwalk.pipeline.report import verdict

    s = run_scenario(load_biped(), None, featured_options(steps=1, dt_s=1e-3, push=False)).summary
    rules = s["authority"]["smallest_settling_time"]["rules"]
    assert rules["none_feasible_joints"] == ["stance_ankle", "stance_knee", "stance_hip"]
    assert rules["settling_time_s"][3] == pytest.approx(0.386, abs=1e-3)  # swing hip
    phrase = (
        "no T^d can be guaranteed on stance_ankle, stance_knee, stance_hip inside the foot's "
        "acceleration authority (tuning rules): their settling is measured, not promised"
    )
    assert phrase in s["verdict"]
    all_fit = copy.deepcopy(s)
    all_fit["authority"]["smallest_settling_time"]["rules"]["none_feasible_joints"] = []
    assert "no T^d can be guaranteed" not in verdict(all_fit)
    assert "certified" not in s["authority"]["smallest_settling_time"]  # only with --feasible
