"""RABBIT's compiled closed loop against the Python reference of the same formulation.

The compiled paths (``OutputController(fast=True)``, ``HybridEngine(fast=True)``) against
``fast=False``: the numpy outputs, pre-feedback, law and projection, and one CasADi call
per RK4 stage. The RK4 steps are the same operations (bit for bit); the controller's
solves round differently (1e-13), which the sliding-mode law amplifies by up to 1/h^2 in
its command.
"""

import casadi as ca
import numpy as np
import pytest

from twistwalk.control.projection import ProjectionStatus
from twistwalk.control.twisting import implicit_twisting_law
from twistwalk.hzd.control import OutputController, tune_rabbit
from twistwalk.hzd.feasible import PointFootLimits
from twistwalk.hzd.metrics import walk_settling
from twistwalk.hzd.outputs import LandingCorrection, VirtualConstraints, implicit_law_symbolic
from twistwalk.hzd.poincare import section_state
from twistwalk.hzd.scenario import RabbitScenario, build_closed_loop, orbit_post_impact_state
from twistwalk.hzd.simulate import EngineSettings, HipPush, HybridEngine
from twistwalk.hzd.stance import StanceModel, rk4_reference

PERIOD_S, DT_S = 2e-3, 5e-4
#: A push whose edges fall inside RK4 steps (the split steps are taken there).
PUSH = HipPush(force_n=(50.0, 2.5), start_s=1.00013, duration_s=0.0701)


@pytest.fixture(scope="module")
def stance(rabbit):
    return StanceModel(rabbit)


@pytest.fixture(scope="module")
def constraints(gait):
    return VirtualConstraints.of(gait)


@pytest.fixture(scope="module")
def tuning(stance, constraints):
    return tune_rabbit(stance, constraints, 0.4, 0.05, certificate=False)


def _law_cases(rng):
    """Errors of every branch of the enumeration, the ties (e1 = 0, both 0) among them."""
    e1 = np.concatenate([rng.normal(0, s, 400) for s in (1e-7, 1e-5, 1e-3, 1e-1)])
    e2 = np.concatenate([rng.normal(0, s, 400) for s in (1e-4, 1e-2, 1e-1, 1.0)])
    e1[::7], e2[::11] = 0.0, 0.0
    return e1, e2


@pytest.mark.parametrize("h", [1e-3, 2.0**-10])  # 2^-10: the ties p1 == p2 (e1 = 0) are exact
@pytest.mark.parametrize("discretisation", ["semi-implicit", "zoh"])
def test_symbolic_implicit_law_bit_for_bit(discretisation, h):
    e1, e2 = _law_cases(np.random.default_rng(0))
    mu1, mu2 = 28.28, 57.12
    c = 0.5 * h * h if discretisation == "zoh" else h * h
    if h == 2.0**-10:  # and lo + c_mid = 0 exactly: p1 = mu1 - mu2 with p2 = -0
        e1[:5], e2[:5] = (mu2 - mu1) * c, 0.0
        assert np.all(-(e1[:5] + h * e2[:5]) / c == mu1 - mu2)
    a, b = ca.SX.sym("a", e1.size), ca.SX.sym("b", e1.size)
    fn = ca.Function("law", [a, b], [implicit_law_symbolic(a, b, mu1, mu2, h, c)])
    u = np.array(fn(e1, e2)).ravel()
    ref = implicit_twisting_law(e1, e2, mu1, mu2, h, discretisation)
    assert np.array_equal(u, ref)
    for v in (mu1 + mu2, -(mu1 + mu2)):  # both saturations and interior values occur
        assert np.any(u == v)
    assert np.sum(np.abs(u) < mu1 + mu2) > 100


def _states(constraints, gait, n, seed):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        th = rng.uniform(gait.theta_plus_rad, gait.theta_minus_rad)
        q, dq, _ = constraints.surface(th)
        scale = rng.choice([1e-6, 1e-3, 3e-2])
        v = dq * np.sqrt(gait.w_plus_rad2_s2)
        yield q + scale * rng.standard_normal(5), v + 10 * scale * rng.standard_normal(5)


