"""The MuJoCo engine's per-step bookkeeping, compiled: the state's record, the feet, the forces.

:class:`twistwalk.sim.mujoco_engine.MujocoSimulator` runs MuJoCo's split step from
Python; what it does with MuJoCo's arrays between the two halves is here, two calls
a step on the arrays MuJoCo keeps for the data's life (views, no copies):

* :func:`observe_state` (after ``mj_step1``): the record of state ``k`` (``q9``,
  ``v9``, the energies), the feet's pitch and touching flags, the slip of a flat
  foot, and the first violated fall threshold (:func:`~twistwalk.sim.events.fall_code`,
  the own engine's checks on the same definitions);
* :func:`store_torques` (after the controller): MuJoCo's ``ctrl`` and the torque
  record, and whether every torque is below MuJoCo's :data:`MUJOCO_MAX_VALUE`;
* :func:`record_contacts` (after ``mj_step2``): step ``k``'s (normal, tangential)
  force on each corner from its MuJoCo contact sensor, in the world frame of a
  contact frame seen before, the step's record row and the contact view's forces
  and loaded flags; it declines (returns 1, nothing written) when a corner has
  several contacts or a contact frame not seen yet: the engine then reads MuJoCo's
  contact list in Python.

The arithmetic is the Python loop's, operation for operation (results bit-identical).
The engine calls the kernels' compiled entry points (the same argument types every
step), with few arrays: each array argument costs its unboxing at every call.
"""

from __future__ import annotations

import numpy as np
from numba import carray, njit, types
from numba.extending import intrinsic

from twistwalk.model.feet import foot_pitch_from_corners
from twistwalk.sim.events import fall_code

__all__ = [
    "FEET_SIZE",
    "MUJOCO_MAX_VALUE",
    "PLACES_SIZE",
    "SENSOR_SIZE",
    "STATE_SIZE",
    "observe_state",
    "record_contacts",
    "store_torques",
]

#: The numbers of a corner's contact sensor (``_SENSOR_DATA`` of the engine): the number
#: of contacts, the force (3), the distance, the normal (3) and the first tangent (3).
SENSOR_SIZE = 11
#: ``feet`` of :func:`observe_state`: the pitch of each foot (rad), whether it touches
#: (0/1), the heel's x where it became flat (m; NaN while it is not flat), then the fall
#: thresholds (:meth:`~twistwalk.sim.events.FallDetector.thresholds`, 4).
FEET_SIZE = 10
#: A row of the state record of :func:`observe_state`: ``q9`` (9), ``v9`` (9), MuJoCo's
#: (potential, kinetic) energy, the slip of each foot (NaN while it is not flat).
STATE_SIZE = 22
#: MuJoCo's mjMAXVAL: a control or an acceleration beyond it is zeroed or resets the data.
MUJOCO_MAX_VALUE = 1e10
#: ``places`` of the kernels, int64: the addresses of the arrays (MuJoCo's and the run's,
#: alive for the run), then the sizes. An array argument costs its unboxing at every
#: call (about 50 ns each); the kernels take one array of addresses instead.
(QPOS, QVEL, ENERGY, SITES, STATES, ACTIVE, FEET, SENSORS, REC, NITER, GRADIENT, FORCE,
 CTRL, TORQUES, NV, M, N, GRADIENT_STRIDE, CORNERS) = range(19)  # fmt: skip
#: Where the m sensors' addresses start in ``places``, after the 4 corner indices.
ADR = CORNERS + 4
#: The length of ``places`` for the m = 4 corners.
PLACES_SIZE = ADR + 4


def _pointer(dtype: types.Type) -> object:
    """Return a compiled cast of an integer address to a pointer to ``dtype``."""

    @intrinsic
    def cast(typingctx, address):  # noqa: ARG001 (numba's signature)
        ptr = types.CPointer(dtype)

        def codegen(context, builder, signature, args):  # noqa: ARG001
            return builder.inttoptr(args[0], context.get_value_type(ptr))

        return ptr(types.int64), codegen

    return cast


_f64, _i32, _u8 = _pointer(types.float64), _pointer(types.int32), _pointer(types.uint8)


@njit(cache=True, error_model="numpy", inline="always")
def _vec(places: np.ndarray, at: int, size: int) -> np.ndarray:
    """Return the float64 array of ``size`` numbers at the address ``places[at]``."""
    return carray(_f64(places[at]), (size,))


