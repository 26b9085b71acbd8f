"""Options of the simulator: :class:`SimOptions`, validated and frozen."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from twistwalk.errors import ParameterError, SimulationError
from twistwalk.model.conventions import CONTACT_FRAMES, GRAVITY_M_S2
from twistwalk.sim.events import FallDetector

__all__ = ["DEFAULT_DT_S", "DEFAULT_FRICTION", "DEFAULT_THETA", "SimOptions", "gravity_vector"]

#: Default time step (s), from the convergence study of :mod:`twistwalk.sim.stepper`.
DEFAULT_DT_S = 1e-3
#: Position weight of the integration stage, ``q+ = q + h ((1 - theta) v + theta v+)``
#: (Moreau-Jean's theta-method); 1 is the first-order scheme of the convergence study.
DEFAULT_THETA = 1.0
#: Friction coefficient in simulation (spec section 1; the gait uses 0.5).
DEFAULT_FRICTION = 0.7


def gravity_vector(gravity: bool | tuple[float, float] | Any) -> tuple[float, float]:
    """Return the gravity vector (m/s^2) of ``True`` (0, -9.81), ``False`` (0, 0) or (g_x, g_z)."""
    if gravity is True:
        return (0.0, -GRAVITY_M_S2)
    if gravity is False:
        return (0.0, 0.0)
    try:
        g = np.asarray(gravity, dtype=float)
    except (TypeError, ValueError):
        g = np.zeros(0)
    if g.shape != (2,) or not np.all(np.isfinite(g)):
        raise ParameterError(
            f"gravity must be True, False or two finite numbers (g_x, g_z), got {gravity!r}"
        )
    return (float(g[0]), float(g[1]))


def _check_finite(name: str, value: float, low: float | None = None) -> None:
    if not math.isfinite(value):
        raise ParameterError(f"{name} must be finite, got {value}")
    if low is not None and value < low:
        raise ParameterError(f"{name} must be >= {low:g}, got {value}")


@dataclass(frozen=True)
class SimOptions:
    """Every setting of a :class:`~twistwalk.sim.stepper.Simulator`, validated.

    The fields are the simulator's keyword arguments (documented there;
    ``theta`` weighs the positions' update ``q+ = q + h ((1 - theta) v +
    theta v+)``, Moreau-Jean's theta-method, in [0.5, 1], default 1; the
    contact rows' speculative bias ``g / h`` assumes ``theta = 1``, so a landing
    with ``theta < 1`` sinks by about ``(1 - theta) h |v_n|``: 0.5 mm flat, 1.5
    mm heel first from 5 cm at ``theta = 0.5``, against 1e-9 m at 1);
    ``contact_margin_m`` (m): a contact point enters the step's contact problem
    when its gap or its predicted free-motion gap ``g + h J_n v_free`` is at
    most this; ``gravity_m_s2`` is the (x, z) gravity vector
    (``Simulator(gravity=...)`` also takes True / False). The result metadata
    is :meth:`to_metadata`.

    Raises
    ------
    SimulationError
        If ``dt_s`` is not a finite number > 0 (step 0, t = 0).
    ParameterError
        For any other invalid field.
    """

    dt_s: float = DEFAULT_DT_S
    theta: float = DEFAULT_THETA
    friction_coefficient: float = DEFAULT_FRICTION
    contact_method: Literal["pgs", "exact"] = "pgs"
    gravity_m_s2: tuple[float, float] = (0.0, -GRAVITY_M_S2)
    ground_height_m: float = 0.0
    contact_margin_m: float = 1e-3
    gap_correction: float = 0.2
    pgs_max_iterations: int = 200
    pgs_tolerance: float = 1e-10
    pgs_relaxation: float = 1.0
    pgs_polish: bool = True
    pgs_mode_warm_start: bool = True
    fall_detector: FallDetector | None = field(default_factory=FallDetector)
    contact_frames: tuple[str, ...] = CONTACT_FRAMES

    def __post_init__(self) -> None:
        dt = self.dt_s
        if isinstance(dt, bool) or not (
            isinstance(dt, (int, float, np.floating)) and math.isfinite(dt) and dt > 0
        ):
            raise SimulationError(
                f"at step 0 (t = 0 s): time step dt_s = {dt!r} must be a finite number > 0",
                step=0,
                time_s=0.0,
            )
        th = self.theta
        if isinstance(th, bool) or not (
            isinstance(th, (int, float, np.floating)) and 0.5 <= th <= 1.0
        ):
            raise ParameterError(
                f"theta must be a number in [0.5, 1] (1: q+ = q + h v+, 0.5: the trapezoidal "
                f"position update), got {th!r}"
            )
        mu = self.friction_coefficient
        if not (math.isfinite(mu) and mu >= 0.0):
            raise ParameterError(f"friction_coefficient must be finite and >= 0, got {mu}")
        if self.contact_method not in ("pgs", "exact"):
            raise ParameterError(
                f"contact_method must be 'pgs' or 'exact', got {self.contact_method!r}"
            )
        if self.fall_detector is not None and not isinstance(self.fall_detector, FallDetector):
            raise ParameterError(
                f"fall_detector must be a FallDetector or None, got {self.fall_detector!r}"
            )
        _check_finite("ground_height_m", self.ground_height_m)
        _check_finite("contact_margin_m", self.contact_margin_m, 0.0)
        if not 0.0 <= self.gap_correction <= 1.0:
            raise ParameterError(f"gap_correction must be in [0, 1], got {self.gap_correction}")
        it = self.pgs_max_iterations
        if isinstance(it, bool) or not (isinstance(it, (int, np.integer)) and it >= 1):
            raise ParameterError(f"pgs_max_iterations must be an integer >= 1, got {it!r}")
        if not (math.isfinite(self.pgs_tolerance) and self.pgs_tolerance > 0.0):
            raise ParameterError(f"pgs_tolerance must be finite and > 0, got {self.pgs_tolerance}")
        if not 0.0 < self.pgs_relaxation < 2.0:
            raise ParameterError(f"pgs_relaxation must be in (0, 2), got {self.pgs_relaxation}")
        frames = tuple(self.contact_frames)
        if len(set(frames)) != len(frames):
            raise ParameterError(f"contact_frames has duplicates: {frames}")
        normal = {
            "dt_s": float(dt),
            "theta": float(th),
            "friction_coefficient": float(self.friction_coefficient),
            "gravity_m_s2": gravity_vector(self.gravity_m_s2),
            "ground_height_m": float(self.ground_height_m),
            "contact_margin_m": float(self.contact_margin_m),
            "gap_correction": float(self.gap_correction),
            "pgs_max_iterations": int(it),
            "pgs_tolerance": float(self.pgs_tolerance),
            "pgs_relaxation": float(self.pgs_relaxation),
            "pgs_polish": bool(self.pgs_polish),
            "pgs_mode_warm_start": bool(self.pgs_mode_warm_start),
            "contact_frames": frames,
        }
        for name, value in normal.items():
            object.__setattr__(self, name, value)

    def to_metadata(self) -> dict[str, Any]:
        """JSON-ready settings for :attr:`SimResult.metadata` (without the contact frames).

        Every field in declaration order (``gravity_m_s2`` as a list); the fall
        detector, last, as a dict of its thresholds with ``check`` as its repr.
        """
        meta: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            if f.name in ("fall_detector", "contact_frames"):
                continue
            value = getattr(self, f.name)
            meta[f.name] = list(value) if isinstance(value, tuple) else value
        return meta

    def fall_detector_metadata(self) -> dict[str, Any] | None:
        """Return the fall detector's thresholds as a dict (``check`` as its repr), or None."""
        det = self.fall_detector
        if det is None:
            return None
        meta = {f.name: getattr(det, f.name) for f in dataclasses.fields(det) if f.name != "check"}
        meta["check"] = None if det.check is None else repr(det.check)
        return meta
