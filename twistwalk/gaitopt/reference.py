"""The reference gait: storage, evaluation, file format and independent verification.

A :class:`Reference` holds the optimal motion at the 2N+1 collocation points of
the Hermite–Simpson scheme (knots t_k = k h and midpoints t_k + h/2): q^d,
q̇^d, q̈^d, Γ^d and the stance foot's reaction, with the problem's options and
the solver's report.

Evaluation (:meth:`Reference.evaluate`): one polynomial per collocation
interval gives all three signals, so that they are exact derivatives of one
another (to rounding). On interval k, with s = (t − t_k)/h ∈ [0, 1],

* x1^d(t) = q^d(t) is the quintic Hermite polynomial of (q, q̇, q̈) at the two
  knots, (q_k, v_k, a_k, q_k+1, v_k+1, a_k+1);
* x2^d(t) = d/dt x1^d(t) and ẋ2^d(t) = d²/dt² x1^d(t), its exact derivatives.

Because the collocation constraints hold, this quintic is the motion that the
scheme's own control interpolant generates: ẋ2^d is the quadratic through
(a_k, a_m, a_k+1) at s = 0, ½, 1 and x2^d its integral, the cubic Hermite
polynomial of (v_k, a_k, v_k+1, a_k+1) (the scheme's velocity polynomial),
whose integral reaches q_k+1 by the Simpson constraint. So x1^d, x2^d, ẋ2^d
equal the stored q, q̇, q̈ at the knots, x2^d and ẋ2^d equal the stored q̇, q̈
at the midpoints, and x1^d at a midpoint differs from the stored q_m (the
value of the scheme's *position* cubic, which is not the integral of its
velocity cubic) by exactly h²/96 (a_k − 2 a_m + a_k+1) (3e-4 rad at most, swing
ankle, on the default gait). The motion is C² on [0, T]: x1^d, x2^d and ẋ2^d are
continuous across the knots (ẋ2^d is what the pre-feedback uses); the jerk
jumps there.

Why this one, measured on the default gait (40 samples per interval), against
the alternatives: the scheme's cubic position with its exact derivatives (ẋ2^d
piecewise linear, jumping by up to 25 rad/s² at the knots, Pinocchio's torque
at the collocation points 2.7 N m off the stored Γ); a quintic Hermite through
(q, v, a) at all 2N+1 points; C² cubic or quintic splines through the
positions (these three match the stored data at the points but leave the
scheme's acceleration by 11–13 rad/s² in between). The cost J recomputed from
Pinocchio's torques along the evaluated motion is 1336.04 N² m s here, against
1336.09–1336.30 for the alternatives and 1336.11 for the previous
(inconsistent) evaluation (the stored Simpson value is 1335.76); Pinocchio's
torque is the stored Γ at the knots and within 0.015 N m of it at the
midpoints; the dense ZMP, normal-force and friction margins equal the
previous evaluation's and the dense clearance margin is a little better
(−3.5e-5 m against −4.5e-5 m: the NLP imposes clearance only at the points).

Extension beyond T (a late impact: the swing foot has not touched the ground
yet at t = T): the reference continues at constant velocity,

    x1^d(t) = q(T) + q̇(T) (t − T),   x2^d(t) = q̇(T),   ẋ2^d(t) = 0,

consistent as well (x2^d = d/dt x1^d, ẋ2^d = d/dt x2^d), so the swing foot keeps
coming down flat (its pitch rate is zero at T and stays zero, sum(q̇) = 0) at
its landing velocity and the impact still happens; the stance leg keeps its
motion instead of freezing. x1^d and x2^d are continuous at T; ẋ2^d jumps there
from q̈(T) to 0 (continuing q̈(T) would tilt the foot: the landing constraints
fix its pitch and pitch rate, not its pitch acceleration). t = T itself
belongs to the step's polynomial (ẋ2^d(T) = q̈(T)). Times t < 0 are rejected
(the reference's time is the time since the last impact).

File format (:meth:`Reference.save`, :meth:`Reference.load`): one ``.npz``
with the arrays and a ``metadata`` entry, a JSON string with the format name
and version, the stance leg, the options, the solver report (status,
iterations, cost, timings) and the library versions.

Verification (:meth:`Reference.verify`) recomputes everything with the
Pinocchio model — the re-rooted stance model's RNEA, its reaction and
kinematics, and the 9-DOF impact map — independently of the CasADi expressions
the optimiser used.
"""

