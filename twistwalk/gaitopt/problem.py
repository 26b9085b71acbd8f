"""The cyclic gait problem of spec section 3 as a CasADi NLP solved by IPOPT.

Formulation (one step on the left stance leg; the reference is stance-agnostic
thanks to the relabelling of the legs). ``_Formulation``
(:mod:`twistwalk.gaitopt.formulation`) builds it as a
registry of named constraint groups, one ``_add_*`` method each (dynamics,
torque limits, stance reaction, clearance, posture, joint limits, landing,
periodicity, impact conditions), in the order of the rows of g:

* **Variables.** Hermite–Simpson direct collocation on N equal intervals of
  h = T/N. At the 2N+1 collocation points (knots t_k = k h, even indices, and
  midpoints t_k + h/2, odd indices) the state (q, v) and the joint
  accelerations a, the controls. The torques are not variables: Γ = D(q) a +
  C(q, v) + G(q), the stance model's inverse dynamics, so the single-support
  dynamics hold exactly at every collocation point and the only dynamics
  constraints are the collocation defects, *linear* in (q, v, a) because
  q̇ = v, v̇ = a:

      q_m = (q_k + q_k+1)/2 + h/8 (v_k − v_k+1),   q_k+1 − q_k = h/6 (v_k + 4 v_m + v_k+1),
      v_m = (v_k + v_k+1)/2 + h/8 (a_k − a_k+1),   v_k+1 − v_k = h/6 (a_k + 4 a_m + a_k+1).

  All nonlinearity sits in the cost and in the path and impact constraints,
  through the model's CasADi functions (inverse dynamics, stance reaction,
  foot points, impact map), in the block functions of the build (below).
* **Objective.** The sthenic criterion J = (1/L) ∫ ΓᵀΓ dt by Simpson's rule on
  each interval (the quadrature of the scheme), plus a small acceleration term
  (1/L) ∫ ε q̈ᵀq̈ dt, ε = ``options.acceleration_weight`` (1e-4 N² m² s⁴, as if
  every joint carried an extra 0.01 kg m² of inertia in the cost). Reason: the
  swing foot's inertia is tiny (0.0025 kg m²), so its pitch is almost free in J;
  without ε the optimum drives the swing ankle to its 12 rad/s speed limit in
  grid-dependent bang-bang swings before landing (the cost converges with N,
  the trajectories do not), with ε the trajectories converge with N (the
  largest swing-ankle speed is 2.6 rad/s at 10, 20, 40 and 80 intervals) and J
  rises by only 0.05 % (1335.13 → 1335.76 N² m s at 20 intervals). ε = 0 gives
  the literal problem. The report's ``cost`` is always J alone.
* **Path constraints**, at every collocation point: |Γ_i| ≤ torque limit;
  Fz ≥ Fz_min; |Fx| ≤ μ Fz and the ZMP inside the sole with its margin, both
  written linearly in (Fx, Fz, My) (no division by Fz); torso
  |q1+q2+q3| ≤ torso_max; optional hip height bound; swing heel and toe heights
  ≥ clearance sin²(π t/T) at the interior points (at t = 0 and T the envelope
  is 0 and the heights are fixed to 0 by the landing and periodicity
  constraints, so the inequality would be degenerate). Knee bounds (stance
  q2 ≤ −margin, swing q5 ≥ margin) and joint-speed limits are simple bounds.
* **Boundary, impact, periodicity.** At t = T the swing ankle is L ahead at
  the sole depth, the swing foot's pitch sum(q) and pitch rate sum(v) are zero
  (foot flat and translating, so heel and toe are at z = 0 and come down at
  the ankle's speed), its downward speed is in the landing band. The impact map
  of the chosen mode gives v⁺ and the impulses; their admissibility conditions
  are inequalities (landing impulse: in the friction cone, which implies a
  non-negative normal impulse and is not repeated, centre of pressure in the
  sole; toe-held: toe impulse in the friction cone, old heel rising; released:
  old heel and toe rising), and the
  periodicity q(0) = relabel(q(T)), v(0) = v⁺ (relabelled) closes the cycle.
* **Initial guess**: :func:`twistwalk.gaitopt.initial_guess.initial_guess`.
* **Build** (:mod:`twistwalk.gaitopt._compiled`): the NLP is block separable.
  Three small SX functions — of one collocation point (the path quantities
  and the cost terms), of one interval (the four defects) and of the boundary
  (landing, impact map, periodicity, impact conditions) — are mapped over
  their instances (``Function.map(M, "serial")``; "unroll" measures the same),
  their Jacobians and Lagrangian Hessians derived once on the block, and the
  NLP's f, g, ∇f, ∂g/∂x and upper Hessian assembled from them by constant
  index arrays and passed to nlpsol (``grad_f``, ``jac_g``, ``hess_lag``).
  The rows of g are those of the group registry, in the same order as when
  the whole graph was expanded to SX (g identical to the bit, derivatives to
  1e-14). The point's derivatives (its Hessian: 73k operations) are compiled
  to C with ``gcc -O0`` and loaded with ``casadi.external``; the block
  functions are cached on disk, keyed by what each depends on (the point: the
  URDF, μ, the ZMP margin, ε — shared by every N, gait and bound; the
  boundary: the URDF, the step, μ, the landing CoP margin, the impact mode),
  so a warm build needs no symbolic model (0.2-0.4 s for any N, against
  2.4-3.7 s at 20 intervals for the SX expansion, growing with N). Without a
  C compiler everything runs in CasADi's VM (same values, slower solve).
* **Solve**: IPOPT with MUMPS and the exact Hessian of the blocks; L-BFGS
  (``hessian="limited-memory"``) does not converge in 300 iterations (J 1710
  at 20 intervals) (``benchmarks/bench_gaitopt.py``). ``bound_relax_factor =
  0`` makes IPOPT's inequalities hold exactly (not to 1e-8), and
  acceptable-level termination is disabled: a result is Solve_Succeeded to
  ``tol`` or a failure.
* **Post-processing**: a :class:`~twistwalk.gaitopt.reference.Reference` with
  q, v, a, Γ and the stance reaction at the collocation points and the
  :class:`GaitReport`. When IPOPT fails, :meth:`GaitProblem.diagnose` solves the
  *elastic* problem on a coarse grid — every inequality group softened by
  slacks, penalised in proportion to the group's physical scale, dynamics,
  landing placement and periodicity kept hard — and names the group that
  needs the largest relaxation: the "likely violated constraint group" of the
  error message. It is solved with IPOPT's monotone and adaptive barriers (the
  converged one of lower elastic cost counts), and a relaxation below 1e-4 of
  its group's scale names no group: with one solve, the diagnosis of a feasible
  request stopped at its iteration limit depended on the start's last bits.
"""

