"""The paper's walking experiment, end to end (``twistwalk simulate``).

:func:`run_scenario` joins the stages: the reference gait (bundled default or
a file), the disturbance bound N of eq. (13) for the hip push over the
reference, the twisting gains (tuning rules (3)-(4), the certified mode, or
given gains checked against the rules), the closed-loop walk in the 9-DOF
time-stepping simulator with the pre-feedback twisting controller (9)+(10),
and the analysis of the run (:func:`analyse_run`) into one :class:`StepReport`
per step and the summary. :func:`write_outputs`
writes ``summary.json``, ``run.npz`` and the figures.

Definitions used by the report
------------------------------
* **Impact k** (k = 1, 2, ...): the k-th detection of the swing foot's landing
  by the controller (:mod:`twistwalk.control.walking`); step k (0-based) is the
  single-support phase from impact k (or t = 0) to impact k+1.
* **Tolerance settling of joint i after impact k** (the settling of the
  verdict, ``all_settled_within_Td``, the step table and Fig. 9): the time from
  the impact until ``|e1_i| <= tol_q_rad`` and ``|e2_i| <= tol_v_rad_s`` hold
  and keep holding until the next impact (or the end of the run); samples of
  the impact phase count as not settled; ``None`` if the joint is not within
  tolerance at the phase's last sample. Step 0 is measured from t = 0. The
  phase after the last counted impact is simulated in full (one more reference
  step), so every impact has a complete window.
* **Time into the layer** (``settling_into_layer_s``, beside the tolerance
  settling, never in its place): the same with the boundary layer
  ``Ω_εi = {(e1² + e2²)/2 ≤ ε_i}`` instead of the tolerances. With ε = 0.1 the
  layer is larger than every error of the scenario and is "entered" at the
  first sample. **Layer left**: some sample outside the impact phase lies
  outside Ω_εi; if none does in the whole run, the twisting branch never acted
  and the report says that the run is no evidence of finite-time convergence.
* **Stance ZMP margin** of a call: ``min(x_cop - x_heel, x_toe - x_cop)`` with
  the centre of pressure ``x_cop`` of the stance foot's heel and toe normal
  impulses from the simulator; 0 when only one corner (or none) carries load;
  impact-phase calls are left out. **Torque total variation**: per stance
  joint, ``sum |Γ_{k+1} - Γ_k|`` over the run without the stance swaps, per
  second.
* **Stance-foot slip and rotation of a step**: over the step's single-support
  phase after the landing is resolved (the controller's impact phase), the
  largest horizontal displacement of the stance heel corner from its position
  at the phase's start, and the largest |pitch| of the stance foot (from its
  corner positions).
* **Post-impact error**: ``max_i |(e1_i, e2_i)|`` at the first state after the
  landing is resolved, compared with ``r0`` (the bound of assumption 2 that the
  tuning uses).

``run.npz`` keys (per controller call n, aligned with the simulator's states):
``time_s`` (n,), ``q9``, ``v9`` (n, 9), ``torque_Nm`` (n, 6, URDF order),
``torque_stance_Nm``, ``q_stance``, ``v_stance``, ``q_ref``, ``v_ref``,
``a_ref``, ``e1``, ``e2``, ``u`` (n, 6, stance coordinates of the current
stance leg), ``saturated`` (n, 6), ``stance`` (n,; 0 left, 1 right),
``step_index``, ``t_ref_s``, ``impact_phase``, ``zmp_bounded`` (n,),
``external_force_world_N`` (n, 2), ``contact_active`` (n, 4),
``contact_impulse_Ns`` (n, 4, 2), ``corner_position_m``,
``corner_velocity_m_s`` (n, 4, 2; corners in ``CONTACT_FRAMES`` order),
``pgs_iterations``, ``pgs_residual`` (n,), ``kinetic_energy_J``,
``potential_energy_J`` (n,), ``skeleton_m`` (n, 10, 2), ``impact_times_s``,
``epsilon`` (6,), ``dt_s``, ``settling_time_s``, ``step_length_ref_m`` (numbers).
They are the fields of :class:`RunRecord` (:meth:`RunRecord.to_npz_dict`,
:meth:`RunRecord.from_npz`).

Modules
-------
* :mod:`~twistwalk.pipeline.scenario` -- :class:`ScenarioOptions`, the tuning
  (:func:`tune_for_scenario`), the run (:func:`run_scenario`), :class:`ScenarioResult`;
* :mod:`~twistwalk.pipeline.authority` -- the foot's acceleration authority and the
  gains adapted to it (re-exported by ``scenario``);
* :mod:`~twistwalk.pipeline.simulation` -- the engine (:func:`make_simulator`), the
  progress bar and the run cut at the walk's end (re-exported by ``scenario``);
* :mod:`~twistwalk.pipeline.records` -- :class:`RunRecord` (the run's arrays);
* :mod:`~twistwalk.pipeline.analysis` -- :class:`StepReport` per step and the
  run's findings (settling, stance foot, saturation);
* :mod:`~twistwalk.pipeline.report` -- ``summary.json`` (:func:`analyse_run`,
  :func:`verdict`, :data:`SUMMARY_SCHEMA`), pure functions of the records;
* :mod:`~twistwalk.pipeline.schema` -- :data:`SUMMARY_SCHEMA` itself, and
  :mod:`~twistwalk.pipeline.walking_table` -- the README's walking table (both
  re-exported by ``report``);
* :mod:`~twistwalk.pipeline.outputs` -- :func:`write_outputs`.
"""

from twistwalk.pipeline.analysis import (
    MAX_ROTATION_RAD,
    MAX_SLIP_M,
    StepReport,
    settling_into_layer_times,
    step_reports,
    tolerance_settling_per_step,
)
from twistwalk.pipeline.outputs import write_outputs
from twistwalk.pipeline.records import RunRecord, record_run
from twistwalk.pipeline.report import (
    SUMMARY_SCHEMA,
    SUMMARY_SCHEMA_VERSION,
    analyse_run,
    comparison_entry,
    format_summary_table,
    format_walking_table,
    summarise,
    summary_table_row,
    verdict,
    walking_table_row,
)
from twistwalk.pipeline.scenario import (
    DEFAULT_R0,
    STANCE_FOOT_TIP_RAD,
    ScenarioOptions,
    ScenarioResult,
    featured_options,
    run_scenario,
    tune_for_scenario,
    with_options,
)

__all__ = [
    "DEFAULT_R0",
    "MAX_ROTATION_RAD",
    "MAX_SLIP_M",
    "STANCE_FOOT_TIP_RAD",
    "SUMMARY_SCHEMA",
    "SUMMARY_SCHEMA_VERSION",
    "RunRecord",
    "ScenarioOptions",
    "ScenarioResult",
    "StepReport",
    "analyse_run",
    "comparison_entry",
    "featured_options",
    "record_run",
    "run_scenario",
    "format_summary_table",
    "format_walking_table",
    "settling_into_layer_times",
    "step_reports",
    "summarise",
    "summary_table_row",
    "tolerance_settling_per_step",
    "tune_for_scenario",
    "verdict",
    "walking_table_row",
    "with_options",
    "write_outputs",
]
