"""Contact-feasible projection of the output accelerations for a point foot.

Through the pre-feedback (:func:`twistwalk.hzd.outputs.decoupling`) the torques ``u`` and
the ground reaction ``F = (F_x, F_z)`` are affine in the output accelerations ``v``. What
the point foot can carry is a polytope in ``v`` (no ZMP rows: a point has no sole)::

    F_z >= f_min                      (no lift-off, with a margin)
    |F_x| <= mu F_z                   (no slipping; two rows)
    |u_i| <= u_max                    (torque limits; eight rows, hard)

The commanded ``v`` is projected on it with the fully actuated robot's QP
(:func:`twistwalk.control.projection.project_acceleration`, DAQP): unchanged when already
inside, least weighted change otherwise, least violation of the contact rows (torque
rows kept) when the set is empty. The weights are equal: no output is preferred (the
outputs are the four motor angles' errors, all in rad).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from twistwalk.control._checks import nonnegative, positive
from twistwalk.control.feasible import FeasibleSet
from twistwalk.control.projection import Projection, project_acceleration
from twistwalk.errors import ParameterError
from twistwalk.hzd.outputs import Decoupling

#: Row names of the point-foot set (contact rows first).
ROW_NAMES = (
    "normal_force_min",
    "friction_forward",
    "friction_backward",
    *(f"torque_max_{i}" for i in range(4)),
    *(f"torque_min_{i}" for i in range(4)),
)


@dataclass(frozen=True)
class PointFootLimits:
    """The rows of the point-foot set.

    Attributes
    ----------
    normal_force_min_n : float
        ``f_min`` (N), >= 0.
    friction_mu : float
        Friction coefficient of the rows (the gait's design bound, below the simulator's).
    torque_limit_n_m : float
        ``u_max`` (N m).
    weights : tuple of float
        Projection weights of the four outputs (> 0).
    """

    normal_force_min_n: float = 30.0
    friction_mu: float = 0.6
    torque_limit_n_m: float = 150.0
    weights: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)

    def __post_init__(self) -> None:
        nonnegative("normal_force_min_n", self.normal_force_min_n)
        positive("friction_mu", self.friction_mu)
        positive("torque_limit_n_m", self.torque_limit_n_m)
        w = np.asarray(self.weights, dtype=float)
        if w.shape != (4,) or not np.all(np.isfinite(w)) or np.any(w <= 0):
            raise ParameterError(f"weights={self.weights!r} must be four positive numbers")


def feasible_set(dec: Decoupling, limits: PointFootLimits) -> FeasibleSet:
    """Return the polytope ``G v <= h`` of output accelerations the point foot can carry."""
    Rg, Ro = dec.reaction_gain, dec.reaction_offset
    mu, fmin, umax = limits.friction_mu, limits.normal_force_min_n, limits.torque_limit_n_m
    G = np.vstack(
        [
            -Rg[1],
            Rg[0] - mu * Rg[1],
            -Rg[0] - mu * Rg[1],
            dec.torque_gain,
            -dec.torque_gain,
        ]
    )
    h = np.concatenate(
        [
            [Ro[1] - fmin, -(Ro[0] - mu * Ro[1]), Ro[0] + mu * Ro[1]],
            umax - dec.torque_offset,
            umax + dec.torque_offset,
        ]
    )
    return FeasibleSet(G, h, ROW_NAMES, n_contact=3)


def project_outputs(dec: Decoupling, limits: PointFootLimits, v_cmd) -> Projection:
    """Project the commanded output accelerations on the point-foot set."""
    return project_acceleration(feasible_set(dec, limits), v_cmd, limits.weights)