from __future__ import annotations

import platform
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import casadi as cs
import numpy as np

from twistwalk.errors import InfeasibleGaitError, ParameterError, ShapeError
from twistwalk.gaitopt.formulation import (
    _COST_SCALE,
    _GROUP_UNITS,
    _HARD_GROUPS,
    STANCE,
    _Formulation,
    stance_limits,
)

# re-exported: defined here before the formulation had its own module
from twistwalk.gaitopt.formulation import FORMULATION_VERSION as FORMULATION_VERSION
from twistwalk.gaitopt.formulation import _Group as _Group
from twistwalk.gaitopt.formulation import _Rows as _Rows
from twistwalk.gaitopt.initial_guess import InitialGuess, initial_guess
from twistwalk.gaitopt.options import GaitOptions

#: Progress callback: (iteration, objective, largest constraint violation).
ProgressCallback = Callable[[int, float, float], None]

#: Iteration limit and (largest) number of intervals of the elastic (diagnosis) problem.
_ELASTIC_MAX_ITER = 500
_ELASTIC_INTERVALS = 10

#: A hard-group residual at or below this (rad, rad/s, m) counts as satisfied in the diagnosis.
_HARD_RESIDUAL_TOL = 1e-6

#: A relaxation at or below this fraction of its group's physical scale names no group: the
#: elastic cost's 1e-6 objective term makes the penalty inexact by that much. On the feasible
#: default problem the elastic optimum relaxes the toe impulse by 4e-7 to 3e-5 N s (scale
#: 9.6 N s), which was named as the problem's fault (issue 21).
_NEGLIGIBLE_RELAXATION = 1e-4