from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from twistwalk.errors import ParameterError, ReferenceFileError
from twistwalk.gaitopt.options import GaitOptions
from twistwalk.gaitopt.problem import GaitReport, stance_limits
from twistwalk.model.conventions import relabel, root_pitch
from twistwalk.model.impact import impact_map

FORMAT_NAME = "twistwalk-reference"
FORMAT_VERSION = 1

_ARRAYS_6 = ("q", "v", "a", "tau")
_ARRAYS_1 = ("force_x_N", "force_z_N", "moment_y_Nm", "zmp_x_m")


@dataclass(frozen=True)
class Verification:
    """Residuals and margins of a reference, recomputed with Pinocchio.

    Attributes
    ----------
    residuals : dict[str, float]
        Errors that should vanish (absolute values, in the named units):
        ``inverse_dynamics_torque_Nm`` (stored Γ against Pinocchio's RNEA at the
        collocation points), ``stance_reaction_N`` (stored reaction against
        Pinocchio's), ``collocation_defect`` (largest Hermite–Simpson defect of
        the stored arrays, rad or rad/s), ``landing_position_m`` (heel and toe
        heights and ankle placement at T), ``landing_pitch_rad``,
        ``landing_pitch_rate_rad_s``, ``periodicity_q_rad`` and
        ``periodicity_v_rad_s`` (start state against the relabelled post-impact
        state of Pinocchio's impact map).
    margins : dict[str, float]
        Inequality constraints as margins, >= 0 when they hold (smallest over
        the collocation points, in the named units): stance reaction, ZMP,
        clearance, limits, posture, landing band and the impact conditions
        (``impact_*``, from :func:`twistwalk.model.impact_map`).
    interpolated_margins : dict[str, float]
        The path margins on a grid 10 times finer than the collocation points,
        between which the NLP does not impose them (informative).
    """

    residuals: dict[str, float] = field(default_factory=dict)
    margins: dict[str, float] = field(default_factory=dict)
    interpolated_margins: dict[str, float] = field(default_factory=dict)

    @property
    def periodicity_error(self) -> float:
        """Largest periodicity residual."""
        return max(self.residuals["periodicity_q_rad"], self.residuals["periodicity_v_rad_s"])

    @property
    def worst_margin(self) -> tuple[str, float]:
        """Name and value of the smallest margin."""
        return min(self.margins.items(), key=lambda kv: kv[1])

    def passed(
        self,
        torque_tol_Nm: float = 1e-6,
        margin_tol: float = 1e-8,
        equality_tol: float = 1e-8,
    ) -> bool:
        """Tell whether the torque error, margins and other residuals are within tolerance."""
        others = [v for k, v in self.residuals.items() if k != "inverse_dynamics_torque_Nm"]
        return (
            self.residuals["inverse_dynamics_torque_Nm"] < torque_tol_Nm
            and self.worst_margin[1] >= -margin_tol
            and max(others) < equality_tol
        )

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON form."""
        return {
            "residuals": dict(self.residuals),
            "margins": dict(self.margins),
            "interpolated_margins": dict(self.interpolated_margins),
        }


def _quintic_coefficients(h: float, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Coefficients c_0..c_5 in s = (t − t_k)/h of the quintic Hermite polynomials.

    On interval k, p(s) = Σ c_i s^i matches (q, h v, h² a) at s = 0 and s = 1
    (the knots k and k+1). Returns shape (K, 6 coefficients, 6 joints) for K+1 knots.
    """
    y0, y1 = q[:-1], q[1:]
    d0, d1 = h * v[:-1], h * v[1:]
    c0, c1 = h * h * a[:-1], h * h * a[1:]
    dy = y1 - y0
    return np.stack(
        [
            y0,
            d0,
            c0 / 2,
            10 * dy - 6 * d0 - 4 * d1 - (3 * c0 - c1) / 2,
            -15 * dy + 8 * d0 + 7 * d1 + (3 * c0 - 2 * c1) / 2,
            6 * dy - 3 * d0 - 3 * d1 - (c0 - c1) / 2,
        ],
        axis=1,
    )


