"""The implicit law's time constant λ (``law_time_constant_s``): the law, both controllers.

Why the option exists (docs/transfer.md): at step h_s = h the implicit twisting law is a
deadbeat law near the origin (linear gain 1/h² on e1), which a compliant contact's lag
turns into a limit cycle; solved at step λ > h its gain is bounded by 1/λ².
"""

import numpy as np
import pytest

from twistwalk.control.compiled import CompiledWalkingController
from twistwalk.control.feasible import FeasibleProjector
from twistwalk.control.twisting import implicit_twisting_law
from twistwalk.control.walking import WalkingController
from twistwalk.errors import ParameterError
from twistwalk.gaitopt import load_default_reference
from twistwalk.model import load_biped
from twistwalk.pipeline.scenario import (
    ScenarioOptions,
    authority_report,
    contact_limits,
    dcm_barrier,
    featured_options,
    initial_error_direction,
    tune_for_scenario,
    with_authority_gains,
)
from twistwalk.sim import ExternalForce, Simulator

TOL = 1e-10
MU1, MU2 = 12.08, 24.39


@pytest.fixture(scope="module")
def biped():
    return load_biped()


@pytest.fixture(scope="module")
def reference():
    return load_default_reference()


def _lagged_loop(h_law_s: float, h_s: float = 1e-3, lag_s: float = 0.01, t_s: float = 3.0):
    """Double integrator driven through a first-order lag (a compliant contact's stand-in).

    Returns (mean |Δu| per step, max |e1|) over the last second.
    """
    e1, e2, applied = 0.05, 0.0, 0.0
    us, es = [], []
    for _ in range(int(round(t_s / h_s))):
        u = float(implicit_twisting_law(np.array([e1]), np.array([e2]), MU1, MU2, h_law_s)[0])
        applied += h_s / lag_s * (u - applied)
        e2 += h_s * applied
        e1 += h_s * e2
        us.append(u)
        es.append(e1)
    n = int(round(1.0 / h_s))
    return float(np.abs(np.diff(us[-n:])).mean()), float(np.abs(es[-n:]).max())


def test_deadbeat_law_chatters_through_a_lag_and_lambda_removes_it():
    """The mechanism on a known case: lag 10 ms, h = 1 ms.

    At h_s = h the loop keeps a limit cycle (|e1| several mrad, u jumping by ~1 rad/s² per
    step); at λ = 20 ms it converges (|e1| < 1e-9 rad, u still).
    """
    du_h, e_h = _lagged_loop(1e-3)
    du_l, e_l = _lagged_loop(0.02)
    assert e_h > 1e-3 and du_h > 0.5
    assert e_l < 1e-9 and du_l < 1e-9


def test_lambda_bounds_the_linear_gain_near_the_origin():
    """Near the origin (|e1| < λ² (μ2 − μ1), e2 = 0) the law is u = −e1 / λ²."""
    lam = 0.02
    e1 = np.array([1e-4, -2e-4, 3e-3])
    u = implicit_twisting_law(e1, np.zeros(3), MU1, MU2, lam)
    np.testing.assert_allclose(u, -e1 / lam**2, rtol=1e-12)
    u_h = implicit_twisting_law(e1[:2], np.zeros(2), MU1, MU2, 2e-4)  # at h_s = h = 2e-4
    assert np.all(np.abs(u_h) > 10 * np.abs(-e1[:2] / lam**2))


def _controller(cls, biped, reference, opts, tuning, lam, pitch=0.15):
    return cls(
        biped, reference, tuning.get("mu1_per_joint", tuning["mu1"]),
        tuning.get("mu2_per_joint", tuning["mu2"]), opts.boundary_layer,
        stance=reference.stance, law="implicit", control_period_s=opts.dt_s,
        law_time_constant_s=lam, projector=FeasibleProjector(biped, contact_limits(opts)),
        dcm_barrier=dcm_barrier(biped, reference, opts), landing_pitch_max_rad=pitch,
    )  # fmt: skip


def test_controller_uses_lambda_and_default_is_the_control_period(biped, reference):
    opts = ScenarioOptions(law="implicit", contact_feasible=True)
    tuning = tune_for_scenario(biped, reference, opts)
    plain = _controller(WalkingController, biped, reference, opts, tuning, None)
    slow = _controller(WalkingController, biped, reference, opts, tuning, 0.02)
    assert plain.law_h_s == opts.dt_s and slow.law_h_s == 0.02
    e1, e2 = np.full(6, 1e-4), np.zeros(6)
    np.testing.assert_allclose(slow._law(e1, e2), -e1 / 0.02**2, rtol=1e-12)
    np.testing.assert_array_equal(
        plain._law(e1, e2), implicit_twisting_law(e1, e2, plain.mu1, plain.mu2, opts.dt_s)
    )


@pytest.mark.parametrize(
    "kw",
    [
        dict(law="boundary-layer", law_time_constant_s=0.02),
        dict(law="implicit", law_time_constant_s=0.0),
        dict(law="implicit", law_time_constant_s=-0.01),
        dict(law="implicit", law_time_constant_s=float("nan")),
        dict(law="implicit", law_time_constant_s=True),
    ],
)
def test_lambda_is_checked(biped, reference, kw):
    with pytest.raises(ParameterError, match="law_time_constant_s"):
        WalkingController(biped, reference, MU1, MU2, control_period_s=1e-3, **kw)


