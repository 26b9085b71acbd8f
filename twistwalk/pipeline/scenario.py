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
    DcmBarrier,
    FeasibleProjector,
    dcm_omega_1_s,
)
from twistwalk.control.tuning import tune_twisting
from twistwalk.control.walking import (
    DEFAULT_LANDING_PITCH_MAX_RAD,
    LAWS,
    ControllerLog,
)
from twistwalk.errors import ParameterError
from twistwalk.featured import FEATURED
from twistwalk.gaitopt.reference import Reference, load_default_reference
from twistwalk.model.biped import Biped
from twistwalk.pipeline.analysis import StepReport, step_reports
from twistwalk.pipeline.authority import (
    AUTHORITY_GAINS_JOINTS,
    AUTHORITY_GAINS_NOTE,
    authority_adapted_gains,
    authority_raised_gains,
    authority_report,
    contact_limits,
    feasible_settling_times,
    with_authority_gains,
)
from twistwalk.pipeline.records import RunRecord, record_run
from twistwalk.pipeline.report import (
    AUTHORITY_NOT_COMPUTED,
    has_boundary_layer,
    initial_error_least_time_s,
    summarise,
    verdict,
)
from twistwalk.pipeline.simulation import (
    COMPLIANT_ENGINES,
    ENGINES,
    POST_FALL_S,
    _end_of_walk,
    _Progress,
    make_simulator,
    mujoco_options,
)
from twistwalk.pipeline.simulation import _cut_record as _cut_record
from twistwalk.pipeline.simulation import _cut_sim as _cut_sim
from twistwalk.pipeline.stance_check import STANCE_FOOT_TIP_RAD as STANCE_FOOT_TIP_RAD
from twistwalk.pipeline.stance_check import _StanceFootCheck
from twistwalk.sim.events import FallDetector
from twistwalk.sim.parasitic import ParasiticLoop, ParasiticOptions, delay_steps
from twistwalk.sim.result import SimResult
from twistwalk.sim.stepper import DEFAULT_DT_S, DEFAULT_FRICTION, ExternalForce

#: Where the implicit law's step λ applies (:attr:`ScenarioOptions.law_time_constant_scope`).
LAW_TIME_CONSTANT_SCOPES: tuple[str, ...] = ("all", "compliant")

