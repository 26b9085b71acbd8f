"""The scenario in both engines, the public controller constructor, the parasitic options."""

from __future__ import annotations

import json

import numpy as np
import pytest

from twistwalk.cli import main
from twistwalk.errors import ParameterError
from twistwalk.model import load_biped
from twistwalk.pipeline import featured_options, run_scenario
from twistwalk.pipeline.records import RunRecord
from twistwalk.pipeline.scenario import ScenarioOptions, build_controller

pytest.importorskip("mujoco")


@pytest.fixture(scope="module")
def biped():
    return load_biped()


def test_build_controller_is_the_scenarios(biped):
    opts = featured_options(steps=1, dt_s=1e-3)
    ctl = build_controller(opts, biped=biped)
    for name in ("stance", "steps", "impact_times_s", "in_impact_phase"):
        assert hasattr(ctl, name), name
    assert ctl.stance in ("left", "right") and ctl.steps == 0
    # the same object as run_scenario's: same torques at the start
    res = run_scenario(biped, None, opts)
    tau = ctl(0.0, res.sim.q9[0], res.sim.v9[0], None)
    other = build_controller(opts, biped=biped)
    np.testing.assert_array_equal(tau, other(0.0, res.sim.q9[0], res.sim.v9[0], None))
    with pytest.raises(ParameterError, match="options must be a ScenarioOptions"):
        build_controller({"law": "implicit"})


def test_a_mujoco_walk_says_its_engine(biped, tmp_path):
    opts = featured_options(steps=1, dt_s=1e-3, engine="mujoco", push=False)
    res = run_scenario(biped, None, opts)
    assert res.summary["engine"]["name"] == "mujoco"
    assert res.summary["engine"]["timeconst_s"] == 0.02
    assert res.summary["scenario"]["engine"] == "mujoco"
    assert res.sim.metadata["mjcf_check_max_error"] < 1e-9
    assert not res.fell, res.summary["fall_reason"]
    assert res.summary["steps_completed"] == 1
    # the record is the own engine's: it writes and reads back
    path = tmp_path / "run.npz"
    np.savez(path, **res.run.to_npz_dict())
    back = RunRecord.from_npz(np.load(path))
    np.testing.assert_array_equal(back.q9, res.run.q9)


def test_the_engines_disagree_where_the_contacts_differ(biped):
    """The same controller and scenario in both engines are not the same walk (not a copy)."""
    a = run_scenario(biped, None, featured_options(steps=1, dt_s=1e-3, push=False))
    b = run_scenario(biped, None, featured_options(steps=1, dt_s=1e-3, push=False,
                                                  engine="mujoco"))  # fmt: skip
    m = min(a.run.calls, b.run.calls)
    assert np.abs(a.run.q9[:m] - b.run.q9[:m]).max() > 1e-6
    assert a.summary["engine"]["name"] == "twistwalk"


def test_engine_options_are_checked_before_work():
    with pytest.raises(ParameterError, match="engine='bullet' must be one of"):
        ScenarioOptions(engine="bullet")
    with pytest.raises(ParameterError, match="below twice the time step"):
        ScenarioOptions(engine="mujoco", dt_s=2e-3, mj_timeconst_s=0.003)


def test_parasitic_options_in_the_scenario(biped):
    with pytest.raises(ParameterError, match=r"delay_s=0\.0005.*multiple"):
        ScenarioOptions(dt_s=1e-3, delay_s=5e-4)
    with pytest.raises(ParameterError, match="parasitic_seed="):
        ScenarioOptions(parasitic_seed=-1)
    opts = featured_options(steps=1, dt_s=1e-3, push=False, delay_s=2e-3, rate_noise_rad_s=0.01,
                            parasitic_seed=3)  # fmt: skip
    res = run_scenario(biped, None, opts)
    run = res.run
    # the controller saw the noisy, delayed state; the record keeps both
    assert not np.array_equal(run.measured_v9, run.v9)
    np.testing.assert_array_equal(run.measured_q9[2:, :2], run.q9[:-2, :2])  # base: delayed only
    assert res.summary["parasitic"]["delay_s"] == 2e-3
    again = run_scenario(biped, None, opts)
    np.testing.assert_array_equal(again.run.q9, run.q9)  # seeded: the same numbers


def test_cli_engine_and_parasitic_errors_are_one_line(tmp_path, capsys):
    out = str(tmp_path / "o")
    assert main(["simulate", "--engine", "mujoco", "--dt", "2e-3", "--mj-timeconst-s", "0.001",
                 "--out", out]) == 1  # fmt: skip
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("twistwalk: error: ")
    assert "--mj-timeconst-s" in err[0]
    assert main(["simulate", "--delay-s", "3e-4", "--out", out]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--delay-s" in err[0] and "0.0004" in err[0]
    assert not (tmp_path / "o").exists()  # checked before any work


def test_cli_mujoco_run(tmp_path, capsys):
    out = tmp_path / "mj"
    code = main(["simulate", "--engine", "mujoco", "--dt", "1e-3", "--steps", "1", "--no-push",
                 "--no-figures", "--no-compare", "--out", str(out), "--json"])  # fmt: skip
    summary = json.loads(capsys.readouterr().out)
    assert code == 0 and summary["engine"]["name"] == "mujoco"
