"""The walking scenario: its options, the tuning for it, the closed-loop run.

:func:`run_scenario` tunes the gains (:func:`tune_for_scenario`), walks the
biped in the simulator with the :class:`~twistwalk.control.walking.WalkingController`
(a fall check that knows the stance foot ends the run when it tips), records
the run (:func:`~twistwalk.pipeline.records.record_run`) and analyses it
(:mod:`twistwalk.pipeline.analysis`, :mod:`twistwalk.pipeline.report`).
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from twistwalk.control.certificate import certified_gains, certify
from twistwalk.control.compiled import CompiledWalkingController
from twistwalk.control.disturbance import reference_disturbance_bound
from twistwalk.control.feasible import (
    DEFAULT_DCM_BAND_M,
    DEFAULT_DCM_RATE_1_S,
    DEFAULT_ZMP_MARGIN_M,
    ContactLimits,
    DcmBarrier,
    FeasibleProjector,
    dcm_omega_1_s,
)
from twistwalk.control.tuning import tune_twisting
from twistwalk.control.walking import (
    DEFAULT_LANDING_PITCH_MAX_RAD,
    LAWS,
    ControllerLog,
    WalkingController,
)
from twistwalk.errors import ParameterError
from twistwalk.featured import FEATURED
from twistwalk.gaitopt.reference import Reference, load_default_reference
from twistwalk.model.biped import Biped
from twistwalk.model.conventions import STANCE_JOINTS
from twistwalk.model.feet import foot_pitch_from_corners
from twistwalk.pipeline.analysis import StepReport, step_reports
from twistwalk.pipeline.records import RunRecord, record_run
from twistwalk.pipeline.report import (
    has_boundary_layer,
    initial_error_least_time_s,
    summarise,
    verdict,
)
from twistwalk.sim.events import FallDetector
from twistwalk.sim.parasitic import ParasiticLoop, ParasiticOptions, delay_steps
from twistwalk.sim.result import SimResult
from twistwalk.sim.stepper import DEFAULT_DT_S, DEFAULT_FRICTION, ExternalForce, Simulator

__all__ = [
    "ENGINES",
    "AUTHORITY_GAINS_JOINTS",
    "AUTHORITY_GAINS_NOTE",
    "DEFAULT_R0",
    "POST_FALL_S",
    "STANCE_FOOT_TIP_RAD",
    "ScenarioOptions",
    "ScenarioResult",
    "authority_adapted_gains",
    "authority_report",
    "build_controller",
    "make_simulator",
    "mujoco_options",
    "contact_limits",
    "dcm_barrier",
    "events_entry",
    "featured_options",
    "feasible_settling_times",
    "initial_error_direction",
    "run_scenario",
    "tune_for_scenario",
    "with_authority_gains",
    "with_options",
]

#: The simulation engines of :attr:`ScenarioOptions.engine`: the own simulator, MuJoCo.
ENGINES: tuple[str, ...] = ("twistwalk", "mujoco")

#: Default bound r0 on the post-impact tracking error |(e1_i, e2_i)| (assumption 2):
#: the walk on the reference without push measures at most about 0.06 after its
#: impacts (the simulator's impact is not the optimiser's ideal map); 0.1 covers
#: it with margin. The report compares it with the measured post-impact errors.
DEFAULT_R0 = 0.1


@dataclass(frozen=True)
class ScenarioOptions:
    """The walking scenario (spec section 5) and its controller settings.

    Attributes
    ----------
    steps : int
        Number of impacts (steps) to walk; one more single-support phase is
        simulated so that the last impact's settling window is complete.
    push : bool
        Apply the hip push (``False``: the force is still used for N).
    push_force_N : tuple of float
        (F_x, F_z) at the hip, world frame (paper: 50 N, 2.5 N).
    push_start_s, push_duration_s : float
        Window of the push (paper: 1.08 s, 0.07 s).
    settling_time_s : float
        Prescribed settling time T^d (paper: 0.5 s).
    r0 : float
        Bound on the post-impact error used by the tuning (:data:`DEFAULT_R0`).
    gains : tuple of float or None
        Given (mu1, mu2), checked against the rules; ``None``: from the rules.
    certified : bool
        Use the certified gains (rigorous settling bound <= T^d) instead.
    boundary_layer : float
        ε_i of every joint (paper: 0.1).
    dt_s : float
        Simulator time step.
    friction_coefficient : float
        μ of the simulation (spec: 0.7).
    law : {'boundary-layer', 'sign', 'implicit'}
        The twisting law (:data:`twistwalk.control.walking.LAWS`): the paper's
        (10) with ε = ``boundary_layer``, the explicit (2), or the implicit
        (backward-Euler) law with h = ``dt_s``.
    contact_feasible : bool
        Project the commanded acceleration onto what the stance foot can carry
        (:class:`~twistwalk.control.feasible.FeasibleProjector`, DAQP) at every
        control step (:func:`contact_limits` gives the limits).
    zmp_margin_m : float
        ZMP margin of that projection (m, default 0.01); unused without it.
    initial_error_rad : float
        Perturbation experiment: start with max_i |e1_i(0)| = this, e2(0) = 0, in
        the direction of :func:`initial_error_direction` (0: on the reference).
    seed : int
        Seed of the Monte-Carlo part of the certificate.
    authority_gains : bool
        Adapt the gains to the foot's acceleration authority
        (:func:`authority_adapted_gains`): on the stance ankle
        (:data:`AUTHORITY_GAINS_JOINTS`, the measured choice), if its authority
        b is below μ2 − μ1, keep the sum S = μ1 + μ2 and set the difference to
        D = b / 2. That joint leaves the tuning rules (measured, not
        certified). Default False (the paper's gains on every joint).
    tol_q_rad, tol_v_rad_s : float
        Tolerances of the tolerance settling (:mod:`twistwalk.control.metrics`):
        ``|e1_i| <= tol_q_rad`` and ``|e2_i| <= tol_v_rad_s`` until the next impact.
    dcm_barrier : bool
        Add the balance barrier to the contact-feasible projection
        (:class:`~twistwalk.control.feasible.DcmBarrier`, needs ``contact_feasible``):
        the capture point of the centre of mass is kept within ``dcm_band_m`` of
        the reference's, at rate ``dcm_rate_1_s``, so that the joints remove their
        errors no faster than the stance foot can balance. Default False (the
        projection's rows are the contact and torque rows only).
    dcm_band_m, dcm_rate_1_s : float
        β (m) and k (1/s) of that barrier; unused without it.
    law_time_constant_s : float or None
        λ (s) of the implicit law (``WalkingController(law_time_constant_s=...)``):
        the law is solved at step λ instead of h = ``dt_s``, which bounds its gain
        near the origin (docs/transfer.md). ``None`` (default): at step h.
    landing_pitch_max_rad : float
        Largest |pitch| of a swing-foot touch that counts as the landing
        (``WalkingController(landing_pitch_max_rad=...)``; default 0.15 rad).
    engine : {'twistwalk', 'mujoco'}
        The simulation engine (:data:`ENGINES`): the own time-stepping simulator
        (rigid contacts, PGS) or MuJoCo (soft contacts,
        :class:`~twistwalk.sim.mujoco_engine.MujocoSimulator`; needs ``mujoco``).
    mj_timeconst_s, mj_dampratio, mj_sphere_radius_m, mj_solver, mj_cone, mj_integrator, \
    mj_start_depth_m
        MuJoCo's contact and solver settings
        (:class:`~twistwalk.sim.mujoco_engine.MujocoOptions`: ``solref`` time
        constant and damping ratio, the corner spheres' radius, the constraint
        solver, the friction cone, the integrator, how deep the robot starts in the soft
        floor); used with ``engine='mujoco'`` only.
    delay_s, actuator_lag_s, rate_noise_rad_s, angle_noise_rad, quantisation_rad, parasitic_seed
        Parasitic dynamics between the engine and the controller, in either engine
        (:class:`~twistwalk.sim.parasitic.ParasiticLoop`): measurement delay (a
        multiple of ``dt_s``), first-order actuator lag time constant, the standard
        deviations of white noise on the angular rates and the angles, the encoder
        step, and the noise's seed. All zero: the controller's torques unchanged.
        With noise, ``e1``/``e2`` in the record are the controller's (measured)
        errors; the fall checks act on the true state.
    """

    steps: int = 8
    push: bool = True
    push_force_N: tuple[float, float] = (50.0, 2.5)
    push_start_s: float = 1.08
    push_duration_s: float = 0.07
    settling_time_s: float = 0.5
    r0: float = DEFAULT_R0
    gains: tuple[float, float] | None = None
    certified: bool = False
    boundary_layer: float = 0.1
    dt_s: float = DEFAULT_DT_S
    friction_coefficient: float = DEFAULT_FRICTION
    law: str = "boundary-layer"
    contact_feasible: bool = False
    zmp_margin_m: float = DEFAULT_ZMP_MARGIN_M
    tol_q_rad: float = 1e-3
    tol_v_rad_s: float = 1e-2
    initial_error_rad: float = 0.0
    seed: int = 0
    authority_gains: bool = False
    dcm_barrier: bool = False
    dcm_band_m: float = DEFAULT_DCM_BAND_M
    dcm_rate_1_s: float = DEFAULT_DCM_RATE_1_S
    law_time_constant_s: float | None = None
    landing_pitch_max_rad: float = DEFAULT_LANDING_PITCH_MAX_RAD
    engine: str = "twistwalk"
    mj_timeconst_s: float = 0.02
    mj_dampratio: float = 1.0
    mj_sphere_radius_m: float = 0.005
    mj_solver: str = "Newton"
    mj_cone: str = "pyramidal"
    mj_integrator: str = "Euler"
    mj_start_depth_m: float = 1e-4
    delay_s: float = 0.0
    actuator_lag_s: float = 0.0
    rate_noise_rad_s: float = 0.0
    angle_noise_rad: float = 0.0
    quantisation_rad: float = 0.0
    parasitic_seed: int = 0

    @property
    def parasitic(self) -> ParasiticOptions:
        """The loop's parasitic dynamics (:class:`~twistwalk.sim.parasitic.ParasiticOptions`)."""
        return ParasiticOptions(self.delay_s, self.actuator_lag_s, self.rate_noise_rad_s,
                                self.angle_noise_rad, self.quantisation_rad, self.parasitic_seed)

    def __post_init__(self) -> None:
        if isinstance(self.steps, bool) or not isinstance(self.steps, int) or self.steps < 1:
            raise ParameterError(f"steps={self.steps!r} must be an integer >= 1")
        for name in (
            "push_duration_s", "settling_time_s", "r0", "boundary_layer", "dt_s",
            "tol_q_rad", "tol_v_rad_s", "dcm_band_m", "dcm_rate_1_s",
        ):  # fmt: skip
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ParameterError(f"{name}={value!r} must be a finite number > 0")
        if len(self.push_force_N) != 2 or not all(math.isfinite(f) for f in self.push_force_N):
            raise ParameterError(f"push_force_N={self.push_force_N!r} must be two finite numbers")
        if self.gains is not None:
            if len(self.gains) != 2 or not all(math.isfinite(g) and g > 0 for g in self.gains):
                raise ParameterError(f"gains={self.gains!r} must be two numbers mu1, mu2 > 0")
            if self.certified:
                raise ParameterError("gains and certified exclude each other")
        if self.law not in LAWS:
            raise ParameterError(f"law={self.law!r} must be one of {list(LAWS)}")
        for name in ("tol_q_rad", "tol_v_rad_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ParameterError(f"{name}={value!r} must be a finite number > 0")
        if self.dcm_barrier and not self.contact_feasible:
            raise ParameterError(
                "dcm_barrier=True needs contact_feasible=True: the balance barrier is rows "
                "of the contact-feasible projection"
            )
        for name in ("zmp_margin_m", "initial_error_rad"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ParameterError(f"{name}={value!r} must be a finite number >= 0")
        lam = self.law_time_constant_s
        if lam is not None:
            if isinstance(lam, bool) or not (isinstance(lam, (int, float)) and math.isfinite(lam)
                                             and lam > 0):  # fmt: skip
                raise ParameterError(f"law_time_constant_s={lam!r} must be a number > 0 (s)")
            if self.law != "implicit":
                raise ParameterError(
                    f"law_time_constant_s={lam!r} is the implicit law's step: it needs "
                    f"law='implicit' (law={self.law!r})"
                )
        pitch = self.landing_pitch_max_rad
        if not (math.isfinite(pitch) and 0.0 < pitch <= 0.5):
            raise ParameterError(f"landing_pitch_max_rad={pitch!r} must be in (0, 0.5] rad")
        if self.engine not in ENGINES:
            raise ParameterError(f"engine={self.engine!r} must be one of {list(ENGINES)}")
        if self.engine == "mujoco":
            mujoco_options(self).check_time_step(self.dt_s)
        try:
            delay_steps(self.parasitic.delay_s, self.dt_s)  # also checks every parasitic field
        except ParameterError as exc:
            msg = str(exc)
            raise ParameterError("parasitic_" + msg if msg.startswith("seed=") else msg) from None


@dataclass(frozen=True)
class ScenarioResult:
    """A walking run and everything needed to report it.

    Attributes
    ----------
    options : ScenarioOptions
        The scenario.
    reference : Reference
        The gait tracked.
    sim : SimResult
        The simulator's result.
    log : ControllerLog
        The controller's per-call log.
    tuning : dict
        The :func:`tune_for_scenario` result (N, gains, rules, certificate).
    run : RunRecord
        The record of the run (the content of ``run.npz``).
    steps : tuple of StepReport
        The findings of every step.
    summary : dict
        The JSON-ready report (``summary.json`` without its file list).
    wall_time_s : float
        Wall-clock time of the simulation.
    authority : dict or None
        The acceleration authority of the foot and whether the gains fit it
        (:func:`authority_report`); None if not computed.
    run_full : RunRecord or None
        The whole recording, with the :data:`POST_FALL_S` simulated after a
        detected fall (``run`` stops at the detecting sample, and every metric
        is computed on ``run``); None: the same as ``run``.
    """

    options: ScenarioOptions
    reference: Reference
    sim: SimResult
    log: ControllerLog
    tuning: dict[str, Any]
    run: RunRecord
    steps: tuple[StepReport, ...]
    summary: dict[str, Any]
    wall_time_s: float
    authority: dict[str, Any] | None = None
    run_full: RunRecord | None = None

    def __post_init__(self) -> None:
        if self.run_full is None:
            object.__setattr__(self, "run_full", self.run)

    @property
    def post_fall(self) -> np.ndarray:
        """Mask of the samples of ``run_full`` simulated after the detected fall."""
        t = self.run_full.time_s
        if not self.fell:
            return np.zeros(t.shape, dtype=bool)
        return t > float(self.summary["fall_time_s"]) + 1e-9

    @property
    def fell(self) -> bool:
        """Whether the walk ended in a fall."""
        return bool(self.summary["fell"])


# --------------------------------------------------------------------------- tuning
def featured_options(**changes: Any) -> ScenarioOptions:
    """Return the scenario with the featured controller (:data:`twistwalk.featured.FEATURED`).

    ``changes`` override any field.
    """
    return ScenarioOptions(**{**FEATURED, **changes})


def tune_for_scenario(
    biped: Biped, reference: Reference, options: ScenarioOptions
) -> dict[str, Any]:
    """N of eq. (13) for the push over the reference, then the gains and their certificate."""
    bound = reference_disturbance_bound(biped, reference, options.push_force_N)
    N = float(bound.max_abs)
    td, r0 = options.settling_time_s, options.r0
    if options.certified:
        cg = certified_gains(N, r0, td)
        mu1, mu2 = float(cg.mu1), float(cg.mu2)
        source = "certified"
        rules = tune_twisting(N, r0, td, mu1=mu1, mu2=mu2)
    elif options.gains is not None:
        mu1, mu2 = (float(g) for g in options.gains)
        source = "given"
        rules = tune_twisting(N, r0, td, mu1=mu1, mu2=mu2)
    else:
        rules = tune_twisting(N, r0, td)
        mu1, mu2 = float(rules.mu1), float(rules.mu2)
        source = "rules"
    try:
        cert = certify(  # the rules' record: the verdict says whether they hold
            rules, N, r0, td, eps=options.boundary_layer, seed=options.seed, samples=2000
        )
        cert_dict = cert.to_dict()
    except ParameterError as exc:  # the certificate needs mu1 > N and mu2 > mu1 + N
        cert_dict = {"error": str(exc)}
    return {
        "N": N,
        "N_per_joint": [float(x) for x in bound.per_joint],
        "N_euclidean": float(bound.euclidean),
        "mu1": mu1,
        "mu2": mu2,
        "source": source,
        "rules": {
            "mu1_min": float(rules.mu1_min),
            "mu2_min": float(rules.mu2_min),
            "binding": list(rules.binding),
            "satisfies_rules": bool(rules.satisfies_rules),
            "violations": list(rules.violations),
            "summary": rules.summary(),
        },
        "certificate": cert_dict,
    }


#: What ``summary.json`` says of gains adapted to the authority (``gains.note``).
AUTHORITY_GAINS_NOTE = (
    "the adapted joints' pairs (mu1, mu2) keep the rules' sum mu1 + mu2 but set mu2 - mu1 = "
    "b_i / 2 < N: they are outside the tuning rules, so their settling is measured, not certified"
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


def with_authority_gains(tuning: dict[str, Any], authority_rad_s2: Any) -> dict[str, Any]:
    """Return a copy of a :func:`tune_for_scenario` result with the adapted per-joint gains.

    Adds ``mu1_per_joint``, ``mu2_per_joint`` (lists, stance order),
    ``adapted_joints`` (joint names) and ``gains_note``
    (:data:`AUTHORITY_GAINS_NOTE`); ``mu1``, ``mu2`` stay the rules' values.
    """
    m1, m2, idx = authority_adapted_gains(tuning["mu1"], tuning["mu2"], authority_rad_s2)
    return {
        **tuning,
        "mu1_per_joint": [float(x) for x in m1],
        "mu2_per_joint": [float(x) for x in m2],
        "adapted_joints": [STANCE_JOINTS[i] for i in idx],
        "gains_note": AUTHORITY_GAINS_NOTE,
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


def initial_error_direction(biped: Biped, reference: Reference, error_rad: float) -> np.ndarray:
    """Direction (6,) of the initial error of the perturbation experiment (max-norm 1).

    Every joint gets the error ±RAD (``max_i |e1_i(0)| = RAD`` on every joint;
    e2(0) = 0). The signs: of the 64 sign vectors, those for which both swing
    corners (heel and toe, stance kinematics at t = 0) are above the ground at
    ``q^d(0) + RAD d`` and at ``q^d(0) + RAD/10 d`` (the foot starts clear, and
    the direction lifts it to first order; the reference's swing foot starts
    flat on the ground), and among them the one that moves the centre of mass
    horizontally the least (the stance foot has to hold it). On the bundled
    reference, for RAD = 0.05 and 0.1 it is (+1, -1, +1, +1, +1, -1) in stance
    order (stance ankle, knee, hip, swing hip, knee, ankle). Zeros for RAD = 0.
    """
    import itertools

    import pinocchio as pin

    if error_rad == 0.0:
        return np.zeros(6)
    q0 = reference.q[0]
    m, d = biped.stance_models[reference.stance], biped.stance_datas[reference.stance]
    c0 = float(pin.centerOfMass(m, d, q0)[0])
    best, best_shift = None, math.inf
    for signs in itertools.product((1.0, -1.0), repeat=6):
        s = np.array(signs)
        clear = True
        for r in (error_rad, 0.1 * error_rad):
            k = biped.stance_kinematics(q0 + r * s, None, reference.stance)
            clear &= min(k["swing_heel"].position_m[1], k["swing_toe"].position_m[1]) > 0.0
        if not clear:
            continue
        shift = abs(float(pin.centerOfMass(m, d, q0 + error_rad * s)[0]) - c0)
        if shift < best_shift:
            best, best_shift = s, shift
    if best is None:
        raise ParameterError(
            f"initial_error_rad={error_rad} leaves no direction with the swing foot clear of "
            "the ground; use a smaller --initial-error"
        )
    return best


def events_entry(run: RunRecord) -> dict[str, Any]:
    """Projection statuses and scuffs of a run (JSON-ready; summary.json's "events").

    ``projection_status_counts`` maps each
    :class:`~twistwalk.control.feasible.ProjectionStatus` name to its number of
    calls ({} when the projection is off), ``infeasible_count`` the INFEASIBLE
    calls, ``scuff_times_s`` the swing-foot touches not taken as a landing.
    """
    from twistwalk.control.feasible import ProjectionStatus

    counts = {
        st.name: int(np.sum(run.projection_status == int(st)))
        for st in ProjectionStatus
        if np.any(run.projection_status == int(st))
    }
    return {
        "projection_status_counts": counts,
        "infeasible_count": int(np.sum(run.projection_status == int(ProjectionStatus.INFEASIBLE))),
        "solver_failed_count": int(
            np.sum(run.projection_status == int(ProjectionStatus.SOLVER_FAILED))
        ),
        "scuff_times_s": [float(t) for t in run.scuff_times_s],
        "scuff_calls": int(np.sum(run.scuff)),
    }


# --------------------------------------------------------------------------- simulation
class _Progress:
    """Progress of the simulated time on ``stream``: a tqdm bar on a terminal, else lines.

    Not a terminal (a file, a pipe): one plain line per tenth of the run, no
    carriage returns. :meth:`close` ends the bar (with the time of a fall) so
    that the next message starts on its own line.
    """

    def __init__(self, total_s: float, stream: Any) -> None:
        self.total_s, self.stream = total_s, stream
        self.tty = bool(getattr(stream, "isatty", lambda: False)())
        self.last = 0.0
        self.bar = None
        if self.tty:
            from tqdm import tqdm

            self.bar = tqdm(
                total=round(total_s, 3), file=stream, unit="s", leave=True,
                desc="  simulating", bar_format="{desc} {bar} {n:.2f}/{total:.2f} s "
                "[{elapsed}<{remaining}]{postfix}",
            )  # fmt: skip

    def __call__(self, step: int, t_s: float, q9: np.ndarray, v9: np.ndarray) -> None:
        if step % 50:
            return
        if self.bar is not None:
            self.bar.update(round(t_s - self.last, 6))
            self.last = t_s
        elif t_s - self.last >= 0.1 * self.total_s - 1e-12:
            self.last = t_s
            self.stream.write(f"  simulating: t = {t_s:.2f} / {self.total_s:.2f} s\n")
            self.stream.flush()

    def close(self, end_s: float, fall_time_s: float | None = None) -> None:
        """End the progress at ``end_s`` (a fall: said on the same line, then a new line)."""
        tail = "" if fall_time_s is None else (
            f" (fell at t = {fall_time_s:.3f} s; simulated on to show the fall)"
        )  # fmt: skip
        if self.bar is not None:
            if tail:
                self.bar.set_postfix_str(tail.strip(" ()"), refresh=False)
            self.bar.update(round(end_s - self.last, 6))
            self.bar.close()
        else:
            self.stream.write(f"  simulating: done, t = {end_s:.2f} / {self.total_s:.2f} s{tail}\n")
        self.stream.flush()


def _controller(
    biped: Biped, reference: Reference, options: ScenarioOptions, tuning: dict[str, Any]
) -> CompiledWalkingController:
    """Build the walking controller of the scenario (compiled; per-joint gains when adapted)."""
    return CompiledWalkingController(
        biped, reference, tuning.get("mu1_per_joint", tuning["mu1"]),
        tuning.get("mu2_per_joint", tuning["mu2"]), options.boundary_layer,
        stance=reference.stance, law=options.law, control_period_s=options.dt_s,
        law_time_constant_s=options.law_time_constant_s,
        landing_pitch_max_rad=options.landing_pitch_max_rad,
        projector=FeasibleProjector(biped, contact_limits(options))
        if options.contact_feasible else None, dcm_barrier=dcm_barrier(biped, reference, options),
    )  # fmt: skip


def build_controller(
    options: ScenarioOptions,
    *,
    biped: Biped | None = None,
    reference: Reference | None = None,
) -> CompiledWalkingController:
    """Return the scenario's walking controller, the same object for every engine.

    The gains are tuned for the scenario (:func:`tune_for_scenario`) and, with
    ``options.authority_gains``, fitted to the foot's acceleration authority, as
    :func:`run_scenario` does. The result is a callable ``controller(t_s, q9, v9,
    contact) -> tau`` (URDF joint order, N m; ``contact`` any
    :class:`~twistwalk.sim.protocol.ContactView`, or None) with the attributes
    ``stance``, ``steps``, ``impact_times_s`` and ``in_impact_phase``. A controller
    keeps state (the step, the stance side, its log): build one per run.

    Parameters
    ----------
    options : ScenarioOptions
        The scenario (e.g. :func:`featured_options`).
    biped : Biped or None
        The robot (default :func:`twistwalk.model.load_biped`).
    reference : Reference or None
        The gait (default: the bundled one).
    """
    if not isinstance(options, ScenarioOptions):
        raise ParameterError(
            f"build_controller: options must be a ScenarioOptions, got {type(options).__name__}; "
            "use twistwalk.pipeline.featured_options() or ScenarioOptions(...)"
        )
    if biped is None:
        from twistwalk.model import load_biped

        biped = load_biped()
    reference = reference or load_default_reference()
    tuning, _ = _scenario_tuning(biped, reference, options, None, False, None)
    return _controller(biped, reference, options, tuning)


def _scenario_tuning(
    biped: Biped,
    reference: Reference,
    options: ScenarioOptions,
    tuning: dict[str, Any] | None,
    feasible_settling: bool,
    authority: dict[str, Any] | None = None,
) -> tuple[dict[str, Any], dict[str, Any] | None]:
    """Return the scenario's tuning (given, or tuned), with the authority gains when asked.

    ``authority``: a precomputed :func:`authority_report` (returned as the second item).
    """
    tuning = tuning or tune_for_scenario(biped, reference, options)
    auth = authority
    if options.authority_gains:
        if auth is None:
            auth = authority_report(biped, reference, options, tuning, feasible=feasible_settling)
        tuning = with_authority_gains(tuning, auth["authority"]["per_joint_rad_s2"])
    return tuning, auth


def mujoco_options(options: ScenarioOptions) -> Any:
    """Return the :class:`~twistwalk.sim.mujoco_engine.MujocoOptions` of the scenario."""
    from twistwalk.sim.mujoco_engine import MujocoOptions

    return MujocoOptions(
        timeconst_s=options.mj_timeconst_s,
        dampratio=options.mj_dampratio,
        friction_coefficient=options.friction_coefficient,
        sphere_radius_m=options.mj_sphere_radius_m,
        solver=options.mj_solver,
        cone=options.mj_cone,
        integrator=options.mj_integrator,
        start_depth_m=options.mj_start_depth_m,
    )


def make_simulator(
    sim_biped: Biped, options: ScenarioOptions, fall_detector: FallDetector | None
) -> Any:
    """Return the scenario's engine: the own :class:`Simulator` or a ``MujocoSimulator``.

    Both have ``run(q9, v9, duration_s, controller, pushes, on_step=, post_fall_s=)``
    returning a :class:`~twistwalk.sim.result.SimResult`, and the same fall checks.
    """
    if options.engine == "mujoco":
        from twistwalk.sim.mujoco_engine import MujocoSimulator

        return MujocoSimulator(
            sim_biped, options.dt_s, mujoco_options(options), fall_detector=fall_detector
        )
    return Simulator(
        sim_biped,
        dt_s=options.dt_s,
        friction_coefficient=options.friction_coefficient,
        fall_detector=fall_detector,
    )


def dcm_barrier(biped: Biped, reference: Reference, options: ScenarioOptions) -> DcmBarrier | None:
    """Return the balance barrier of the scenario (``options.dcm_barrier``), or None when off.

    ω from the reference's mean centre-of-mass height
    (:func:`~twistwalk.control.feasible.dcm_omega_1_s`), β and k from the options.
    """
    if not options.dcm_barrier:
        return None
    return DcmBarrier(
        omega_1_s=dcm_omega_1_s(biped, reference),
        band_m=options.dcm_band_m,
        rate_1_s=options.dcm_rate_1_s,
    )


def _simulate(
    sim_biped: Biped,
    reference: Reference,
    options: ScenarioOptions,
    ctl: CompiledWalkingController | ParasiticLoop,
    direction: np.ndarray,
    progress: bool | Any,
) -> tuple[SimResult, float]:
    """Run the closed loop from the (perturbed) reference start; (result, wall time s)."""
    q0 = reference.q[0] + options.initial_error_rad * direction
    q9, v9 = sim_biped.stance_to_floating(q0, reference.v[0], reference.stance)
    sim = make_simulator(sim_biped, options, FallDetector(check=_StanceFootCheck(ctl)))
    push = ExternalForce(
        "torso", tuple(options.push_force_N), options.push_start_s, options.push_duration_s
    )
    duration = (options.steps + 1) * reference.step_time_s
    stream = sys.stderr if progress is True else (progress or None)
    bar = _Progress(duration, stream) if stream else None
    t0 = time.perf_counter()
    res = sim.run(q9, v9, duration, ctl, [push] if options.push else [], on_step=bar,
                  post_fall_s=POST_FALL_S)  # fmt: skip
    wall = time.perf_counter() - t0
    if bar is not None:
        bar.close(float(res.time_s[-1]), res.fall_time_s if res.fell else None)
    return res, wall


def run_scenario(
    biped: Biped,
    reference: Reference | None = None,
    options: ScenarioOptions | None = None,
    progress: bool | Any = False,
    tuning: dict[str, Any] | None = None,
    feasible_settling: bool = False,
    *,
    sim_biped: Biped | None = None,
    authority: dict[str, Any] | None = None,
) -> ScenarioResult:
    """Tune and simulate the walking scenario and analyse the run.

    Parameters
    ----------
    biped : Biped
        The robot.
    reference : Reference or None
        The gait (default: the bundled one).
    options : ScenarioOptions or None
        The scenario (default: the paper's).
    progress : bool or file
        Show a progress bar (on stderr if True, or on the given stream).
    tuning : dict or None
        Reuse a :func:`tune_for_scenario` result (same N, r0 and gains).
    feasible_settling : bool
        Also compute the smallest feasible T^d per joint (:func:`authority_report`).
    sim_biped : Biped or None
        The robot that is simulated, if not ``biped`` (model uncertainty: the
        controller, the tuning, the projection and the report keep ``biped``, the
        nominal model). It must have the same kinematics (e.g.
        :func:`twistwalk.model.urdf.scaled_urdf_text`).
    authority : dict or None
        Reuse an :func:`authority_report` of the same biped, reference, contact limits
        and tuning (a campaign computes it once per worker); None: computed here.
    """
    options = options or ScenarioOptions()
    reference = reference or load_default_reference()
    tuning, auth = _scenario_tuning(biped, reference, options, tuning, feasible_settling,
                                    authority)  # fmt: skip
    ctl = _controller(biped, reference, options, tuning)
    # the loop only with parasitic dynamics (without, it is the identity: 10 us a call saved)
    loop = ParasiticLoop(ctl, options.parasitic, options.dt_s) if options.parasitic.active else None
    direction = initial_error_direction(biped, reference, options.initial_error_rad)
    res, wall = _simulate(biped if sim_biped is None else sim_biped, reference, options,
                          ctl if loop is None else loop, direction, progress)  # fmt: skip
    log = ctl.log()
    run_full = record_run(biped, res, log, options, reference, direction,
                          None if loop is None else loop.record())  # fmt: skip
    run_full, res = _end_of_walk(run_full, res, options)
    run = run_full
    if res.fell:  # metrics up to the sample that detected the fall (included)
        k_fall = int(round((res.fall_time_s - res.time_s[0]) / options.dt_s))
        run, res = _cut_record(run_full, k_fall + 1), _cut_sim(res, k_fall + 1)
    steps = step_reports(
        run,
        options.dt_s,
        options.settling_time_s,
        options.tol_q_rad,
        options.tol_v_rad_s,
        has_layer=has_boundary_layer(options),
    )
    summary = summarise(run, steps, res, options, tuning, reference)
    summary["wall_time_s"] = wall
    summary["real_time_factor"] = float(res.time_s[-1] - res.time_s[0]) / wall if wall > 0 else None
    if auth is None:
        auth = authority_report(biped, reference, options, tuning, feasible=feasible_settling)
    summary["authority"] = auth
    summary["initial_error_least_time_s"] = _initial_error_least_time(auth, options, direction)
    summary["events"] = events_entry(run)
    summary["parasitic"] = options.parasitic.to_dict()
    summary["verdict"] = verdict(summary)  # again: with the authority's bound on the start
    return ScenarioResult(
        options, reference, res, log, tuning, run, steps, summary, wall, auth, run_full
    )


def _initial_error_least_time(
    auth: dict[str, Any], options: ScenarioOptions, direction: np.ndarray
) -> list[float | None] | None:
    """Least time to remove the initial error inside the authority box (None without one)."""
    if options.initial_error_rad <= 0.0:
        return None
    e1_0 = options.initial_error_rad * np.asarray(direction, dtype=float)
    return initial_error_least_time_s(e1_0, auth["authority"]["per_joint_rad_s2"])


#: Time simulated after a detected fall (s) so that the fall can be seen (``run.npz``
#: marks these samples ``post_fall``; no metric counts them).
POST_FALL_S = 0.5


def _cut_record(run: RunRecord, m: int) -> RunRecord:
    """Return the first ``m`` calls of ``run`` (the impacts and scuffs up to them)."""
    from twistwalk.pipeline.records import _PER_CALL_SHAPES

    if m >= run.calls:
        return run
    t_end = float(run.time_s[m - 1]) + 1e-12
    cut = {name: getattr(run, name)[:m] for name in _PER_CALL_SHAPES}
    cut["impact_times_s"] = run.impact_times_s[run.impact_times_s <= t_end]
    cut["scuff_times_s"] = run.scuff_times_s[run.scuff_times_s <= t_end]
    return replace(run, **cut)


def _cut_sim(res: SimResult, steps: int) -> SimResult:
    """Return the first ``steps`` steps of ``res`` (states: ``steps + 1``)."""
    import dataclasses

    n = res.torque_Nm.shape[0]
    if steps >= n:
        return res
    cut = {}
    for f in dataclasses.fields(res):
        v = getattr(res, f.name)
        if isinstance(v, np.ndarray) and v.ndim >= 1 and v.shape[0] in (n, n + 1):
            cut[f.name] = v[: steps + (v.shape[0] - n)]
    return replace(res, **cut)


def _end_of_walk(run: RunRecord, sim: SimResult, options: ScenarioOptions) -> tuple[Any, Any]:
    """Cut the run before the impact after the requested ones (the walk asked for ends there).

    ``options.steps`` impacts and the settling window after the last one are
    the walk; an impact ending that window ends the run: its sample, the call
    before it (whose time step holds the landing impulse, as
    :func:`~twistwalk.pipeline.analysis.stance_zmp_margin_m` says) and anything
    later, a fall included, are not part of the walk.
    """
    impacts = np.asarray(run.impact_times_s)
    if impacts.size <= options.steps:
        return run, sim
    t_stop = float(impacts[options.steps])
    if sim.fell and sim.fall_time_s <= t_stop:
        return run, sim
    m = int(round((t_stop - float(run.time_s[0])) / options.dt_s)) - 1
    cut_sim = _cut_sim(sim, m)
    if cut_sim.fell:
        cut_sim = replace(cut_sim, fell=False, fall_reason="", fall_time_s=math.nan)
    return _cut_record(run, m), cut_sim


#: The stance foot counts as tipped over (a fall) past this pitch (rad), outside the
#: landing's resolution; the simulator's own detector checks 0.5 rad for any foot.
STANCE_FOOT_TIP_RAD = 0.2


class _StanceFootCheck:
    """Fall check that knows the stance foot: it ends the run when that foot tips."""

    def __init__(self, controller: WalkingController) -> None:
        self.ctl = controller

    def __call__(self, t_s: float, q9: np.ndarray, v9: np.ndarray, contact: Any) -> str | None:
        side = self.ctl.stance
        pos = contact.position_m
        frames = contact.frames
        heel, toe = pos[frames.index(f"{side}_heel")], pos[frames.index(f"{side}_toe")]
        pitch = float(foot_pitch_from_corners(heel[0], heel[1], toe[0], toe[1]))
        if abs(pitch) > STANCE_FOOT_TIP_RAD and not self.ctl.in_impact_phase:
            return (
                f"stance_foot_tipped: the {side} stance foot is pitched {pitch:.3f} rad "
                f"(> {STANCE_FOOT_TIP_RAD} rad) in step {self.ctl.steps + 1}"
            )
        return None


def with_options(options: ScenarioOptions, **changes: Any) -> ScenarioOptions:
    """Return ``options`` with some fields changed."""
    return replace(options, **changes)
