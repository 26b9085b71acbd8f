"""The balance barrier of the projection (capture-point rows): known answers and errors."""

from __future__ import annotations

import numpy as np
import pytest

from twistwalk.control.compiled import CompiledWalkingController
from twistwalk.control.feasible import (
    CONTACT_ROWS,
    DCM_ROWS,
    DcmBarrier,
    FeasibleProjector,
    ProjectionStatus,
    com_x_state,
    dcm_barrier_rows,
    dcm_omega_1_s,
)
from twistwalk.control.walking import WalkingController
from twistwalk.errors import ParameterError
from twistwalk.featured import FEATURED
from twistwalk.gaitopt.reference import load_default_reference
from twistwalk.model import load_biped
from twistwalk.pipeline.scenario import ScenarioOptions, contact_limits, dcm_barrier

KNOT = 12  # a single-support knot of the reference (t = 12 T / N)
TILT_RAD = 0.05  # the whole robot tilted about the stance ankle


@pytest.fixture(scope="module")
def biped():
    return load_biped()


@pytest.fixture(scope="module")
def ref():
    return load_default_reference()


@pytest.fixture(scope="module")
def projector(biped):
    return FeasibleProjector(biped, contact_limits(ScenarioOptions()))


def _xi(biped, q, v, a, stance, w):
    """(ξ, ξ̇) of the centre of mass at (q, v, a), from Pinocchio's centerOfMass."""
    x, vx, ax, _ = com_x_state(biped, q, v, a, stance)
    return x + vx / w, vx + ax / w


def _capture_rate(biped, ref, q, v, a, w):
    """ė = d/dt (ξ - ξ^d) at the measured (q, v) with acceleration a (reference at KNOT)."""
    qd, vd, ad = ref.evaluate(float(ref.t_s[KNOT]))
    _, xi_dot = _xi(biped, q, v, a, ref.stance, w)
    _, xi_dot_d = _xi(biped, qd, vd, ad, ref.stance, w)
    return xi_dot - xi_dot_d


def _rows(biped, ref, projector, q, v, barrier):
    qd, vd, ad = ref.evaluate(float(ref.t_s[KNOT]))
    amap, _ = projector.feasible_set(q, v, ref.stance)
    x, vx, _, mass = com_x_state(biped, q, v, np.zeros(6), ref.stance)
    xi_d, xi_dot_d = _xi(biped, qd, vd, ad, ref.stance, barrier.omega_1_s)
    G, h = dcm_barrier_rows(amap, x, vx, xi_d, xi_dot_d, mass, barrier)
    e = x + vx / barrier.omega_1_s - xi_d
    return G, h, e, mass, xi_d, xi_dot_d


def test_omega_is_the_pendulum_frequency_of_the_reference(biped, ref):
    """ω = sqrt(g / z_c) with the centre of mass 0.72-0.75 m high along the reference."""
    w = dcm_omega_1_s(biped, ref)
    assert np.sqrt(9.81 / 0.76) < w < np.sqrt(9.81 / 0.71)


def test_rows_on_the_reference_state_leave_k_beta_of_room(biped, ref, projector):
    """On the reference state e = 0 and, with a = ẋ2^d, ė = 0: residuals -m ω k β exactly."""
    qd, vd, ad = ref.evaluate(float(ref.t_s[KNOT]))
    bar = DcmBarrier(omega_1_s=dcm_omega_1_s(biped, ref), band_m=0.01, rate_1_s=10.0)
    G, h, e, mass, *_ = _rows(biped, ref, projector, qd, vd, bar)
    assert abs(e) <= 1e-15
    room = mass * bar.omega_1_s * bar.rate_1_s * bar.band_m  # 32.7 * 3.7 * 10 * 0.01 N
    assert np.max(np.abs((G @ ad - h) - (-room))) <= 1e-9


