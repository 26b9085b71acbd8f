"""RunRecord (the content of run.npz) and StepReport: typed, validated, round-tripped."""

import dataclasses
import json

import numpy as np
import pytest

from twistwalk.errors import ParameterError, ShapeError
from twistwalk.pipeline import RunRecord, StepReport, step_reports
from twistwalk.pipeline.records import _PER_CALL_SHAPES


def _record(n=5, **changes):
    values = {name: np.zeros((n, *tail)) for name, tail in _PER_CALL_SHAPES.items()}
    values["time_s"] = np.arange(n) * 0.1
    values.update(
        impact_times_s=np.zeros(0), scuff_times_s=np.zeros(0),
        initial_error_direction=np.zeros(6), epsilon=np.full(6, 0.1), dt_s=0.1, settling_time_s=0.5,
        step_length_ref_m=0.25,
    )  # fmt: skip
    values.update(changes)
    return RunRecord(**values)


def test_record_is_the_npz_content_and_round_trips(paper_run, tmp_path):
    result, out = paper_run
    run = result.run
    run = result.run_full
    with np.load(out / "run.npz") as npz:
        assert list(npz.files) == [*run, "post_fall"]
        np.testing.assert_array_equal(npz["post_fall"], result.post_fall)
        for name in list(run):
            np.testing.assert_array_equal(npz[name], run[name])
            assert npz[name].dtype == run[name].dtype, name
        back = RunRecord.from_npz(npz)
    assert back.dt_s == run.dt_s and isinstance(back.dt_s, float)
    for name, arr in run.to_npz_dict().items():
        np.testing.assert_array_equal(back[name], arr)
    assert run["dt_s"].shape == () and run.calls == run.time_s.shape[0]


def test_step_reports_are_the_summary_steps(paper_run):
    result, out = paper_run
    summary = json.loads((out / "summary.json").read_text())
    assert [s.to_dict() for s in result.steps] == summary["steps"]
    assert result.steps == step_reports(
        result.run, result.options.dt_s, result.options.settling_time_s
    )


def test_record_shape_errors():
    with pytest.raises(
        ShapeError, match=r"^q9 has shape \(5, 8\), expected \(5, 9\) \(n = 5 calls\)$"
    ):
        _record(q9=np.zeros((5, 8)))
    with pytest.raises(ShapeError, match=r"^time_s has shape \(5, 1\), expected \(n,\)$"):
        _record(time_s=np.zeros((5, 1)))
    with pytest.raises(ShapeError, match=r"^epsilon has shape \(\), expected \(6,\)$"):
        _record(epsilon=np.asarray(0.1))
    with pytest.raises(ShapeError, match=r"^run.npz lacks the arrays \['skeleton_m'\]"):
        RunRecord.from_npz({k: v for k, v in _record().items() if k != "skeleton_m"})
    with pytest.raises(KeyError):
        _record()["nope"]
    assert len(_record()) == len(list(_record())) == 41  # with the parasitic loop's 3


def _step(**changes):
    values = dict(
        index=1, stance="right", start_s=0.5, end_s=1.0, duration_s=0.5, ended_by_impact=True,
        stance_foot_slip_m=0.0, stance_foot_rotation_rad=0.0, post_impact_error=0.05,
        tolerance_settling_s=(0.1,) * 6, settled_within_Td=(True,) * 6,
        settling_into_layer_s=(0.0,) * 6, layer_left=(True,) * 6, tol_q_rad=1e-3,
        tol_v_rad_s=1e-2, min_zmp_margin_m=0.01, torque_peak_Nm=(1.0,) * 6,
        saturation_counts=(0,) * 6, zmp_bounded_count=0,
    )  # fmt: skip
    values.update(changes)
    return StepReport(**values)


def test_step_report_validates_itself():
    assert _step().to_dict()["tolerance_settling_s"] == [0.1] * 6
    with pytest.raises(ParameterError, match=r"^stance='up' must be 'left' or 'right'$"):
        _step(stance="up")
    with pytest.raises(ParameterError, match=r"^index=-1 must be >= 0$"):
        _step(index=-1)
    msg = r"^tolerance_settling_s and settled_within_Td must be of equal length$"
    with pytest.raises(ParameterError, match=msg):
        _step(settled_within_Td=(True,))
    with pytest.raises(ParameterError, match=r"^layer_left must be None or of length 6$"):
        _step(layer_left=(True,))
    with pytest.raises(ParameterError, match=r"^tol_q_rad=0\.0 must be a finite number > 0$"):
        _step(tol_q_rad=0.0)
    with pytest.raises(ParameterError, match=r"^end_s must be given exactly when the step ended"):
        _step(end_s=None)
    with pytest.raises(dataclasses.FrozenInstanceError):
        _step().index = 2