@njit(cache=True, error_model="numpy", inline="always")
def _mat(places: np.ndarray, at: int, rows: int, cols: int) -> np.ndarray:
    """Return the (rows, cols) C float64 array at the address ``places[at]``."""
    return carray(_f64(places[at]), (rows, cols))


@njit(cache=True, error_model="numpy", inline="always")
def _flags(places: np.ndarray) -> np.ndarray:
    """Return the contact view's (m,) loaded flags (numpy bool: one byte each)."""
    return carray(_u8(places[ACTIVE]), (places[M],))


@njit(cache=True, error_model="numpy", inline="always")
def _record_state(
    k: int, qpos: np.ndarray, qvel: np.ndarray, energy: np.ndarray, states: np.ndarray
) -> None:
    """Row ``k`` of the state record: ``q9``, ``v9``, MuJoCo's (potential, kinetic) energy."""
    nv = qpos.shape[0]
    for j in range(nv):
        states[k, j] = qpos[j]
        states[k, nv + j] = qvel[j]
    states[k, 2 * nv] = energy[0]
    states[k, 2 * nv + 1] = energy[1]


@njit(cache=True, error_model="numpy", inline="always")
def _update_foot(
    s: int, sites: np.ndarray, heel: int, toe: int, active: np.ndarray,
    slip: np.ndarray, feet: np.ndarray,
) -> None:  # fmt: skip
    """Foot ``s``: its pitch, whether it touches; the slip of its heel while it is flat.

    A foot is flat while both corners carried load during the last step; its heel's
    x then is anchored at the first flat state, and ``slip[s]`` is the distance
    from it (NaN, unwritten, while the foot is not flat).
    """
    on_heel = active[heel]
    on_toe = active[toe]
    hx = sites[heel, 0]
    feet[s] = foot_pitch_from_corners(hx, sites[heel, 2], sites[toe, 0], sites[toe, 2])
    feet[2 + s] = 1.0 if (on_heel or on_toe) else 0.0
    if on_heel and on_toe:
        if feet[4 + s] != feet[4 + s]:  # NaN: the foot became flat
            feet[4 + s] = hx
        slip[s] = abs(hx - feet[4 + s])
    else:
        feet[4 + s] = np.nan


@njit(cache=True, error_model="numpy")
def observe_state(k: int, places: np.ndarray) -> tuple[int, float]:
    """Record state ``k``, update the feet; return its first violated fall check.

    Parameters
    ----------
    k : int
        The state's index.
    places : numpy.ndarray
        (:data:`PLACES_SIZE`,) int64: the addresses of the arrays (MuJoCo's
        ``qpos``, ``qvel`` (nv,) and ``energy`` (2,) at the state; the (m, 3) world
        positions of the corner sites; the run's (n + 1, :data:`STATE_SIZE`) state
        record, whose row ``k`` is written (a foot's slip only while it is flat); the
        contact view's (m,) loaded flags; the (:data:`FEET_SIZE`,) feet's state, updated,
        and the fall thresholds, all disabled: no fall), the sizes and the corner indices
        of the left heel and toe, the right heel and toe.

    Returns
    -------
    tuple
        ``(code, value)`` of :func:`~twistwalk.sim.events.fall_code` (0: no fall).
    """
    nv, m = places[NV], places[M]
    qpos = _vec(places, QPOS, nv)
    states = _mat(places, STATES, places[N] + 1, STATE_SIZE)
    feet = _vec(places, FEET, FEET_SIZE)
    sites = _mat(places, SITES, m, 3)
    active = _flags(places)
    _record_state(k, qpos, _vec(places, QVEL, nv), _vec(places, ENERGY, 2), states)
    slip = states[k, 2 * nv + 2 : 2 * nv + 4]
    c = CORNERS
    _update_foot(0, sites, places[c], places[c + 1], active, slip, feet)
    _update_foot(1, sites, places[c + 2], places[c + 3], active, slip, feet)
    return fall_code(qpos, feet[0:2], feet[2:4], slip, feet[6:10])


