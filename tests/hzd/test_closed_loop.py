"""The hybrid closed loop: settling after impacts, a badly tuned case, the Poincaré map."""

import json

import numpy as np
import pytest

from twistwalk.hzd.control import OutputController, tune_rabbit
from twistwalk.hzd.metrics import walk_settling
from twistwalk.hzd.outputs import VirtualConstraints
from twistwalk.hzd.poincare import poincare_jacobian, section_state
from twistwalk.hzd.scenario import RabbitScenario, orbit_post_impact_state, run_rabbit
from twistwalk.hzd.simulate import EngineSettings, HipPush, HybridEngine
from twistwalk.hzd.stance import StanceModel
from twistwalk.output_paths import OutputDirError

#: Coarser than the scenario's (1e-3 s, 2.5e-4 s) to keep the tests fast.
PERIOD_S, DT_S, T_D = 2e-3, 5e-4, 0.4


@pytest.fixture(scope="module")
def parts(rabbit, gait):
    stance = StanceModel(rabbit)
    vc = VirtualConstraints.of(gait)
    tuning = tune_rabbit(stance, vc, T_D, 0.05, certificate=False)
    return stance, vc, tuning


def _engine(rabbit, parts, **settings):
    stance, vc, tuning = parts
    s = tuning.settings(period_s=PERIOD_S, **settings)
    return HybridEngine(rabbit, stance, OutputController(stance, vc, s), EngineSettings(dt_s=DT_S))


def _perturbed_start(engine, gait, error_rad):
    x = orbit_post_impact_state(gait)
    z = np.concatenate([x[1:5] + error_rad, x[5:]])
    return section_state(engine, z, float(x[0]))


def test_outputs_settle_within_td_after_every_impact(rabbit, parts, gait):
    eng = _engine(rabbit, parts)
    x0 = _perturbed_start(eng, gait, 0.01)
    y0 = eng.controller.constraints.evaluate(x0[:5], x0[5:]).y_rad
    assert np.min(np.abs(y0)) > 5e-3  # a real initial error on every output
    walk = eng.run(x0, 3, HipPush(start_s=1.0))
    assert not walk.fell, walk.fall_reason
    settling = walk_settling(walk, T_D)
    assert all(s.within_target for s in settling)
    assert np.nanmax(settling[0].settling_time_s) > 0.05  # step 1 really had to settle
    for s in settling:  # and the errors stayed below tolerance until the touchdown
        assert np.all(s.final_abs_y_rad <= 1e-3)


def test_a_badly_tuned_controller_is_reported_as_not_settling(rabbit, parts, gait):
    eng = _engine(rabbit, parts, mu1=0.5, mu2=1.0)  # 60 times below the rules' gains
    walk = eng.run(_perturbed_start(eng, gait, 0.01), 1)
    settling = walk_settling(walk, T_D)
    assert not settling[0].within_target
    assert np.any(np.isnan(settling[0].settling_time_s) | (settling[0].settling_time_s > T_D))


def test_closed_loop_poincare_eigenvalues(rabbit, parts, gait):
    res = poincare_jacobian(_engine(rabbit, parts), orbit_post_impact_state(gait), step=2e-3)
    assert res.eigenvalues.shape == (9,)
    assert res.stable and "all inside" in res.summary()
    # one eigenvalue is the zero dynamics' (the restricted map's slope); the outputs' are ~0
    assert res.spectral_radius == pytest.approx(gait.poincare_eigenvalue, abs=0.06)
    assert np.all(np.abs(res.eigenvalues[1:]) < 0.2)
    assert res.residual < 1e-3  # the sampled loop's fixed point, after one Newton step


def test_a_nearly_open_loop_controller_has_an_unstable_poincare_map(rabbit, parts, gait):
    # a weak PD (the boundary-layer law inside its layer: kp = 0.2, kd = 0.1)
    eng = _engine(rabbit, parts, mu1=0.01, mu2=0.02, law="boundary_layer", limits=None)
    res = poincare_jacobian(eng, orbit_post_impact_state(gait), step=1e-3, refine=False)
    assert not res.stable and res.spectral_radius > 1.0
    assert "NOT all inside" in res.summary()


def test_run_rabbit_writes_a_new_directory_and_refuses_an_existing_one(gait, tmp_path):
    sc = RabbitScenario(period_s=PERIOD_S, dt_s=DT_S, poincare_steps=())
    out = tmp_path / "run"
    run = run_rabbit(steps=2, push=False, out=out, gait=gait, scenario=sc)
    assert run.walk.completed_steps == 2
    summary = json.loads((out / "summary.json").read_text())
    assert summary["verdict"]["walked"] and summary["verdict"]["settled_every_step"]
    assert summary["verdict"]["ok"] is False  # no Poincaré map computed: no verdict claimed
    assert (out / "phase_portrait.png").stat().st_size > 10_000
    with pytest.raises(OutputDirError, match="exists"):
        run_rabbit(steps=1, out=out, gait=gait, scenario=sc)


def test_falls_are_detected_and_named(rabbit, parts, gait):
    stance, vc, tuning = parts
    ctl = OutputController(stance, vc, tuning.settings(period_s=PERIOD_S))
    x0 = orbit_post_impact_state(gait)
    # a shove of 1500 N on the hip for 0.1 s: the point foot cannot carry it
    eng = HybridEngine(rabbit, stance, ctl, EngineSettings(dt_s=DT_S))
    walk = eng.run(x0, 2, HipPush(force_n=(1500.0, 0.0), start_s=0.2, duration_s=0.1))
    assert walk.fell and walk.completed_steps == 0
    assert any(word in walk.fall_reason for word in ("slips", "lifts off", "hip at"))
    # a step that does not end in time
    short = HybridEngine(rabbit, stance, ctl, EngineSettings(dt_s=DT_S, step_time_max_s=0.3))
    walk = short.run(x0, 1)
    assert walk.fell and "did not end within 0.3 s" in walk.fall_reason
    assert not walk_settling(walk, T_D)[0].within_target
