"""MuJoCo as a second engine: the model against Pinocchio, the physics against analytic cases,
the interface against the own engine's, the errors."""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np
import pytest

from twistwalk.errors import ModelError, ParameterError
from twistwalk.gaitopt import load_default_reference
from twistwalk.model import load_biped
from twistwalk.model.feet import foot_pitch_from_corners
from twistwalk.sim import ExternalForce, FallDetector, Simulator
from twistwalk.sim.events import describe_fall, fall_code
from twistwalk.sim.protocol import ContactView

mujoco = pytest.importorskip("mujoco")

from twistwalk.sim import mujoco_engine as me  # noqa: E402
from twistwalk.sim.mjcf import check_mjcf, mjcf_from_biped  # noqa: E402
from twistwalk.sim.mujoco_engine import MujocoOptions, MujocoSimulator  # noqa: E402

G = 9.81


@pytest.fixture(scope="module")
def biped():
    return load_biped()


@pytest.fixture(scope="module")
def start(biped):
    ref = load_default_reference()
    return biped.stance_to_floating(ref.q[0], ref.v[0], ref.stance)


def _standing_q9(biped) -> np.ndarray:
    """Both feet flat on the ground, legs straight: the corners' lowest point at z = 0."""
    q9 = np.zeros(9)
    sim = Simulator(biped, dt_s=1e-3)
    res = sim.run(q9, np.zeros(9), 0.0)
    q9[1] = -float(res.corner_position_m[0, :, 1].min())
    return q9


def _pd(q_ref: np.ndarray, kp: float = 2000.0, kd: float = 50.0):
    def controller(t_s, q9, v9, contact):
        return kp * (q_ref[3:] - q9[3:]) - kd * v9[3:]

    return controller


# ----------------------------------------------------------------------------- the model
def _names(text: str, tag: str) -> list[str]:
    import xml.etree.ElementTree as ET

    return [el.get("name") for el in ET.fromstring(text).iter(tag) if el.get("name")]


@pytest.mark.parametrize("robot_name", ["biped7", "rabbit"])
def test_one_writer_names_every_body_as_the_description(biped, robot_name):
    """Both robots' MJCF come from robot_mjcf: bodies, joints, sensors named by the description."""
    from twistwalk.robots import get_robot

    robot = get_robot(robot_name)
    if robot_name == "biped7":
        text = mjcf_from_biped(biped, 1e-3, MujocoOptions())
    else:
        from twistwalk.hzd.mjcf import RabbitMujocoOptions, rabbit_mjcf
        from twistwalk.hzd.model import RabbitModel

        text = rabbit_mjcf(RabbitModel(), 1e-3, RabbitMujocoOptions())
    assert f'<mujoco model="{robot.name}">' in text
    assert _names(text, "body") == [robot.root_link, *(k for leg in robot.legs for k in leg.links)]
    hinges = [n for n in _names(text, "joint") if not n.startswith("root_")]
    assert hinges == [j for leg in robot.legs for j in leg.joints]
    assert _names(text, "motor") == list(robot.joints)
    assert _names(text, "site") == list(robot.contact_frames)
    assert _names(text, "geom") == ["floor", *robot.contact_frames]
    mujoco.MjModel.from_xml_string(text)


def test_mjcf_settings_check_themselves():
    from twistwalk.sim.mjcf import MjcfSettings

    good = dict(dt_s=1e-3, friction_coefficient=0.7, timeconst_s=0.01, dampratio=1.0,
                sphere_radius_m=0.005)  # fmt: skip
    MjcfSettings(**good)
    for field, bad in (("dt_s", 0.0), ("sphere_radius_m", float("nan")), ("iterations", 0),
                       ("energy", "yes"), ("timeconst_s", True)):  # fmt: skip
        with pytest.raises(ParameterError, match=f"MjcfSettings.{field}="):
            MjcfSettings(**{**good, field: bad})