@pytest.mark.parametrize(
    "limits",
    [
        PointFootLimits(),
        PointFootLimits(torque_limit_n_m=20.0, friction_mu=0.3),  # rows bind often
        PointFootLimits(normal_force_min_n=2000.0),  # the set is empty: least violation
        None,
    ],
)
@pytest.mark.parametrize("law", ["implicit", "boundary_layer"])
def test_compiled_controller_matches_the_reference(stance, constraints, gait, tuning, limits, law):
    s = tuning.settings(limits=limits, law=law)
    fast = OutputController(stance, constraints, s)
    ref = OutputController(stance, constraints, s, fast=False)
    statuses = []
    for k, (q, v) in enumerate(_states(constraints, gait, 60, 1)):
        corr = None
        if k % 3 == 0:
            th = float(q[0] + q[1] + 0.5 * q[2])
            corr = LandingCorrection(
                0.02 * np.sin(np.arange(4.0) + k), 0.1 * np.ones(4), th - 0.01, th + 0.1
            )
        fast.correction = ref.correction = corr
        a, b = fast.control(q, v), ref.control(q, v)
        np.testing.assert_allclose(a.y_rad, b.y_rad, rtol=0, atol=1e-13)
        np.testing.assert_allclose(a.dy_rad_s, b.dy_rad_s, rtol=0, atol=1e-12)
        assert (a.theta_rad, a.phase) == pytest.approx((b.theta_rad, b.phase), abs=1e-14)
        # the law on the compiled outputs is the reference law, bit for bit
        assert np.array_equal(a.v_commanded, ref.law(a.y_rad, a.dy_rad_s))
        assert a.status == b.status
        statuses.append(int(a.status))
        np.testing.assert_allclose(a.v_commanded, b.v_commanded, rtol=0, atol=1e-5)
        np.testing.assert_allclose(a.v_applied, b.v_applied, rtol=1e-7, atol=1e-5)
        np.testing.assert_allclose(a.torque_n_m, b.torque_n_m, rtol=1e-8, atol=1e-6)
        np.testing.assert_allclose(a.reaction_n, b.reaction_n, rtol=1e-8, atol=1e-6)
        np.testing.assert_array_equal(a.correction_rad, b.correction_rad)
        np.testing.assert_array_equal(a.correction_rate_rad_s, b.correction_rate_rad_s)
    if limits is not None and limits.torque_limit_n_m < 100:
        assert ProjectionStatus.PROJECTED in statuses and ProjectionStatus.UNCHANGED in statuses
    if limits is not None and limits.normal_force_min_n > 100:
        assert ProjectionStatus.INFEASIBLE in statuses


def test_compiled_period_takes_the_reference_steps_bit_for_bit(stance):
    rng = np.random.default_rng(2)
    x = np.r_[0.1, 0.2, 0.3, -0.2, 0.4, rng.normal(size=5)]
    u, n = rng.normal(0, 20, 4), 3
    f_int, f_chk = rng.normal(0, 30, (2, n)), rng.normal(0, 30, (2, n + 1))
    dt = np.array([2.5e-4, 2.5e-4 + 1e-19, 1e-4])
    res = stance.period(n)(x, u, f_int.ravel(order="F"), f_chk.ravel(order="F"), dt)
    assert np.array_equal(res[:18], stance.forward(x, u, f_chk[:, 0]))
    for k in range(n):
        x = rk4_reference(stance.forward, x, u, f_int[:, k], dt[k])
        assert np.array_equal(res[18 + 28 * k : 28 + 28 * k], x)
        assert np.array_equal(res[28 + 28 * k : 46 + 28 * k], stance.forward(x, u, f_chk[:, k + 1]))


def _pair(rabbit, stance, constraints, tuning, **settings):
    s = tuning.settings(period_s=PERIOD_S)
    engines = []
    for fast in (True, False):
        ctl = OutputController(stance, constraints, s, fast=fast)
        engines.append(
            HybridEngine(rabbit, stance, ctl, EngineSettings(dt_s=DT_S, **settings), fast)
        )
    return engines


