"""The walk the 3D view shows: run and reference loading, resampling, footprints.

What the view consumes is a :class:`WalkMotion` (plain arrays), built from

* a run directory written by ``twistwalk simulate --out DIR`` (:func:`load_run`),
* a reference gait, one step repeated with alternating stance legs
  (:func:`reference_walk`, :func:`load_reference_walk`).

:func:`resample` turns a motion into display :class:`Frames`;
:func:`find_footprints` finds where each foot stood flat. No meshcat here: the
scene is :mod:`twistwalk.viz.scene`.
"""

from __future__ import annotations

import math
import os
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from twistwalk.errors import ParameterError, ReferenceFileError, ShapeError, TwistwalkError
from twistwalk.model.conventions import CONTACT_FRAMES, SIDES, check_side, other_side
from twistwalk.model.feet import corner_positions

if TYPE_CHECKING:  # pragma: no cover
    from twistwalk.model.biped import Biped

#: Default display frame rate of the animation (frames per second of display time).
DEFAULT_FPS = 30.0

#: Keys of ``run.npz`` the view reads; only the first two are required.
RUN_KEYS_REQUIRED: tuple[str, ...] = ("time_s", "q9")
RUN_KEYS_OPTIONAL: tuple[str, ...] = ("external_force_world_N", "contact_active")

#: Height (m) below which a contact corner counts as touching the ground when a
#: motion carries no contact flags.
CONTACT_HEIGHT_TOL_M = 1e-4


# =========================================================================== motion
@dataclass(frozen=True)
class WalkMotion:
    """A walk to display: floating coordinates over time, hip force, contact flags.

    Attributes
    ----------
    time_s : np.ndarray
        Sample times (s), shape (n,), strictly increasing, n >= 2.
    q9 : np.ndarray
        Floating coordinates (x, z, torso pitch at the hip, left hip, knee, ankle,
        right hip, knee, ankle), shape (n, 9).
    hip_force_world_N : np.ndarray
        External force (x, z) at the hip (torso frame origin) in the world frame,
        shape (n, 2); zero outside a push.
    contact_active : np.ndarray
        Bool, shape (n, 4), contact corners in
        :data:`~twistwalk.model.conventions.CONTACT_FRAMES` order.
    source : str
        Where the motion comes from (file name), used in messages and titles.
    """

    time_s: np.ndarray
    q9: np.ndarray
    hip_force_world_N: np.ndarray
    contact_active: np.ndarray
    source: str = "<motion>"

    def __post_init__(self) -> None:
        src = self.source
        t = np.asarray(self.time_s, dtype=float)
        if t.ndim != 1 or t.size < 2:
            raise ShapeError(f"{src}: time_s has shape {t.shape}, expected (n,) with n >= 2")
        n = t.size
        arrays = {
            "q9": (np.asarray(self.q9, dtype=float), (n, 9)),
            "hip_force_world_N": (np.asarray(self.hip_force_world_N, dtype=float), (n, 2)),
        }
        for name, (arr, shape) in arrays.items():
            if arr.shape != shape:
                raise ShapeError(f"{src}: {name} has shape {arr.shape}, expected {shape}")
        contact = np.asarray(self.contact_active)
        if contact.shape != (n, 4):
            raise ShapeError(f"{src}: contact_active has shape {contact.shape}, expected ({n}, 4)")
        for name, arr in (("time_s", t), *((k, a) for k, (a, _) in arrays.items())):
            if not np.all(np.isfinite(arr)):
                bad = int(np.argwhere(~np.isfinite(arr.reshape(n, -1)))[0, 0])
                raise ShapeError(f"{src}: {name} is not finite at sample {bad} (t index {bad})")
        steps = np.diff(t)
        if np.any(steps <= 0.0):
            bad = int(np.argmax(steps <= 0.0))
            raise ShapeError(
                f"{src}: time_s is not strictly increasing at sample {bad + 1} "
                f"(t = {t[bad + 1]!r} s after {t[bad]!r} s)"
            )
        object.__setattr__(self, "time_s", t)
        object.__setattr__(self, "q9", arrays["q9"][0])
        object.__setattr__(self, "hip_force_world_N", arrays["hip_force_world_N"][0])
        object.__setattr__(self, "contact_active", contact.astype(bool))

    @property
    def duration_s(self) -> float:
        """Length of the motion in time (s)."""
        return float(self.time_s[-1] - self.time_s[0])


