"""The compiled walking controller against the Python reference, call by call over a walk."""

import functools

import daqp
import numpy as np
import pytest

from twistwalk.control._kernels.qp import QP_INFEASIBLE, QP_OPTIMAL, project_weighted
from twistwalk.control.compiled import (
    CompiledWalkingController,
    check_chain,
    planar_chain,
)
from twistwalk.control.feasible import FeasibleProjector, ProjectionStatus
from twistwalk.control.walking import WalkingController
from twistwalk.errors import ModelError, ParameterError
from twistwalk.gaitopt import load_default_reference
from twistwalk.model import load_biped
from twistwalk.pipeline.scenario import (
    ScenarioOptions,
    authority_adapted_gains,
    authority_report,
    contact_limits,
    initial_error_direction,
    tune_for_scenario,
)
from twistwalk.sim import ExternalForce, Simulator

TOL = 1e-10
FIELDS = ("time_s", "t_ref_s", "q", "v", "q_ref", "v_ref", "a_ref", "e1", "e2", "u",
          "torque_stance_Nm")  # fmt: skip
EXACT = ("stance", "step_index", "impact_phase", "zmp_bounded", "projection_status", "scuff",
         "impact_times_s", "scuff_times_s")  # fmt: skip


@pytest.fixture(scope="module")
def biped():
    return load_biped()


@pytest.fixture(scope="module")
def reference():
    return load_default_reference()


def _controller(cls, biped, reference, opts, tuning, **kw):
    projector = FeasibleProjector(biped, contact_limits(opts)) if opts.contact_feasible else None
    return cls(
        biped, reference, tuning["mu1"], tuning["mu2"], opts.boundary_layer,
        stance=reference.stance, law=opts.law, control_period_s=opts.dt_s, projector=projector,
        **kw,
    )  # fmt: skip


class _Recorder:
    """Call the Python controller and keep every call's input (time, state, contact flags)."""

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


def _walk(biped, reference, opts, tuning=None):
    """The Python controller in the closed loop: its log, torques and recorded inputs."""
    tuning = tuning or tune_for_scenario(biped, reference, opts)
    py = _controller(WalkingController, biped, reference, opts, tuning)
    rec = _Recorder(py)
    q0 = reference.q[0] + opts.initial_error_rad * initial_error_direction(
        biped, reference, opts.initial_error_rad
    )
    q9, v9 = biped.stance_to_floating(q0, reference.v[0], reference.stance)
    sim = Simulator(biped, dt_s=opts.dt_s, friction_coefficient=opts.friction_coefficient)
    push = ExternalForce("torso", tuple(opts.push_force_N), opts.push_start_s, opts.push_duration_s)
    res = sim.run(q9, v9, (opts.steps + 1) * reference.step_time_s, rec, [push])
    return tuning, py, rec, sim.contact_frames, res


def _replay(ctl, rec, frames):
    return np.array([ctl(t, q, v, _Contact(frames, a)) for t, q, v, a in rec.calls])


def _compare(py_log, c_log, py_tau, c_tau, limit):
    worst = {name: float(np.max(np.abs(getattr(py_log, name) - getattr(c_log, name))))
             for name in FIELDS}  # fmt: skip
    worst["torques"] = float(np.max(np.abs(py_tau - c_tau)))
    for name in EXACT:
        a, b = getattr(py_log, name), getattr(c_log, name)
        assert a.shape == b.shape and np.array_equal(a, b), name
    # a saturation flag may differ only where the torque sits on the limit (a projection
    # that binds the torque row puts it there to rounding)
    differ = py_log.saturated != c_log.saturated
    at_limit = np.abs(np.abs(py_log.torque_stance_Nm) - limit) < 1e-9
    assert np.all(at_limit[differ])
    return worst


@pytest.fixture(scope="module")
def default_walk(biped, reference):
    """The scenario's 8 steps with the push, implicit law and contact-feasible projection."""
    return _walk(biped, reference, ScenarioOptions(law="implicit", contact_feasible=True))


