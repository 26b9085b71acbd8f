"""``twistwalk optimize``: solve the gait problem and write the reference."""

from __future__ import annotations

import argparse
import sys

from twistwalk.cli.common import EPILOG


def _add_optimize(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "optimize",
        epilog=EPILOG,
        help="optimise the cyclic walking gait (CasADi/IPOPT)",
        description="Optimise the cyclic gait of spec section 3 (Hermite-Simpson collocation, "
        "IPOPT), verify it against the Pinocchio model and write the reference file. "
        "Defaults are those of twistwalk.gaitopt.GaitOptions.",
    )
    p.add_argument("--speed", type=float, default=None, metavar="M_S", help="mean speed (0.5 m/s)")
    p.add_argument(
        "--step-time", type=float, default=None, metavar="S", help="step time T (0.53 s)"
    )
    p.add_argument(
        "--intervals", type=int, default=None, metavar="N", help="collocation intervals (20)"
    )
    p.add_argument(
        "--impact-mode",
        choices=("toe-held", "released"),
        default=None,
        help="impact of the landing foot (toe-held)",
    )
    p.add_argument("--landing-speed-min", type=float, default=None, metavar="M_S")
    p.add_argument("--landing-speed-max", type=float, default=None, metavar="M_S")
    p.add_argument(
        "--hip-height-min", type=float, default=None, metavar="M", help="hip height bound (none)"
    )
    p.add_argument(
        "--torque-limit", type=float, default=None, metavar="NM", help="all joints (URDF)"
    )
    p.add_argument(
        "--speed-limit", type=float, default=None, metavar="RAD_S", help="all joints (URDF)"
    )
    p.add_argument("--friction", type=float, default=None, metavar="MU", help="μ_design (0.5)")
    p.add_argument("--tol", type=float, default=None, help="IPOPT tolerance (1e-9)")
    p.add_argument("--max-iter", type=int, default=None, help="IPOPT iteration limit (300)")
    p.add_argument(
        "--guess",
        choices=("default", "straight", "crouched"),
        default="default",
        help="initial guess (default)",
    )
    p.add_argument(
        "--out", default="reference.npz", metavar="FILE", help="reference file (reference.npz)"
    )
    p.add_argument("--json", action="store_true", help="print the summary as JSON on stdout")
    p.add_argument(
        "--plot",
        action="store_true",
        help="also write FILE_joints.png, FILE_torques.png and FILE_margins.png",
    )
    p.add_argument("--quiet", action="store_true", help="no progress line")
    p.set_defaults(func=_cmd_optimize)


def _optimize_options(args: argparse.Namespace) -> object:
    """GaitOptions of ``optimize`` from its flags (their own checks)."""
    from twistwalk.gaitopt import GaitOptions

    changes = {
        "speed_m_s": args.speed,
        "step_time_s": args.step_time,
        "intervals": args.intervals,
        "impact_mode": args.impact_mode,
        "landing_speed_min_m_s": args.landing_speed_min,
        "landing_speed_max_m_s": args.landing_speed_max,
        "hip_height_min_m": args.hip_height_min,
        "torque_limit_Nm": args.torque_limit,
        "speed_limit_rad_s": args.speed_limit,
        "friction_coefficient": args.friction,
        "tolerance": args.tol,
        "max_iterations": args.max_iter,
    }
    return GaitOptions(**{k: v for k, v in changes.items() if v is not None})


#: IPOPT statuses that mean "stopped at a limit", not "no solution".
_IPOPT_LIMITS = {
    "Maximum_Iterations_Exceeded": "the iteration limit (--max-iter, default 300)",
    "Maximum_CpuTime_Exceeded": "its CPU time limit",
    "Maximum_WallTime_Exceeded": "its wall time limit",
}


