"""``twistwalk simulate``: the paper's walking scenario in closed loop."""

from __future__ import annotations

import argparse
import sys

from twistwalk.cli.common import (
    EPILOG,
    ExitCode,
    _flag_message,
    _number,
    _reference_arg,
)
from twistwalk.cli.tune import _authority_text
from twistwalk.featured import FEATURED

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
    g.add_argument(
        "--engine",
        choices=("twistwalk", "mujoco"),
        default="twistwalk",
        help="simulation engine: twistwalk (the own time-stepping simulator, rigid "
        "contacts) or mujoco (soft contacts; pip install 'twistwalk[mujoco]') "
        "(default twistwalk)",
    )
    g.add_argument(
        "--mj-timeconst-s",
        dest="mj_timeconst",
        default="0.02",
        metavar="S",
        help="MuJoCo contact time constant of solref (s, >= 2 --dt; default 0.02)",
    )
    g.add_argument(
        "--mj-dampratio",
        dest="mj_dampratio",
        default="1",
        metavar="ZETA",
        help="MuJoCo contact damping ratio of solref (default 1)",
    )
    g.add_argument(
        "--mj-sphere-radius-m",
        dest="mj_radius",
        default="0.005",
        metavar="M",
        help="radius of MuJoCo's contact sphere at each foot corner (m, default 0.005)",
    )
    g.add_argument(
        "--mj-start-depth-m",
        dest="mj_depth",
        default="1e-4",
        metavar="M",
        help="the robot starts this much into MuJoCo's soft floor, so that the stance "
        "corners carry load from the first step (m, default 1e-4)",
    )
    g.add_argument(
        "--mj-solver",
        dest="mj_solver",
        choices=("Newton", "CG", "PGS"),
        default="Newton",
        help="MuJoCo's constraint solver (default Newton)",
    )
    g.add_argument(
        "--mj-cone",
        dest="mj_cone",
        choices=("pyramidal", "elliptic"),
        default="pyramidal",
        help="MuJoCo's friction cone (default pyramidal)",
    )
    g.add_argument(
        "--mj-integrator",
        dest="mj_integrator",
        choices=("Euler", "implicitfast", "implicit", "RK4"),
        default="Euler",
        help="MuJoCo's integrator (default Euler, semi-implicit as the own engine's)",
    )


def _add_simulate_parasitic(p: argparse.ArgumentParser) -> None:
    """Add the parasitic-dynamics flags of ``simulate`` (twistwalk.sim.parasitic)."""
    g = p.add_argument_group("parasitic dynamics (between the engine and the controller)")
    g.add_argument(
        "--delay-s",
        dest="delay",
        default="0",
        metavar="S",
        help="measurement delay: the controller gets the state and contact flags of "
        "S earlier (a multiple of --dt; default 0)",
    )
    g.add_argument(
        "--actuator-lag-s",
        dest="actuator_lag",
        default="0",
        metavar="S",
        help="time constant of a first-order lag from commanded to applied torque "
        "(default 0: none)",
    )
    g.add_argument(
        "--rate-noise-rad-s",
        dest="rate_noise",
        default="0",
        metavar="RAD_S",
        help="std of white Gaussian noise on the measured rates of torso pitch and "
        "joints (default 0)",
    )
    g.add_argument(
        "--angle-noise-rad",
        dest="angle_noise",
        default="0",
        metavar="RAD",
        help="std of white Gaussian noise on the measured torso pitch and joint "
        "angles, before quantisation (default 0)",
    )
    g.add_argument(
        "--quantisation-rad",
        dest="quantisation",
        default="0",
        metavar="RAD",
        help="encoder step: measured angles rounded to multiples of RAD "
        "(e.g. 0.001534 = 12 bit; default 0: none)",
    )
    g.add_argument(
        "--parasitic-seed",
        dest="parasitic_seed",
        default="0",
        metavar="N",
        help="seed of the sensor noise (default 0)",
    )