@pytest.mark.parametrize("qp", ["compiled", "daqp"])
def test_compiled_equals_python_over_the_default_walk(biped, reference, default_walk, qp):
    tuning, py, rec, frames, res = default_walk
    opts = ScenarioOptions(law="implicit", contact_feasible=True)
    assert not res.fell and len(py.impact_times_s) == 9
    ctl = _controller(CompiledWalkingController, biped, reference, opts, tuning, qp=qp)
    tau = _replay(ctl, rec, frames)
    c_log, py_log = ctl.log(), py.log()
    worst = _compare(py_log, c_log, np.array(rec.torques), tau, biped.torque_limit_Nm[0])
    assert max(worst.values()) <= TOL, worst
    # the walk exercises every part: projections, impacts and their resolution
    assert np.count_nonzero(py_log.projection_status == ProjectionStatus.PROJECTED) > 100
    assert py_log.impact_phase.any() and not py_log.impact_phase.all()
    assert ctl.stance == py.stance and ctl.steps == py.steps == 9
    assert ctl.zmp_bounded == py.zmp_bounded and ctl.infeasible_count == py.infeasible_count


@pytest.mark.parametrize("law", ["boundary-layer", "sign"])
def test_compiled_equals_python_other_laws_without_projection(biped, reference, law):
    opts = ScenarioOptions(law=law, steps=1)
    tuning, py, rec, frames, _ = _walk(biped, reference, opts)
    ctl = _controller(CompiledWalkingController, biped, reference, opts, tuning)
    tau = _replay(ctl, rec, frames)
    worst = _compare(py.log(), ctl.log(), np.array(rec.torques), tau, biped.torque_limit_Nm[0])
    assert max(worst.values()) <= TOL, worst
    assert np.all(ctl.log().projection_status == -1)


def test_comparison_detects_a_different_gain(biped, reference, default_walk):
    """The failing case: a 1e-6 relative change of mu1 shows far above the tolerance."""
    tuning, py, rec, frames, _ = default_walk
    opts = ScenarioOptions(law="implicit", contact_feasible=True)
    other = dict(tuning, mu1=tuning["mu1"] * (1 + 1e-6))
    ctl = _controller(CompiledWalkingController, biped, reference, opts, other)
    tau = _replay(ctl, rec, frames)
    assert float(np.max(np.abs(np.array(rec.torques) - tau))) > 1e3 * TOL


def test_planar_dynamics_check_against_pinocchio(biped):
    mdl = biped.stance_models["left"]
    chain = planar_chain(mdl, ("hip",))
    check_chain(mdl, chain, ("hip",), seed=7)  # passes
    wrong = chain._replace(inertia_yy=chain.inertia_yy * (1 + 1e-6))
    with pytest.raises(ModelError, match=r"D \(crba\) differs from Pinocchio's"):
        check_chain(mdl, wrong, ("hip",), seed=7)
    moved = chain._replace(point_offset_xz=chain.point_offset_xz + 1e-6)
    with pytest.raises(ModelError, match="hip position differs"):
        check_chain(mdl, moved, ("hip",), seed=7)


def _daqp(G, h, c, w):
    m = G.shape[0]
    x, _, flag, _ = daqp.solve(np.diag(2 * w), -2 * w * c, G, h, np.full(m, -1e30),
                               np.zeros(m, dtype=np.intc))  # fmt: skip
    return np.asarray(x), flag


def test_compiled_qp_equals_daqp_on_random_sets():
    rng = np.random.default_rng(3)
    w = np.array([1.0, 10, 10, 100, 100, 100])
    work, out, solved = np.zeros((30, 17)), np.zeros(6), 0
    for _ in range(300):
        G = rng.normal(size=(17, 6))
        h = rng.uniform(0.1, 1.0, 17)
        c = rng.normal(scale=3.0, size=6)
        ref, flag = _daqp(G, h, c, w)
        status = project_weighted(G, h, c, w, 1e-9, out, work)
        assert flag == 1 and status == QP_OPTIMAL
        assert np.max(np.abs(out - ref)) <= 1e-10
        solved += np.any(G @ c > h)
    assert solved > 250  # most commands were infeasible: the projection did work


