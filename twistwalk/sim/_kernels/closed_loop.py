"""The own engine's dynamics terms, external forces and its compiled closed loop.

* :func:`mass_and_bias` -- ``M(q)`` and ``C(q, v) v + g(q)`` of the floating model by
  the planar CRBA / RNEA of the controller's kernels
  (:func:`twistwalk.control._kernels.dynamics.chain_dynamics`, one definition; checked
  against Pinocchio when a :class:`~twistwalk.sim.stepper.Simulator` is built);
* :func:`external_force` -- the generalised force ``sum_j w_j J_j^T F_j`` of the
  external forces of a step (point Jacobians from the same chain's frames);
* :func:`closed_loop` -- steps ``k0 .. k_end - 1`` of a run with the compiled walking
  controller, in one call: per step the dynamics terms, the state's observation and
  fall checks (the :class:`~twistwalk.sim.events.FallDetector` thresholds and the
  stance-foot tip check), the controller kernel, the external forces and the
  rest of the step (:func:`~twistwalk.sim._kernels.stages.advance`). It leaves the
  kernel *before* the controller call of a step that Python must take (a fall, a
  non-finite state, a stance foot near its tip threshold) and *after* a call whose
  projection Python must solve (an empty feasible set) or a failed step: the per-step
  Python path then takes that step with the same operations
  (:meth:`twistwalk.sim.stepper.Simulator.run`).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from twistwalk.control._kernels.dynamics import chain_dynamics, point_state
from twistwalk.control._kernels.layout import Flag, PlanarChain, borrowed
from twistwalk.control._kernels.packed import _model as _ctl_model
from twistwalk.control._kernels.packed import _state as _ctl_state
from twistwalk.control._kernels.walking import NEEDS_PROJECTION, controller_call
from twistwalk.model.feet import foot_pitch_from_corners
from twistwalk.sim._kernels.layout import SimData, SimModel, SimTrace
from twistwalk.sim._kernels.stages import OK, advance, observe_state

__all__ = [
    "EV_END",
    "EV_PROJECT",
    "EV_PYTHON",
    "EV_STATUS",
    "TIP_MARGIN",
    "closed_loop",
    "external_force",
    "mass_and_bias",
]

#: Events of :func:`closed_loop`: the chunk is done; Python takes step ``k`` (before the
#: controller call); Python finishes call ``k``'s projection, then takes the step; step
#: ``k`` failed (``info``: its :class:`~twistwalk.sim._kernels.stages.StepStatus`).
EV_END, EV_PYTHON, EV_PROJECT, EV_STATUS = 0, 1, 2, 3
#: The kernel hands a state to Python's stance-foot check once the pitch is within this
#: relative margin of the threshold (Python decides, with its own formula and message).
TIP_MARGIN = 1e-9

_STANCE = int(Flag.STANCE)
_LANDING = int(Flag.LANDING)


@njit(cache=True, error_model="numpy")
def mass_and_bias(
    chain: PlanarChain, q: np.ndarray, v: np.ndarray, M: np.ndarray, nle: np.ndarray,
    work: np.ndarray,
) -> None:  # fmt: skip
    """``M(q)`` into ``M`` and ``C v + g`` into ``nle``; ``work`` (16, n): SimData.dyn_work.

    Rows 5-12 of ``work`` keep the joint frames of the state (for :func:`external_force`).
    """
    chain_dynamics(chain, q, v, M, work[0], work[1], work[2:4], work[4, :3], work[5:13],
                   work[13:16])  # fmt: skip
    for j in range(q.shape[0]):
        nle[j] = work[0, j] + work[1, j]


@njit(cache=True, error_model="numpy")
def external_force(
    chain: PlanarChain, v: np.ndarray, work: np.ndarray, ext_w: np.ndarray, ext_F: np.ndarray,
    k: int, gen: np.ndarray, rec: np.ndarray,
) -> None:  # fmt: skip
    """Generalised external force of step ``k`` into ``gen``; the applied forces into ``rec[k]``.

    Force ``j`` acts at point ``j`` of ``chain`` with ``ext_w[j, k] ext_F[j]`` (the
    weight: the part of the step in its window); ``work``: SimData.dyn_work, whose
    frames :func:`mass_and_bias` computed at the state.
    """
    frames = work[5:13]
    J = work[13:15]
    out = work[15, :5]
    for i in range(gen.shape[0]):
        gen[i] = 0.0
    for j in range(ext_w.shape[0]):
        w = ext_w[j, k]
        if w <= 0.0:
            continue
        point_state(chain, frames, j, v, J, out)
        fx = w * ext_F[j, 0]
        fz = w * ext_F[j, 1]
        for i in range(gen.shape[0]):
            gen[i] += J[0, i] * fx + J[1, i] * fz
        rec[k, j, 0] = fx
        rec[k, j, 1] = fz


@njit(cache=True, error_model="numpy", inline="always")
def _near_tip(
    pos: np.ndarray, flags: np.ndarray, corner_index: np.ndarray, tip_rad: float
) -> bool:  # fmt: skip
    """Whether the stance foot's pitch is near or past ``tip_rad`` outside a landing.

    ``pos``: the contacts' positions (SimData.position).
    """
    if tip_rad <= 0.0 or flags[_LANDING] != 0:
        return False
    s = flags[_STANCE]
    hi = corner_index[2 * s]
    ti = corner_index[2 * s + 1]
    pitch = foot_pitch_from_corners(pos[hi, 0], pos[hi, 1], pos[ti, 0], pos[ti, 1])
    return abs(pitch) > tip_rad * (1.0 - TIP_MARGIN)


@njit(cache=True, error_model="numpy")
def closed_loop(
    model: SimModel, d: SimData, trace: SimTrace, chain: PlanarChain, ext_w: np.ndarray,
    ext_F: np.ndarray, ext_rec: np.ndarray, mf: np.ndarray, mi: np.ndarray, sf: np.ndarray,
    flags: np.ndarray, log: np.ndarray, corner_index: np.ndarray, active: np.ndarray,
    tip_rad: float, t0: float, k0: int, k_end: int, call0: int,
) -> tuple[int, int, int]:  # fmt: skip
    """Take steps ``k0 .. k_end - 1`` with the compiled walking controller: ``(k, event, info)``.

    ``mf`` .. ``flags``, ``log``: the controller's packed records
    (:mod:`twistwalk.control._kernels.packed`), ``call0`` its next call's row;
    ``corner_index``: the rows of its four foot corners in the contacts; ``active``
    (m,) bool scratch; ``tip_rad``: the stance-foot check's threshold (<= 0: off).
    ``k`` is the step the event is at (module docstring; ``k_end`` at EV_END).
    """
    # the records unowned: no reference counting at the calls (layout.borrowed)
    model, d, trace, chain = borrowed(model), borrowed(d), borrowed(trace), borrowed(chain)
    ext_w, ext_F, ext_rec = borrowed(ext_w), borrowed(ext_F), borrowed(ext_rec)
    log, corner_index, active = borrowed(log), borrowed(corner_index), borrowed(active)
    flags = borrowed(flags)
    cm = _ctl_model(borrowed(mf), borrowed(mi))
    st = _ctl_state(borrowed(sf), flags)
    h = model.dt_s
    work = d.dyn_work
    for k in range(k0, k_end):
        t = t0 + k * h
        mass_and_bias(chain, d.q, d.v, d.M, d.nle, work)
        status, code, _ = observe_state(model, d, trace, k)
        if status != OK or code > 0 or _near_tip(d.position, flags, corner_index, tip_rad):
            return k, EV_PYTHON, 0
        for i in range(active.shape[0]):
            active[i] = d.active[i] != 0
        bits = controller_call(cm, st, t, d.q, d.v, active, corner_index, True, log,
                               call0 + k - k0)  # fmt: skip
        if bits & NEEDS_PROJECTION:
            return k, EV_PROJECT, bits
        external_force(chain, d.v, work, ext_w, ext_F, k, d.external_force, ext_rec)
        status = advance(model, d, trace, st.tau, k)
        if status != OK:
            return k, EV_STATUS, status
    mass_and_bias(chain, d.q, d.v, d.M, d.nle, work)  # at the state Python takes over
    return k_end, EV_END, 0