def _add_simulate_scenario(p: argparse.ArgumentParser) -> None:
    """Add the scenario flags of ``simulate`` (reference, steps, push, T^d, r0)."""
    p.add_argument(
        "--reference",
        default=None,
        metavar="FILE",
        help="reference .npz (default: the bundled one)",
    )
    p.add_argument(
        "--speed",
        type=float,
        default=None,
        metavar="V",
        help="walk the verified gait of the --atlas nearest to V m/s (no interpolation;"
        " twistwalk.atlas.select); not with --reference",
    )
    p.add_argument(
        "--atlas", default="atlas", metavar="DIR", help="atlas directory of --speed (default atlas)"
    )
    p.add_argument("--steps", default="8", help="number of steps (impacts) to walk (default 8)")
    push = p.add_mutually_exclusive_group()
    push.add_argument(
        "--push-force-N",
        dest="push_force",
        default="50,2.5",
        metavar="FX,FZ",
        help="hip push (x, z) in N (default 50,2.5); also sets N of eq. (13)",
    )
    push.add_argument(
        "--no-push",
        action="store_true",
        help="no push (N is still computed for --push-force-N's default)",
    )
    p.add_argument(
        "--push-start-s",
        dest="push_start",
        default="1.08",
        metavar="T",
        help="push start (s, default 1.08)",
    )
    p.add_argument(
        "--push-duration-s",
        dest="push_duration",
        default="0.07",
        metavar="T",
        help="push duration (s, default 0.07)",
    )
    p.add_argument(
        "--settling-time",
        dest="settling_time",
        default="0.5",
        metavar="T",
        help="prescribed settling time T^d (s, default 0.5)",
    )
    p.add_argument(
        "--r0", default=None, help="bound on the post-impact error |(e1, e2)| (default 0.1)"
    )


def _add_simulate_gains(p: argparse.ArgumentParser) -> None:
    """Add the flags that fit the gains to the foot's authority (lowered, raised)."""
    auth = p.add_mutually_exclusive_group()
    auth.add_argument(
        "--authority-gains",
        dest="authority_gains",
        action="store_true",
        default=_DEFAULTS["authority_gains"],
        help="on the stance ankle, if the foot's acceleration authority b < "
        "mu2 - mu1, keep mu1 + mu2 and set mu2 - mu1 = b/2 (the projection clips "
        "u to about +-b, which makes the law an undamped relay; outside the tuning "
        "rules: measured, not certified; adapting the knee and hip too settles "
        "worse, docs/walking-laws.md)" + (" (default)" if _DEFAULTS["authority_gains"] else ""),
    )
    auth.add_argument(
        "--no-authority-gains",
        dest="authority_gains",
        action="store_false",
        help="the tuned gains on every joint",
    )
    p.add_argument(
        "--authority-raise-fraction",
        dest="raise_fraction",
        default=None,
        metavar="F",
        help="with the authority gains, also raise the gains of every "
        "joint whose authority b has room (F b > mu1 + mu2) to the rules' pair of sum "
        "F b (within the tuning rules); 'none': no joint "
        f"raised (default {_DEFAULTS['authority_raise_fraction']})",
    )