def test_compiled_qp_reports_an_empty_set():
    G = np.zeros((17, 6))
    G[0, 0], G[1, 0] = 1.0, -1.0
    h = np.ones(17)
    h[0], h[1] = -1.0, -1.0  # a0 <= -1 and a0 >= 1
    out = np.zeros(6)
    assert project_weighted(G, h, np.zeros(6), np.ones(6), 1e-9, out, np.zeros((30, 17))) == (
        QP_INFEASIBLE
    )


def test_qp_argument_is_checked(biped, reference):
    with pytest.raises(ParameterError, match=r"qp='osqp' must be one of \['compiled', 'daqp'\]"):
        CompiledWalkingController(biped, reference, 1.0, 1.0, qp="osqp")


def test_compiled_controller_without_contact_state(biped, reference):
    """Called with three arguments (no contact): no events, the same torques as the Python one."""
    make = functools.partial(CompiledWalkingController, biped, reference, 5.0, 3.0)
    ctl, py = make(), WalkingController(biped, reference, 5.0, 3.0)
    q9, v9 = biped.stance_to_floating(reference.q[3], reference.v[3], "left")
    for t in (0.0, 0.1, 0.2):
        assert np.max(np.abs(ctl(t, q9, v9) - py(t, q9, v9))) <= TOL
    assert ctl.log().impact_times_s.size == 0 and not ctl.in_impact_phase


def test_empty_feasible_set_takes_the_python_least_violation_path(biped, reference):
    """F_z >= 5 kN cannot hold: every projected call is INFEASIBLE, in both controllers.

    The least-violation answer is ill-conditioned (its first stage is regularised by
    1e-9, its second relaxes the rows by 1e-7): the Python path alone moves its torques
    by ~1e-4 N m when h is perturbed by 1e-13 relative. So the torques are compared to
    1e-3 N m here, not 1e-10; the statuses and the count exactly.
    """
    from twistwalk.control.feasible import ContactLimits

    def make(cls):
        proj = FeasibleProjector(biped, ContactLimits(min_normal_force_N=5000.0))
        return cls(biped, reference, 5.0, 3.0, law="implicit", control_period_s=1e-3,
                   projector=proj)  # fmt: skip

    ctl, py = make(CompiledWalkingController), make(WalkingController)
    for k in (2, 6, 10):
        q9, v9 = biped.stance_to_floating(reference.q[k], reference.v[k], "left")
        t = float(reference.t_s[k])
        assert np.max(np.abs(ctl(t, q9, v9) - py(t, q9, v9))) <= 1e-3
    c_log, py_log = ctl.log(), py.log()
    assert np.all(py_log.projection_status == ProjectionStatus.INFEASIBLE)
    assert np.array_equal(c_log.projection_status, py_log.projection_status)
    assert np.max(np.abs(c_log.e1 - py_log.e1)) <= TOL
    assert ctl.infeasible_count == py.infeasible_count == 3


def test_compiled_equals_python_with_per_joint_gains(biped, reference):
    """Per-joint (mu1_i, mu2_i) (authority-adapted on every joint with b_i < D), push included."""
    opts = ScenarioOptions(law="implicit", contact_feasible=True, steps=3)
    tuning = tune_for_scenario(biped, reference, opts)
    b = authority_report(biped, reference, opts, tuning)["authority"]["per_joint_rad_s2"]
    mu1, mu2, idx = authority_adapted_gains(tuning["mu1"], tuning["mu2"], b, joints=None)
    assert idx == (0, 1, 2) and len(set(mu1)) == 4  # distinct gains per joint
    per_joint = dict(tuning, mu1=mu1, mu2=mu2)
    _, py, rec, frames, res = _walk(biped, reference, opts, per_joint)
    assert not res.fell and len(py.impact_times_s) >= 3 and py.steps >= 3  # push included
    ctl = _controller(CompiledWalkingController, biped, reference, opts, per_joint)
    tau = _replay(ctl, rec, frames)
    worst = _compare(py.log(), ctl.log(), np.array(rec.torques), tau, biped.torque_limit_Nm[0])
    assert max(worst.values()) <= TOL, worst
    # the failing case: the scalar gains in the compiled controller differ far above TOL
    scalar = _controller(CompiledWalkingController, biped, reference, opts, tuning)
    assert float(np.max(np.abs(np.array(rec.torques) - _replay(scalar, rec, frames)))) > 1e3 * TOL