def _default_biped(biped: Biped | None) -> Biped:
    if biped is not None:
        return biped
    from twistwalk.model import load_biped

    return load_biped()


def contacts_from_heights(
    biped: Biped, q9: np.ndarray, tol_m: float = CONTACT_HEIGHT_TOL_M
) -> np.ndarray:
    """Contact flags (n, 4) of the corners whose height is below ``tol_m``."""
    return corner_positions(biped, q9)[:, :, 1] <= tol_m


def _per_state(arr: np.ndarray, n: int) -> np.ndarray:
    """Per-step arrays (first axis n - 1, step k from state k to k + 1) padded to n states."""
    if arr.ndim >= 1 and arr.shape[0] == n - 1 and n >= 2:
        return np.concatenate([arr, arr[-1:]], axis=0)
    return arr


_RUN_HINT = "give a directory written by 'twistwalk simulate --out DIR'"


def read_run_arrays(path: str | os.PathLike[str]) -> dict[str, np.ndarray]:
    """Every array of the npz file ``path`` (no pickled data is ever loaded).

    Raises
    ------
    ReferenceFileError
        If the file cannot be read or is not an npz archive of plain arrays; the
        message names the file and what to do.
    """
    p = Path(path)
    try:
        npz = np.load(p, allow_pickle=False)
    except (OSError, ValueError, zipfile.BadZipFile, EOFError):
        npz = None
    if not isinstance(npz, np.lib.npyio.NpzFile):
        raise ReferenceFileError(
            f"run file {str(p)!r} is not a run: not an npz archive of arrays; {_RUN_HINT}"
        )
    try:
        with npz:
            return {k: np.asarray(npz[k]) for k in npz.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError):
        raise ReferenceFileError(
            f"run file {str(p)!r} is not a run: an array in it holds Python objects, not "
            f"numbers; {_RUN_HINT}"
        ) from None


def load_run(run_dir: str | os.PathLike[str], biped: Biped | None = None) -> WalkMotion:
    """Read the walk saved by ``twistwalk simulate --out DIR`` from ``DIR/run.npz``.

    Keys used:

    * ``time_s`` (n,) and ``q9`` (n, 9) — required;
    * ``external_force_world_N`` (n, 2) — the (x, z) force at the hip; zero if absent;
    * ``contact_active`` (n, 4) bool, corners in
      :data:`~twistwalk.model.conventions.CONTACT_FRAMES` order (or in the order of
      a ``contact_frames`` string array if the file has one); from the corner
      heights if absent.

    Per-step arrays with n - 1 rows (a simulator's steps between n states) are
    accepted and padded with their last row. ``summary.json`` is not needed.

    Raises
    ------
    ReferenceFileError
        If the directory or ``run.npz`` is missing or unreadable, or a key is missing.
    ShapeError
        If an array has the wrong shape or non-finite values.
    """
    d = Path(run_dir)
    if not d.exists():
        raise ReferenceFileError(f"run directory {str(d)!r} does not exist")
    if not d.is_dir():
        raise ReferenceFileError(f"run directory {str(d)!r} is not a directory")
    path = d / "run.npz"
    if not path.is_file():
        raise ReferenceFileError(
            f"run directory {str(d)!r} has no run.npz (write one with 'twistwalk simulate --out')"
        )
    arrays = read_run_arrays(path)
    missing = [k for k in RUN_KEYS_REQUIRED if k not in arrays]
    if missing:
        raise ReferenceFileError(
            f"run file {str(path)!r} is not a run: it lacks the key(s) {missing} (it has "
            f"{sorted(arrays)}); {_RUN_HINT}"
        )
    t = arrays["time_s"]
    q9 = arrays["q9"]
    n = t.shape[0] if t.ndim == 1 else 0
    force = arrays.get("external_force_world_N")
    if force is None:
        force = np.zeros((n, 2))
    elif force.ndim == 3 and force.shape[1] == 1:  # (n, 1 force, 2)
        force = force[:, 0, :]
    force = _per_state(force, n)
    contact = arrays.get("contact_active")
    if contact is None:
        ok = q9.shape == (n, 9) and np.all(np.isfinite(q9))
        contact = contacts_from_heights(_default_biped(biped), q9) if ok else np.zeros((n, 4))
    else:
        contact = _per_state(contact, n)
        names = arrays.get("contact_frames")
        if names is not None and names.ndim == 1 and contact.ndim == 2:
            names = [str(x) for x in names]
            if sorted(names) != sorted(CONTACT_FRAMES) or len(names) != contact.shape[1]:
                raise ReferenceFileError(
                    f"run file {str(path)!r}: contact_frames {names} are not {list(CONTACT_FRAMES)}"
                )
            contact = contact[:, [names.index(c) for c in CONTACT_FRAMES]]
    return WalkMotion(
        time_s=t, q9=q9, hip_force_world_N=force, contact_active=contact, source=str(path)
    )