@njit(cache=True, error_model="numpy")
def store_torques(k: int, tau: np.ndarray, places: np.ndarray) -> bool:
    """Write ``tau`` to MuJoCo's ``ctrl`` and row ``k`` of the (n, nu) torque record.

    Returns whether every torque is finite and below :data:`MUJOCO_MAX_VALUE` (MuJoCo
    would zero every control silently; the engine raises).
    """
    ctrl = _vec(places, CTRL, tau.shape[0])
    torques = _mat(places, TORQUES, places[N], tau.shape[0])
    ok = True
    for j in range(tau.shape[0]):
        x = tau[j]
        ctrl[j] = x
        torques[k, j] = x
        if not abs(x) < MUJOCO_MAX_VALUE:  # NaN fails too
            ok = False
    return ok


@njit(cache=True, error_model="numpy", inline="always")
def _frame_of(sensors: np.ndarray, a: int, frames: np.ndarray) -> int:
    """Index of the seen frame with the sensor's normal and first tangent (-1: none)."""
    for j in range(frames.shape[0]):
        same = True
        for c in range(6):
            if sensors[a + 5 + c] != frames[j, c]:
                same = False
                break
        if same:
            return j
    return -1


@njit(cache=True, error_model="numpy", inline="always")
def _sensors_readable(sensors: np.ndarray, adr: np.ndarray, frames: np.ndarray) -> bool:
    """Whether every corner has no contact, or one in a contact frame seen before."""
    for a in adr:
        found = sensors[a]
        if found == 0.0:
            continue
        if found != 1.0 or _frame_of(sensors, a, frames) < 0:
            return False
    return True


@njit(cache=True, error_model="numpy")
def record_contacts(k: int, places: np.ndarray, frames: np.ndarray) -> int:
    """Step ``k``'s corner forces from the contact sensors: the record row, the contact view.

    Parameters
    ----------
    k : int
        The step's index.
    places : numpy.ndarray
        As :func:`observe_state`'s, here: the addresses of MuJoCo's ``sensordata``
        (corner ``i``'s sensor starts at ``places[ADR + i]``, :data:`SENSOR_SIZE`
        numbers), ``solver_niter`` (int32) and ``solver.gradient`` (every
        ``places[GRADIENT_STRIDE]``-th number), of the run's (n, 2 m + 4) step record
        (row ``k`` gets each corner's (normal z, tangential x) force, the bits of the
        corners with a contact, the deepest penetration, the solver's iterations and its
        last gradient norm), of the contact view's (m,) loaded flags and (m, 2) forces
        (written).
    frames : numpy.ndarray
        (f, 9) the contact frames seen in MuJoCo's contact list (rows: normal, first
        and second tangent, world), matched by their first 6 numbers.

    Returns
    -------
    int
        0, or 1 (nothing written) when a corner has several contacts or a contact
        frame not in ``frames``.
    """
    m = places[M]
    adr = places[ADR : ADR + m]
    sensors = _vec(places, SENSORS, adr.max() + SENSOR_SIZE)
    if not _sensors_readable(sensors, adr, frames):
        return 1
    rec = _mat(places, REC, places[N], 2 * m + 4)
    active = _flags(places)
    force = _mat(places, FORCE, m, 2)
    listed = 0
    deepest = 0.0
    for i in range(m):
        a = adr[i]
        fn = 0.0
        ft = 0.0
        if sensors[a] != 0.0:
            f = frames[_frame_of(sensors, a, frames)]
            f0 = sensors[a + 1]
            f1 = sensors[a + 2]
            f2 = sensors[a + 3]
            fn = 0.0 + (f[2] * f0 + f[5] * f1 + f[8] * f2)
            ft = 0.0 + (f[0] * f0 + f[3] * f1 + f[6] * f2)
            listed |= 1 << i
            if -sensors[a + 4] > deepest:  # max(deepest, -dist)
                deepest = -sensors[a + 4]
        rec[k, 2 * i] = fn
        rec[k, 2 * i + 1] = ft
        force[i, 0] = fn
        force[i, 1] = ft
        active[i] = fn > 0.0
    iterations = carray(_i32(places[NITER]), (1,))[0]
    rec[k, 2 * m] = listed
    rec[k, 2 * m + 1] = deepest
    rec[k, 2 * m + 2] = iterations
    stride = places[GRADIENT_STRIDE]
    gradient = _vec(places, GRADIENT, max(iterations, 1) * stride)
    rec[k, 2 * m + 3] = gradient[(iterations - 1) * stride] if iterations > 0 else 0.0
    return 0
