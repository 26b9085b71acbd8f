"""Twisting control of RABBIT's virtual constraints: settings, tuning and the control law.

Per control period ``h`` the controller measures ``(q, v)``, evaluates the outputs
``y = q_a - h_d(theta)`` (:mod:`twistwalk.hzd.outputs`), asks the twisting law for the
output accelerations ``v`` (the implicit law by default, the featured one of the fully
actuated robot; the boundary-layer law (10) and the plain law (2) are options), projects
``v`` onto what the point foot can carry (:mod:`twistwalk.hzd.feasible`) and returns the
pre-feedback torques ``u = L_g^-1 (v - L_f)``, held over the period.

Tuning (:func:`tune_rabbit`): the gains come from the paper's rules (3)-(4)
(:func:`twistwalk.control.tuning.tune_twisting`) for a settling time ``T^d`` shorter than
the step, with the disturbance bound ``N`` of the hip push in the outputs' channel,
``N = sup over the orbit of max_i |(H M^-1 J_hip^T F)_i|`` (the analogue of the paper's
(13); the pre-feedback cancels the model exactly, so the push is the only disturbance the
continuous-time rules see). The rules' certificate
(:func:`twistwalk.control.certificate.certify`) is evaluated beside them.

What the tuning promises: each output, a scalar double integrator ``ddy_i = v_i + w_i``
with ``|w_i| <= N``, reaches ``y_i = dy_i = 0`` within ``T^d`` from ``|(y_i, dy_i)| <= r0``.
It promises nothing about the phase ``theta``: once ``y = 0`` the robot moves on the zero
dynamics, which converge to the periodic orbit only step by step, at the rate of the
Poincaré map (:mod:`twistwalk.hzd.poincare`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from twistwalk.control._checks import nonnegative, positive
from twistwalk.control.certificate import Certificate, certify
from twistwalk.control.feasible import FeasibleSet
from twistwalk.control.projection import ProjectionStatus, project_acceleration
from twistwalk.control.tuning import TwistingGains, tune_twisting
from twistwalk.control.twisting import (
    DISCRETISATIONS,
    boundary_layer_law,
    implicit_twisting_law,
    twisting_law,
)
from twistwalk.errors import ModelError, ParameterError, ShapeError
from twistwalk.hzd.feasible import ROW_NAMES, PointFootLimits, project_outputs
from twistwalk.hzd.model import THETA_ROW
from twistwalk.hzd.outputs import (
    OUTPUT_TERMS_SLICES,
    CompiledOutputs,
    LandingCorrection,
    VirtualConstraints,
    decoupling,
    push_disturbance,
)
from twistwalk.hzd.stance import StanceModel

#: Laws of :class:`RabbitControlSettings`.
LAWS = ("implicit", "boundary_layer", "twisting")


@dataclass(frozen=True)
class RabbitControlSettings:
    """Settings of the output controller.

    Attributes
    ----------
    mu1, mu2 : float
        Twisting gains (the same for the four outputs), ``mu2 > mu1 > 0``.
    period_s : float
        Control period ``h`` (torques held over it).
    law : str
        One of :data:`LAWS`.
    boundary_layer : float
        Layer size ``eps`` of the boundary-layer law (unused by the others).
    discretisation : str
        Discretisation of the implicit law (see :mod:`twistwalk.control.twisting`).
    limits : PointFootLimits or None
        Contact and torque rows of the projection; None: no projection.
    """

    mu1: float
    mu2: float
    period_s: float = 1e-3
    law: str = "implicit"
    boundary_layer: float = 0.1
    discretisation: str = "semi-implicit"
    limits: PointFootLimits | None = PointFootLimits()

    def __post_init__(self) -> None:
        mu1, mu2 = positive("mu1", self.mu1), positive("mu2", self.mu2)
        if not mu2 > mu1:
            raise ParameterError(f"mu2={mu2} must exceed mu1={mu1} (twisting condition)")
        positive("period_s", self.period_s)
        positive("boundary_layer", self.boundary_layer)
        if self.law not in LAWS:
            raise ParameterError(f"law={self.law!r} is unknown; use one of {LAWS}")
        if self.discretisation not in DISCRETISATIONS:
            raise ParameterError(
                f"discretisation={self.discretisation!r} is unknown; "
                f"use one of {sorted(DISCRETISATIONS)}"
            )
        if self.limits is not None and not isinstance(self.limits, PointFootLimits):
            raise ParameterError("limits must be a PointFootLimits or None")


@dataclass(frozen=True)
class ControlSample:
    """One evaluation of the controller.

    Attributes
    ----------
    torque_n_m : numpy.ndarray
        Torques to hold (4).
    v_commanded, v_applied : numpy.ndarray
        Output accelerations asked by the law and kept by the projection (rad/s^2).
    y_rad, dy_rad_s : numpy.ndarray
        Outputs and their rates at the sample.
    theta_rad, theta_dot_rad_s, phase : float
        Phase variable, its rate, normalised phase.
    status : ProjectionStatus
        Outcome of the projection (UNCHANGED without one).
    reaction_n : numpy.ndarray
        Predicted ground reaction (F_x, F_z) at the applied ``v`` (no push).
    correction_rad, correction_rate_rad_s : numpy.ndarray
        The landing correction ``h_c`` and its rate (zero without one): ``y_rad +
        correction_rad`` is the error from the designed surface.
    """

    torque_n_m: np.ndarray
    v_commanded: np.ndarray
    v_applied: np.ndarray
    y_rad: np.ndarray
    dy_rad_s: np.ndarray
    theta_rad: float
    theta_dot_rad_s: float
    phase: float
    status: ProjectionStatus
    reaction_n: np.ndarray
    correction_rad: np.ndarray = field(default_factory=lambda: np.zeros(4))
    correction_rate_rad_s: np.ndarray = field(default_factory=lambda: np.zeros(4))


class OutputController:
    """Twisting control of the virtual constraints with the point-foot projection.

    Parameters
    ----------
    stance : StanceModel
        The compiled stance model.
    constraints : VirtualConstraints
        The outputs.
    settings : RabbitControlSettings
        Gains, law, period and limits.
    fast : bool
        Evaluate :meth:`control` through one compiled CasADi call (the outputs, the
        pre-feedback and the point-foot rows, :class:`twistwalk.hzd.outputs.CompiledOutputs`)
        and a scalar implicit law; False: :meth:`control_reference`, the numpy formulation
        (the same formulas; ``tests/hzd/test_fast.py`` compares the two).
    """

    def __init__(
        self,
        stance: StanceModel,
        constraints: VirtualConstraints,
        settings: RabbitControlSettings,
        fast: bool = True,
    ) -> None:
        self.stance = stance
        self.constraints = constraints
        self.settings = settings
        self.fast = bool(fast)
        #: The landing correction in force (None: the designed surface).
        self.correction: LandingCorrection | None = None

    def update_at_landing(self, q, v, blend_phase: float) -> LandingCorrection:
        """Deform the constraints so that the outputs vanish at ``(q, v)`` (the landing).

        ``h_c`` starts at the measured ``y`` and ``dy/dtheta`` and vanishes ``blend_phase``
        (a fraction of the step's phase span, in (0, 1]) later. Stays in force until
        :meth:`clear_correction` or the next update.
        """
        if not 0.0 < float(blend_phase) <= 1.0:
            raise ParameterError(f"blend_phase={blend_phase} must be in (0, 1]")
        q, v = np.asarray(q, dtype=float), np.asarray(v, dtype=float)
        th, th_dot = float(THETA_ROW @ q), float(THETA_ROW @ v)
        if not th_dot > 0.0:
            raise ParameterError(
                f"theta_dot={th_dot:.4g} rad/s at the landing: the phase must "
                "advance for the constraints to be updated"
            )
        if self.fast:  # measured as control() measures, so that y = 0 there exactly alike
            if q.shape != (5,) or v.shape != (5,):
                raise ShapeError(f"stance state must be 5 + 5 numbers, got {q.shape}, {v.shape}")
            r = self._compiled(q, v, _ZERO12)
            y, dy = r[_S["y"]], r[_S["dy"]]
        else:
            out = self.constraints.evaluate(q, v)
            y, dy = out.y_rad, out.dy_rad_s
        self.correction = LandingCorrection(
            y, dy / th_dot, th, th + float(blend_phase) * self.constraints.delta_theta_rad
        )
        return self.correction

    def clear_correction(self) -> None:
        """Return to the designed surface."""
        self.correction = None

    def law(self, y, dy) -> np.ndarray:
        """Return the output accelerations ``v`` asked by the twisting law."""
        s = self.settings
        if s.law == "implicit":
            return implicit_twisting_law(y, dy, s.mu1, s.mu2, s.period_s, s.discretisation)
        if s.law == "boundary_layer":
            return boundary_layer_law(y, dy, s.mu1, s.mu2, s.boundary_layer)
        return twisting_law(y, dy, s.mu1, s.mu2)

    def control(self, q, v) -> ControlSample:
        """Evaluate the controller at the measured stance state ``(q, v)``.

        Raises
        ------
        ShapeError
            If ``q`` or ``v`` is not 5 finite numbers.
        ModelError
            If the decoupling matrix is singular.
        """
        if not self.fast:
            return self.control_reference(q, v)
        q = np.asarray(q, dtype=float)
        v = np.asarray(v, dtype=float)
        if q.shape != (5,) or v.shape != (5,):
            raise ShapeError(f"stance state must be 5 + 5 finite numbers, got {q.shape}, {v.shape}")
        hc = hc_rate = _ZERO4
        c = _ZERO12
        if self.correction is not None:
            c0, c1, c2 = self.correction.offset(float(THETA_ROW @ q))
            c = np.concatenate([c0, c1, c2])
            hc, hc_rate = c0, c1 * float(THETA_ROW @ v)
        r = self._compiled(q, v, c)
        if not np.isfinite(r[-1]):
            if not (np.isfinite(q).all() and np.isfinite(v).all()):
                raise ShapeError("stance state must be 5 + 5 finite numbers")
            raise ModelError(f"decoupling matrix singular at theta={float(THETA_ROW @ q):.4f} rad")
        y, dy, s = r[_S["y"]], r[_S["dy"]], self.settings
        if s.law == "implicit":
            v_cmd, torque = r[_S["v_implicit"]], r[_S["torque_implicit"]]
            reaction, violation = r[_S["reaction_implicit"]], r[_S["violation_implicit"]][0]
        else:
            v_cmd = self.law(y, dy)
            torque, reaction, violation = self._maps(r, v_cmd)
        status, v_app = ProjectionStatus.UNCHANGED, v_cmd
        if s.limits is not None and violation > 0.0:
            fset = FeasibleSet(r[_S["G"]].reshape(11, 4, order="F"), r[_S["h"]], ROW_NAMES, 3)
            proj = project_acceleration(fset, v_cmd, s.limits.weights)
            status, v_app = proj.status, proj.acceleration
            torque, reaction, _ = self._maps(r, v_app)
        return ControlSample(
            torque_n_m=torque,
            v_commanded=v_cmd,
            v_applied=v_app,
            y_rad=y,
            dy_rad_s=dy,
            theta_rad=float(r[_S["theta"]][0]),
            theta_dot_rad_s=float(r[_S["theta_dot"]][0]),
            phase=float(r[_S["phase"]][0]),
            status=status,
            reaction_n=reaction,
            correction_rad=hc,
            correction_rate_rad_s=hc_rate,
        )

    @staticmethod
    def _maps(r, v):
        """Torques, predicted reaction and largest row violation at ``v`` (numpy)."""
        torque = r[_S["torque_gain"]].reshape(4, 4, order="F") @ v + r[_S["torque_offset"]]
        reaction = r[_S["reaction_gain"]].reshape(2, 4, order="F") @ v + r[_S["reaction_offset"]]
        G, h = r[_S["G"]].reshape(11, 4, order="F"), r[_S["h"]]
        return torque, reaction, float(np.max(G @ v - h))

    @cached_property
    def _compiled(self) -> CompiledOutputs:
        lim, s = self.settings.limits, self.settings
        rows = (0.0, 0.0, 0.0) if lim is None else (
            lim.friction_mu, lim.normal_force_min_n, lim.torque_limit_n_m,
        )  # fmt: skip
        h = float(s.period_s)
        c = 0.5 * h * h if s.discretisation == "zoh" else h * h
        return CompiledOutputs(self.stance, self.constraints, rows, (s.mu1, s.mu2, h, c))

    def control_reference(self, q, v) -> ControlSample:
        """Evaluate :meth:`control` in numpy, each term by its own function.

        The stance terms, the outputs, the pre-feedback, the law and the projection: the
        reference of the compiled path.
        """
        terms = self.stance.terms(q, v)
        out = self.constraints.evaluate(q, v, self.correction)
        hc, hc_rate = np.zeros(4), np.zeros(4)
        if self.correction is not None:
            c0, c1, _ = self.correction.offset(out.theta_rad)
            hc, hc_rate = c0, c1 * out.theta_dot_rad_s
        dec = decoupling(terms, out)
        v_cmd = self.law(out.y_rad, out.dy_rad_s)
        status, v_app = ProjectionStatus.UNCHANGED, v_cmd
        if self.settings.limits is not None:
            proj = project_outputs(dec, self.settings.limits, v_cmd)
            status, v_app = proj.status, proj.acceleration
        return ControlSample(
            torque_n_m=dec.torque(v_app),
            v_commanded=v_cmd,
            v_applied=v_app,
            y_rad=out.y_rad,
            dy_rad_s=out.dy_rad_s,
            theta_rad=out.theta_rad,
            theta_dot_rad_s=out.theta_dot_rad_s,
            phase=out.phase,
            status=status,
            reaction_n=dec.reaction_gain @ v_app + dec.reaction_offset,
            correction_rad=hc,
            correction_rate_rad_s=hc_rate,
        )


_S = OUTPUT_TERMS_SLICES
_ZERO4 = np.zeros(4)
_ZERO4.flags.writeable = False
_ZERO12 = np.zeros(12)
_ZERO12.flags.writeable = False


@dataclass(frozen=True)
class RabbitTuning:
    """The disturbance bound, the rules' gains and their certificate.

    Attributes
    ----------
    N : float
        ``sup max_i |w_i|`` of the push over the orbit (rad/s^2).
    N_per_output : numpy.ndarray
        ``sup |w_i|`` per output.
    push_force_n : tuple of float
        The hip force (F_x, F_z) used.
    rules : TwistingGains
        :func:`tune_twisting`'s result (gains, terms, binding terms).
    certificate : Certificate or None
        The certificate of those gains (None if not requested).
    """

    N: float
    N_per_output: np.ndarray
    push_force_n: tuple[float, float]
    rules: TwistingGains
    certificate: Certificate | None

    def settings(self, **changes) -> RabbitControlSettings:
        """Return controller settings with the rules' gains (``changes`` override fields)."""
        return RabbitControlSettings(
            **{"mu1": float(self.rules.mu1), "mu2": float(self.rules.mu2), **changes}
        )


def push_bound(
    stance: StanceModel, constraints: VirtualConstraints, push_force_n, samples: int = 201
) -> np.ndarray:
    """``sup |H M^-1 J_hip^T F|`` per output over the constraint surface (theta+ .. theta-).

    ``M``, ``H`` and ``J_hip`` depend on the configuration only, which on the surface is a
    function of ``theta``; ``samples`` uniform values of ``theta`` are taken.
    """
    if int(samples) < 2:
        raise ParameterError(f"samples={samples} must be >= 2")
    sup = np.zeros(4)
    for th in np.linspace(constraints.theta_plus_rad, constraints.theta_minus_rad, int(samples)):
        q, _, _ = constraints.surface(th)
        terms = stance.terms(q, np.zeros(5))
        w = push_disturbance(terms, constraints.evaluate(q, np.zeros(5)), push_force_n)
        sup = np.maximum(sup, np.abs(w))
    return sup


def tune_rabbit(
    stance: StanceModel,
    constraints: VirtualConstraints,
    settling_time_s: float,
    r0: float,
    push_force_n=(50.0, 2.5),
    certificate: bool = True,
    **rules,
) -> RabbitTuning:
    """N of the push over the orbit, the rules' gains for ``T^d``, and their certificate.

    Parameters
    ----------
    stance, constraints
        The robot and the outputs.
    settling_time_s : float
        Prescribed settling time ``T^d`` (should be shorter than the step).
    r0 : float
        Radius of the outputs' initial error (y_i, dy_i) the gains must cover.
    push_force_n : pair of float
        Hip force (F_x, F_z), N.
    certificate : bool
        Evaluate :func:`certify` (a few seconds).
    **rules
        Passed to :func:`tune_twisting` (``beta``, ``eta``, ``mu1``, ...).
    """
    positive("settling_time_s", settling_time_s)
    positive("r0", r0)
    force = tuple(float(f) for f in push_force_n)
    if len(force) != 2 or not np.all(np.isfinite(force)):
        raise ParameterError(f"push_force_n={push_force_n!r} must be two finite numbers")
    per = push_bound(stance, constraints, force)
    N = nonnegative("N", float(np.max(per)))
    gains = tune_twisting(N, r0, settling_time_s, **rules)
    cert = certify(gains, N, r0, settling_time_s, samples=2000) if certificate else None
    return RabbitTuning(N, per, force, gains, cert)