def test_rows_are_the_capture_point_rate_computed_by_pinocchio(biped, ref, projector):
    """Row residuals = m ω (±ė(a) - k (β ∓ e)) with ė from Pinocchio's COM acceleration."""
    rng = np.random.default_rng(5)
    qd, vd, _ = ref.evaluate(float(ref.t_s[KNOT]))
    bar = DcmBarrier(omega_1_s=dcm_omega_1_s(biped, ref), band_m=0.02, rate_1_s=7.0)
    q = qd + rng.normal(0.0, 0.03, 6)
    v = vd + rng.normal(0.0, 0.2, 6)
    G, h, e, mass, *_ = _rows(biped, ref, projector, q, v, bar)
    mw, k, beta = mass * bar.omega_1_s, bar.rate_1_s, bar.band_m
    for _ in range(5):
        a = rng.normal(0.0, 20.0, 6)
        de = _capture_rate(biped, ref, q, v, a, bar.omega_1_s)
        expected = np.array([mw * (de - k * (beta - e)), mw * (-de - k * (beta + e))])
        assert np.max(np.abs((G @ a - h) - expected)) <= 1e-8


def test_projection_holds_the_tilted_robot_to_the_barrier(biped, ref, projector):
    """A tilt of 0.05 rad puts ξ some 3.7 cm ahead of ξ^d (beyond β = 1 cm): the command
    ẋ2^d lets it grow, the projection makes ė = k (β - e) < 0 (the row binds), and the
    projection without the barrier does not."""
    qd, vd, ad = ref.evaluate(float(ref.t_s[KNOT]))
    q = qd.copy()
    q[0] += TILT_RAD
    bar = DcmBarrier(omega_1_s=dcm_omega_1_s(biped, ref), band_m=0.01, rate_1_s=5.0)
    _, _, e, _, xi_d, xi_dot_d = _rows(biped, ref, projector, q, vd, bar)
    assert 0.03 < e < 0.045
    target = bar.rate_1_s * (bar.band_m - e)
    assert _capture_rate(biped, ref, q, vd, ad, bar.omega_1_s) > target + 0.05
    plain = projector.project(q, vd, ad, ref.stance)
    assert _capture_rate(biped, ref, q, vd, plain.acceleration, bar.omega_1_s) > target + 0.05
    out, relaxed = projector.project_balanced(q, vd, ad, ref.stance, bar, xi_d, xi_dot_d)
    assert not relaxed and out.status == ProjectionStatus.PROJECTED and "dcm_max" in out.active
    de = _capture_rate(biped, ref, q, vd, out.acceleration, bar.omega_1_s)
    assert de == pytest.approx(target, abs=1e-8)
    assert np.all(out.residual[: len(CONTACT_ROWS)] <= 1e-9)  # still contact-feasible
    assert out.names[-2:] == DCM_ROWS


def _controllers(biped, ref, bar):
    def make(cls):
        proj = FeasibleProjector(biped, contact_limits(ScenarioOptions()))
        return cls(biped, ref, 12.0, 24.0, law="implicit", control_period_s=1e-3,
                   projector=proj, dcm_barrier=bar)  # fmt: skip

    return make(WalkingController), make(CompiledWalkingController)


def test_barrier_the_foot_cannot_meet_is_dropped_and_logged(biped, ref, projector):
    """k = 1000 /s asks F_x of about -1.3 kN of a foot with μ F_z ~ 160 N: the rows are
    dropped (BALANCE_RELAXED), the command is projected onto the contact set alone (the
    projection without the barrier), in the Python and the compiled controllers alike."""
    qd, vd, ad = ref.evaluate(float(ref.t_s[KNOT]))
    q = qd.copy()
    q[0] += TILT_RAD
    bar = DcmBarrier(omega_1_s=dcm_omega_1_s(biped, ref), band_m=0.01, rate_1_s=1000.0)
    _, _, _, _, xi_d, xi_dot_d = _rows(biped, ref, projector, q, vd, bar)
    out, relaxed = projector.project_balanced(q, vd, ad, ref.stance, bar, xi_d, xi_dot_d)
    plain = projector.project(q, vd, ad, ref.stance)
    assert relaxed and out.status == plain.status
    assert np.max(np.abs(out.acceleration - plain.acceleration)) <= 1e-12
    py, comp = _controllers(biped, ref, bar)
    q9, v9 = biped.stance_to_floating(q, vd, ref.stance)
    t = float(ref.t_s[KNOT])
    assert np.max(np.abs(py(t, q9, v9) - comp(t, q9, v9))) <= 1e-10
    for log in (py.log(), comp.log()):
        assert log.projection_status.tolist() == [ProjectionStatus.BALANCE_RELAXED]
    # the same call with a barrier the foot can meet is PROJECTED by both
    ok = DcmBarrier(omega_1_s=bar.omega_1_s, band_m=0.01, rate_1_s=5.0)
    py, comp = _controllers(biped, ref, ok)
    assert np.max(np.abs(py(t, q9, v9) - comp(t, q9, v9))) <= 1e-10
    for log in (py.log(), comp.log()):
        assert log.projection_status.tolist() == [ProjectionStatus.PROJECTED]


