"""Parasitic dynamics between the plant and the controller: delay, actuator lag, noise, encoders.

The paper leaves open how the finite-time (twisting) loop tolerates the
imperfections of a real robot's loop. This module puts them between any
engine and any controller, without knowing either: :class:`ParasiticLoop`
wraps a controller callable ``controller(t_s, q9, v9[, contact]) -> tau`` and
is itself one, so that an engine (:class:`twistwalk.sim.Simulator`, or
another one) calls it in the controller's place.

The loop, at every call ``k`` (time ``t_k``, step ``h = dt_s``)
----------------------------------------------------------------
1. **The plant's true state** ``(q9, v9)`` and contact observation, as the
   engine gives them.
2. **Sensor noise** (``angle_noise_rad``, ``rate_noise_rad_s``): white Gaussian
   noise of that standard deviation is added to the angles ``q9[2:]`` and the
   rates ``v9[2:]``, independently per coordinate and per call.
3. **Quantisation** (``quantisation_rad`` = step ``Δ``): the noisy angles are
   rounded to the nearest multiple of ``Δ``, ``Δ round(θ / Δ)`` (error within
   ``±Δ/2``, unbiased; an encoder that truncates its counts differs by the
   constant ``Δ/2``, which calibration removes). The rates are not quantised.
4. **Measurement delay** (``delay_s`` = ``n h``): the measurement of step 3 and
   the contact observation enter a buffer; the controller is given the ones of
   call ``k - n``.
5. **The controller** computes its command ``tau_cmd`` from ``(t_k, measured q9,
   measured v9, delayed contact)``.
6. **Actuator lag** (``actuator_lag_s`` = ``T``): a first-order lag per joint,
   ``T dτ/dt = τ_cmd - τ``, integrated exactly for a command held over the step
   (zero-order hold): ``τ += (1 - exp(-h/T)) (τ_cmd - τ)``. The value after the
   update (the lag's state at the end of the step) is returned to the engine
   and applied over the step, so ``T -> 0`` gives the command itself and the
   lag adds no hidden one-step delay. The lag starts at the first command
   (``τ = τ_cmd`` at call 0): the actuators are taken to be settled on it, not
   starting from zero torque (which would drop the robot at ``t = 0``).
7. **The applied torque** ``τ`` goes back to the engine.

Noise before quantisation is the order of a digital sensor: the analogue error
comes first and what the controller reads is on the sensor's grid (a noise
below ``Δ/2`` is then partly hidden by the rounding, as on the real sensor).

Decisions
---------
Which coordinates.
    The angles ``q9[2:]`` (torso pitch: an IMU; the six joints: encoders) and
    their rates ``v9[2:]`` get the noise, the angles the quantisation. The
    base position ``q9[:2]`` and velocity ``v9[:2]`` pass unchanged: no sensor
    measures them on the robot; they stand for the state estimator that
    places the robot from the stance foot on the ground, and the controller
    computes the foot corners (impact, scuff and landing detection) from
    them. Noise on them would move the stance foot in the world by
    millimetres per step, a different (estimator) error. The noisy angles
    still move the computed corners, through the legs' kinematics, as on the
    robot. (A consistent estimator -- base from the stance foot and the
    measured angles -- needs the model and the stance; it is not modelled
    here.) The rates are their own measurement (gyro, filtered encoder
    rates), not differences of the quantised angles.
Contact under delay.
    The contact observation is delayed with the state (a measurement is
    consistent: the contact flags of call ``k - n`` with the state of call ``k
    - n``), as a :class:`ContactSnapshot` copying ``frames``, ``active`` and
    ``force_N`` -- the part of a contact observation a controller may read.
    Without delay the engine's own contact object is passed (everything it
    offers stays available). ``contact=None`` is passed on as ``None``.
A delay that is not a multiple of ``h``.
    Refused (:class:`~twistwalk.errors.ParameterError` naming the two nearest
    multiples): rounding would silently run another experiment than the one
    asked for, and a delay sweep belongs on the step grid. ``delay_s`` within
    ``1e-6 h`` of ``n h`` counts as ``n h`` (floating point);
    :attr:`ParasiticLoop.delay_steps` and :attr:`ParasiticLoop.delay_s` give
    the delay used, :func:`delay_steps` makes the check (for options that know
    both the delay and the step, to refuse before a run).
The first ``n`` calls.
    No measurement older than the first exists: calls ``0 .. n-1`` give the
    controller the measurement of call 0 (with its noise and its contact
    snapshot), as if the sensors had been reading the initial state before
    the start. The time ``t_s`` passed is always the current one (the
    controller's clock is not delayed, its measurement is).
Randomness.
    One ``numpy.random.Generator(PCG64(seed))`` per loop, its own. When any
    noise is on, call ``k`` takes the ``k``-th ``standard_normal(14)`` of its
    stream: 7 for the angles ``q9[2:]``, then 7 for the rates ``v9[2:]``, scaled
    by the two standard deviations (so the angle noise of a seed is the same
    with or without rate noise). The loop draws them 256 calls at a time, the
    same numbers as call by call. Same seed and options -> the same numbers,
    whatever the engine. No noise: no draws.
Zero options.
    :class:`ParasiticOptions()` changes nothing: the controller receives the
    engine's arrays' values and contact object, and the engine gets the
    controller's torques bit for bit (a copy).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable
from dataclasses import asdict, dataclass, fields
from typing import Any

import numpy as np

from twistwalk.errors import ParameterError, ShapeError
from twistwalk.sim.stepper import _accepts_four_args  # the engines' own test

__all__ = [
    "OPTION_FIELDS",
    "ContactSnapshot",
    "ParasiticLoop",
    "ParasiticOptions",
    "delay_steps",
]

#: Coordinates of q9 / v9 that are measured (torso pitch and the six joints).
MEASURED = slice(2, 9)

_N_MEASURED = 7
_DELAY_TOLERANCE_STEPS = 1e-6
_NOISE_BLOCK = 256  # calls of noise drawn at once (the stream is the same as call by call)
_FLOAT_FIELDS = ("delay_s", "actuator_lag_s", "rate_noise_rad_s", "angle_noise_rad",
                 "quantisation_rad")  # fmt: skip


@dataclass(frozen=True)
class ParasiticOptions:
    """The parasitic dynamics of the loop (all zero: none); see the module docstring.

    Attributes
    ----------
    delay_s : float
        Measurement delay (s), ``>= 0``, a multiple of the loop's step: the
        controller gets the measurement (state and contact observation) taken
        ``delay_s`` earlier.
    actuator_lag_s : float
        Time constant ``T`` (s), ``>= 0``, of the first-order lag from the
        commanded to the applied torque (exact zero-order-hold update, started
        at the first command); 0: none.
    rate_noise_rad_s : float
        Standard deviation (rad/s), ``>= 0``, of the white Gaussian noise added
        to the rates ``v9[2:]`` at every call.
    angle_noise_rad : float
        Standard deviation (rad), ``>= 0``, of the white Gaussian noise added
        to the angles ``q9[2:]`` at every call (before the quantisation).
    quantisation_rad : float
        Encoder step ``Δ`` (rad), ``>= 0``, of the angles ``q9[2:]``: rounded to
        the nearest multiple; 0: none.
    seed : int
        Seed (``>= 0``) of the noise generator ``Generator(PCG64(seed))``.
    """

    delay_s: float = 0.0
    actuator_lag_s: float = 0.0
    rate_noise_rad_s: float = 0.0
    angle_noise_rad: float = 0.0
    quantisation_rad: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        for name in _FLOAT_FIELDS:
            value = getattr(self, name)
            if (
                isinstance(value, bool)
                or not isinstance(value, numbers.Real)
                or not math.isfinite(value)
                or value < 0
            ):
                raise ParameterError(
                    f"{name}={value!r} must be a finite number >= 0 (ParasiticOptions.{name}; "
                    f"0 turns it off)"
                )
            object.__setattr__(self, name, float(value))
        seed = self.seed
        if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0:
            raise ParameterError(
                f"seed={seed!r} must be an integer >= 0 (ParasiticOptions.seed, the noise seed)"
            )
        object.__setattr__(self, "seed", int(seed))

    @property
    def active(self) -> bool:
        """Whether any parasitic effect is on (the seed alone changes nothing)."""
        return any(getattr(self, name) != 0.0 for name in _FLOAT_FIELDS)

    def to_dict(self) -> dict[str, float | int]:
        """Return the options as a JSON-ready dict (field name -> float, ``seed`` int)."""
        return asdict(self)


#: The option names, in declaration order (the CLI flags and the record fields use them).
OPTION_FIELDS: tuple[str, ...] = tuple(f.name for f in fields(ParasiticOptions))


class ContactSnapshot:
    """A frozen copy of a contact observation: ``frames``, ``active``, ``force_N``.

    What a delayed measurement hands the controller in place of the engine's
    (live, reused) contact object. ``active`` and ``force_N`` return new
    writable arrays at each read (as :class:`twistwalk.sim.ContactState` does
    for ``force_N``), so nothing a controller does changes the snapshot.

    Parameters
    ----------
    frames : sequence of str
        Contact frame names, the order of the per-contact arrays.
    active : array_like of bool, shape (m,)
        Whether each contact had a positive normal force during the step.
    force_N : array_like, shape (m, 2)
        (normal, tangential) mean force of each contact over the step (N).
    """

    __slots__ = ("_active", "_force", "_frames")

    def __init__(self, frames: Any, active: Any, force_N: Any) -> None:
        frames_t = tuple(str(f) for f in frames)
        act = np.array(active, dtype=np.bool_)
        force = np.array(force_N, dtype=float)
        m = len(frames_t)
        if act.shape != (m,) or force.shape != (m, 2):
            raise ShapeError(
                f"ContactSnapshot: {m} frames need active of shape ({m},) and force_N of "
                f"shape ({m}, 2), got {act.shape} and {force.shape}"
            )
        act.flags.writeable = False
        force.flags.writeable = False
        object.__setattr__(self, "_frames", frames_t)
        object.__setattr__(self, "_active", act)
        object.__setattr__(self, "_force", force)

    @classmethod
    def of(cls, contact: Any, like: ContactSnapshot | None = None) -> ContactSnapshot:
        """Return the snapshot of ``contact`` (any object with the three attributes).

        ``like``: an earlier snapshot of the same engine; when ``contact.frames``
        equals its frames and the arrays have its shapes, the checks are skipped
        (the per-call path of :class:`ParasiticLoop`).
        """
        if like is not None and contact.frames == like._frames:
            act = np.array(contact.active, dtype=np.bool_)
            force = np.array(contact.force_N, dtype=float)
            if act.shape == like._active.shape and force.shape == like._force.shape:
                act.flags.writeable = False
                force.flags.writeable = False
                snap = object.__new__(cls)
                object.__setattr__(snap, "_frames", like._frames)
                object.__setattr__(snap, "_active", act)
                object.__setattr__(snap, "_force", force)
                return snap
        return cls(contact.frames, contact.active, contact.force_N)

    def __setattr__(self, name: str, value: object) -> None:
        raise AttributeError(f"ContactSnapshot is frozen: cannot set {name!r}")

    def __delattr__(self, name: str) -> None:
        raise AttributeError(f"ContactSnapshot is frozen: cannot delete {name!r}")

    def __getattr__(self, name: str) -> Any:
        # only reached for names the snapshot does not have (e.g. position_m)
        raise AttributeError(
            f"ContactSnapshot has no {name!r}: a delayed contact observation holds frames, "
            f"active and force_N (and the touching helpers) only"
        )

    @property
    def frames(self) -> tuple[str, ...]:
        """Contact frame names, the order of every per-contact array."""
        return self._frames

    @property
    def active(self) -> np.ndarray:
        """Whether each contact had a positive normal force during the step, (m,) (new array)."""
        return self._active.copy()

    @property
    def force_N(self) -> np.ndarray:
        """(normal, tangential) mean force over the step, (m, 2) N (new array)."""
        return self._force.copy()

    def touching(self, frame: str) -> bool:
        """Whether contact ``frame`` was active."""
        try:
            return bool(self._active[self._frames.index(frame)])
        except ValueError:
            raise KeyError(f"{frame!r} is not a contact frame: {self._frames}") from None

    def foot_touching(self, side: str) -> bool:
        """Whether the heel or the toe of foot ``side`` was active."""
        return any(
            bool(self._active[i])
            for i, name in enumerate(self._frames)
            if name in (f"{side}_heel", f"{side}_toe")
        )

    def __repr__(self) -> str:
        on = [f for f, a in zip(self._frames, self._active, strict=True) if a]
        return f"ContactSnapshot(frames={self._frames}, active={on})"


class ParasiticLoop:
    """A controller seen through delay, noise, quantisation and actuator lag.

    ``loop(t_s, q9, v9, contact=None) -> tau_applied`` has the signature of
    the wrapped controller (the engine passes the contact observation as to
    any four-argument controller; a three-argument controller is called
    without it). The order of the effects and every choice are in the module
    docstring. Attribute reads the loop does not answer go to the wrapped
    controller (``stance``, ``steps``, ``impact_times_s``,
    ``in_impact_phase``, ``log()``, ...), so fall checks and the pipeline
    read it as the controller itself; writes are not forwarded.

    Parameters
    ----------
    controller : callable
        ``controller(t_s, q9, v9)`` or ``controller(t_s, q9, v9, contact)`` ->
        torques (n_joints,).
    options : ParasiticOptions
        The parasitic dynamics.
    dt_s : float
        The engine's step ``h`` (s), ``> 0``: one call per step.

    Attributes
    ----------
    controller : callable
        The wrapped controller.
    options : ParasiticOptions
        The options.
    dt_s : float
        The step.
    delay_steps : int
        The delay in steps ``n`` (``options.delay_s = n dt_s``).
    lag_gain : float
        ``1 - exp(-dt_s / actuator_lag_s)`` (1 without lag).
    calls : int
        Calls made so far.

    Raises
    ------
    ParameterError
        ``dt_s`` not finite and > 0, ``options`` not a :class:`ParasiticOptions`,
        ``controller`` not callable, or ``options.delay_s`` not a multiple of
        ``dt_s`` (the message names the nearest multiples).
    """

    def __init__(
        self, controller: Callable[..., Any], options: ParasiticOptions, dt_s: float
    ) -> None:
        if not callable(controller):
            raise ParameterError(
                f"ParasiticLoop: controller must be callable (t_s, q9, v9[, contact]) -> tau, "
                f"got {type(controller).__name__}"
            )
        if not isinstance(options, ParasiticOptions):
            raise ParameterError(
                f"ParasiticLoop: options must be a ParasiticOptions, got {type(options).__name__}"
            )
        if (
            isinstance(dt_s, bool)
            or not isinstance(dt_s, numbers.Real)
            or not (math.isfinite(dt_s) and dt_s > 0)
        ):
            raise ParameterError(f"ParasiticLoop: dt_s={dt_s!r} must be a finite number > 0")
        dt_s = float(dt_s)
        n = delay_steps(options.delay_s, dt_s)
        self.controller = controller
        self.options = options
        self.dt_s = dt_s
        self.delay_steps = n
        T = options.actuator_lag_s
        self.lag_gain = 1.0 if T == 0.0 else float(-math.expm1(-dt_s / T))
        self.calls = 0
        self._with_contact = _accepts_four_args(controller)
        self._rng = np.random.Generator(np.random.PCG64(options.seed))
        self._noisy = options.angle_noise_rad > 0.0 or options.rate_noise_rad_s > 0.0
        self._noise = np.zeros((0, 2 * _N_MEASURED))
        self._step = options.quantisation_rad
        self._last_snapshot: ContactSnapshot | None = None
        self._noise_scale = np.r_[
            np.full(_N_MEASURED, options.angle_noise_rad),
            np.full(_N_MEASURED, options.rate_noise_rad_s),
        ]
        # measurement ring buffer of n + 1 slots (the newest and the n before it)
        self._ring_q = np.zeros((n + 1, 9))
        self._ring_v = np.zeros((n + 1, 9))
        self._ring_contact: list[Any] = [None] * (n + 1)
        self._applied: np.ndarray | None = None
        # per-call record, grown by doubling
        self._rec_t = np.zeros(1024)
        self._rec_q = np.zeros((1024, 9))
        self._rec_v = np.zeros((1024, 9))
        self._rec_cmd: np.ndarray | None = None
        self._rec_tau: np.ndarray | None = None

    @property
    def delay_s(self) -> float:
        """The delay used (s): ``delay_steps * dt_s``."""
        return self.delay_steps * self.dt_s

    def __getattr__(self, name: str) -> Any:
        # reached only for names the loop does not have: forward to the controller
        if name.startswith("__") or name == "controller":
            raise AttributeError(name)  # not yet set up (copy, pickle): no recursion
        try:
            return getattr(self.controller, name)
        except AttributeError:
            raise AttributeError(
                f"neither the ParasiticLoop nor its controller "
                f"({type(self.controller).__name__}) has an attribute {name!r}"
            ) from None

    def _measure(self, q9: Any, v9: Any) -> tuple[np.ndarray, np.ndarray]:
        """Return the measurement: noise on the angles and rates, then the angles quantised."""
        q = np.array(q9, dtype=float)
        v = np.array(v9, dtype=float)
        if q.shape != (9,) or v.shape != (9,):
            raise ShapeError(
                f"ParasiticLoop: q9 and v9 must have shape (9,), got {q.shape} and {v.shape}"
            )
        if self._noisy:
            i = self.calls % _NOISE_BLOCK
            if i == 0:  # the same stream as one standard_normal(14) per call
                self._noise = self._rng.standard_normal((_NOISE_BLOCK, 2 * _N_MEASURED))
                self._noise *= self._noise_scale
            z = self._noise[i]
            q[MEASURED] += z[:_N_MEASURED]
            v[MEASURED] += z[_N_MEASURED:]
        step = self._step
        if step > 0.0:
            angles = q[MEASURED]
            np.divide(angles, step, out=angles)
            np.rint(angles, out=angles)
            np.multiply(angles, step, out=angles)
        return q, v

    def __call__(self, t_s: float, q9: Any, v9: Any, contact: Any = None) -> np.ndarray:
        """Return the applied torques for the plant's state at ``t_s`` (see the class)."""
        k = self.calls
        q, v = self._measure(q9, v9)
        n = self.delay_steps
        if n == 0:
            q_m, v_m, c_m = q, v, contact
        else:
            snap = None
            if contact is not None:
                snap = ContactSnapshot.of(contact, self._last_snapshot)
                self._last_snapshot = snap
            if k == 0:  # no older measurement: the first one fills the buffer
                self._ring_q[:] = q
                self._ring_v[:] = v
                self._ring_contact[:] = [snap] * (n + 1)
            else:
                i = k % (n + 1)
                self._ring_q[i] = q
                self._ring_v[i] = v
                self._ring_contact[i] = snap
            j = (k - n) % (n + 1)
            q_m, v_m, c_m = self._ring_q[j].copy(), self._ring_v[j].copy(), self._ring_contact[j]
        if k == self._rec_t.shape[0]:
            self._grow()
        self._rec_t[k] = t_s
        self._rec_q[k] = q_m
        self._rec_v[k] = v_m
        if self._with_contact:
            cmd = self.controller(t_s, q_m, v_m, c_m)
        else:
            cmd = self.controller(t_s, q_m, v_m)
        cmd = np.array(cmd, dtype=float)
        if cmd.ndim != 1 or (self._applied is not None and cmd.shape != self._applied.shape):
            want = "(n_joints,)" if self._applied is None else str(self._applied.shape)
            raise ShapeError(
                f"ParasiticLoop: the controller returned torques of shape {cmd.shape} at call "
                f"{k} (t = {t_s} s), expected {want}"
            )
        if self._applied is None:  # the lag starts settled on the first command
            self._applied = cmd.copy()
            self._rec_cmd = np.zeros((self._rec_t.shape[0], cmd.size))
            self._rec_tau = np.zeros((self._rec_t.shape[0], cmd.size))
        elif self.lag_gain == 1.0:
            self._applied = cmd  # our own copy; the lag does not read it back
        else:
            self._applied += self.lag_gain * (cmd - self._applied)
        self._rec_cmd[k] = cmd  # type: ignore[index]
        self._rec_tau[k] = self._applied  # type: ignore[index]
        self.calls = k + 1
        return cmd if self.lag_gain == 1.0 else self._applied.copy()

    def _grow(self) -> None:
        self._rec_t = np.concatenate([self._rec_t, np.zeros_like(self._rec_t)])
        self._rec_q = np.concatenate([self._rec_q, np.zeros_like(self._rec_q)])
        self._rec_v = np.concatenate([self._rec_v, np.zeros_like(self._rec_v)])
        if self._rec_cmd is not None and self._rec_tau is not None:
            self._rec_cmd = np.concatenate([self._rec_cmd, np.zeros_like(self._rec_cmd)])
            self._rec_tau = np.concatenate([self._rec_tau, np.zeros_like(self._rec_tau)])

    def record(self) -> dict[str, np.ndarray]:
        """Return the per-call record so far (copies, first axis = calls).

        Returns
        -------
        dict of numpy.ndarray
            ``time_s`` (calls,); ``measured_q9``, ``measured_v9`` (calls, 9): what
            the controller was given; ``commanded_torque_Nm`` (calls, n_joints):
            what it returned; ``applied_torque_Nm`` (calls, n_joints): what the
            loop returned to the engine (after the lag).
        """
        k = self.calls
        width = 0 if self._rec_cmd is None else self._rec_cmd.shape[1]
        cmd = np.zeros((0, width)) if self._rec_cmd is None else self._rec_cmd[:k].copy()
        tau = np.zeros((0, width)) if self._rec_tau is None else self._rec_tau[:k].copy()
        return {
            "time_s": self._rec_t[:k].copy(),
            "measured_q9": self._rec_q[:k].copy(),
            "measured_v9": self._rec_v[:k].copy(),
            "commanded_torque_Nm": cmd,
            "applied_torque_Nm": tau,
        }

    def __repr__(self) -> str:
        return (
            f"ParasiticLoop({type(self.controller).__name__}, {self.options!r}, dt_s={self.dt_s!r})"
        )


def delay_steps(delay_s: float, dt_s: float) -> int:
    """Return the delay ``delay_s`` in steps of ``dt_s``, refusing one between two multiples.

    A delay within ``1e-6`` steps of ``n dt_s`` is ``n`` steps (floating point:
    ``3e-3 / 1e-3`` is not exactly 3). The check :class:`ParasiticLoop` makes,
    public so that options holding both can refuse early.

    Raises
    ------
    ParameterError
        ``delay_s`` is not a multiple of ``dt_s``; the message names the two
        nearest multiples.
    """
    ratio = delay_s / dt_s
    n = int(round(ratio))
    if abs(ratio - n) > _DELAY_TOLERANCE_STEPS:
        lo = math.floor(ratio)
        raise ParameterError(
            f"delay_s={delay_s!r} is not a multiple of the step dt_s={dt_s!r}: use "
            f"{lo * dt_s:.6g} ({_steps(lo)}) or {(lo + 1) * dt_s:.6g} ({_steps(lo + 1)})"
        )
    return n


def _steps(n: int) -> str:
    return "1 step" if n == 1 else f"{n} steps"
