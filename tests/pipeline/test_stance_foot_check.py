"""The fall check of the walking scenario: the stance foot's pitch, by model.feet's convention."""

import math
from types import SimpleNamespace

import numpy as np

from twistwalk.model.conventions import CONTACT_FRAMES
from twistwalk.pipeline.scenario import STANCE_FOOT_TIP_RAD, _StanceFootCheck
from twistwalk.robots import get_robot


def _contact(pitch_rad, side="left"):
    """Corners of a foot 0.2 m long pitched by pitch_rad (positive: toe down), other foot flat."""
    pos = np.zeros((4, 2))
    for s in ("left", "right"):
        p = pitch_rad if s == side else 0.0
        pos[CONTACT_FRAMES.index(f"{s}_toe")] = (0.2 * math.cos(p), -0.2 * math.sin(p))
    return SimpleNamespace(position_m=pos, frames=CONTACT_FRAMES)


def _check(impact_phase=False):
    biped = SimpleNamespace(robot=get_robot("biped7"))  # the feet's frames, from the description
    ctl = SimpleNamespace(stance="left", in_impact_phase=impact_phase, steps=2, biped=biped)
    return _StanceFootCheck(ctl)


def test_tipped_stance_foot_is_reported_with_the_toe_down_sign():
    msg = _check()(0.0, None, None, _contact(0.3))
    assert (
        msg == "stance_foot_tipped: the left stance foot is pitched 0.300 rad (> 0.2 rad) in step 3"
    )
    msg = _check()(0.0, None, None, _contact(-0.3))
    assert "pitched -0.300 rad" in msg


def test_no_fall_below_the_limit_in_the_landing_or_for_the_swing_foot():
    assert _check()(0.0, None, None, _contact(0.9 * STANCE_FOOT_TIP_RAD)) is None
    assert _check(impact_phase=True)(0.0, None, None, _contact(0.3)) is None
    assert _check()(0.0, None, None, _contact(0.3, side="right")) is None
