"""What a controller may read of the contacts, in any engine: :class:`ContactView`.

Both engines pass an object with (at least) these three attributes as the
fourth argument of ``controller(t_s, q9, v9, contact)``:

* the own simulator's :class:`~twistwalk.sim.contact_state.ContactState`;
* MuJoCo's :class:`~twistwalk.sim.mujoco_engine.MujocoContact`.

A controller that reads nothing else of ``contact`` runs unchanged in both
engines (the walking controllers read ``frames`` and ``active``). Everything
else a :class:`~twistwalk.sim.contact_state.ContactState` offers (gaps, impulses,
``M`` and ``C v + g``) is the own engine's and may be missing elsewhere.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

__all__ = ["CONTACT_VIEW_ATTRIBUTES", "ContactView"]

#: The attributes of the protocol, in the order documented.
CONTACT_VIEW_ATTRIBUTES: tuple[str, ...] = ("frames", "active", "force_N")


@runtime_checkable
class ContactView(Protocol):
    """The contact state a controller may read, in any engine.

    Attributes
    ----------
    frames : tuple of str
        Contact frame names, the order of every per-contact array
        (e.g. ``("left_heel", "left_toe", "right_heel", "right_toe")``).
    active : numpy.ndarray
        (m,) bool: whether each contact carried a positive normal force during
        the last step (the way to see a landing).
    force_N : numpy.ndarray
        (m, 2): (normal, tangential) contact force of each point on the robot,
        world frame (the tangential component along +x), the mean over the last
        step (N).
    """

    frames: tuple[str, ...]

    @property
    def active(self) -> np.ndarray:
        """(m,) bool: positive normal force during the last step."""
        ...

    @property
    def force_N(self) -> np.ndarray:
        """(m, 2) mean (normal, tangential +x) force over the last step (N)."""
        ...
