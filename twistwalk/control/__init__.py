"""twistwalk.control stage: twisting law, pre-feedback, tuning rules and certificate.

* :mod:`~twistwalk.control.tuning`: tuning rules (3)-(4), :func:`tune_twisting`;
* :mod:`~twistwalk.control.twisting`: laws (2) and (10);
* :mod:`~twistwalk.control.prefeedback`: pre-feedback (9), disturbance bound (13);
* :mod:`~twistwalk.control.certificate`: exact worst-case settling time of the
  twisting law, event-driven simulation, Monte-Carlo check, :func:`certify`,
  :func:`certified_gains`.
* :mod:`~twistwalk.control.twisting` also holds the implicit twisting law
  (:func:`implicit_twisting_law`);
* :mod:`~twistwalk.control.metrics`: torque total variation, tolerance settling
  times, whether the boundary layer was left.
* :mod:`~twistwalk.control.feasible`: contact-feasible projection of a commanded
  acceleration (:class:`FeasibleProjector`, DAQP), with the balance barrier's
  capture-point rows (:class:`DcmBarrier`);
* :mod:`~twistwalk.control.authority`: acceleration authority of the foot along
  the reference and the smallest feasible T^d per joint.
"""

from twistwalk.control.authority import (
    AccelerationAuthority,
    AuthorityFit,
    FeasibleSettlingTime,
    acceleration_authority,
    smallest_feasible_settling_time,
)
from twistwalk.control.certificate import (
    POLICIES,
    Certificate,
    CertifiedGains,
    DiskBound,
    EventSimulation,
    MonteCarloResult,
    TwistingConstants,
    certified_gains,
    certify,
    comparison_settling_time_bound,
    layer_time_bound,
    layer_time_bound_disk,
    monte_carlo,
    settling_time_bound,
    simulate_events,
    twisting_constants,
    worst_case_settling_time,
)
from twistwalk.control.feasible import (
    ContactLimits,
    DcmBarrier,
    FeasibleProjector,
    FeasibleSet,
    Projection,
    ProjectionStatus,
    contact_affine_map,
    dcm_barrier_rows,
    feasible_set,
    project_acceleration,
)
from twistwalk.control.metrics import (
    SettlingTimes,
    layer_left,
    step_of_sample,
    tolerance_settling_times,
    torque_total_variation_per_s,
)
from twistwalk.control.prefeedback import (
    DisturbanceBound,
    disturbance_bound_from_samples,
    prefeedback_torque,
)
from twistwalk.control.tuning import TwistingGains, tune_twisting
from twistwalk.control.twisting import (
    DISCRETISATIONS,
    ImplicitTwistingStep,
    SignState,
    boundary_layer_jump,
    boundary_layer_law,
    boundary_layer_lipschitz,
    implicit_twisting_law,
    implicit_twisting_step,
    in_boundary_layer,
    twisting_law,
)

__all__ = [
    "POLICIES",
    "Certificate",
    "CertifiedGains",
    "DiskBound",
    "DisturbanceBound",
    "EventSimulation",
    "MonteCarloResult",
    "TwistingConstants",
    "TwistingGains",
    "boundary_layer_jump",
    "boundary_layer_law",
    "boundary_layer_lipschitz",
    "certified_gains",
    "certify",
    "comparison_settling_time_bound",
    "disturbance_bound_from_samples",
    "in_boundary_layer",
    "layer_time_bound",
    "layer_time_bound_disk",
    "monte_carlo",
    "prefeedback_torque",
    "settling_time_bound",
    "simulate_events",
    "tune_twisting",
    "twisting_constants",
    "twisting_law",
    "worst_case_settling_time",
]
__all__ += [
    "DISCRETISATIONS",
    "ImplicitTwistingStep",
    "SettlingTimes",
    "SignState",
    "implicit_twisting_law",
    "implicit_twisting_step",
    "layer_left",
    "step_of_sample",
    "tolerance_settling_times",
    "torque_total_variation_per_s",
    "dcm_barrier_rows",
]
__all__ += [
    "AccelerationAuthority",
    "AuthorityFit",
    "ContactLimits",
    "DcmBarrier",
    "FeasibleProjector",
    "FeasibleSet",
    "FeasibleSettlingTime",
    "Projection",
    "ProjectionStatus",
    "acceleration_authority",
    "contact_affine_map",
    "feasible_set",
    "project_acceleration",
    "smallest_feasible_settling_time",
]
