"""run_scenario(report_authority=False): the foot's authority report skipped, and said so."""

import json

import pytest

from twistwalk.pipeline import ScenarioOptions, run_scenario
from twistwalk.pipeline.report import AUTHORITY_NOT_COMPUTED, summary_authority, verdict


@pytest.fixture(scope="module")
def short(biped, reference, tuning):
    """One step of the paper's scenario: with the report, without it, and the old way ({})."""
    options = ScenarioOptions(steps=1)
    return {
        "report": run_scenario(biped, reference, options, tuning=tuning),
        "skipped": run_scenario(biped, reference, options, tuning=tuning, report_authority=False),
        "empty": run_scenario(biped, reference, options, tuning=tuning, authority={}),
    }


def _without_timings(summary):
    return {k: v for k, v in summary.items() if k not in ("wall_time_s", "real_time_factor")}


def test_the_summary_says_not_computed_and_the_result_has_none(short):
    skipped = short["skipped"]
    assert skipped.summary["authority"] == AUTHORITY_NOT_COMPUTED == "not computed"
    assert skipped.authority is None
    assert summary_authority(skipped.summary) == {}
    json.dumps(skipped.summary, allow_nan=False)  # summary.json can hold it
    report = short["report"]
    assert report.authority is report.summary["authority"]
    assert len(report.summary["authority"]["authority"]["per_joint_rad_s2"]) == 6


def test_the_run_and_the_rest_of_the_summary_are_unchanged(short):
    """Only "authority" (and the verdict's sentence on it) tell the runs apart."""
    skipped, empty = short["skipped"], short["empty"]
    assert skipped.run.to_npz_dict().keys() == empty.run.to_npz_dict().keys()
    for key, value in skipped.run.to_npz_dict().items():
        assert value.tobytes() == empty.run.to_npz_dict()[key].tobytes(), key
    a, b = _without_timings(skipped.summary), _without_timings(empty.summary)
    assert a.pop("authority") == "not computed" and b.pop("authority") == {}
    assert a == b
    assert verdict(skipped.summary) == verdict(empty.summary)


def test_a_campaign_row_is_unchanged(short):
    """The row's columns (campaign.runner.metrics_from_result) are those of the old way."""
    from twistwalk.campaign.runner import metrics_from_result

    skipped = metrics_from_result(short["skipped"])
    assert skipped == metrics_from_result(short["empty"])
    assert skipped == metrics_from_result(short["report"])


def test_a_run_that_needs_the_report_computes_it_anyway(biped, reference):
    """An initial error reads the authority (its least time): computed without being wanted."""
    options = ScenarioOptions(steps=1, initial_error_rad=0.05)
    res = run_scenario(biped, reference, options, report_authority=False)
    assert isinstance(res.summary["authority"], dict) and res.authority is not None
    assert res.summary["initial_error_least_time_s"] is not None
