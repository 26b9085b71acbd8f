"""RABBIT's campaigns: the same store, Dask execution, resume and report as biped7's.

One coarse gait (12 intervals, about 9 s) and the ``smoke`` kind: two one-step runs,
no F_x and 600 N from 0.3 of the step (a push RABBIT cannot survive: the row must
say it fell). The rows on LocalClusters of 1 and 2 workers must equal the serial
in-process rows, every column but the wall time.
"""

from __future__ import annotations

import dataclasses
import json

import pytest

from twistwalk.campaign import NotAvailableError, SpecError, load_spec, run_campaign
from twistwalk.campaign.runner import run_chunk
from twistwalk.campaign.store import ResultStore
from twistwalk.cli import ExitCode, main

NOT_COMPARED = ("wall_time_s", "worker", "finished_utc", "traceback")


def _compared(row):
    row = json.loads(json.dumps(row, sort_keys=True))
    return {k: v for k, v in row.items() if k not in NOT_COMPARED}


@pytest.fixture(scope="module")
def gait_file(tmp_path_factory):
    from twistwalk.hzd.design import design_gait
    from twistwalk.hzd.gait import HzdProblem

    path = tmp_path_factory.mktemp("gait") / "g12.npz"
    design_gait(HzdProblem(intervals=12), samples=200).save(path)
    return path


@pytest.fixture(scope="module")
def smoke(gait_file):
    from twistwalk.hzd.design import HzdGait

    return dataclasses.replace(load_spec("smoke", "rabbit"), gait=HzdGait.load(gait_file))


@pytest.fixture(scope="module")
def serial_rows(smoke):
    return [_compared(r) for r in run_chunk(tuple(smoke.runs()))]


def test_a_huge_push_is_a_fall_and_no_push_walks(serial_rows):
    calm, huge = (r["metrics"] for r in serial_rows)
    assert [r["status"] for r in serial_rows] == ["ok", "ok"]
    assert calm["verdict"] == "walked" and not calm["fell"] and calm["fall_step"] is None
    assert calm["all_settled_within_Td"] and calm["settling_max_s"] <= calm["settling_target_s"]
    assert calm["steps_completed"] == calm["steps_requested"] == 1
    assert huge["verdict"] == "fell" and huge["fell"] and huge["fall_step"] == 1
    assert huge["steps_completed"] == 0 and not huge["all_settled_within_Td"]
    assert huge["fall_reason"] and huge["push_fx_N_applied"] == 600.0
    assert 0 < huge["friction_ratio_max"] <= 0.7  # the simulator's limit (the slip is the fall)
    motors = ("left_hip", "left_knee", "right_hip", "right_knee")  # from the robot description
    peaks = [calm[f"torque_peak_{m}_Nm"] for m in motors]
    assert calm["torque_peak_max_Nm"] == max(peaks) and 0 < max(peaks) <= 150.0 + 1e-6


def test_rows_do_not_depend_on_the_workers(smoke, serial_rows, tmp_path):
    got = {}
    for workers, chunk in ((1, 1), (2, 1)):
        out = tmp_path / f"w{workers}"
        summary = run_campaign(smoke, out, workers=workers, chunk_size=chunk)
        assert summary.complete and summary.new_rows == 2 and summary.workers == workers
        assert summary.runs_per_s is not None and summary.runs_per_s > 0
        store = ResultStore(out)
        try:
            got[workers] = [_compared(r) for r in store.rows()]
        finally:
            store.close()
    serial = [{**r, "params": r["params"]} for r in serial_rows]
    assert got[1] == got[2]
    assert [r["metrics"] for r in got[1]] == [r["metrics"] for r in serial]
    again = run_campaign(smoke, tmp_path / "w1", workers=1)
    assert again.new_rows == 0 and again.skipped == 2 and again.workers == 0