def test_the_writer_refuses_a_model_without_the_robots_joints(biped):
    from twistwalk.hzd.model import RabbitModel
    from twistwalk.robots import get_robot
    from twistwalk.sim.mjcf import MjcfSettings, robot_mjcf

    settings = MjcfSettings(1e-3, 0.7, 0.01, 1.0, 0.005)
    with pytest.raises(ModelError, match="not the biped7 layout"):
        robot_mjcf(get_robot("biped7"), RabbitModel().pin_model, settings)
    robot_mjcf(get_robot("biped7"), biped.floating_model, settings)


def test_mjcf_equals_pinocchio_to_1e9(biped):
    sim = MujocoSimulator(biped, 1e-3)
    rng = np.random.default_rng(7)
    worst = check_mjcf(mujoco, sim.model, biped, rng.uniform(-1, 1, (5, 9)),
                       rng.uniform(-3, 3, (5, 9)))  # fmt: skip
    assert worst < 1e-9
    assert sim.check_error < 1e-9


def test_a_wrong_mjcf_is_refused(biped):
    text = mjcf_from_biped(biped, 1e-3, MujocoOptions())
    first_mass = re.search(r'mass="([0-9.e+-]+)"', text)
    wrong = text.replace(first_mass.group(0), f'mass="{float(first_mass.group(1)) * 1.01}"', 1)
    model = mujoco.MjModel.from_xml_string(wrong)
    with pytest.raises(ModelError, match="mass matrix differs from Pinocchio"):
        check_mjcf(mujoco, model, biped, np.zeros((1, 9)), np.zeros((1, 9)))


# ----------------------------------------------------------------------------- physics
def test_free_fall_is_euler_exact(biped):
    """Far above the ground, no torque: z_k = z_0 - g h^2 k (k + 1) / 2 (semi-implicit Euler)."""
    h, n = 1e-3, 100
    q9 = np.zeros(9)
    q9[1] = 5.0
    sim = MujocoSimulator(biped, h, MujocoOptions(start_depth_m=0.0), fall_detector=None)
    res = sim.run(q9, np.zeros(9), n * h)
    k = np.arange(n + 1)
    np.testing.assert_allclose(res.q9[:, 1], 5.0 - G * h * h * k * (k + 1) / 2, atol=1e-12)
    assert not res.contact_active.any()
    assert (res.contact_candidates == 0).all()


def test_standing_robot_carries_its_weight(biped):
    """Standing under a PD: the four corners carry m g; the forces balance the momentum."""
    q9 = _standing_q9(biped)
    h = 1e-3
    sim = MujocoSimulator(biped, h)
    res = sim.run(q9, np.zeros(9), 1.0, _pd(q9))
    assert not res.fell, res.fall_reason
    import pinocchio as pin

    fm = biped.floating_model
    mass = sum(inertia.mass for inertia in fm.inertias)
    force = res.contact_impulse_Ns[-100:] / h
    np.testing.assert_allclose(force[:, :, 0].sum(axis=1), mass * G, rtol=1e-3)
    assert res.contact_active[-100:].all()
    # the forces read are MuJoCo's: the linear momentum M[0:2] v changes by the contact
    # impulses and gravity (signs and frames of mj_contactForce, to round-off)
    fd = fm.createData()
    p = np.array([pin.crba(fm, fd, q)[0:2] @ v for q, v in zip(res.q9, res.v9, strict=True)])
    impulse = res.contact_impulse_Ns.sum(axis=1)  # (normal z, tangential x)
    predicted = np.stack([impulse[:, 1], impulse[:, 0] - mass * G * h], axis=1)
    np.testing.assert_allclose(p[1:] - p[:-1], predicted, atol=1e-6)
    assert res.foot_slip_m[-1].max() < 1e-4
    # soft contact: the corners penetrate by a fraction of a millimetre, and say so
    assert 0.0 < res.penetration_residual[-1] < 2e-3


