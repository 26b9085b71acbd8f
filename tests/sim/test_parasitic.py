"""Parasitic dynamics (twistwalk.sim.parasitic): delay, actuator lag, noise, quantisation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.sim.scenarios import LockedPosture
from twistwalk.errors import ParameterError, ShapeError
from twistwalk.gaitopt import load_default_reference
from twistwalk.model import load_biped
from twistwalk.sim import FallDetector, Simulator
from twistwalk.sim.parasitic import (
    OPTION_FIELDS,
    ContactSnapshot,
    ParasiticLoop,
    ParasiticOptions,
    delay_steps,
)

H = 1e-3
FLOAT_FIELDS = ("delay_s", "actuator_lag_s", "rate_noise_rad_s", "angle_noise_rad",
                "quantisation_rad")  # fmt: skip


@pytest.fixture(scope="module")
def biped():
    return load_biped()


@pytest.fixture(scope="module")
def reference():
    return load_default_reference()


@pytest.fixture(scope="module")
def start(biped, reference):
    return biped.stance_to_floating(reference.q[0], reference.v[0], reference.stance)


class Recorder:
    """A fake controller: keeps what it was given, returns ``torque(k)`` at call k."""

    def __init__(self, torque=None):
        self.torque = torque or (lambda k: np.full(6, float(k)))
        self.t, self.q, self.v, self.contacts = [], [], [], []
        self.stance, self.steps, self.in_impact_phase = "left", 0, False
        self.impact_times_s = []

    def __call__(self, t_s, q9, v9, contact):
        self.t.append(t_s)
        self.q.append(np.array(q9))
        self.v.append(np.array(v9))
        self.contacts.append(contact)
        return self.torque(len(self.t) - 1)

    def log(self):
        return "the controller's log"


class ThreeArgs:
    def __init__(self):
        self.calls = 0

    def __call__(self, t_s, q9, v9):
        self.calls += 1
        return np.ones(6)


class FakeContact:
    """A live contact object (reused, mutated between calls) with more than the three fields."""

    frames = ("left_heel", "left_toe", "right_heel", "right_toe")

    def __init__(self):
        self.active = np.zeros(4, dtype=bool)
        self.force_N = np.zeros((4, 2))
        self.position_m = np.zeros((4, 2))

    def set(self, k):
        self.active[:] = [(k >> b) & 1 for b in range(4)]
        self.force_N[:] = k + np.arange(8).reshape(4, 2)


def states(k):
    """A distinct, known state per call."""
    q = np.arange(9.0) + 100.0 * k
    return q, -q


def drive(loop, n_calls, contact=None, state=states):
    out = []
    for k in range(n_calls):
        if contact is not None:
            contact.set(k)
        q, v = state(k)
        out.append(loop(k * H, q, v, contact))
    return np.array(out)


# ---------------------------------------------------------------------------- options


@pytest.mark.parametrize("name", FLOAT_FIELDS)
@pytest.mark.parametrize("bad", [-1e-3, math.nan, math.inf, True, "0.1", None])
def test_options_refuse_bad_values_naming_the_field(name, bad):
    with pytest.raises(ParameterError, match=rf"^{name}=.*ParasiticOptions\.{name}"):
        ParasiticOptions(**{name: bad})


@pytest.mark.parametrize("bad", [-1, 1.5, True, "3", None])
def test_options_refuse_bad_seed(bad):
    with pytest.raises(ParameterError, match=r"^seed=.*ParasiticOptions\.seed"):
        ParasiticOptions(seed=bad)


def test_options_defaults_active_and_dict():
    opts = ParasiticOptions()
    assert not opts.active
    assert not ParasiticOptions(seed=7).active  # the seed alone changes nothing
    for name in FLOAT_FIELDS:
        assert ParasiticOptions(**{name: 1e-3}).active, name
    d = ParasiticOptions(delay_s=2e-3, seed=np.int64(3), quantisation_rad=1).to_dict()
    assert tuple(d) == OPTION_FIELDS
    assert d["delay_s"] == 2e-3 and d["quantisation_rad"] == 1.0
    assert type(d["seed"]) is int and type(d["quantisation_rad"]) is float
    import json

    assert json.loads(json.dumps(d)) == d


def test_loop_refuses_bad_arguments():
    with pytest.raises(ParameterError, match="dt_s"):
        ParasiticLoop(Recorder(), ParasiticOptions(), 0.0)
    with pytest.raises(ParameterError, match="dt_s"):
        ParasiticLoop(Recorder(), ParasiticOptions(), math.nan)
    with pytest.raises(ParameterError, match="callable"):
        ParasiticLoop(None, ParasiticOptions(), H)
    with pytest.raises(ParameterError, match="ParasiticOptions"):
        ParasiticLoop(Recorder(), {"delay_s": 0.0}, H)


def test_delay_not_a_multiple_of_the_step_is_refused_with_the_nearest():
    with pytest.raises(ParameterError, match=r"^delay_s=0\.0025 .*0\.002 \(2 steps\).*0\.003 \(3"):
        ParasiticLoop(Recorder(), ParasiticOptions(delay_s=2.5e-3), H)
    loop = ParasiticLoop(Recorder(), ParasiticOptions(delay_s=3e-3), H)  # 2.9999999999999996
    assert loop.delay_steps == 3 and loop.delay_s == pytest.approx(3e-3)
    loop = ParasiticLoop(Recorder(), ParasiticOptions(delay_s=0.01), 2e-3)
    assert loop.delay_steps == 5
    assert delay_steps(1e-3, 2e-4) == 5 and delay_steps(0.0, 2e-4) == 0
    with pytest.raises(ParameterError, match=r"0\.0002 \(1 step\) or 0\.0004 \(2 steps\)"):
        delay_steps(3e-4 + 1e-6, 2e-4)


# ---------------------------------------------------------------------------- identity


def test_zero_options_bit_identical_on_a_short_run(biped, start):
    q9, v9 = start
    pd = LockedPosture(biped, q9, omega=40.0)
    sim = Simulator(biped)
    bare = sim.run(q9, v9, 0.2, pd)
    loop = ParasiticLoop(pd, ParasiticOptions(), sim.dt_s)
    wrapped = sim.run(q9, v9, 0.2, loop)
    assert bare.torque_Nm.shape[0] == 200
    assert np.array_equal(bare.torque_Nm, wrapped.torque_Nm)
    assert np.array_equal(bare.q9, wrapped.q9) and np.array_equal(bare.v9, wrapped.v9)
    rec = loop.record()
    assert np.array_equal(rec["applied_torque_Nm"], bare.torque_Nm)
    assert np.array_equal(rec["commanded_torque_Nm"], bare.torque_Nm)
    assert np.array_equal(rec["measured_q9"], bare.q9[:200])
    # the same run through a delay is another run (so the comparison above can fail)
    delayed = sim.run(q9, v9, 0.2, ParasiticLoop(pd, ParasiticOptions(delay_s=5e-3), sim.dt_s))
    assert not np.array_equal(bare.torque_Nm, delayed.torque_Nm)


def test_zero_options_bit_identical_with_the_walking_controller(biped, reference, start):
    """The featured (compiled) controller, contact flags and the fall check through the loop."""
    from twistwalk.pipeline.scenario import (
        ScenarioOptions,
        _controller,
        _StanceFootCheck,
        tune_for_scenario,
    )

    opts = ScenarioOptions()
    tuning = tune_for_scenario(biped, reference, opts)
    q9, v9 = start
    duration = 1.2 * reference.step_time_s  # through the first impact

    def run(wrap):
        ctl = _controller(biped, reference, opts, tuning)
        loop = wrap(ctl)
        sim = Simulator(
            biped, dt_s=opts.dt_s, fall_detector=FallDetector(check=_StanceFootCheck(loop))
        )
        return ctl, loop, sim.run(q9, v9, duration, loop)

    ctl0, _, bare = run(lambda c: c)
    ctl1, loop, wrapped = run(lambda c: ParasiticLoop(c, ParasiticOptions(), opts.dt_s))
    assert not bare.fell and ctl0.steps == 1  # the run holds an impact
    assert np.array_equal(bare.torque_Nm, wrapped.torque_Nm)
    assert ctl1.impact_times_s == ctl0.impact_times_s
    assert loop.steps == ctl1.steps and loop.stance == ctl1.stance
    assert np.array_equal(loop.log().time_s, ctl1.log().time_s)
    # through a 1 ms delay it is another run (so the comparisons above can fail), still upright
    ctl2, loop2, late = run(lambda c: ParasiticLoop(c, ParasiticOptions(delay_s=1e-3), opts.dt_s))
    assert not late.fell and ctl2.steps == 1 and loop2.steps == 1
    assert not np.array_equal(bare.torque_Nm, late.torque_Nm)
    n = late.torque_Nm.shape[0]  # calls made; the controller saw the plant one step late
    measured = loop2.record()["measured_q9"]
    assert np.array_equal(measured[1:n], late.q9[: n - 1]) and np.array_equal(measured[0], q9)


# ---------------------------------------------------------------------------- delay


@pytest.mark.parametrize("n", [1, 3])
def test_delay_gives_the_state_of_n_steps_earlier(n):
    ctl = Recorder()
    loop = ParasiticLoop(ctl, ParasiticOptions(delay_s=n * H), H)
    drive(loop, 12)
    for k in range(12):
        q, v = states(max(k - n, 0))  # the first n calls: the initial measurement
        assert np.array_equal(ctl.q[k], q), k
        assert np.array_equal(ctl.v[k], v), k
        assert ctl.t[k] == k * H  # the clock is not delayed
    assert np.array_equal(loop.record()["measured_q9"], np.array(ctl.q))


def test_delayed_contact_is_a_frozen_snapshot_of_n_steps_earlier():
    n = 2
    ctl = Recorder()
    contact = FakeContact()
    loop = ParasiticLoop(ctl, ParasiticOptions(delay_s=n * H), H)
    drive(loop, 10, contact)
    for k in range(10):
        c = ctl.contacts[k]
        assert isinstance(c, ContactSnapshot)
        ref = FakeContact()
        ref.set(max(k - n, 0))
        assert c.frames == FakeContact.frames
        assert np.array_equal(c.active, ref.active) and c.active.dtype == np.bool_, k
        assert np.array_equal(c.force_N, ref.force_N), k
    snap = ctl.contacts[5]
    with pytest.raises(AttributeError, match="frozen"):
        snap.active = np.ones(4, dtype=bool)
    snap.active[:] = True  # a copy: the snapshot is unchanged
    assert np.array_equal(snap.active, ctl.contacts[5].active) and not snap.active.all()
    with pytest.raises(AttributeError, match="position_m"):
        _ = snap.position_m
    ref = FakeContact()
    ref.set(3)
    assert snap.foot_touching("left") == bool(ref.active[:2].any())
    assert snap.touching("right_heel") == bool(ref.active[2])
    with pytest.raises(KeyError):
        snap.touching("nose")


def test_without_delay_the_engines_contact_object_is_passed():
    ctl = Recorder()
    contact = FakeContact()
    drive(ParasiticLoop(ctl, ParasiticOptions(angle_noise_rad=0.1), H), 3, contact)
    assert all(c is contact for c in ctl.contacts)


def test_contact_none_with_and_without_delay():
    for opts in (ParasiticOptions(), ParasiticOptions(delay_s=2 * H, actuator_lag_s=0.01)):
        ctl = Recorder()
        tau = drive(ParasiticLoop(ctl, opts, H), 5)
        assert ctl.contacts == [None] * 5 and tau.shape == (5, 6)


def test_three_argument_controller_is_called_without_contact():
    ctl = ThreeArgs()
    loop = ParasiticLoop(ctl, ParasiticOptions(delay_s=H), H)
    drive(loop, 4, FakeContact())
    assert ctl.calls == 4


def test_snapshot_checks_its_shapes():
    with pytest.raises(ShapeError, match="force_N"):
        ContactSnapshot(("a", "b"), [True, False], np.zeros((3, 2)))


# ---------------------------------------------------------------------------- lag


@pytest.mark.parametrize("T", [5e-3, 0.02])
def test_lag_step_response_is_the_exponential(T):
    k0 = 4  # the step command from call k0 on (0 before)
    ctl = Recorder(lambda k: np.full(6, 1.0 if k >= k0 else 0.0))
    loop = ParasiticLoop(ctl, ParasiticOptions(actuator_lag_s=T), H)
    tau = drive(loop, 60)
    k = np.arange(60)
    # the value at the end of each step: t = (k - k0 + 1) h after the command changed
    expected = np.where(k >= k0, -np.expm1(-(k - k0 + 1) * H / T), 0.0)
    np.testing.assert_allclose(tau, np.repeat(expected[:, None], 6, axis=1), rtol=0, atol=1e-12)
    rec = loop.record()
    assert np.array_equal(rec["commanded_torque_Nm"][:, 0], (k >= k0).astype(float))
    assert np.array_equal(rec["applied_torque_Nm"], tau)


def test_lag_starts_at_the_first_command():
    first = np.array([1.0, -2.0, 3.0, 4.0, -5.0, 6.0])
    ctl = Recorder(lambda k: first if k == 0 else np.zeros(6))
    tau = drive(ParasiticLoop(ctl, ParasiticOptions(actuator_lag_s=0.01), H), 3)
    assert np.array_equal(tau[0], first)
    np.testing.assert_allclose(tau[1], first * math.exp(-H / 0.01), rtol=1e-14)


def test_returned_torques_are_fresh_arrays():
    tau_cmd = np.zeros(6)
    loop = ParasiticLoop(lambda t, q, v: tau_cmd, ParasiticOptions(actuator_lag_s=0.01), H)
    a = loop(0.0, *states(0))
    a[:] = 99.0  # the engine may write into what it got
    b = loop(H, *states(1))
    assert np.array_equal(b, np.zeros(6)) and b is not tau_cmd


def test_torque_shape_change_is_refused():
    loop = ParasiticLoop(Recorder(lambda k: np.zeros(6 if k == 0 else 5)), ParasiticOptions(), H)
    loop(0.0, *states(0), None)
    with pytest.raises(ShapeError, match=r"call 1"):
        loop(H, *states(1), None)


# ---------------------------------------------------------------------------- quantisation


def random_states(seed):
    rng = np.random.default_rng(seed)
    table = rng.uniform(-1.5, 1.5, size=(500, 2, 9))
    return lambda k: (table[k, 0], table[k, 1])


def test_quantisation_puts_the_angles_on_the_grid_and_leaves_the_base():
    step = 2 * math.pi / 4096  # a 12-bit encoder
    ctl = Recorder()
    state = random_states(1)
    drive(ParasiticLoop(ctl, ParasiticOptions(quantisation_rad=step), H), 500, state=state)
    q_meas = np.array(ctl.q)
    q_true = np.array([state(k)[0] for k in range(500)])
    counts = q_meas[:, 2:] / step
    np.testing.assert_allclose(counts, np.round(counts), rtol=0, atol=1e-9)
    assert np.max(np.abs(q_meas[:, 2:] - q_true[:, 2:])) <= step / 2 + 1e-15
    assert np.max(np.abs(q_meas[:, 2:] - q_true[:, 2:])) > 0.4 * step  # it did round
    assert np.array_equal(q_meas[:, :2], q_true[:, :2])  # base position untouched
    assert np.array_equal(np.array(ctl.v), np.array([state(k)[1] for k in range(500)]))


def test_quantisation_after_noise_stays_on_the_grid():
    step = 1e-3
    ctl = Recorder()
    opts = ParasiticOptions(quantisation_rad=step, angle_noise_rad=3e-3, seed=4)
    drive(ParasiticLoop(ctl, opts, H), 200, state=random_states(2))
    counts = np.array(ctl.q)[:, 2:] / step
    np.testing.assert_allclose(counts, np.round(counts), rtol=0, atol=1e-9)


# ---------------------------------------------------------------------------- noise


def noisy_run(seed, n_calls=300, **kw):
    ctl = Recorder()
    opts = ParasiticOptions(angle_noise_rad=0.01, rate_noise_rad_s=0.2, seed=seed, **kw)
    loop = ParasiticLoop(ctl, opts, H)
    drive(loop, n_calls, state=lambda k: (np.zeros(9), np.zeros(9)))
    return np.array(ctl.q), np.array(ctl.v), loop.record()


def test_noise_is_seeded():
    q1, v1, r1 = noisy_run(5)
    q2, v2, _ = noisy_run(5)
    q3, v3, _ = noisy_run(6)
    assert np.array_equal(q1, q2) and np.array_equal(v1, v2)
    assert not np.any(q1[:, 2:] == q3[:, 2:]) and not np.any(v1[:, 2:] == v3[:, 2:])
    assert np.array_equal(r1["measured_q9"], q1) and np.array_equal(r1["measured_v9"], v1)


def test_noise_draw_order_is_fixed():
    """One standard_normal(14) per call: 7 for the angles, then 7 for the rates."""
    q, v, _ = noisy_run(9, n_calls=300)  # past the loop's block of draws
    rng = np.random.Generator(np.random.PCG64(9))
    z = np.array([rng.standard_normal(14) for _ in range(300)])
    assert np.array_equal(q[:, 2:], 0.01 * z[:, :7])
    assert np.array_equal(v[:, 2:], 0.2 * z[:, 7:])
    # the angle noise of a seed does not depend on whether the rates are noisy
    ctl = Recorder()
    loop = ParasiticLoop(ctl, ParasiticOptions(angle_noise_rad=0.01, seed=9), H)
    drive(loop, 300, state=lambda k: (np.zeros(9), np.zeros(9)))
    assert np.array_equal(np.array(ctl.q), q) and not np.any(np.array(ctl.v))


def test_noise_std_matches_the_options_and_spares_the_base():
    q, v, _ = noisy_run(11, n_calls=4000)
    assert np.std(q[:, 2:]) == pytest.approx(0.01, rel=0.03)
    assert np.std(v[:, 2:]) == pytest.approx(0.2, rel=0.03)
    assert abs(np.mean(q[:, 2:])) < 0.05 * 0.01
    for j in range(2, 9):  # every measured coordinate is noisy
        assert np.std(q[:, j]) == pytest.approx(0.01, rel=0.1), j
    assert not np.any(q[:, :2]) and not np.any(v[:, :2])


def test_noisy_measurement_is_delayed_with_its_noise():
    q_now, _, _ = noisy_run(3, n_calls=20)
    q_late, _, _ = noisy_run(3, n_calls=20, delay_s=4 * H)
    assert np.array_equal(q_late[4:], q_now[:16])
    assert np.array_equal(q_late[:4], np.repeat(q_now[:1], 4, axis=0))


# ---------------------------------------------------------------------------- forwarding, record


def test_attributes_are_forwarded_to_the_controller():
    ctl = Recorder()
    loop = ParasiticLoop(ctl, ParasiticOptions(delay_s=H), H)
    assert loop.stance == "left" and loop.steps == 0 and not loop.in_impact_phase
    ctl.stance, ctl.steps, ctl.in_impact_phase = "right", 3, True
    ctl.impact_times_s.append(0.5)
    assert loop.stance == "right" and loop.steps == 3 and loop.in_impact_phase
    assert loop.impact_times_s == [0.5]
    assert loop.log() == "the controller's log"
    assert loop.controller is ctl and loop.delay_steps == 1
    with pytest.raises(AttributeError, match="no_such_thing"):
        _ = loop.no_such_thing


def test_record_grows_past_its_first_buffer():
    ctl = Recorder(lambda k: np.full(6, float(k)))
    loop = ParasiticLoop(ctl, ParasiticOptions(), H)
    assert loop.record()["applied_torque_Nm"].shape == (0, 0)
    drive(loop, 2100)
    rec = loop.record()
    assert {k: a.shape for k, a in rec.items()} == {
        "time_s": (2100,),
        "measured_q9": (2100, 9),
        "measured_v9": (2100, 9),
        "commanded_torque_Nm": (2100, 6),
        "applied_torque_Nm": (2100, 6),
    }
    assert np.array_equal(rec["applied_torque_Nm"][:, 0], np.arange(2100.0))
    assert np.array_equal(rec["measured_q9"], np.array([states(k)[0] for k in range(2100)]))
    assert np.array_equal(rec["time_s"], np.arange(2100) * H)
