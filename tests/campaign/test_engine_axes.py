"""The engine, MuJoCo-contact and parasitic axes, the transfer presets, the per-engine report."""

import pytest

from twistwalk.campaign import SpecError, preset
from twistwalk.campaign.report import marginal_table, markdown_report, split_by_engine
from twistwalk.campaign.runner import run_options
from twistwalk.campaign.spec import CampaignSpec


def test_transfer_preset_is_the_issues_grid():
    spec = preset("transfer")
    grid = {a.name: a.values for a in spec.grid}
    assert grid["engine"] == ("twistwalk", "mujoco")
    assert grid["dt_s"] == (2e-4, 5e-4, 1e-3, 2e-3)
    assert grid["mj_timeconst_s"] == (0.005, 0.01, 0.02, 0.04)
    assert grid["initial_error_rad"] == (0.0, 0.02, 0.05)
    assert spec.steps == 8 and spec.controllers == ("featured-h",)
    assert len(spec.runs()) == 96


def test_featured_h_keeps_the_spec_time_step():
    spec = preset("transfer")
    run = next(r for r in spec.runs() if dict(r.point)["dt_s"] == 2e-3
               and dict(r.point)["engine"] == "mujoco")  # fmt: skip
    options, _ = run_options(run, 0.53)
    assert options.dt_s == 2e-3 and options.engine == "mujoco"
    assert options.law == "implicit" and options.dcm_barrier and options.authority_gains
    assert options.push_start_s == 1.08


def test_parasitic_preset_and_axes():
    spec = preset("parasitic")
    names = [a.name for a in spec.grid]
    assert names == ["engine", "delay_s", "actuator_lag_s", "rate_noise_rad_s"]
    run = spec.runs()[-1]
    options, _ = run_options(run, 0.53)
    assert options.parasitic.active and options.dt_s == 1e-3


def test_a_text_axis_takes_its_choices_only():
    match = r"engine = 'bullet' must be one of \['twistwalk', 'mujoco'\]"
    with pytest.raises(SpecError, match=match):
        CampaignSpec.from_dict({"name": "t", "steps": 1, "controllers": ["featured-h"],
                                "grid": {"engine": ["bullet"]}})  # fmt: skip


def _row(ctl, engine, dt, fell):
    return {"controller": ctl, "params": {"engine": engine, "dt_s": dt}, "status": "ok",
            "metrics": {"fell": fell, "steps_completed": 8 if not fell else 2,
                        "steps_requested": 8, "all_settled_within_Td": False,
                        "settling_max_s": None, "torque_peak_1_Nm": 1.0},
            "wall_time_s": 1.0, "run_id": "x", "error": None}  # fmt: skip


def test_the_report_is_per_engine():
    rows = [_row("featured-h", "twistwalk", 1e-3, False), _row("featured-h", "mujoco", 1e-3, True),
            _row("featured-h", "mujoco", 2e-3, False)]  # fmt: skip
    split, axes = split_by_engine(rows, ("engine", "dt_s"))
    assert axes == ("dt_s",)
    table = marginal_table(split, axes)["dt_s"]
    assert table["featured-h [mujoco]"] == {1e-3: [0, 1], 2e-3: [1, 1]}
    assert table["featured-h [twistwalk]"] == {1e-3: [1, 1]}
    spec = {"name": "t", "steps": 8, "controllers": ["featured-h"],
            "design_push_force_N": [50.0, 2.5]}  # fmt: skip
    text = markdown_report(spec, rows, ("engine", "dt_s"), [])
    assert "| featured-h [mujoco] | 2 | 1 | 1 |" in text
    assert "| 0.001 | 0/1 | 1/1 |" in text