def test_the_push_is_the_impulse_it_says(biped):
    """A horizontal push on the robot in free flight changes its x momentum by F T."""
    import pinocchio as pin

    h = 1e-3
    q9 = np.zeros(9)
    q9[1] = 5.0
    push = ExternalForce("torso", (40.0, 0.0), 0.0105, 0.05)  # starts and ends mid-step
    res = MujocoSimulator(biped, h, fall_detector=None).run(q9, np.zeros(9), 0.1, None, [push])
    np.testing.assert_allclose(res.external_force_N[10, 0], (20.0, 0.0))  # half of step 10
    fm = biped.floating_model
    M = pin.crba(fm, fm.createData(), res.q9[-1])
    momentum_x = float(M[0] @ res.v9[-1])  # root x is cyclic: M[0] v = m x_c'
    assert momentum_x == pytest.approx(40.0 * 0.05, rel=1e-6)


# ----------------------------------------------------------------------------- interface
def test_contact_views_follow_the_protocol(biped, start):
    seen = {}

    def controller(t_s, q9, v9, contact):
        seen[type(contact).__name__] = isinstance(contact, ContactView)
        return np.zeros(6)

    MujocoSimulator(biped, 1e-3).run(*start, 0.002, controller)
    Simulator(biped, dt_s=1e-3).run(*start, 0.002, controller)
    assert seen == {"MujocoContact": True, "ContactState": True}


def test_the_same_result_as_the_own_engine(biped, start):
    """Same fields, shapes and metadata keys as the own engine's result; the engine named."""
    h, T = 1e-3, 0.05
    q9 = _standing_q9(biped)
    ours = Simulator(biped, dt_s=h).run(q9, np.zeros(9), T, _pd(q9))
    theirs = MujocoSimulator(biped, h, MujocoOptions(start_depth_m=0.0)).run(
        q9, np.zeros(9), T, _pd(q9)
    )
    assert not (ours.fell or theirs.fell)
    for name in ("time_s", "q9", "v9", "torque_Nm", "contact_impulse_Ns", "contact_active",
                 "contact_mode", "corner_position_m", "corner_velocity_m_s", "foot_slip_m",
                 "kinetic_energy_J", "potential_energy_J"):  # fmt: skip
        assert getattr(theirs, name).shape == getattr(ours, name).shape, name
    assert theirs.metadata["engine"] == "mujoco"
    np.testing.assert_allclose(theirs.time_s, ours.time_s)
    # the corners are the own engine's definition (sites checked against Pinocchio)
    np.testing.assert_allclose(theirs.corner_position_m[0], ours.corner_position_m[0], atol=1e-12)
    np.testing.assert_allclose(theirs.potential_energy_J[0], ours.potential_energy_J[0],
                               rtol=1e-12)  # fmt: skip
    assert math.isnan(theirs.complementarity_residual[0])  # not defined for soft contacts


def test_deterministic(biped, start):
    ctl = _pd(start[0])
    a = MujocoSimulator(biped, 1e-3).run(*start, 0.2, ctl)
    b = MujocoSimulator(biped, 1e-3).run(*start, 0.2, ctl)
    np.testing.assert_array_equal(a.q9, b.q9)
    np.testing.assert_array_equal(a.contact_impulse_Ns, b.contact_impulse_Ns)


def test_a_fall_is_detected_and_shown_after(biped, start):
    """No torque: the robot collapses; the run ends with the reason, or goes on to show it."""
    sim = MujocoSimulator(biped, 1e-3)
    res = sim.run(*start, 3.0)
    assert res.fell and math.isfinite(res.fall_time_s)
    assert res.fall_reason.split(":")[0] in ("hip_low", "torso_pitch", "left_foot_rotation",
                                             "right_foot_rotation")  # fmt: skip
    assert res.time_s[-1] == pytest.approx(res.fall_time_s)
    more = sim.run(*start, 3.0, post_fall_s=0.2)
    assert more.fell and more.fall_time_s == res.fall_time_s
    assert more.time_s[-1] == pytest.approx(res.fall_time_s + 0.2)


def test_user_check_ends_the_run(biped, start):
    def check(t_s, q9, v9, contact):
        return "stop here" if t_s >= 0.01 else None

    res = MujocoSimulator(biped, 1e-3, fall_detector=FallDetector(check=check)).run(*start, 1.0)
    assert res.fell and res.fall_reason == "stop here"
    assert res.fall_time_s == pytest.approx(0.01)