def _add_simulate_controller(p: argparse.ArgumentParser) -> None:
    """Add the controller and measurement flags of ``simulate``."""
    gains = p.add_mutually_exclusive_group()
    gains.add_argument(
        "--gains",
        default=None,
        metavar="MU1,MU2",
        help="use these gains (checked against the rules)",
    )
    gains.add_argument(
        "--certified", action="store_true", help="gains whose rigorous settling bound meets T^d"
    )
    p.add_argument(
        "--law",
        choices=("boundary-layer", "sign", "implicit"),
        default=_DEFAULTS["law"],
        help="twisting law: boundary-layer (the paper's (10), eps = --boundary-layer), "
        "sign (explicit (2)) or implicit (backward Euler, h = --dt) "
        f"(default {_DEFAULTS['law']})",
    )
    p.add_argument(
        "--law-time-constant-s",
        dest="law_time_constant",
        default=None,
        metavar="S",
        help="the implicit law's step lambda: the backward-Euler law solved at lambda "
        "instead of --dt, which bounds its gain near the origin (1/lambda^2) so that it "
        "does not chatter against a compliant foot; 'none': at --dt "
        f"(default {_DEFAULTS['law_time_constant_s']} with the implicit law)",
    )
    p.add_argument(
        "--law-time-constant-scope",
        dest="law_scope",
        choices=("all", "compliant"),
        default=_DEFAULTS["law_time_constant_scope"],
        help="where lambda applies: in every engine (all), or only where the contact "
        "is compliant (compliant: MuJoCo; the own engine's rigid contact runs the law "
        f"at --dt) (default {_DEFAULTS['law_time_constant_scope']})",
    )
    p.add_argument(
        "--landing-pitch-max-rad",
        dest="landing_pitch",
        default=None,
        metavar="RAD",
        help="a swing-foot touch is the landing only when the foot is within RAD of "
        "flat (a toe-first touch is a scuff) "
        f"(default {_DEFAULTS['landing_pitch_max_rad']})",
    )
    p.add_argument(
        "--boundary-layer",
        dest="boundary_layer",
        default=str(_DEFAULTS["boundary_layer"]),
        metavar="EPS",
        help=f"boundary layer eps_i of every joint (default {_DEFAULTS['boundary_layer']})",
    )
    p.add_argument(
        "--dt",
        default=None,
        metavar="S",
        help="simulator time step (default 2e-4 s: the first-order "
        "stepper's v is the mean velocity over the step, so e2 carries a floor "
        "(h/2)|dx2^d/dt|, which is below --tol-v 1e-2 rad/s on every joint only for "
        "h < 2.47e-4 s; at 2e-4 every joint settles in (e1, e2) after every impact)",
    )
    feas = p.add_mutually_exclusive_group()
    feas.add_argument(
        "--contact-feasible",
        dest="contact_feasible",
        action="store_true",
        default=_DEFAULTS["contact_feasible"],
        help="project the commanded acceleration onto what the stance foot can "
        "carry (QP at every control step)"
        + (" (default)" if _DEFAULTS["contact_feasible"] else ""),
    )
    feas.add_argument(
        "--no-contact-feasible",
        dest="contact_feasible",
        action="store_false",
        help="do not project (the paper's controller)",
    )
    _add_simulate_gains(p)
    _add_simulate_balance(p)


def _add_simulate_balance(p: argparse.ArgumentParser) -> None:
    """Add the balance barrier, ZMP margin, initial error, tolerance and report flags."""
    bal = p.add_mutually_exclusive_group()
    bal.add_argument(
        "--dcm-barrier",
        dest="dcm_barrier",
        action="store_true",
        default=None,
        help="add the balance barrier to the projection: keep the capture point "
        "x_c + xdot_c/omega within --dcm-band-m of the reference's, so that the "
        "joints remove their errors no faster than the stance foot can balance "
        "(needs the projection)"
        + (" (default with the projection)" if _DEFAULTS["dcm_barrier"] else ""),
    )
    bal.add_argument(
        "--no-dcm-barrier",
        dest="dcm_barrier",
        action="store_false",
        help="the projection's contact and torque rows only",
    )
    p.add_argument(
        "--dcm-band-m",
        dest="dcm_band",
        default=None,
        metavar="M",
        help="band beta of the balance barrier (m, default 0.02)",
    )
    p.add_argument(
        "--dcm-rate",
        dest="dcm_rate",
        default=None,
        metavar="PER_S",
        help="rate k of the balance barrier (1/s, default 30)",
    )
    p.add_argument(
        "--zmp-margin-m",
        dest="zmp_margin",
        default="0.01",
        metavar="M",
        help="ZMP margin of the contact-feasible projection (m, default 0.01)",
    )
    p.add_argument(
        "--initial-error",
        dest="initial_error",
        default="0",
        metavar="RAD",
        help="start with max_i |e1_i(0)| = RAD, e2(0) = 0 (directions: "
        "twistwalk.pipeline.initial_error_direction; default 0)",
    )
    p.add_argument(
        "--tol-q",
        dest="tol_q",
        default="1e-3",
        metavar="RAD",
        help="tolerance of |e1| for the tolerance settling (default 1e-3)",
    )
    p.add_argument(
        "--tol-v",
        dest="tol_v",
        default="1e-2",
        metavar="RAD_S",
        help="tolerance of |e2| for the tolerance settling (default 1e-2)",
    )
    p.add_argument(
        "--feasible",
        action="store_true",
        help="also report the smallest T^d per joint that the certificate can "
        "guarantee inside the foot's acceleration authority (a few seconds; the "
        "rules' is always reported)",
    )
    p.add_argument(
        "--no-compare",
        action="store_true",
        help="do not run the same controller with/without the projection side by side",
    )