def _assert_same_walk(a, b, rtol=1e-9):
    assert (a.fell, a.fall_reason, a.completed_steps) == (b.fell, b.fall_reason, b.completed_steps)
    assert len(a.steps) == len(b.steps)
    for sa, sb in zip(a.steps, b.steps, strict=True):
        # the touchdowns agree to Brent's 1e-13 s (the states to 1e-13): the samples too
        np.testing.assert_allclose(sa.t_s, sb.t_s, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(sa.projection_status, sb.projection_status)
        np.testing.assert_allclose(sa.x, sb.x, rtol=rtol, atol=rtol)
        np.testing.assert_allclose(sa.y_rad, sb.y_rad, rtol=0, atol=1e-11)
        np.testing.assert_allclose(sa.dy_rad_s, sb.dy_rad_s, rtol=0, atol=1e-9)
        np.testing.assert_allclose(sa.torque_n_m, sb.torque_n_m, rtol=0, atol=1e-5)
        np.testing.assert_allclose(sa.reaction_n, sb.reaction_n, rtol=0, atol=1e-5)
        assert sa.end_s == pytest.approx(sb.end_s, abs=1e-12)
        assert sa.touchdown == sb.touchdown
        if sa.impact is not None:
            np.testing.assert_allclose(sa.impact.v_plus, sb.impact.v_plus, rtol=rtol, atol=rtol)
    np.testing.assert_allclose(a.final_state, b.final_state, rtol=rtol, atol=rtol)


def test_compiled_hybrid_engine_walks_the_reference_walk(rabbit, stance, constraints, gait, tuning):
    fast, ref = _pair(rabbit, stance, constraints, tuning)
    xo = orbit_post_impact_state(gait)
    x0 = section_state(fast, np.concatenate([xo[1:5] + 0.01, xo[5:]]), float(xo[0]))
    a, b = fast.run(x0, 3, PUSH), ref.run(x0, 3, PUSH)
    assert a.completed_steps == 3 and not a.fell
    assert any(s.start_s < PUSH.start_s < s.end_s for s in a.steps)  # the push is walked
    assert np.any(np.concatenate([s.projection_status for s in a.steps]) != 0)
    _assert_same_walk(a, b)
    sa, sb = walk_settling(a, 0.4), walk_settling(b, 0.4)
    for x, y in zip(sa, sb, strict=True):  # the same sample (the sample times agree to 1e-12)
        np.testing.assert_allclose(x.settling_time_s, y.settling_time_s, rtol=0, atol=1e-12)


def test_compiled_hybrid_engine_falls_where_the_reference_falls(
    rabbit, stance, constraints, gait, tuning
):
    shove = HipPush(force_n=(1500.0, 0.0), start_s=0.20007, duration_s=0.1)
    fast, ref = _pair(rabbit, stance, constraints, tuning)
    x0 = orbit_post_impact_state(gait)
    a, b = fast.run(x0, 2, shove), ref.run(x0, 2, shove)
    assert a.fell and a.completed_steps == 0
    _assert_same_walk(a, b)
    assert a.steps[-1].end_s > shove.start_s  # the fall's time, not its period's start
    fast, ref = _pair(rabbit, stance, constraints, tuning, step_time_max_s=0.3)
    a, b = fast.run(x0, 1), ref.run(x0, 1)
    assert "did not end within 0.3 s" in a.fall_reason
    _assert_same_walk(a, b)


def test_mujoco_engine_with_the_compiled_controller_walks_the_reference_walk(gait):
    pytest.importorskip("mujoco")
    from twistwalk.hzd.mujoco_engine import run_mujoco

    engine, *_ = build_closed_loop(gait, RabbitScenario(period_s=1e-3, dt_s=2.5e-4))
    ctl = engine.controller
    ref_ctl = OutputController(ctl.stance, ctl.constraints, ctl.settings, fast=False)
    ref = HybridEngine(engine.model, engine.stance, ref_ctl, engine.settings, fast=False)
    x0 = orbit_post_impact_state(gait)
    a, b = (
        run_mujoco(engine, x0, 2, HipPush(start_s=0.5)),
        run_mujoco(ref, x0, 2, HipPush(start_s=0.5)),
    )
    assert a.completed_steps == 2 and not a.fell
    _assert_same_walk(a, b, rtol=1e-8)


def test_compiled_functions_are_not_loaded_from_a_directory_open_to_others(tmp_path, monkeypatch):
    from twistwalk.hzd import stance as stance_module

    if stance_module.shutil.which("gcc") is None:
        pytest.skip("no C compiler")
    monkeypatch.setattr(stance_module.tempfile, "gettempdir", lambda: str(tmp_path))
    monkeypatch.setattr(stance_module, "_JIT_FUNCTIONS", {})
    own = tmp_path / f"twistwalk_jit_{stance_module.os.getuid()}"
    x = ca.SX.sym("x", 2)
    fn = ca.Function("twistwalk_test_double", [x], [2 * x])
    buf = stance_module._Buffered(fn, jit=True)
    assert buf.jit and own.is_dir() and list(own.glob("twistwalk_test_double_*.so"))
    assert np.array_equal(buf(np.array([1.5, -2.0])), [3.0, -4.0])
    own.chmod(0o777)  # writable by others: nothing is loaded from it, the VM is kept
    monkeypatch.setattr(stance_module, "_JIT_FUNCTIONS", {})
    buf = stance_module._Buffered(fn, jit=True)
    assert not buf.jit and np.array_equal(buf(np.array([1.5, -2.0])), [3.0, -4.0])
