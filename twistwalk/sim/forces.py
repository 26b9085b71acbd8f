"""External forces on body points over time windows (e.g. the hip push): :class:`ExternalForce`.

Used by both engines (:class:`~twistwalk.sim.stepper.Simulator` and
:class:`~twistwalk.sim.mujoco_engine.MujocoSimulator`); re-exported by
:mod:`twistwalk.sim.stepper` and :mod:`twistwalk.sim`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from twistwalk.errors import ParameterError
from twistwalk.robots.declarations import BIPED7

__all__ = ["ExternalForce"]


@dataclass(frozen=True)
class ExternalForce:
    """A force on a body point, constant over a time window (e.g. the hip push).

    Applied as the generalised force ``J^T F`` with ``J`` the (x, z) Jacobian of
    the frame origin; over a step that overlaps the window only partly, the
    force is scaled by the overlap fraction, so the impulse ``F duration_s`` is
    exact whatever the step.

    Attributes
    ----------
    frame : str
        Frame of the floating model at whose origin the force acts (default: the
        seven-link biped's root link, ``torso``, whose origin is the hip).
    force_world_N : tuple of float
        (F_x, F_z) in the world frame (default the paper's push, (50, 2.5) N).
    start_s : float
        Start of the window (default 1.08 s).
    duration_s : float
        Length of the window (default 0.07 s), ``>= 0``.
    """

    frame: str = BIPED7.root_link
    force_world_N: tuple[float, float] = (50.0, 2.5)
    start_s: float = 1.08
    duration_s: float = 0.07

    def __post_init__(self) -> None:
        f = np.asarray(self.force_world_N, dtype=float)
        if f.shape != (2,) or not np.all(np.isfinite(f)):
            raise ParameterError(
                f"ExternalForce.force_world_N must be two finite numbers (F_x, F_z), "
                f"got {self.force_world_N!r}"
            )
        object.__setattr__(self, "force_world_N", (float(f[0]), float(f[1])))
        if not math.isfinite(self.start_s):
            raise ParameterError(f"ExternalForce.start_s must be finite, got {self.start_s}")
        if not (math.isfinite(self.duration_s) and self.duration_s >= 0.0):
            raise ParameterError(
                f"ExternalForce.duration_s must be finite and >= 0, got {self.duration_s}"
            )

    def weights(self, t0_s: float, dt_s: float, n_steps: int) -> np.ndarray:
        """Fraction of each step ``[t0 + k dt, t0 + (k+1) dt)`` inside the window, shape (n,)."""
        t = t0_s + dt_s * np.arange(n_steps)
        lo = np.maximum(t, self.start_s)
        hi = np.minimum(t + dt_s, self.start_s + self.duration_s)
        return np.clip(hi - lo, 0.0, dt_s) / dt_s
