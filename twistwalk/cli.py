"""Command-line interface: ``twistwalk optimize | tune | simulate | view``.

One parser, one function per subcommand, :func:`main` as the console script.
Errors derived from :class:`twistwalk.errors.TwistwalkError` are printed on one
line (``twistwalk: error: ...``). Exit codes (:class:`ExitCode`, one meaning
each): 0 ok, 1 bad input or failure, 2 usage error (argparse), 3 the robot fell
(``simulate``) or the gains are not certified (``tune``).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from enum import IntEnum

from twistwalk import __version__
from twistwalk.errors import TwistwalkError
from twistwalk.featured import FEATURED

__all__ = ["EXIT_MESSAGES", "ExitCode", "build_parser", "main"]


class ExitCode(IntEnum):
    """Exit codes of ``twistwalk`` (:data:`EXIT_MESSAGES` says what each means)."""

    OK = 0
    FAILURE = 1
    USAGE = 2
    FELL_OR_NOT_CERTIFIED = 3


#: What each exit code means (the epilog of every ``--help``).
EXIT_MESSAGES = {
    ExitCode.OK: "ok",
    ExitCode.FAILURE: "bad input or failure (one line 'twistwalk: error: ...' on stderr)",
    ExitCode.USAGE: "usage error (unknown option, missing argument)",
    ExitCode.FELL_OR_NOT_CERTIFIED: "simulate: the robot fell; tune: the gains are not "
    "certified (the certificate's verdict is not PASS)",
}

EPILOG = "exit codes: " + "; ".join(f"{int(c)} {m}" for c, m in EXIT_MESSAGES.items())


class _NotImplementedYet(TwistwalkError, NotImplementedError):
    """A subcommand whose stage has not landed yet."""


# --------------------------------------------------------------------------- optimize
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
    from twistwalk.pipeline.outputs import check_output_file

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


# --------------------------------------------------------------------------- tune
def _add_tune(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "tune",
        epilog=EPILOG,
        help="twisting gains from the tuning rules, with a certificate",
        description=(
            "Evaluate the tuning rules (3)-(4) for the twisting gains and certify the "
            "settling time of the error dynamics (1): rigorous worst-case bound, worst "
            "disturbances and a seeded Monte-Carlo check. Numbers are parsed by twistwalk "
            "(bad values give 'twistwalk: error: ...' and exit code 1)."
        ),
    )
    p.add_argument("--N", required=True, metavar="N", help="disturbance bound N (rad/s^2)")
    p.add_argument("--r0", required=True, help="bound of |(e1, e2)| at the start of a step")
    p.add_argument(
        "--settling-time",
        required=True,
        dest="settling_time",
        metavar="T",
        help="prescribed settling time T^d (s)",
    )
    p.add_argument("--beta", default=None, help="tuning variable beta > 1 (default 2)")
    p.add_argument("--eta", default=None, help="0 < eta < 1/beta (default 0.9/beta)")
    p.add_argument("--epsilon", default=None, help="0 < epsilon < 1 (default 0.5)")
    p.add_argument("--rho", default=None, help="0 < rho < 1 (default 0.5)")
    p.add_argument(
        "--gains",
        default=None,
        metavar="MU1,MU2",
        help="check these gains instead of choosing them",
    )
    p.add_argument(
        "--boundary-layer",
        default=None,
        dest="boundary_layer",
        metavar="EPS",
        help="also certify the time to stay in the layer (e1^2+e2^2)/2 <= EPS",
    )
    p.add_argument(
        "--certified",
        action="store_true",
        help="choose the gains with the smallest mu2 whose rigorous bound meets T^d",
    )
    p.add_argument("--seed", default="0", help="Monte-Carlo seed (default 0)")
    p.add_argument("--samples", default="10000", help="Monte-Carlo samples (default 10000)")
    p.add_argument(
        "--reference",
        default=None,
        metavar="FILE",
        help="reference .npz for the acceleration authority (default: the bundled one)",
    )
    p.add_argument(
        "--zmp-margin-m",
        dest="zmp_margin",
        default="0.01",
        metavar="M",
        help="ZMP margin of the foot's feasible set for the authority (default 0.01)",
    )
    p.add_argument(
        "--feasible",
        action="store_true",
        help="also the smallest T^d per joint that the certificate can guarantee inside the "
        "acceleration authority of the foot (a few seconds; the rules' is always reported)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_tune)


#: Argument names of the tuning and certificate functions -> the tune flag.
_TUNE_FLAGS = {
    "N": "--N", "r0": "--r0", "settling_time_s": "--settling-time", "td": "--settling-time",
    "eps": "--boundary-layer", "seed": "--seed", "samples": "--samples",
    **{name: f"--{name}" for name in ("beta", "eta", "epsilon", "rho")},
}  # fmt: skip


def _tune_number(option: str, text: str | None) -> float | None:
    """Parse a real number of a tune flag (None stays None), or raise ParameterError."""
    import math

    from twistwalk.errors import ParameterError

    if text is None:
        return None
    try:
        value = float(text)
    except ValueError:
        raise ParameterError(f"{option}={text!r} is not a real number") from None
    if not math.isfinite(value):
        raise ParameterError(f"{option}={text!r} is not a finite number")
    return value


def _tune_integer(option: str, text: str) -> int:
    """Parse an integer of a tune flag, or raise ParameterError."""
    from twistwalk.errors import ParameterError

    try:
        return int(text)
    except ValueError:
        raise ParameterError(f"{option}={text!r} is not an integer") from None


def _cmd_tune(args: argparse.Namespace) -> int:
    import json

    from twistwalk.control import certified_gains, certify, tune_twisting
    from twistwalk.errors import ParameterError

    number, integer = _tune_number, _tune_integer

    N = number("--N", args.N)
    r0 = number("--r0", args.r0)
    td = number("--settling-time", args.settling_time)
    eps = number("--boundary-layer", args.boundary_layer)
    seed = integer("--seed", args.seed)
    samples = integer("--samples", args.samples)
    rules = {}
    for name in ("beta", "eta", "epsilon", "rho"):
        value = number(f"--{name}", getattr(args, name))
        if value is not None:
            rules[name] = value
    mu1 = mu2 = None
    if args.gains is not None:
        if args.certified:
            raise ParameterError("--certified and --gains are mutually exclusive")
        parts = args.gains.split(",")
        if len(parts) != 2:
            raise ParameterError(f"--gains={args.gains!r} is not of the form MU1,MU2")
        mu1 = number("--gains MU1", parts[0].strip())
        mu2 = number("--gains MU2", parts[1].strip())
    cert_gains = None
    texts = {"N": args.N, "r0": args.r0, "settling_time_s": args.settling_time,
             "td": args.settling_time, "eps": args.boundary_layer, **vars(args)}
    try:
        if args.certified:
            cert_gains = certified_gains(N, r0, td)
            mu1, mu2 = cert_gains.mu1, cert_gains.mu2
        gains = tune_twisting(N, r0, td, mu1=mu1, mu2=mu2, **rules)
        cert = certify(gains, N, r0, td, eps=eps, seed=seed, samples=samples)
    except ParameterError as exc:
        if args.gains is not None and str(exc).startswith(("mu1=", "mu2=")):
            raise ParameterError(f"--gains {args.gains!r}: {exc}") from None
        raise ParameterError(_flag_message(exc, _TUNE_FLAGS, texts)) from None
    mode = "certified" if args.certified else ("given" if args.gains is not None else "rules")

    authority = _tune_authority(args, gains, N, r0)

    status = ExitCode.OK if _certified(cert) else ExitCode.FELL_OR_NOT_CERTIFIED
    if args.json:
        out = _tune_json(mode, gains, cert, cert_gains)
        out["authority"] = authority
        print(json.dumps(out, indent=None, sort_keys=False, allow_nan=False))
        return int(status)

    if cert_gains is not None:
        print(
            f"certified mode: smallest mu2 whose rigorous bound meets T^d -> "
            f"mu1 = {cert_gains.mu1:.6g}, mu2 = {cert_gains.mu2:.6g} "
            f"(bound {cert_gains.bound_s:.6g} s)"
        )
    text = gains.summary()
    if mode == "certified":  # tune_twisting sees them as given; they come from the certificate
        text = text.replace("(given;", "(certified;")
    print(text)
    print(cert.summary())
    print(_authority_text(authority))
    return int(status)


def _certified(cert: object) -> bool:
    """Whether the rigorous bound meets T^d (and the layer's, with --boundary-layer)."""
    d = cert.to_dict()
    return bool(d["bound_within_target"]) and d.get("layer_bound_within_target") is not False


def _tune_authority(args: argparse.Namespace, gains: object, N: float, r0: float) -> dict:
    """Return the foot's acceleration authority (push bound of the scenario) and the fit."""
    from twistwalk.model import load_biped
    from twistwalk.pipeline.scenario import ScenarioOptions, authority_report

    margin = _number("--zmp-margin-m", args.zmp_margin)
    options = ScenarioOptions(zmp_margin_m=margin, r0=r0)
    reference = _reference_arg(args.reference)
    tuning = {"mu1": gains.mu1, "mu2": gains.mu2, "N": N}
    return authority_report(load_biped(), reference, options, tuning, feasible=args.feasible)


def _authority_text(a: dict | None) -> str:
    """Readable lines of an :func:`~twistwalk.pipeline.authority_report` dict."""
    if not a:
        return "acceleration authority: not computed"
    auth = a["authority"]
    names = auth["joint_names"]

    def num(x: float | None) -> str:
        return "inf" if x is None else f"{x:.3g}"

    lines = [
        f"acceleration authority of the foot (rad/s^2, {auth['samples']} samples of the "
        f"reference; push bound included): mu1 + mu2 = {a['peak_rad_s2']:.4g}",
        "  " + "  ".join(
            f"{n} {num(b)} ({'fits' if ok else 'does NOT fit'})"
            for n, b, ok in zip(names, auth["per_joint_rad_s2"], a["fits_per_joint"], strict=True)
        ),
        f"  joint box (all joints at once) {num(auth['box_rad_s2'][0])}: the gains fit it on "
        f"{sum(a['fits_box'])} of {len(names)} joints",
    ]
    for method, d in (a.get("smallest_settling_time") or {}).items():
        lines.append(d["summary"])
        if d["paper_settling_time_s"] is None:
            lines.append(
                f"  {method}: no single T^d can be guaranteed inside the authority "
                f"(none for {', '.join(d['none_feasible_joints'])})"
            )
        else:
            lines.append(
                f"  {method}: the paper's single T^d (the largest) = "
                f"{d['paper_settling_time_s']:.4g} s"
            )
    return "\n".join(lines)


#: Top-level keys of ``tune --json``, in order, after "mode": the certificate's own
#: keys (and "boundary_layer", its "eps") come from ``Certificate.to_dict``, the others
#: are the tuning-rule fields of ``TwistingGains``.
_TUNE_KEYS = (
    "mu1",
    "mu2",
    "mu1_min",
    "mu2_min",
    "binding",
    "mu1_terms",
    "mu2_terms",
    "satisfies_rules",
    "violations",
    "N",
    "r0",
    "settling_time_s",
    "beta",
    "eta",
    "epsilon",
    "rho",
    "delta",
    "T_s_s",
    "R",
    "r1",
    "bound_s",
    "worst_case_s",
    "worst_case_policy",
    "boundary_layer",
    "layer_bound_s",
    "layer_worst_case_s",
    "verdict",
)
_SEARCH_KEYS = ("mu1_threshold", "monotone_checked", "unimodal_checked", "evaluations")


def _tune_json(mode: str, gains: object, cert: object, search: object | None) -> dict:
    """Return the ``tune --json`` object: what tune adds around ``cert.to_dict()``.

    The certificate's ``to_dict`` is the "certificate" entry and the source of the
    top-level keys it has; tune adds "mode", the tuning-rule fields of ``gains``
    and, with ``--certified``, the "certified_search" statistics.
    """
    from collections.abc import Mapping

    cert_dict = cert.to_dict()
    top = {**cert_dict, "boundary_layer": cert_dict["eps"]}
    out: dict[str, object] = {"mode": mode}
    for key in _TUNE_KEYS:
        value = top[key] if key in top else getattr(gains, key)
        if isinstance(value, tuple):
            value = list(value)
        elif isinstance(value, Mapping):
            value = dict(value)
        out[key] = value
    out["certificate"] = cert_dict
    if search is not None:
        out["certified_search"] = {key: getattr(search, key) for key in _SEARCH_KEYS}
    return out


#: The defaults of ``simulate``: the featured controller (one definition).
_DEFAULTS = FEATURED


def _add_simulate(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "simulate",
        epilog=EPILOG,
        help="the paper's walking scenario in closed loop",
        description=(
            "Tune the twisting gains for the hip push (eq. (13), rules (3)-(4)) and walk the "
            "bundled (or given) reference in the time-stepping simulator with the pre-feedback "
            "twisting controller (9) and a twisting law (--law). Each run is kept whole in "
            "its own directory DIR/<run>/ (summary.json, run.npz, figures; <run> says the law "
            "and the projection, e.g. implicit-contact-feasible); DIR/summary.json compares "
            "them and lists every file the command owns. By default the run is repeated with "
            "the other setting of the contact-feasible projection (with it / without it) and "
            "both are shown side by side ('twistwalk view DIR' plays them). After a detected "
            "fall the simulation goes on for 0.5 s so that the fall can be seen (marked "
            "post_fall in run.npz, not in any metric). DIR and every file are checked before "
            "any work; a DIR holding an earlier run is refused unless --overwrite."
        ),
    )
    _add_simulate_scenario(p)
    _add_simulate_controller(p)
    _add_simulate_engine(p)
    _add_simulate_parasitic(p)
    _add_simulate_outputs(p)
    p.set_defaults(func=_cmd_simulate)


def _add_simulate_engine(p: argparse.ArgumentParser) -> None:
    """Add the engine flags of ``simulate`` (the own simulator or MuJoCo, its contacts)."""
    g = p.add_argument_group("engine")
    g.add_argument("--engine", choices=("twistwalk", "mujoco"), default="twistwalk",
                   help="simulation engine: twistwalk (the own time-stepping simulator, rigid "
                   "contacts) or mujoco (soft contacts; pip install 'twistwalk[mujoco]') "
                   "(default twistwalk)")
    g.add_argument("--mj-timeconst-s", dest="mj_timeconst", default="0.02", metavar="S",
                   help="MuJoCo contact time constant of solref (s, >= 2 --dt; default 0.02)")
    g.add_argument("--mj-dampratio", dest="mj_dampratio", default="1", metavar="ZETA",
                   help="MuJoCo contact damping ratio of solref (default 1)")
    g.add_argument("--mj-sphere-radius-m", dest="mj_radius", default="0.005", metavar="M",
                   help="radius of MuJoCo's contact sphere at each foot corner (m, default 0.005)")
    g.add_argument("--mj-start-depth-m", dest="mj_depth", default="1e-4", metavar="M",
                   help="the robot starts this much into MuJoCo's soft floor, so that the stance "
                   "corners carry load from the first step (m, default 1e-4)")
    g.add_argument("--mj-solver", dest="mj_solver", choices=("Newton", "CG", "PGS"),
                   default="Newton", help="MuJoCo's constraint solver (default Newton)")
    g.add_argument("--mj-cone", dest="mj_cone", choices=("pyramidal", "elliptic"),
                   default="pyramidal", help="MuJoCo's friction cone (default pyramidal)")
    g.add_argument("--mj-integrator", dest="mj_integrator",
                   choices=("Euler", "implicitfast", "implicit", "RK4"), default="Euler",
                   help="MuJoCo's integrator (default Euler, semi-implicit as the own engine's)")


def _add_simulate_parasitic(p: argparse.ArgumentParser) -> None:
    """Add the parasitic-dynamics flags of ``simulate`` (twistwalk.sim.parasitic)."""
    g = p.add_argument_group("parasitic dynamics (between the engine and the controller)")
    g.add_argument("--delay-s", dest="delay", default="0", metavar="S",
                   help="measurement delay: the controller gets the state and contact flags of "
                   "S earlier (a multiple of --dt; default 0)")
    g.add_argument("--actuator-lag-s", dest="actuator_lag", default="0", metavar="S",
                   help="time constant of a first-order lag from commanded to applied torque "
                   "(default 0: none)")
    g.add_argument("--rate-noise-rad-s", dest="rate_noise", default="0", metavar="RAD_S",
                   help="std of white Gaussian noise on the measured rates of torso pitch and "
                   "joints (default 0)")
    g.add_argument("--angle-noise-rad", dest="angle_noise", default="0", metavar="RAD",
                   help="std of white Gaussian noise on the measured torso pitch and joint "
                   "angles, before quantisation (default 0)")
    g.add_argument("--quantisation-rad", dest="quantisation", default="0", metavar="RAD",
                   help="encoder step: measured angles rounded to multiples of RAD "
                   "(e.g. 0.001534 = 12 bit; default 0: none)")
    g.add_argument("--parasitic-seed", dest="parasitic_seed", default="0", metavar="N",
                   help="seed of the sensor noise (default 0)")


def _add_simulate_scenario(p: argparse.ArgumentParser) -> None:
    """Add the scenario flags of ``simulate`` (reference, steps, push, T^d, r0)."""
    p.add_argument("--reference", default=None, metavar="FILE",
                   help="reference .npz (default: the bundled one)")
    p.add_argument("--speed", type=float, default=None, metavar="V",
                   help="walk the verified gait of the --atlas nearest to V m/s (no interpolation;"
                   " twistwalk.atlas.select); not with --reference")
    p.add_argument("--atlas", default="atlas", metavar="DIR",
                   help="atlas directory of --speed (default atlas)")
    p.add_argument("--steps", default="8", help="number of steps (impacts) to walk (default 8)")
    push = p.add_mutually_exclusive_group()
    push.add_argument("--push-force-N", dest="push_force", default="50,2.5", metavar="FX,FZ",
                      help="hip push (x, z) in N (default 50,2.5); also sets N of eq. (13)")
    push.add_argument("--no-push", action="store_true",
                      help="no push (N is still computed for --push-force-N's default)")
    p.add_argument("--push-start-s", dest="push_start", default="1.08", metavar="T",
                   help="push start (s, default 1.08)")
    p.add_argument("--push-duration-s", dest="push_duration", default="0.07", metavar="T",
                   help="push duration (s, default 0.07)")
    p.add_argument("--settling-time", dest="settling_time", default="0.5", metavar="T",
                   help="prescribed settling time T^d (s, default 0.5)")
    p.add_argument("--r0", default=None,
                   help="bound on the post-impact error |(e1, e2)| (default 0.1)")


def _add_simulate_controller(p: argparse.ArgumentParser) -> None:
    """Add the controller and measurement flags of ``simulate``."""
    gains = p.add_mutually_exclusive_group()
    gains.add_argument("--gains", default=None, metavar="MU1,MU2",
                       help="use these gains (checked against the rules)")
    gains.add_argument("--certified", action="store_true",
                       help="gains whose rigorous settling bound meets T^d")
    p.add_argument("--law", choices=("boundary-layer", "sign", "implicit"),
                   default=_DEFAULTS["law"],
                   help="twisting law: boundary-layer (the paper's (10), eps = --boundary-layer), "
                   "sign (explicit (2)) or implicit (backward Euler, h = --dt) "
                   f"(default {_DEFAULTS['law']})")
    p.add_argument("--law-time-constant-s", dest="law_time_constant", default=None, metavar="S",
                   help="the implicit law's step lambda: the backward-Euler law solved at lambda "
                   "instead of --dt, which bounds its gain near the origin (1/lambda^2) so that it "
                   "does not chatter against a compliant foot; 'none': at --dt "
                   f"(default {_DEFAULTS['law_time_constant_s']} with the implicit law)")
    p.add_argument("--landing-pitch-max-rad", dest="landing_pitch", default=None, metavar="RAD",
                   help="a swing-foot touch is the landing only when the foot is within RAD of "
                   "flat (a toe-first touch is a scuff) "
                   f"(default {_DEFAULTS['landing_pitch_max_rad']})")
    p.add_argument("--boundary-layer", dest="boundary_layer",
                   default=str(_DEFAULTS["boundary_layer"]), metavar="EPS",
                   help="boundary layer eps_i of every joint "
                   f"(default {_DEFAULTS['boundary_layer']})")
    p.add_argument("--dt", default=None, metavar="S",
                   help="simulator time step (default 2e-4 s: the first-order "
                   "stepper's v is the mean velocity over the step, so e2 carries a floor "
                   "(h/2)|dx2^d/dt|, which is below --tol-v 1e-2 rad/s on every joint only for "
                   "h < 2.47e-4 s; at 2e-4 every joint settles in (e1, e2) after every impact)")
    feas = p.add_mutually_exclusive_group()
    feas.add_argument("--contact-feasible", dest="contact_feasible", action="store_true",
                      default=_DEFAULTS["contact_feasible"],
                      help="project the commanded acceleration onto what the stance foot can "
                      "carry (QP at every control step)"
                      + (" (default)" if _DEFAULTS["contact_feasible"] else ""))
    feas.add_argument("--no-contact-feasible", dest="contact_feasible", action="store_false",
                      help="do not project (the paper's controller)")
    auth = p.add_mutually_exclusive_group()
    auth.add_argument("--authority-gains", dest="authority_gains", action="store_true",
                      default=_DEFAULTS["authority_gains"],
                      help="on the stance ankle, if the foot's acceleration authority b < "
                      "mu2 - mu1, keep mu1 + mu2 and set mu2 - mu1 = b/2 (the projection clips "
                      "u to about +-b, which makes the law an undamped relay; outside the tuning "
                      "rules: measured, not certified; adapting the knee and hip too settles "
                      "worse, docs/walking-laws.md)"
                      + (" (default)" if _DEFAULTS["authority_gains"] else ""))
    auth.add_argument("--no-authority-gains", dest="authority_gains", action="store_false",
                      help="the tuned gains on every joint")
    bal = p.add_mutually_exclusive_group()
    bal.add_argument("--dcm-barrier", dest="dcm_barrier", action="store_true", default=None,
                     help="add the balance barrier to the projection: keep the capture point "
                     "x_c + xdot_c/omega within --dcm-band-m of the reference's, so that the "
                     "joints remove their errors no faster than the stance foot can balance "
                     "(needs the projection)"
                     + (" (default with the projection)" if _DEFAULTS["dcm_barrier"] else ""))
    bal.add_argument("--no-dcm-barrier", dest="dcm_barrier", action="store_false",
                     help="the projection's contact and torque rows only")
    p.add_argument("--dcm-band-m", dest="dcm_band", default=None, metavar="M",
                   help="band beta of the balance barrier (m, default 0.02)")
    p.add_argument("--dcm-rate", dest="dcm_rate", default=None, metavar="PER_S",
                   help="rate k of the balance barrier (1/s, default 30)")
    p.add_argument("--zmp-margin-m", dest="zmp_margin", default="0.01", metavar="M",
                   help="ZMP margin of the contact-feasible projection (m, default 0.01)")
    p.add_argument("--initial-error", dest="initial_error", default="0", metavar="RAD",
                   help="start with max_i |e1_i(0)| = RAD, e2(0) = 0 (directions: "
                   "twistwalk.pipeline.initial_error_direction; default 0)")
    p.add_argument("--tol-q", dest="tol_q", default="1e-3", metavar="RAD",
                   help="tolerance of |e1| for the tolerance settling (default 1e-3)")
    p.add_argument("--tol-v", dest="tol_v", default="1e-2", metavar="RAD_S",
                   help="tolerance of |e2| for the tolerance settling (default 1e-2)")
    p.add_argument("--feasible", action="store_true",
                   help="also report the smallest T^d per joint that the certificate can "
                   "guarantee inside the foot's acceleration authority (a few seconds; the "
                   "rules' is always reported)")
    p.add_argument("--no-compare", action="store_true",
                   help="do not run the same controller with/without the projection side by side")


def _add_simulate_outputs(p: argparse.ArgumentParser) -> None:
    """Add the output flags of ``simulate``."""
    p.add_argument("--no-figures", action="store_true", help="write no figures")
    p.add_argument("--out", default="runs/simulate", metavar="DIR",
                   help="output directory (default runs/simulate)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace an earlier run in DIR: removes the files its DIR/summary.json "
                   "lists (and only those) first")
    p.add_argument("--max-memory-gb", dest="max_memory_gb", default="2", metavar="GB",
                   help="refuse runs whose recorded arrays are estimated above GB (default 2)")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")


def _number(option: str, text: str, count: int = 1) -> float | tuple[float, ...]:
    """Parse ``count`` comma-separated numbers of a CLI option, or raise ParameterError."""
    from twistwalk.errors import ParameterError

    parts = [s.strip() for s in str(text).split(",")]
    try:
        values = tuple(float(s) for s in parts)
    except ValueError:
        values = ()
    if len(values) != count or not all(v == v and abs(v) != float("inf") for v in values):
        want = "a number" if count == 1 else f"{count} comma-separated numbers"
        raise ParameterError(f"{option} {text!r} is not {want}")
    return values[0] if count == 1 else values


#: ScenarioOptions field -> the simulate flag that sets it (for the one-line errors).
_SIMULATE_FLAGS = {
    "steps": "--steps", "push_force_N": "--push-force-N", "push_start_s": "--push-start-s",
    "push_duration_s": "--push-duration-s", "settling_time_s": "--settling-time", "r0": "--r0",
    "gains": "--gains", "boundary_layer": "--boundary-layer", "dt_s": "--dt",
    "zmp_margin_m": "--zmp-margin-m", "initial_error_rad": "--initial-error",
    "tol_q_rad": "--tol-q", "tol_v_rad_s": "--tol-v", "dcm_band_m": "--dcm-band-m",
    "dcm_rate_1_s": "--dcm-rate", "mj_timeconst_s": "--mj-timeconst-s",
    "law_time_constant_s": "--law-time-constant-s",
    "landing_pitch_max_rad": "--landing-pitch-max-rad",
    "mj_dampratio": "--mj-dampratio", "mj_sphere_radius_m": "--mj-sphere-radius-m",
    "mj_start_depth_m": "--mj-start-depth-m",
    "delay_s": "--delay-s", "actuator_lag_s": "--actuator-lag-s",
    "rate_noise_rad_s": "--rate-noise-rad-s", "angle_noise_rad": "--angle-noise-rad",
    "quantisation_rad": "--quantisation-rad", "parasitic_seed": "--parasitic-seed",
}  # fmt: skip


def _flag_message(exc: Exception, flags: dict[str, str], texts: dict[str, str]) -> str:
    """``exc``'s message with a leading ``name=value`` replaced by ``--flag 'text'``."""
    import re

    msg = str(exc)
    m = re.match(r"(\w+)=", msg)
    if m and m.group(1) in flags:
        name = m.group(1)
        value_end = msg.find(" ", m.end())
        rest = msg[value_end:] if value_end > 0 else ""
        rest = re.sub(rf"\b{name}\b", flags[name], rest)
        rest = re.sub(r" violates 0 < \S+ < inf", " must be a number > 0", rest)
        return f"{flags[name]} {texts.get(name, msg[m.end():value_end])!r}{rest}"
    return msg


def _law_timing(args: argparse.Namespace) -> dict[str, object]:
    """Return the implicit law's step and the landing pitch (featured defaults; 'none': h)."""
    text = args.law_time_constant
    if text is None:
        lam = _DEFAULTS["law_time_constant_s"] if args.law == "implicit" else None
    elif str(text).strip().lower() == "none":
        lam = None
    else:
        lam = _number("--law-time-constant-s", text)
    pitch = (_DEFAULTS["landing_pitch_max_rad"] if args.landing_pitch is None
             else _number("--landing-pitch-max-rad", args.landing_pitch))  # fmt: skip
    return {"law_time_constant_s": lam, "landing_pitch_max_rad": pitch}


def _barrier_wanted(args: argparse.Namespace) -> bool:
    """Whether the runs that project get the balance barrier (the flag, else the featured)."""
    return bool(_DEFAULTS["dcm_barrier"] if args.dcm_barrier is None else args.dcm_barrier)


def _simulate_options(args: argparse.Namespace) -> object:
    """ScenarioOptions of ``simulate`` (every check, flags named); nothing printed yet."""
    from twistwalk.errors import ParameterError
    from twistwalk.pipeline import DEFAULT_R0, ScenarioOptions

    steps = _number("--steps", args.steps)
    if steps != int(steps) or steps < 1:
        raise ParameterError(f"--steps {args.steps!r} must be a whole number >= 1")
    texts = {
        "push_force_N": args.push_force, "push_start_s": args.push_start,
        "push_duration_s": args.push_duration, "settling_time_s": args.settling_time,
        "r0": args.r0, "gains": args.gains, "boundary_layer": args.boundary_layer,
        "dt_s": args.dt, "zmp_margin_m": args.zmp_margin, "initial_error_rad": args.initial_error,
        "tol_q_rad": args.tol_q, "tol_v_rad_s": args.tol_v, "dcm_band_m": args.dcm_band,
        "dcm_rate_1_s": args.dcm_rate, "mj_timeconst_s": args.mj_timeconst,
        "law_time_constant_s": args.law_time_constant, "landing_pitch_max_rad": args.landing_pitch,
        "mj_dampratio": args.mj_dampratio, "mj_sphere_radius_m": args.mj_radius,
        "mj_start_depth_m": args.mj_depth,
        "delay_s": args.delay, "actuator_lag_s": args.actuator_lag,
        "rate_noise_rad_s": args.rate_noise, "angle_noise_rad": args.angle_noise,
        "quantisation_rad": args.quantisation, "parasitic_seed": args.parasitic_seed,
    }  # fmt: skip
    seed = _number("--parasitic-seed", args.parasitic_seed)
    if seed != int(seed) or seed < 0:
        raise ParameterError(
            f"--parasitic-seed {args.parasitic_seed!r} must be a whole number >= 0"
        )
    if args.dcm_barrier and not args.contact_feasible:
        raise ParameterError(
            "--dcm-barrier needs the contact-feasible projection (its rows are added to it); "
            "leave out --no-contact-feasible, or --dcm-barrier"
        )
    dcm = {"dcm_barrier": _barrier_wanted(args) and args.contact_feasible}
    if args.dcm_band is not None:
        dcm["dcm_band_m"] = _number("--dcm-band-m", args.dcm_band)
    if args.dcm_rate is not None:
        dcm["dcm_rate_1_s"] = _number("--dcm-rate", args.dcm_rate)
    controller = _law_timing(args)
    try:
        return ScenarioOptions(
            steps=int(steps),
            push=not args.no_push,
            push_force_N=_number("--push-force-N", args.push_force, 2),
            push_start_s=_number("--push-start-s", args.push_start),
            push_duration_s=_number("--push-duration-s", args.push_duration),
            settling_time_s=_number("--settling-time", args.settling_time),
            r0=DEFAULT_R0 if args.r0 is None else _number("--r0", args.r0),
            gains=None if args.gains is None else _number("--gains", args.gains, 2),
            certified=args.certified,
            boundary_layer=_number("--boundary-layer", args.boundary_layer),
            dt_s=float(_DEFAULTS["dt_s"]) if args.dt is None else _number("--dt", args.dt),
            law=args.law,
            contact_feasible=args.contact_feasible,
            authority_gains=args.authority_gains,
            zmp_margin_m=_number("--zmp-margin-m", args.zmp_margin),
            initial_error_rad=_number("--initial-error", args.initial_error),
            tol_q_rad=_number("--tol-q", args.tol_q),
            tol_v_rad_s=_number("--tol-v", args.tol_v),
            **controller,
            engine=args.engine,
            mj_timeconst_s=_number("--mj-timeconst-s", args.mj_timeconst),
            mj_dampratio=_number("--mj-dampratio", args.mj_dampratio),
            mj_sphere_radius_m=_number("--mj-sphere-radius-m", args.mj_radius),
            mj_start_depth_m=_number("--mj-start-depth-m", args.mj_depth),
            mj_solver=args.mj_solver,
            mj_cone=args.mj_cone,
            mj_integrator=args.mj_integrator,
            delay_s=_number("--delay-s", args.delay),
            actuator_lag_s=_number("--actuator-lag-s", args.actuator_lag),
            rate_noise_rad_s=_number("--rate-noise-rad-s", args.rate_noise),
            angle_noise_rad=_number("--angle-noise-rad", args.angle_noise),
            quantisation_rad=_number("--quantisation-rad", args.quantisation),
            parasitic_seed=int(seed),
            **dcm,
        )
    except ParameterError as exc:
        if str(exc).startswith("--"):
            raise
        raise ParameterError(_flag_message(exc, _SIMULATE_FLAGS, texts)) from None


def _reference_arg(path: str | None) -> object:
    """Load the reference of ``--reference`` (the bundled one if None); errors name the flag."""
    from twistwalk.errors import ReferenceFileError
    from twistwalk.gaitopt.reference import Reference, load_default_reference

    if path is None:
        return load_default_reference()
    try:
        return Reference.load(path)
    except ReferenceFileError as exc:
        raise ReferenceFileError(
            f"--reference: {exc}; give a file written by 'twistwalk optimize --out FILE', "
            "or leave --reference out for the bundled one"
        ) from None


def _run_name(options: object) -> str:
    """Directory name of a run: its law and whether it projects (implicit-contact-feasible)."""
    return f"{options.law}-{'contact-feasible' if options.contact_feasible else 'unprojected'}"


def _check_simulate_work(args: argparse.Namespace, options: object, reference: object,
                         names: list[str]) -> None:
    """Output directory and memory, before any work (raise with the fix)."""
    from twistwalk.errors import ParameterError
    from twistwalk.pipeline.outputs import (
        BYTES_PER_SAMPLE,
        check_output_dir,
        estimate_memory_bytes,
        planned_files,
    )

    check_output_dir(args.out, planned_files(names, not args.no_figures), args.overwrite)
    limit_gb = _number("--max-memory-gb", args.max_memory_gb)
    if not limit_gb > 0:
        raise ParameterError(f"--max-memory-gb {args.max_memory_gb!r} must be a number > 0")
    samples = round((options.steps + 1) * reference.step_time_s / options.dt_s)
    need = estimate_memory_bytes(samples, len(names))
    if need > limit_gb * 1e9:
        raise ParameterError(
            f"--steps {options.steps} with --dt {options.dt_s:g} needs about {need / 1e9:.1f} GB "
            f"of memory ({samples} samples x {len(names)} run(s) x {BYTES_PER_SAMPLE} bytes), "
            f"above --max-memory-gb {limit_gb:g}; lower --steps, or raise --max-memory-gb"
        )


def _rules_warning(tuning: dict) -> str | None:
    """One line when given gains break the tuning rules (None otherwise)."""
    rules = tuning["rules"]
    if tuning["source"] != "given" or rules["satisfies_rules"]:
        return None
    return (f"twistwalk: warning: --gains {tuning['mu1']:g},{tuning['mu2']:g} break the tuning "
            f"rules (3)-(4): {'; '.join(rules['violations'])}; the settling time T^d is not "
            "promised")


def _cmd_simulate(args: argparse.Namespace) -> int:
    from twistwalk.model import load_biped
    from twistwalk.pipeline import run_scenario, tune_for_scenario, with_options

    options = _simulate_options(args)
    biped = load_biped()
    if args.speed is not None:
        from twistwalk.atlas.select import resolve_for_cli

        args.reference = resolve_for_cli(args.atlas, args.speed, args.reference, biped)
    reference = _reference_arg(args.reference)
    runs = [options]
    if not args.no_compare:
        other_cf = not options.contact_feasible  # the barrier is rows of the projection
        runs.append(with_options(options, contact_feasible=other_cf,
                                 dcm_barrier=other_cf and _barrier_wanted(args)))  # fmt: skip
    names = [_run_name(o) for o in runs]
    _check_simulate_work(args, options, reference, names)
    log = sys.stderr
    tuning = tune_for_scenario(biped, reference, options)
    warning = _rules_warning(tuning)
    if warning:
        print(warning, file=log)
    print(f"twistwalk simulate: {options.steps} steps, push "
          f"{'off' if not options.push else options.push_force_N}, T^d = "
          f"{options.settling_time_s} s; runs: {', '.join(names)}", file=log)
    results = {}
    for name, opts in zip(names, runs, strict=True):
        print(f"  run {name}", file=log, flush=True)
        res = run_scenario(biped, reference, opts, progress=log, tuning=tuning,
                           feasible_settling=args.feasible and not results)
        ev = res.summary["events"]
        if ev["infeasible_count"] or ev["solver_failed_count"]:
            print(f"  warning: the contact-feasible QP was INFEASIBLE in {ev['infeasible_count']} "
                  f"calls (least-violation acceleration applied) and failed in "
                  f"{ev['solver_failed_count']}", file=log)
        results[name] = res
    return _simulate_report(args, results)


def _simulate_report(args: argparse.Namespace, results: dict) -> int:
    """Write the runs and the top-level summary, print the table; the exit code."""
    import json

    from twistwalk.pipeline import comparison_entry
    from twistwalk.pipeline.outputs import planned_files, remove_owned, write_runs

    names = list(results)
    first = results[names[0]]
    comparison = None
    if len(names) > 1:
        comparison = {
            key: {**comparison_entry(r), "name": name, "contact_feasible":
                  r.options.contact_feasible, "law": r.options.law, "events": r.summary["events"]}
            for key, (name, r) in zip(("this_run", "other_run"), results.items(), strict=True)
        }  # fmt: skip
    if args.overwrite:
        remove_owned(args.out, planned_files(names, not args.no_figures))
    top = {"command": "twistwalk simulate", "runs_order": names, "comparison": comparison,
           "exit_code": int(ExitCode.FELL_OR_NOT_CERTIFIED if first.fell else ExitCode.OK)}
    paths = write_runs(results, args.out, top, figures=not args.no_figures)
    if args.json:  # the first run's summary, with the top-level keys (runs, files) over it
        top_written = json.loads(paths["summary.json"].read_text())
        first_written = json.loads(paths[f"{names[0]}/summary.json"].read_text())
        print(json.dumps({**first_written, **top_written}, allow_nan=False))
    else:
        print(f"run {names[0]}:")
        print(_simulate_table(first.summary, comparison, first.authority))
        if args.feasible:
            print(_authority_text(first.authority))
        print(f"wrote {len(paths)} files to {args.out}: summary.json and "
              + ", ".join(f"{n}/" for n in names) + f"; 'twistwalk view {args.out}' plays them")
    return top["exit_code"]


def _simulate_table(s: dict, comparison: dict | None, authority: dict | None = None) -> str:
    """Readable report of a simulate summary (:func:`twistwalk.pipeline.format_summary_table`)."""
    from twistwalk.pipeline import format_summary_table

    return format_summary_table(s, comparison, authority)


# --------------------------------------------------------------------------- view
def _add_view(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "view",
        epilog=EPILOG,
        help="3D view of runs or a reference in Meshcat",
        description=(
            "Play a run (or a reference gait, one step repeated with alternating legs) in "
            "Meshcat: the robot, the ground, the footprints of each step, the hip push as "
            "a labelled arrow, and the time, step, push and fall of the run written over the "
            "scene. DIR is a run directory (holding run.npz) or a directory whose "
            "subdirectories are runs: these are shown side by side, each labelled, or only "
            "the one named by --run. Starts a Meshcat server on 127.0.0.1 (or --host), "
            "prints its URL and serves until Ctrl-C (the next free port is taken if the "
            "default one is in use); with --html, writes a self-contained HTML file of the "
            "animated scene instead and exits."
        ),
    )
    p.add_argument(
        "run_dir",
        nargs="?",
        default=None,
        metavar="DIR",
        help="directory written by 'twistwalk simulate --out': a run (holds run.npz) or "
        "runs in subdirectories",
    )
    p.add_argument(
        "--run",
        default=None,
        metavar="NAME",
        help="show only the run in the subdirectory NAME of DIR (default: every run)",
    )
    p.add_argument(
        "--reference",
        default=None,
        metavar="FILE",
        help="reference gait file (from 'twistwalk optimize') instead of a run",
    )
    p.add_argument(
        "--steps",
        type=int,
        default=8,
        metavar="N",
        help="steps shown with --reference (default 8)",
    )
    p.add_argument(
        "--html",
        default=None,
        metavar="OUT.html",
        help="write a self-contained static HTML of the animated scene and exit",
    )
    p.add_argument(
        "--speed",
        type=float,
        default=1.0,
        help="playback speed: motion seconds per display second (default 1.0)",
    )
    p.add_argument(
        "--fps",
        type=float,
        default=30.0,
        help="display frames per second of the animation (default 30)",
    )
    p.add_argument(
        "--host",
        default="127.0.0.1",
        help="address the viewer's web server listens on (default 127.0.0.1: this machine "
        "only; 0.0.0.0 for every interface)",
    )
    p.add_argument(
        "--no-open",
        dest="no_open",
        action="store_true",
        help="do not open the viewer in a web browser",
    )
    p.set_defaults(func=_cmd_view)


def _view_subject(args: argparse.Namespace, biped: object) -> tuple[object, str, list[str]]:
    """Return what ``view`` shows: (motion or runs, description, fall lines)."""
    from twistwalk.errors import ParameterError
    from twistwalk.viz import fall_banner, load_reference_walk, load_shown_run, select_runs

    if args.reference is not None:
        if args.run is not None:
            raise ParameterError("--run NAME selects a run of DIR; it does not go with --reference")
        motion = load_reference_walk(args.reference, args.steps, biped)
        return motion, f"reference {args.reference} ({args.steps} steps)", []
    found = select_runs(args.run_dir, args.run)
    runs = [load_shown_run(path, name, biped) for name, path in found]
    falls = [f"{r.name}: {fall_banner(r.fall_time_s, r.fall_reason)}" for r in runs if r.fell]
    if len(runs) == 1:
        return runs[0], f"run {found[0][1]}", falls
    names = ", ".join(r.name for r in runs)
    return runs, f"{len(runs)} runs of {args.run_dir} side by side ({names})", falls


def _cmd_view(args: argparse.Namespace) -> int:
    import signal
    import threading
    import time
    import webbrowser

    from twistwalk.errors import ParameterError
    from twistwalk.model import load_biped
    from twistwalk.viz import MeshcatView, ViewerServerError, export_html

    if (args.run_dir is None) == (args.reference is None):
        raise ParameterError("'twistwalk view' needs exactly one of DIR or --reference FILE")
    if args.steps < 1:
        raise ParameterError(f"--steps {args.steps} must be >= 1")
    for name in ("speed", "fps"):
        if not getattr(args, name) > 0:
            raise ParameterError(f"--{name} {getattr(args, name)} must be > 0")
    biped = load_biped()
    subject, what, falls = _view_subject(args, biped)
    if args.html is not None:
        res = export_html(subject, args.html, biped, fps=args.fps, speed=args.speed)
        print(
            f"wrote {res.path}: {what}, {res.scene.n_frames} frames at {args.fps:g} fps, "
            f"{res.size_bytes / 1e6:.2f} MB in {res.seconds:.1f} s",
            flush=True,
        )
        for line in falls:
            print(line, flush=True)
        return 0

    with MeshcatView(host=args.host) as view:
        for port in view.server.skipped_web_ports:
            print(f"port {port} is in use; trying the next one", flush=True)
        scene = view.show(subject, biped, fps=args.fps, speed=args.speed)
        print(
            f"{what}: {scene.n_frames} frames, {scene.animation_duration_s:.2f} s at "
            f"speed {args.speed:g}",
            flush=True,
        )
        for line in falls:
            print(line, flush=True)
        print(f"Meshcat viewer: {view.url}", flush=True)
        if not args.no_open:
            webbrowser.open(view.url, new=2)
        def _interrupt(signum: int, frame: object) -> None:
            raise KeyboardInterrupt

        main_thread = threading.current_thread() is threading.main_thread()
        previous = signal.signal(signal.SIGTERM, _interrupt) if main_thread else None
        try:
            # said inside the try: a Ctrl-C right after the line is caught like any other
            print("serving; press Ctrl-C to stop", flush=True)
            while view.server.alive():
                time.sleep(0.2)
            raise ViewerServerError(
                f"the meshcat server exited unexpectedly (code {view.server.process.poll()})"
            )
        except KeyboardInterrupt:
            print("stopped", flush=True)
        finally:
            if main_thread:
                signal.signal(signal.SIGTERM, previous)
    return 0


# --------------------------------------------------------------------------- campaign
def _add_campaign(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "campaign",
        help="robustness campaign: many walks on Dask, stored, resumable, reported",
        description=(
            "Run every scenario of SPEC (a TOML file or a preset: smoke, push-map, initial-error, "
            "model-uncertainty, friction, transfer, parasitic, push-map-mujoco) with every "
            "controller it names, in the engine it names (axis engine), on a Dask "
            "LocalCluster (one worker process per core) or an "
            "existing scheduler. Each finished run is committed to DIR/results.sqlite before it "
            "is counted; the same command resumes an interrupted campaign. Writes "
            "DIR/results.csv, DIR/report.md, DIR/report.json and the figures. "
            "'twistwalk campaign --report DIR' redraws the report from the store."
        ),
    )
    p.add_argument("spec", nargs="?", default=None, metavar="SPEC",
                   help="TOML spec file or preset name")
    p.add_argument("--out", default=None, metavar="DIR",
                   help="campaign directory (default runs/<spec name>)")
    p.add_argument("--workers", default=None, metavar="N",
                   help="worker processes of the LocalCluster (default: the number of cores)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="use an existing Dask scheduler (tcp://HOST:PORT) instead")
    p.add_argument("--new", action="store_true",
                   help="DIR holds another spec: keep it as results.sqlite.<hash>, start anew")
    p.add_argument("--report", default=None, metavar="DIR",
                   help="only redraw the report of the campaign stored in DIR")
    p.add_argument("--no-figures", action="store_true", help="report without figures")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.set_defaults(func=_cmd_campaign)


def _cmd_campaign(args: argparse.Namespace) -> int:
    import json
    import signal
    import threading
    from pathlib import Path

    from twistwalk.campaign import CampaignError, CampaignInterrupted, load_spec, run_campaign
    from twistwalk.campaign.report import write_report
    from twistwalk.errors import ParameterError

    if (args.spec is None) == (args.report is None):
        raise ParameterError("'twistwalk campaign' needs exactly one of SPEC or --report DIR")
    if args.report is not None:
        paths = write_report(args.report, figures=not args.no_figures)
        print(json.dumps({k: str(v) for k, v in paths.items()}) if args.json
              else f"wrote {', '.join(sorted(paths))} to {args.report}")
        return 0
    workers = None
    if args.workers is not None:
        if not args.workers.isdigit() or int(args.workers) < 1:
            raise ParameterError(f"--workers {args.workers!r} must be a whole number >= 1")
        workers = int(args.workers)
    spec = load_spec(args.spec)
    out = Path(args.out) if args.out is not None else Path("runs") / spec.name
    main_module = sys.modules["__main__"]
    if getattr(main_module, "__spec__", None) is None and hasattr(main_module, "__file__"):
        # The worker processes are spawned: each re-imports the main module. A console
        # script without an ``if __name__ == "__main__"`` guard would start the campaign
        # again in every worker; have them import this (guarded) module instead.
        import importlib.util

        main_module.__spec__ = importlib.util.find_spec("twistwalk.cli")

    def _terminate(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _terminate) if main_thread else None
    try:
        summary = run_campaign(spec, out, workers=workers, scheduler=args.scheduler,
                               new=args.new, stream=None if args.quiet else sys.stderr)
    except CampaignInterrupted as exc:
        print(f"twistwalk: {exc}", file=sys.stderr)
        return 130
    finally:
        if main_thread:
            signal.signal(signal.SIGTERM, previous)
    paths = write_report(out, figures=not args.no_figures)
    d = summary.to_dict()
    d["files"] = sorted(paths)
    if args.json:
        print(json.dumps(d, allow_nan=False))
    else:
        print(f"campaign {spec.name} ({spec.spec_hash}): {summary.stored} of {summary.total} runs "
              f"stored ({summary.new_rows} new, {summary.skipped} resumed, {summary.errors} "
              f"error rows), {summary.workers} workers, {summary.wall_time_s:.1f} s"
              + ("" if summary.runs_per_s is None else f" ({summary.runs_per_s:.2f} runs/s)")
              + "; wrote "
              f"{', '.join(sorted(paths))} to {out}")
    if summary.unfinished:
        rid, why = summary.unfinished[0]
        raise CampaignError(f"{len(summary.unfinished)} runs did not finish (first: {rid}: "
                            f"{why}); their rows are not stored: run the same command to resume")
    return 0


# --------------------------------------------------------------------------- atlas
def _add_atlas(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "atlas",
        help="optimal gaits on a grid of speed x step time (or step length)",
        description=(
            "Solve the gait problem on a grid of speeds x step times (or step lengths) by "
            "continuation (each cell warm-started from a solved neighbour, the plain guess "
            "when that fails), verify every gait against Pinocchio and write one reference "
            "file per cell, the index DIR/atlas.json and figures. Resumable: a finished cell "
            "is not solved again. --walk DIR walks every verified gait of an atlas instead."
        ),
    )
    p.add_argument("--speeds", default=None, metavar="A:B:N|V,V,...",
                   help="speeds in m/s, START:STOP:COUNT or a list (default 0.3:0.7:5)")
    axis = p.add_mutually_exclusive_group()
    axis.add_argument("--step-times", dest="step_times", default=None, metavar="A:B:N|T,T,...",
                      help="step times in s (default 0.45:0.61:3)")
    axis.add_argument("--step-lengths", dest="step_lengths", default=None,
                      metavar="A:B:N|L,L,...", help="step lengths in m instead of step times")
    p.add_argument("--intervals", type=int, default=None,
                   help="collocation intervals of every gait (default 20)")
    p.add_argument("--out", default="atlas", metavar="DIR", help="atlas directory (atlas)")
    p.add_argument("--new", action="store_true",
                   help="delete an atlas of another grid or options in DIR and start again")
    p.add_argument("--compare-cold", dest="compare_cold", type=int, default=3, metavar="K",
                   help="also solve K warm-started cells cold, for the comparison (default 3)")
    p.add_argument("--primal-warm-start", dest="primal", action="store_true",
                   help="warm-start from the neighbour's motion only, not its IPOPT multipliers")
    p.add_argument("--no-figures", action="store_true", help="write no figures")
    p.add_argument("--walk", default=None, metavar="DIR",
                   help="walk every verified gait of the atlas in DIR 8 steps with the push "
                   "(default controller) and write DIR/walking.md; builds nothing")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.set_defaults(func=_cmd_atlas)


def _cmd_atlas(args: argparse.Namespace) -> int:
    import json

    from twistwalk.atlas import AtlasGrid, build_atlas, cold_comparison, parse_values
    from twistwalk.atlas.grid import DEFAULT_SPEEDS, DEFAULT_STEP_TIMES
    from twistwalk.atlas.report import atlas_summary, cell_line, summary_text
    from twistwalk.errors import ParameterError
    from twistwalk.gaitopt import GaitOptions
    from twistwalk.model import load_biped

    if args.walk is not None:
        given = [f for f in ("speeds", "step_times", "step_lengths", "intervals")
                 if getattr(args, f) is not None]
        if given or args.new:
            flags = ", ".join("--" + g.replace("_", "-") for g in given) or "--new"
            raise ParameterError(f"--walk DIR walks an existing atlas; it does not go with {flags}")
        return _atlas_walk(args.walk, args.json)
    if args.compare_cold < 0:
        raise ParameterError(f"--compare-cold {args.compare_cold} must be >= 0")
    axis = "step_length" if args.step_lengths is not None else "step_time"
    flag, text = (("--step-lengths", args.step_lengths) if axis == "step_length"
                  else ("--step-times", args.step_times or DEFAULT_STEP_TIMES))
    base = GaitOptions() if args.intervals is None else GaitOptions(intervals=args.intervals)
    grid = AtlasGrid(parse_values("--speeds", args.speeds or DEFAULT_SPEEDS), axis,
                     parse_values(flag, text), base)
    biped = load_biped()
    err = sys.stderr
    total = grid.shape[0] * grid.shape[1]

    def report(e: dict) -> None:
        print("  " + cell_line(e), file=err, flush=True)

    print(f"twistwalk atlas: {grid.shape[0]} speeds x {grid.shape[1]} {axis.replace('_', ' ')}s "
          f"= {total} cells, {grid.base.intervals} intervals, in {args.out}", file=err, flush=True)
    try:
        index = build_atlas(grid, args.out, new=args.new, biped=biped, on_cell=report,
                            dual=not args.primal)
        if args.compare_cold:
            index = cold_comparison(args.out, args.compare_cold, biped)
    except KeyboardInterrupt:
        print(f"twistwalk atlas: interrupted; the finished cells are kept in "
              f"{args.out}/atlas.json: run the same command to resume", file=err)
        return 130
    figures = []
    if not args.no_figures:
        from twistwalk.atlas.plots import plot_atlas

        figures = [str(f) for f in plot_atlas(index, args.out, biped)]
    summary = atlas_summary(index)
    summary["figures"] = figures
    if args.json:
        print(json.dumps(summary, allow_nan=False))
    else:
        print(summary_text(summary))
        print(f"wrote       {args.out}/atlas.json" + "".join(f", {f}" for f in figures))
    return 0


def _atlas_walk(atlas_dir: str, as_json: bool) -> int:
    import json

    from twistwalk.atlas.walk import walk_atlas

    def report(r: dict) -> None:
        print(f"  {r['cell']}: {'FELL at step ' + str(r['fall_step']) if r['fell'] else 'walked'}"
              f", settling max {r['tolerance_settling_max_s']}, {r['wall_time_s']:.1f} s",
              file=sys.stderr, flush=True)

    rows = walk_atlas(atlas_dir, on_row=report)
    if as_json:
        print(json.dumps(rows, allow_nan=False))
    else:
        print(f"{len(rows)} gaits walked, {sum(r['fell'] for r in rows)} fell; "
              f"table in {atlas_dir}/walking.md")
    return 0


# --------------------------------------------------------------------------- main
def build_parser() -> argparse.ArgumentParser:
    """Return the one argument parser of the ``twistwalk`` command."""
    parser = argparse.ArgumentParser(
        prog="twistwalk",
        description="Finite-time twisting control of a fully actuated planar biped.",
        epilog=EPILOG,
    )
    parser.add_argument("--version", action="version", version=f"twistwalk {__version__}")
    sub = parser.add_subparsers(title="subcommands", dest="command", metavar="COMMAND")
    _add_optimize(sub)
    _add_tune(sub)
    _add_simulate(sub)
    _add_view(sub)
    _add_campaign(sub)
    _add_atlas(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``twistwalk`` command line and return its exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    try:
        return int(args.func(args) or 0)
    except TwistwalkError as exc:
        msg = " ".join(str(exc).split())
        print(f"twistwalk: error: {msg}", file=sys.stderr)
        return int(ExitCode.FAILURE)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