def _solve_gait(args: argparse.Namespace, options: object, biped: object) -> object:
    """Solve the gait problem with a progress line on stderr; IPOPT's limits said as such."""
    from twistwalk.errors import InfeasibleGaitError
    from twistwalk.gaitopt import GaitProblem

    err = sys.stderr
    live = err.isatty()

    def progress(it: int, objective: float, violation: float) -> None:
        line = f"IPOPT iter {it:4d}  objective {objective:14.6f}  infeasibility {violation:9.2e}"
        if live:
            print("\r" + line, end="", file=err, flush=True)
        elif it % 10 == 0:
            print(line, file=err, flush=True)

    if not args.quiet:
        print(
            f"optimising the gait: {options.speed_m_s} m/s, T = {options.step_time_s} s, "
            f"{options.intervals} intervals, {options.impact_mode} impact",
            file=err,
            flush=True,
        )
    problem = GaitProblem(options, biped)
    try:
        return problem.solve(
            problem.default_guess(args.guess), None if args.quiet else progress, check=True
        )
    except InfeasibleGaitError as exc:
        limit = _IPOPT_LIMITS.get(exc.status)
        if limit is None or exc.violated not in ("", "none"):
            # a real failure, or a limit hit while the elastic problem names a group at
            # fault: the diagnosis stands (IPOPT's status, the group and by how much)
            raise
        raise InfeasibleGaitError(
            f"IPOPT stopped at {limit} with status {exc.status} before converging (this says "
            f"nothing about whether a gait exists); {str(args.out)!r} not written"
            + ("; raise --max-iter" if exc.status == "Maximum_Iterations_Exceeded" else ""),
            status=exc.status,
            violated=exc.violated,
        ) from None
    finally:
        if live and not args.quiet:
            print(file=err, flush=True)


def _cmd_optimize(args: argparse.Namespace) -> int:
    import json
    from pathlib import Path

    from twistwalk.errors import InfeasibleGaitError, ParameterError
    from twistwalk.model import load_biped
    from twistwalk.output_paths import check_output_file

    out = Path(args.out)
    if out.suffix != ".npz":
        raise ParameterError(f"--out {str(out)!r} must end in .npz")
    options = _optimize_options(args)
    check_output_file(out)
    if args.plot:
        for tail in ("_joints.png", "_torques.png", "_margins.png"):
            check_output_file(Path(f"{out.with_suffix('')}{tail}"))
    biped = load_biped()
    ref = _solve_gait(args, options, biped)
    check = ref.verify(biped)
    if not check.passed():
        name, value = check.worst_margin
        raise InfeasibleGaitError(
            f"IPOPT reported {ref.report.status} but verify() against Pinocchio fails "
            f"(worst margin {name} = {value:.3g}, residuals {check.residuals}); "
            f"{str(out)!r} not written",
            status=ref.report.status,
            violated=name,
        )
    ref.save(out)
    figures = []
    if args.plot:
        from twistwalk.gaitopt.plots import plot_reference

        figures = [str(f) for f in plot_reference(ref, out.with_suffix(""), biped)]
    summary = {
        "file": str(out),
        "status": ref.report.status,
        "iterations": ref.report.iterations,
        "cost": ref.report.cost,
        "objective": ref.report.objective,
        "build_time_s": ref.report.build_time_s,
        "solve_time_s": ref.report.solve_time_s,
        "verify": check.to_dict(),
        "gait": ref.describe(biped),
        "figures": figures,
    }
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(_optimize_text(summary, ref, check, out, figures))
    return 0


def _optimize_text(summary: dict, ref: object, check: object, out: object, figures: list) -> str:
    """Readable lines of an ``optimize`` summary."""
    g = summary["gait"]
    worst = check.worst_margin
    return "\n".join([
        f"status      {ref.report.status} after {ref.report.iterations} iterations",
        f"cost        J = {ref.report.cost:.6f} N^2 m s (objective {ref.report.objective:.6f})",
        f"time        build {ref.report.build_time_s:.2f} s, solve {ref.report.solve_time_s:.2f} s",
        f"verify      torque error {check.residuals['inverse_dynamics_torque_Nm']:.2e} N m, "
        f"periodicity error {check.periodicity_error:.2e}, "
        f"worst margin {worst[0]} = {worst[1]:.2e}",
        f"gait        hip {g['hip_height_min_m']:.3f}-{g['hip_height_max_m']:.3f} m, "
        f"stance knee {g['stance_knee_flex_min_rad']:.2f}-{g['stance_knee_flex_max_rad']:.2f} rad, "
        f"torso {g['torso_min_rad']:.3f} to {g['torso_max_rad']:.3f} rad, "
        f"max|torque| {g['max_abs_torque_Nm']:.1f} N m, min Fz {g['min_normal_force_N']:.0f} N",
        f"impact      landing at {g['landing_speed_m_s']:.3f} m/s, "
        f"impulse {g['landing_impulse_Ns']:.3f} N s, toe impulse {g['toe_impulse_Ns']:.4f} N s",
        f"wrote       {out}" + "".join(f", {f}" for f in figures),
    ])  # fmt: skip