#: IPOPT options of the elastic problem's two solves (the converged one of lower elastic cost
#: is the diagnosis; if neither converges, the first). The elastic problem is not convex and
#: its local optima depend on the barrier strategy and on the start's last bits: measured on
#: the feasible default problem stopped at 3 iterations, from the default guess and 11 starts
#: 1e-15 off it, the monotone barrier (IPOPT's default) took 280-500 iterations and ended
#: anywhere (a negligible toe impulse, 'none' at Solved_To_Acceptable_Level, torque limits by
#: 2250 N m); the adaptive one took 70-150 and ended with a negligible relaxation (10 of 12)
#: or at an acceptable point that violates no hard group (2). Neither is always the better
#: optimum (elastic cost 30 vs 851 at 3 m/s, 625 vs 11 with a 0.9 m hip bound).
_ELASTIC_IPOPT = ({}, {"mu_strategy": "adaptive"})

#: Block functions compiled to C (when a compiler is found): the point's derivatives. Its
#: values stay SX, so that CasADi can differentiate f and g (nlpsol requires it).
_COMPILED_KINDS = ("jac", "grad", "hess")

#: IPOPT options added when a solve starts from given multipliers (``solve(multipliers=...)``,
#: the atlas's continuation): keep the start point and multipliers (pushed off the bounds by
#: 1e-6 only) and start the barrier at 1e-4 instead of 0.1. Measured on the neighbours of the
#: default gait: 25 iterations against 36-50 from the primal point alone; mu_init = 1e-6 ends
#: at a worse point (J 1122.6 instead of 1121.4 at 0.6 m/s), 1e-2 saves little.
_WARM_START_IPOPT = {
    "warm_start_init_point": "yes",
    "mu_init": 1e-4,
    "warm_start_bound_push": 1e-6,
    "warm_start_mult_bound_push": 1e-6,
    "warm_start_slack_bound_push": 1e-6,
}

#: IPOPT's Hessian options (``GaitProblem(hessian=...)``).
_HESSIANS = ("exact", "limited-memory")


def library_versions() -> dict[str, str]:
    """Versions of the libraries a reference depends on."""
    import pinocchio

    import twistwalk

    return {
        "twistwalk": twistwalk.__version__,
        "casadi": cs.__version__,
        "pinocchio": pinocchio.__version__,
        "numpy": np.__version__,
        "python": platform.python_version(),
    }