def _swing_ankle_x_m(biped: Biped, q_stance: np.ndarray, stance: str) -> float:
    """Return how far ahead of the stance foot the swing leg's last joint is (m).

    Its name in the stance kinematics is ``swing_<joint>``, the joint being the last of
    a leg in the robot's description (``<side>_<joint>``: the ankle of the biped).
    """
    leg = biped.robot.leg(stance)
    point = "swing_" + leg.joints[-1].removeprefix(f"{leg.side}_")
    return float(biped.stance_kinematics(q_stance, None, stance)[point].position_m[0])


def reference_walk(
    biped: Biped,
    time_s: np.ndarray,
    q_stance: np.ndarray,
    step_length_m: float,
    n_steps: int = 8,
    source: str = "<reference>",
    first_stance: str = "left",
) -> WalkMotion:
    """Build the walk of a cyclic reference: one step repeated ``n_steps`` times.

    Step ``j`` has ``first_stance`` in stance for even ``j`` and the other leg for
    odd ``j`` (the legs are relabelled: stance coordinates are by role, so the same
    ``q_stance(t)`` is mapped to the 9-DOF coordinates of the other side), its
    stance ankle at ``x = j * step_length_m`` and its time shifted by ``j * T``.
    The last sample of a step (pre-impact, same configuration as the next step's
    first sample for a periodic gait) is dropped except for the final step.

    Parameters
    ----------
    biped : Biped
        The robot.
    time_s : np.ndarray
        Times (s) of one step, shape (k,), strictly increasing (typically 0..T).
    q_stance : np.ndarray
        Stance coordinates of one step, shape (k, 6).
    step_length_m : float
        Step length L (m): the landing ankle is L ahead of the stance ankle.
    n_steps : int
        Number of steps to show (>= 1).
    source : str
        Name of the origin of the data (file), for messages.
    first_stance : {'left', 'right'}
        Stance leg of the first step (the leg ``q_stance`` is written for).

    Returns
    -------
    WalkMotion
        Zero hip force; contact flags from the corner heights.

    Raises
    ------
    ShapeError, ParameterError
        On inconsistent arrays, a non-positive step count or a step length that
        does not match where the swing ankle lands.
    """
    t, q, L, first = _check_reference_step(biped, time_s, q_stance, step_length_m, n_steps,
                                           source, first_stance)  # fmt: skip
    t_all, q9_all = _repeat_step(biped, t, q, L, int(n_steps), first)
    return WalkMotion(
        time_s=t_all,
        q9=q9_all,
        hip_force_world_N=np.zeros((t_all.size, 2)),
        contact_active=contacts_from_heights(biped, q9_all),
        source=source,
    )


