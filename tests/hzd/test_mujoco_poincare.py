"""MuJoCo's closed-loop Poincaré map: the section, its determinism, an unstable case, the summary.

The map is computed on the test gait (20 intervals) with the scenario's time steps; the
orbit is not converged here (the scenario's command does that): the tests check the
machinery, and the constructed unstable case checks that the verdict can fail.
"""

import json

import numpy as np
import pytest

from twistwalk.errors import SimulationError
from twistwalk.hzd.model import RELABEL, THETA_ROW
from twistwalk.hzd.poincare import MujocoSectionMap, mujoco_poincare_jacobian
from twistwalk.hzd.scenario import (
    RabbitScenario,
    build_closed_loop,
    orbit_post_impact_state,
    run_rabbit,
)

pytest.importorskip("mujoco")

#: Coarser than the scenario's (1e-3 s, 2.5e-4 s) for the 19-run Jacobians (the MuJoCo
#: contact's time constant, 5 ms, stays above 2 dt).
COARSE = {"period_s": 2e-3, "dt_s": 5e-4}


@pytest.fixture(scope="module")
def smap(gait):
    engine, *_ = build_closed_loop(gait, RabbitScenario(poincare_steps=()))
    return MujocoSectionMap(engine)


@pytest.fixture(scope="module")
def first_two(smap, gait):
    """The first section point (step 1) and the next one (after a touchdown)."""
    first = smap.first(orbit_post_impact_state(gait))
    return first, smap.advance(first)


def _theta(sec) -> float:
    q = sec.state[1:8][2:]  # mjSTATE_INTEGRATION: time, then qpos
    return float(THETA_ROW @ (q if sec.stance == "left" else RELABEL @ q))


def test_the_section_is_hit_exactly_once_per_step_past_the_landing(smap, first_two):
    first, second = first_two
    for sec in first_two:
        assert _theta(sec) == pytest.approx(smap.theta_s, abs=1e-12)
    assert (first.stance, second.stance) == ("left", "right")  # the legs swapped
    assert second.step_start_s > first.time_s  # the touchdown lies between the two
    # mid-step: about half a step after the touchdown, and the landing update is over
    assert 0.3 < second.time_s - second.step_start_s < 0.7
    corr = smap.loop.ctl.correction
    assert corr is None or corr.theta_end_rad <= smap.theta_s


def test_the_map_is_deterministic_from_a_state_copy(smap, first_two, gait):
    first, second = first_two
    again = smap.advance(first)  # after other runs (the fixture's) on the same MjData
    assert np.array_equal(again.state, second.state)
    assert np.array_equal(again.z, second.z)
    # the lift of a point's own coordinates is the point (to rounding)
    lifted = smap.lift(second, second.z)
    assert np.max(np.abs(lifted.state - second.state)) < 1e-12
    # and a changed section (later in the step) is refused before the landing blends out
    early = MujocoSectionMap(smap.engine, section_phase=0.05)
    with pytest.raises(SimulationError, match="before the landing update has blended out"):
        early.advance(early.first(orbit_post_impact_state(gait)))


def test_a_weak_pd_gives_a_mujoco_map_not_all_inside(gait):
    # the hybrid engine's unstable case: the boundary-layer law inside its layer is a weak
    # PD (kp = 0.2, kd = 0.1), no projection; the pre-feedback still cancels the model.
    # Without the landing update, as in the hybrid engine (measured: radius 4.8; with the
    # update, which re-anchors the outputs at every landing, the map is inside)
    sc = RabbitScenario(poincare_steps=(), **COARSE)
    engine, tuning, *_ = build_closed_loop(gait, sc)
    weak = tuning.settings(
        mu1=0.01, mu2=0.02, law="boundary_layer", limits=None, period_s=sc.period_s
    )
    engine.controller.settings = weak
    smap = MujocoSectionMap(engine, landing_blend_phase=None)
    base = smap.first(orbit_post_impact_state(gait))
    res = mujoco_poincare_jacobian(smap, base, 1e-3)
    assert res.engine == "mujoco"
    assert not res.stable and res.spectral_radius > 1.0
    assert "NOT all inside" in res.summary()


def test_the_scenario_reports_mujocos_map(gait, tmp_path):
    sc = RabbitScenario(poincare_steps=(3e-3,), poincare_orbit_steps=2, **COARSE)
    out = tmp_path / "run"
    run = run_rabbit(steps=1, push=False, engine="mujoco", out=out, gait=gait, scenario=sc)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["poincare_engine"] == "mujoco"
    (p,) = summary["poincare"]
    assert p["engine"] == "mujoco" and "theta = " in p["section"]
    assert len(p["eigenvalue_moduli"]) == 9
    details = summary["poincare_details"]
    assert details["orbit"]["steps_walked"] == 2  # capped here; the default walks to 1e-6
    assert details["map_evaluations"] == 2 + 1 + 19
    assert summary["verdict"]["poincare_all_inside_unit_circle"] == p["all_inside_unit_circle"]
    text = run.report()
    assert "mujoco engine's closed-loop Poincaré map" in text
    assert "MuJoCo's own orbit: 2 steps walked without the push" in text
