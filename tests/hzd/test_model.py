from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from twistwalk.errors import ModelError, ShapeError
from twistwalk.hzd.model import (
    FOOT_FRAMES,
    GRAVITY_M_S2,
    RELABEL,
    THETA_ROW,
    RabbitModel,
    default_rabbit_urdf,
    stance_reaction_pinocchio,
)

RNG = np.random.default_rng(20030101)
STATES = [(RNG.uniform(-1.0, 1.0, 7), RNG.uniform(-2.0, 2.0, 7)) for _ in range(5)]


def _pin_mass(model, q):
    M = pin.crba(model.pin_model, model.pin_data, q)
    return np.triu(M) + np.triu(M, 1).T


def test_urdf_matches_biped7_legs_and_torso(rabbit):
    biped7 = pin.buildModelFromUrdf(str(Path(default_rabbit_urdf()).with_name("biped7.urdf")))
    for name in ("left_hip", "left_knee", "right_hip", "right_knee"):
        j7, jr = biped7.getJointId(name), rabbit.pin_model.getJointId(name)
        assert biped7.inertias[j7] == rabbit.pin_model.inertias[jr]
        assert biped7.jointPlacements[j7] == rabbit.pin_model.jointPlacements[jr]
        assert biped7.effortLimit[biped7.joints[j7].idx_v] == 150.0
    assert rabbit.mass_kg == pytest.approx(32.0)
    for side in ("left", "right"):
        ankle = biped7.jointPlacements[biped7.getJointId(f"{side}_ankle")].translation
        fr = rabbit.pin_model.frames[rabbit.pin_model.getFrameId(f"{side}_foot_point")]
        np.testing.assert_array_equal(fr.placement.translation, ankle)


@pytest.mark.parametrize("q, v", STATES)
def test_floating_casadi_matches_pinocchio(rabbit, q, v):
    M, h, pl, Jl, pr, Jr, com, _ = (np.array(x) for x in rabbit.floating(q, v))
    np.testing.assert_allclose(M, _pin_mass(rabbit, q), atol=1e-10, rtol=0)
    nle = pin.nonLinearEffects(rabbit.pin_model, rabbit.pin_data, q, v)
    np.testing.assert_allclose(h.ravel(), nle, atol=1e-10, rtol=0)
    pin.computeJointJacobians(rabbit.pin_model, rabbit.pin_data, q)
    pin.updateFramePlacements(rabbit.pin_model, rabbit.pin_data)
    for fid, p, J in zip(rabbit.foot_frame_ids, (pl, pr), (Jl, Jr), strict=True):
        pos = rabbit.pin_data.oMf[fid].translation[[0, 2]]
        Jp = pin.getFrameJacobian(rabbit.pin_model, rabbit.pin_data, fid, pin.LOCAL_WORLD_ALIGNED)
        np.testing.assert_allclose(p.ravel(), pos, atol=1e-12, rtol=0)
        np.testing.assert_allclose(J, Jp[[0, 2]], atol=1e-12, rtol=0)
    com_pin = pin.centerOfMass(rabbit.pin_model, rabbit.pin_data, q)
    np.testing.assert_allclose(com.ravel(), com_pin[[0, 2]], atol=1e-12)


@pytest.mark.parametrize("q, v", STATES)
def test_stance_casadi_matches_pinocchio_projection(rabbit, q, v):
    qs, vs = q[2:], v[2:]
    M, Cv, G, psw, Jsw, _, _, p_hip = (np.array(x) for x in rabbit.stance(qs, vs))
    Mp, hp = rabbit.stance_dynamics_pinocchio(qs, vs)
    np.testing.assert_allclose(M, Mp, atol=1e-10, rtol=0)
    np.testing.assert_allclose((Cv + G).ravel(), hp, atol=1e-10, rtol=0)
    q_e, v_e, J_phi = rabbit.stance_to_floating(qs, vs)
    np.testing.assert_allclose(p_hip.ravel(), q_e[:2], atol=1e-12)
    # the stance foot is pinned: at the origin and at rest
    _, _, pl, Jl, pr, Jr, _, _ = (np.array(x) for x in rabbit.floating(q_e, v_e))
    np.testing.assert_allclose(pl.ravel(), 0.0, atol=1e-12)
    np.testing.assert_allclose(Jl @ J_phi, 0.0, atol=1e-12)
    np.testing.assert_allclose(psw.ravel(), pr.ravel(), atol=1e-12)
    np.testing.assert_allclose(Jsw, Jr @ J_phi, atol=1e-12)


@pytest.mark.parametrize("q, _v", STATES)
def test_theta_is_the_stance_leg_angle(rabbit, q, _v):
    qs = q[2:]
    q_e, _, _ = rabbit.stance_to_floating(qs)
    hip = q_e[:2]  # the stance foot is at the origin; foot - hip = l (-sin th, -cos th)
    theta = np.arctan2(hip[0], hip[1])
    assert THETA_ROW @ qs == pytest.approx(theta, abs=1e-12)


def test_static_reaction_is_the_weight(rabbit):
    F = stance_reaction_pinocchio(rabbit, [0.1, -0.2, 0.3, 0.2, 0.4], np.zeros(5), np.zeros(5))
    np.testing.assert_allclose(F, [0.0, rabbit.mass_kg * GRAVITY_M_S2], atol=1e-9)


def test_relabel_swaps_legs_and_is_an_involution():
    np.testing.assert_array_equal(RELABEL @ RELABEL, np.eye(5))
    np.testing.assert_array_equal(RELABEL @ np.arange(5.0), [0, 3, 4, 1, 2])


def test_unequal_segments_are_rejected(tmp_path):
    text = default_rabbit_urdf().read_text()
    bad = text.replace(
        '<child link="left_foot_point"/>\n    <origin xyz="0 0 -0.4"',
        '<child link="left_foot_point"/>\n    <origin xyz="0 0 -0.45"',
    )
    assert bad != text
    path = tmp_path / "bad.urdf"
    path.write_text(bad)
    with pytest.raises(ModelError, match="equal lengths"):
        RabbitModel(path)


def test_bad_shapes_raise(rabbit):
    with pytest.raises(ShapeError):
        rabbit.stance_to_floating(np.zeros(4))
    with pytest.raises(ShapeError):
        rabbit.stance_to_floating(np.full(5, np.nan))


def test_foot_frames_exist(rabbit):
    assert all(rabbit.pin_model.existFrame(f) for f in FOOT_FRAMES)


@pytest.mark.parametrize("q, v", STATES)
def test_casadi_angular_momentum_matches_pinocchio(rabbit, q, v):
    L = float(rabbit.floating(q, v)[7])
    assert L == pytest.approx(rabbit.angular_momentum_pinocchio(q, v, (0.0, 0.0)), abs=1e-10)
