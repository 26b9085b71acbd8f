"""RABBIT in MuJoCo: the MJCF against Pinocchio, and one step of the closed loop."""

import numpy as np
import pytest

from twistwalk.errors import ModelError
from twistwalk.hzd.metrics import walk_settling
from twistwalk.hzd.mjcf import RabbitMujocoOptions, check_rabbit_mjcf, rabbit_mjcf
from twistwalk.hzd.scenario import RabbitScenario, build_closed_loop, orbit_post_impact_state

mujoco = pytest.importorskip("mujoco")


def test_mjcf_matches_the_pinocchio_model(rabbit):
    xml = rabbit_mjcf(rabbit, 2.5e-4, RabbitMujocoOptions())
    model = mujoco.MjModel.from_xml_string(xml)
    rng = np.random.default_rng(0)
    worst = check_rabbit_mjcf(mujoco, model, rabbit, rng.standard_normal((4, 7)),
                              rng.standard_normal((4, 7)))  # fmt: skip
    assert worst < 1e-9
    # a wrong inertia shows
    bad = mujoco.MjModel.from_xml_string(xml.replace('mass="12"', 'mass="12.5"', 1))
    with pytest.raises(ModelError, match="differs"):
        check_rabbit_mjcf(mujoco, bad, rabbit, rng.standard_normal(7), rng.standard_normal(7))


def test_two_mujoco_steps_walk_and_settle(gait):
    from twistwalk.hzd.mujoco_engine import run_mujoco

    # the scenario's steps: at dt = 5e-4 s the knees do not settle to the tolerance in MuJoCo
    sc = RabbitScenario(period_s=1e-3, dt_s=2.5e-4)
    engine, *_ = build_closed_loop(gait, sc)
    walk = run_mujoco(engine, orbit_post_impact_state(gait), 2)
    assert not walk.fell, walk.fall_reason
    assert walk.completed_steps == 2
    assert all(s.within_target for s in walk_settling(walk, sc.settling_time_s))
    # the touchdown is located inside MuJoCo's step and the control clock restarts there
    second = walk.steps[1]
    assert second.start_s == walk.steps[0].end_s == second.t_s[0]
    ticks = (second.t_s - second.start_s) / sc.period_s
    np.testing.assert_allclose(ticks, np.arange(len(ticks)), atol=1e-6)
    off_grid = second.start_s / sc.dt_s - round(second.start_s / sc.dt_s)
    assert abs(off_grid) > 1e-6  # not on MuJoCo's step grid: the step was shortened


def _contact_force(mujoco, m, d, geom) -> np.ndarray:
    """World (F_x, F_z) on a geom, read contact by contact (the engine reads it once a step)."""
    total, f6 = np.zeros(3), np.zeros(6)
    for i in range(d.ncon):
        c = d.contact[i]
        if geom in (c.geom1, c.geom2):
            mujoco.mj_contactForce(m, d, i, f6)
            w = c.frame.reshape(3, 3).T @ f6[:3]
            total += w if w[2] >= 0 else -w
    return total[[0, 2]]


def test_the_kept_foot_forces_follow_every_step_and_restore(gait):
    from twistwalk.hzd.mujoco_engine import SIDES, MujocoLoop
    from twistwalk.hzd.simulate import HipPush

    engine, *_ = build_closed_loop(gait, RabbitScenario(poincare_steps=()))
    loop = MujocoLoop(engine)
    loop.place(orbit_post_impact_state(gait))
    push = HipPush((50.0, 2.5), 0.05, 0.07)
    r, saved, seen, landed = loop.r, None, 0, 0

    def check(k):
        nonlocal seen
        for side in SIDES:
            expected = _contact_force(mujoco, r.m, r.d, r.geom[side])
            assert np.array_equal(r.foot_force(side), expected), (k, side)
            seen += expected[1] > 0.0

    for k in range(1100):  # through the first touchdown (the step takes about 0.8 s)
        touchdown, reason, _ = loop.period(push, None)
        assert not reason
        check(k)
        if touchdown:
            loop.touchdown()
            landed += 1
        if k == 80:  # during the push: MuJoCo's state holds the applied force
            saved = (loop.state(), r.stance, loop.t0)
            assert np.any(r.d.qfrc_applied != 0.0)
    assert landed == 1 and seen > 1000  # loaded feet: the comparison is not of zeros
    loop.restore(*saved)
    assert np.any(r.d.qfrc_applied != 0.0)
    loop.period(None, None)  # no push: the restored force is cleared
    check("after the restore")
    assert np.all(r.d.qfrc_applied == 0.0)
