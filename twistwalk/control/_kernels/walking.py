"""Stages of the compiled walking controller (the Python ``WalkingController``'s).

One call (:func:`controller_call`) runs the events (landing, scuff, the landing's
resolution), the measurement, the reference, the twisting law and -- with the
projection on -- the feasible set at the measured state and the test of the
command against it. When the command is feasible (or the projection is off) it
ends the call (:func:`controller_finish`: pre-feedback (9), saturation, log
row); otherwise it returns :data:`NEEDS_PROJECTION` and the caller solves the
QP (DAQP, in Python) and calls :func:`controller_finish` with the result.
Every stage follows the Python reference line by line (same operations in the
same order where it matters): the tests compare the two on a whole walk.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from twistwalk.control._kernels.dynamics import (
    chain_dynamics,
    chain_frames,
    com_x_at_frames,
    com_x_state,
    point_state,
)
from twistwalk.control._kernels.layout import (
    N_SCALAR,
    Col,
    CtlModel,
    CtlState,
    Flag,
    PlanarChain,
)
from twistwalk.control._kernels.qp import QP_INFEASIBLE, QP_OPTIMAL, project_weighted
from twistwalk.model.feet import foot_pitch_from_corners

__all__ = [
    "IMPACT",
    "NEEDS_PROJECTION",
    "N_SET_ROWS",
    "SCUFF_START",
    "controller_call",
    "controller_finish",
    "reference_eval",
]

#: Bits of :func:`controller_call`'s return value.
NEEDS_PROJECTION = 1
IMPACT = 2
SCUFF_START = 4

# offsets of the (6,) blocks of a log row (layout.BLOCKS order)
_Q, _V, _QD, _VD, _AD, _E1, _E2, _U, _TAU, _SAT = (N_SCALAR + 6 * i for i in range(10))
_LAW_BOUNDARY, _LAW_SIGN = 0, 1
_N_CONTACT_ROWS = 5
_PROJECTED = 1  # feasible.ProjectionStatus.PROJECTED
_BALANCE_RELAXED = 4  # feasible.ProjectionStatus.BALANCE_RELAXED
#: Rows of the feasible set without the balance barrier (5 contact + 12 torque rows).
N_SET_ROWS = 17


@njit(cache=True, error_model="numpy")
def _sign(x: float) -> float:
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    return 0.0


@njit(cache=True, error_model="numpy")
def reference_eval(cm: CtlModel, t: float, x1: np.ndarray, x2: np.ndarray, x2dot: np.ndarray):
    """Evaluate the reference at ``t >= 0`` since the impact (``Reference.evaluate``'s steps)."""
    _reference(cm.coeffs, cm.q_end, cm.v_end, cm.step_time_s, cm.intervals, t, x1, x2, x2dot)


# The stages below take the fields they read, not the records: a call converts every array
# of the records it receives (some 0.4 us a call for CtlModel and CtlState, even unowned).


@njit(cache=True, error_model="numpy")
def _reference(
    c: np.ndarray, q_end: np.ndarray, v_end: np.ndarray, T: float, N: int, t: float,
    x1: np.ndarray, x2: np.ndarray, x2dot: np.ndarray,
) -> None:  # fmt: skip
    """:func:`reference_eval` on the reference's fields."""
    h = T / N
    tc = min(t, T)
    k = min(int(tc / h), N - 1)
    s = (tc - k * h) / h
    for j in range(6):
        p = c[k, 5, j]
        dp = 5 * c[k, 5, j]
        ddp = 20 * c[k, 5, j]
        for i in (4, 3, 2):
            p = p * s + c[k, i, j]
            dp = dp * s + i * c[k, i, j]
            ddp = ddp * s + i * (i - 1) * c[k, i, j]
        x1[j] = (p * s + c[k, 1, j]) * s + c[k, 0, j]
        x2[j] = (dp * s + c[k, 1, j]) / h
        x2dot[j] = ddp / (h * h)
        if t > T:
            x1[j] = q_end[j] + v_end[j] * (t - T)
            x2[j] = v_end[j]
            x2dot[j] = 0.0


@njit(cache=True, error_model="numpy")
def _implicit(a: float, b: float, m1: float, m2: float, h: float) -> float:
    """U of the implicit twisting law (``twisting._resolvent_zero``), one joint."""
    c = h * h
    p1 = -(a + h * b) / c
    p2 = -b / h
    lo = min(p1, p2)
    hi = max(p1, p2)
    s = m1 + m2
    c_mid = m2 - m1 if p1 <= p2 else m1 - m2
    if s < lo:
        return s
    if lo + (s if p1 == p2 else c_mid) >= 0.0:
        return lo
    if -c_mid < hi:
        return -c_mid
    if hi + s >= 0.0:
        return hi
    return -s


@njit(cache=True, error_model="numpy")
def _law(
    law: int, mu1: np.ndarray, mu2: np.ndarray, epsilon: np.ndarray, h_s: float, row: np.ndarray
) -> None:  # fmt: skip
    for j in range(6):
        m1 = mu1[j]
        m2 = mu2[j]
        a = row[_E1 + j]
        b = row[_E2 + j]
        if law == _LAW_BOUNDARY:
            e = epsilon[j]
            if 0.5 * (a * a + b * b) <= e:
                u = -m1 * b / (abs(b) + e) - m2 * a / (abs(a) + e)
            else:
                u = -m1 * _sign(b) - m2 * _sign(a)
        elif law == _LAW_SIGN:
            u = -m1 * _sign(b) - m2 * _sign(a)
        else:
            u = _implicit(a, b, m1, m2, h_s)
        row[_U + j] = u


@njit(cache=True, error_model="numpy")
def _ankle_x_pitch(heel_x_m: float, sole_depth_m: float, corners: np.ndarray, side: int):
    hx, hz = corners[2 * side, 0], corners[2 * side, 1]
    tx, tz = corners[2 * side + 1, 0], corners[2 * side + 1, 1]
    pitch = foot_pitch_from_corners(hx, hz, tx, tz)
    c = math.cos(pitch)
    s = math.sin(pitch)
    return hx - (c * heel_x_m - s * sole_depth_m), pitch


@njit(cache=True, error_model="numpy")
def _landing_fits(landing: tuple, stance: int, t_ref: float, corners: np.ndarray) -> bool:
    """``landing``: :func:`_landing_constants` of the model."""
    window_start, step_length, step_tol, pitch_max, heel_x, sole_depth = landing
    if t_ref < window_start:
        return False
    x_sw, pitch = _ankle_x_pitch(heel_x, sole_depth, corners, 1 - stance)
    x_st, _ = _ankle_x_pitch(heel_x, sole_depth, corners, stance)
    if abs(x_sw - x_st - step_length) > step_tol:
        return False
    return abs(pitch) <= pitch_max


@njit(cache=True, error_model="numpy", inline="always")
def _landing_constants(cm: CtlModel) -> tuple[float, float, float, float, float, float]:
    """Return the scalars of the landing test (:func:`_landing_fits`)."""
    return (cm.landing_window_start_s, cm.step_length_m, cm.step_length_tol_m,
            cm.landing_pitch_max_rad, cm.heel_x_m, cm.sole_depth_m)  # fmt: skip


@njit(cache=True, error_model="numpy")
def _touching(active: np.ndarray, corner_index: np.ndarray, side: int) -> bool:
    for c in range(2):
        i = corner_index[2 * side + c]
        if i >= 0 and active[i]:
            return True
    return False


@njit(cache=True, error_model="numpy")
def _events(
    landing: tuple, fl: np.ndarray, row: np.ndarray, t_impact: np.ndarray, t: float,
    corners: np.ndarray, active: np.ndarray, corner_index: np.ndarray, has_contact: bool,
) -> int:  # fmt: skip
    """Detect a landing or a scuff (``WalkingController._events``).

    Returns the IMPACT / SCUFF_START bits and sets the row's SCUFF flag; ``fl``,
    ``row``, ``t_impact``: the state's flags, log row and impact time.
    """
    row[Col.SCUFF] = 0.0
    if not has_contact:
        return 0
    stance = fl[Flag.STANCE]
    if not _touching(active, corner_index, 1 - stance):
        fl[Flag.SWING_LEFT_GROUND] = 1
        fl[Flag.IN_SCUFF] = 0
        return 0
    if _landing_fits(landing, stance, t - t_impact[0], corners):
        fl[Flag.STANCE] = 1 - stance
        t_impact[0] = t
        fl[Flag.STEPS] += 1
        fl[Flag.LANDING] = 1
        fl[Flag.SWING_LEFT_GROUND] = 0
        fl[Flag.IN_SCUFF] = 0
        return IMPACT
    if fl[Flag.SWING_LEFT_GROUND] == 0:
        return 0
    bits = 0
    if fl[Flag.IN_SCUFF] == 0:
        bits = SCUFF_START
    fl[Flag.IN_SCUFF] = 1
    row[Col.SCUFF] = 1.0
    return bits


@njit(cache=True, error_model="numpy")
def _landing_resolution(
    impact_window_s: float, rest_speed_m_s: float, fl: np.ndarray, t_impact: np.ndarray,
    t: float, corners: np.ndarray, has_contact: bool,
) -> None:  # fmt: skip
    if fl[Flag.LANDING] == 0:
        return
    if t - t_impact[0] >= impact_window_s or not has_contact:
        fl[Flag.LANDING] = 0
        return
    s = fl[Flag.STANCE]
    speed = max(
        math.hypot(corners[2 * s, 2], corners[2 * s, 3]),
        math.hypot(corners[2 * s + 1, 2], corners[2 * s + 1, 3]),
    )
    fl[Flag.LANDING] = 1 if speed > rest_speed_m_s else 0


@njit(cache=True, error_model="numpy")
def _corners(
    floating: PlanarChain, sc: np.ndarray, q9: np.ndarray, v9: np.ndarray, out: np.ndarray
) -> None:  # fmt: skip
    """(x, z, vx, vz, pitch) of the four foot corners of the floating chain into ``out``."""
    f = sc[:8, :9]
    J = sc[8:10, :9]
    chain_frames(floating, q9, v9, f)
    for i in range(4):
        point_state(floating, f, i, v9, J, out[i])


@njit(cache=True, error_model="numpy")
def _solve_spd(D: np.ndarray, B: np.ndarray, L: np.ndarray) -> None:
    """Overwrite ``B`` (n, k) with ``D^-1 B`` (Cholesky of the SPD ``D`` into ``L``)."""
    n = D.shape[0]
    for i in range(n):
        for j in range(i + 1):
            s = D[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = math.sqrt(s) if i == j else s / L[j, j]
    for c in range(B.shape[1]):
        for i in range(n):
            s = B[i, c]
            for k in range(i):
                s -= L[i, k] * B[k, c]
            B[i, c] = s / L[i, i]
        for i in range(n - 1, -1, -1):
            s = B[i, c]
            for k in range(i + 1, n):
                s -= L[k, i] * B[k, c]
            B[i, c] = s / L[i, i]


@njit(cache=True, error_model="numpy", inline="always")
def _set_constants(cm: CtlModel, s: int) -> tuple:
    """Return the model's fields of the feasible set of stance ``s`` (:func:`_feasible_set`)."""
    return (cm.alpha, cm.c_rows, cm.push_bound_N, cm.tau_lim_stance[s], cm.sole_depth_m,
            cm.foot_mass_kg[s], cm.gravity_m_s2, cm.foot_com_x_m[s],
            cm.push_held_torques)  # fmt: skip


@njit(cache=True, error_model="numpy")
def _feasible_set(
    chain: PlanarChain, consts: tuple, D: np.ndarray, C: np.ndarray, Gv: np.ndarray,
    sc: np.ndarray, v_meas: np.ndarray, G_out: np.ndarray, h_out: np.ndarray, mJ, rho,
) -> None:  # fmt: skip
    """Rows ``G a <= h`` of :func:`twistwalk.control.feasible.feasible_set` at the state.

    ``consts``: :func:`_set_constants`; ``D``, ``C``, ``Gv``: the stance model's terms at
    the measured state (velocity ``v_meas``), whose chain frames are in ``sc[:8, :6]``.
    """
    alpha, c_rows, push_bound, tau_lim, sd, foot_mass, gravity, foot_com_x, held = consts
    f = sc[:8, :6]
    Jh = sc[10:12, :6]
    hip = sc[12, :5]
    point_state(chain, f, 0, v_meas, Jh, hip)
    # reaction at a = 0 (Biped.stance_reaction): the moving bodies' plus the foot's weight
    w_foot = foot_mass * gravity
    fx = rho[0]
    fz = rho[1] + w_foot
    my = rho[2] - foot_com_x * w_foot - sd * fx
    r0 = (fx, fz, my)
    R = sc[13:16, :6]
    R[0, :] = mJ[0]
    R[1, :] = mJ[1]
    R[2, :] = D[0]
    # push matrix: K = R D^-1 J_hip^T - E (torques held) or -E
    E = sc[16:19, :2]
    E[0, 0], E[0, 1], E[1, 0], E[1, 1] = 1.0, 0.0, 0.0, 1.0
    E[2, 0], E[2, 1] = hip[1] - sd, -hip[0]
    Y = sc[19:25, :2]
    for i in range(6):
        Y[i, 0] = Jh[0, i]
        Y[i, 1] = Jh[1, i]
    if held:
        _solve_spd(D, Y, sc[25:31, :6])
    for r in range(_N_CONTACT_ROWS):
        robust = 0.0
        for jf in range(2):
            ap = 0.0
            for k in range(3):
                if held:
                    pk = -E[k, jf]
                    for i in range(6):
                        pk += R[k, i] * Y[i, jf]
                else:
                    pk = -E[k, jf]
                ap += alpha[r, k] * pk
            robust += abs(ap) * push_bound[jf]
        ar0 = 0.0
        for k in range(3):
            ar0 += alpha[r, k] * r0[k]
        for i in range(6):
            g = 0.0
            for k in range(3):
                g += alpha[r, k] * R[k, i]
            G_out[r, i] = g
        h_out[r] = c_rows[r] - ar0 - robust
    for i in range(6):
        b = C[i] + Gv[i]
        tau = tau_lim[i]
        for j in range(6):
            G_out[_N_CONTACT_ROWS + i, j] = D[i, j]
            G_out[_N_CONTACT_ROWS + 6 + i, j] = -D[i, j]
        h_out[_N_CONTACT_ROWS + i] = tau - b
        h_out[_N_CONTACT_ROWS + 6 + i] = tau + b


@njit(cache=True, error_model="numpy")
def _stance_foot_rests(
    rest_speed_m_s: float, corners: np.ndarray, s: int, has_contact: bool
) -> bool:
    """``WalkingController._stance_foot_rests``: both stance corners at most rest speed."""
    if not has_contact:
        return True
    speed = max(
        math.hypot(corners[2 * s, 2], corners[2 * s, 3]),
        math.hypot(corners[2 * s + 1, 2], corners[2 * s + 1, 3]),
    )
    return speed <= rest_speed_m_s


@njit(cache=True, error_model="numpy")
def _dcm_rows(
    chain: PlanarChain, w: float, k: float, beta: float, row: np.ndarray, sc: np.ndarray,
    set_G: np.ndarray, set_h: np.ndarray, mJ, rho,
) -> None:  # fmt: skip
    """Write the balance barrier's rows 17, 18 (``feasible.dcm_barrier_rows``'s).

    ``w``, ``k``, ``beta``: ω, the rate and the band; the chain's frames at the measured
    state are in ``sc[:8, :6]`` (:func:`chain_dynamics` computed them).
    """
    f = sc[43:51, :6]
    zero = sc[54, :6]
    zero[:] = 0.0
    x, vx, _, mass = com_x_at_frames(chain, row[_V : _V + 6], zero, sc[:8, :6])
    xd, vxd, axd, _ = com_x_state(
        chain, row[_QD : _QD + 6], row[_VD : _VD + 6], row[_AD : _AD + 6], f, sc[51:54, :6]
    )
    e = x + vx / w - (xd + vxd / w)
    xi_dot_d = vxd + axd / w
    mw = mass * w
    for i in range(6):
        set_G[N_SET_ROWS, i] = mJ[0, i]
        set_G[N_SET_ROWS + 1, i] = -mJ[0, i]
    set_h[N_SET_ROWS] = mw * (k * (beta - e) - vx + xi_dot_d) - rho[0]
    set_h[N_SET_ROWS + 1] = mw * (k * (beta + e) + vx - xi_dot_d) + rho[0]


@njit(cache=True, error_model="numpy")
def _command_feasible(G: np.ndarray, h: np.ndarray, a: np.ndarray, m: int) -> bool:
    for r in range(m):
        s = 0.0
        for i in range(6):
            s += G[r, i] * a[i]
        if not s <= h[r]:
            return False
    return True


@njit(cache=True, error_model="numpy")
def _project(cm: CtlModel, st: CtlState, m: int) -> int:
    return project_weighted(
        st.set_G[:m], st.set_h[:m], st.a_cmd, cm.weights, cm.qp_tol, st.qp_a, st.qp_work
    )


@njit(cache=True, error_model="numpy")
def _project_and_finish(cm: CtlModel, st: CtlState, m: int, log: np.ndarray, k: int) -> bool:
    """Solve the projection in the kernel and finish the call; False: the caller must solve it.

    With the balance barrier's rows (``m`` > :data:`N_SET_ROWS`) an empty set is
    retried without them (status BALANCE_RELAXED), as the Python controller does.
    """
    row = st.row
    r = _project(cm, st, m)
    status = _PROJECTED
    if r == QP_INFEASIBLE and m > N_SET_ROWS:
        status = _BALANCE_RELAXED
        if _command_feasible(st.set_G, st.set_h, st.a_cmd, N_SET_ROWS):
            controller_finish(cm, st, row[_U : _U + 6], False, status, log, k)
            return True
        r = _project(cm, st, N_SET_ROWS)
    if r != QP_OPTIMAL:
        return False
    for i in range(6):
        st.qp_a[i] -= row[_AD + i]  # u = a - a_ref, as the Python controller
    st.flags[Flag.ZMP_BOUNDED] += 1
    controller_finish(cm, st, st.qp_a, True, status, log, k)
    return True


@njit(cache=True, error_model="numpy", inline="always")
def controller_call(
    cm: CtlModel, st: CtlState, t: float, q9: np.ndarray, v9: np.ndarray, active: np.ndarray,
    corner_index: np.ndarray, has_contact: bool, log: np.ndarray, k: int,
) -> int:  # fmt: skip
    """One controller call up to the projection; bits :data:`NEEDS_PROJECTION`, IMPACT, ..."""
    row, fl, t_impact, sc = st.row, st.flags, st.t_impact, st.scratch
    corners = sc[31:35, :5]
    _corners(cm.floating, sc, q9, v9, corners)
    bits = _events(_landing_constants(cm), fl, row, t_impact, t, corners, active, corner_index,
                   has_contact)  # fmt: skip
    _landing_resolution(cm.impact_window_s, cm.rest_speed_m_s, fl, t_impact, t, corners,
                        has_contact)  # fmt: skip
    s = fl[Flag.STANCE]
    P = cm.P[s]
    for i in range(6):
        qi = 0.0
        vi = 0.0
        for j in range(6):
            qi += P[j, i] * q9[3 + j]
            vi += P[j, i] * v9[3 + j]
        row[_Q + i] = qi
        row[_V + i] = vi
    t_ref = max(0.0, t - t_impact[0])
    _reference(cm.coeffs, cm.q_end, cm.v_end, cm.step_time_s, cm.intervals, t_ref,
               row[_QD : _QD + 6], row[_VD : _VD + 6], row[_AD : _AD + 6])  # fmt: skip
    for i in range(6):
        row[_E1 + i] = row[_Q + i] - row[_QD + i]
        row[_E2 + i] = row[_V + i] - row[_VD + i]
    if fl[Flag.LANDING] != 0:
        row[_U : _U + 6] = 0.0
    else:
        _law(cm.law, cm.mu1, cm.mu2, cm.epsilon, cm.h_s, row)
    row[Col.TIME] = t
    row[Col.T_REF] = t_ref
    row[Col.STANCE] = s
    row[Col.STEP_INDEX] = fl[Flag.STEPS]
    row[Col.IMPACT_PHASE] = fl[Flag.LANDING]
    row[Col.IMPACT_EVENT] = 1.0 if bits & IMPACT else 0.0
    row[Col.SCUFF_START] = 1.0 if bits & SCUFF_START else 0.0
    chain = cm.stance_left if s == 0 else cm.stance_right
    mJ = sc[35:37, :6]
    rho = sc[37, :3]
    D, C, G = st.D, st.C, st.G
    chain_dynamics(
        chain, row[_Q : _Q + 6], row[_V : _V + 6], D, C, G, mJ, rho, sc[:8, :6], sc[38:41, :6],
    )  # fmt: skip
    if cm.project:
        a_cmd, set_G, set_h = st.a_cmd, st.set_G, st.set_h
        for i in range(6):
            a_cmd[i] = row[_AD + i] + row[_U + i]
        _feasible_set(chain, _set_constants(cm, s), D, C, G, sc, row[_V : _V + 6], set_G,
                      set_h, mJ, rho)  # fmt: skip
        m = N_SET_ROWS
        if (
            cm.dcm
            and fl[Flag.LANDING] == 0
            and _stance_foot_rests(cm.rest_speed_m_s, corners, s, has_contact)
        ):
            _dcm_rows(chain, cm.dcm_omega_1_s, cm.dcm_rate_1_s, cm.dcm_band_m, row, sc, set_G,
                      set_h, mJ, rho)  # fmt: skip
            m = N_SET_ROWS + 2
        fl[Flag.SET_ROWS] = m
        if _command_feasible(set_G, set_h, a_cmd, m):
            status = 0
        elif cm.compiled_qp and _project_and_finish(cm, st, m, log, k):
            return bits
        else:
            log[k, :] = row
            return bits | NEEDS_PROJECTION
    else:
        status = -1
    _finish(cm.P[s], D, C, G, cm.torque_limit_Nm, row, st.tau, sc, row[_U : _U + 6], False,
            status, log, k)  # fmt: skip
    return bits


@njit(cache=True, error_model="numpy")
def controller_finish(
    cm: CtlModel, st: CtlState, u: np.ndarray, changed: bool, status: int, log: np.ndarray,
    k: int,
) -> None:  # fmt: skip
    """Pre-feedback (9) with ``u``, saturation at the URDF limits, the log row ``k``."""
    _finish(cm.P[st.flags[Flag.STANCE]], st.D, st.C, st.G, cm.torque_limit_Nm, st.row, st.tau,
            st.scratch, u, changed, status, log, k)  # fmt: skip


@njit(cache=True, error_model="numpy")
def _finish(
    P: np.ndarray, D: np.ndarray, C: np.ndarray, G: np.ndarray, lim: np.ndarray,
    row: np.ndarray, tau: np.ndarray, sc: np.ndarray, u: np.ndarray, changed: bool,
    status: int, log: np.ndarray, k: int,
) -> None:  # fmt: skip
    """:func:`controller_finish` on the fields (``P`` of the stance; its ``D``, ``C``, ``G``)."""
    for i in range(6):
        row[_U + i] = u[i]
    row[Col.ZMP_BOUNDED] = 1.0 if changed else 0.0
    row[Col.STATUS] = status
    tst = sc[41, :6]
    for i in range(6):
        acc = 0.0
        for j in range(6):
            acc += D[i, j] * (row[_AD + j] + row[_U + j])
        tst[i] = acc + C[i] + G[i]
    sat = sc[42, :6]
    for i in range(6):
        x = 0.0
        for j in range(6):
            x += P[i, j] * tst[j]
        sat[i] = 1.0 if abs(x) > lim[i] else 0.0
        tau[i] = min(max(x, -lim[i]), lim[i])
    for i in range(6):
        x = 0.0
        y = 0.0
        for j in range(6):
            x += P[j, i] * tau[j]
            y += P[j, i] * sat[j]
        row[_TAU + i] = x
        row[_SAT + i] = 1.0 if y != 0.0 else 0.0
    log[k, :] = row
