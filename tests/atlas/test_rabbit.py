"""``atlas --robot rabbit``: HZD gaits by continuation, verified, indexed, no silent holes.

One 1 x 2 atlas at 12 intervals through the command line (two solves, about 20-45 s
on the shared machine): the second cell is warm-started from the first.
"""

from __future__ import annotations

import dataclasses
import json

import pytest

from twistwalk.cli import ExitCode, main
from twistwalk.hzd.atlas import (
    PERIODICITY_TOL,
    HzdAtlasGrid,
    build_rabbit_atlas,
    cell_reason,
    warm_start,
)
from twistwalk.hzd.design import HzdGait
from twistwalk.hzd.gait import HzdProblem

ARGV = ["atlas", "--robot", "rabbit", "--speeds", "0.5", "--step-lengths", "0.4,0.45",
        "--intervals", "12"]  # fmt: skip


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    out = tmp_path_factory.mktemp("atlas") / "a"
    code = main([*ARGV, "--out", str(out), "--json"])
    return out, code


def test_every_cell_is_solved_by_continuation_and_verified(built, capsys):
    out, code = built
    assert code == ExitCode.OK
    index = json.loads((out / "atlas.json").read_text())
    assert index["robot"] == "rabbit" and index["format"] == "twistwalk-atlas"
    first, second = index["cells"]["v0.500_L0.400"], index["cells"]["v0.500_L0.450"]
    assert first["start"] == "cold" and first["warm_from"] is None
    assert second["start"] == "warm" and second["warm_from"] == "v0.500_L0.400"
    for e in (first, second):
        assert e["status"] == "ok" and e["reason"] is None and (out / e["file"]).is_file()
        assert e["periodicity_error"] < PERIODICITY_TOL and abs(e["poincare_eigenvalue"]) < 1
        assert abs(e["verified_step_length_m"] - e["step_length_m"]) < 1e-6
        gait = HzdGait.load(out / e["file"])
        assert gait.cost_n2_m_s == e["J"] and gait.step_length_m == e["verified_step_length_m"]
    assert first["J"] < second["J"]  # a longer step at the same speed costs more torque
    assert (out / "atlas_maps.png").stat().st_size > 10_000
    assert not [p for p in out.iterdir() if p.name.startswith(".")]  # no temporary left


def test_a_finished_atlas_resumes_without_solving(built, capsys):
    out, _ = built
    capsys.readouterr()
    before = (out / "atlas.json").read_text()
    assert main([*ARGV, "--out", str(out), "--json", "--no-figures"]) == ExitCode.OK
    summary = json.loads(capsys.readouterr().out)
    assert summary["ok"] == summary["cells"] == 2 and summary["not_ok"] == []
    assert (out / "atlas.json").read_text() == before


def test_a_cell_that_fails_says_why_and_has_no_file(tmp_path):
    grid = HzdAtlasGrid((0.5,), (0.4,), HzdProblem(intervals=12, max_iter=3))
    index = build_rabbit_atlas(grid, tmp_path)
    e = index["cells"]["v0.500_L0.400"]
    assert e["status"] == "failed" and e["file"] is None and e["J"] is None
    assert "Maximum_Iterations_Exceeded" in e["ipopt_status"] and "worst constraint" in e["reason"]
    assert [p.name for p in tmp_path.iterdir()] == ["atlas.json"]


def test_a_gait_that_fails_a_check_is_named(built):
    out, _ = built
    gait = HzdGait.load(out / "v0.500_L0.400.npz")
    problem = HzdProblem(intervals=12)
    assert cell_reason(gait, problem) is None
    bad = dataclasses.replace(gait, poincare_eigenvalue=-1.05, periodicity_error=1e-5)
    why = cell_reason(bad, problem)
    assert "|lambda| = 1.0500 >= 1" in why and "periodicity error 1.00e-05" in why
    assert "verified speed" in cell_reason(gait, dataclasses.replace(problem, speed_m_s=0.6))
    alpha_free, theta_minus, w = warm_start(gait, problem)
    assert alpha_free.shape == (4, 4) and w.shape == (13,) and theta_minus == gait.theta_minus_rad


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--step-times", "0.8"], "--step-times does not apply to this robot"),
        (["--walk", "x"], "--walk does not apply to this robot"),
        (["--speeds", "0.5:0.6:x"], "--speeds '0.5:0.6:x' is not START:STOP:COUNT"),
        (["--step-lengths", "1.3"], "step_length_m must be below 1.2 m"),
        (["--intervals", "4"], "--intervals 4: intervals must be an integer >= 8"),
    ],
)
def test_bad_input_is_one_line_before_any_work(extra, message, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["atlas", "--robot", "rabbit", *extra]) == ExitCode.FAILURE
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], lines
    assert list(tmp_path.iterdir()) == []


def test_an_atlas_of_the_other_robot_is_refused(built, tmp_path, capsys):
    out, _ = built
    assert main(["atlas", "--walk", str(out)]) == ExitCode.FAILURE
    assert "is an atlas of robot 'rabbit', not 'biped7'" in capsys.readouterr().err
    (tmp_path / "atlas.json").write_text((out / "atlas.json").read_text().replace(
        '"robot": "rabbit",\n "grid"', '"grid"'))  # fmt: skip
    assert main([*ARGV, "--out", str(tmp_path)]) == ExitCode.FAILURE
    assert "is an atlas of robot 'biped7', not 'rabbit'" in capsys.readouterr().err