def test_user_check_gets_copies_or_read_only_views_when_it_says_so(biped, start):
    """A check gets writable copies; one with ``state_views_ok`` read-only views of MuJoCo's."""
    seen = []

    class Check:
        def __init__(self, views):
            self.state_views_ok = views

        def __call__(self, t_s, q9, v9, contact):
            seen.append((q9.flags.writeable, v9.flags.writeable, q9.copy()))

    for views in (False, True):
        seen.clear()
        res = MujocoSimulator(biped, 1e-3, fall_detector=FallDetector(check=Check(views))).run(
            *start, 0.01)  # fmt: skip
        assert [w for w, _, _ in seen] == [not views] * 11 and [w for _, w, _ in seen] == [
            not views] * 11  # fmt: skip
        np.testing.assert_array_equal(np.array([q for _, _, q in seen]), res.q9)


# ----------------------------------------------------------------------------- the fast path
class _ListedRun(me._MujocoRun):
    """The per-step reading of the engine before its contact sensors and kernels (the reference).

    The forces from MuJoCo's contact list (``mj_contactForce``), the record and the
    feet in Python, the thresholds by :func:`~twistwalk.sim.events.fall_code` on arrays.
    """

    def loop(self, on_step):
        """The engine's step in Python, part by part (the engine's loop has them inline)."""
        mj, model, d = self.mj, self.sim.model, self.data
        n_done, stop_at = self.n, self.n
        for k in range(self.n + 1):
            t = self.t0_s + k * self.h
            mj.mj_step1(model, d)
            self._observe(k, t)
            if not self.fell and self._checks(k, t):
                stop_at = min(self.n, k + self.post_steps)
            if k == self.n or (self.fell and k >= stop_at):
                n_done = k
                break
            tau = self.zero_tau
            if self.controller is not None:
                tau = self.controller(t, self.qpos.copy(), self.qvel.copy(), self.contact)
                tau = np.ascontiguousarray(tau, dtype=float)
            assert np.all(np.abs(tau) < me.MUJOCO_MAX_VALUE)
            self.ctrl[:], self.tau[k] = tau, tau
            if self.pushed or k in self.push_steps:
                self._push(k)
            mj.mj_step2(model, d)
            self._contacts_listed(k)
            if d.time < t + 0.5 * self.h:  # MuJoCo reset the data
                assert self.fell
                n_done = k
                break
            if on_step is not None:
                on_step(k + 1, t + self.h, self.qpos_ro, self.qvel_ro)
        return self._result(n_done)

    def _observe(self, k, t):
        self.q9[k], self.v9[k], self.energies[k] = self.qpos, self.qvel, self.energy
        c = self.contact
        c.step, c.time_s = k, t
        xyz = self.data.site_xpos[self.sim._sites]
        if self.site_xyz is None:
            c._position[:], c._gap[:] = xyz[:, 0::2], xyz[:, 2]
        self._feet(k, xyz.tolist())

    def _feet(self, k, xyz):
        self.pitch, self.touch = np.zeros(2), np.zeros(2, dtype=np.int64)
        if not hasattr(self, "anchor"):
            self.anchor = [math.nan, math.nan]
        active = self.contact._active
        for s, (hi, ti) in enumerate(self.sim._foot_corners):
            (hx, _, hz), (tx, _, tz) = xyz[hi], xyz[ti]
            self.pitch[s] = foot_pitch_from_corners.py_func(hx, hz, tx, tz)
            ah, at = active[hi], active[ti]
            self.touch[s] = 1 if (ah or at) else 0
            if ah and at:
                if self.anchor[s] != self.anchor[s]:
                    self.anchor[s] = hx
                self.slip[k, s] = abs(hx - self.anchor[s])
            else:
                self.anchor[s] = math.nan

    def _checks(self, k, t):
        if self.user_check is not None:
            reason = self.user_check(t, self.q9[k].copy(), self.v9[k].copy(), self.contact)
            if reason:
                return self._fall(str(reason), t)
        det = self.sim.fall_detector
        if det is None:
            return False
        code, value = fall_code(self.q9[k], self.pitch, self.touch, self.slip[k],
                                det.thresholds())  # fmt: skip
        return self._fall(describe_fall(code, value, det), t) if code > 0 else False