def test_barrier_options_and_errors(biped, ref):
    assert ScenarioOptions().dcm_barrier is False  # the paper's controller: off
    assert dcm_barrier(biped, ref, ScenarioOptions()) is None
    assert FEATURED["dcm_barrier"] is True
    bar = dcm_barrier(biped, ref, ScenarioOptions(contact_feasible=True, dcm_barrier=True))
    assert (bar.band_m, bar.rate_1_s) == (0.02, 30.0)
    assert bar.omega_1_s == dcm_omega_1_s(biped, ref)
    with pytest.raises(
        ParameterError,
        match=r"^dcm_barrier=True needs contact_feasible=True: the balance barrier is rows "
        r"of the contact-feasible projection$",
    ):
        ScenarioOptions(dcm_barrier=True)
    with pytest.raises(ParameterError, match=r"^dcm_band_m=0.0 must be a finite number > 0$"):
        ScenarioOptions(contact_feasible=True, dcm_barrier=True, dcm_band_m=0.0)
    with pytest.raises(ParameterError, match=r"^rate_1_s=-1 must be a finite number > 0$"):
        DcmBarrier(omega_1_s=3.7, rate_1_s=-1.0)
    with pytest.raises(
        ParameterError,
        match=r"^dcm_barrier needs the contact-feasible projection: give a projector as well$",
    ):
        WalkingController(biped, ref, 1.0, 1.0, dcm_barrier=bar)
    with pytest.raises(ParameterError, match=r"^dcm_barrier=0.01 must be a DcmBarrier or None$"):
        WalkingController(biped, ref, 1.0, 1.0, dcm_barrier=0.01)


class _Contact:
    """The simulator's contact state at (q9, v9): the stance foot's corners touch."""

    def __init__(self, biped, q9, v9, stance):
        from twistwalk.model.conventions import CONTACT_FRAMES

        pts = biped.floating_points(q9, v9)
        self.frames = tuple(CONTACT_FRAMES)
        self.position_m = np.array([pts[f].position_m for f in self.frames])
        self.velocity_m_s = np.array([pts[f].velocity_m_s for f in self.frames])
        self.active = np.array([f.startswith(stance) for f in self.frames])

    def foot_touching(self, side):
        return any(a for f, a in zip(self.frames, self.active, strict=True) if f.startswith(side))


def test_rows_are_left_out_while_the_stance_foot_moves(biped, ref):
    """The same joint state, the stance foot at rest or sliding at 0.05 m/s (> rest speed
    0.01 m/s): at rest the rows bind (other torques than without the barrier); sliding,
    the torques are those of the controller without the barrier. Compiled = Python."""
    qd, vd, _ = ref.evaluate(float(ref.t_s[KNOT]))
    q = qd.copy()
    q[0] += TILT_RAD
    bar = DcmBarrier(omega_1_s=dcm_omega_1_s(biped, ref), band_m=0.01, rate_1_s=30.0)
    q9, v9 = biped.stance_to_floating(q, vd, ref.stance)
    sliding = v9.copy()
    sliding[0] += 0.05  # the whole robot, stance foot included, moves forward
    t = float(ref.t_s[KNOT])
    torques = {}
    for name, vel in (("rest", v9), ("sliding", sliding)):
        contact = _Contact(biped, q9, vel, ref.stance)
        speed = np.hypot(*contact.velocity_m_s[contact.frames.index(f"{ref.stance}_heel")])
        assert (speed < 1e-9) if name == "rest" else (speed > 0.04)
        for barrier in (bar, None):
            py, comp = _controllers(biped, ref, barrier)
            tau = py(t, q9, vel, contact)
            assert np.max(np.abs(tau - comp(t, q9, vel, contact))) <= 1e-10
            torques[name, barrier is not None] = tau
    assert np.max(np.abs(torques["rest", True] - torques["rest", False])) > 10.0  # 55 N m
    assert np.max(np.abs(torques["sliding", True] - torques["sliding", False])) <= 1e-12
