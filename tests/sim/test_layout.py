"""Tests of the simulator records and kernels: options, SimModel/SimData, enums, linalg, modes."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from numba import literal_unroll, njit

import twistwalk.sim as sim_pkg
from twistwalk.errors import ModelError, ParameterError, SimulationError
from twistwalk.model import CONTACT_FRAMES, load_biped
from twistwalk.sim import ContactMode, FallDetector, SimOptions, Simulator
from twistwalk.sim._kernels.layout import DYN_WORK_ROWS, NV, SimData, SimModel
from twistwalk.sim._kernels.linalg import back_substitute, cho_solve, cholesky
from twistwalk.sim._kernels.modes import (
    SEPARATE,
    SLIDE_NEG,
    SLIDE_POS,
    STICK,
    classify,
    mode_warm_start,
    newton_system,
)
from twistwalk.sim._kernels.packed import (
    new_packed_data,
    new_packed_trace,
    unpack_data,
    unpack_trace,
)
from twistwalk.sim._kernels.stages import StepStatus
from twistwalk.sim.contact import MODE_NAMES
from twistwalk.sim.result import CONTACT_MODE_NAMES, MODE_NONE, MODE_SLIDE_POS, MODE_STICK
from twistwalk.sim.simmodel import build_sim_model, check_kinematics, new_sim_data
from twistwalk.sim.stepper import STATUS_MESSAGES


@pytest.fixture(scope="module")
def biped():
    return load_biped()


# ---------------------------------------------------------------------------- SimOptions


def test_sim_options_defaults_and_normalisation():
    opts = SimOptions()
    assert opts.dt_s == 1e-3 and opts.friction_coefficient == 0.7
    assert opts.gravity_m_s2 == (0.0, -9.81) and opts.contact_frames == CONTACT_FRAMES
    assert opts.fall_detector == FallDetector()
    o2 = SimOptions(dt_s=2e-3, gravity_m_s2=np.array([0.1, -9.0]), contact_frames=["left_heel"])
    assert o2.gravity_m_s2 == (0.1, -9.0) and isinstance(o2.gravity_m_s2[0], float)
    assert o2.contact_frames == ("left_heel",)
    with pytest.raises(dataclasses.FrozenInstanceError):
        opts.dt_s = 2e-3  # type: ignore[misc]


@pytest.mark.parametrize(
    ("kwargs", "error", "message"),
    [
        ({"dt_s": 0.0}, SimulationError, "time step dt_s = 0.0 must be a finite number > 0"),
        ({"dt_s": True}, SimulationError, "time step dt_s = True must be"),
        ({"friction_coefficient": -0.1}, ParameterError, "friction_coefficient must be finite"),
        ({"contact_method": "lcp"}, ParameterError, "contact_method must be 'pgs' or 'exact'"),
        ({"gravity_m_s2": (0.0,)}, ParameterError, "gravity must be True, False or two finite"),
        ({"ground_height_m": np.inf}, ParameterError, "ground_height_m must be finite, got inf"),
        ({"contact_margin_m": -1e-3}, ParameterError, "contact_margin_m must be >= 0, got -0.001"),
        ({"gap_correction": 1.5}, ParameterError, r"gap_correction must be in \[0, 1\], got 1.5"),
        ({"pgs_max_iterations": 0}, ParameterError, "pgs_max_iterations must be an integer >= 1"),
        ({"pgs_tolerance": 0.0}, ParameterError, "pgs_tolerance must be finite and > 0"),
        ({"pgs_relaxation": 2.0}, ParameterError, r"pgs_relaxation must be in \(0, 2\)"),
        ({"fall_detector": "yes"}, ParameterError, "fall_detector must be a FallDetector or None"),
        ({"contact_frames": ("a", "a")}, ParameterError, "contact_frames has duplicates"),
    ],
)
def test_sim_options_validate(kwargs, error, message):
    with pytest.raises(error, match=message):
        SimOptions(**kwargs)


def test_sim_options_metadata_is_every_setting():
    opts = SimOptions(pgs_polish=False)
    meta = opts.to_metadata()
    names = [f.name for f in dataclasses.fields(SimOptions)]
    assert list(meta) == [n for n in names if n not in ("fall_detector", "contact_frames")]
    assert meta["gravity_m_s2"] == [0.0, -9.81] and meta["pgs_polish"] is False
    assert opts.fall_detector_metadata() == {
        "min_hip_height_m": 0.5,
        "max_torso_pitch_rad": 1.0,
        "max_foot_slip_m": 0.05,
        "max_foot_rotation_rad": 0.5,
        "check": None,
    }
    assert SimOptions(fall_detector=None).fall_detector_metadata() is None


def test_simulator_takes_options_or_keywords(biped):
    opts = SimOptions(dt_s=2e-3, friction_coefficient=0.5)
    a = Simulator(biped, opts)
    b = Simulator(biped, dt_s=2e-3, friction_coefficient=0.5)
    assert a.options == b.options == opts
    assert a.dt_s == 2e-3 and a.contact_frames == CONTACT_FRAMES
    for x, y in zip(a.sim_model, b.sim_model, strict=True):
        np.testing.assert_array_equal(x, y)
    c = Simulator(biped, opts, gravity=False, dt_s=1e-3)  # keywords replace fields
    assert c.options.gravity_m_s2 == (0.0, 0.0) and c.dt_s == 1e-3
    assert c.options.friction_coefficient == 0.5
    with pytest.raises(ParameterError, match=r"unknown settings \['dt'\]"):
        Simulator(biped, dt=1e-3)
    with pytest.raises(ParameterError, match="second argument must be a SimOptions"):
        Simulator(biped, 1e-3)  # type: ignore[arg-type]
    with pytest.raises(AttributeError, match="no attribute 'nonsense'"):
        _ = a.nonsense


def test_result_metadata_comes_from_options(biped):
    q0, v0 = biped.standing_state()
    sim = Simulator(biped, gap_correction=0.1)
    res = sim.run(q0, v0, 0.002)
    expected = {
        **sim.options.to_metadata(),
        "urdf_path": str(biped.urdf_path),
        "external_forces": [],
        "fall_detector": sim.options.fall_detector_metadata(),
        "loop": {
            "path": "per-step",
            "reason": "the controller is a NoneType, not a CompiledWalkingController",
            "python_steps": 2,
        },
    }
    assert res.metadata == expected
    assert res.metadata["gap_correction"] == 0.1


# ---------------------------------------------------------------------------- enums


def test_contact_modes_defined_once():
    assert [m.value for m in ContactMode] == [-1, 0, 1, 2, 3]
    assert MODE_STICK is ContactMode.STICK and MODE_SLIDE_POS is ContactMode.SLIDE_POS
    assert (SEPARATE, STICK, SLIDE_POS, SLIDE_NEG) == (0, 1, 2, 3)
    # the name tables follow the enum
    assert CONTACT_MODE_NAMES[MODE_NONE + 1] == "none"
    for mode, name in zip(list(ContactMode)[1:], MODE_NAMES, strict=True):
        assert CONTACT_MODE_NAMES[mode + 1] == name


def test_every_failing_status_has_a_message():
    assert set(STATUS_MESSAGES) == set(StepStatus) - {StepStatus.OK}
    text = STATUS_MESSAGES[StepStatus.NOT_PD].format(q=1, v=2, tau_joints=3, tau_base=4)
    assert text == "mass matrix is not positive definite at q9 = 1"


def test_pgs_kernel_is_not_public():
    assert "pgs_kernel" not in sim_pkg.__all__ and "solve_contact" in sim_pkg.__all__
    assert not hasattr(sim_pkg, "pgs_kernel")


# ---------------------------------------------------------------------------- SimModel, SimData


def test_sim_model_and_data_layout(biped):
    sim = Simulator(biped)
    model = sim.sim_model
    assert isinstance(model, SimModel)
    m = len(CONTACT_FRAMES)
    assert model.contact_col.shape == (m,) and model.contact_mask.shape == (m, NV)
    assert model.kind.tolist() == [0, 1, 2, 2, 2, 2, 2, 2, 2]
    assert model.parent.tolist()[:3] == [-1, 0, 1]
    np.testing.assert_array_equal(model.foot_corners, [[0, 1], [2, 3]])
    assert model.body_mass_kg.sum() == pytest.approx(biped.total_mass_kg, rel=1e-12)
    data = new_sim_data(model)
    assert isinstance(data, SimData)
    assert data.M.shape == (NV, NV) and data.dyn_work.shape == (DYN_WORK_ROWS, NV)
    assert np.all(data.mode == ContactMode.NONE) and np.all(np.isnan(data.foot_anchor_x))


@njit
def _addresses(record, out):
    """Data address, size and shape of each array of ``record`` (borrowed views stay inside)."""
    i = 0
    for a in literal_unroll(record):
        out[i, 0] = a.ctypes.data if a.size > 0 else -1  # (an empty view's address: any)
        out[i, 1] = a.size
        for j in range(a.ndim):
            out[i, 2 + j] = a.shape[j]
        i += 1
    return i


@njit
def _data_addresses(df, di, m, out):
    return _addresses(unpack_data(df, di, m), out)


@njit
def _trace_addresses(tf, tm, m, nf, n, out):
    trace, ext = unpack_trace(tf, tm, m, nf, n)
    k = _addresses(trace, out)
    return k + _addresses((ext,), out[k:])


def _python_addresses(arrays) -> np.ndarray:
    out = np.zeros((len(arrays), 5), dtype=np.int64)
    for i, a in enumerate(arrays):
        out[i, :2] = a.ctypes.data if a.size > 0 else -1, a.size
        out[i, 2 : 2 + a.ndim] = a.shape
    return out


@pytest.mark.parametrize("m", [0, 1, 4])
def test_kernel_views_of_the_packed_buffers_are_the_python_views(m):
    """unpack_data / unpack_trace (borrowed views, no bounds check) see the Python records."""
    data, df, di = new_packed_data(m)
    out = np.zeros((len(data), 5), dtype=np.int64)
    assert _data_addresses(df, di, m, out) == len(data)
    np.testing.assert_array_equal(out, _python_addresses(list(data)))
    sizes = [a.size for a in data]
    assert sum(sizes) == df.size + di.size  # the views tile the buffers
    n, nf = 7, 2
    trace, ext, tf, tm = new_packed_trace(n, m, nf)
    out = np.zeros((len(trace) + 1, 5), dtype=np.int64)
    assert _trace_addresses(tf, tm, m, nf, n, out) == len(trace) + 1
    np.testing.assert_array_equal(out, _python_addresses([*trace, ext]))
    assert sum(a.size for a in trace[:-1]) + ext.size == tf.size


def test_kinematics_check_catches_a_wrong_model(biped):
    sim = Simulator(biped)
    good = sim.sim_model
    assert check_kinematics(sim.model, sim.data, good, CONTACT_FRAMES) in (True, False)
    offsets = good.contact_offset_xz.copy()
    offsets[1, 0] += 1e-6
    with pytest.raises(ModelError, match="contact frame 'left_toe': the planar point kinematics"):
        check_kinematics(
            sim.model, sim.data, good._replace(contact_offset_xz=offsets), CONTACT_FRAMES
        )
    mass = good.body_mass_kg.copy()
    mass[4] *= 1.001
    with pytest.raises(ModelError, match="planar potential energy"):
        check_kinematics(sim.model, sim.data, good._replace(body_mass_kg=mass), CONTACT_FRAMES)
    with pytest.raises(SimulationError, match="unknown contact frame 'nose'"):
        build_sim_model(sim.model, SimOptions(contact_frames=("nose",)))


def test_foot_pitch_from_corners_equals_joint_sum(biped):
    q0, v0 = biped.standing_state()
    rng = np.random.default_rng(5)
    q = q0 + rng.uniform(-0.3, 0.3, 9)
    q[1] += 1.0  # in the air
    res = Simulator(biped, gravity=False, fall_detector=None).run(q, rng.normal(size=9), 0.05)
    s = res.q9
    joint_sum = np.stack([s[:, 2] + s[:, 3:6].sum(1), s[:, 2] + s[:, 6:9].sum(1)], axis=1)
    np.testing.assert_allclose(res.foot_pitch_rad, joint_sum, rtol=0, atol=1e-12)
    assert np.ptp(res.foot_pitch_rad[:, 0]) > 1e-3  # the feet did rotate
    only_left = Simulator(biped, contact_frames=("left_heel", "left_toe"), fall_detector=None)
    res2 = only_left.run(q, v0, 0.01)
    # right foot without corners: the joint sum
    np.testing.assert_array_equal(res2.foot_pitch_rad[:, 1], res2.q9[:, 2] + res2.q9[:, 6:9].sum(1))


# ---------------------------------------------------------------------------- linalg


def random_spd(rng, n):
    A = rng.normal(size=(n, n))
    return A @ A.T + n * np.eye(n)


@pytest.mark.parametrize("divide", [False, True])
def test_cholesky_and_solves_match_numpy(divide):
    rng = np.random.default_rng(11)
    for n in (1, 3, 9):
        A = random_spd(rng, n)
        L = np.zeros((n, n))
        inv = np.zeros(n)
        assert cholesky(A, L, inv, n, divide)
        np.testing.assert_allclose(np.tril(L), np.linalg.cholesky(A), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(inv, 1.0 / np.diag(L), rtol=1e-15)
        x = rng.normal(size=n)
        y = x.copy()
        cho_solve(L, inv, y, n, divide)
        np.testing.assert_allclose(A @ y, x, rtol=1e-10, atol=1e-12)
        z = x.copy()
        back_substitute(L, inv, z, n, divide)
        np.testing.assert_allclose(np.tril(L).T @ z, x, rtol=1e-10, atol=1e-12)
        # in place, reading only the upper triangle
        B = A.copy()
        assert cholesky(B, B, inv, n, divide)
        np.testing.assert_array_equal(np.tril(B), np.tril(L))
        np.testing.assert_array_equal(np.triu(B, 1), np.triu(A, 1))
    indefinite = np.diag([1.0, -1.0])
    assert not cholesky(indefinite, np.zeros((2, 2)), np.zeros(2), 2, divide)


# ---------------------------------------------------------------------------- modes


def test_classify():
    assert classify(0.0, 5.0, 0.0, 1.0) == SEPARATE
    assert classify(1e-13, 0.0, 1e-12, 1.0) == SEPARATE
    assert classify(1.0, 0.5, 1e-12, 1.0) == STICK
    assert classify(1.0, 2.0, 1e-12, 1.0) == SLIDE_POS
    assert classify(1.0, -2.0, 1e-12, 1.0) == SLIDE_NEG
    assert classify(np.nan, 2.0, 1e-12, 1.0) == SEPARATE


def two_contact_problem(rng):
    J = rng.normal(size=(4, 6))
    W = J @ np.linalg.inv(random_spd(rng, 6)) @ J.T
    return W, rng.normal(size=4)


def test_mode_warm_start_solves_the_modes():
    rng = np.random.default_rng(2)
    W, c = two_contact_problem(rng)
    mu = np.array([1e3, 1e3])  # wide cones: no projection
    cand = np.array([0, 1])
    # both sticking: W p + c = 0 (W regular here) at a p inside the cones
    p_true = np.array([2.0, 0.3, 1.0, -0.2])
    p = np.zeros(4)
    modes = np.array([STICK, STICK])
    assert mode_warm_start(W, -W @ p_true, mu, p, modes, cand, 2)
    np.testing.assert_allclose(p, p_true, rtol=1e-8)
    # contact 0 slides towards +x (p_t = -mu p_n), contact 1 separates
    mu = np.array([0.5, 0.5])
    modes = np.array([SLIDE_POS, SEPARATE])
    c = c.copy()
    c[0] = -1.5 * (W[0, 0] - 0.5 * W[0, 1])  # then p_n = 1.5 solves v_n = 0
    p = np.full(4, 7.0)
    assert mode_warm_start(W, c, mu, p, modes, cand, 2)
    np.testing.assert_allclose(p, [1.5, -0.75, 0.0, 0.0], rtol=1e-9, atol=1e-12)
    # no contact with an impulse: nothing to predict, p untouched
    p = np.full(4, 7.0)
    assert not mode_warm_start(W, c, mu, p, np.array([SEPARATE, ContactMode.NONE]), cand, 2)
    np.testing.assert_array_equal(p, 7.0)


def test_newton_system_matches_its_equations():
    rng = np.random.default_rng(8)
    W, b = two_contact_problem(rng)
    W = np.vstack([np.hstack([W, np.zeros((4, 2))]), np.zeros((2, 6))])
    W[4:, 4:] = np.eye(2)
    b = np.append(b, [0.3, -0.2])
    mu = np.array([0.4, 0.6, 0.8])
    q = rng.uniform(0.1, 1.0, 6)
    w = W @ q + b
    modes = np.array([STICK, SLIDE_NEG, SEPARATE])
    A = np.zeros((6, 6))
    rhs = np.zeros(6)
    newton_system(W, w, q, mu, modes, A, rhs)
    delta = np.linalg.solve(A, rhs)
    p = q + delta
    v = W @ p + b
    np.testing.assert_allclose(v[:2], 0.0, atol=1e-10)  # sticking: both rows
    assert abs(v[2]) < 1e-10 and p[3] == pytest.approx(+0.6 * p[2], rel=1e-10)  # slide-
    np.testing.assert_allclose(p[4:], 0.0, atol=1e-12)  # separate
