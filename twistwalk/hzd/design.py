"""Design and independently verify RABBIT's HZD walking gait; save it as ``.npz``.

Run from the repository root::

    python -m twistwalk.hzd.design --out ref.npz

It solves :func:`twistwalk.hzd.gait.solve_hzd`, re-integrates the restricted dynamics with
:func:`twistwalk.hzd.verify.verify_gait`, checks the constraints on the finely sampled step
and prints the gait's numbers.
"""

from __future__ import annotations

import argparse
import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from twistwalk.errors import ParameterError, ReferenceFileError
from twistwalk.hzd.gait import HzdProblem, solve_hzd
from twistwalk.hzd.model import THETA_ROW, RabbitModel
from twistwalk.hzd.verify import (
    RestrictedDynamics,
    iterate_steps,
    swing_foot_position,
    verify_gait,
)

_ARRAYS = ("alpha_rad", "orbit_t_s", "orbit_theta_rad", "orbit_theta_dot_rad_s")


@dataclass(frozen=True)
class HzdGait:
    """A designed and independently verified HZD gait of RABBIT.

    Attributes
    ----------
    alpha_rad : numpy.ndarray
        Bézier coefficients of ``h_d`` (rows: stance hip, stance knee, swing hip, swing
        knee), 4 x (M + 1).
    theta_plus_rad, theta_minus_rad : float
        Phase (stance leg angle) at the start and the end of the step.
    w_plus_rad2_s2 : float
        ``dtheta+^2`` at the fixed point of the independent Poincaré map.
    cost_n2_m_s : float
        ``J = (1 / L) int |u|^2 dt`` from the design (RK4 quadrature).
    speed_m_s, step_length_m, step_time_s : float
        Mean speed, step length and duration of the verified step.
    friction_ratio_step : float
        ``max |F_x / F_z|`` over the sampled step.
    friction_ratio_impact : float
        ``|F_x / F_z|`` of the impact impulse.
    impulse_normal_n_s : float
        Normal impulse at impact (> 0: no rebound).
    normal_force_min_n : float
        Minimum stance normal force over the sampled step.
    torque_max_n_m : float
        Largest absolute joint torque over the sampled step.
    clearance_mid_m : float
        Swing-foot height at ``s = 0.5``.
    swing_foot_min_interior_m : float
        Lowest swing-foot height over the interior samples.
    lift_off_speed_m_s : float
        Vertical speed of the old stance foot just after impact (> 0: it lifts).
    periodicity_error : float
        ``max |x_next - x|`` at the independent fixed point.
    periodicity_error_design : float
        The same from the optimiser's state (its RK4 discretisation error).
    poincare_eigenvalue : float
        Restricted Poincaré eigenvalue, finite difference of the independent map.
    poincare_eigenvalue_design : float
        The optimiser's value (RK4 sensitivity).
    max_output_error_rad : float
        ``max |y|`` along the verified step.
    knee_min_rad : float
        Smallest knee angle (either leg) over the sampled step (> 0: no hyper-extension).
    pitch_min_rad, pitch_max_rad : float
        Range of the torso pitch over the sampled step.
    joint_speed_max_rad_s : float
        Largest absolute joint (hip, knee) speed over the sampled step and after impact.
    orbit_t_s, orbit_theta_rad, orbit_theta_dot_rad_s : numpy.ndarray
        Samples of the verified step (for plots).
    """

    alpha_rad: np.ndarray
    theta_plus_rad: float
    theta_minus_rad: float
    w_plus_rad2_s2: float
    cost_n2_m_s: float
    speed_m_s: float
    step_length_m: float
    step_time_s: float
    friction_ratio_step: float
    friction_ratio_impact: float
    impulse_normal_n_s: float
    normal_force_min_n: float
    torque_max_n_m: float
    clearance_mid_m: float
    swing_foot_min_interior_m: float
    lift_off_speed_m_s: float
    periodicity_error: float
    periodicity_error_design: float
    poincare_eigenvalue: float
    poincare_eigenvalue_design: float
    max_output_error_rad: float
    knee_min_rad: float
    pitch_min_rad: float
    pitch_max_rad: float
    joint_speed_max_rad_s: float
    orbit_t_s: np.ndarray
    orbit_theta_rad: np.ndarray
    orbit_theta_dot_rad_s: np.ndarray

    def __post_init__(self) -> None:
        alpha = np.asarray(self.alpha_rad, dtype=float)
        if alpha.ndim != 2 or alpha.shape[0] != 4 or alpha.shape[1] < 5:
            raise ParameterError(f"alpha_rad must be 4 x (M + 1), M >= 4; got {alpha.shape}")
        n = np.size(self.orbit_t_s)
        if np.shape(self.orbit_theta_rad) != (n,) or np.shape(self.orbit_theta_dot_rad_s) != (n,):
            raise ParameterError("orbit samples must be 1-D arrays of equal length")
        for f in dataclasses.fields(self):
            if not np.all(np.isfinite(getattr(self, f.name))):
                raise ParameterError(f"HzdGait.{f.name} is not finite")
        if not self.theta_minus_rad > self.theta_plus_rad:
            raise ParameterError("theta_minus_rad must exceed theta_plus_rad")

    @property
    def friction_ratio_required(self) -> float:
        """The friction coefficient the gait needs (step and impact)."""
        return max(self.friction_ratio_step, self.friction_ratio_impact)

    def save(self, path: str | Path) -> Path:
        """Write the gait to an ``.npz`` file and return its path."""
        path = Path(path)
        np.savez(
            path, **{f.name: np.asarray(getattr(self, f.name)) for f in dataclasses.fields(self)}
        )
        return path if path.suffix == ".npz" else path.with_name(path.name + ".npz")

    @classmethod
    def load(cls, path: str | Path) -> HzdGait:
        """Read a gait written by :meth:`save`.

        Raises
        ------
        ReferenceFileError
            If the file is missing or lacks a field.
        """
        try:
            with np.load(Path(path)) as data:
                kw = {}
                for f in dataclasses.fields(cls):
                    v = data[f.name]
                    kw[f.name] = v if f.name in _ARRAYS else float(v)
        except (OSError, KeyError) as exc:
            raise ReferenceFileError(f"{path}: not an HZD gait file ({exc})") from exc
        return cls(**kw)

    def summary(self) -> str:
        """Human-readable numbers."""
        return "\n".join(
            [
                f"J (1/L int |u|^2 dt)          {self.cost_n2_m_s:.4f} N^2 m s",
                f"speed                         {self.speed_m_s:.6f} m/s",
                f"step length                   {self.step_length_m:.6f} m",
                f"step time                     {self.step_time_s:.6f} s",
                f"friction ratio required       {self.friction_ratio_required:.4f} "
                f"(step {self.friction_ratio_step:.4f}, impact {self.friction_ratio_impact:.4f})",
                f"normal force min              {self.normal_force_min_n:.2f} N",
                f"torque max                    {self.torque_max_n_m:.2f} N m",
                f"joint speed max               {self.joint_speed_max_rad_s:.3f} rad/s",
                f"swing clearance at mid-step   {self.clearance_mid_m:.4f} m",
                f"knee min / torso pitch range  {self.knee_min_rad:.4f} rad / "
                f"[{self.pitch_min_rad:.4f}, {self.pitch_max_rad:.4f}] rad",
                f"periodicity error (fixed pt)  {self.periodicity_error:.3e}",
                f"periodicity error (design)    {self.periodicity_error_design:.3e}",
                f"Poincare eigenvalue           {self.poincare_eigenvalue:.6f} "
                f"(design {self.poincare_eigenvalue_design:.6f})",
            ]
        )