@dataclass(frozen=True, eq=False)
class Reference:
    """The optimal gait at the collocation points, with its options and solver report.

    The arrays are in stance coordinates (spec section 2), which are relative to
    the stance leg: the same reference serves every step whichever leg is in
    stance (the roles swap, and the coordinates are relabelled, at each impact).
    Time is the time since the last impact.

    Attributes
    ----------
    t_s : np.ndarray
        Times of the 2N+1 collocation points (knots at even indices), shape (2N+1,).
    q, v, a : np.ndarray
        q^d, q̇^d, q̈^d (stance coordinates, rad, rad/s, rad/s²), shape (2N+1, 6).
    tau : np.ndarray
        Γ^d (stance convention, N m), shape (2N+1, 6).
    force_x_N, force_z_N, moment_y_Nm, zmp_x_m : np.ndarray
        Ground reaction on the stance foot (moment about the stance ankle) and
        ZMP relative to the stance ankle, shape (2N+1,).
    options : GaitOptions
        The problem that was solved.
    report : GaitReport
        The solver's report.
    stance : str
        The stance leg the arrays are written for (``'left'``).
    """

    t_s: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    tau: np.ndarray
    force_x_N: np.ndarray
    force_z_N: np.ndarray
    moment_y_Nm: np.ndarray
    zmp_x_m: np.ndarray
    options: GaitOptions
    report: GaitReport
    stance: str = "left"

    def __post_init__(self) -> None:
        n = len(self.t_s)
        if n < 5 or n % 2 != 1:
            raise ReferenceFileError(f"t_s has {n} points; expected 2N+1 with N >= 2")
        for name in _ARRAYS_6:
            if np.shape(getattr(self, name)) != (n, 6):
                raise ReferenceFileError(
                    f"{name} has shape {np.shape(getattr(self, name))}, expected ({n}, 6)"
                )
        for name in _ARRAYS_1:
            if np.shape(getattr(self, name)) != (n,):
                raise ReferenceFileError(
                    f"{name} has shape {np.shape(getattr(self, name))}, expected ({n},)"
                )
        for name in ("t_s", *_ARRAYS_6, *_ARRAYS_1):
            arr = np.asarray(getattr(self, name), dtype=float)
            if not np.all(np.isfinite(arr)):
                raise ReferenceFileError(f"{name} contains non-finite values")
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    # ------------------------------------------------------------------ basics
    @property
    def step_time_s(self) -> float:
        """Duration T of the step."""
        return float(self.t_s[-1])

    @property
    def intervals(self) -> int:
        """Number N of collocation intervals."""
        return (len(self.t_s) - 1) // 2

    @property
    def cost(self) -> float:
        """J = (1/L) ∫ ΓᵀΓ dt (N² m s) by Simpson's rule on the stored torques."""
        h = self.step_time_s / self.intervals
        w = np.zeros(len(self.t_s))
        w[0::2] = 2 * h / 6
        w[0] = w[-1] = h / 6
        w[1::2] = 4 * h / 6
        return float(w @ np.sum(self.tau**2, axis=1) / self.options.step_length_m)

    # ------------------------------------------------------------------ evaluation
    @cached_property
    def _coefficients(self) -> np.ndarray:
        """Quintic coefficients of every interval, (N, 6, 6) (module docstring: evaluation)."""
        h = self.step_time_s / self.intervals
        return _quintic_coefficients(h, self.q[0::2], self.v[0::2], self.a[0::2])

    def evaluate(self, t_s: float | np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """x1^d(t), x2^d(t), ẋ2^d(t) (module docstring: interpolation and extension beyond T).

        Parameters
        ----------
        t_s : float or array
            Time(s) since the start of the step, >= 0.

        Returns
        -------
        x1, x2, x2dot : np.ndarray
            Shape (6,) for a scalar time, (n, 6) for n times.
        """
        scalar = np.ndim(t_s) == 0
        t = np.atleast_1d(np.asarray(t_s, dtype=float))
        if t.ndim != 1 or not np.all(np.isfinite(t)):
            raise ParameterError(f"t_s={t_s!r} must be a finite time or 1-D array of times")
        if np.any(t < 0):
            raise ParameterError(f"t_s={t_s!r} must be >= 0 (time since the last impact)")
        T, N = self.step_time_s, self.intervals
        h = T / N
        inside = t <= T
        tc = np.minimum(t, T)
        k = np.minimum((tc / h).astype(int), N - 1)
        s = ((tc - k * h) / h)[:, None]
        c = self._coefficients[k]  # (n, 6 coefficients, 6 joints)
        p = c[:, 5]  # Horner: p, p' and p'' in s
        dp = 5 * c[:, 5]
        ddp = 20 * c[:, 5]
        for i in (4, 3, 2):
            p = p * s + c[:, i]
            dp = dp * s + i * c[:, i]
            ddp = ddp * s + i * (i - 1) * c[:, i]
        x1 = (p * s + c[:, 1]) * s + c[:, 0]
        x2 = (dp * s + c[:, 1]) / h
        x2dot = ddp / (h * h)
        if not np.all(inside):
            late = ~inside
            dt = (t[late] - T)[:, None]
            x1[late] = self.q[-1] + self.v[-1] * dt
            x2[late] = self.v[-1]
            x2dot[late] = 0.0
        if scalar:
            return x1[0], x2[0], x2dot[0]
        return x1, x2, x2dot

    # ------------------------------------------------------------------ file
    def metadata(self) -> dict[str, Any]:
        """Return the JSON metadata stored with the arrays."""
        return {
            "format": FORMAT_NAME,
            "format_version": FORMAT_VERSION,
            "stance": self.stance,
            "options": self.options.to_dict(),
            "report": self.report.to_dict(),
        }

    def save(self, path: str | Path) -> Path:
        """Write the reference to one ``.npz`` file (atomically: a partial file never remains)."""
        path = Path(path)
        if path.suffix != ".npz":
            raise ParameterError(f"path={str(path)!r} must end in .npz")
        arrays = {name: np.asarray(getattr(self, name)) for name in ("t_s", *_ARRAYS_6, *_ARRAYS_1)}
        arrays["metadata"] = np.array(json.dumps(self.metadata(), sort_keys=True))
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=".npz.tmp", dir=path.parent)
        try:
            with os.fdopen(fd, "wb") as fh:
                np.savez(fh, **arrays)
            umask = os.umask(0)
            os.umask(umask)
            os.chmod(tmp, 0o666 & ~umask)  # mkstemp creates 0600
            os.replace(tmp, path)
        except BaseException:
            if os.path.exists(tmp):
                os.unlink(tmp)
            raise
        return path

    @classmethod
    def load(cls, path: str | Path) -> Reference:
        """Read a file written by :meth:`save`.

        Raises
        ------
        ReferenceFileError
            If the file is missing, not a reference file or inconsistent.
        """
        path = Path(path)
        name = str(path)
        if path.is_dir():
            raise ReferenceFileError(f"reference file {name!r} is a directory, not a file")
        if not path.is_file():
            raise ReferenceFileError(f"reference file {name!r} does not exist")
        try:
            with np.load(path, allow_pickle=False) as data:
                contents = {k: data[k] for k in data.files}
        except Exception:  # any unreadable content: the message must not suggest unpickling
            raise ReferenceFileError(
                f"reference file {name!r} is not a .npz archive of arrays (it cannot be read "
                "as one); a reference is written by 'twistwalk optimize'"
            ) from None
        if "metadata" not in contents:
            if {"time_s", "q9", "e1"} <= set(contents):
                raise ReferenceFileError(
                    f"reference file {name!r} is a run recording (run.npz of 'twistwalk "
                    "simulate'), not a reference; a reference is written by 'twistwalk optimize'"
                )
            raise ReferenceFileError(
                f"reference file {name!r} has no 'metadata' entry: it is not a reference "
                "written by 'twistwalk optimize'"
            )
        try:
            meta = json.loads(str(contents["metadata"]))
        except json.JSONDecodeError as exc:
            raise ReferenceFileError(
                f"reference file {str(path)!r}: metadata is not JSON: {exc}"
            ) from None
        if meta.get("format") != FORMAT_NAME or meta.get("format_version") != FORMAT_VERSION:
            raise ReferenceFileError(
                f"reference file {str(path)!r} has format {meta.get('format')!r} version "
                f"{meta.get('format_version')!r}; expected {FORMAT_NAME!r} version {FORMAT_VERSION}"
            )
        missing = [k for k in ("t_s", *_ARRAYS_6, *_ARRAYS_1) if k not in contents]
        if missing:
            raise ReferenceFileError(f"reference file {str(path)!r} lacks arrays {missing}")
        try:
            options = GaitOptions.from_dict(meta["options"])
            report = GaitReport.from_dict(meta["report"])
            ref = cls(
                **{k: contents[k] for k in ("t_s", *_ARRAYS_6, *_ARRAYS_1)},
                options=options,
                report=report,
                stance=meta["stance"],
            )
        except ReferenceFileError as exc:
            raise ReferenceFileError(f"reference file {str(path)!r}: {exc}") from None
        except (KeyError, TypeError, ValueError) as exc:
            raise ReferenceFileError(
                f"reference file {str(path)!r} has inconsistent metadata: {exc}"
            ) from None
        T, N = ref.step_time_s, ref.intervals
        if (
            N != options.intervals
            or abs(T - options.step_time_s) > 1e-12
            or np.max(np.abs(ref.t_s - np.linspace(0.0, T, 2 * N + 1))) > 1e-12
        ):
            raise ReferenceFileError(
                f"reference file {str(path)!r}: t_s does not match the options "
                f"(intervals={options.intervals}, step_time_s={options.step_time_s})"
            )
        return ref

    # ------------------------------------------------------------------ verification
    def verify(self, biped=None) -> Verification:
        """Residuals and margins recomputed with the Pinocchio model (see :class:`Verification`)."""
        if biped is None:
            from twistwalk.model import load_biped

            biped = load_biped()
        torque_lim, speed_lim = stance_limits(biped, self.options)
        q, v = self.q, self.v
        res: dict[str, float] = {}
        mar: dict[str, float] = {}
        # dynamics: Pinocchio's RNEA and reaction at the stored (q, v, a)
        tau, fx, fz, zmp = self._dynamics_residuals(biped, res)
        res["collocation_defect"] = self._collocation_defect()
        # path margins at the collocation points
        mar.update(self._path_margins(biped, q, v, tau, fx, fz, zmp, self.t_s, torque_lim))
        mar["speed_limit_rad_s"] = float(np.min(speed_lim - np.abs(v)))
        self._landing_checks(biped, res, mar)
        self._impact_checks(biped, res, mar)
        inter = self._interpolated_margins(biped, torque_lim)
        return Verification(residuals=res, margins=mar, interpolated_margins=inter)

    def _dynamics_residuals(
        self, biped, res: dict[str, float]
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Add the torque and reaction residuals to ``res``; return ``(tau, Fx, Fz, zmp_x)``."""
        q, v, a, st = self.q, self.v, self.a, self.stance
        tau = np.array([biped.stance_inverse_dynamics(q[i], v[i], a[i], st) for i in range(len(q))])
        res["inverse_dynamics_torque_Nm"] = float(np.max(np.abs(tau - self.tau)))
        reac = [biped.stance_reaction(q[i], v[i], a[i], st) for i in range(len(q))]
        fx = np.array([r.force_x_N for r in reac])
        fz = np.array([r.force_z_N for r in reac])
        my = np.array([r.moment_y_ankle_Nm for r in reac])
        zmp = np.array([r.zmp_x_m for r in reac])
        res["stance_reaction_N"] = float(
            max(
                np.max(np.abs(fx - self.force_x_N)),
                np.max(np.abs(fz - self.force_z_N)),
                np.max(np.abs(my - self.moment_y_Nm)),
            )
        )
        return tau, fx, fz, zmp

    def _collocation_defect(self) -> float:
        """Return the largest Hermite-Simpson defect of the stored (q, v, a)."""
        q, v, a = self.q, self.v, self.a
        h = self.step_time_s / self.intervals
        q0, qm, q1 = q[0:-1:2], q[1::2], q[2::2]
        v0, vm, v1 = v[0:-1:2], v[1::2], v[2::2]
        a0, am, a1 = a[0:-1:2], a[1::2], a[2::2]
        defects = [
            qm - (q0 + q1) / 2 - h / 8 * (v0 - v1),
            q1 - q0 - h / 6 * (v0 + 4 * vm + v1),
            vm - (v0 + v1) / 2 - h / 8 * (a0 - a1),
            v1 - v0 - h / 6 * (a0 + 4 * am + a1),
        ]
        return float(max(np.max(np.abs(x)) for x in defects))

    def _landing_checks(self, biped, res: dict[str, float], mar: dict[str, float]) -> None:
        """Add the landing residuals (swing foot flat at L) and speed margins at T."""
        o, q, v = self.options, self.q, self.v
        kin = biped.stance_kinematics(q[-1], v[-1], self.stance)
        pts = biped.robot.points
        heel, toe, ankle = kin[pts.swing_heel], kin[pts.swing_toe], kin[pts.swing_foot]
        res["landing_position_m"] = float(
            max(
                abs(heel.position_m[1]),
                abs(toe.position_m[1]),
                abs(ankle.position_m[0] - o.step_length_m),
                abs(ankle.position_m[1] - biped.sole_depth_m),
            )
        )
        res["landing_pitch_rad"] = abs(float(np.sum(q[-1])))
        res["landing_pitch_rate_rad_s"] = abs(float(np.sum(v[-1])))
        down = -np.array([heel.velocity_m_s[1], toe.velocity_m_s[1]])
        mar["landing_speed_min_m_s"] = float(np.min(down) - o.landing_speed_min_m_s)
        mar["landing_speed_max_m_s"] = float(o.landing_speed_max_m_s - np.max(down))

    def _impact_checks(self, biped, res: dict[str, float], mar: dict[str, float]) -> None:
        """Add the impact margins and the periodicity residuals (Pinocchio's 9-DOF impact map)."""
        o, q, v = self.options, self.q, self.v
        imp = impact_map(biped, q[-1], v[-1], self.stance, o.impact_mode, o.friction_coefficient)
        for name, value in imp.margins.items():
            if name.startswith("landing_cop"):
                value -= o.landing_cop_margin_m
            mar[f"impact_{name}"] = float(value)
        res["periodicity_q_rad"] = float(np.max(np.abs(q[0] - relabel(q[-1]))))
        res["periodicity_v_rad_s"] = float(np.max(np.abs(v[0] - imp.v_new)))

    def _interpolated_margins(self, biped, torque_lim) -> dict[str, float]:
        """Return the path margins between the collocation points (informative)."""
        st = self.stance
        tf = np.linspace(0.0, self.step_time_s, 20 * self.intervals + 1)
        x1, x2, x2d = self.evaluate(tf)
        tau_f = np.array(
            [biped.stance_inverse_dynamics(x1[i], x2[i], x2d[i], st) for i in range(len(tf))]
        )
        reac_f = [biped.stance_reaction(x1[i], x2[i], x2d[i], st) for i in range(len(tf))]
        return self._path_margins(
            biped,
            x1,
            x2,
            tau_f,
            np.array([r.force_x_N for r in reac_f]),
            np.array([r.force_z_N for r in reac_f]),
            np.array([r.zmp_x_m for r in reac_f]),
            tf,
            torque_lim,
        )

    def _path_margins(self, biped, q, v, tau, fx, fz, zmp, t, torque_lim) -> dict[str, float]:
        o, st = self.options, self.stance
        T = self.step_time_s
        mar: dict[str, float] = {}
        mar["normal_force_N"] = float(np.min(fz - o.min_normal_force_N))
        mar["friction_N"] = float(np.min(o.friction_coefficient * fz - np.abs(fx)))
        mar["zmp_heel_m"] = float(np.min(zmp - (biped.heel_x_m + o.zmp_margin_m)))
        mar["zmp_toe_m"] = float(np.min((biped.toe_x_m - o.zmp_margin_m) - zmp))
        env = o.clearance_m * np.sin(np.pi * t / T) ** 2
        kins = [biped.stance_kinematics(q[i], None, st) for i in range(len(q))]
        pts, robot = biped.robot.points, biped.robot
        heel_z = np.array([k[pts.swing_heel].position_m[1] for k in kins])
        toe_z = np.array([k[pts.swing_toe].position_m[1] for k in kins])
        mar["clearance_m"] = float(min(np.min(heel_z - env), np.min(toe_z - env)))
        mar["torque_limit_Nm"] = float(np.min(torque_lim - np.abs(tau)))
        torso = root_pitch(q)
        mar["torso_rad"] = float(np.min(o.torso_max_rad - np.abs(torso)))
        # a knee's flexion: minus its stance coordinate on the stance leg (read foot up)
        sk, wk = robot.stance_index("stance", "knee"), robot.stance_index("swing", "knee")
        mar["stance_knee_rad"] = float(np.min(-q[:, sk] - o.knee_margin_rad))
        mar["swing_knee_rad"] = float(np.min(q[:, wk] - o.knee_margin_rad))
        if o.hip_height_min_m is not None:
            hip_z = np.array([k[pts.hip].position_m[1] for k in kins])
            mar["hip_height_m"] = float(np.min(hip_z - o.hip_height_min_m))
        return mar

    # ------------------------------------------------------------------ description
    def describe(self, biped=None) -> dict[str, float]:
        """Numbers that characterise the gait (Pinocchio evaluation at the collocation points).

        Returns
        -------
        dict
            ``hip_height_min_m``/``_max_m``, ``stance_knee_flex_min_rad``/``_max_rad``
            (−q2), ``swing_knee_flex_min_rad``/``_max_rad`` (q5),
            ``torso_min_rad``/``_max_rad``, ``max_abs_torque_Nm``,
            ``min_normal_force_N``, ``landing_speed_m_s`` (downward),
            ``landing_impulse_Ns`` (normal), ``toe_impulse_Ns`` (normal),
            ``velocity_jump_rad_s`` and ``velocity_jump_norm_rad_s`` (largest
            joint velocity change across the impact, in the new stance labels,
            and the norm of the change), ``cost``.
        """
        if biped is None:
            from twistwalk.model import load_biped

            biped = load_biped()
        st, q, v = self.stance, self.q, self.v
        robot, pts = biped.robot, biped.robot.points
        hip = np.array([biped.stance_kinematics(x, None, st)[pts.hip].position_m[1] for x in q])
        torso = root_pitch(q)
        sk, wk = robot.stance_index("stance", "knee"), robot.stance_index("swing", "knee")
        kin = biped.stance_kinematics(q[-1], v[-1], st)
        imp = impact_map(
            biped, q[-1], v[-1], st, self.options.impact_mode, self.options.friction_coefficient
        )
        return {
            "hip_height_min_m": float(hip.min()),
            "hip_height_max_m": float(hip.max()),
            "stance_knee_flex_min_rad": float((-q[:, sk]).min()),
            "stance_knee_flex_max_rad": float((-q[:, sk]).max()),
            "swing_knee_flex_min_rad": float(q[:, wk].min()),
            "swing_knee_flex_max_rad": float(q[:, wk].max()),
            "torso_min_rad": float(torso.min()),
            "torso_max_rad": float(torso.max()),
            "max_abs_torque_Nm": float(np.max(np.abs(self.tau))),
            "min_normal_force_N": float(np.min(self.force_z_N)),
            "landing_speed_m_s": float(-kin[pts.swing_foot].velocity_m_s[1]),
            "landing_impulse_Ns": float(imp.landing_impulse_Ns[1]),
            "toe_impulse_Ns": float(imp.toe_impulse_Ns[1]),
            "velocity_jump_rad_s": float(np.max(np.abs(imp.v_new - relabel(v[-1])))),
            "velocity_jump_norm_rad_s": float(np.linalg.norm(imp.v_new - relabel(v[-1]))),
            "cost": self.cost,
        }


def default_reference_path() -> Path:
    """Path of the reference bundled with the package (``twistwalk/data/reference_default.npz``)."""
    return Path(__file__).resolve().parent.parent / "data" / "reference_default.npz"


def load_default_reference() -> Reference:
    """Load the bundled reference, made by ``twistwalk optimize`` with the default options."""
    return Reference.load(default_reference_path())