def _assert_same_runs(a, b):
    for f in dataclasses.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray):
            assert x.dtype == y.dtype and x.shape == y.shape, f.name
            assert x.tobytes() == y.tobytes(), f.name  # bit for bit (NaN included)
        elif f.name != "metadata":
            assert x == y or (x != x and y != y), f.name


def _both(monkeypatch, run):
    """(the engine's run, the reference's run, how often the engine read the contact list)."""
    calls = []
    listed = me._MujocoRun._contacts_listed
    monkeypatch.setattr(me._MujocoRun, "_contacts_listed",
                        lambda self, k: calls.append(k) or listed(self, k))  # fmt: skip
    fast = run()
    monkeypatch.undo()
    monkeypatch.setattr(me, "_MujocoRun", _ListedRun)
    return fast, run(), calls


def test_the_contact_sensors_do_not_move_the_robot(biped, start):
    """The compiled model (with the contact sensors) steps as the bare MJCF, bit for bit."""
    sim = MujocoSimulator(biped, 1e-3)
    models = (sim.model, mujoco.MjModel.from_xml_string(sim.mjcf))
    assert models[0].nsensor == 4 and models[1].nsensor == 0
    datas = [mujoco.MjData(m) for m in models]
    for d in datas:
        d.qpos[:], d.qvel[:] = start
        d.qpos[1] -= 1e-4
    rng, touched = np.random.default_rng(3), 0
    for _ in range(300):
        tau = rng.normal(0.0, 20.0, 6)
        for m, d in zip(models, datas, strict=True):
            d.ctrl[:] = tau
            mujoco.mj_step(m, d)
        assert datas[0].qpos.tobytes() == datas[1].qpos.tobytes()
        assert datas[0].qvel.tobytes() == datas[1].qvel.tobytes()
        touched += datas[0].ncon
    assert touched > 0


def test_the_sensors_read_what_the_contact_list_says(biped, monkeypatch):
    """Standing under a PD and a push: the run equals the contact list's, bit for bit."""
    q9, push = _standing_q9(biped), ExternalForce("torso", (60.0, 0.0), 0.05, 0.1)
    fast, ref, calls = _both(monkeypatch, lambda: MujocoSimulator(biped, 1e-3).run(
        q9, np.zeros(9), 0.4, _pd(q9), [push]))  # fmt: skip
    _assert_same_runs(fast, ref)
    assert not fast.fell and fast.contact_active.all(axis=1).any()
    assert (fast.external_force_N != 0).any() and fast.penetration_residual.max() > 0.0
    assert len(calls) <= 2  # the first contact teaches the frame; the sensors after


def test_a_fall_and_after_are_the_contact_lists(biped, start, monkeypatch):
    sim = MujocoSimulator(biped, 1e-3)
    fast, ref, _ = _both(monkeypatch, lambda: sim.run(*start, 3.0, post_fall_s=0.2))
    assert fast.fell and fast.fall_reason == ref.fall_reason
    _assert_same_runs(fast, ref)


def test_the_featured_walk_is_the_contact_lists(biped, monkeypatch):
    """The featured controller, its stance-foot check and the push: the same walk, bit for bit."""
    from twistwalk.pipeline import featured_options, run_scenario

    opts = featured_options(steps=1, dt_s=1e-3, engine="mujoco", push_start_s=0.3)
    fast, ref, calls = _both(monkeypatch, lambda: run_scenario(biped, None, opts).sim)
    _assert_same_runs(fast, ref)
    assert not fast.fell and (fast.external_force_N != 0).any()
    assert len(calls) <= 2


def test_corner_sites_not_in_a_row_are_copied(biped, start):
    """Sites that are not consecutive rows of site_xpos: copied at every state, same run."""
    ctl = _pd(start[0])
    sim = MujocoSimulator(biped, 1e-3)
    view = sim.run(*start, 0.3, ctl, post_fall_s=0.05)
    sim._site_rows = None
    _assert_same_runs(sim.run(*start, 0.3, ctl, post_fall_s=0.05), view)


