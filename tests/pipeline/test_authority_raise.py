"""Gains raised to the authority's room, within the tuning rules (``authority_raise_fraction``).

The rule (:func:`twistwalk.pipeline.authority.authority_raised_gains`): a joint whose
acceleration authority b_i has room, ``f b_i > mu1_i + mu2_i``, gets the rules' pair of
sum ``f b_i``. Checked here against the tuning rules themselves (``tune_twisting`` with
the raised pair given), on constructed authorities, and on the featured scenario.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from twistwalk.control.tuning import tune_twisting
from twistwalk.errors import ParameterError
from twistwalk.pipeline import ScenarioOptions, featured_options
from twistwalk.pipeline.authority import authority_raised_gains, with_authority_gains

N, R0, TD = 9.243, 0.1, 0.5


def _mu2(mu1: float) -> float:
    return float(tune_twisting(N, R0, TD, mu1=mu1).mu2)


def _rules_pair() -> tuple[float, float]:
    g = tune_twisting(N, R0, TD)
    return float(g.mu1), float(g.mu2)


def test_raised_pairs_have_the_sum_and_keep_every_rule():
    m1, m2 = _rules_pair()
    b = np.array([0.7, 1.2, 4.0, 39.1, 98.9, 1828.0])
    r1, r2, raised = authority_raised_gains([m1] * 6, [m2] * 6, b, 0.5, _mu2)
    assert raised == (4, 5)  # only where 0.5 b > mu1 + mu2 = 36.5
    for i in raised:
        assert math.isclose(r1[i] + r2[i], 0.5 * b[i], rel_tol=1e-9)
        assert tune_twisting(N, R0, TD, mu1=r1[i], mu2=r2[i]).satisfies_rules
        assert r1[i] > m1 and r2[i] > m2
    for i in (0, 1, 2, 3):  # no room: unchanged, bit for bit
        assert (r1[i], r2[i]) == (m1, m2)


def test_no_room_skipped_and_unlimited_joints_are_not_raised():
    m1, m2 = _rules_pair()
    b = np.array([math.inf, 2 * (m1 + m2), 2 * (m1 + m2) + 1.0, 1e4, 1e4, 0.0])
    r1, r2, raised = authority_raised_gains([m1] * 6, [m2] * 6, b, 0.5, _mu2, skip=(4,))
    # inf: unlimited, never raised; f b equal to the sum: no room; joint 4 skipped
    assert raised == (2, 3)
    assert (r1[4], r2[4]) == (m1, m2)


@pytest.mark.parametrize("fraction", [0.0, -0.1, 1.5, float("nan")])
def test_bad_fraction_is_refused(fraction):
    m1, m2 = _rules_pair()
    with pytest.raises(ParameterError, match="raise fraction"):
        authority_raised_gains([m1], [m2], [100.0], fraction, _mu2)


def test_with_authority_gains_lowers_then_raises_and_says_which():
    m1, m2 = _rules_pair()
    tuning = {"mu1": m1, "mu2": m2}
    b = [0.7, 1.2, 4.0, 39.1, 98.9, 1828.0]
    out = with_authority_gains(tuning, b, 0.5, _mu2)
    assert out["adapted_joints"] == ["stance_ankle"]
    assert out["raised_joints"] == ["swing_knee", "swing_ankle"]
    assert "within the tuning rules" in out["gains_note"]
    plain = with_authority_gains(tuning, b)
    assert plain["raised_joints"] == [] and math.isclose(plain["mu1_per_joint"][5], m1)
    with pytest.raises(ParameterError, match="needs mu2_of_mu1"):
        with_authority_gains(tuning, b, 0.5)


def test_scenario_option_is_checked():
    assert featured_options().authority_raise_fraction == 0.1
    assert ScenarioOptions().authority_raise_fraction is None  # the paper's: nothing raised
    with pytest.raises(ParameterError, match="needs authority_gains=True"):
        ScenarioOptions(authority_raise_fraction=0.5)
    for bad in (0.0, 2.0, True):
        with pytest.raises(ParameterError, match="authority_raise_fraction"):
            featured_options(authority_raise_fraction=bad)