def _check_reference_step(
    biped: Biped,
    time_s: np.ndarray,
    q_stance: np.ndarray,
    step_length_m: float,
    n_steps: int,
    source: str,
    first_stance: str,
) -> tuple[np.ndarray, np.ndarray, float, str]:
    """Check the inputs of :func:`reference_walk`; return (t, q, L, first stance)."""
    t = np.asarray(time_s, dtype=float)
    q = np.asarray(q_stance, dtype=float)
    if t.ndim != 1 or t.size < 2:
        raise ShapeError(f"{source}: time_s has shape {t.shape}, expected (k,) with k >= 2")
    if q.shape != (t.size, 6):
        raise ShapeError(f"{source}: q_stance has shape {q.shape}, expected ({t.size}, 6)")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(q))):
        raise ShapeError(f"{source}: time_s or q_stance contains non-finite values")
    if np.any(np.diff(t) <= 0):
        raise ShapeError(f"{source}: time_s is not strictly increasing")
    if int(n_steps) != n_steps or n_steps < 1:
        raise ParameterError(f"n_steps={n_steps!r} must be an integer >= 1")
    L = float(step_length_m)
    if not (math.isfinite(L) and L > 0):
        raise ParameterError(f"{source}: step_length_m={step_length_m!r} must be > 0")
    first = check_side(first_stance, "first_stance")
    landing = float(_swing_ankle_x_m(biped, q[-1], first))
    if abs(landing - L) > 0.02:
        raise ParameterError(
            f"{source}: step_length_m={L:.4f} m but the swing ankle lands {landing:.4f} m "
            "ahead of the stance ankle at the end of the step"
        )
    return t, q, L, first


def _repeat_step(
    biped: Biped, t: np.ndarray, q: np.ndarray, L: float, n_steps: int, first: str
) -> tuple[np.ndarray, np.ndarray]:
    """Return the times and 9-DOF coordinates of one step repeated, stance legs alternating."""
    period = float(t[-1] - t[0])
    zeros6 = np.zeros(6)
    one_step = {
        side: np.array([biped.stance_to_floating(qk, zeros6, side, 0.0)[0] for qk in q])
        for side in SIDES
    }
    times, q9s = [], []
    order = (first, other_side(first))
    for j in range(n_steps):
        side = order[j % 2]
        last = j == n_steps - 1
        sl = slice(None) if last else slice(0, -1)
        q9 = one_step[side][sl].copy()
        q9[:, 0] += j * L
        times.append(j * period + (t[sl] - t[0]))
        q9s.append(q9)
    return np.concatenate(times), np.concatenate(q9s)


#: Samples per second used to evaluate a Reference object's interpolant for display.
_REFERENCE_SAMPLE_HZ = 500.0


def _reference_arrays_from_object(ref: Any) -> tuple[np.ndarray, np.ndarray, float | None, str]:
    """Return (time_s, q_stance, step length, stance side) of a gaitopt ``Reference``.

    Uses ``ref.evaluate(t)[0]`` (x1^d = q^d) on a fine grid over [0, ref.step_time_s]
    when available, else the stored collocation arrays ``ref.t_s``, ``ref.q``; the
    step length is ``ref.options.step_length_m`` if present.
    """
    period = getattr(ref, "step_time_s", None)
    if period is not None and callable(getattr(ref, "evaluate", None)):
        n = max(101, int(math.ceil(float(period) * _REFERENCE_SAMPLE_HZ)) + 1)
        t = np.linspace(0.0, float(period), n)
        q = np.asarray(ref.evaluate(t)[0], dtype=float)
    else:
        t = np.asarray(ref.t_s, dtype=float)
        q = np.asarray(ref.q, dtype=float)
    L = getattr(getattr(ref, "options", None), "step_length_m", None)
    side = str(getattr(ref, "stance", "left"))
    return t, q, None if L is None else float(L), side