class _Recorder:
    def __init__(self, ctl):
        self.ctl, self.calls, self.torques = ctl, [], []

    def __call__(self, t, q9, v9, contact):
        self.calls.append((t, q9.copy(), v9.copy(), contact.active.copy()))
        tau = self.ctl(t, q9, v9, contact)
        self.torques.append(tau.copy())
        return tau


class _Contact:
    def __init__(self, frames, active):
        self.frames, self.active = frames, active


@pytest.mark.parametrize(("h_s", "pitch"), [(1e-3, 0.15), (2e-3, 0.05)])
def test_compiled_equals_python_with_lambda(biped, reference, h_s, pitch):
    """Featured controller with λ = 20 ms from an initial error of 0.05 rad, push included
    (and at h = 2e-3 the transfer candidate's landing pitch 0.05 rad, which does not bind
    in this engine: its landings are flat within 5 mrad): the compiled twin agrees with the
    Python controller call by call; without λ the same inputs give other torques (the
    comparison can fail)."""
    opts = featured_options(dt_s=h_s, initial_error_rad=0.05, steps=3)
    tuning = tune_for_scenario(biped, reference, opts)
    auth = authority_report(biped, reference, opts, tuning)["authority"]["per_joint_rad_s2"]
    tuning = with_authority_gains(tuning, auth)  # the featured (adapted) stance-ankle gains
    py = _controller(WalkingController, biped, reference, opts, tuning, 0.02, pitch)
    rec = _Recorder(py)
    d = initial_error_direction(biped, reference, opts.initial_error_rad)
    q9, v9 = biped.stance_to_floating(reference.q[0] + 0.05 * d, reference.v[0], reference.stance)
    sim = Simulator(biped, dt_s=opts.dt_s, friction_coefficient=opts.friction_coefficient)
    push = ExternalForce("torso", tuple(opts.push_force_N), opts.push_start_s, opts.push_duration_s)
    res = sim.run(q9, v9, (opts.steps + 1) * reference.step_time_s, rec, [push])
    assert not res.fell and py.steps >= 3
    frames = sim.contact_frames

    def replay(ctl):
        return np.array([ctl(t, q, v, _Contact(frames, a)) for t, q, v, a in rec.calls])

    ctl = _controller(CompiledWalkingController, biped, reference, opts, tuning, 0.02, pitch)
    tau = replay(ctl)
    py_log, c_log = py.log(), ctl.log()
    assert float(np.max(np.abs(np.array(rec.torques) - tau))) <= TOL
    for name in ("e1", "e2", "u", "torque_stance_Nm"):
        assert float(np.max(np.abs(getattr(py_log, name) - getattr(c_log, name)))) <= TOL, name
    for name in ("projection_status", "impact_times_s", "scuff_times_s", "step_index",
                 "impact_phase"):  # fmt: skip
        assert np.array_equal(getattr(py_log, name), getattr(c_log, name)), name
    plain = _controller(CompiledWalkingController, biped, reference, opts, tuning, None, pitch)
    assert float(np.max(np.abs(np.array(rec.torques) - replay(plain)))) > 1.0


def test_scenario_option_reaches_the_controller(biped, reference):
    from twistwalk.pipeline.scenario import _controller as scenario_controller

    opts = featured_options(law_time_constant_s=0.03, law_time_constant_scope="all")
    tuning = tune_for_scenario(biped, reference, opts)
    assert scenario_controller(biped, reference, opts, tuning).law_h_s == 0.03
    at_h = featured_options(law_time_constant_s=None)  # the law at the control period
    assert scenario_controller(biped, reference, at_h, tuning).law_h_s == 2e-4
    # featured: lambda on a compliant contact only (MuJoCo), the own rigid engine at h
    assert scenario_controller(biped, reference, featured_options(), tuning).law_h_s == 2e-4
    soft = featured_options(engine="mujoco")
    assert soft.law_step_s == 0.02
    assert scenario_controller(biped, reference, soft, tuning).law_h_s == 0.02
    pitched = featured_options(landing_pitch_max_rad=0.1)
    assert scenario_controller(biped, reference, pitched, tuning).landing_pitch_max_rad == 0.1
    assert scenario_controller(biped, reference, opts, tuning).landing_pitch_max_rad == 0.05
    plain = ScenarioOptions(law="implicit", contact_feasible=True)  # not featured: today's rule
    assert scenario_controller(biped, reference, plain, tuning).landing_pitch_max_rad == 0.15


def test_law_time_constant_scope():
    """'all': lambda in every engine; 'compliant': only in MuJoCo; anything else refused."""
    lam = dict(law="implicit", law_time_constant_s=0.02)
    for engine in ("twistwalk", "mujoco"):
        assert ScenarioOptions(**lam, engine=engine).law_step_s == 0.02
    assert ScenarioOptions(**lam, law_time_constant_scope="compliant").law_step_s is None
    assert ScenarioOptions(**lam, law_time_constant_scope="compliant",
                           engine="mujoco").law_step_s == 0.02  # fmt: skip
    assert ScenarioOptions(law="implicit", law_time_constant_scope="compliant",
                           engine="mujoco").law_step_s is None  # fmt: skip
    with pytest.raises(ParameterError, match="law_time_constant_scope='soft' must be one of"):
        ScenarioOptions(**lam, law_time_constant_scope="soft")

