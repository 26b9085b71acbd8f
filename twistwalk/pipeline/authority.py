"""The foot's acceleration authority in the scenario and the gains adapted to it.

:func:`contact_limits` (what the stance foot can carry), :func:`authority_report`
(the authority along the reference and whether μ1 + μ2 fits it),
:func:`feasible_settling_times` (the smallest T^d per joint inside a budget) and
:func:`authority_adapted_gains` / :func:`with_authority_gains` (the per-joint
gains fitted to the authority). Re-exported by :mod:`twistwalk.pipeline.scenario`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from twistwalk.control.feasible import ContactLimits
from twistwalk.errors import ParameterError
from twistwalk.model.conventions import STANCE_JOINTS

if TYPE_CHECKING:
    from twistwalk.gaitopt.reference import Reference
    from twistwalk.model.biped import Biped
    from twistwalk.pipeline.scenario import ScenarioOptions

__all__ = [
    "AUTHORITY_GAINS_JOINTS",
    "AUTHORITY_GAINS_NOTE",
    "AUTHORITY_RAISE_NOTE",
    "authority_adapted_gains",
    "authority_raised_gains",
    "authority_report",
    "contact_limits",
    "feasible_settling_times",
    "with_authority_gains",
]

#: What ``summary.json`` says of gains adapted to the authority (``gains.note``).
AUTHORITY_GAINS_NOTE = (
    "the adapted joints' pairs (mu1, mu2) keep the rules' sum mu1 + mu2 but set mu2 - mu1 = "
    "b_i / 2 < N: they are outside the tuning rules, so their settling is measured, not certified"
)

#: Added to the note when joints were raised (:func:`authority_raised_gains`).
AUTHORITY_RAISE_NOTE = (
    "; the raised joints' pairs are the rules' pairs of the larger sum mu1 + mu2 = f b_i: "
    "within the tuning rules"
)

#: The joints (stance order) that :func:`authority_adapted_gains` may adapt by default:
#: the stance ankle only. Measured (docs/walking-laws.md, 8 pushed steps): adapting every
#: joint with b_i < D (ankle, knee 1.22, hip 4.02 rad/s²) settles worse, e.g. e1 within
#: 0.529 s > T^d at h = 1e-3 (ankle only: 0.397 s) and the knee in (e1, e2) only within
#: 0.289 s at h = 2e-4 (ankle only: 0.005 s).
AUTHORITY_GAINS_JOINTS: tuple[int, ...] = (0,)


def authority_adapted_gains(
    mu1: float,
    mu2: float,
    authority_rad_s2: Any,
    joints: tuple[int, ...] | None = AUTHORITY_GAINS_JOINTS,
) -> tuple[np.ndarray, np.ndarray, tuple[int, ...]]:
    """Per-joint twisting gains fitted to the foot's acceleration authority.

    The rule: on every joint i of ``joints`` with authority ``b_i < D = μ2 − μ1`` the pair is
    replaced by ``μ1_i = (S − D_i)/2``, ``μ2_i = (S + D_i)/2`` with the rules'
    sum ``S = μ1 + μ2`` kept and ``D_i = b_i / 2``; the other joints keep
    (μ1, μ2). Reason: the contact-feasible projection clips u_i to about ±b_i;
    with D > b_i both levels ±S and ±D of the twisting law are clipped and the
    clipped law is the undamped relay −b_i sign(e1); with D_i < b_i it is a
    twisting law again (gains (b_i − D_i)/2, (b_i + D_i)/2). ``D_i = b_i / 2``
    is the measured choice (docs/walking-laws.md); the adapted pairs violate
    the rules (μ2 − μ1 > N), so their settling is measured, not certified.

    Parameters
    ----------
    mu1, mu2 : float
        The tuned gains (rad/s²), ``mu2 >= mu1``.
    authority_rad_s2 : array_like
        b_i per joint (rad/s², inf: unlimited), stance order.
    joints : tuple of int or None
        The joints that may be adapted (default :data:`AUTHORITY_GAINS_JOINTS`,
        the stance ankle: the measured choice); ``None``: every joint.

    Returns
    -------
    mu1, mu2 : numpy.ndarray
        The per-joint gains.
    adapted : tuple of int
        The indices of the adapted joints.
    """
    b = np.asarray(authority_rad_s2, dtype=float)
    if b.ndim != 1 or np.any(np.isnan(b)) or np.any(b < 0):
        raise ParameterError(f"authority_rad_s2={authority_rad_s2!r} must be values >= 0")
    if not (math.isfinite(mu1) and math.isfinite(mu2) and 0 <= mu1 <= mu2):
        raise ParameterError(f"gains mu1={mu1}, mu2={mu2} must be finite with 0 <= mu1 <= mu2")
    total, diff = mu1 + mu2, mu2 - mu1
    allowed = np.zeros(b.shape, dtype=bool)
    allowed[list(range(b.size)) if joints is None else list(joints)] = True
    adapted = allowed & (b < diff)
    d = np.where(adapted, 0.5 * b, diff)
    return 0.5 * (total - d), 0.5 * (total + d), tuple(int(i) for i in np.flatnonzero(adapted))


def authority_raised_gains(
    mu1: Any,
    mu2: Any,
    authority_rad_s2: Any,
    fraction: float,
    mu2_of_mu1: Callable[[float], float],
    skip: tuple[int, ...] = (),
) -> tuple[np.ndarray, np.ndarray, tuple[int, ...]]:
    """Per-joint twisting gains raised, within the tuning rules, on joints with spare authority.

    The rule: on every joint i (not in ``skip``) whose authority b_i is finite and
    ``fraction * b_i`` exceeds its sum S_i = μ1_i + μ2_i, the pair is replaced by
    the rules' pair of sum ``fraction * b_i``: μ1 solves μ1 + μ2(μ1) = fraction b_i
    with μ2(μ1) = ``mu2_of_mu1(μ1)`` (the rules' μ2 at that μ1, which keeps every
    rule), by bisection. Reason: the law's levels ±S_i bound how fast a joint
    removes a velocity error (|e2| / S_i); the swing ankle's authority is some 50
    times its rules' sum, and a torque error of a few N m on its light foot (the
    pre-feedback's coupling terms at a landing) gives it rates of 10-30 rad/s that
    the rules' gains take 0.3 s to remove (docs/transfer.md, "Parasitic dynamics",
    where the featured f = 0.1 is measured against 0.2 and 0.5).

    Parameters
    ----------
    mu1, mu2 : array_like
        The per-joint gains (rad/s²), stance order.
    authority_rad_s2 : array_like
        b_i per joint (rad/s², inf: unlimited, never raised).
    fraction : float
        f in (0, 1]: the raised pair's sum is f b_i.
    mu2_of_mu1 : callable
        The rules' μ2 for a given μ1 (e.g. ``tune_twisting(N, r0, T, mu1=m).mu2``).
    skip : tuple of int
        Joints never raised (the ones lowered by :func:`authority_adapted_gains`).

    Returns
    -------
    mu1, mu2 : numpy.ndarray
        The per-joint gains.
    raised : tuple of int
        The indices of the raised joints.
    """
    m1 = np.array(mu1, dtype=float)
    m2 = np.array(mu2, dtype=float)
    b = np.asarray(authority_rad_s2, dtype=float)
    if not (isinstance(fraction, (int, float)) and 0.0 < fraction <= 1.0):
        raise ParameterError(f"authority raise fraction={fraction!r} must be in (0, 1]")
    if b.shape != m1.shape or m2.shape != m1.shape:
        raise ParameterError(f"authority_rad_s2 has shape {b.shape}, the gains {m1.shape}")
    raised = []
    for i in range(b.size):
        target = fraction * b[i]
        if i in skip or not math.isfinite(target) or target <= m1[i] + m2[i]:
            continue
        lo, hi = m1[i], target
        for _ in range(100):  # mu1 + mu2(mu1) grows with mu1
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if mid + mu2_of_mu1(mid) < target else (lo, mid)
        m1[i], m2[i] = lo, mu2_of_mu1(lo)
        raised.append(i)
    return m1, m2, tuple(raised)


def with_authority_gains(
    tuning: dict[str, Any],
    authority_rad_s2: Any,
    raise_fraction: float | None = None,
    mu2_of_mu1: Callable[[float], float] | None = None,
) -> dict[str, Any]:
    """Return a copy of a :func:`tune_for_scenario` result with the adapted per-joint gains.

    Adds ``mu1_per_joint``, ``mu2_per_joint`` (lists, stance order),
    ``adapted_joints`` (joint names, lowered: outside the rules), ``raised_joints``
    (joint names raised by :func:`authority_raised_gains` with ``raise_fraction``
    and ``mu2_of_mu1``: within the rules; empty without a fraction) and
    ``gains_note`` (:data:`AUTHORITY_GAINS_NOTE`); ``mu1``, ``mu2`` stay the rules'
    values.
    """
    m1, m2, idx = authority_adapted_gains(tuning["mu1"], tuning["mu2"], authority_rad_s2)
    up: tuple[int, ...] = ()
    if raise_fraction is not None:
        if mu2_of_mu1 is None:
            raise ParameterError("with_authority_gains: raise_fraction needs mu2_of_mu1")
        m1, m2, up = authority_raised_gains(
            m1, m2, authority_rad_s2, raise_fraction, mu2_of_mu1, skip=idx
        )
    return {
        **tuning,
        "mu1_per_joint": [float(x) for x in m1],
        "mu2_per_joint": [float(x) for x in m2],
        "adapted_joints": [STANCE_JOINTS[i] for i in idx],
        "raised_joints": [STANCE_JOINTS[i] for i in up],
        "raise_fraction": raise_fraction,
        "gains_note": AUTHORITY_GAINS_NOTE + (AUTHORITY_RAISE_NOTE if up else ""),
    }


# --------------------------------------------------------------------------- contact, authority
def contact_limits(options: ScenarioOptions) -> ContactLimits:
    """Return what the stance foot can carry, for the projection and the authority.

    The design friction μ = 0.5 (the gait's; the simulator's 0.7 leaves a
    margin), F_z >= 10 N, the ZMP margin ``options.zmp_margin_m``, the URDF
    torque limits, and the rows made robust to any hip force up to the
    scenario's push, ``|F_x| <= |F_xω|``, ``|F_z| <= |F_yω|``, in the
    torques-held reading (what the pre-feedback does within a control step:
    :mod:`twistwalk.control.feasible`). The controller does not know when the
    push acts, so the bound holds at every step.
    """
    fx, fz = (abs(float(f)) for f in options.push_force_N)
    return ContactLimits(zmp_margin_m=options.zmp_margin_m, external_hip_force_bound_N=(fx, fz))


def authority_report(
    biped: Biped,
    reference: Reference,
    options: ScenarioOptions,
    tuning: dict[str, Any],
    feasible: bool = False,
    samples: int = 200,
) -> dict[str, Any]:
    """Acceleration authority of the foot along the reference and whether μ1 + μ2 fits it.

    Returns a JSON-ready dict: ``authority`` (:meth:`AccelerationAuthority.to_dict`),
    ``peak_rad_s2`` (μ1 + μ2), ``fits_per_joint`` and ``fits_box`` (per joint),
    ``all_fit`` and ``smallest_settling_time``: the rules' smallest T^d per joint
    inside the per-joint authority, with ``feasible`` also the certificate's
    (:func:`feasible_settling_times`).
    """
    from twistwalk.control.authority import acceleration_authority

    auth = acceleration_authority(biped, reference, contact_limits(options), samples=samples)
    fit = auth.fits(tuning["mu1"], tuning["mu2"])
    out: dict[str, Any] = {
        "authority": auth.to_dict(),
        "mu1": tuning["mu1"],
        "mu2": tuning["mu2"],
        "peak_rad_s2": fit.peak_rad_s2,
        "fits_per_joint": list(fit.per_joint),
        "fits_box": list(fit.box),
        "all_fit": fit.all_fit,
    }
    # the rules' smallest T^d is instant, the certificate's takes seconds: only with feasible
    out["smallest_settling_time"] = feasible_settling_times(
        auth.per_joint_rad_s2, tuning["N"], options.r0,
        methods=("rules", "certified") if feasible else ("rules",),
    )  # fmt: skip
    return out


def feasible_settling_times(
    budget_rad_s2: Any, N: float, r0: float, methods: tuple[str, ...] = ("rules", "certified")
) -> dict[str, Any]:
    """Smallest T^d per joint inside ``budget_rad_s2``, rules and certificate (JSON-ready).

    Per method: :meth:`FeasibleSettlingTime.to_dict` plus ``paper_settling_time_s``,
    the single T^d the paper would use (the largest of the per-joint ones, None
    if some joint has none) and ``none_feasible_joints``. The certificate uses a
    coarse tolerance (T^d to 5 %, gains to 1e-3) to keep the call within
    seconds.
    """
    from twistwalk.control.authority import smallest_feasible_settling_time
    from twistwalk.model.conventions import STANCE_JOINTS

    out: dict[str, Any] = {}
    extras = {"rules": {}, "certified": {"gain_rel_tol": 1e-3}}
    for method in methods:
        extra = extras[method]
        res = smallest_feasible_settling_time(
            budget_rad_s2, N, r0, method=method, rel_tol=0.05, **extra
        )
        d = res.to_dict()
        d["paper_settling_time_s"] = d["largest_s"] if all(res.feasible) else None
        d["none_feasible_joints"] = [
            STANCE_JOINTS[i] for i, ok in enumerate(res.feasible) if not ok
        ]
        d["summary"] = res.summary()
        out[method] = d
    return out
