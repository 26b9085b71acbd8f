"""The fall check that knows the stance foot: :class:`_StanceFootCheck`.

The scenario's runs (:func:`twistwalk.pipeline.scenario.run_scenario`) add it to the
simulator's own detector; the own engine's compiled loop recognises it
(``stance_foot_tip_rad``) and evaluates it in compiled code up to the threshold's
neighbourhood. The foot's heel and toe frames come from the robot's description.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from twistwalk.control.walking import WalkingController
from twistwalk.model.feet import foot_pitch_from_corners

__all__ = ["STANCE_FOOT_TIP_RAD"]

#: The stance foot counts as tipped over (a fall) past this pitch (rad), outside the
#: landing's resolution; the simulator's own detector checks 0.5 rad for any foot.
STANCE_FOOT_TIP_RAD = 0.2


class _StanceFootCheck:
    """Fall check that knows the stance foot: it ends the run when that foot tips.

    It reads neither ``q9`` nor ``v9``: an engine may pass read-only views
    (``state_views_ok``) instead of copies. ``stance_foot_tip_rad`` (with ``ctl``)
    tells the own engine's compiled loop that this is the standard check, which it
    evaluates in compiled code up to the threshold's neighbourhood and then leaves to
    this object (the same verdict and message).
    """

    state_views_ok = True
    stance_foot_tip_rad = STANCE_FOOT_TIP_RAD

    def __init__(self, controller: WalkingController) -> None:
        self.ctl = controller
        self._frames: tuple[str, ...] | None = None
        self._corners: dict[str, tuple[int, int]] = {}
        self._pitch = foot_pitch_from_corners.py_func  # plain floats: no dispatch (every step)

    def __call__(self, t_s: float, q9: np.ndarray, v9: np.ndarray, contact: Any) -> str | None:
        ctl = self.ctl
        side = ctl.stance
        frames = contact.frames
        if frames is not self._frames:  # new frames: their heel and toe rows, found anew
            self._frames, self._corners = frames, {}
        corners = self._corners.get(side)
        if corners is None:  # the stance foot's heel and toe rows, found once
            leg = ctl.biped.robot.leg(side)
            corners = (frames.index(leg.heel), frames.index(leg.toe))
            self._corners[side] = corners
        heel, toe = corners
        xz = contact.position_m.item
        pitch = self._pitch(xz(heel, 0), xz(heel, 1), xz(toe, 0), xz(toe, 1))
        if abs(pitch) > STANCE_FOOT_TIP_RAD and not ctl.in_impact_phase:
            return (
                f"stance_foot_tipped: the {side} stance foot is pitched {pitch:.3f} rad "
                f"(> {STANCE_FOOT_TIP_RAD} rad) in step {ctl.steps + 1}"
            )
        return None
