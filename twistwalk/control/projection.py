r"""Projection of a commanded acceleration onto a feasible set ``G a <= h`` (the QP).

Split out of :mod:`twistwalk.control.feasible`, which builds the set (contact,
torque and balance rows) and re-exports every name here.

Projection
----------
``a' = argmin Σ_i w_i (a_i - a_cmd,i)^2`` over the set (:func:`project_acceleration`).
Default weights ``w = (1, 10, 10, 100, 100, 100)`` (:data:`DEFAULT_WEIGHTS`):
the stance ankle gives way first (it is the joint that moves the ZMP most
directly, and a small error there tilts the whole body slowly), then the stance
knee and hip (stance leg and torso), and the swing leg last (its error spoils
the foot clearance and the landing).

A command already inside the set is returned unchanged, bit for bit (status
``UNCHANGED``; no QP is solved). When the set is empty the result says so
(status ``INFEASIBLE``, never a silent fallback) and carries a least-violation
acceleration: torque rows stay hard (they can always be met, since ``D`` is
invertible); the contact rows get slacks ``s`` (N), first minimising ``Σ s^2``
(with a 1e-9 weighted-distance regularisation), then, with the contact rows
relaxed by those slacks, minimising the weighted distance to the command.

Solver
------
DAQP (dual active-set, dense, Arnström-Bemporad-Axehill 2022): on this 6-variable,
17-row problem it solves in about 9 µs cold (measured on the default reference
at t = 0.2 s with a command 7000 N beyond the set), returns the exact
active-set solution (agreement 1e-13 with other solvers), and reports
infeasibility by its exit flag. Measured on the same problem: ProxQP dense
(proxsuite) 45 µs with a kept workspace and warm start (87 µs new), OSQP 490 µs
and only 1e-9 accurate. A warm start is not needed at that speed. With the
checks and the result object, :func:`project_acceleration` takes about 60 µs
and the affine map plus the set a few hundred µs (Python overhead dominates).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import IntEnum
from types import MappingProxyType
from typing import TYPE_CHECKING

import daqp
import numpy as np

from twistwalk.control._checks import finite_array, fmt
from twistwalk.errors import ParameterError, ShapeError
from twistwalk.model.biped import StanceReaction

if TYPE_CHECKING:
    from twistwalk.control.feasible import FeasibleSet

__all__ = [
    "DEFAULT_WEIGHTS",
    "PROJECTION_STATUS_MESSAGES",
    "Projection",
    "ProjectionStatus",
    "project_acceleration",
]

#: Weights of the projection, stance order: which joints give way first (smallest).
DEFAULT_WEIGHTS = (1.0, 10.0, 10.0, 100.0, 100.0, 100.0)
#: Regularisation of the least-violation stage (weighted distance next to sum of slack^2).
_LEAST_VIOLATION_REG = 1e-9


class ProjectionStatus(IntEnum):
    """Outcome of :func:`project_acceleration` (messages: :data:`PROJECTION_STATUS_MESSAGES`)."""

    UNCHANGED = 0
    PROJECTED = 1
    INFEASIBLE = 2
    SOLVER_FAILED = 3
    BALANCE_RELAXED = 4


#: One sentence per :class:`ProjectionStatus`.
PROJECTION_STATUS_MESSAGES: Mapping[ProjectionStatus, str] = MappingProxyType(
    {
        ProjectionStatus.UNCHANGED: "the commanded acceleration is feasible and returned unchanged",
        ProjectionStatus.PROJECTED: (
            "the commanded acceleration was projected onto the feasible set (weighted least change)"
        ),
        ProjectionStatus.INFEASIBLE: (
            "the feasible set is EMPTY at this state: the returned acceleration keeps the hard "
            "rows (torque limits) and violates the contact rows as little as possible (least sum "
            "of squared slacks, N), then changes the command as little as possible"
        ),
        ProjectionStatus.SOLVER_FAILED: (
            "no answer: the QP solver failed, or even the hard rows (which are never relaxed) are "
            "inconsistent; the commanded acceleration is returned unchanged and is NOT known to "
            "be feasible"
        ),
        ProjectionStatus.BALANCE_RELAXED: (
            "the balance barrier's rows (capture point) could not hold together with the "
            "contact and torque rows: they were dropped for this call, and the command was "
            "projected onto the contact-feasible set alone (or was already inside it)"
        ),
    }
)


@dataclass(frozen=True)
class Projection:
    """Result of a projection of a commanded acceleration.

    Attributes
    ----------
    status : ProjectionStatus
        See :data:`PROJECTION_STATUS_MESSAGES`.
    acceleration : np.ndarray
        The acceleration to apply, shape (n,).
    commanded : np.ndarray
        The commanded acceleration, shape (n,).
    names : tuple of str
        Row names of the set.
    residual : np.ndarray
        ``G a - h`` at the returned acceleration (<= 0: row holds; contact rows in
        N, torque rows in N m).
    active : tuple of str
        Rows with ``residual >= -tol`` (binding or violated), tol = 1e-9 (1 + |h_k|).
    slack : np.ndarray
        Least-violation slacks of the contact rows (N; zeros unless INFEASIBLE).
    solver_exitflag : int
        DAQP's exit flag of the last solve (1: optimal, -1: infeasible; 0: no solve).
    reaction : StanceReaction or None
        Predicted reaction at the returned acceleration, without push (filled by
        :class:`FeasibleProjector`; None from :func:`project_acceleration`).
    zmp_margin_m : float
        Distance of the predicted ZMP from the nearer sole edge (m; nan if unknown).
    weights : np.ndarray
        The weights used.
    """

    status: ProjectionStatus
    acceleration: np.ndarray
    commanded: np.ndarray
    names: tuple[str, ...]
    residual: np.ndarray
    active: tuple[str, ...]
    slack: np.ndarray
    solver_exitflag: int
    reaction: StanceReaction | None = None
    zmp_margin_m: float = float("nan")
    weights: np.ndarray = field(default_factory=lambda: np.ones(0))

    def __post_init__(self) -> None:
        object.__setattr__(self, "status", ProjectionStatus(self.status))
        for name in ("acceleration", "commanded", "residual", "slack", "weights"):
            arr = np.array(getattr(self, name), dtype=float)
            arr.flags.writeable = False
            object.__setattr__(self, name, arr)
        if self.acceleration.shape != self.commanded.shape:
            raise ShapeError(
                f"acceleration has shape {self.acceleration.shape}, commanded "
                f"{self.commanded.shape}: they must agree"
            )
        if self.residual.shape != (len(self.names),):
            raise ShapeError(f"residual has shape {self.residual.shape}, expected one per name")

    @property
    def feasible(self) -> bool:
        """Whether the returned acceleration is inside the set (UNCHANGED or PROJECTED)."""
        return self.status in (ProjectionStatus.UNCHANGED, ProjectionStatus.PROJECTED)

    @property
    def message(self) -> str:
        """The status sentence."""
        return PROJECTION_STATUS_MESSAGES[self.status]

    def describe(self) -> str:
        """Return a one-line log entry: status, message, active rows, largest violation."""
        rows = ", ".join(self.active) if self.active else "none"
        return (
            f"{self.status.name}: {self.message}; active rows: {rows}; "
            f"max violation {fmt(self.max_violation)}"
        )

    @property
    def max_violation(self) -> float:
        """Largest row violation ``max(0, max residual)`` (N or N m)."""
        return float(max(0.0, float(np.max(self.residual))))


def _check_weights(weights: object, n: int) -> np.ndarray:
    w = finite_array("weights", weights)
    if w.shape != (n,):
        raise ShapeError(f"weights has shape {w.shape}, expected ({n},)")
    if np.any(w <= 0.0):
        raise ParameterError(f"weights={w.tolist()} must all be > 0")
    return w


def _solve(H: np.ndarray, f: np.ndarray, A: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, int]:
    m = A.shape[0]
    x, _, exitflag, _ = daqp.solve(
        np.array(H, dtype=float),
        np.array(f, dtype=float),
        np.array(A, dtype=float),
        np.array(b, dtype=float),
        np.full(m, -1e30),
        np.zeros(m, dtype=np.intc),
    )
    return np.asarray(x, dtype=float), int(exitflag)


def _least_violation(
    fset: FeasibleSet, a_cmd: np.ndarray, w: np.ndarray
) -> tuple[np.ndarray, np.ndarray, int]:
    """Two-stage least-violation acceleration (module docstring); returns (a, slack, flag)."""
    n, nc = a_cmd.size, fset.n_contact
    G, h = fset.G, fset.h
    H1 = np.diag(np.concatenate([2.0 * _LEAST_VIOLATION_REG * w, 2.0 * np.ones(nc)]))
    f1 = np.concatenate([-2.0 * _LEAST_VIOLATION_REG * w * a_cmd, np.zeros(nc)])
    A1 = np.zeros((G.shape[0], n + nc))
    A1[:, :n] = G
    A1[:nc, n:] = -np.eye(nc)
    z, flag = _solve(H1, f1, A1, h)
    if flag != 1:
        return a_cmd.copy(), np.zeros(nc), flag
    a1 = z[:n]
    slack = np.maximum(0.0, G[:nc] @ a1 - h[:nc])
    relaxed = h.copy()
    relaxed[:nc] += slack + 1e-7 * (1.0 + np.abs(h[:nc]))
    a2, flag2 = _solve(np.diag(2.0 * w), -2.0 * w * a_cmd, G, relaxed)
    if flag2 == 1:
        return a2, np.maximum(0.0, G[:nc] @ a2 - h[:nc]), flag2
    return a1, slack, flag


def project_acceleration(
    fset: FeasibleSet, a_cmd: object, weights: object = DEFAULT_WEIGHTS
) -> Projection:
    """Project ``a_cmd`` onto ``fset``: ``argmin Σ w_i (a_i - a_cmd,i)^2`` s.t. ``G a <= h``.

    Parameters
    ----------
    fset : FeasibleSet
        The polytope (in whatever variable: acceleration, or u after ``shifted``).
    a_cmd : array_like, shape (n,)
        The commanded value.
    weights : array_like, shape (n,)
        Positive weights; the smallest gives way first.

    Returns
    -------
    Projection
        UNCHANGED (``a_cmd`` satisfies every row exactly: returned as is),
        PROJECTED, INFEASIBLE (least-violation answer) or SOLVER_FAILED.
    """
    n = fset.G.shape[1]
    a_cmd = finite_array("a_cmd", a_cmd)
    if a_cmd.shape != (n,):
        raise ShapeError(f"a_cmd has shape {a_cmd.shape}, expected ({n},)")
    w = _check_weights(weights, n)
    nc = fset.n_contact
    flag = 0
    slack = np.zeros(nc)
    if np.all(fset.G @ a_cmd <= fset.h):
        status, a = ProjectionStatus.UNCHANGED, a_cmd.copy()
    else:
        a, flag = _solve(np.diag(2.0 * w), -2.0 * w * a_cmd, fset.G, fset.h)
        if flag == 1:
            status = ProjectionStatus.PROJECTED
        elif flag == -1:
            status = ProjectionStatus.INFEASIBLE
            a, slack, flag = _least_violation(fset, a_cmd, w)
            if flag != 1:
                status = ProjectionStatus.SOLVER_FAILED
        else:
            status, a = ProjectionStatus.SOLVER_FAILED, a_cmd.copy()
    res = fset.G @ a - fset.h
    tol = 1e-9 * (1.0 + np.abs(fset.h))
    active = tuple(name for name, r, t in zip(fset.names, res, tol, strict=True) if r >= -t)
    return Projection(
        status=status,
        acceleration=a,
        commanded=a_cmd,
        names=fset.names,
        residual=res,
        active=active,
        slack=slack,
        solver_exitflag=flag,
        weights=w,
    )
