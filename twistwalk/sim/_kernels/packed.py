"""The simulator's records in a few flat buffers, rebuilt inside the kernels.

Calling a numba function converts each array argument from Python (some 0.2 us an
array); :class:`~.layout.SimModel`, :class:`~.layout.SimData` and
:class:`~.layout.SimTrace` hold about fifty, and the run's planar chain and external
forces ten more. As the controller's records
(:mod:`twistwalk.control._kernels.packed`), they live in flat buffers:

* the run's constants -- the :class:`SimModel`, the :class:`PlanarChain` of the
  floating model (the external forces' frames as its points), the forces' weights
  per step and their (F_x, F_z) -- in a float and an integer buffer
  (:func:`pack_constants`; the integer buffer starts with the header of
  :func:`twistwalk.control._kernels.packed._Packer`, then ``m``, the number of
  forces and of steps);
* the run's state (:class:`SimData`) in a float and an integer buffer
  (:func:`new_packed_data`; the Python side's :class:`SimData` is made of views of
  them, so it reads and writes the same memory);
* the records (:class:`SimTrace` and the applied external forces) in a float
  buffer and the int8 contact modes (:func:`new_packed_trace`).

:func:`step_packed` rebuilds the records inside compiled code and takes one step of
the per-step path: the external forces, the step, and ``M``, ``C v + g`` at the new
state for the next call of the controller. The rebuilt records are *borrowed* views
(:func:`_borrow`: no reference count, no bounds check; a test checks that they are
the Python side's views): numba's slices would count references at every view and at
every field read of the records, which cost as much as the rest of the step.
"""

from __future__ import annotations

import numpy as np
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic
from numba.np.arrayobj import make_array, populate_array

from twistwalk.control._kernels.layout import PlanarChain
from twistwalk.control._kernels.packed import _Packer
from twistwalk.sim._kernels.closed_loop import external_force, mass_and_bias
from twistwalk.sim._kernels.layout import (
    DYN_WORK_ROWS,
    N_STATS,
    NJ,
    NV,
    SimData,
    SimModel,
    SimTrace,
)
from twistwalk.sim._kernels.modes import NONE
from twistwalk.sim._kernels.stages import OK, problem_size, scratch_sizes, step

__all__ = [
    "new_packed_data",
    "new_packed_trace",
    "pack_constants",
    "prepare_packed",
    "step_packed",
    "unpack_constants",
    "unpack_data",
    "unpack_trace",
]

_MODEL_F = ("placement_xz", "body_mass_kg", "com_lever_xz", "gravity_xz", "contact_offset_xz",
            "contact_mask", "friction", "fall_thresholds")  # fmt: skip
_MODEL_SF = ("dt_s", "theta", "contact_margin_m", "gap_correction", "ground_height_m",
             "pgs_tolerance", "pgs_relaxation")  # fmt: skip
_MODEL_I = ("parent", "kind", "contact_col", "foot_corners")
_MODEL_SI = ("pgs_max_iterations", "pgs_polish", "pgs_mode_warm_start")
_CHAIN_F = ("placement_xz", "mass_kg", "lever_xz", "inertia_yy", "gravity_xz", "point_offset_xz")
_CHAIN_I = ("parent", "kind", "support", "point_col")
#: Index of the fall thresholds among the float arrays of :func:`pack_constants`.
THRESHOLDS_ARRAY = _MODEL_F.index("fall_thresholds")


