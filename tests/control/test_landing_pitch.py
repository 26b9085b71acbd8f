"""A toe-first touch pitched 0.10 rad: the landing with the default rule (0.15 rad), a scuff
with the transfer candidate's 0.05 rad, which lands once the foot is nearly flat.

The case is the MuJoCo push step of docs/transfer.md (the pushed robot lands 76 ms early,
on its toe, pitched 0.10 rad); constructed contact states as in
tests/pipeline/test_events_scuff.py (the compiled twin's rule is compared on a walk in
tests/control/test_law_time_constant.py).
"""

import numpy as np
import pytest

from twistwalk.control.walking import WalkingController
from twistwalk.gaitopt import load_default_reference
from twistwalk.model import load_biped
from twistwalk.model.conventions import CONTACT_FRAMES


@pytest.fixture(scope="module")
def biped():
    return load_biped()


@pytest.fixture(scope="module")
def reference():
    return load_default_reference()


class _Contact:
    frames = CONTACT_FRAMES

    def __init__(self, corners, touching=()):
        self.position_m = np.array([corners[f] for f in CONTACT_FRAMES], dtype=float)
        self.velocity_m_s = np.zeros((len(CONTACT_FRAMES), 2))
        self.active = np.array([f in touching for f in CONTACT_FRAMES])

    def foot_touching(self, side):
        return bool(
            self.active[[CONTACT_FRAMES.index(f"{side}_{c}") for c in ("heel", "toe")]].any()
        )


def _foot(ankle_x, pitch, biped, side):
    c, s = np.cos(pitch), np.sin(pitch)
    d = biped.sole_depth_m
    return {
        f"{side}_{name}": (ankle_x + c * ox - s * d, d - s * ox - c * d)
        for name, ox in (("heel", biped.heel_x_m), ("toe", biped.toe_x_m))
    }


def _state(biped, swing_x, swing_pitch, touching):
    corners = {**_foot(0.0, 0.0, biped, "left"), **_foot(swing_x, swing_pitch, biped, "right")}
    return _Contact(corners, touching)


def _q9(biped, reference, t):
    """A floating state on the reference at ``t`` (the Python controller reads the corners
    from the contact state, not from it)."""
    k = min(len(reference.t_s) - 1,
            int(round(t / reference.step_time_s * (len(reference.t_s) - 1))))  # fmt: skip
    q = np.array(reference.q[k], dtype=float)
    q9, v9 = biped.stance_to_floating(q, np.zeros(6), "left")
    return q9, v9


@pytest.mark.parametrize(("pitch_max", "lands"), [(0.15, True), (0.05, False)])
def test_a_toe_touch_pitched_0_10_rad(biped, reference, pitch_max, lands):
    T, L = reference.step_time_s, reference.options.step_length_m
    ctl = WalkingController(biped, reference, 12.0, 24.0, 0.1, landing_pitch_max_rad=pitch_max)
    touch = _state(biped, L, 0.10, ("right_toe",))
    fits, why = ctl.landing_fits(0.9 * T, touch)
    assert fits == lands
    if not lands:
        assert why.startswith("the swing foot is pitched 0.100 rad")
    ctl(0.05, *_q9(biped, reference, 0.05), _state(biped, 0.0, 0.3, ()))
    ctl(0.9 * T, *_q9(biped, reference, 0.9 * T), touch)
    assert (ctl.steps == 1) == lands and bool(ctl.log().scuff[-1]) == (not lands)
    if not lands:  # nearly flat a few ms later: now it is the landing
        flat = _state(biped, L, 0.02, ("right_heel", "right_toe"))
        ctl(0.9 * T + 0.005, *_q9(biped, reference, 0.9 * T), flat)
        assert ctl.steps == 1 and ctl.stance == "right"
