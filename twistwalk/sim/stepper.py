"""Time-stepping (Moreau-Jean type) simulation of the 9-DOF floating biped.

The scheme
----------
State ``(q, v)`` of the planar floating model (``q9 = (x, z, pitch, left hip,
knee, ankle, right hip, knee, ankle)``; the root is PX.PZ.RY so ``v9 = dq9/dt``
and ``q9`` integrates linearly). Step ``k``, from ``t_k = t_0 + k h`` to
``t_k + h``:

1. ``M(q_k)`` and ``b = C v + g`` by the planar CRBA / RNEA of the kernels
   (:func:`twistwalk.sim._kernels.closed_loop.mass_and_bias`, the controller kernels'
   ``chain_dynamics``, checked against Pinocchio when the simulator is built), then
   the planar forward kinematics of the joint frames (a translation then a pitch per
   joint, from the model's joint placements), the contact points' positions and
   Jacobians (rows: normal z, tangential x; a revolute-y column moves a point ``r`` by
   ``w x (r - r_joint)``), the potential energy (the bodies' CoMs), and steps 3 to 6,
   in compiled stages (:mod:`twistwalk.sim._kernels.stages`) on the
   :class:`~twistwalk.sim._kernels.layout.SimModel` constants and the
   :class:`~twistwalk.sim._kernels.layout.SimData` state; this planar kinematics is
   checked against Pinocchio's frames and energy when the simulator is built. The
   per-step path makes one compiled call a step
   (:func:`twistwalk.sim._kernels.packed.step_packed`); the compiled closed loop
   (:meth:`Simulator.run`'s Notes) runs whole chunks of steps in one.
2. The controller is called with ``(t_k, q_k, v_k)`` (and, if it takes a fourth
   argument, the :class:`~twistwalk.sim.contact_state.ContactState`); its
   torques ``tau`` (URDF joint order) and the external forces ``F_e``
   (generalised ``J_e^T F_e``, averaged
   over the part of the step inside each force's window) make the
   generalised force ``Q``.
3. Free velocity ``v_free = v_k + h M^-1 (Q - b)`` (Cholesky of ``M``).
4. Candidate contacts: the points whose gap ``g_i`` (height above the ground
   plane ``z = ground_height_m``) or predicted gap ``g_i + h J_n,i v_free`` is
   ``<= contact_margin_m``. The current gap keeps every point on or near the
   ground in the problem whatever its free motion (the torques that hold a
   flat foot can, without the ground, lift a resting corner by more than the
   margin within a step: ``h J_n v_free`` grows as ``h^2``, 1.3 mm at h = 2e-3
   s in the featured walk); the predicted gap adds the points that reach the
   ground within the step. The speculative bias below keeps a candidate with
   ``g_i > 0`` from acting early.
5. Frictional contact problem at the velocity level in the impulses ``p``:
   ``u = W p + c`` with the Delassus matrix ``W = J M^-1 J^T`` and
   ``c = J v_free + bias``; Signorini ``u_n >= 0 _|_ p_n >= 0`` and Coulomb
   ``|p_t| <= mu p_n`` with maximum dissipation (see
   :mod:`twistwalk.sim.contact`), solved by projected block Gauss-Seidel
   (``contact_method="pgs"``: :func:`twistwalk.sim._kernels.pgs.pgs_kernel`,
   compiled, warm-started from the solution of the previous step's contact
   modes -- see ``pgs_mode_warm_start`` -- so that most steps take one sweep;
   relaxation, tolerance, iteration cap and polish are parameters, and the
   iterations and residuals are recorded at every step) or by the exact
   enumeration solver (``"exact"``, slow, a reference).
6. ``v_{k+1} = v_free + M^-1 J^T p`` and ``q_{k+1} = q_k + h v_{k+1}``.

``M``, ``b`` and ``J`` are taken at ``q_k`` (semi-implicit / symplectic Euler,
first order). The torques are explicit: a stiff joint PD is stable if
``h K / I`` and ``h D / I`` stay small for the joint's effective inertia ``I``.
Impacts are inelastic: a contact that takes an impulse ends the step with
``u_n = 0``, no restitution.

Gap drift correction (a velocity-level bias on the normal rows)
-----------------------------------------------------------------
The normal row of candidate ``i`` is biased by ``beta_i g_i / h``:

* ``g_i > 0`` (not yet touching, "speculative" contact): ``beta_i = 1``, so
  ``u_n >= 0`` reads ``g_i + h v_n >= 0``: the point may approach the ground by
  at most its gap in this step and lands exactly on it (to first order in
  ``h``) instead of penetrating by up to ``h |v_n|`` as with an index set on
  ``g <= 0`` alone;
* ``g_i <= 0`` (penetration, left by the second-order error of the linearised
  gap): ``beta_i = gap_correction`` (default 0.2), so a penetration is removed
  geometrically, ``beta`` of it per step, by an outward velocity
  ``-beta g / h`` that vanishes as the gap closes. ``gap_correction = 0``
  gives the plain velocity-level Signorini condition (then the feet sink by
  the accumulated second-order drift). Like any velocity-level (Baumgarte)
  bias it leaves that outward velocity in the state: below ``g_grav h^2 /
  beta`` (about 50 um at h = 1e-3 s) gravity takes it back within the step and
  the point rises without leaving the ground, deeper penetrations would make
  it pop out; the speculative contacts keep the actual penetrations at
  micrometres or less.

With the feet flat the linearisation is exact for translation, so resting
feet keep ``g = 0`` to round-off (the standing test: no drift over 10 s).

Default time step and the convergence study
-------------------------------------------
``dt_s = 1e-3`` s (:data:`DEFAULT_DT_S`). The study
(``tests/sim/test_stepper.py::test_convergence_study_default_dt``) runs two
scenarios at h = 2e-3, 1e-3, 5e-4 (and 2.5e-4) s and compares each with the
run at h/2 at the common times (max over the run of the hip position
difference):

* a heel-first drop of the PD-locked posture from 5 cm (torso pitched back by
  0.05 rad), 0.5 s: impact, rotation onto the toes, rest:
  4.8e-4, 2.4e-4, 1.2e-4 (6.1e-5) m, ratios 1.98, 2.00, 1.99;
* a squat under computed-torque feed-forward + joint PD, both feet on the
  ground, 1 s: 1.11e-5, 5.55e-6, 2.78e-6 (1.39e-6) m, ratios 2.00.

The differences halve with ``h``: the scheme is first order, as designed, and
for a first-order scheme the ``h`` vs ``h/2`` difference estimates the error
at ``h`` (Richardson). At h = 1e-3 s the hip is within 0.25 mm of the
converged trajectory through an impact and within 6 um in double support,
well below the millimetre scales of the gait (0.03 m clearance, 0.265 m
steps); 2e-3 s doubles these errors and 5e-4 s doubles the cost. The
free-flight drifts of momentum and energy (test
``test_free_flight_momentum_and_energy_drift_first_order``) halve with ``h``
too: over 1 s of random joint motion at h = 1e-3 s, 6.6e-3 N s (P_x),
2.4e-3 N s (P_z), 1.3e-3 N m s (L_y) and 4.7e-3 J of 19.9 J.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import pinocchio as pin

from twistwalk._numba_cache import announce_compile
from twistwalk.control.compiled import check_chain, planar_chain
from twistwalk.errors import ParameterError, SimulationError
from twistwalk.model.biped import Biped
from twistwalk.sim._kernels.closed_loop import external_force, mass_and_bias
from twistwalk.sim._kernels.kinematics import joint_frames, point_kinematics
from twistwalk.sim._kernels.layout import NJ, NV, SolverStat
from twistwalk.sim._kernels.modes import STICK
from twistwalk.sim._kernels.packed import (
    new_packed_data,
    new_packed_trace,
    pack_constants,
    prepare_packed,
    step_packed,
    thresholds_view,
)
from twistwalk.sim._kernels.stages import (
    StepStatus,
    assemble,
    conclude,
    observe_state,
    problem_views,
)
from twistwalk.sim.closed_loop import CompiledLoop as _CompiledLoop
from twistwalk.sim.contact import solve_contact
from twistwalk.sim.contact_state import ContactState, _compiled_entry, _readonly
from twistwalk.sim.events import describe_fall
from twistwalk.sim.forces import ExternalForce
from twistwalk.sim.options import DEFAULT_DT_S, DEFAULT_FRICTION, SimOptions, gravity_vector
from twistwalk.sim.result import SimResult
from twistwalk.sim.simmodel import build_sim_model, check_kinematics

__all__ = [
    "DEFAULT_DT_S",
    "DEFAULT_FRICTION",
    "STATUS_MESSAGES",
    "ContactState",
    "Controller",
    "ExternalForce",
    "Simulator",
]

#: ``controller(t_s, q9, v9)`` or ``controller(t_s, q9, v9, contact)`` -> torques (6,).
Controller = Callable[..., np.ndarray]

#: Message of each failing :class:`~twistwalk.sim._kernels.stages.StepStatus`, formatted
#: with ``k``, ``t``, ``tau_joints``, ``tau_base``, ``q``, ``v`` (after "at step k (t = ...): ").
STATUS_MESSAGES: dict[StepStatus, str] = {
    StepStatus.BAD_TORQUE: (
        "non-finite generalised force (joint torques {tau_joints}, base {tau_base})"
    ),
    StepStatus.BAD_STATE: "non-finite state q9 = {q}, v9 = {v}",
    StepStatus.NOT_PD: "mass matrix is not positive definite at q9 = {q}",
}

_OPTION_NAMES = tuple(f.name for f in dataclasses.fields(SimOptions))


class Simulator:
    """Time-stepping simulator of the floating biped with frictional unilateral contacts.

    See the module docstring for the scheme, the drift correction and the
    choice of the default time step.

    The settings are a :class:`~twistwalk.sim.options.SimOptions`, given as
    ``options`` or by keyword (``Simulator(biped, dt_s=2e-3)``; keywords given
    with ``options`` replace its fields). The settings read as attributes
    (``sim.dt_s``, ...); ``sim.options`` is the whole record and
    ``sim.sim_model`` the compiled constants.

    Parameters
    ----------
    biped : Biped
        The robot; the simulator works on its own copy of the floating model
        (so gravity can differ and the biped's data stay free for controllers).
    options : SimOptions, optional
        All settings at once (positional only).
    dt_s : float
        Time step ``h`` (s), ``> 0``.
    friction_coefficient : float
        Coulomb coefficient ``mu`` of every contact (default 0.7, the spec's
        value in simulation).
    contact_method : {"pgs", "exact"}
        Contact solver (see :func:`twistwalk.sim.contact.solve_contact`).
    gravity : bool or sequence of 2 floats
        ``True``: (0, -9.81) m/s^2; ``False``: none; or an (x, z) vector, e.g.
        gravity tilted by a slope angle, which is equivalent to an inclined
        ground.
    fall_detector : FallDetector or None
        Thresholds that end a run as a fall (default ``FallDetector()``);
        ``None`` disables fall detection.
    contact_frames : sequence of str
        Frames of the floating model used as contact points (default the
        four foot corners); empty for no contact at all.
    ground_height_m : float
        Height of the flat ground.
    contact_margin_m : float
        A contact is a candidate (enters the contact problem of the step) when
        its gap or its predicted free-motion gap ``g + h J_n v_free`` is at
        most this (m, default 1e-3; step 4 of the module docstring).
    gap_correction : float
        Fraction ``beta`` in [0, 1] of a penetration removed per step.
    pgs_max_iterations : int
        PGS sweep cap.
    pgs_tolerance : float
        PGS stopping tolerance on the relative sweep change (also the polish
        acceptance threshold).
    pgs_relaxation : float
        PGS over-relaxation factor in (0, 2).
    pgs_polish : bool
        Let the PGS try its active-set polish (every 16 sweeps and after an
        unconverged last sweep; see :func:`twistwalk.sim._kernels.pgs.pgs_kernel`).
    pgs_mode_warm_start : bool
        Warm start the PGS from the solution of the previous step's contact
        modes (stick: both velocity rows zero; slide: normal row zero, ``p_t =
        -+mu p_n``; separate: no impulse) for this step's ``W`` and ``c``,
        solved in the least-squares sense (regularised normal equations with
        iterative refinement, so rank-deficient ``W`` is fine) and projected on
        the cones. When the modes have not changed -- most steps -- the first
        sweep confirms it to round-off; otherwise the sweeps go on up to
        ``pgs_max_iterations``. Off: the previous step's impulses are the warm
        start.

    Raises
    ------
    SimulationError
        If ``dt_s <= 0`` or a contact frame is unknown (step 0, t = 0).
    ParameterError
        For other invalid parameters.
    """

    #: Run with the compiled closed loop when it applies (:meth:`run`'s Notes); False: the
    #: per-step Python path always (the reference the tests compare it with).
    compiled_loop: bool = True

    def __init__(
        self,
        biped: Biped,
        options: SimOptions | None = None,
        /,
        *,
        gravity: bool | Sequence[float] | None = None,
        **settings: Any,
    ) -> None:
        if options is not None and not isinstance(options, SimOptions):
            raise ParameterError(
                f"Simulator's second argument must be a SimOptions, got {options!r}; pass "
                "dt_s and the other settings by keyword"
            )
        unknown = sorted(set(settings) - set(_OPTION_NAMES))
        if unknown:
            raise ParameterError(
                f"Simulator got unknown settings {unknown}; the settings are {list(_OPTION_NAMES)}"
            )
        if gravity is not None:
            settings["gravity_m_s2"] = gravity_vector(gravity)
        if options is None:
            options = SimOptions(**settings)
        elif settings:
            options = dataclasses.replace(options, **settings)
        self.options = options
        self.biped = biped
        self.model = pin.Model(biped.floating_model)
        g = options.gravity_m_s2
        self.model.gravity.linear = np.array([g[0], 0.0, g[1]])
        self.data = self.model.createData()
        announce_compile((step_packed, observe_state, joint_frames, point_kinematics))
        self.sim_model = build_sim_model(self.model, options)
        check_kinematics(self.model, self.data, self.sim_model, options.contact_frames)
        self._chains: dict[tuple[str, ...], Any] = {}
        self.chain = self.point_chain(())

    def point_chain(self, frames: tuple[str, ...]) -> Any:
        """Return the floating model's planar chain with ``frames`` as its points (checked, cached).

        :func:`~twistwalk.control.compiled.planar_chain` of the simulator's model (its
        gravity), compared with Pinocchio (:func:`~twistwalk.control.compiled.check_chain`:
        ``M``, ``C v + g``, ``g`` and the points' kinematics) the first time.
        """
        chain = self._chains.get(frames)
        if chain is None:
            chain = planar_chain(self.model, frames)
            check_chain(self.model, chain, frames, seed=11)
            self._chains[frames] = chain
        return chain

    def __getattr__(self, name: str) -> Any:
        """Read the settings as attributes (``sim.dt_s``, ``sim.contact_frames``, ...)."""
        if name in _OPTION_NAMES:
            return getattr(self.__dict__["options"], name)
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    def run(
        self,
        q9_0: np.ndarray,
        v9_0: np.ndarray,
        duration_s: float,
        controller: Controller | None = None,
        external_forces: Sequence[ExternalForce] = (),
        on_step: Callable[[int, float, np.ndarray, np.ndarray], object] | None = None,
        t0_s: float = 0.0,
        post_fall_s: float = 0.0,
    ) -> SimResult:
        """Simulate from ``(q9_0, v9_0)`` for ``duration_s``.

        Parameters
        ----------
        q9_0, v9_0 : array_like
            Initial state of the floating model, shape (9,).
        duration_s : float
            Simulated time; the number of steps is ``round(duration_s / dt_s)``.
        controller : callable or None
            ``controller(t_s, q9, v9) -> torques`` (6,) in URDF joint order
            (``twistwalk.model.conventions.URDF_JOINTS``), applied over the step
            as they are (saturation is the controller's job). If it accepts a
            fourth positional argument it is called as ``controller(t_s, q9,
            v9, contact)`` with the :class:`ContactState`: which contacts
            touched during the last step and their impulses (the way to detect
            an impact), the contact points' kinematics, and ``M``, ``C v + g``
            at the state. ``q9`` and ``v9`` are copies. ``None``: zero
            torques. The controller is called before the state's fall check,
            so it may be called once at the state where a fall is detected
            (those torques are then not applied).
        external_forces : sequence of ExternalForce
            Forces on body points, each over its time window.
        on_step : callable or None
            ``on_step(step, t_s, q9, v9)`` after every step (progress reports);
            ``q9`` and ``v9`` are read-only views of the new state. One with an
            integer attribute ``every_n_steps`` (N) needs only the calls at the
            multiples of N: the compiled loop (below) returns to Python there;
            any other ``on_step`` takes the per-step path.
        t0_s : float
            Time of the initial state.
        post_fall_s : float
            Keep simulating this long (s, at most to ``duration_s``) after a
            detected fall, with the fall checks off, so that the fall can be
            seen; the result then goes on past ``fall_time_s`` (the samples
            after it are post-fall). A :class:`SimulationError` in that time
            ends the run where it happened instead of being raised. 0: the run
            ends at the fall.

        Returns
        -------
        SimResult
            Everything simulated; if a fall was detected the run ends there, or
            ``post_fall_s`` later (``fell``, ``fall_reason``, ``fall_time_s``).
            ``metadata["loop"]`` says which loop ran (below).

        Notes
        -----
        The compiled closed loop: with a
        :class:`~twistwalk.control.compiled.CompiledWalkingController`, the PGS
        solver, no user fall check other than the pipeline's stance-foot check of
        that controller (``check.stance_foot_tip_rad``), and ``on_step`` as above,
        the run goes in large chunks through one compiled call
        (:func:`twistwalk.sim._kernels.closed_loop.closed_loop`); Python takes only
        the steps with an event (a fall, a non-finite state, an empty feasible set,
        a failed step) through the per-step path, with the same operations: the two
        give bit-identical results (``tests/sim/test_closed_loop.py``).
        ``Simulator.compiled_loop = False`` forces the per-step path.

        Raises
        ------
        SimulationError
            Non-finite initial state or torques, torques of the wrong shape, a
            non-finite state after a step, a singular mass matrix, or an
            unknown external-force frame; the message and the attributes name
            the step and time.
        """
        if not (math.isfinite(post_fall_s) and post_fall_s >= 0.0):
            raise ParameterError(f"post_fall_s must be finite and >= 0, got {post_fall_s}")
        run = _Run(self, q9_0, v9_0, duration_s, controller, external_forces, t0_s)
        run.post_steps = int(round(post_fall_s / self.dt_s))
        fast = _CompiledLoop.plan(run, on_step)
        k = 0
        while True:
            if fast is not None:
                k, ended = fast.advance(k, on_step)
                if ended:
                    break
            elif on_step is None:
                k = run.quiet_steps(k)
            if run.finished(k):
                break
            try:
                run.step(k)
            except SimulationError:
                if not run.fell:
                    raise
                run.n_done = max(k - 1, run.fall_k)  # post-fall: ends before the failed step
                break
            run.python_steps += 1
            if run.fell and k >= run.stop_at:
                break
            k += 1
            if on_step is not None:
                on_step(k, t0_s + k * self.dt_s, run.q_ro, run.v_ro)
        return run.result()


class _Run:
    """One run of a :class:`Simulator`: its buffers and the per-step Python work."""

    def __init__(
        self,
        sim: Simulator,
        q9_0: np.ndarray,
        v9_0: np.ndarray,
        duration_s: float,
        controller: Controller | None,
        external_forces: Sequence[ExternalForce],
        t0_s: float,
    ) -> None:
        q_in = _initial(q9_0, "q9_0", t0_s)
        v_in = _initial(v9_0, "v9_0", t0_s)
        if not (math.isfinite(duration_s) and duration_s >= 0.0):
            raise ParameterError(f"duration_s must be finite and >= 0, got {duration_s}")
        self.sim, self.t0_s, self.h = sim, t0_s, sim.dt_s
        self.n_steps = int(round(duration_s / self.h))
        self._setup_external(external_forces)
        self.controller = controller
        self.wants_contact = controller is not None and _accepts_four_args(controller)
        self.model = sim.sim_model
        m = len(sim.contact_frames)
        self.data, self.df, self.di = new_packed_data(m)
        self.trace, self.ext_rec, self.tf, self.tm = new_packed_trace(self.n_steps, m,
                                                                      len(self.ext))  # fmt: skip
        self.mf, self.mi = pack_constants(self.model, self.chain, self.ext_w, self.ext_F)
        self.data.q[:] = q_in
        self.data.v[:] = v_in
        prepare_packed(self.mf, self.mi, self.df, self.di)  # M, C v + g at the initial state
        self.contact = ContactState(sim, self.data)
        self.q_ro, self.v_ro = _readonly(self.data.q), _readonly(self.data.v)
        det = sim.fall_detector
        self.detector = det
        self.user_check = det.check if det is not None else None
        self.zero_tau = np.zeros(NJ)
        self.fell, self.fall_reason, self.fall_time = False, "", math.nan
        self.n_done = self.n_steps
        self.post_steps, self.stop_at = 0, self.n_steps
        self.kernel = step_packed if sim.contact_method == "pgs" else None
        self.pending_tau: np.ndarray | None = None
        self._reported: tuple[np.ndarray, int, int, float] | None = None
        self.python_steps = 0
        self.loop_meta: dict[str, Any] = {"path": "per-step", "reason": "not tried"}

    def _setup_external(self, external_forces: Sequence[ExternalForce]) -> None:
        """Check the forces and their frames; weights per step (``ext_w``), forces (``ext_F``).

        ``chain``: the simulator's planar chain with the forces' frames as its points.
        """
        sim, n = self.sim, self.n_steps
        self.ext = tuple(external_forces)
        for force in self.ext:
            if not isinstance(force, ExternalForce):
                raise ParameterError(f"external_forces must hold ExternalForce, got {force!r}")
            if not sim.model.existFrame(force.frame):
                raise SimulationError(
                    f"at step 0 (t = {self.t0_s} s): external force on unknown frame "
                    f"{force.frame!r}",
                    0,
                    self.t0_s,
                )
        self.chain = sim.point_chain(tuple(force.frame for force in self.ext))
        self.ext_w = np.array([f.weights(self.t0_s, self.h, n) for f in self.ext]).reshape(
            len(self.ext), n
        )
        self.ext_F = np.array([f.force_world_N for f in self.ext], dtype=float).reshape(-1, 2)

    def finished(self, k: int) -> bool:
        """Observe the state before step ``k``; whether the run ends here (user check, end).

        ``M`` and ``C v + g`` at the state (:attr:`SimData.M` and ``nle``) are there
        already: the step that led to it computed them (:func:`step_packed`). The state
        is finite: a step that leaves a non-finite one raises. A step whose controller
        call the compiled loop made (``pending_tau``) was checked there.
        """
        t = self.t0_s + k * self.h
        d = self.data
        self.contact.step = k
        self.contact.time_s = t
        checked = self.pending_tau is not None
        if self.user_check is not None and not self.fell and not checked:
            reason = self.user_check(t, d.q.copy(), d.v.copy(), self.contact)
            if reason:
                observe_state(self.model, d, self.trace, k)
                self._fall(str(reason), t, k)
        if self.fell and k >= self.stop_at:
            if k > self.fall_k:
                observe_state(self.model, d, self.trace, k)
            self.n_done = k
            return True
        if k < self.n_steps:
            return False
        status, code, value = observe_state(self.model, d, self.trace, k)
        if self.fell:
            self.n_done = k
            return True
        self._check(status, k, t)
        if code > 0:
            self._fall(describe_fall(code, value, self.detector), t, k)
        return True

    def _fall(self, reason: str, t: float, k: int) -> None:
        """Record the first fall; with post-fall steps, go on with the checks off."""
        if self.fell:
            return
        self.fell, self.fall_reason, self.fall_time, self.n_done = True, reason, t, k
        self.fall_k, self.stop_at = k, min(self.n_steps, k + self.post_steps)
        if self.post_steps:
            off = np.array([-math.inf, math.inf, math.inf, math.inf])
            self.model = self.model._replace(fall_thresholds=off)
            thresholds_view(self.mf, self.mi)[:] = off  # the packed constants' copy

    def quiet_steps(self, k: int) -> int:
        """Take steps ``k``, ``k + 1``, ... while nothing happens; return the next step's index.

        The per-step path's operations (:meth:`finished` then :meth:`step`) in one Python
        loop, for a run without a user fall check, before any fall, with the PGS kernel's
        compiled entry (after the first step): the controller, the torques' check, the
        compiled step. A step whose kernel call reports a failed stage or a fall is left to
        :meth:`step` (its results in ``_reported``), as is the run's end.
        """
        kernel = self.kernel
        if (
            kernel is None
            or kernel is step_packed
            or self.user_check is not None
            or self.fell
            or self.pending_tau is not None
        ):
            return k
        contact, ctl, wants = self.contact, self.controller, self.wants_contact
        q, v, zero_tau = self.data.q, self.data.v, self.zero_tau
        mf, mi, df, di, tf, tm = self.mf, self.mi, self.df, self.di, self.tf, self.tm
        t0, h, n = self.t0_s, self.h, self.n_steps
        taken = 0
        while k < n:
            t = t0 + k * h
            contact.step = k
            contact.time_s = t
            if ctl is None:
                tau = zero_tau
            else:
                tau = ctl(t, q.copy(), v.copy(), contact) if wants else ctl(t, q.copy(), v.copy())
                if type(tau) is not np.ndarray or tau.dtype is not _F8 or tau.shape != _TAU_SHAPE:
                    tau = _torques_array(tau, k, t)
                else:
                    flags = tau.flags
                    if not (flags.c_contiguous and flags.writeable):
                        tau = _torques_array(tau, k, t)
            status, code, value = kernel(mf, mi, df, di, tf, tm, tau, k)
            if status or code > 0:
                self._reported = (tau, status, code, value)
                break
            taken += 1
            k += 1
        self.python_steps += taken
        return k

    def step(self, k: int) -> None:
        """Torques, external forces, then the compiled step ``k`` (or the exact-solver step).

        The torques are ``pending_tau`` when the compiled loop made the call; the torques
        and the kernel's results are ``_reported`` when :meth:`quiet_steps` made it.
        """
        t = self.t0_s + k * self.h
        if self._reported is not None:
            tau, status, code, value = self._reported
            self._reported = None
            self._after_kernel(tau, status, code, value, k, t)
            return
        tau = self.pending_tau
        if tau is None:
            tau = self._torques(k, t)
        self.pending_tau = None
        if self.kernel is None:
            status, code, value = self._step_exact(tau, k)
        else:
            args = (self.mf, self.mi, self.df, self.di, self.tf, self.tm, tau, k)
            status, code, value = self.kernel(*args)
            if self.kernel is step_packed:
                # later steps skip the dispatcher's type resolution (same types)
                self.kernel = _compiled_entry(step_packed, args)
        self._after_kernel(tau, status, code, value, k, t)

    def _after_kernel(
        self, tau: np.ndarray, status: int, code: int, value: float, k: int, t: float
    ) -> None:
        """Raise for a failed stage; record a fall (and, post-fall, take the step)."""
        if status:
            self._check(status, k, t)
        if code > 0:
            self._fall(describe_fall(code, value, self.detector), t, k)
            if self.post_steps and self.fall_k == k:
                # the kernel took no step at the fall: take it, the checks now off
                if self.kernel is None:
                    status, _, _ = self._step_exact(tau, k)
                else:
                    status, _, _ = self.kernel(self.mf, self.mi, self.df, self.di, self.tf,
                                               self.tm, tau, k)  # fmt: skip
                self._check(status, k, t)

    def _torques(self, k: int, t: float) -> np.ndarray:
        if self.controller is None:
            return self.zero_tau
        d = self.data
        if self.wants_contact:
            tau = self.controller(t, d.q.copy(), d.v.copy(), self.contact)
        else:
            tau = self.controller(t, d.q.copy(), d.v.copy())
        return _torques_array(tau, k, t)

    def _step_exact(self, tau: np.ndarray, k: int) -> tuple[int, int, float]:
        """External forces, observe and assemble compiled, the exact solver, conclude compiled.

        Then ``M`` and ``C v + g`` at the new state (as :func:`step_packed`).
        """
        d = self.data
        if self.ext:
            external_force(self.chain, d.v, d.dyn_work, self.ext_w, self.ext_F, k,
                           d.external_force, self.ext_rec)  # fmt: skip
        status, code, value, kc = assemble(self.model, d, self.trace, tau, k)
        if status != StepStatus.OK or code > 0:
            return status, code, value
        stats = d.stats
        if kc > 0:
            _Y, W, c, p, u, muc = problem_views(d.work, kc)
            sol = solve_contact(W, c, muc, "exact")
            p[:] = sol.impulse
            u[:] = sol.velocity
            stats[:] = (
                sol.iterations, sol.residual, sol.complementarity_residual, sol.cone_residual,
                sol.penetration_residual, float(sol.converged), kc,
            )  # fmt: skip
        else:
            stats[:] = (0, 0.0, 0.0, 0.0, 0.0, 1.0, 0)
        status = conclude(self.model, d, self.trace, kc, k)
        if status == StepStatus.OK:
            mass_and_bias(self.chain, d.q, d.v, d.M, d.nle, d.dyn_work)
        return status, 0, 0.0

    def _check(self, status: int, k: int, t: float) -> None:
        """Raise the :data:`STATUS_MESSAGES` error of a failed compiled stage."""
        if status == StepStatus.OK:
            return
        d = self.data
        text = STATUS_MESSAGES[StepStatus(status)].format(
            tau_joints=d.force[3:], tau_base=d.force[:3], q=d.q, v=d.v
        )
        raise SimulationError(f"at step {k} (t = {t:.6g} s): {text}", k, t)

    def result(self) -> SimResult:
        """Assemble the :class:`SimResult` of the ``n_done`` steps simulated.

        The records of a run that took all its steps are the result's arrays as they are
        (views of the run's buffer, which nothing writes any more); a shorter run's are
        copied (so that its result does not hold the whole buffer).
        """
        n, tr, sim = self.n_done, self.trace, self.sim
        whole = n == self.n_steps
        take = _as_is if whole else np.copy
        st = tr.stats[:n]
        modes = take(tr.mode[:n])
        opts = sim.options
        metadata = {
            **opts.to_metadata(),
            "urdf_path": str(sim.biped.urdf_path),
            "external_forces": [
                dict(dataclasses.asdict(force), force_world_N=list(force.force_world_N))
                for force in self.ext
            ],
            "fall_detector": opts.fall_detector_metadata(),
            "loop": {**self.loop_meta, "python_steps": self.python_steps},
        }
        return SimResult(
            dt_s=sim.dt_s,
            time_s=self.t0_s + sim.dt_s * np.arange(n + 1),
            q9=take(tr.q9[: n + 1]),
            v9=take(tr.v9[: n + 1]),
            torque_Nm=take(tr.torque[:n]),
            contact_frames=sim.contact_frames,
            contact_impulse_Ns=take(tr.impulse[:n]),
            contact_active=modes >= STICK,
            contact_mode=modes,
            contact_candidates=st[:, SolverStat.CANDIDATES].astype(np.int64),
            pgs_iterations=st[:, SolverStat.ITERATIONS].astype(np.int64),
            pgs_residual=st[:, SolverStat.RESIDUAL].copy(),
            pgs_converged=st[:, SolverStat.CONVERGED] > 0.5,
            complementarity_residual=st[:, SolverStat.COMPLEMENTARITY].copy(),
            cone_residual=st[:, SolverStat.CONE].copy(),
            penetration_residual=st[:, SolverStat.PENETRATION].copy(),
            external_force_frames=tuple(force.frame for force in self.ext),
            external_force_N=take(self.ext_rec[:n]),
            corner_position_m=take(tr.corner_position[: n + 1]),
            corner_velocity_m_s=take(tr.corner_velocity[: n + 1]),
            kinetic_energy_J=take(tr.kinetic_energy[: n + 1]),
            potential_energy_J=take(tr.potential_energy[: n + 1]),
            foot_slip_m=take(tr.foot_slip[: n + 1]),
            ground_height_m=sim.ground_height_m,
            fell=self.fell,
            fall_reason=self.fall_reason,
            fall_time_s=self.fall_time,
            metadata=metadata,
        )


def _as_is(a: np.ndarray) -> np.ndarray:
    return a


_F8 = np.dtype(np.float64)
_TAU_SHAPE = (NJ,)


def _torques_array(tau: object, k: int, t: float) -> np.ndarray:
    """``tau`` if it is a C-contiguous, writable float64 (6,) array, else a checked copy."""
    if (
        type(tau) is not np.ndarray
        or tau.dtype != np.float64
        or tau.shape != (NJ,)
        or not tau.flags.c_contiguous
        or not tau.flags.writeable
    ):
        return _checked_torques(tau, k, t)
    return tau


def _checked_torques(tau: object, k: int, t: float) -> np.ndarray:
    try:
        arr = np.array(tau, dtype=np.float64, order="C")  # a fresh, writable copy
    except (TypeError, ValueError):
        arr = None
    if arr is None or arr.shape != (NJ,):
        raise SimulationError(
            f"at step {k} (t = {t:.6g} s): the controller returned {tau!r}; expected "
            "6 joint torques (N m) in URDF joint order",
            k,
            t,
        )
    return arr


def _initial(x: object, name: str, t0_s: float) -> np.ndarray:
    try:
        arr = np.array(x, dtype=float)
    except (TypeError, ValueError) as exc:
        raise SimulationError(
            f"at step 0 (t = {t0_s} s): {name} is not numeric: {exc}", 0, t0_s
        ) from None
    if arr.shape != (NV,):
        raise SimulationError(
            f"at step 0 (t = {t0_s} s): {name} has shape {arr.shape}, expected (9,)", 0, t0_s
        )
    if not np.all(np.isfinite(arr)):
        raise SimulationError(f"at step 0 (t = {t0_s} s): {name} is not finite: {arr}", 0, t0_s)
    return arr


def _accepts_four_args(fn: Callable[..., object]) -> bool:
    """Whether ``fn`` declares a fourth positional parameter (or ``*args``)."""
    try:
        sig = inspect.signature(fn)
    except (TypeError, ValueError):
        return False
    n = 0
    for p in sig.parameters.values():
        if p.kind is p.VAR_POSITIONAL:
            return True
        if p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD):
            n += 1
    return n >= 4
