"""Which contact points enter the contact problem (``find_candidates``'s rule).

A point is a candidate when its current gap ``g`` or its predicted free-motion
gap ``g + h J_n v_free`` is within ``contact_margin_m``. The first half of the
rule is the one that matters at large steps: the torques that hold a flat foot
on the ground can, without the ground, lift one of its corners by more than the
margin within one step (the free-motion prediction grows as ``h^2``), and a
resting corner left out of the problem sinks into the ground (docs/walking-laws.md,
section "h = 2e-3 s").
"""

from __future__ import annotations

import numpy as np
import pytest

from tests.sim.scenarios import LockedPosture, bent_standing, standing_torques
from twistwalk.model import CONTACT_FRAMES, load_biped
from twistwalk.sim import Simulator
from twistwalk.sim.result import MODE_NONE, MODE_SEPARATE

H_S = 2e-3
MARGIN_M = 1e-3  # the default contact_margin_m
LEFT = (CONTACT_FRAMES.index("left_heel"), CONTACT_FRAMES.index("left_toe"))
#: Extra left hip, knee, ankle torques (N m) on top of the standing torques: the
#: ground can carry them (with every corner in the problem the four corners stick
#: and stay at g = 0), but without the ground they lift the left toe by 1.58 mm
#: in one step of 2e-3 s.
EXTRA_LEFT_NM = np.array([10.0, -20.0, -15.0, 0.0, 0.0, 0.0])


@pytest.fixture(scope="module")
def biped():
    return load_biped()


@pytest.fixture(scope="module")
def held_stance(biped):
    """Bent standing on both flat feet, the posture held with the extra left-leg torques."""
    q9 = bent_standing(biped, 0.2)
    tau0_Nm = standing_torques(biped, q9) + EXTRA_LEFT_NM
    return q9, tau0_Nm


def free_motion_gap_m(biped, q9, v9, tau_Nm, h_s):
    """Predicted gap ``g + h J_n v_free`` of each contact frame, computed with Pinocchio."""
    M, nle = biped.floating_dynamics(q9, v9)
    v_free = v9 + h_s * np.linalg.solve(M, np.r_[np.zeros(3), tau_Nm] - nle)
    pts = biped.floating_points(q9)
    return np.array(
        [pts[n].position_m[1] + h_s * pts[n].jacobian[1] @ v_free for n in CONTACT_FRAMES]
    )


def test_held_stance_free_motion_lifts_a_resting_corner_beyond_the_margin(biped, held_stance):
    """The scenario's premise: both left corners at rest on the ground, the toe lifted > margin."""
    q9, tau0_Nm = held_stance
    pts = biped.floating_points(q9)
    for i in LEFT:
        assert abs(pts[CONTACT_FRAMES[i]].position_m[1]) < 1e-12
    predicted_m = free_motion_gap_m(biped, q9, np.zeros(9), tau0_Nm, H_S)
    assert predicted_m[LEFT[1]] > 1.5 * MARGIN_M  # 1.58 mm
    assert predicted_m[LEFT[0]] < 0.0


@pytest.mark.parametrize("method", ["pgs", "exact"])
def test_resting_corner_stays_in_the_contact_problem(biped, held_stance, method):
    """Both corners of the resting left foot are candidates at every step and do not sink.

    With the free-motion rule alone the left toe is dropped at the first step
    and sinks to -0.33 mm within 20 ms.
    """
    q9, tau0_Nm = held_stance
    sim = Simulator(biped, dt_s=H_S, contact_method=method, fall_detector=None)
    res = sim.run(q9, np.zeros(9), 0.02, controller=LockedPosture(biped, q9, tau0=tau0_Nm))
    modes = res.contact_mode[:, list(LEFT)]
    assert (modes != MODE_NONE).all(), f"left heel/toe modes per step:\n{modes.T}"
    assert (res.contact_candidates == 4).all()
    gaps_m = res.corner_position_m[:, list(LEFT), 1]
    assert gaps_m.min() > -1e-6, f"left heel/toe lowest gap {gaps_m.min(axis=0)} m"
    # the ground carries the torques: the foot stays flat (no corner separates)
    assert (modes != MODE_SEPARATE).all()
    assert gaps_m.max() < 1e-6


@pytest.mark.parametrize(
    ("height_m", "vz_m_s", "candidate"),
    [
        (0.05, 0.5, False),  # well above the ground, moving up
        (2e-3, 0.5, False),  # just above the margin, moving up
        (5e-3, -3.0, True),  # above the margin, predicted to reach the ground in the step
        (0.5e-3, 1.0, True),  # within the margin, predicted 2.5 mm up: current gap admits it
    ],
)
def test_candidate_rule_current_or_predicted_gap(biped, height_m, vz_m_s, candidate):
    """A point is a candidate iff its gap or its predicted free-motion gap is within the margin."""
    q9, v9 = biped.standing_state()
    q9 = q9.copy()
    q9[1] += height_m
    v9 = v9.copy()
    v9[1] = vz_m_s
    pts = biped.floating_points(q9)
    gap_m = np.array([pts[n].position_m[1] for n in CONTACT_FRAMES])
    predicted_m = free_motion_gap_m(biped, q9, v9, np.zeros(6), H_S)
    expected = (gap_m <= MARGIN_M) | (predicted_m <= MARGIN_M)
    assert expected.all() == candidate and expected.any() == candidate  # the premise
    sim = Simulator(biped, dt_s=H_S, fall_detector=None)
    res = sim.run(q9, v9, H_S)
    assert res.contact_candidates[0] == (4 if candidate else 0)
    assert ((res.contact_mode[0] != MODE_NONE) == candidate).all()
