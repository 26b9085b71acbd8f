"""What a controller of the own simulator sees of the contacts: :class:`ContactState`.

Also the two small helpers the run loop of :mod:`twistwalk.sim.stepper` shares with it
(``_readonly`` views and ``_compiled_entry``, numba's compiled entry point of a kernel);
they live here so that the stepper imports them without an import cycle.
:class:`ContactState` is re-exported by :mod:`twistwalk.sim.stepper` and :mod:`twistwalk.sim`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from twistwalk.sim._kernels.kinematics import joint_frames, point_kinematics
from twistwalk.sim._kernels.layout import NV, SimData

if TYPE_CHECKING:
    from twistwalk.sim.stepper import Simulator

__all__ = ["ContactState"]


class ContactState:
    """What the simulator knows about the contacts at the start of a step.

    Passed as fourth argument to a controller that takes one, and to a
    :class:`~twistwalk.sim.events.FallDetector` ``check``. One object is reused
    for the whole run and describes the current state ``(t_s, q9, v9)`` of the
    call; its arrays are read-only views valid during the call -- copy what you
    keep.

    An impact shows as a foot's corners becoming :attr:`active` (a positive
    normal impulse during the step that led to the current state): e.g.
    ``contact.foot_touching("right")`` turning true while the right foot swings.

    Attributes
    ----------
    frames : tuple of str
        Contact frame names, the order of every per-contact array.
    step : int
        Index of the step about to be taken.
    time_s : float
        Time of the current state.
    """

    def __init__(self, sim: Simulator, data: SimData) -> None:
        self.frames = sim.contact_frames
        self._index = {name: i for i, name in enumerate(self.frames)}
        self.step = 0
        self.time_s = 0.0
        self._model = sim.sim_model
        self._dt_s = sim.dt_s
        self._data = data
        self._impulse = _readonly(data.impulse)
        self._active_i = data.active
        m = len(self.frames)
        # own kinematics arrays, so that reading them never disturbs the kernels'
        self._position = np.zeros((m, 2))
        self._velocity = np.zeros((m, 2))
        self._gap = np.zeros(m)
        self._jacobian = np.zeros((2 * m, NV))
        self._frames_xzth = np.zeros((3, NV))
        self._kin_step = -1
        self._kernels: tuple[Callable[..., object], Callable[..., object]] | None = None
        self._M = _readonly(data.M)
        self._b = _readonly(data.nle)

    def _kinematics(self) -> None:
        if self._kin_step != self.step:
            fx, fz, fth = self._frames_xzth
            args_f = (self._data.q, self._model, fx, fz, fth)
            args_p = (self._data.v, self._model, fx, fz, fth, self._position, self._velocity,
                      self._gap, self._jacobian)  # fmt: skip
            if self._kernels is None:  # first call: compile, then skip numba's dispatch
                joint_frames(*args_f)
                point_kinematics(*args_p)
                self._kernels = (
                    _compiled_entry(joint_frames, args_f),
                    _compiled_entry(point_kinematics, args_p),
                )
            frames_fn, points_fn = self._kernels
            frames_fn(*args_f)
            points_fn(*args_p)
            self._kin_step = self.step

    @property
    def position_m(self) -> np.ndarray:
        """Contact point positions (x, z) at the current state, shape (m, 2)."""
        self._kinematics()
        return _readonly(self._position)

    @property
    def velocity_m_s(self) -> np.ndarray:
        """Contact point velocities (x, z) at the current state, shape (m, 2)."""
        self._kinematics()
        return _readonly(self._velocity)

    @property
    def gap_m(self) -> np.ndarray:
        """Height of each contact point above the ground at the current state, shape (m,)."""
        self._kinematics()
        return _readonly(self._gap)

    @property
    def impulse_Ns(self) -> np.ndarray:
        """(normal, tangential) impulse of each contact during the last step, shape (m, 2)."""
        return self._impulse

    @property
    def force_N(self) -> np.ndarray:
        """Mean contact force over the last step, impulse / dt, shape (m, 2) (a new array)."""
        return self._impulse / self._dt_s

    @property
    def active(self) -> np.ndarray:
        """Whether each contact took a positive normal impulse during the last step, (m,)."""
        return self._active_i != 0

    @property
    def mass_matrix(self) -> np.ndarray:
        """Mass matrix M(q9) of the floating model at the current state, (9, 9)."""
        return self._M

    @property
    def nonlinear_effects(self) -> np.ndarray:
        """C(q9, v9) v9 + g(q9) of the floating model at the current state, (9,)."""
        return self._b

    def touching(self, frame: str) -> bool:
        """Whether contact ``frame`` took a positive normal impulse during the last step."""
        try:
            return bool(self._active_i[self._index[frame]])
        except KeyError:
            raise KeyError(f"{frame!r} is not a contact frame: {self.frames}") from None

    def foot_touching(self, side: str) -> bool:
        """Whether the heel or the toe of foot ``side`` touched the ground during the last step."""
        return any(
            bool(self._active_i[self._index[name]])
            for name in (f"{side}_heel", f"{side}_toe")
            if name in self._index
        )

    def foot_flat(self, side: str) -> bool:
        """Whether both the heel and the toe of foot ``side`` touched during the last step."""
        names = (f"{side}_heel", f"{side}_toe")
        return all(
            name in self._index and bool(self._active_i[self._index[name]]) for name in names
        )

    def touching_frames(self) -> tuple[str, ...]:
        """Names of the contacts active during the last step."""
        return tuple(name for name, i in self._index.items() if self._active_i[i])


def _readonly(a: np.ndarray) -> np.ndarray:
    view = a.view()
    view.flags.writeable = False
    return view


def _compiled_entry(dispatcher: Callable[..., object], args: tuple) -> Callable[..., object]:
    """Return the compiled entry point of ``dispatcher`` for the types of ``args``.

    Falls back to the dispatcher itself if numba's internals differ.

    Calling it skips numba's per-call type resolution of the arguments (the
    records are NamedTuples of many arrays). It is only valid for arguments
    of exactly those types, which the run loop guarantees (its own records,
    Pinocchio's views, and torques checked to be C-contiguous float64 (6,)
    arrays).
    """
    try:
        from numba import typeof

        sig = tuple(typeof(a) for a in args)
        cres = dispatcher.overloads.get(sig)  # type: ignore[attr-defined]
        if cres is not None:
            return cres.entry_point
    except Exception:  # a numba without these internals: keep the dispatcher
        pass
    return dispatcher