def _barrier_walk(biped, reference, opts, barrier):
    """The Python controller with the balance barrier in the closed loop (as :func:`_walk`)."""
    from twistwalk.pipeline.scenario import dcm_barrier

    tuning = tune_for_scenario(biped, reference, opts)
    bar = dcm_barrier(biped, reference, opts) if barrier is None else barrier
    py = _controller(WalkingController, biped, reference, opts, tuning, dcm_barrier=bar)
    rec = _Recorder(py)
    q0 = reference.q[0] + opts.initial_error_rad * initial_error_direction(
        biped, reference, opts.initial_error_rad
    )
    q9, v9 = biped.stance_to_floating(q0, reference.v[0], reference.stance)
    sim = Simulator(biped, dt_s=opts.dt_s, friction_coefficient=opts.friction_coefficient)
    push = ExternalForce("torso", tuple(opts.push_force_N), opts.push_start_s, opts.push_duration_s)
    res = sim.run(q9, v9, (opts.steps + 1) * reference.step_time_s, rec, [push])
    return tuning, bar, py, rec, sim.contact_frames, res


@pytest.mark.parametrize("qp", ["compiled", "daqp"])
def test_compiled_equals_python_with_the_balance_barrier(biped, reference, qp):
    """The balance barrier on, from an initial error of 0.05 rad (push included): the rows
    bind in the first step, and the two controllers agree call by call."""
    opts = ScenarioOptions(law="implicit", contact_feasible=True, dcm_barrier=True,
                           initial_error_rad=0.05, steps=3)  # fmt: skip
    tuning, bar, py, rec, frames, res = _barrier_walk(biped, reference, opts, None)
    assert not res.fell and py.steps >= 3
    ctl = _controller(CompiledWalkingController, biped, reference, opts, tuning, qp=qp,
                      dcm_barrier=bar)  # fmt: skip
    tau = _replay(ctl, rec, frames)
    py_log = py.log()
    worst = _compare(py_log, ctl.log(), np.array(rec.torques), tau, biped.torque_limit_Nm[0])
    assert max(worst.values()) <= TOL, worst
    assert np.count_nonzero(py_log.projection_status == ProjectionStatus.PROJECTED) > 100
    # the failing case: the same inputs without the barrier give other torques
    plain = _controller(CompiledWalkingController, biped, reference, opts, tuning, qp=qp)
    assert float(np.max(np.abs(np.array(rec.torques) - _replay(plain, rec, frames)))) > 1.0


def test_borrowed_records_are_views_of_the_same_memory():
    """layout.borrowed: the same arrays (shape, strides, memory) in a nested record; scalars."""
    from typing import NamedTuple

    from numba import njit

    from twistwalk.control._kernels.layout import PlanarChain, borrowed

    class Rec(NamedTuple):
        a: np.ndarray
        b: np.ndarray
        scale: float
        chain: PlanarChain

    @njit
    def write_through(rec):
        r = borrowed(rec)
        for i in range(r.a.shape[0]):
            r.a[i] = r.scale * i
        r.b[1, 2] = -1.0
        r.chain.parent[0] = 7
        return r.b.shape, r.b.strides, r.chain.support.shape, r.scale

    chain = planar_chain(load_biped().floating_model, ("torso",))
    base = np.zeros((4, 6))
    rec = Rec(a=np.zeros(5), b=base[:, ::2], scale=2.5, chain=chain)
    shape, strides, support_shape, scale = write_through(rec)
    assert shape == rec.b.shape and strides == rec.b.strides  # a strided view stays one
    assert support_shape == chain.support.shape and scale == 2.5
    np.testing.assert_array_equal(rec.a, 2.5 * np.arange(5))
    assert base[1, 4] == -1.0 and np.count_nonzero(base) == 1
    assert chain.parent[0] == 7