def _add_simulate_outputs(p: argparse.ArgumentParser) -> None:
    """Add the output flags of ``simulate``."""
    p.add_argument("--no-figures", action="store_true", help="write no figures")
    p.add_argument(
        "--out",
        default="runs/simulate",
        metavar="DIR",
        help="output directory (default runs/simulate)",
    )
    p.add_argument(
        "--overwrite",
        action="store_true",
        help="replace an earlier run in DIR: removes the files its DIR/summary.json "
        "lists (and only those) first",
    )
    p.add_argument(
        "--max-memory-gb",
        dest="max_memory_gb",
        default="2",
        metavar="GB",
        help="refuse runs whose recorded arrays are estimated above GB (default 2)",
    )
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")


#: ScenarioOptions field -> the simulate flag that sets it (for the one-line errors).
_SIMULATE_FLAGS = {
    "steps": "--steps", "push_force_N": "--push-force-N", "push_start_s": "--push-start-s",
    "push_duration_s": "--push-duration-s", "settling_time_s": "--settling-time", "r0": "--r0",
    "gains": "--gains", "boundary_layer": "--boundary-layer", "dt_s": "--dt",
    "zmp_margin_m": "--zmp-margin-m", "initial_error_rad": "--initial-error",
    "tol_q_rad": "--tol-q", "tol_v_rad_s": "--tol-v", "dcm_band_m": "--dcm-band-m",
    "dcm_rate_1_s": "--dcm-rate", "mj_timeconst_s": "--mj-timeconst-s",
    "law_time_constant_s": "--law-time-constant-s",
    "authority_raise_fraction": "--authority-raise-fraction",
    "landing_pitch_max_rad": "--landing-pitch-max-rad",
    "mj_dampratio": "--mj-dampratio", "mj_sphere_radius_m": "--mj-sphere-radius-m",
    "mj_start_depth_m": "--mj-start-depth-m",
    "delay_s": "--delay-s", "actuator_lag_s": "--actuator-lag-s",
    "rate_noise_rad_s": "--rate-noise-rad-s", "angle_noise_rad": "--angle-noise-rad",
    "quantisation_rad": "--quantisation-rad", "parasitic_seed": "--parasitic-seed",
}  # fmt: skip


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
    return {
        "law_time_constant_s": lam,
        "law_time_constant_scope": args.law_scope,
        "landing_pitch_max_rad": pitch,
    }


def _raise_fraction(args: argparse.Namespace) -> float | None:
    """Return the authority raise fraction (featured with the authority gains; 'none': off)."""
    from twistwalk.errors import ParameterError

    text = args.raise_fraction
    if text is None:
        return _DEFAULTS["authority_raise_fraction"] if args.authority_gains else None
    if str(text).strip().lower() == "none":
        return None
    if not args.authority_gains:
        raise ParameterError(
            "--authority-raise-fraction needs the authority gains; leave out "
            "--no-authority-gains, or --authority-raise-fraction"
        )
    return _number("--authority-raise-fraction", text)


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
            authority_raise_fraction=_raise_fraction(args),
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


def _run_name(options: object) -> str:
    """Directory name of a run: its law and whether it projects (implicit-contact-feasible)."""
    return f"{options.law}-{'contact-feasible' if options.contact_feasible else 'unprojected'}"


def _check_simulate_work(
    args: argparse.Namespace, options: object, reference: object, names: list[str]
) -> None:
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
    return (
        f"twistwalk: warning: --gains {tuning['mu1']:g},{tuning['mu2']:g} break the tuning "
        f"rules (3)-(4): {'; '.join(rules['violations'])}; the settling time T^d is not "
        "promised"
    )


def _cmd_simulate(args: argparse.Namespace) -> int:
    drawer = _figure_drawer(args)  # forked first: its workers warm up while this one works
    try:
        return _simulate_with(args, drawer)
    finally:
        if drawer is not None:
            drawer.close()


