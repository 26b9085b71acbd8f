"""The gait NLP's formulation: block functions and the registry of named constraint groups.

:class:`_Formulation` is one NLP (the gait problem of :mod:`twistwalk.gaitopt.problem`,
or its elastic relaxation): three block functions — of one collocation point
(the path quantities and the cost terms), of one interval (the collocation
defects) and of the boundary (landing, impact map, periodicity, impact
conditions) — and the constraints as a registry of named groups, one ``_add_*``
method each (dynamics, torque limits, stance reaction, clearance, posture,
joint limits, landing, periodicity, impact conditions), in the order of the
rows of g. The problem, its IPOPT solve and the diagnosis of a failure are in
:mod:`twistwalk.gaitopt.problem`, whose docstring gives the formulation in full.
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import casadi as cs
import numpy as np

from twistwalk.errors import ShapeError
from twistwalk.gaitopt._compiled import (
    MAP_MODE,
    Family,
    Linear,
    Source,
    derive_from,
    load_or_build,
    nlp_functions,
)
from twistwalk.gaitopt.options import GaitOptions
from twistwalk.model.conventions import GRAVITY_M_S2, root_pitch, stance_to_urdf_matrix

#: Stance leg on which the gait is designed.
STANCE = "left"

#: Objective scaling handed to IPOPT (J is of order 1e3 N² m s).
_COST_SCALE = 1e-3

#: Units of the constraint groups' violations (for messages).
_GROUP_UNITS = {
    "torque limits": "N m",
    "speed limits": "rad/s",
    "normal force": "N",
    "friction": "N",
    "ZMP": "N m",
    "clearance": "m",
    "posture (torso)": "rad",
    "posture (knees)": "rad",
    "posture (hip height)": "m",
    "landing speed band": "m/s",
    "impact (landing impulse)": "N s",
    "impact (toe impulse)": "N s",
    "impact (old heel rises)": "m/s",
    "impact (old foot rises)": "m/s",
}

#: Groups that stay hard in the elastic (diagnosis) problem.
_HARD_GROUPS = ("dynamics (collocation)", "landing (foot placement)", "periodicity")


def stance_limits(biped, options: GaitOptions) -> tuple[np.ndarray, np.ndarray]:
    """Torque (N m) and speed (rad/s) limits in stance order, from the options or the URDF."""
    P = np.abs(stance_to_urdf_matrix(STANCE))
    out = []
    for value, default in (
        (options.torque_limit_Nm, biped.torque_limit_Nm),
        (options.speed_limit_rad_s, biped.speed_limit_rad_s),
    ):
        if value is None:
            urdf = np.asarray(default, dtype=float)
        elif isinstance(value, int | float):
            urdf = np.full(len(P), float(value))
        else:
            urdf = np.asarray(value, dtype=float)
        out.append(P.T @ urdf)
    return out[0], out[1]


@dataclass(frozen=True)
class _Group:
    """Rows ``rows`` of g belong to the constraint group ``name`` of physical ``scale``."""

    name: str
    rows: slice
    scale: float


@dataclass(frozen=True)
class _Rows:
    """One block lb <= s[idx] <= ub of a constraint group, as registered (before assembly).

    ``idx`` are positions in the source vector s(x) of :class:`._compiled.Source`
    (the outputs of the block functions, then x itself).
    """

    name: str
    idx: np.ndarray
    lb: np.ndarray
    ub: np.ndarray
    scale: float

    def __post_init__(self) -> None:
        k = self.idx.size
        if self.lb.shape != (k,) or self.ub.shape != (k,):
            raise ShapeError(
                f"constraint group {self.name!r}: bounds of shapes {self.lb.shape} and "
                f"{self.ub.shape} for {k} rows; give scalars or one bound per row"
            )


#: Rows of the per-point quantities y of the block function "point" (:meth:`_Formulation._point`).
_TAU, _FZ, _FRICTION, _ZMP, _SWING_Z, _TORSO, _HIP_Z = (
    slice(0, 6),
    6,
    slice(7, 9),
    slice(9, 11),
    slice(11, 13),
    13,
    14,
)
_POINT_ROWS = 15
#: Rows of the block function "interval": the four collocation defects of 6 rows.
_INTERVAL_ROWS = 24
#: Rows of the block function "boundary" (foot placement 0:3, pitch rate 3, landing speed 4,
#: periodicity of q 5:11 and of v 11:17, landing impulse 17:21, mode's conditions 21:).
_BOUNDARY_ROWS = {"toe-held": 24, "released": 23}

#: Version of the formulation's code: part of the cache key of the compiled functions.
FORMULATION_VERSION = "gaitopt-blocks-1"


class _Formulation:
    """One NLP (the gait problem, or its elastic relaxation): block functions, bounds, groups.

    The NLP is built from three block functions (:mod:`twistwalk.gaitopt._compiled`),
    each an SX function of the variables of one collocation point ("point":
    the path quantities and the cost), of one interval ("interval": the
    collocation defects) or of the boundary ("boundary": landing, periodicity,
    impact), mapped over their instances. Their outputs, then x, form the
    source vector s. The constraints are a registry of named groups, in the
    manner of crocoddyl's ``addCost(name, ...)``: each ``_add_*`` method
    registers one group (or a few related ones) with :meth:`_add_group` as
    positions in s, in the order of the rows of g; the registry is plain numpy
    (no CasADi), so a cached problem needs no symbolic model. The elastic
    problem softens the inequality groups by slacks (:meth:`elastic_nlp`). The
    order of the variables and of the rows is part of the behaviour: IPOPT's
    path depends on it.
    """

    def __init__(self, options: GaitOptions, biped, elastic: bool) -> None:
        self.options, self.biped, self.elastic = options, biped, elastic
        N = options.intervals
        self.n = n = 2 * N + 1
        self.h = options.step_time_s / N
        self.t_s = np.linspace(0.0, options.step_time_s, n)
        self.torque_lim, self.speed_lim = stance_limits(biped, options)
        self.nx_gait = 18 * n
        self._lbx = np.full((18, n), -np.inf)
        self._ubx = np.full((18, n), np.inf)
        # positions in s: interval outputs, point outputs, boundary outputs, then x
        mb = _BOUNDARY_ROWS[options.impact_mode]
        k0, k1 = _INTERVAL_ROWS * N, _INTERVAL_ROWS * N + _POINT_ROWS * n
        self.D = np.arange(k0).reshape(_INTERVAL_ROWS, N, order="F")
        self.PO = k0 + np.arange(_POINT_ROWS * n).reshape(_POINT_ROWS, n, order="F")
        self.B = k1 + np.arange(mb)
        self.XI = k1 + mb + np.arange(18 * n).reshape(18, n, order="F")
        self._rows: list[_Rows] = []
        # the constraint groups, in the order of the rows of g
        self._add_dynamics()
        self._add_torque_limits()
        self._add_stance_reaction()
        self._add_clearance()
        self._add_posture()
        self._add_joint_limits()
        self._add_landing()
        self._add_periodicity()
        self._add_impact_conditions()
        self._registry()

    # ---------------------------------------------------------------- registry
    def _add_group(self, name: str, idx: np.ndarray, lb: Any, ub: Any, scale: float) -> None:
        """Register the rows lb <= s[idx] <= ub (bounds: scalars or arrays of idx's shape)."""
        idx = np.asarray(idx).ravel(order="F")
        k = idx.size
        lo = np.asarray(lb, float)
        hi = np.asarray(ub, float)
        lo = np.full(k, float(lo)) if lo.ndim == 0 else lo.ravel(order="F")
        hi = np.full(k, float(hi)) if hi.ndim == 0 else hi.ravel(order="F")
        self._rows.append(_Rows(name, idx, lo, hi, scale))

    def _registry(self) -> None:
        """Rows of g of the (unsoftened) problem: groups, bounds and g = s[perm]."""
        groups, start = [], 0
        for r in self._rows:
            groups.append(_Group(r.name, slice(start, start + r.idx.size), r.scale))
            start += r.idx.size
        self.perm = np.concatenate([r.idx for r in self._rows])
        self.lbx = self._lbx.T.ravel()  # x is point by point
        self.ubx = self._ubx.T.ravel()
        if not self.elastic:
            self.groups = groups
            self.lbg = np.concatenate([r.lb for r in self._rows])
            self.ubg = np.concatenate([r.ub for r in self._rows])
            self.nx, self.ng = self.nx_gait, start

    def key_parts(self, block: str) -> dict[str, Any]:
        """Everything the block functions of ``block`` depend on (cache key, with the compiler).

        "point" (and its report): the model, μ, the ZMP margin, ε — not the grid,
        the gait or the bounds, so every N shares one compiled point. "boundary":
        the model, the step length, μ, the landing CoP margin and the impact mode.
        """
        o = self.options
        opts = {
            "point": {
                "friction_coefficient": o.friction_coefficient,
                "zmp_margin_m": o.zmp_margin_m,
                "acceleration_weight": o.acceleration_weight,
            },
            "boundary": {
                "speed_m_s": o.speed_m_s,
                "step_time_s": o.step_time_s,
                "friction_coefficient": o.friction_coefficient,
                "landing_cop_margin_m": o.landing_cop_margin_m,
                "impact_mode": o.impact_mode,
            },
        }[block]
        return {
            "block": block,
            "formulation": FORMULATION_VERSION,
            "casadi": cs.__version__,
            "urdf_sha256": hashlib.sha256(Path(self.biped.urdf_path).read_bytes()).hexdigest(),
            "stance": STANCE,
            "options": opts,
        }

    # ---------------------------------------------------------------- block functions
    def load_functions(self, compiled: dict[str, Sequence[str]]) -> tuple[dict, str]:
        """Load the block functions (built, and compiled, on a miss of the cache).

        The point's and the boundary's come from the cache; the interval's
        (linear, tiny) are built here. Returns the functions and how the
        point's were obtained (:func:`load_or_build`).
        """
        later: list[dict] = []  # the boundary's, built while the point's compile

        def boundary() -> None:
            fns, _ = load_or_build(
                self.key_parts("boundary"),
                lambda: {"boundary": self._boundary()},
                ("boundary",),
                {},
            )
            later.append(fns)

        point, how = load_or_build(
            self.key_parts("point"),
            lambda: {"point": self._point(), "report": self._report()},
            ("point",),
            compiled,
            meanwhile=boundary,
        )
        return {**point, **later[0], "interval": derive_from(self._interval())}, how

    def families(self, functions: dict[str, dict[str, cs.Function]]) -> list[Family]:
        """Place the blocks: their instances' positions in x and their parameters."""
        N, n, h, L = self.options.intervals, self.n, self.h, self.options.step_length_m
        w = np.zeros(n)  # Simpson's weights of the cost, divided by L
        w[0::2] = 2 * h / 6
        w[0] = w[-1] = h / 6
        w[1::2] = 4 * h / 6
        ends = np.concatenate([np.arange(18), 18 * (n - 1) + np.arange(18)])
        return [
            Family(
                "interval",
                functions["interval"],
                36 * np.arange(N)[None, :] + np.arange(54)[:, None],
                np.zeros((1, N)),
            ),
            Family(
                "point",
                functions["point"],
                18 * np.arange(n)[None, :] + np.arange(18)[:, None],
                (w / L)[None, :],
            ),
            Family("boundary", functions["boundary"], ends[:, None], np.zeros((1, 1))),
        ]

    def _interval(self) -> cs.Function:
        """Hermite–Simpson collocation defects of q̇ = v, v̇ = a on one interval (linear)."""
        x, w, h = cs.SX.sym("x", 54), cs.SX.sym("w"), self.h
        q0, v0, a0 = x[0:6], x[6:12], x[12:18]
        qm, vm, am = x[18:24], x[24:30], x[30:36]
        q1, v1, a1 = x[36:42], x[42:48], x[48:54]
        y = cs.vertcat(
            qm - (q0 + q1) / 2 - h / 8 * (v0 - v1),
            q1 - q0 - h / 6 * (v0 + 4 * vm + v1),
            vm - (v0 + v1) / 2 - h / 8 * (a0 - a1),
            v1 - v0 - h / 6 * (a0 + 4 * am + a1),
        )
        zero = cs.SX(1, 1)
        return cs.Function("interval_val", [x, w], [y, zero, zero])

    def _point(self) -> cs.Function:
        """Path quantities of one collocation point and its cost terms (weight w = Simpson/L)."""
        o, b = self.options, self.biped
        sym = b.symbolic
        z, w = cs.SX.sym("z", 18), cs.SX.sym("w")
        q, v, a = z[0:6], z[6:12], z[12:18]
        tau = sym.stance_inverse_dynamics[STANCE](q, v, a)
        fx, fz, my, _ = sym.stance_reaction[STANCE](q, v, a)
        p, _ = sym.stance_points[STANCE](q, v)
        pts = b.robot.points  # the columns of p, by role
        mu, m = o.friction_coefficient, o.zmp_margin_m
        moment = my + b.sole_depth_m * fx  # ZMP x = -moment / Fz
        y = cs.vertcat(
            tau,  # _TAU
            fz,  # _FZ
            mu * fz - fx,  # _FRICTION
            mu * fz + fx,
            -moment - (b.heel_x_m + m) * fz,  # _ZMP
            (b.toe_x_m - m) * fz + moment,
            p[1, pts.index(pts.swing_heel)],  # _SWING_Z: swing heel z
            p[1, pts.index(pts.swing_toe)],  # swing toe z
            root_pitch(q),  # _TORSO: torso pitch
            p[1, pts.index(pts.hip)],  # _HIP_Z: hip z
        )
        # common-subexpression elimination halves the size of the point's Hessian
        y = cs.cse(y)
        tt = cs.sumsqr(y[0:6])
        c = w * (tt + o.acceleration_weight * cs.sumsqr(a))
        return cs.Function("point_val", [z, w], [y, c, w * tt])

    def _report(self) -> cs.Function:
        """(Γ, Fx, Fz, My, ZMP x) of one collocation point, for the :class:`Reference`."""
        sym = self.biped.symbolic
        z = cs.SX.sym("z", 18)
        q, v, a = z[0:6], z[6:12], z[12:18]
        fx, fz, my, zmp = sym.stance_reaction[STANCE](q, v, a)
        tau = sym.stance_inverse_dynamics[STANCE](q, v, a)
        return cs.Function("report", [z], [tau, fx, fz, my, zmp])

    def _boundary(self) -> cs.Function:
        """Landing at t = T, periodicity with the impact map, impact conditions (x = z_0, z_N)."""
        o, b = self.options, self.biped
        sym = b.symbolic
        x, w = cs.SX.sym("x", 36), cs.SX.sym("w")
        q0, v0, qT, vT = x[0:6], x[6:12], x[18:24], x[24:30]
        pT, pdT = sym.stance_points[STANCE](qT, vT)
        ankle = b.robot.points.index(b.robot.points.swing_foot)  # the landing foot's column
        v_new, _, imp, heel_vz, toe_vz = sym.impact[(STANCE, o.impact_mode)](qT, vT)
        mu, cm = o.friction_coefficient, o.landing_cop_margin_m
        ix, iz, iy = imp[0], imp[1], imp[2]
        lmom = iy + b.sole_depth_m * ix
        # normal impulses >= 0 are implied by the friction cones (2 mu Iz >= 0): not repeated
        rows = [
            pT[0, ankle] - o.step_length_m,
            pT[1, ankle] - b.sole_depth_m,
            cs.sum1(qT),  # foot pitch
            cs.sum1(vT),  # foot pitch rate
            pdT[1, ankle],  # landing speed
            q0 + qT[::-1],  # periodicity
            v0 - v_new,
            mu * iz - ix,  # landing impulse
            mu * iz + ix,
            -lmom - (b.heel_x_m + cm) * iz,
            (b.toe_x_m - cm) * iz + lmom,
        ]
        if o.impact_mode == "toe-held":
            rows += [mu * imp[4] - imp[3], mu * imp[4] + imp[3], heel_vz]
        else:
            rows += [heel_vz, toe_vz]
        zero = cs.SX(1, 1)
        return cs.Function("boundary_val", [x, w], [cs.vertcat(*rows), zero, zero])

    # ---------------------------------------------------------------- constraint groups
    def _add_dynamics(self) -> None:
        """Hermite–Simpson collocation defects of q̇ = v, v̇ = a (module docstring)."""
        dyn = "dynamics (collocation)"
        for k in range(4):
            self._add_group(dyn, self.D[6 * k : 6 * k + 6, :], 0, 0, 1.0)

    def _add_torque_limits(self) -> None:
        """|Γ_i| <= torque limit at every collocation point."""
        lim = np.tile(self.torque_lim[:, None], self.n)
        self._add_group(
            "torque limits", self.PO[_TAU, :], -lim, lim, float(np.max(self.torque_lim))
        )

    def _add_stance_reaction(self) -> None:
        """Fz >= Fz_min, |Fx| <= μ Fz and the ZMP in the sole with its margin (linear in F)."""
        b, o = self.biped, self.options
        weight_N = b.total_mass_kg * GRAVITY_M_S2
        sole_m = b.toe_x_m - b.heel_x_m
        self._add_group("normal force", self.PO[_FZ, :], o.min_normal_force_N, np.inf, weight_N)
        self._add_group("friction", self.PO[_FRICTION, :], 0, np.inf, weight_N)
        self._add_group("ZMP", self.PO[_ZMP, :], 0, np.inf, weight_N * sole_m)

    def _add_clearance(self) -> None:
        """Swing heel and toe heights >= clearance sin²(π t/T) at the interior points."""
        o = self.options
        env = o.clearance_m * np.sin(np.pi * self.t_s / o.step_time_s) ** 2
        env[0] = env[-1] = -np.inf  # fixed to 0 by the landing/periodicity constraints
        self._add_group("clearance", self.PO[_SWING_Z, :], np.vstack([env, env]), np.inf, 0.01)

    def _add_posture(self) -> None:
        """Torso |q1+q2+q3| <= torso_max and the optional hip height bound."""
        o = self.options
        torso = o.torso_max_rad
        self._add_group("posture (torso)", self.PO[_TORSO, :], -torso, torso, 0.1)
        if o.hip_height_min_m is not None:
            self._add_group(
                "posture (hip height)", self.PO[_HIP_Z, :], o.hip_height_min_m, np.inf, 0.1
            )

    def _add_joint_limits(self) -> None:
        """Joint speeds and knees: simple bounds of x, soft rows of the elastic problem."""
        speed_lim, knee = self.speed_lim, self.options.knee_margin_rad
        if not self.elastic:
            self._lbx[6:12, :] = -speed_lim[:, None]
            self._ubx[6:12, :] = speed_lim[:, None]
            self._ubx[1, :] = -knee  # stance knee bends backwards (q2 <= 0)
            self._lbx[4, :] = knee  # swing knee forwards (q5 >= 0)
            return
        spd = np.tile(speed_lim[:, None], self.n)
        self._add_group("speed limits", self.XI[6:12, :], -spd, spd, float(np.max(speed_lim)))
        self._add_group("posture (knees)", self.XI[1, :], -np.inf, -knee, 0.1)
        self._add_group("posture (knees)", self.XI[4, :], knee, np.inf, 0.1)

    def _add_landing(self) -> None:
        """At t = T: swing ankle L ahead at sole depth, foot flat and translating, speed band."""
        o = self.options
        land = "landing (foot placement)"
        self._add_group(land, self.B[0:3], 0, 0, 0.1)
        self._add_group(land, self.B[3:4], 0, 0, 1.0)
        band = (-o.landing_speed_max_m_s, -o.landing_speed_min_m_s)
        self._add_group("landing speed band", self.B[4:5], band[0], band[1], 0.1)

    def _add_periodicity(self) -> None:
        """q(0) = relabel(q(T)), v(0) = v⁺ (the impact map's output, relabelled)."""
        self._add_group("periodicity", self.B[5:11], 0, 0, 1.0)
        self._add_group("periodicity", self.B[11:17], 0, 0, 1.0)

    def _add_impact_conditions(self) -> None:
        """Admissibility of the chosen impact mode (module docstring)."""
        impulse_Ns = self.biped.total_mass_kg * 0.3
        self._add_group("impact (landing impulse)", self.B[17:21], 0, np.inf, impulse_Ns)
        if self.options.impact_mode == "toe-held":
            self._add_group("impact (toe impulse)", self.B[21:23], 0, np.inf, impulse_Ns)
            self._add_group("impact (old heel rises)", self.B[23:24], 0, np.inf, 0.1)
        else:
            self._add_group("impact (old foot rises)", self.B[21:23], 0, np.inf, 0.1)

    # ---------------------------------------------------------------- the NLP's functions
    def nlp_functions(self, functions: dict[str, dict[str, cs.Function]]) -> None:
        """Set the NLP's functions (``fns``) and those of the post-processing."""
        fams = self.families(functions)
        self.fns = nlp_functions(Source(fams, self.nx_gait), self.perm, _COST_SCALE)
        self.objective_fn, self.cost_fn, self.g_fn = (
            self.fns["objective"],
            self.fns["cost"],
            self.fns["g"],
        )
        X = cs.MX.sym("x", self.nx_gait)
        Z = cs.reshape(X, 18, self.n)
        tau, fx, fz, my, zmp = functions["report"]["val"].map(self.n, MAP_MODE)(Z)
        self.points_fn = cs.Function(
            "points", [X], [Z[0:6, :].T, Z[6:12, :].T, Z[12:18, :].T, tau.T, fx, fz, my, zmp]
        )

    def elastic_nlp(self, functions: dict[str, dict[str, cs.Function]]) -> None:
        """Build the elastic problem: the inequality groups softened by slacks s >= 0 after x.

        A softened row lb <= e is e + s >= lb, a row e <= ub is e - s <= ub (both
        for a two-sided row), with one slack per row of the group; the cost is
        Σ s / (group's scale) + 1e-6 objective (linear terms of :class:`Linear`).
        """
        perm, lbg, ubg, groups = [], [], [], []
        lin_r, lin_c, lin_v, cost = [], [], [], [np.zeros(self.nx_gait)]
        self._soft, self.slack_groups = [], []
        start, nx = 0, self.nx_gait
        for r in self._rows:
            k = r.idx.size
            if r.name in _HARD_GROUPS:
                pieces = [(r.lb, r.ub, 0.0)]
            else:
                self._soft.append(r)
                self.slack_groups.append((r.name, k, r.scale))
                cost.append(np.full(k, 1.0 / r.scale))
                pieces = []
                if np.any(np.isfinite(r.lb)):
                    pieces.append((r.lb, np.full(k, np.inf), 1.0))
                if np.any(np.isfinite(r.ub)):
                    pieces.append((np.full(k, -np.inf), r.ub, -1.0))
            for lo, hi, sign in pieces:
                perm.append(r.idx)
                lbg.append(lo)
                ubg.append(hi)
                groups.append(_Group(r.name, slice(start, start + k), r.scale))
                if sign:
                    lin_r.append(start + np.arange(k))
                    lin_c.append(nx + np.arange(k))
                    lin_v.append(np.full(k, sign))
                start += k
            nx += k if r.name not in _HARD_GROUPS else 0
        self.groups, self.nx, self.ng = groups, nx, start
        self.lbg, self.ubg = np.concatenate(lbg), np.concatenate(ubg)
        self.lbx = np.concatenate([self.lbx, np.zeros(nx - self.nx_gait)])
        self.ubx = np.concatenate([self.ubx, np.full(nx - self.nx_gait, np.inf)])
        lin = Linear(
            np.concatenate(lin_r),
            np.concatenate(lin_c),
            np.concatenate(lin_v),
            np.concatenate(cost),
            objective_weight=1e-6,
        )
        source = Source(self.families(functions), self.nx_gait)
        self.fns = nlp_functions(source, np.concatenate(perm), _COST_SCALE, nx, lin)
        self.g_fn = self.fns["g"]
        X = cs.MX.sym("x", nx)
        self.slacks = cs.Function("slacks", [X], [X[self.nx_gait :]])
        Xg = cs.MX.sym("x", self.nx_gait)
        s, _, _ = source.expression(Xg)
        self.soft_fn = cs.Function(
            "soft", [Xg], [s[np.concatenate([r.idx for r in self._soft]).tolist()]]
        )
        self.soft_lo = np.concatenate([r.lb for r in self._soft])
        self.soft_hi = np.concatenate([r.ub for r in self._soft])


__all__ = ["FORMULATION_VERSION", "STANCE", "stance_limits"]
