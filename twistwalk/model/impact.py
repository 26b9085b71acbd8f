"""Rigid, passive, instantaneous impact of the landing swing foot (spec section 3).

With the 9-DOF floating model (mass matrix M), the impact solves

    M (v⁺ - v⁻) = Eᵀ I,    E v⁺ = 0,

where E stacks the velocity constraints of the landing foot (flat and fixed
after the impact: x, z and pitch rate of its ankle frame) and, in the default
``"toe-held"`` mode, of the old stance foot's toe point (x, z): the old stance
foot rolls onto its toe, which stays at rest through the impact. In the
``"released"`` mode the old stance foot receives no impulse at all.

Validity conditions (``friction_coefficient`` is the gait's design value μ):

* landing foot: normal impulse > 0, |tangential| ≤ μ·normal, impulse centre of
  pressure between heel and toe;
* toe-held: toe normal impulse ≥ 0, |tangential| ≤ μ·normal, and the old stance
  heel's post-impact vertical velocity ≥ 0 (it rises);
* released: the old stance heel's and toe's post-impact vertical velocities ≥ 0.

Each condition is reported as a margin (≥ 0 when satisfied).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal

import numpy as np

from twistwalk.errors import ParameterError
from twistwalk.model.conventions import (
    as_vector,
    check_side,
    other_side,
    relabel,
    stance_to_urdf_matrix,
)

if TYPE_CHECKING:
    from twistwalk.model.biped import Biped

__all__ = ["DESIGN_FRICTION", "IMPACT_MODES", "ImpactMode", "ImpactResult", "impact_map"]

ImpactMode = Literal["toe-held", "released"]
IMPACT_MODES: tuple[str, ...] = ("toe-held", "released")

#: The gait's design friction coefficient (spec section 1: μ_design = 0.5).
DESIGN_FRICTION = 0.5


@dataclass(frozen=True)
class ImpactResult:
    """Outcome of :func:`impact_map`.

    Attributes
    ----------
    mode : str
        ``"toe-held"`` or ``"released"``.
    stance : str
        The stance leg *before* the impact (the old stance leg).
    q9, v9_minus, v9_plus : np.ndarray
        Floating-model configuration and velocities before/after, shape (9,).
    q_new, v_new : np.ndarray
        Stance coordinates after the impact, relabelled for the new stance leg
        (the old swing leg), shape (6,).
    landing_impulse_Ns : np.ndarray
        Impulse on the landing foot (x, z) in N s and its moment about the landing
        ankle (N m s), shape (3,).
    toe_impulse_Ns : np.ndarray
        Impulse on the old stance toe (x, z), shape (2,) (zero when released).
    landing_cop_x_m : float
        Centre of pressure of the landing impulse, relative to the landing ankle.
    old_heel_vz_m_s, old_toe_vz_m_s : float
        Post-impact vertical velocities of the old stance heel and toe.
    landing_gap_m : float
        Largest |height| of the landing foot's corners before impact (should be ~0).
    margins : dict[str, float]
        Each validity condition as a margin, ≥ 0 when it holds.
    """

    mode: str
    stance: str
    q9: np.ndarray
    v9_minus: np.ndarray
    v9_plus: np.ndarray
    q_new: np.ndarray
    v_new: np.ndarray
    landing_impulse_Ns: np.ndarray
    toe_impulse_Ns: np.ndarray
    landing_cop_x_m: float
    old_heel_vz_m_s: float
    old_toe_vz_m_s: float
    landing_gap_m: float
    margins: dict[str, float] = field(default_factory=dict)

    @property
    def admissible(self) -> bool:
        """True when every validity condition of the mode holds."""
        return all(m >= 0.0 for m in self.margins.values())

    @property
    def violated(self) -> list[str]:
        """Names of the conditions that do not hold."""
        return [k for k, m in self.margins.items() if m < 0.0]


def impact_map(
    biped: Biped,
    q: np.ndarray,
    v_minus: np.ndarray,
    stance: str = "left",
    mode: str = "toe-held",
    friction_coefficient: float = DESIGN_FRICTION,
    normal_impulse_tol_Ns: float = 0.0,
) -> ImpactResult:
    """Impact of the swing foot landing flat at the end of a single-support phase.

    Parameters
    ----------
    biped : Biped
        The robot.
    q, v_minus : np.ndarray
        Pre-impact stance coordinates and velocities (stance foot flat), shape (6,).
    stance : {'left', 'right'}
        The stance leg before the impact.
    mode : {'toe-held', 'released'}
        Which constraints act on the old stance foot (module docstring).
    friction_coefficient : float
        μ of the validity checks (default: the design value 0.5).
    normal_impulse_tol_Ns : float
        The landing normal impulse must exceed this (default 0: strictly positive).
    """
    stance = check_side(stance)
    if mode not in IMPACT_MODES:
        raise ParameterError(f"mode={mode!r} is not an impact mode; expected one of {IMPACT_MODES}")
    if not friction_coefficient > 0:
        raise ParameterError(f"friction_coefficient={friction_coefficient} must be > 0")
    q = as_vector(q, "q", 6)
    v_minus = as_vector(v_minus, "v_minus", 6)
    swing = other_side(stance)
    q9, v9m = biped.stance_to_floating(q, v_minus, stance)
    pts = biped.floating_points(q9)
    v9p, landing, toe = _solve_impact(biped, q9, v9m, pts, stance, swing, mode)
    heel_vz = float(pts[biped.robot.leg(stance).heel].jacobian[1] @ v9p)
    toe_vz = float(pts[biped.robot.leg(stance).toe].jacobian[1] @ v9p)
    h = biped.sole_depth_m
    cop = float(-(landing[2] + h * landing[0]) / landing[1]) if landing[1] != 0 else float("nan")
    margins = _impact_margins(
        biped, mode, landing, toe, cop, heel_vz, toe_vz, friction_coefficient, normal_impulse_tol_Ns
    )
    P_new = stance_to_urdf_matrix(swing)
    gap = max(
        abs(pts[biped.robot.leg(swing).heel].position_m[1]),
        abs(pts[biped.robot.leg(swing).toe].position_m[1]),
    )
    return ImpactResult(
        mode=mode,
        stance=stance,
        q9=q9,
        v9_minus=v9m,
        v9_plus=v9p,
        q_new=relabel(q),
        v_new=P_new.T @ v9p[3:],
        landing_impulse_Ns=landing,
        toe_impulse_Ns=toe,
        landing_cop_x_m=cop,
        old_heel_vz_m_s=heel_vz,
        old_toe_vz_m_s=toe_vz,
        landing_gap_m=float(gap),
        margins={k2: float(v) for k2, v in margins.items()},
    )


def _solve_impact(
    biped: Biped,
    q9: np.ndarray,
    v9m: np.ndarray,
    pts: dict,
    stance: str,
    swing: str,
    mode: str,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Solve the impact equations; return ``(v9_plus, landing impulse (3,), toe impulse (2,))``.

    The swing foot lands flat (3 rows) and, in the ``'toe-held'`` mode, the old
    stance toe is held (2 more rows); the toe impulse is zero when released.
    """
    M, _ = biped.floating_dynamics(q9, v9m)
    E_land = biped.foot_jacobian(q9, swing)
    rows = [E_land]
    if mode == "toe-held":
        rows.append(pts[biped.robot.leg(stance).toe].jacobian)
    E = np.vstack(rows)
    k = E.shape[0]
    K = np.block([[M, -E.T], [E, np.zeros((k, k))]])
    sol = np.linalg.solve(K, np.concatenate([M @ v9m, np.zeros(k)]))
    v9p, imp = sol[:9], sol[9:]
    landing = imp[:3].copy()
    toe = imp[3:5].copy() if mode == "toe-held" else np.zeros(2)
    return v9p, landing, toe


def _impact_margins(
    biped: Biped,
    mode: str,
    landing: np.ndarray,
    toe: np.ndarray,
    cop: float,
    heel_vz: float,
    toe_vz: float,
    friction_coefficient: float,
    normal_impulse_tol_Ns: float,
) -> dict[str, float]:
    """Return the validity margins of the mode (each ``>= 0`` when its condition holds)."""
    mu = float(friction_coefficient)
    margins = {
        "landing_normal_impulse": float(landing[1] - normal_impulse_tol_Ns),
        "landing_friction": float(mu * landing[1] - abs(landing[0])),
        "landing_cop_heel": cop - biped.heel_x_m,
        "landing_cop_toe": biped.toe_x_m - cop,
    }
    if mode == "toe-held":
        margins["toe_normal_impulse"] = float(toe[1])
        margins["toe_friction"] = float(mu * toe[1] - abs(toe[0]))
        margins["old_heel_rises"] = heel_vz
    else:
        margins["old_heel_rises"] = heel_vz
        margins["old_toe_rises"] = toe_vz
    return margins
