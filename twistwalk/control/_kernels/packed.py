"""The controller's records packed in a few flat buffers, and rebuilt inside the kernel.

Calling a numba function converts each array of its arguments from Python
(some 0.2 us an array): the :class:`~.layout.CtlModel` and
:class:`~.layout.CtlState` records hold about sixty. :func:`pack_model` and
:func:`pack_state` copy them into one float and one integer buffer each (the
Python side keeps views of the state buffer, so it reads the same memory), and
the ``*_packed`` entry points rebuild the records from views of the buffers
inside compiled code, where building them costs nothing. The field order of
the buffers is that of the NamedTuples; the rebuild reads the shapes it needs
from the integer buffer's header.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from twistwalk.control._kernels.layout import CtlModel, CtlState, PlanarChain, borrowed
from twistwalk.control._kernels.walking import controller_call, controller_finish

__all__ = [
    "controller_call_packed",
    "controller_finish_packed",
    "pack_model",
    "pack_state",
]

# header of the integer buffer: [n_float_arrays, n_int_arrays, then (offset, size) pairs of
# the float arrays, then of the integer arrays, then the shape integers]
_CHAIN_F = ("placement_xz", "mass_kg", "lever_xz", "inertia_yy", "gravity_xz", "point_offset_xz")
_CHAIN_I = ("parent", "kind", "support", "point_col")
_MODEL_F = (
    "P", "coeffs", "q_end", "v_end", "epsilon", "torque_limit_Nm", "alpha", "c_rows",
    "push_bound_N", "tau_lim_stance", "foot_mass_kg", "foot_com_x_m", "weights",
    "mu1", "mu2",
)  # fmt: skip
_MODEL_SCALARS_F = (
    "step_time_s", "h_s", "qp_tol", "rest_speed_m_s", "impact_window_s",
    "landing_window_start_s", "step_length_m", "step_length_tol_m", "landing_pitch_max_rad",
    "heel_x_m", "sole_depth_m", "gravity_m_s2", "dcm_omega_1_s", "dcm_band_m", "dcm_rate_1_s",
)  # fmt: skip
_MODEL_SCALARS_I = ("intervals", "law", "project", "compiled_qp", "push_held_torques", "dcm")
_CHAINS = ("floating", "stance_left", "stance_right")
_STATE_F = (
    "t_impact", "D", "C", "G", "set_G", "set_h", "a_cmd", "tau", "row", "scratch", "qp_a",
    "qp_work",
)  # fmt: skip


class _Packer:
    def __init__(self) -> None:
        self.f: list[np.ndarray] = []
        self.i: list[np.ndarray] = []

    def buffers(self, extra_ints: list[int]) -> tuple[np.ndarray, np.ndarray]:
        sizes_f = [a.size for a in self.f]
        sizes_i = [a.size for a in self.i]
        head = 2 + 2 * (len(sizes_f) + len(sizes_i)) + len(extra_ints)
        fbuf = np.concatenate([a.ravel() for a in self.f]).astype(np.float64)
        pairs: list[int] = []
        off = 0
        for n in sizes_f:
            pairs += [off, n]
            off += n
        off = head
        for n in sizes_i:
            pairs += [off, n]
            off += n
        header = np.array([len(sizes_f), len(sizes_i), *pairs, *extra_ints], dtype=np.int64)
        ibuf = np.concatenate([header, *(a.ravel().astype(np.int64) for a in self.i)])
        return fbuf, ibuf


def pack_model(cm: CtlModel) -> tuple[np.ndarray, np.ndarray]:
    """Copy ``cm`` into ``(float buffer, int buffer)`` (module docstring)."""
    pk = _Packer()
    for name in _CHAINS:
        chain = getattr(cm, name)
        pk.f += [np.asarray(getattr(chain, f), dtype=float) for f in _CHAIN_F]
        pk.i += [np.asarray(getattr(chain, f)) for f in _CHAIN_I]
    pk.f += [np.asarray(getattr(cm, f), dtype=float) for f in _MODEL_F]
    pk.f.append(np.array([getattr(cm, f) for f in _MODEL_SCALARS_F], dtype=float))
    pk.i.append(np.array([int(getattr(cm, f)) for f in _MODEL_SCALARS_I]))
    shapes = [getattr(cm, c).parent.shape[0] for c in _CHAINS]
    shapes += [getattr(cm, c).point_col.shape[0] for c in _CHAINS]
    return pk.buffers(shapes)


def pack_state(st: CtlState) -> tuple[np.ndarray, np.ndarray, CtlState]:
    """Copy ``st`` into one float buffer; return it, the flags and a record of views of it."""
    sizes = [getattr(st, f).size for f in _STATE_F]
    buf = np.zeros(sum(sizes))
    views = {}
    off = 0
    for name, n in zip(_STATE_F, sizes, strict=True):
        arr = getattr(st, name)
        view = buf[off : off + n].reshape(arr.shape)
        view[...] = arr
        views[name] = view
        off += n
    flags = np.array(st.flags, dtype=np.int64)
    return buf, flags, CtlState(flags=flags, **views)


@njit(cache=True)
def _fa(fbuf: np.ndarray, ibuf: np.ndarray, k: int) -> np.ndarray:
    o = ibuf[2 + 2 * k]
    return fbuf[o : o + ibuf[3 + 2 * k]]


@njit(cache=True)
def _ia(ibuf: np.ndarray, k: int) -> np.ndarray:
    o = ibuf[2 + 2 * (ibuf[0] + k)]
    return ibuf[o : o + ibuf[3 + 2 * (ibuf[0] + k)]]


@njit(cache=True)
def _chain(fbuf: np.ndarray, ibuf: np.ndarray, c: int) -> PlanarChain:
    shapes = 2 + 2 * (ibuf[0] + ibuf[1])
    n = ibuf[shapes + c]
    m = ibuf[shapes + 3 + c]
    f0 = 6 * c
    i0 = 4 * c
    return PlanarChain(
        parent=_ia(ibuf, i0),
        kind=_ia(ibuf, i0 + 1),
        placement_xz=_fa(fbuf, ibuf, f0).reshape((n, 2)),
        mass_kg=_fa(fbuf, ibuf, f0 + 1),
        lever_xz=_fa(fbuf, ibuf, f0 + 2).reshape((n, 2)),
        inertia_yy=_fa(fbuf, ibuf, f0 + 3),
        support=_ia(ibuf, i0 + 2).reshape((n, n)),
        gravity_xz=_fa(fbuf, ibuf, f0 + 4),
        point_col=_ia(ibuf, i0 + 3),
        point_offset_xz=_fa(fbuf, ibuf, f0 + 5).reshape((m, 2)),
    )


@njit(cache=True)
def _model(fbuf: np.ndarray, ibuf: np.ndarray) -> CtlModel:
    b = 18  # the model's float arrays follow the chains' 3 x 6
    sf = _fa(fbuf, ibuf, b + 15)
    si = _ia(ibuf, 12)
    n_iv = si[0]
    return CtlModel(
        floating=_chain(fbuf, ibuf, 0),
        stance_left=_chain(fbuf, ibuf, 1),
        stance_right=_chain(fbuf, ibuf, 2),
        P=_fa(fbuf, ibuf, b).reshape((2, 6, 6)),
        coeffs=_fa(fbuf, ibuf, b + 1).reshape((n_iv, 6, 6)),
        q_end=_fa(fbuf, ibuf, b + 2),
        v_end=_fa(fbuf, ibuf, b + 3),
        epsilon=_fa(fbuf, ibuf, b + 4),
        torque_limit_Nm=_fa(fbuf, ibuf, b + 5),
        alpha=_fa(fbuf, ibuf, b + 6).reshape((5, 3)),
        c_rows=_fa(fbuf, ibuf, b + 7),
        push_bound_N=_fa(fbuf, ibuf, b + 8),
        tau_lim_stance=_fa(fbuf, ibuf, b + 9).reshape((2, 6)),
        foot_mass_kg=_fa(fbuf, ibuf, b + 10),
        foot_com_x_m=_fa(fbuf, ibuf, b + 11),
        weights=_fa(fbuf, ibuf, b + 12),
        step_time_s=sf[0],
        intervals=n_iv,
        mu1=_fa(fbuf, ibuf, b + 13),
        mu2=_fa(fbuf, ibuf, b + 14),
        h_s=sf[1],
        law=si[1],
        project=si[2] != 0,
        compiled_qp=si[3] != 0,
        qp_tol=sf[2],
        push_held_torques=si[4] != 0,
        rest_speed_m_s=sf[3],
        impact_window_s=sf[4],
        landing_window_start_s=sf[5],
        step_length_m=sf[6],
        step_length_tol_m=sf[7],
        landing_pitch_max_rad=sf[8],
        heel_x_m=sf[9],
        sole_depth_m=sf[10],
        gravity_m_s2=sf[11],
        dcm=si[5] != 0,
        dcm_omega_1_s=sf[12],
        dcm_band_m=sf[13],
        dcm_rate_1_s=sf[14],
    )


@njit(cache=True)
def _state(buf: np.ndarray, flags: np.ndarray) -> CtlState:
    n_cols = buf.shape[0] - (1 + 36 + 6 + 6 + 114 + 19 + 6 + 6 + 60 * 9 + 6 + 32 * 19)
    o = 0
    t_impact = buf[o : o + 1]
    o += 1
    D = buf[o : o + 36].reshape((6, 6))
    o += 36
    C = buf[o : o + 6]
    o += 6
    G = buf[o : o + 6]
    o += 6
    set_G = buf[o : o + 114].reshape((19, 6))
    o += 114
    set_h = buf[o : o + 19]
    o += 19
    a_cmd = buf[o : o + 6]
    o += 6
    tau = buf[o : o + 6]
    o += 6
    row = buf[o : o + n_cols]
    o += n_cols
    scratch = buf[o : o + 60 * 9].reshape((60, 9))
    o += 60 * 9
    qp_a = buf[o : o + 6]
    o += 6
    qp_work = buf[o : o + 32 * 19].reshape((32, 19))
    return CtlState(
        t_impact=t_impact, flags=flags, D=D, C=C, G=G, set_G=set_G, set_h=set_h, a_cmd=a_cmd,
        tau=tau, row=row, scratch=scratch, qp_a=qp_a, qp_work=qp_work,
    )  # fmt: skip


@njit(cache=True)
def controller_call_packed(
    mf: np.ndarray, mi: np.ndarray, sf: np.ndarray, flags: np.ndarray, t: float, q9: np.ndarray,
    v9: np.ndarray, active: np.ndarray, corner_index: np.ndarray, has_contact: bool,
    log: np.ndarray, k: int,
) -> int:  # fmt: skip
    """:func:`~.walking.controller_call` on the packed records (unowned: layout.borrowed)."""
    cm = _model(borrowed(mf), borrowed(mi))
    st = _state(borrowed(sf), borrowed(flags))
    return controller_call(cm, st, t, q9, v9, active, corner_index, has_contact, log, k)


@njit(cache=True)
def controller_finish_packed(
    mf: np.ndarray, mi: np.ndarray, sf: np.ndarray, flags: np.ndarray, u: np.ndarray,
    changed: bool, status: int, log: np.ndarray, k: int,
) -> None:  # fmt: skip
    """:func:`~.walking.controller_finish` on the packed records (unowned: layout.borrowed)."""
    cm = _model(borrowed(mf), borrowed(mi))
    controller_finish(cm, _state(borrowed(sf), borrowed(flags)), u, changed, status, log, k)