def load_reference_walk(
    path: str | os.PathLike[str], n_steps: int = 8, biped: Biped | None = None
) -> WalkMotion:
    """Read a reference gait file and repeat its step ``n_steps`` times (:func:`reference_walk`).

    Reads the file with ``twistwalk.gaitopt.Reference.load(path)`` (q^d from its
    ``evaluate``, L from its options, its stance side). If that class is not
    available or does not recognise the file, reads a plain npz with keys

    * ``time_s`` (k,) — times of one step, 0..T, strictly increasing;
    * ``q`` (k, 6) (or ``q_stance``) — stance coordinates, left leg in stance;
    * ``step_length_m`` () — optional; if absent, the swing ankle's x at the end
      of the step (where it lands) is used.

    Raises
    ------
    ReferenceFileError
        If the file is missing, unreadable, or neither a Reference file nor a
        plain npz with the keys above.
    """
    p = Path(path)
    if p.is_dir():
        raise ReferenceFileError(
            f"reference file {str(p)!r} is a directory, not a file; {_REFERENCE_HINT}"
        )
    if not p.is_file():
        raise ReferenceFileError(f"reference file {str(p)!r} does not exist or is not a file")
    biped = _default_biped(biped)
    arrays = None
    why = ""
    try:
        from twistwalk.gaitopt import Reference
    except ImportError as exc:  # the gaitopt stage is absent or broken
        Reference = None
        why = f"twistwalk.gaitopt.Reference unavailable: {exc}"
    if Reference is not None:
        try:
            arrays = _reference_arrays_from_object(Reference.load(p))
        except TwistwalkError as exc:
            why = f"not a twistwalk Reference file: {exc}"
    if arrays is None:
        arrays = _reference_arrays_from_npz(p, why)
    t, q, L, side = arrays
    if L is None:
        if q.ndim != 2 or q.shape[1] != 6 or q.shape[0] < 2 or not np.all(np.isfinite(q[-1])):
            raise ReferenceFileError(
                f"reference file {str(p)!r}: q has shape {q.shape}, expected (k, 6), k >= 2"
            )
        L = float(_swing_ankle_x_m(biped, q[-1], side))
    try:
        return reference_walk(biped, t, q, L, n_steps, source=str(p), first_stance=side)
    except ShapeError as exc:
        raise ReferenceFileError(str(exc)) from None


_REFERENCE_HINT = "give a reference gait file written by 'twistwalk optimize'"


def _reference_arrays_from_npz(
    p: Path, why: str = ""
) -> tuple[np.ndarray, np.ndarray, float | None, str]:
    note = f" ({why})" if why else ""
    try:
        npz = np.load(p, allow_pickle=False)
    except (OSError, ValueError, zipfile.BadZipFile, EOFError):
        npz = None
    if not isinstance(npz, np.lib.npyio.NpzFile):  # no numpy text: it suggests unpickling
        raise ReferenceFileError(
            f"reference file {str(p)!r} is not an npz archive of arrays; {_REFERENCE_HINT}"
        )
    try:
        with npz:
            files = set(npz.files)
            if "q9" in files and "time_s" in files:
                raise ReferenceFileError(
                    f"reference file {str(p)!r} is a run (a run.npz of 'twistwalk simulate'), "
                    f"not a reference gait; show it with 'twistwalk view {p.parent}'"
                )
            qkey = "q" if "q" in files else "q_stance" if "q_stance" in files else None
            if "time_s" not in files or qkey is None:
                raise ReferenceFileError(
                    f"reference file {str(p)!r} lacks 'time_s' and 'q' (or 'q_stance'); "
                    f"it has {sorted(files)}{note}"
                )
            t = np.asarray(npz["time_s"], dtype=float)
            q = np.asarray(npz[qkey], dtype=float)
            L = float(npz["step_length_m"]) if "step_length_m" in files else None
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        if isinstance(exc, ReferenceFileError):
            raise
        raise ReferenceFileError(
            f"reference file {str(p)!r}: an array in it cannot be read as plain numbers "
            f"({type(exc).__name__}); {_REFERENCE_HINT}"
        ) from None
    return t, q, L, "left"


# =========================================================================== resampling
@dataclass(frozen=True)
class Frames:
    """A motion resampled at the display frame rate.

    Attributes
    ----------
    fps : float
        Display frames per second.
    speed : float
        Motion seconds per display second.
    time_s : np.ndarray
        Motion time of each frame (s), shape (m,).
    q9 : np.ndarray
        Floating coordinates (linear interpolation), shape (m, 9).
    hip_force_world_N : np.ndarray
        Hip force per frame, shape (m, 2): the sample of largest magnitude within
        each frame's time window, so that a push shorter than a frame is not missed.
    """

    fps: float
    speed: float
    time_s: np.ndarray
    q9: np.ndarray
    hip_force_world_N: np.ndarray

    @property
    def n_frames(self) -> int:
        """Number of display frames."""
        return int(self.time_s.size)