# design_gait is long for its docstring and the one constructor call that names every field
# of HzdGait; its steps (solve, verify, resample) are each one call.
def design_gait(
    problem: HzdProblem | None = None,
    model: RabbitModel | None = None,
    samples: int = 400,
    initial=None,
) -> HzdGait:
    """Solve the HZD problem and verify the gait independently.

    Parameters
    ----------
    problem : HzdProblem, optional
        Targets and bounds (defaults: 0.5 m/s, 0.4 m steps).
    model : RabbitModel, optional
        The robot.
    samples : int
        Samples of the verified step used for the constraint checks.
    initial : tuple, optional
        IPOPT's start (:func:`twistwalk.hzd.gait.initial_vector`; a continuation's
        neighbour), default the symmetric guess.

    Returns
    -------
    HzdGait
        The verified gait.

    Raises
    ------
    ParameterError
        If the torque or joint-speed limit exceeds the URDF's limits.
    InfeasibleGaitError
        If IPOPT fails or the restricted dynamics do not complete a step.
    """
    problem = HzdProblem() if problem is None else problem
    model = RabbitModel() if model is None else model
    effort = float(np.min(model.pin_model.effortLimit))
    speed = float(np.min(model.pin_model.velocityLimit))
    if problem.joint_speed_limit_rad_s > speed:
        raise ParameterError(
            f"joint_speed_limit_rad_s {problem.joint_speed_limit_rad_s} exceeds the URDF "
            f"velocity limit {speed}"
        )
    if problem.torque_limit_n_m > effort:
        raise ParameterError(
            f"torque_limit_n_m {problem.torque_limit_n_m} exceeds the URDF effort limit {effort}"
        )
    sol = solve_hzd(problem, model, initial=initial)
    ver = verify_gait(
        model,
        sol.alpha_rad,
        sol.theta_plus_rad,
        sol.theta_minus_rad,
        float(sol.w_nodes_rad2_s2[0]),
        samples=samples,
    )
    rec = ver.record
    rd = RestrictedDynamics(model, sol.alpha_rad, sol.theta_plus_rad, sol.theta_minus_rad)
    q_mid, _, _ = rd.surface(0.5 * (sol.theta_plus_rad + sol.theta_minus_rad))
    mid = swing_foot_position(model, model.stance_to_floating(q_mid)[0])
    imp = rec.impact
    return HzdGait(
        alpha_rad=sol.alpha_rad,
        theta_plus_rad=sol.theta_plus_rad,
        theta_minus_rad=sol.theta_minus_rad,
        w_plus_rad2_s2=ver.w_plus_fixed_rad2_s2,
        cost_n2_m_s=sol.cost_n2_m_s,
        speed_m_s=rec.step_length_m / rec.duration_s,
        step_length_m=rec.step_length_m,
        step_time_s=rec.duration_s,
        friction_ratio_step=float(np.max(np.abs(rec.reaction_n[:, 0] / rec.reaction_n[:, 1]))),
        friction_ratio_impact=imp.friction_ratio,
        impulse_normal_n_s=float(imp.impulse_n_s[1]),
        normal_force_min_n=float(np.min(rec.reaction_n[:, 1])),
        torque_max_n_m=float(np.max(np.abs(rec.torque_n_m))),
        clearance_mid_m=float(mid[1]),
        swing_foot_min_interior_m=float(np.min(rec.swing_foot_m[1:-1, 1])),
        lift_off_speed_m_s=float(imp.old_stance_foot_velocity_m_s[1]),
        periodicity_error=ver.periodicity_error,
        periodicity_error_design=ver.periodicity_error_design,
        poincare_eigenvalue=ver.poincare_eigenvalue,
        poincare_eigenvalue_design=sol.poincare_eigenvalue,
        max_output_error_rad=rec.max_output_error_rad,
        knee_min_rad=float(np.min(rec.x[:, [2, 4]])),
        pitch_min_rad=float(np.min(rec.x[:, 0])),
        pitch_max_rad=float(np.max(rec.x[:, 0])),
        joint_speed_max_rad_s=float(
            max(np.max(np.abs(rec.x[:, 6:])), np.max(np.abs(imp.v_plus[1:])))
        ),
        orbit_t_s=rec.t_s,
        orbit_theta_rad=rec.x[:, :5] @ THETA_ROW,
        orbit_theta_dot_rad_s=rec.x[:, 5:] @ THETA_ROW,
    )


