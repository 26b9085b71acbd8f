r"""Contact-feasible projection of a commanded joint acceleration (issue 12, item 5).

In single support with the stance foot flat and fixed (the 6-DOF stance model of
:class:`twistwalk.model.Biped`), at a measured state ``(q, v)`` the ground
reaction ``ρ = (F_x, F_z, M_y)`` on the stance foot and the joint torques are
*affine* in the joint acceleration ``a = q̈``:

.. math::

    ρ(a) = ρ_0 + R\,a, \qquad Γ(a) = D\,a + C + G .

:func:`contact_affine_map` builds this map exactly (no finite differences):
``ρ_0`` is the reaction at ``a = 0`` (RNEA), the force rows of ``R`` are
``m J_com`` (momentum of the moving bodies; the stance foot is at rest), its
moment row is ``D[0, :]`` (the foot's balance: the ground's moment about the
ankle is the ankle torque plus the constant moment of the foot's weight);
``D``, ``C + G`` come from :meth:`Biped.stance_dynamics`.

External hip force
------------------
A force ``F = (F_x, F_z)`` on the hip (the push) that the controller does not
measure enters in one of two readings (``ContactLimits.push_model``):

``"torques_held"`` (default: what the pre-feedback (9) does within a control step)
    the torques ``Γ(a)`` stay as computed, so the push changes the acceleration
    into ``a + D^{-1} J^T F`` (``J`` the hip Jacobian) and the ground carries
    ``ρ = ρ(a) + K F`` with

    .. math::

        K = R\,D^{-1}J^T - E, \qquad
        E = \begin{pmatrix} 1 & 0 \\ 0 & 1 \\ z_h - h & -x_h \end{pmatrix},

    ``(x_h, z_h)`` the hip and ``(0, h)`` the ankle (momentum balance of the
    whole robot: the push supplies part of the force, and has a moment about
    the ankle). The moment row of ``K`` is zero to rounding: the foot's own
    balance says that the ground's moment about the ankle is the ankle torque,
    which the push does not change. Measured on the default reference at
    t = 0.2 s: ``K ≈ [[-0.010, -0.105], [-0.017, -0.755], [0, 0]]``, so a 50 N
    push changes the ground's F_x by only 0.5 N: with the torques held, the push
    accelerates the body instead of loading the foot (an inverted pendulum
    with its mass at the hip would give exactly 0).
``"acceleration_held"``
    the acceleration ``a`` is realised whatever the push (a stiff joint servo,
    or the quasi-static reading of the issue's ``h F_x``): ``ρ = ρ(a) - E F``,
    the foot carries the whole push and its moment ``(z_h - h) F_x`` about the
    ankle. Far more conservative (about 37 N m for 50 N at the hip).

Feasible set
------------
All rows are affine inequalities ``G a <= h`` (:class:`FeasibleSet`), in this order:

``normal_force``
    ``F_z >= F_min`` (default 10 N, the gait specification's
    ``GaitOptions.min_normal_force_N``).
``zmp_toe``, ``zmp_heel``
    ``heel + m <= x_zmp <= toe - m`` with ``x_zmp = -(M_y + h F_x)/F_z``, written
    as ``-(M_y + h F_x) - (toe - m) F_z <= 0`` and ``(M_y + h F_x) + (heel + m) F_z
    <= 0`` (multiplied by ``F_z``, valid because the first row keeps ``F_z > 0``);
    divided by the sole length so that the row is in newtons like the others.
``friction_forward``, ``friction_backward``
    ``±F_x - μ F_z <= 0``. Default ``μ = 0.5``, the design friction
    :data:`twistwalk.model.DESIGN_FRICTION` that the gait was optimised for (the
    simulator's 0.7 leaves the difference as a margin).
``torque_max_<joint>``, ``torque_min_<joint>``
    ``|Γ_i| <= τ_i`` (URDF limits, 150 N m), in :data:`STANCE_JOINTS` order.

With a bound ``|F_x| <= B_x``, ``|F_z| <= B_z`` of the hip force
(``ContactLimits.external_hip_force_bound_N``) every contact row ``α·ρ <= c``
must hold for every such ``F``: ``α·ρ(a) + max_F α·P F <= c`` (``P`` = ``K`` or
``-E``), and the max over the box is ``Σ_j |(α P)_j| B_j``: the exact robust counterpart, which only
lowers the right-hand side. The torque rows do not depend on ``F``.

Balance barrier (optional)
--------------------------
:class:`DcmBarrier` adds two rows that keep the divergent component of motion
(capture point) ``ξ = x_c + ẋ_c / ω`` of the centre of mass near the reference's
``ξ^d`` (``x_c`` horizontal, ``ω = sqrt(g / z_c)``): with ``e = ξ - ξ^d``, the rows
``ė <= k (β - e)`` and ``-ė <= k (β + e)`` (a control barrier function of the band
``|e| <= β``: inside it the error may grow at most at ``k`` times its distance to
the edge; outside it must shrink at least at ``k`` times its distance). ``ė =
ẋ_c + ẍ_c / ω - ξ̇^d`` is affine in ``a`` since ``m ẍ_c = F_x = ρ_0,x + R_0 a``:
``R_0 a <= m ω (k (β - e) - ẋ_c + ξ̇^d) - ρ_0,x`` and the mirror row (newtons, as
the contact rows; :func:`dcm_barrier_rows`). They are not made robust to the push.
Like the other rows they assume the flat stance foot at rest; the walking controller
leaves them out during a landing's resolution and while the stance foot's corners
move (:class:`twistwalk.control.walking.WalkingController`).
The rows bind only when the joints' errors would move the centre of mass faster
than the stance foot can carry: the projection then lets the other joints converge
no faster than the balance allows. When they cannot be met together with the
contact and torque rows (no projection onto the set with them) they are dropped for
that call (status ``BALANCE_RELAXED``), so the barrier never makes a feasible command infeasible.

Projection and solver
---------------------
:func:`project_acceleration` and its result :class:`Projection` live in
:mod:`twistwalk.control.projection` (weights, least violation, DAQP), re-exported here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from twistwalk.control._checks import finite_array, fmt, nonnegative, real
from twistwalk.control.projection import (
    _LEAST_VIOLATION_REG as _LEAST_VIOLATION_REG,
)
from twistwalk.control.projection import (
    DEFAULT_WEIGHTS,
    PROJECTION_STATUS_MESSAGES,
    Projection,
    ProjectionStatus,
    project_acceleration,
)
from twistwalk.control.projection import _check_weights as _check_weights
from twistwalk.control.projection import _least_violation as _least_violation
from twistwalk.control.projection import _solve as _solve
from twistwalk.errors import ParameterError, ShapeError
from twistwalk.model.biped import StanceReaction
from twistwalk.model.conventions import STANCE_JOINTS, check_side, stance_to_urdf_matrix
from twistwalk.model.impact import DESIGN_FRICTION
from twistwalk.robots.description import HIP_POINT

if TYPE_CHECKING:
    from twistwalk.model.biped import Biped

__all__ = [
    "CONTACT_ROWS",
    "DCM_ROWS",
    "DEFAULT_DCM_BAND_M",
    "DEFAULT_DCM_RATE_1_S",
    "DEFAULT_MIN_NORMAL_FORCE_N",
    "DEFAULT_WEIGHTS",
    "DEFAULT_ZMP_MARGIN_M",
    "PROJECTION_STATUS_MESSAGES",
    "PUSH_MODELS",
    "ContactAffineMap",
    "ContactLimits",
    "DcmBarrier",
    "FeasibleProjector",
    "FeasibleSet",
    "Projection",
    "ProjectionStatus",
    "com_x_state",
    "contact_affine_map",
    "dcm_barrier_rows",
    "dcm_omega_1_s",
    "feasible_set",
    "project_acceleration",
]

#: The gait specification's lower bound of the stance normal force (N).
DEFAULT_MIN_NORMAL_FORCE_N = 10.0
#: ZMP margin from the heel and the toe (m), the gait's and the remedy's.
DEFAULT_ZMP_MARGIN_M = 0.01
#: Readings of an unmeasured hip force (module docstring: external hip force).
PUSH_MODELS = ("torques_held", "acceleration_held")
#: Names of the contact rows of a :class:`FeasibleSet`, in order.
CONTACT_ROWS = ("normal_force", "zmp_toe", "zmp_heel", "friction_forward", "friction_backward")
_TORQUE_ROWS = tuple(f"torque_max_{j}" for j in STANCE_JOINTS) + tuple(
    f"torque_min_{j}" for j in STANCE_JOINTS
)
#: Names of the balance barrier's rows (:func:`dcm_barrier_rows`), in order.
DCM_ROWS = ("dcm_max", "dcm_min")
#: Half-width β of the capture-point band of :class:`DcmBarrier` (m). Measured choice
#: (docs/walking-laws.md): with (β, k) = (0.02 m, 30/s) the featured controller walks
#: from every initial error 0.02-0.1 rad and the pushed default still settles within
#: T^d; a tilt of the capture-limit 0.053 rad moves ξ by about 0.039 m (z_c = 0.735 m).
DEFAULT_DCM_BAND_M = 0.02
#: Rate k of the barrier (1/s); k β = 0.6 m/s is the largest growth rate of |ξ - ξ^d|
#: allowed at ξ = ξ^d.
DEFAULT_DCM_RATE_1_S = 30.0


@dataclass(frozen=True)
class ContactLimits:
    """What the stance foot can carry (module docstring: feasible set).

    Attributes
    ----------
    min_normal_force_N : float
        Lower bound of F_z (N), ``>= 0``.
    friction_coefficient : float
        μ of ``|F_x| <= μ F_z``, ``> 0``.
    zmp_margin_m : float
        Margin of the ZMP from the heel and the toe (m), ``>= 0`` and less than
        half the sole length (checked against the biped by :func:`feasible_set`).
    external_hip_force_bound_N : tuple of float
        ``(B_x, B_z) >= 0``: the rows hold for every hip force with
        ``|F_x| <= B_x``, ``|F_z| <= B_z`` (N); ``(0, 0)``: no push assumed.
    push_model : {'torques_held', 'acceleration_held'}
        How an unmeasured hip force reaches the ground (module docstring).
    """

    min_normal_force_N: float = DEFAULT_MIN_NORMAL_FORCE_N
    friction_coefficient: float = DESIGN_FRICTION
    zmp_margin_m: float = DEFAULT_ZMP_MARGIN_M
    external_hip_force_bound_N: tuple[float, float] = (0.0, 0.0)
    push_model: str = "torques_held"

    def __post_init__(self) -> None:
        if self.push_model not in PUSH_MODELS:
            raise ParameterError(
                f"push_model={self.push_model!r} must be one of {list(PUSH_MODELS)}"
            )
        object.__setattr__(
            self, "min_normal_force_N", nonnegative("min_normal_force_N", self.min_normal_force_N)
        )
        mu = real("friction_coefficient", self.friction_coefficient)
        if not (math.isfinite(mu) and mu > 0.0):
            raise ParameterError(
                f"friction_coefficient={fmt(mu)} violates 0 < friction_coefficient < inf"
            )
        object.__setattr__(self, "friction_coefficient", mu)
        object.__setattr__(self, "zmp_margin_m", nonnegative("zmp_margin_m", self.zmp_margin_m))
        bound = finite_array("external_hip_force_bound_N", self.external_hip_force_bound_N)
        if bound.shape != (2,) or np.any(bound < 0.0):
            raise ParameterError(
                f"external_hip_force_bound_N={bound.tolist()} must be two bounds "
                "(B_x, B_z) >= 0 (N)"
            )
        object.__setattr__(self, "external_hip_force_bound_N", (float(bound[0]), float(bound[1])))


def _vector6(name: str, value: object) -> np.ndarray:
    arr = finite_array(name, value)
    if arr.shape != (6,):
        raise ShapeError(f"{name} has shape {arr.shape}, expected (6,)")
    return arr


@dataclass(frozen=True)
class ContactAffineMap:
    """Affine maps of the acceleration at one stance state (module docstring).

    Attributes
    ----------
    stance : str
        The stance leg.
    reaction_offset : np.ndarray
        ``ρ_0 = (F_x, F_z, M_y)`` at ``a = 0`` (N, N, N m about the ankle), shape (3,).
    reaction_matrix : np.ndarray
        ``R``, shape (3, 6): ``ρ(a) = ρ_0 + R a``.
    mass_matrix : np.ndarray
        ``D``, shape (6, 6).
    torque_offset : np.ndarray
        ``C + G`` (N m), shape (6,): ``Γ(a) = D a + C + G``.
    push_matrix : np.ndarray
        ``K``, shape (3, 2): extra reaction ``K F`` of an unmeasured hip force F
        with the torques held.
    push_matrix_acceleration_held : np.ndarray
        ``-E``, shape (3, 2): the same with the acceleration held.
    sole_depth_m, heel_x_m, toe_x_m : float
        The sole geometry (ankle height h, heel and toe x).
    """

    stance: str
    reaction_offset: np.ndarray
    reaction_matrix: np.ndarray
    mass_matrix: np.ndarray
    torque_offset: np.ndarray
    push_matrix: np.ndarray
    push_matrix_acceleration_held: np.ndarray
    sole_depth_m: float
    heel_x_m: float
    toe_x_m: float

    def __post_init__(self) -> None:
        shapes = {
            "reaction_offset": (3,),
            "reaction_matrix": (3, 6),
            "mass_matrix": (6, 6),
            "torque_offset": (6,),
            "push_matrix": (3, 2),
            "push_matrix_acceleration_held": (3, 2),
        }
        for name, shape in shapes.items():
            arr = finite_array(name, getattr(self, name))
            if arr.shape != shape:
                raise ShapeError(f"{name} has shape {arr.shape}, expected {shape}")
            arr = arr.copy()
            arr.flags.writeable = False
            object.__setattr__(self, name, arr)

    def push(self, push_model: str = "torques_held") -> np.ndarray:
        """Return the push matrix of ``push_model`` (``K`` or ``-E``), shape (3, 2)."""
        if push_model not in PUSH_MODELS:
            raise ParameterError(f"push_model={push_model!r} must be one of {list(PUSH_MODELS)}")
        return (
            self.push_matrix if push_model == "torques_held" else self.push_matrix_acceleration_held
        )

    def reaction_vector(
        self, a: object, hip_force_N: object = (0.0, 0.0), push_model: str = "torques_held"
    ) -> np.ndarray:
        """``(F_x, F_z, M_y)`` for acceleration ``a`` (and an unmeasured hip force)."""
        F = finite_array("hip_force_N", hip_force_N)
        if F.shape != (2,):
            raise ShapeError(f"hip_force_N has shape {F.shape}, expected (2,)")
        return (
            self.reaction_offset
            + self.reaction_matrix @ _vector6("a", a)
            + self.push(push_model) @ F
        )

    def reaction(
        self, a: object, hip_force_N: object = (0.0, 0.0), push_model: str = "torques_held"
    ) -> StanceReaction:
        """Return the :class:`StanceReaction` (with ZMP) predicted for ``a``."""
        fx, fz, my = (float(x) for x in self.reaction_vector(a, hip_force_N, push_model))
        zmp = -(my + self.sole_depth_m * fx) / fz if fz != 0.0 else float("nan")
        return StanceReaction(force_x_N=fx, force_z_N=fz, moment_y_ankle_Nm=my, zmp_x_m=zmp)

    def torque(self, a: object) -> np.ndarray:
        """Joint torques ``D a + C + G`` (N m, stance order)."""
        return self.mass_matrix @ _vector6("a", a) + self.torque_offset


def contact_affine_map(
    biped: Biped, q: object, v: object, stance: str = "left"
) -> ContactAffineMap:
    """Build the exact affine maps of the reaction and the torques at ``(q, v)``.

    ``ρ_0`` is :meth:`Biped.stance_reaction` at ``a = 0``; the linear part is
    derived from the model: the force rows are ``m J_com`` (momentum balance of
    the moving bodies, the stance foot being at rest) and the moment row is
    ``D[0, :]`` (the ground's moment about the ankle is the ankle torque, up to
    the constant moment of the foot's weight). The tests compare it with
    Pinocchio's reaction (RNEA) at random accelerations.

    Parameters
    ----------
    biped : Biped
        The robot.
    q, v : array_like, shape (6,)
        Measured stance coordinates (rad) and rates (rad/s).
    stance : {'left', 'right'}
        The stance leg.
    """
    stance = check_side(stance)
    q = _vector6("q", q)
    v = _vector6("v", v)
    r = biped.stance_reaction(q, v, np.zeros(6), stance)
    r0 = np.array([r.force_x_N, r.force_z_N, r.moment_y_ankle_Nm])
    D, C, G = biped.stance_dynamics(q, v, stance)
    m, d = biped.stance_models[stance], biped.stance_datas[stance]
    J_com = pin.jacobianCenterOfMass(m, d, q)
    R = np.vstack([pin.computeTotalMass(m) * J_com[[0, 2]], D[0]])
    hip_id = m.getFrameId(HIP_POINT)
    J_hip = pin.computeFrameJacobian(m, d, q, hip_id, pin.LOCAL_WORLD_ALIGNED)[[0, 2], :]
    pin.updateFramePlacement(m, d, hip_id)
    x_h, z_h = d.oMf[hip_id].translation[[0, 2]]
    E = np.array([[1.0, 0.0], [0.0, 1.0], [z_h - biped.sole_depth_m, -x_h]])
    K = R @ np.linalg.solve(D, J_hip.T) - E
    return ContactAffineMap(
        stance=stance,
        reaction_offset=r0,
        reaction_matrix=R,
        mass_matrix=D,
        torque_offset=C + G,
        push_matrix=K,
        push_matrix_acceleration_held=-E,
        sole_depth_m=biped.sole_depth_m,
        heel_x_m=biped.heel_x_m,
        toe_x_m=biped.toe_x_m,
    )


@dataclass(frozen=True)
class FeasibleSet:
    """The polytope ``{a : G a <= h}`` of accelerations the stance foot can carry.

    Attributes
    ----------
    G : np.ndarray
        Shape (m, n) (n = 6 for the stance model).
    h : np.ndarray
        Shape (m,).
    names : tuple of str
        One name per row (module docstring: contact rows then torque rows).
    n_contact : int
        The first ``n_contact`` rows are contact rows (slackened when the set is
        empty); the others are hard.
    """

    G: np.ndarray
    h: np.ndarray
    names: tuple[str, ...]
    n_contact: int

    def __post_init__(self) -> None:
        G = finite_array("G", self.G)
        h = finite_array("h", self.h)
        if G.ndim != 2 or G.shape[0] < 1 or G.shape[1] < 1:
            raise ShapeError(f"G has shape {G.shape}, expected (m, n) with m, n >= 1")
        if h.shape != (G.shape[0],):
            raise ShapeError(f"h has shape {h.shape}, expected ({G.shape[0]},) (one per row of G)")
        names = tuple(str(s) for s in self.names)
        if len(names) != G.shape[0]:
            raise ShapeError(f"names has {len(names)} entries, expected {G.shape[0]}")
        n_contact = int(self.n_contact)
        if not 0 <= n_contact <= G.shape[0]:
            raise ParameterError(f"n_contact={n_contact} violates 0 <= n_contact <= {G.shape[0]}")
        for name, arr in (("G", G), ("h", h)):
            arr = arr.copy()
            arr.flags.writeable = False
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "names", names)
        object.__setattr__(self, "n_contact", n_contact)

    def residual(self, a: object) -> np.ndarray:
        """``G a - h`` (<= 0 where the row holds)."""
        a = finite_array("a", a)
        if a.shape != (self.G.shape[1],):
            raise ShapeError(f"a has shape {a.shape}, expected ({self.G.shape[1]},)")
        return self.G @ a - self.h

    def shifted(self, offset: object) -> FeasibleSet:
        """Return the same set in ``u = a - offset`` (e.g. offset = the reference ẋ2^d)."""
        off = finite_array("offset", offset)
        if off.shape != (self.G.shape[1],):
            raise ShapeError(f"offset has shape {off.shape}, expected ({self.G.shape[1]},)")
        return FeasibleSet(self.G, self.h - self.G @ off, self.names, self.n_contact)


def _torque_limits_stance(biped: Biped, stance: str) -> np.ndarray:
    return np.abs(stance_to_urdf_matrix(stance)).T @ biped.torque_limit_Nm


def feasible_set(
    biped: Biped, amap: ContactAffineMap, limits: ContactLimits | None = None
) -> FeasibleSet:
    """Rows ``G a <= h`` of the contact and torque constraints (module docstring).

    Raises
    ------
    ParameterError
        If ``limits.zmp_margin_m`` is not less than half the sole length.
    """
    lim = ContactLimits() if limits is None else limits
    heel, toe, h = amap.heel_x_m, amap.toe_x_m, amap.sole_depth_m
    length = toe - heel
    m = lim.zmp_margin_m
    if not m < 0.5 * length:
        raise ParameterError(
            f"zmp_margin_m={fmt(m)} must be less than half the sole length {fmt(0.5 * length)} m"
        )
    mu = lim.friction_coefficient
    # rows alpha . (Fx, Fz, My) <= c, contact rows in newtons
    alpha = np.array(
        [
            [0.0, -1.0, 0.0],
            [-h / length, -(toe - m) / length, -1.0 / length],
            [h / length, (heel + m) / length, 1.0 / length],
            [1.0, -mu, 0.0],
            [-1.0, -mu, 0.0],
        ]
    )
    c = np.array([-lim.min_normal_force_N, 0.0, 0.0, 0.0, 0.0])
    push = amap.push(lim.push_model)
    robust = np.abs(alpha @ push) @ np.asarray(lim.external_hip_force_bound_N)
    G_c = alpha @ amap.reaction_matrix
    h_c = c - alpha @ amap.reaction_offset - robust
    tau = _torque_limits_stance(biped, amap.stance)
    D, b = amap.mass_matrix, amap.torque_offset
    G = np.vstack([G_c, D, -D])
    hv = np.concatenate([h_c, tau - b, tau + b])
    return FeasibleSet(G=G, h=hv, names=CONTACT_ROWS + _TORQUE_ROWS, n_contact=len(CONTACT_ROWS))


@dataclass(frozen=True)
class DcmBarrier:
    """The balance barrier's constants (module docstring: balance barrier).

    Attributes
    ----------
    omega_1_s : float
        ``ω = sqrt(g / z_c)`` of the capture point (1/s), ``> 0``
        (:func:`dcm_omega_1_s` of the reference).
    band_m : float
        Half-width ``β`` of the band ``|ξ - ξ^d| <= β`` (m), ``> 0``.
    rate_1_s : float
        Rate ``k`` of the barrier (1/s), ``> 0``.
    """

    omega_1_s: float
    band_m: float = DEFAULT_DCM_BAND_M
    rate_1_s: float = DEFAULT_DCM_RATE_1_S

    def __post_init__(self) -> None:
        for name in ("omega_1_s", "band_m", "rate_1_s"):
            value = real(name, getattr(self, name))
            if not (math.isfinite(value) and value > 0.0):
                raise ParameterError(f"{name}={fmt(value)} must be a finite number > 0")
            object.__setattr__(self, name, value)


def com_x_state(
    biped: Biped, q: object, v: object, a: object, stance: str = "left"
) -> tuple[float, float, float, float]:
    """Horizontal centre of mass of the stance model: ``(x_c, ẋ_c, ẍ_c, m)`` (m, m/s, m/s², kg).

    Pinocchio's ``centerOfMass`` at ``(q, v, a)`` (stance frame: the stance ankle at
    x = 0), and the total mass ``m`` (the stance foot, fixed, carries none of it).
    """
    stance = check_side(stance)
    m, d = biped.stance_models[stance], biped.stance_datas[stance]
    pin.centerOfMass(m, d, _vector6("q", q), _vector6("v", v), _vector6("a", a))
    return (
        float(d.com[0][0]),
        float(d.vcom[0][0]),
        float(d.acom[0][0]),
        float(pin.computeTotalMass(m)),
    )


def dcm_omega_1_s(biped: Biped, reference: object) -> float:
    """Return the capture point's ``ω = sqrt(g / z̄_c)`` (1/s) along ``reference``.

    ``z̄_c`` is the mean height of the stance model's centre of mass (every body but
    the stance foot) over the reference's knots (stance frame, sole at z = 0).
    """
    from twistwalk.model.biped import GRAVITY_M_S2

    stance = check_side(reference.stance)  # type: ignore[attr-defined]
    m, d = biped.stance_models[stance], biped.stance_datas[stance]
    z = [float(pin.centerOfMass(m, d, np.asarray(qk, dtype=float))[2])
         for qk in reference.q]  # type: ignore[attr-defined]  # fmt: skip
    return math.sqrt(GRAVITY_M_S2 / float(np.mean(z)))


def dcm_barrier_rows(
    amap: ContactAffineMap,
    com_x_m: float,
    com_vx_m_s: float,
    xi_ref_m: float,
    xi_dot_ref_m_s: float,
    mass_kg: float,
    barrier: DcmBarrier,
) -> tuple[np.ndarray, np.ndarray]:
    """Return the two rows ``G a <= h`` of the balance barrier (module docstring), in newtons.

    Parameters
    ----------
    amap : ContactAffineMap
        The affine map at the measured state (its ``F_x`` row is ``m ẍ_c``).
    com_x_m, com_vx_m_s : float
        Measured ``x_c``, ``ẋ_c`` (:func:`com_x_state`).
    xi_ref_m, xi_dot_ref_m_s : float
        The reference's ``ξ^d = x_c^d + ẋ_c^d / ω`` and ``ξ̇^d = ẋ_c^d + ẍ_c^d / ω``.
    mass_kg : float
        ``m`` of the stance model.
    barrier : DcmBarrier
        ``ω``, ``β``, ``k``.

    Returns
    -------
    G : numpy.ndarray
        Shape (2, 6): ``(R_0, -R_0)``.
    h : numpy.ndarray
        Shape (2,).
    """
    w, k, beta = barrier.omega_1_s, barrier.rate_1_s, barrier.band_m
    e = com_x_m + com_vx_m_s / w - xi_ref_m
    r0 = amap.reaction_matrix[0]
    f0 = float(amap.reaction_offset[0])
    mw = mass_kg * w
    h_max = mw * (k * (beta - e) - com_vx_m_s + xi_dot_ref_m_s) - f0
    h_min = mw * (k * (beta + e) + com_vx_m_s - xi_dot_ref_m_s) + f0
    return np.vstack([r0, -r0]), np.array([h_max, h_min])


class FeasibleProjector:
    """Per-control-step projection at the measured state (for the walking controller).

    Parameters
    ----------
    biped : Biped
        The robot.
    limits : ContactLimits, optional
        What the foot can carry (default :class:`ContactLimits`).
    weights : array_like, shape (6,), optional
        Projection weights, stance order (default :data:`DEFAULT_WEIGHTS`).
    """

    def __init__(
        self,
        biped: Biped,
        limits: ContactLimits | None = None,
        weights: object = DEFAULT_WEIGHTS,
    ) -> None:
        self.biped = biped
        self.limits = ContactLimits() if limits is None else limits
        if not isinstance(self.limits, ContactLimits):
            raise ParameterError(
                f"limits={self.limits!r} must be a ContactLimits (or None for the defaults)"
            )
        self.weights = _check_weights(weights, 6)
        half = 0.5 * (biped.toe_x_m - biped.heel_x_m)
        if not self.limits.zmp_margin_m < half:
            raise ParameterError(
                f"zmp_margin_m={fmt(self.limits.zmp_margin_m)} must be less than half the sole "
                f"length {fmt(half)} m"
            )

    def feasible_set(
        self, q: object, v: object, stance: str = "left"
    ) -> tuple[ContactAffineMap, FeasibleSet]:
        """Return the affine map and the set at ``(q, v)``."""
        amap = contact_affine_map(self.biped, q, v, stance)
        return amap, feasible_set(self.biped, amap, self.limits)

    def project(self, q: object, v: object, a_cmd: object, stance: str = "left") -> Projection:
        """Project ``a_cmd`` at the measured ``(q, v)``; the result carries the predicted ZMP."""
        amap, fset = self.feasible_set(q, v, stance)
        out = project_acceleration(fset, a_cmd, self.weights)
        r = amap.reaction(out.acceleration)
        margin = min(r.zmp_x_m - amap.heel_x_m, amap.toe_x_m - r.zmp_x_m)
        return replace(out, reaction=r, zmp_margin_m=float(margin))

    def project_balanced(
        self,
        q: object,
        v: object,
        a_cmd: object,
        stance: str,
        barrier: DcmBarrier,
        xi_ref_m: float,
        xi_dot_ref_m_s: float,
    ) -> tuple[Projection, bool]:
        """Project ``a_cmd`` onto the set with the balance barrier's rows (module docstring).

        Returns ``(projection, relaxed)``: ``relaxed`` is True when the set with the
        barrier gave no projection (empty, or the solver failed on it) and the
        projection is onto the contact-feasible set alone (the controller logs it as
        ``BALANCE_RELAXED``).
        """
        amap, fset = self.feasible_set(q, v, stance)
        x, vx, _, mass = com_x_state(self.biped, q, v, np.zeros(6), stance)
        G_b, h_b = dcm_barrier_rows(amap, x, vx, xi_ref_m, xi_dot_ref_m_s, mass, barrier)
        full = FeasibleSet(
            np.vstack([fset.G, G_b]),
            np.concatenate([fset.h, h_b]),
            fset.names + DCM_ROWS,
            fset.n_contact,
        )
        out = project_acceleration(full, a_cmd, self.weights)
        relaxed = not out.feasible  # INFEASIBLE or SOLVER_FAILED with the barrier's rows
        if relaxed:
            out = project_acceleration(fset, a_cmd, self.weights)
        r = amap.reaction(out.acceleration)
        margin = min(r.zmp_x_m - amap.heel_x_m, amap.toe_x_m - r.zmp_x_m)
        return replace(out, reaction=r, zmp_margin_m=float(margin)), relaxed