def _simulate_with(args: argparse.Namespace, drawer: object | None) -> int:
    """Check the flags, tune, simulate and report, the figures drawn by ``drawer``."""
    from twistwalk.model import load_biped
    from twistwalk.pipeline import with_options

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
    results = _simulate_runs(args, biped, reference, runs, names, drawer)
    return _simulate_report(args, results, drawer)


def _figure_drawer(args: argparse.Namespace) -> object | None:
    """Start the figures' worker processes first of all (None with --no-figures).

    They are forked before the simulation's stack is imported (the drawer's module is
    light): they import matplotlib and warm up on the other core while this process
    imports, tunes and simulates.
    """
    if args.no_figures:
        return None
    from twistwalk.viz.drawer import FigureDrawer

    return FigureDrawer()


def _simulate_runs(
    args: argparse.Namespace,
    biped: object,
    reference: object,
    runs: list,
    names: list[str],
    drawer: object | None,
) -> dict:
    """Tune, then simulate each run (its figures sent to ``drawer`` as it ends); the results."""
    import copy

    from twistwalk.pipeline import run_scenario, tune_for_scenario

    options = runs[0]
    log = sys.stderr
    tuning = tune_for_scenario(biped, reference, options)
    warning = _rules_warning(tuning)
    if warning:
        print(warning, file=log)
    print(
        f"twistwalk simulate: {options.steps} steps, push "
        f"{'off' if not options.push else options.push_force_N}, T^d = "
        f"{options.settling_time_s} s; runs: {', '.join(names)}",
        file=log,
    )
    results = {}
    reports: dict = {}  # the foot's authority reports, by what they read (once for both runs)
    # with figures, the compared run first (the shorter as a rule: the unprojected one falls),
    # so that its figures are drawn while the featured run simulates; reported in order
    order = list(zip(names, runs, strict=True))
    for name, opts in order[::-1] if drawer is not None else order:
        print(f"  run {name}", file=log, flush=True)
        feasible = args.feasible and name == names[0]
        key = (opts.zmp_margin_m, tuple(opts.push_force_N), opts.r0, feasible)
        res = run_scenario(
            biped,
            reference,
            opts,
            progress=log,
            tuning=tuning,
            feasible_settling=feasible,
            authority=copy.deepcopy(reports[key]) if key in reports else None,
        )
        reports.setdefault(key, res.authority)
        ev = res.summary["events"]
        if ev["infeasible_count"] or ev["solver_failed_count"]:
            print(
                f"  warning: the contact-feasible QP was INFEASIBLE in {ev['infeasible_count']} "
                f"calls (least-violation acceleration applied) and failed in "
                f"{ev['solver_failed_count']}",
                file=log,
            )
        results[name] = res
        if drawer is not None:  # its figures are drawn while the next run simulates
            drawer.submit(name, res, robot=biped.robot)
    return {name: results[name] for name in names}


def _simulate_report(args: argparse.Namespace, results: dict, drawer: object | None = None) -> int:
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
    top = {
        "command": "twistwalk simulate",
        "runs_order": names,
        "comparison": comparison,
        "exit_code": int(ExitCode.FELL_OR_NOT_CERTIFIED if first.fell else ExitCode.OK),
    }
    paths = write_runs(results, args.out, top, figures=not args.no_figures, drawer=drawer)
    if args.json:  # the first run's summary, with the top-level keys (runs, files) over it
        top_written = json.loads(paths["summary.json"].read_text())
        first_written = json.loads(paths[f"{names[0]}/summary.json"].read_text())
        print(json.dumps({**first_written, **top_written}, allow_nan=False))
    else:
        print(f"run {names[0]}:")
        print(_simulate_table(first.summary, comparison, first.authority))
        if args.feasible:
            print(_authority_text(first.authority))
        print(
            f"wrote {len(paths)} files to {args.out}: summary.json and "
            + ", ".join(f"{n}/" for n in names)
            + f"; 'twistwalk view {args.out}' plays them"
        )
    return top["exit_code"]


def _simulate_table(s: dict, comparison: dict | None, authority: dict | None = None) -> str:
    """Readable report of a simulate summary (:func:`twistwalk.pipeline.format_summary_table`)."""
    from twistwalk.pipeline import format_summary_table

    return format_summary_table(s, comparison, authority)