def main(argv: list[str] | None = None) -> int:
    """Design, verify, print and save the gait (``--out``), optionally draw its portrait."""
    ap = argparse.ArgumentParser(prog="python -m twistwalk.hzd.design", description=__doc__)
    ap.add_argument("--out", type=Path, default=Path("rabbit_hzd.npz"), help="output .npz")
    ap.add_argument("--speed", type=float, default=0.5, help="mean speed (m/s)")
    ap.add_argument("--step-length", type=float, default=0.4, help="step length (m)")
    ap.add_argument("--degree", type=int, default=5, help="Bézier degree")
    ap.add_argument("--intervals", type=int, default=40, help="RK4 intervals in theta")
    ap.add_argument("--figure", type=Path, default=None, help="phase-portrait PNG")
    args = ap.parse_args(argv)
    problem = HzdProblem(
        speed_m_s=args.speed,
        step_length_m=args.step_length,
        degree=args.degree,
        intervals=args.intervals,
    )
    gait = design_gait(problem)
    print(gait.summary())
    print(f"saved {gait.save(args.out)}")
    if args.figure is not None:
        from twistwalk.hzd.plots import plot_phase_portrait

        model = RabbitModel()
        transients = []
        for factor in (1.5, 0.85):  # perturbed post-impact speeds, 4 steps each
            recs = iterate_steps(
                model,
                gait.alpha_rad,
                gait.theta_plus_rad,
                gait.theta_minus_rad,
                factor * gait.w_plus_rad2_s2,
            )
            transients += [(r.x[:, :5] @ THETA_ROW, r.x[:, 5:] @ THETA_ROW) for r in recs]
        print(f"figure {plot_phase_portrait(gait, args.figure, transients)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