def test_cli_campaign_rabbit_writes_resumes_and_refuses_another_gait(gait_file, tmp_path, capsys):
    out = tmp_path / "c"
    argv = ["campaign", "smoke", "--robot", "rabbit", "--reference", str(gait_file),
            "--out", str(out), "--workers", "1", "--quiet", "--no-figures"]  # fmt: skip
    assert main([*argv, "--json"]) == ExitCode.OK
    summary = json.loads(capsys.readouterr().out)
    assert summary["new_rows"] == 2 and summary["errors"] == 0
    assert {"gait.npz", "results.sqlite", "results.csv", "report.md", "report.json"} <= {
        p.name for p in out.iterdir()
    }
    assert not [p for p in out.iterdir() if p.name.startswith(".")]  # no temporary left
    header, *lines = (out / "results.csv").read_text().splitlines()
    assert "verdict" in header.split(",") and len(lines) == 2
    assert "| implicit | 2 | 1 | 1 | 0 | 1 |" in (out / "report.md").read_text()
    # resume: the kept gait is used without --reference
    assert main([*argv[:4], *argv[6:], "--json"]) == ExitCode.OK
    assert json.loads(capsys.readouterr().out)["skipped"] == 2
    other = tmp_path / "other.npz"
    from twistwalk.hzd.design import HzdGait

    g = HzdGait.load(gait_file)
    dataclasses.replace(g, cost_n2_m_s=g.cost_n2_m_s + 1.0).save(other)
    assert main([*argv[:5], str(other), *argv[6:]]) == ExitCode.FAILURE
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "holds another campaign" in err[0] and "--new" in err[0]
    assert main(["campaign", "--report", str(out), "--robot", "rabbit"]) == ExitCode.OK
    capsys.readouterr()
    assert main(["campaign", "--report", str(out)]) == ExitCode.FAILURE  # biped7's --robot
    assert "holds a campaign of robot 'rabbit', not 'biped7'" in capsys.readouterr().err
    old_hash = json.loads((out / "report.json").read_text())["spec"]["gait_sha256"]
    assert main([*argv[:5], str(other), *argv[6:], "--new"]) == ExitCode.OK
    names = {p.name for p in out.iterdir()}
    assert {"gait.npz", "results.sqlite"} <= names and len(
        [n for n in names if n.startswith("gait.npz.") or n.startswith("results.sqlite.")]
    ) == 2  # the old campaign and its gait are kept beside
    assert json.loads((out / "report.json").read_text())["spec"]["gait_sha256"] != old_hash


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["campaign", "transfer", "--robot", "rabbit"],
         "campaign kind 'transfer' does not apply to robot 'rabbit': it compares biped7's"),
        (["campaign", "parasitic", "--robot", "rabbit"],
         "campaign kind 'parasitic' does not apply to robot 'rabbit'"),
        (["campaign", "smoke", "--reference", "g.npz"],
         "campaign --reference: biped7's campaigns walk its default reference"),
        (["campaign", "smoke", "--robot", "rabbit", "--reference", "missing.npz"],
         "--reference 'missing.npz' does not exist"),
    ],
)  # fmt: skip
def test_cli_refusals_are_one_line_before_any_work(argv, message, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == ExitCode.FAILURE
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert captured.out == "" and len(lines) == 1 and message in lines[0], lines
    assert list(tmp_path.iterdir()) == []


def test_a_rabbit_spec_names_only_rabbit_axes_and_controllers(tmp_path):
    base = {"name": "r", "robot": "rabbit", "steps": 1, "controllers": ["implicit"]}
    from twistwalk.campaign import CampaignSpec

    with pytest.raises(SpecError, match="friction_coefficient is not an axis of robot 'rabbit'"):
        CampaignSpec.from_dict({**base, "grid": {"friction_coefficient": [0.5]}})
    with pytest.raises(SpecError, match="controller 'paper' is not one of robot 'rabbit'"):
        CampaignSpec.from_dict({**base, "controllers": ["paper"]})
    toml = tmp_path / "b.toml"
    toml.write_text('name = "b"\nrobot = "biped7"\nsteps = 1\ncontrollers = ["paper"]\n')
    with pytest.raises(SpecError, match="is a campaign of robot 'biped7', not of --robot rabbit"):
        load_spec(toml, "rabbit")
    with pytest.raises(NotAvailableError, match="'friction' does not apply to robot 'rabbit'"):
        load_spec("friction", "rabbit")
    ok = CampaignSpec.from_dict({**base, "grid": {"push_fx_N": [0.0], "initial_error_rad": [0.02]}})
    assert ok.to_dict()["robot"] == "rabbit" and ok.to_dict()["gait_sha256"] is None
    plain = CampaignSpec.from_dict({"name": "p", "steps": 1, "controllers": ["paper"]})
    assert "robot" not in plain.to_dict()  # biped7's spec hashes are unchanged
