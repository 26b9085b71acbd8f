"""The compiled controller's records: :class:`PlanarChain`, :class:`CtlModel`, :class:`CtlState`.

NamedTuples of numpy arrays and scalars (as the simulator's
:mod:`twistwalk.sim._kernels.layout`), built by :mod:`twistwalk.control.compiled`.

:func:`borrowed` gives a kernel its records without reference counting: numba
counts the references of every array of a record that a (non-inlined) call
receives, with an atomic increment and decrement of its owner each (measured:
some 0.9 us a call for the controller's two records, about sixty arrays); arrays
without an owner are not counted.
"""

from __future__ import annotations

from enum import IntEnum
from typing import NamedTuple

import numpy as np
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

__all__ = ["Col", "CtlModel", "CtlState", "Flag", "N_COLS", "PlanarChain", "borrowed"]


class PlanarChain(NamedTuple):
    """Constants of a planar (x-z, pitch about +y) kinematic tree, one row per column.

    ``parent[j]`` (-1: the world), ``kind[j]`` (0 PX, 1 PZ, 2 RY),
    ``placement_xz[j]`` (a pure translation in the parent's frame), the body
    carried by column ``j`` (``mass_kg[j]``, CoM ``lever_xz[j]`` in the joint
    frame, ``inertia_yy[j]`` about the CoM; zero on the inner columns of a
    composite root), ``support[j, k]`` (1 if column ``k`` moves column ``j``),
    and ``gravity_xz``. Points: ``point_col[i]`` and ``point_offset_xz[i]``.
    """

    parent: np.ndarray
    kind: np.ndarray
    placement_xz: np.ndarray
    mass_kg: np.ndarray
    lever_xz: np.ndarray
    inertia_yy: np.ndarray
    support: np.ndarray
    gravity_xz: np.ndarray
    point_col: np.ndarray
    point_offset_xz: np.ndarray


class CtlModel(NamedTuple):
    """Immutable constants of a compiled walking controller.

    ``floating``: the 9-column floating chain, points = (left heel, left toe,
    right heel, right toe). ``stance_left`` / ``stance_right``: the 6-column
    stance chains (point 0 = the hip). ``P[s]``: :func:`stance_to_urdf_matrix`
    of stance ``s`` (0 left, 1 right). ``coeffs``: the reference's quintic
    coefficients (N, 6, 6); ``q_end``, ``v_end`` its last knot. The feasible
    set: ``alpha`` (5, 3) and ``c_rows`` (5,) of the contact rows,
    ``push_bound_N`` (2,), ``push_held_torques`` (the push model),
    ``tau_lim_stance[s]``; ``foot_mass_kg[s]`` and ``foot_com_x_m[s]`` of the
    stance foot (its weight's moment); ``weights`` of the projection, which
    ``compiled_qp`` solves in the kernel (:mod:`.qp`, tolerance ``qp_tol``) or
    leaves to the caller (DAQP). ``mu1``, ``mu2``: the (6,) twisting gains per
    stance joint. ``dcm``: the balance barrier's rows are on, with
    ``dcm_omega_1_s`` (ω), ``dcm_band_m`` (β) and ``dcm_rate_1_s`` (k)
    (:class:`twistwalk.control.feasible.DcmBarrier`).
    """

    floating: PlanarChain
    stance_left: PlanarChain
    stance_right: PlanarChain
    P: np.ndarray
    coeffs: np.ndarray
    q_end: np.ndarray
    v_end: np.ndarray
    epsilon: np.ndarray
    torque_limit_Nm: np.ndarray
    alpha: np.ndarray
    c_rows: np.ndarray
    push_bound_N: np.ndarray
    tau_lim_stance: np.ndarray
    foot_mass_kg: np.ndarray
    foot_com_x_m: np.ndarray
    weights: np.ndarray
    step_time_s: float
    intervals: int
    mu1: np.ndarray
    mu2: np.ndarray
    h_s: float
    law: int
    project: bool
    compiled_qp: bool
    qp_tol: float
    push_held_torques: bool
    rest_speed_m_s: float
    impact_window_s: float
    landing_window_start_s: float
    step_length_m: float
    step_length_tol_m: float
    landing_pitch_max_rad: float
    heel_x_m: float
    sole_depth_m: float
    gravity_m_s2: float
    dcm: bool
    dcm_omega_1_s: float
    dcm_band_m: float
    dcm_rate_1_s: float


class Flag(IntEnum):
    """Entries of :attr:`CtlState.flags`."""

    STANCE = 0  # 0 left, 1 right
    STEPS = 1
    LANDING = 2
    SWING_LEFT_GROUND = 3
    IN_SCUFF = 4
    ZMP_BOUNDED = 5
    INFEASIBLE = 6
    SET_ROWS = 7  # rows of the call's feasible set: 17, or 19 with the balance barrier


class Col(IntEnum):
    """Columns of a log row (the scalar ones; the (6,) blocks follow :data:`BLOCKS`)."""

    TIME = 0
    T_REF = 1
    STANCE = 2
    STEP_INDEX = 3
    IMPACT_PHASE = 4
    ZMP_BOUNDED = 5
    STATUS = 6
    SCUFF = 7
    IMPACT_EVENT = 8
    SCUFF_START = 9


#: (6,) blocks of a log row, in order after the scalar columns.
BLOCKS = ("q", "v", "q_ref", "v_ref", "a_ref", "e1", "e2", "u", "torque_stance_Nm", "saturated")
N_SCALAR = len(Col)
N_COLS = N_SCALAR + 6 * len(BLOCKS)


class CtlState(NamedTuple):
    """Mutable state and work arrays of a compiled controller.

    ``t_impact`` (1,): the reference clock origin; ``flags`` (:class:`Flag`);
    ``work``: D (36), C (6), G (6), feasible set G (19 x 6) and h (19: 17 rows,
    and the balance barrier's 2 when on), the
    command (6); ``tau`` (6,): the URDF torques of the last call; ``row``: the
    call's log row; ``scratch``, ``qp_a``, ``qp_work``: scratch.
    """

    t_impact: np.ndarray
    flags: np.ndarray
    D: np.ndarray
    C: np.ndarray
    G: np.ndarray
    set_G: np.ndarray
    set_h: np.ndarray
    a_cmd: np.ndarray
    tau: np.ndarray
    row: np.ndarray
    scratch: np.ndarray
    qp_a: np.ndarray
    qp_work: np.ndarray


def _borrow(context, builder, ty, val):  # noqa: ANN001, ANN202 (numba's code generation)
    if isinstance(ty, types.Array):
        ary = context.make_array(ty)(context, builder, value=val)
        ary.meminfo = cgutils.get_null_value(ary.meminfo.type)
        ary.parent = cgutils.get_null_value(ary.parent.type)
        return ary._getvalue()
    if isinstance(ty, types.BaseTuple):
        for i, member in enumerate(ty.types):
            item = _borrow(context, builder, member, builder.extract_value(val, i))
            val = builder.insert_value(val, item, i)
    return val


@intrinsic
def borrowed(typingctx, record):  # noqa: ANN001, ANN201 (a numba intrinsic)
    """``record`` (an array, or a tuple / NamedTuple of them and scalars, nested) unowned.

    Its arrays are views of the same memory without an owner (as ``numba.carray``'s), so
    numba counts no references to them or to their views (module docstring). Only for
    records whose memory outlives the kernel that borrows them (its arguments): such a
    view must not be returned or stored beyond the kernel's call.
    """
    del typingctx

    def codegen(context, builder, signature, args):  # noqa: ANN001, ANN202
        return _borrow(context, builder, signature.args[0], args[0])

    return record(record), codegen