def resample(motion: WalkMotion, fps: float = DEFAULT_FPS, speed: float = 1.0) -> Frames:
    """Resample ``motion`` to ``fps`` display frames per second played at ``speed``.

    Raises
    ------
    ParameterError
        If ``fps`` or ``speed`` is not a positive finite number.
    """
    fps, speed = float(fps), float(speed)
    if not (math.isfinite(fps) and fps > 0):
        raise ParameterError(f"fps={fps!r} must be a positive number")
    if not (math.isfinite(speed) and speed > 0):
        raise ParameterError(f"speed={speed!r} must be a positive number")
    h = speed / fps  # motion seconds per frame
    t0, t1 = float(motion.time_s[0]), float(motion.time_s[-1])
    m = int(math.floor((t1 - t0) / h + 1e-9)) + 1
    t = t0 + h * np.arange(m)
    if t1 - t[-1] > 1e-9:  # end on the last sample
        t = np.append(t, t1)
    tt = motion.time_s
    q9 = np.column_stack([np.interp(t, tt, motion.q9[:, j]) for j in range(9)])
    f_interp = np.column_stack([np.interp(t, tt, motion.hip_force_world_N[:, j]) for j in (0, 1)])
    edges = np.searchsorted(tt, np.concatenate([t - h / 2, [t[-1] + h / 2]]))
    mag = np.hypot(motion.hip_force_world_N[:, 0], motion.hip_force_world_N[:, 1])
    force = f_interp.copy()
    for k in range(t.size):
        a, b = edges[k], edges[k + 1]
        if b > a:
            i = a + int(np.argmax(mag[a:b]))
            if mag[i] > np.hypot(*force[k]):
                force[k] = motion.hip_force_world_N[i]
    return Frames(fps=fps, speed=speed, time_s=t, q9=q9, hip_force_world_N=force)


# =========================================================================== footprints
@dataclass(frozen=True)
class Footprint:
    """Where a foot stood flat on the ground (heel and toe both in contact).

    Attributes
    ----------
    side : {'left', 'right'}
        The foot.
    heel_x_m, toe_x_m : float
        Horizontal positions of the heel and toe corners (median over the stance).
    start_s, end_s : float
        First and last time of the flat contact.
    """

    side: str
    heel_x_m: float
    toe_x_m: float
    start_s: float
    end_s: float


def find_footprints(
    motion: WalkMotion, biped: Biped | None = None, merge_m: float = 0.02
) -> tuple[Footprint, ...]:
    """Footprints of a walk: the intervals where a foot's heel and toe are both in contact.

    Consecutive intervals of the same foot less than ``merge_m`` apart (contact
    chatter at an impact) are merged. Sorted by start time.
    """
    biped = _default_biped(biped)
    corners = corner_positions(biped, motion.q9)
    out: list[Footprint] = []
    for leg in biped.robot.legs:
        side = leg.side
        ih, it = CONTACT_FRAMES.index(leg.heel), CONTACT_FRAMES.index(leg.toe)
        flat = motion.contact_active[:, ih] & motion.contact_active[:, it]
        padded = np.concatenate([[False], flat, [False]]).astype(np.int8)
        starts = np.flatnonzero(np.diff(padded) == 1)
        ends = np.flatnonzero(np.diff(padded) == -1)  # exclusive
        prints: list[Footprint] = []
        for a, b in zip(starts, ends, strict=True):
            heel = float(np.median(corners[a:b, ih, 0]))
            toe = float(np.median(corners[a:b, it, 0]))
            fp = Footprint(side, heel, toe, float(motion.time_s[a]), float(motion.time_s[b - 1]))
            if prints and abs(prints[-1].heel_x_m - heel) < merge_m:
                prev = prints[-1]
                fp = Footprint(side, prev.heel_x_m, prev.toe_x_m, prev.start_s, fp.end_s)
                prints[-1] = fp
            else:
                prints.append(fp)
        out.extend(prints)
    return tuple(sorted(out, key=lambda f: (f.start_s, f.side)))


__all__ = [
    "CONTACT_HEIGHT_TOL_M",
    "DEFAULT_FPS",
    "Footprint",
    "Frames",
    "RUN_KEYS_OPTIONAL",
    "RUN_KEYS_REQUIRED",
    "WalkMotion",
    "contacts_from_heights",
    "corner_positions",
    "find_footprints",
    "load_reference_walk",
    "load_run",
    "read_run_arrays",
    "reference_walk",
    "resample",
]