@dataclass(frozen=True)
class GaitReport:
    """What the solver did.

    Attributes
    ----------
    status : str
        IPOPT's return status (e.g. ``"Solve_Succeeded"``).
    success : bool
        True only for ``"Solve_Succeeded"``.
    iterations : int
        IPOPT iterations.
    cost : float
        The sthenic criterion J = (1/L) ∫ ΓᵀΓ dt at the returned point (N² m s).
    objective : float
        What IPOPT minimised: J plus the acceleration term (module docstring).
    build_time_s : float
        Wall time of building the NLP (the block functions from the cache, or
        built, derived and compiled on a miss; the NLP's functions; IPOPT).
    solve_time_s, solve_cpu_time_s : float
        Wall and process CPU time of the IPOPT call.
    max_violation : float
        Largest constraint violation at the returned point (in the constraint's unit).
    violations : dict[str, float]
        Largest violation per constraint group at the returned point.
    initial_guess : str
        Which initial guess was used.
    versions : dict[str, str]
        Library versions.
    """

    status: str
    success: bool
    iterations: int
    cost: float
    objective: float
    build_time_s: float
    solve_time_s: float
    solve_cpu_time_s: float
    max_violation: float
    violations: dict[str, float] = field(default_factory=dict)
    initial_guess: str = "default"
    versions: dict[str, str] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON form."""
        return {
            "status": self.status,
            "success": self.success,
            "iterations": self.iterations,
            "cost": self.cost,
            "objective": self.objective,
            "build_time_s": self.build_time_s,
            "solve_time_s": self.solve_time_s,
            "solve_cpu_time_s": self.solve_cpu_time_s,
            "max_violation": self.max_violation,
            "violations": dict(self.violations),
            "initial_guess": self.initial_guess,
            "versions": dict(self.versions),
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> GaitReport:
        """Inverse of :meth:`to_dict`."""
        return cls(**data)


class _Progress(cs.Callback):
    """IPOPT iteration callback: (iteration, objective, violation) to a Python function."""

    def __init__(self, nx: int, ng: int, lbg: np.ndarray, ubg: np.ndarray) -> None:
        cs.Callback.__init__(self)
        self.nx, self.ng = nx, ng
        self.lbg, self.ubg = lbg, ubg
        self.fn: ProgressCallback | None = None
        self.iteration = 0
        self._names = cs.nlpsol_out()
        self.construct("gait_progress", {})

    def get_n_in(self) -> int:
        return cs.nlpsol_n_out()

    def get_n_out(self) -> int:
        return 1

    def get_name_in(self, i: int) -> str:
        return cs.nlpsol_out(i)

    def get_name_out(self, i: int) -> str:
        return "ret"

    def get_sparsity_in(self, i: int) -> cs.Sparsity:
        name = cs.nlpsol_out(i)
        if name == "f":
            return cs.Sparsity.scalar()
        if name in ("x", "lam_x"):
            return cs.Sparsity.dense(self.nx)
        if name in ("g", "lam_g"):
            return cs.Sparsity.dense(self.ng)
        return cs.Sparsity(0, 0)

    def eval(self, arg):
        if self.fn is not None:
            g = np.asarray(arg[self._names.index("g")]).ravel()
            f = float(arg[self._names.index("f")]) / _COST_SCALE
            viol = np.maximum(np.maximum(self.lbg - g, g - self.ubg), 0.0)
            self.fn(self.iteration, f, float(np.max(viol, initial=0.0)))
        self.iteration += 1
        return [0]


class GaitProblem:
    """The gait NLP for one set of options, built once and solvable from several guesses.

    Parameters
    ----------
    options : GaitOptions, optional
        The problem (default: ``GaitOptions()``).
    biped : Biped, optional
        The robot (default: :func:`twistwalk.model.load_biped`).
    hessian : {'exact', 'limited-memory'}
        IPOPT's Hessian of the Lagrangian: the exact one of the block functions
        (default), or L-BFGS (``benchmarks/bench_gaitopt.py`` compares them).

    Attributes
    ----------
    build_time_s : float
        Wall time of building the NLP and the IPOPT solver (loading the cached
        functions, or building, compiling and caching them).
    build_kind : str
        ``"cache"``, ``"built+compiled"`` or ``"built"`` (no C compiler).
    multipliers : tuple of np.ndarray or None
        (lam_x, lam_g) of the last solve, for :meth:`solve`'s ``multipliers``.
    """

    def __init__(
        self, options: GaitOptions | None = None, biped=None, hessian: str = "exact"
    ) -> None:
        if biped is None:
            from twistwalk.model import load_biped

            biped = load_biped()
        if hessian not in _HESSIANS:
            raise ParameterError(f"hessian={hessian!r} must be one of {_HESSIANS}")
        self.options = options if options is not None else GaitOptions()
        self.biped = biped
        self.hessian = hessian
        self.n_points = 2 * self.options.intervals + 1
        self.t_s = np.linspace(0.0, self.options.step_time_s, self.n_points)
        self.torque_limit_Nm, self.speed_limit_rad_s = stance_limits(biped, self.options)
        t0 = time.perf_counter()
        self._main = form = _Formulation(self.options, biped, elastic=False)
        functions, self.build_kind = form.load_functions({"point": _COMPILED_KINDS})
        form.nlp_functions(functions)
        self._progress = _Progress(form.nx, form.ng, form.lbg, form.ubg)
        self._solver = self._nlpsol(form, self._progress, self.options.max_iterations)
        self._elastic: tuple[_Formulation, Any] | None = None
        self._warm_solvers: dict[int, Any] = {}  # per max_iter, built on first use
        self.multipliers: tuple[np.ndarray, np.ndarray] | None = None
        self.build_time_s = time.perf_counter() - t0

    def _ipopt_options(self, max_iter: int) -> dict[str, Any]:
        o = self.options
        return {
            "tol": o.tolerance,
            "constr_viol_tol": o.tolerance,
            "max_iter": max_iter,
            "linear_solver": "mumps",
            "hessian_approximation": self.hessian,
            "acceptable_iter": 0,  # no early "acceptable" exit: converge to tol or fail
            "bound_relax_factor": 0.0,  # inequalities hold exactly, not to 1e-8 relative
            "print_level": 0,
            "sb": "yes",
        }

    def _nlpsol(self, form: _Formulation, callback, max_iter: int, extra: dict | None = None):
        """IPOPT on the block functions, with their assembled derivatives."""
        fns = form.fns
        X = cs.MX.sym("x", form.nx)
        nlp = {"x": X, "f": fns["f"](X), "g": fns["g"](X)}
        opts: dict[str, Any] = {
            "ipopt": {**self._ipopt_options(max_iter), **(extra or {})},
            "print_time": False,
            "grad_f": fns["grad_f"],
            "jac_g": fns["jac_g"],
            "calc_lam_p": False,
        }
        if self.hessian == "exact":
            opts["hess_lag"] = fns["hess_lag"]
        if callback is not None:
            opts["iteration_callback"] = callback
        return cs.nlpsol("gait", "ipopt", nlp, opts)

    # ------------------------------------------------------------------ initial guess
    def default_guess(self, kind: str = "default") -> InitialGuess:
        """Build the documented initial guess (:func:`.initial_guess.initial_guess`)."""
        return initial_guess(self.biped, self.options, kind)

    def _x0(self, guess: InitialGuess) -> np.ndarray:
        for name in ("q", "v", "a"):
            shape = np.shape(getattr(guess, name))
            if shape != (self.n_points, 6):
                raise ShapeError(
                    f"guess.{name} has shape {shape}, expected ({self.n_points}, 6) "
                    f"for intervals={self.options.intervals}"
                )
        x0 = np.hstack([guess.q, guess.v, guess.a]).ravel()
        return np.clip(x0, self._main.lbx, self._main.ubx)

    # ------------------------------------------------------------------ solve
    def solve(
        self,
        guess: InitialGuess | None = None,
        progress: ProgressCallback | None = None,
        check: bool = True,
        multipliers: tuple[np.ndarray, np.ndarray] | None = None,
        max_iterations: int | None = None,
    ):
        """Solve from ``guess`` (default: the documented default guess).

        Parameters
        ----------
        guess : InitialGuess, optional
            Values at the collocation points.
        progress : callable, optional
            Called at every IPOPT iteration with (iteration, objective, largest
            constraint violation).
        check : bool
            Raise :class:`InfeasibleGaitError` unless IPOPT reports Solve_Succeeded.
        multipliers : (lam_x, lam_g), optional
            Start IPOPT from these multipliers too (a neighbouring problem's
            :attr:`multipliers`, same grid), with the warm-start options of
            ``_WARM_START_IPOPT``.
        max_iterations : int, optional
            IPOPT's iteration limit of this solve from ``multipliers`` (default
            ``options.max_iterations``), so that a warm start that wanders can be
            cut short and another start tried.

        Returns
        -------
        Reference
            The gait at the last iterate, with its :class:`GaitReport` in ``.report``
            (only when ``check`` is False can it be a failed one).

        Raises
        ------
        InfeasibleGaitError
            If ``check`` and IPOPT did not succeed; the message names IPOPT's status
            and the likely violated constraint group (:meth:`diagnose`).
        """
        if guess is None:
            guess = self.default_guess()
        warm = None if multipliers is None else (multipliers, max_iterations)
        x, report = self._run_ipopt(self._x0(guess), progress, guess.kind, warm)
        if check and not report.success:
            raise self._infeasible(report)
        return self._reference(x, report)

    def _run_ipopt(
        self,
        x0: np.ndarray,
        progress: ProgressCallback | None,
        guess_kind: str,
        warm: tuple[tuple[np.ndarray, np.ndarray], int | None] | None = None,
    ) -> tuple[np.ndarray, GaitReport]:
        """Solve once from ``x0`` (``warm``: multipliers, max_iter); return iterate and report."""
        form = self._main
        solver, lam = self._solver, {}
        if warm is not None:
            multipliers, max_iter = warm
            max_iter = self.options.max_iterations if max_iter is None else int(max_iter)
            if max_iter < 1:
                raise ParameterError(f"max_iterations={max_iter!r} must be an integer >= 1")
            lam_x, lam_g = (np.asarray(m, dtype=float).ravel() for m in multipliers)
            if lam_x.shape != (form.nx,) or lam_g.shape != (form.ng,):
                raise ShapeError(
                    f"multipliers of shapes {lam_x.shape} and {lam_g.shape}, expected "
                    f"({form.nx},) and ({form.ng},) (the same grid and constraints)"
                )
            if max_iter not in self._warm_solvers:
                self._warm_solvers[max_iter] = self._nlpsol(
                    form, self._progress, max_iter, _WARM_START_IPOPT
                )
            solver, lam = self._warm_solvers[max_iter], {"lam_x0": lam_x, "lam_g0": lam_g}
            guess_kind += "+multipliers"
        self._progress.fn = progress
        self._progress.iteration = 0
        t0, c0 = time.perf_counter(), time.process_time()
        try:
            sol = solver(x0=x0, lbx=form.lbx, ubx=form.ubx, lbg=form.lbg, ubg=form.ubg, **lam)
        finally:
            self._progress.fn = None
        solve_time, solve_cpu = time.perf_counter() - t0, time.process_time() - c0
        self.multipliers = (np.asarray(sol["lam_x"]).ravel(), np.asarray(sol["lam_g"]).ravel())
        stats = solver.stats()
        status = str(stats.get("return_status", "unknown"))
        x = np.asarray(sol["x"]).ravel()
        violations = self._violations(form, x)
        report = GaitReport(
            status=status,
            success=status == "Solve_Succeeded",
            iterations=int(stats.get("iter_count", -1)),
            cost=float(form.cost_fn(x)),
            objective=float(form.objective_fn(x)),
            build_time_s=self.build_time_s,
            solve_time_s=solve_time,
            solve_cpu_time_s=solve_cpu,
            max_violation=max(violations.values(), default=0.0),
            violations=violations,
            initial_guess=guess_kind,
            versions=library_versions(),
        )
        return x, report

    def _infeasible(self, report: GaitReport) -> InfeasibleGaitError:
        """Build the error of a failed solve, naming the group :meth:`diagnose` finds."""
        group, detail = self.diagnose()
        return InfeasibleGaitError(
            f"IPOPT ended with status {report.status} after {report.iterations} iterations; "
            f"likely violated constraint group: {group} ({detail})",
            status=report.status,
            violated=group,
        )

    def _reference(self, x: np.ndarray, report: GaitReport):
        """Build the :class:`Reference` of the point ``x`` of the gait problem."""
        from twistwalk.gaitopt.reference import Reference

        Qs, Vs, As, tau, fx, fz, my, zmp = (np.asarray(z) for z in self._main.points_fn(x))
        return Reference(
            t_s=self.t_s.copy(),
            q=Qs,
            v=Vs,
            a=As,
            tau=tau,
            force_x_N=fx.ravel(),
            force_z_N=fz.ravel(),
            moment_y_Nm=my.ravel(),
            zmp_x_m=zmp.ravel(),
            options=self.options,
            report=report,
            stance=STANCE,
        )

    @staticmethod
    def _violations(form: _Formulation, x: np.ndarray) -> dict[str, float]:
        g = np.asarray(form.g_fn(x)).ravel()
        viol = np.maximum(np.maximum(form.lbg - g, g - form.ubg), 0.0)
        out: dict[str, float] = {}
        for grp in form.groups:
            out[grp.name] = max(out.get(grp.name, 0.0), float(np.max(viol[grp.rows], initial=0.0)))
        return out

    # ------------------------------------------------------------------ diagnosis
    def _elastic_solvers(self) -> tuple[_Formulation, tuple[Any, Any]]:
        """Return the elastic problem on the coarse grid and its two IPOPT solvers (built once)."""
        if self._elastic is None:
            coarse = self.options.replace(intervals=min(self.options.intervals, _ELASTIC_INTERVALS))
            form = _Formulation(coarse, self.biped, elastic=True)
            functions, _ = form.load_functions({"point": _COMPILED_KINDS})
            form.elastic_nlp(functions)
            solvers = tuple(
                self._nlpsol(form, None, _ELASTIC_MAX_ITER, extra) for extra in _ELASTIC_IPOPT
            )
            self._elastic = (form, solvers)
        return self._elastic

    def diagnose(self, x_start: np.ndarray | None = None) -> tuple[str, str]:
        """Name the constraint group most likely at fault when the problem has no solution.

        Solves the elastic problem (module docstring) on a coarse grid of
        min(N, 10) intervals — a quick and robust estimate — from ``x_start``
        (default: the default guess on that grid, which makes the answer
        independent of where IPOPT stopped): every inequality group is relaxed
        by non-negative slacks whose sum, divided by the group's physical scale
        (torque limit, body weight, 0.01 m of clearance, ...), is minimised,
        with the dynamics, landing placement and periodicity kept exact. Solved
        twice, with IPOPT's monotone and adaptive barriers (``_ELASTIC_IPOPT``):
        the converged solve of lower elastic cost counts. A relaxation below
        ``_NEGLIGIBLE_RELAXATION`` of its group's scale names no group.

        Returns
        -------
        group : str
            The group with the largest scaled relaxation, or — when even the
            elastic problem fails — the hard group with the largest violation.
        detail : str
            A short explanation with the numbers.
        """
        form, solvers = self._elastic_solvers()
        if x_start is None:
            g = initial_guess(self.biped, form.options)
            x_start = np.hstack([g.q, g.v, g.a]).ravel()
        x_gait = np.asarray(x_start, float)[: form.nx_gait]
        # start the slacks at the violations of the start point: a feasible start
        e = np.asarray(form.soft_fn(x_gait)).ravel()
        s0 = np.maximum(np.maximum(form.soft_lo - e, e - form.soft_hi), 0.0)
        x0 = np.concatenate([x_gait, s0])
        runs = []  # (status, elastic cost, x) of each barrier strategy, monotone first
        for solver in solvers:
            sol = solver(x0=x0, lbx=form.lbx, ubx=form.ubx, lbg=form.lbg, ubg=form.ubg)
            status = str(solver.stats().get("return_status", "unknown"))
            runs.append((status, float(sol["f"]), np.asarray(sol["x"]).ravel()))
        done = [r for r in runs if r[0] == "Solve_Succeeded"]
        status, _, x = min(done, key=lambda r: r[1]) if done else runs[0]
        if status != "Solve_Succeeded":
            hard = self._violations(form, x)
            name, value = max(
                ((k, v) for k, v in hard.items() if k in _HARD_GROUPS), key=lambda kv: kv[1]
            )
            if value <= _HARD_RESIDUAL_TOL:
                # the relaxed problem stopped short of its optimum at a point that satisfies
                # every hard group: that says nothing against the request
                return "none", (
                    f"the relaxed problem stopped with status {status} at a point that "
                    f"violates no hard group (largest residual {value:.3g})"
                )
            return (
                name,
                f"no motion satisfies it even with every limit relaxed; residual {value:.3g}",
            )
        s = np.asarray(form.slacks(x)).ravel()
        best: tuple[str, float, float] = ("", 0.0, 0.0)
        start = 0
        for name, k, scale in form.slack_groups:
            value = float(np.max(s[start : start + k], initial=0.0))
            start += k
            if value / scale > best[2]:
                best = (name, value, value / scale)
        if not best[0]:
            return "none", "the elastic problem needs no relaxation; try another initial guess"
        if best[2] <= _NEGLIGIBLE_RELAXATION:
            return "none", (
                f"the elastic problem needs no relaxation beyond {best[2]:.2g} of a group's "
                f"scale ({best[0]}); try another initial guess"
            )
        unit = _GROUP_UNITS.get(best[0], "")
        return best[0], f"the closest feasible motion exceeds it by {best[1]:.3g} {unit}".rstrip()


def optimize_gait(
    options: GaitOptions | None = None,
    biped=None,
    guess: InitialGuess | None = None,
    progress: ProgressCallback | None = None,
):
    """Build and solve the gait problem; raise :class:`InfeasibleGaitError` unless it succeeds.

    Parameters
    ----------
    options : GaitOptions, optional
        The problem (default options if omitted).
    biped : Biped, optional
        The robot (loaded from the bundled URDF if omitted).
    guess : InitialGuess, optional
        Initial guess (the documented default if omitted).
    progress : callable, optional
        Called at every IPOPT iteration with (iteration, objective, violation).

    Returns
    -------
    Reference
        The optimal gait.
    """
    return GaitProblem(options, biped).solve(guess, progress, check=True)


__all__ = [
    "GaitProblem",
    "GaitReport",
    "ProgressCallback",
    "library_versions",
    "optimize_gait",
    "stance_limits",
]
