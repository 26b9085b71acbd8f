"""The closed-loop Poincaré map of RABBIT and its Jacobian by finite differences.

Section: just after an impact (relabelled, the controller's clock at zero). A post-impact
stance state ``(q, v)`` has both feet on the ground, ``p_swing,z(q) = 0``, so its
independent coordinates are ``z = (q_a, v)`` (the four joint angles and the five
velocities, 9 numbers); the torso pitch ``q_0`` is solved from the foot-height constraint.
``P(z)`` runs one closed-loop step of the engine (no push) and returns the coordinates of
the next post-impact state. Its Jacobian is taken by central differences, one column per
coordinate; the run is stable to first order iff every eigenvalue lies inside the unit
circle.

What to expect: the twisting law brings ``y`` and ``dy`` (8 of the 9 directions) to zero in
finite time, within the step, so their eigenvalues are (numerically) zero; the remaining
one is the zero dynamics' own, the restricted Poincaré map's slope, which no tuning of
the output controller changes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import newton

from twistwalk.control._checks import positive
from twistwalk.errors import SimulationError
from twistwalk.hzd.simulate import HybridEngine

#: Names of the section coordinates.
SECTION_COORDS = (
    "stance_hip",
    "stance_knee",
    "swing_hip",
    "swing_knee",
    "d_pitch_torso",
    "d_stance_hip",
    "d_stance_knee",
    "d_swing_hip",
    "d_swing_knee",
)


def section_coordinates(x) -> np.ndarray:
    """``z = (q[1:], v)`` of a post-impact state ``x = (q, v)``."""
    x = np.asarray(x, dtype=float)
    return np.concatenate([x[1:5], x[5:]])


def section_state(engine: HybridEngine, z, pitch_guess_rad: float) -> np.ndarray:
    """Return the post-impact state of coordinates ``z`` (its pitch puts the swing foot at 0)."""
    z = np.asarray(z, dtype=float)

    def height(pitch):
        q = np.concatenate([[pitch], z[:4]])
        return engine.stance.terms(q, np.zeros(5)).p_swing_m[1]

    pitch = newton(height, pitch_guess_rad, tol=1e-15, maxiter=50)
    return np.concatenate([[pitch], z])


def closed_loop_map(engine: HybridEngine, z, pitch_guess_rad: float) -> np.ndarray:
    """``P(z)``: one closed-loop step from the section back to it.

    Raises
    ------
    SimulationError
        If the step ends in a fall.
    """
    x = section_state(engine, z, pitch_guess_rad)
    _, x_next, reason = engine.step(x, 0.0, 0.0, None)
    if x_next is None:
        raise SimulationError(f"Poincaré map: the step from the section falls ({reason})")
    return section_coordinates(x_next)


@dataclass(frozen=True)
class PoincareResult:
    """The closed-loop Poincaré map's Jacobian at a point of the section.

    Attributes
    ----------
    z : numpy.ndarray
        The point (9), normally the fixed point's estimate.
    residual : float
        ``max |P(z) - z|`` (how far ``z`` is from a fixed point).
    jacobian : numpy.ndarray
        9 x 9, central differences.
    eigenvalues : numpy.ndarray
        Complex, sorted by decreasing modulus.
    step : float
        Finite-difference step (absolute, in rad and rad/s).
    """

    z: np.ndarray
    residual: float
    jacobian: np.ndarray
    eigenvalues: np.ndarray
    step: float

    @property
    def spectral_radius(self) -> float:
        """Largest eigenvalue modulus."""
        return float(np.max(np.abs(self.eigenvalues)))

    @property
    def stable(self) -> bool:
        """Every eigenvalue strictly inside the unit circle."""
        return self.spectral_radius < 1.0

    def summary(self) -> str:
        """Every eigenvalue, and the verdict."""
        lines = [
            f"closed-loop Poincaré map at |P(z) - z| = {self.residual:.2e} (FD step {self.step:g})"
        ]
        for k, lam in enumerate(self.eigenvalues):
            lines.append(
                f"  lambda_{k + 1} = {lam.real:+.6f} {lam.imag:+.6f}i   |lambda| = {abs(lam):.6f}"
            )
        verdict = "all inside" if self.stable else "NOT all inside"
        lines.append(f"  spectral radius {self.spectral_radius:.6f}: {verdict} the unit circle")
        return "\n".join(lines)

    def as_dict(self) -> dict:
        """JSON-ready."""
        return {
            "residual": self.residual,
            "eigenvalues_real": [float(v.real) for v in self.eigenvalues],
            "eigenvalues_imag": [float(v.imag) for v in self.eigenvalues],
            "eigenvalue_moduli": [float(abs(v)) for v in self.eigenvalues],
            "spectral_radius": self.spectral_radius,
            "all_inside_unit_circle": self.stable,
            "fd_step": self.step,
            "coordinates": list(SECTION_COORDS),
        }


def poincare_jacobian(
    engine: HybridEngine, x_plus, step: float = 1e-3, refine: bool = True
) -> PoincareResult:
    """Jacobian of the closed-loop Poincaré map near the post-impact state ``x_plus``.

    Parameters
    ----------
    engine : HybridEngine
        The closed loop.
    x_plus : array_like
        A post-impact state near the fixed point (e.g. the designed orbit's).
    step : float
        Central-difference step. It must stay small enough for the implicit law to stay
        on its linear piece near the origin (``|e| << h^2 (mu1 + mu2)``).
    refine : bool
        Correct ``z`` by one Newton step, ``z += (I - J)^-1 (P(z) - z)``, and report the
        residual there (the Jacobian is the one computed at the given point).
    """
    positive("step", step)
    x_plus = np.asarray(x_plus, dtype=float)
    pitch = float(x_plus[0])
    z0 = section_coordinates(x_plus)
    p0 = closed_loop_map(engine, z0, pitch)
    J = np.empty((9, 9))
    for k in range(9):
        e = np.zeros(9)
        e[k] = step
        J[:, k] = closed_loop_map(engine, z0 + e, pitch) - closed_loop_map(engine, z0 - e, pitch)
        J[:, k] /= 2.0 * step
    z, residual = z0, float(np.max(np.abs(p0 - z0)))
    if refine:
        z = z0 + np.linalg.solve(np.eye(9) - J, p0 - z0)
        residual = float(np.max(np.abs(closed_loop_map(engine, z, pitch) - z)))
    lam = np.linalg.eigvals(J)
    lam = lam[np.argsort(-np.abs(lam))]
    return PoincareResult(z, residual, J, lam, float(step))