__all__ = [
    "COMPLIANT_ENGINES",
    "ENGINES",
    "LAW_TIME_CONSTANT_SCOPES",
    "AUTHORITY_GAINS_JOINTS",
    "AUTHORITY_GAINS_NOTE",
    "DEFAULT_R0",
    "POST_FALL_S",
    "STANCE_FOOT_TIP_RAD",
    "ScenarioOptions",
    "ScenarioResult",
    "authority_adapted_gains",
    "authority_raised_gains",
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
    authority_raise_fraction : float or None
        With ``authority_gains``: also raise the gains of every joint whose
        authority b_i has room, ``f b_i > μ1 + μ2`` (f = this value, in (0, 1]),
        to the rules' pair of sum f b_i (:func:`authority_raised_gains`: within
        the tuning rules). None (default): no joint raised.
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
    law_time_constant_scope : {'all', 'compliant'}
        Where λ applies. ``'all'`` (default): in every engine. ``'compliant'``:
        only where the contact is compliant (an engine of
        :data:`~twistwalk.pipeline.simulation.COMPLIANT_ENGINES`, whose contact has
        a time constant: MuJoCo); on the own engine's rigid contact the law runs at
        h. λ bounds the loop's bandwidth below what a contact with a time constant
        can follow; a rigid contact has no such lag (docs/transfer.md).
        :attr:`law_step_s` is the λ used.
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
    authority_raise_fraction: float | None = None
    dcm_barrier: bool = False
    dcm_band_m: float = DEFAULT_DCM_BAND_M
    dcm_rate_1_s: float = DEFAULT_DCM_RATE_1_S
    law_time_constant_s: float | None = None
    law_time_constant_scope: str = "all"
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
    def law_step_s(self) -> float | None:
        """The implicit law's step λ used in this scenario's engine (None: at h = ``dt_s``)."""
        if self.law_time_constant_scope == "compliant" and self.engine not in COMPLIANT_ENGINES:
            return None
        return self.law_time_constant_s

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
        f = self.authority_raise_fraction
        if f is not None:
            if isinstance(f, bool) or not (isinstance(f, (int, float)) and 0.0 < f <= 1.0):
                raise ParameterError(f"authority_raise_fraction={f!r} must be in (0, 1] or None")
            if not self.authority_gains:
                raise ParameterError(
                    f"authority_raise_fraction={f!r} needs authority_gains=True (the gains are "
                    "fitted to the foot's authority)"
                )
        if self.law_time_constant_scope not in LAW_TIME_CONSTANT_SCOPES:
            raise ParameterError(
                f"law_time_constant_scope={self.law_time_constant_scope!r} must be one of "
                f"{list(LAW_TIME_CONSTANT_SCOPES)}"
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
    swing_corners = _swing_corner_points(biped.robot.leg(reference.stance))
    c0 = float(pin.centerOfMass(m, d, q0)[0])
    best, best_shift = None, math.inf
    for signs in itertools.product((1.0, -1.0), repeat=6):
        s = np.array(signs)
        clear = True
        for r in (error_rad, 0.1 * error_rad):
            k = biped.stance_kinematics(q0 + r * s, None, reference.stance)
            clear &= min(k[p].position_m[1] for p in swing_corners) > 0.0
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


def _swing_corner_points(leg: Any) -> tuple[str, ...]:
    """Return the stance kinematics' names of the swing foot's corners (``swing_<corner>``).

    A corner's frame is ``<side>_<corner>`` (e.g. the heel, the toe): the same corners
    of whichever foot swings.
    """
    return tuple("swing_" + frame.removeprefix(f"{leg.side}_") for frame in leg.contact_frames)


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
def _controller(
    biped: Biped, reference: Reference, options: ScenarioOptions, tuning: dict[str, Any]
) -> CompiledWalkingController:
    """Build the walking controller of the scenario (compiled; per-joint gains when adapted)."""
    return CompiledWalkingController(
        biped, reference, tuning.get("mu1_per_joint", tuning["mu1"]),
        tuning.get("mu2_per_joint", tuning["mu2"]), options.boundary_layer,
        stance=reference.stance, law=options.law, control_period_s=options.dt_s,
        law_time_constant_s=options.law_step_s,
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
        tuning = with_authority_gains(
            tuning, auth["authority"]["per_joint_rad_s2"], options.authority_raise_fraction,
            _rules_mu2(tuning["N"], options),
        )
    return tuning, auth


def _rules_mu2(N: float, options: ScenarioOptions) -> Any:
    """Return the tuning rules' μ2 as a function of μ1 (N, r0 and T^d of the scenario)."""
    return lambda mu1: float(
        tune_twisting(N, options.r0, options.settling_time_s, mu1=mu1).mu2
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
    push = ExternalForce(  # at the hip: on the robot's root link (the torso)
        sim_biped.robot.root_link,
        tuple(options.push_force_N),
        options.push_start_s,
        options.push_duration_s,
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
    report_authority: bool = True,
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
    report_authority : bool
        Whether the report wants the foot's authority (:func:`authority_report`). False:
        it is computed only when the run needs it (``options.authority_gains``, an
        initial error) or given (``authority``); otherwise the summary's ``authority``
        is :data:`~twistwalk.pipeline.report.AUTHORITY_NOT_COMPUTED`, the result's
        None, and the verdict has no sentence on the authority.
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
    if auth is None and (report_authority or options.initial_error_rad > 0.0):
        auth = authority_report(biped, reference, options, tuning, feasible=feasible_settling)
    summary["authority"] = AUTHORITY_NOT_COMPUTED if auth is None else auth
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


def with_options(options: ScenarioOptions, **changes: Any) -> ScenarioOptions:
    """Return ``options`` with some fields changed."""
    return replace(options, **changes)
