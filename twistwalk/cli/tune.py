"""``twistwalk tune``: twisting gains from the tuning rules, with a certificate."""

from __future__ import annotations

import argparse

from twistwalk.cli.common import (
    EPILOG,
    ExitCode,
    _flag_message,
    _number,
    _reference_arg,
)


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
    texts = {
        "N": args.N,
        "r0": args.r0,
        "settling_time_s": args.settling_time,
        "td": args.settling_time,
        "eps": args.boundary_layer,
        **vars(args),
    }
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

    # the foot's authority is biped7's (its reference and stance model); the rules are not
    authority = _tune_authority(args, gains, N, r0) if args.robot == "biped7" else None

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
    if authority is not None:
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
        "  "
        + "  ".join(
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