def test_strided_torques_are_read_as_torques(biped, start):
    """A non-contiguous float64 (6,) array from the controller: its values, not its memory."""
    ctl = _pd(start[0])
    plain = MujocoSimulator(biped, 1e-3).run(*start, 0.1, ctl)
    strided = MujocoSimulator(biped, 1e-3).run(
        *start, 0.1, lambda t, q, v, c: np.repeat(ctl(t, q, v, c), 2)[::2]
    )
    np.testing.assert_array_equal(strided.torque_Nm, plain.torque_Nm)
    np.testing.assert_array_equal(strided.q9, plain.q9)


# ----------------------------------------------------------------------------- errors
@pytest.mark.parametrize(
    ("field", "value", "match"),
    [
        ("timeconst_s", -0.01, "timeconst_s=-0.01 must be a finite number > 0"),
        ("dampratio", float("nan"), "dampratio=nan must be a finite number > 0"),
        ("solver", "LCP", r"solver='LCP' must be one of \['Newton', 'CG', 'PGS'\]"),
        ("iterations", 0, "iterations=0 must be an integer >= 1"),
        ("sphere_radius_m", True, "sphere_radius_m=True must be a number"),
    ],
)
def test_bad_options_are_refused(field, value, match):
    with pytest.raises(ParameterError, match=match):
        MujocoOptions(**{field: value})


def test_a_time_constant_below_two_steps_is_refused(biped):
    with pytest.raises(ParameterError, match=r"below twice the time step 0\.004 s"):
        MujocoSimulator(biped, 4e-3, MujocoOptions(timeconst_s=0.005))


def test_bad_torques_name_the_step(biped, start):
    from twistwalk.errors import SimulationError

    with pytest.raises(SimulationError, match=r"at step 0 .*expected 6 joint torques"):
        MujocoSimulator(biped, 1e-3).run(*start, 0.01, lambda t, q, v, c: np.zeros(3))


def test_mujocos_silent_reset_is_an_error(biped, start):
    """MuJoCo resets the data on a huge acceleration (a warning only): the engine says so."""
    from twistwalk.errors import SimulationError

    def wild(t_s, q9, v9, contact):
        return np.full(6, 1e9 if t_s > 0.0045 else 0.0)

    with pytest.raises(SimulationError, match=r"at step 6 .*reset the state"):
        MujocoSimulator(biped, 1e-3, fall_detector=None).run(*start, 0.05, wild)


def test_torques_mujoco_would_zero_are_an_error(biped, start):
    from twistwalk.errors import SimulationError

    with pytest.raises(SimulationError, match=r"at step 0 .*would zero every control"):
        MujocoSimulator(biped, 1e-3).run(*start, 0.01, lambda t, q, v, c: np.full(6, 1e11))
    with pytest.raises(SimulationError, match=r"at step 0 .*not finite"):
        MujocoSimulator(biped, 1e-3).run(*start, 0.01, lambda t, q, v, c: np.full(6, np.nan))


def test_the_soft_contact_starts_loaded(biped):
    """start_depth_m lowers the start, so that the standing corners carry load at once."""
    q9 = _standing_q9(biped)
    loaded = MujocoSimulator(biped, 2e-3).run(q9, np.zeros(9), 0.01, _pd(q9))
    assert loaded.q9[0, 1] == pytest.approx(q9[1] - 1e-4, abs=1e-15)
    assert loaded.contact_active[0].all()
    flush = MujocoSimulator(biped, 2e-3, MujocoOptions(start_depth_m=0.0)).run(
        q9, np.zeros(9), 0.01, _pd(q9)
    )
    assert not flush.contact_active[0].any()  # on the surface: no load in the first step
    with pytest.raises(ParameterError, match="start_depth_m=-0.001 must be a number in"):
        MujocoOptions(start_depth_m=-1e-3)


def test_a_run_may_start_later(biped, start):
    """t0_s shifts the clock (MuJoCo's too): no false reset, the push windows move with it."""
    res = MujocoSimulator(biped, 1e-3).run(*start, 0.01, _pd(start[0]), t0_s=2.0)
    assert res.time_s[0] == 2.0 and res.n_steps == 10