def pack_constants(
    model: SimModel, chain: PlanarChain, ext_w: np.ndarray, ext_F: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Copy a run's constants into ``(float buffer, int buffer)`` (module docstring)."""
    pk = _Packer()
    pk.f += [np.asarray(getattr(model, f), dtype=float) for f in _MODEL_F]
    pk.f.append(np.array([getattr(model, f) for f in _MODEL_SF], dtype=float))
    pk.f += [np.asarray(getattr(chain, f), dtype=float) for f in _CHAIN_F]
    pk.f += [np.asarray(ext_F, dtype=float), np.asarray(ext_w, dtype=float)]
    pk.i += [np.asarray(getattr(model, f)) for f in _MODEL_I]
    pk.i.append(np.array([int(getattr(model, f)) for f in _MODEL_SI]))
    pk.i += [np.asarray(getattr(chain, f)) for f in _CHAIN_I]
    m = model.contact_col.shape[0]
    return pk.buffers([m, ext_w.shape[0], ext_w.shape[1]])


def thresholds_view(mf: np.ndarray, mi: np.ndarray) -> np.ndarray:
    """Return the fall thresholds inside the float buffer of :func:`pack_constants` (a view)."""
    o, n = int(mi[2 + 2 * THRESHOLDS_ARRAY]), int(mi[3 + 2 * THRESHOLDS_ARRAY])
    return mf[o : o + n]


@intrinsic
def _borrow(typingctx, buf, offset, shape):  # type: ignore[no-untyped-def]
    """C-contiguous view of ``buf[offset:]`` with ``shape``, without a reference to ``buf``.

    A borrowed view (no meminfo: no reference counting, no bounds check), valid while
    ``buf`` lives; the kernels of this module build their records of them, so that the
    records cost nothing to build (a slice is a counted reference, some 20 ns an array).
    Only for records that stay inside one compiled call: never return one to Python.
    """
    ndim = len(shape)
    rettype = types.Array(buf.dtype, ndim, "C")

    def codegen(context, builder, sig, args):  # type: ignore[no-untyped-def]
        src = make_array(sig.args[0])(context, builder, args[0])
        out = make_array(sig.return_type)(context, builder)
        size = context.get_abi_sizeof(context.get_data_type(sig.args[0].dtype))
        itemsize = context.get_constant(types.intp, size)
        dims = cgutils.unpack_tuple(builder, args[2], ndim)
        strides = []
        acc = itemsize
        for dim in reversed(dims):
            strides.insert(0, acc)
            acc = builder.mul(acc, dim)
        populate_array(
            out, data=builder.gep(src.data, [args[1]]), shape=cgutils.pack_array(builder, dims),
            strides=cgutils.pack_array(builder, strides), itemsize=itemsize, meminfo=None,
        )  # fmt: skip
        return out._getvalue()

    return rettype(buf, offset, shape), codegen


@njit(cache=True, error_model="numpy", inline="always")
def _fa(fbuf: np.ndarray, ibuf: np.ndarray, k: int) -> np.ndarray:
    """Float array ``k`` of a :class:`_Packer`'s buffers (a borrowed view)."""
    return _borrow(fbuf, ibuf[2 + 2 * k], (ibuf[3 + 2 * k],))


@njit(cache=True, error_model="numpy", inline="always")
def _fa2(fbuf: np.ndarray, ibuf: np.ndarray, k: int, rows: int, cols: int) -> np.ndarray:
    """Float array ``k`` of a :class:`_Packer`'s buffers as (rows, cols) (a borrowed view)."""
    return _borrow(fbuf, ibuf[2 + 2 * k], (rows, cols))


@njit(cache=True, error_model="numpy", inline="always")
def _ia(ibuf: np.ndarray, k: int) -> np.ndarray:
    """Integer array ``k`` of a :class:`_Packer`'s buffers (a borrowed view)."""
    j = 2 + 2 * (ibuf[0] + k)
    return _borrow(ibuf, ibuf[j], (ibuf[j + 1],))


@njit(cache=True, error_model="numpy", inline="always")
def _ia2(ibuf: np.ndarray, k: int, rows: int, cols: int) -> np.ndarray:
    """Integer array ``k`` of a :class:`_Packer`'s buffers as (rows, cols) (a borrowed view)."""
    return _borrow(ibuf, ibuf[2 + 2 * (ibuf[0] + k)], (rows, cols))


@njit(cache=True, error_model="numpy", inline="always")
def _shapes(mi: np.ndarray) -> tuple[int, int, int]:
    o = 2 + 2 * (mi[0] + mi[1])
    return mi[o], mi[o + 1], mi[o + 2]


@njit(cache=True, error_model="numpy", inline="always")
def unpack_constants(mf: np.ndarray, mi: np.ndarray):
    """``(SimModel, PlanarChain, ext_w, ext_F)`` of the buffers of :func:`pack_constants`.

    Borrowed views (:func:`_borrow`): for use inside a compiled call only.
    """
    m, nf, ns = _shapes(mi)
    sf = _fa(mf, mi, 8)
    si = _ia(mi, 4)
    model = SimModel(
        parent=_ia(mi, 0), kind=_ia(mi, 1), placement_xz=_fa2(mf, mi, 0, NV, 2),
        body_mass_kg=_fa(mf, mi, 1), com_lever_xz=_fa2(mf, mi, 2, NV, 2),
        gravity_xz=_fa(mf, mi, 3), contact_col=_ia(mi, 2),
        contact_offset_xz=_fa2(mf, mi, 4, m, 2),
        contact_mask=_fa2(mf, mi, 5, m, NV), friction=_fa(mf, mi, 6),
        foot_corners=_ia2(mi, 3, 2, 2), fall_thresholds=_fa(mf, mi, 7),
        dt_s=sf[0], theta=sf[1], contact_margin_m=sf[2], gap_correction=sf[3],
        ground_height_m=sf[4], pgs_max_iterations=si[0], pgs_tolerance=sf[5],
        pgs_relaxation=sf[6], pgs_polish=si[1] != 0, pgs_mode_warm_start=si[2] != 0,
    )  # fmt: skip
    chain = PlanarChain(
        parent=_ia(mi, 5), kind=_ia(mi, 6), placement_xz=_fa2(mf, mi, 9, NV, 2),
        mass_kg=_fa(mf, mi, 10), lever_xz=_fa2(mf, mi, 11, NV, 2),
        inertia_yy=_fa(mf, mi, 12), support=_ia2(mi, 7, NV, NV),
        gravity_xz=_fa(mf, mi, 13), point_col=_ia(mi, 8),
        point_offset_xz=_fa2(mf, mi, 14, nf, 2),
    )  # fmt: skip
    return model, chain, _fa2(mf, mi, 16, nf, ns), _fa2(mf, mi, 15, nf, 2)


def _data_sizes(m: int) -> tuple[tuple[str, tuple[int, ...]], ...]:
    """Return the float fields of :class:`SimData` and their shapes, in buffer order."""
    v = (NV,)
    return (
        ("q", v), ("v", v), ("force", v), ("external_force", v), ("v_free", v), ("tmp", v),
        ("frame_x", v), ("frame_z", v), ("frame_pitch", v), ("M", (NV, NV)), ("nle", v),
        ("chol_L", (NV, NV)), ("chol_inv_diag", v), ("impulse", (m, 2)),
        ("position", (m, 2)), ("velocity", (m, 2)), ("gap", (m,)), ("jacobian", (2 * m, NV)),
        ("work", (problem_size(m),)), ("foot_anchor_x", (2,)), ("foot_pitch", (2,)),
        ("foot_slip", (2,)), ("stats", (N_STATS,)), ("dyn_work", (DYN_WORK_ROWS, NV)),
        ("scratch", (scratch_sizes(m)[0],)),
    )  # fmt: skip


def _views(buf: np.ndarray, fields: tuple) -> dict[str, np.ndarray]:
    views, o = {}, 0
    for name, shape in fields:
        n = int(np.prod(shape))
        views[name] = buf[o : o + n].reshape(shape)
        o += n
    return views


def new_packed_data(m: int) -> tuple[SimData, np.ndarray, np.ndarray]:
    """Fresh state of a run with ``m`` contacts: ``(SimData of views, float buf, int buf)``."""
    fields = _data_sizes(m)
    df = np.zeros(sum(int(np.prod(s)) for _, s in fields))
    n_int = scratch_sizes(m)[1]
    di = np.zeros(3 * m + n_int, dtype=np.int64)
    views = _views(df, fields)
    views["foot_anchor_x"][:] = np.nan
    ints = _views(di, (("active", (m,)), ("mode", (m,)), ("candidates", (m,)),
                       ("scratch_i", (n_int,))))  # fmt: skip
    ints["mode"][:] = NONE
    return SimData(**views, **ints), df, di


@njit(cache=True, error_model="numpy", inline="always")
def unpack_data(df: np.ndarray, di: np.ndarray, m: int) -> SimData:
    """Rebuild the :class:`SimData` of the buffers of :func:`new_packed_data` (same field order).

    Borrowed views (:func:`_borrow`): for use inside a compiled call only.
    """
    v = NV
    q = _borrow(df, 0, (v,))
    v_ = _borrow(df, v, (v,))
    force = _borrow(df, 2 * v, (v,))
    ext = _borrow(df, 3 * v, (v,))
    v_free = _borrow(df, 4 * v, (v,))
    tmp = _borrow(df, 5 * v, (v,))
    fx = _borrow(df, 6 * v, (v,))
    fz = _borrow(df, 7 * v, (v,))
    fth = _borrow(df, 8 * v, (v,))
    o = 9 * v
    M = _borrow(df, o, (v, v))
    o += v * v
    nle = _borrow(df, o, (v,))
    o += v
    L = _borrow(df, o, (v, v))
    o += v * v
    inv = _borrow(df, o, (v,))
    o += v
    impulse = _borrow(df, o, (m, 2))
    position = _borrow(df, o + 2 * m, (m, 2))
    velocity = _borrow(df, o + 4 * m, (m, 2))
    gap = _borrow(df, o + 6 * m, (m,))
    o += 7 * m
    jac = _borrow(df, o, (2 * m, v))
    o += 2 * m * v
    nw = NV * 2 * m + 4 * m * m + 3 * 2 * m + m  # stages.problem_size (a test checks it)
    work = _borrow(df, o, (nw,))
    o += nw
    anchor = _borrow(df, o, (2,))
    pitch = _borrow(df, o + 2, (2,))
    slip = _borrow(df, o + 4, (2,))
    stats = _borrow(df, o + 6, (N_STATS,))
    o += 6 + N_STATS
    dyn = _borrow(df, o, (DYN_WORK_ROWS, v))
    o += DYN_WORK_ROWS * v
    # stages.scratch_sizes (a test checks it)
    scratch = _borrow(df, o, (6 * m + 8 * m * m + 10 * m,))
    return SimData(
        q=q, v=v_, force=force, external_force=ext, v_free=v_free, tmp=tmp, frame_x=fx,
        frame_z=fz, frame_pitch=fth, M=M, nle=nle, chol_L=L, chol_inv_diag=inv,
        impulse=impulse, position=position, velocity=velocity, gap=gap, jacobian=jac,
        active=_borrow(di, 0, (m,)), mode=_borrow(di, m, (m,)),
        candidates=_borrow(di, 2 * m, (m,)), work=work, foot_anchor_x=anchor,
        foot_pitch=pitch, foot_slip=slip, stats=stats, dyn_work=dyn, scratch=scratch,
        scratch_i=_borrow(di, 3 * m, (5 * m,)),
    )  # fmt: skip


def _trace_sizes(n: int, m: int, nf: int) -> tuple[tuple[str, tuple[int, ...]], ...]:
    s = n + 1
    return (
        ("q9", (s, NV)), ("v9", (s, NV)), ("corner_position", (s, m, 2)),
        ("corner_velocity", (s, m, 2)), ("kinetic_energy", (s,)), ("potential_energy", (s,)),
        ("foot_slip", (s, 2)), ("torque", (n, NJ)), ("impulse", (n, m, 2)),
        ("stats", (n, N_STATS)), ("external_force", (n, nf, 2)),
    )  # fmt: skip


def new_packed_trace(
    n: int, m: int, nf: int
) -> tuple[SimTrace, np.ndarray, np.ndarray, np.ndarray]:
    """Allocate the records of a run: ``(SimTrace, external forces (n, nf, 2), floats, modes)``.

    As :meth:`SimTrace.empty` (NaN states until written, zero steps, modes -1).
    """
    fields = _trace_sizes(n, m, nf)
    tf = np.zeros(sum(int(np.prod(s)) for _, s in fields))
    views = _views(tf, fields)
    for name in ("q9", "v9", "corner_position", "corner_velocity", "kinetic_energy",
                 "potential_energy", "foot_slip"):  # fmt: skip
        views[name][...] = np.nan
    tm = np.full((n, m), -1, dtype=np.int8)
    ext = views.pop("external_force")
    return SimTrace(**views, mode=tm), ext, tf, tm


@njit(cache=True, error_model="numpy", inline="always")
def unpack_trace(tf: np.ndarray, tm: np.ndarray, m: int, nf: int, n: int):
    """``(SimTrace, external forces)`` of the buffers of :func:`new_packed_trace`.

    Borrowed views (:func:`_borrow`): for use inside a compiled call only.
    """
    s = n + 1
    o = 0
    q9 = _borrow(tf, o, (s, NV))
    o += s * NV
    v9 = _borrow(tf, o, (s, NV))
    o += s * NV
    cp = _borrow(tf, o, (s, m, 2))
    o += s * m * 2
    cv = _borrow(tf, o, (s, m, 2))
    o += s * m * 2
    ke = _borrow(tf, o, (s,))
    pe = _borrow(tf, o + s, (s,))
    o += 2 * s
    slip = _borrow(tf, o, (s, 2))
    o += 2 * s
    tau = _borrow(tf, o, (n, NJ))
    o += n * NJ
    imp = _borrow(tf, o, (n, m, 2))
    o += n * m * 2
    stats = _borrow(tf, o, (n, N_STATS))
    o += n * N_STATS
    ext = _borrow(tf, o, (n, nf, 2))
    trace = SimTrace(
        q9=q9, v9=v9, corner_position=cp, corner_velocity=cv, kinetic_energy=ke,
        potential_energy=pe, foot_slip=slip, torque=tau, impulse=imp, stats=stats, mode=tm,
    )  # fmt: skip
    return trace, ext


@njit(cache=True, error_model="numpy")
def prepare_packed(mf: np.ndarray, mi: np.ndarray, df: np.ndarray, di: np.ndarray) -> None:
    """``M`` and ``C v + g`` at the current state (:func:`mass_and_bias`)."""
    m, _, _ = _shapes(mi)
    _, chain, _, _ = unpack_constants(mf, mi)
    d = unpack_data(df, di, m)
    mass_and_bias(chain, d.q, d.v, d.M, d.nle, d.dyn_work)


@njit(cache=True, error_model="numpy")
def step_packed(
    mf: np.ndarray, mi: np.ndarray, df: np.ndarray, di: np.ndarray, tf: np.ndarray,
    tm: np.ndarray, torque: np.ndarray, k: int,
) -> tuple[int, int, float]:  # fmt: skip
    """Step ``k`` of the per-step path on the packed records (module docstring).

    The external forces (:func:`external_force`), :func:`~.stages.step`, then
    :func:`mass_and_bias` at the new state when a step was taken. Returns the
    step's ``(status, fall code, value)``.
    """
    m, nf, ns = _shapes(mi)
    model, chain, ext_w, ext_F = unpack_constants(mf, mi)
    d = unpack_data(df, di, m)
    trace, ext_rec = unpack_trace(tf, tm, m, nf, ns)
    if nf > 0:
        external_force(chain, d.v, d.dyn_work, ext_w, ext_F, k, d.external_force, ext_rec)
    status, code, value = step(model, d, trace, torque, k)
    if status == OK and code == 0:
        mass_and_bias(chain, d.q, d.v, d.M, d.nle, d.dyn_work)
    return status, code, value
