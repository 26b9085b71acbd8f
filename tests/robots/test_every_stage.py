"""Both registered robots through every stage the command line has for them.

For each robot: ``optimize`` (the gait, verified), ``tune`` (the rules and the
certificate for its N), ``simulate`` (a short pushed walk from the optimised gait,
with its verdict) and ``view`` (that run's HTML page), ``campaign`` (one one-step run
on Dask, stored and reported; RABBIT's walks the optimised gait) and ``atlas`` (one
cell at a coarse discretisation, verified).
What serves only biped7 (the foot's authority, biped7's campaign kinds other than the
push map) refuses ``--robot rabbit`` in one line (``test_cli_robot.py``,
``tests/campaign/test_rabbit.py``).
"""

from __future__ import annotations

import contextlib
import functools
import io
import json

import pytest

from twistwalk.cli import ExitCode, main
from twistwalk.robots import get_robot, robot_names

#: Per robot: the extra flags of each stage (short problems; N from its own scenario).
STAGES = {
    "biped7": {
        "optimize": ["--intervals", "20"],
        "tune": ["--N", "9.243", "--r0", "0.1", "--settling-time", "0.5"],
        "simulate": ["--steps", "1", "--no-figures", "--no-compare"],
        "campaign": {"controllers": ["paper"]},
        "atlas": ["--speeds", "0.5", "--step-times", "0.53", "--intervals", "8",
                  "--compare-cold", "0"],
    },
    "rabbit": {
        "optimize": ["--intervals", "20"],
        "tune": ["--N", "26.31", "--r0", "0.05", "--settling-time", "0.4"],
        "simulate": ["--steps", "1"],
        "campaign": {"controllers": ["implicit"], "robot": "rabbit"},
        "atlas": ["--speeds", "0.5", "--step-lengths", "0.4", "--intervals", "12"],
    },
}  # fmt: skip


def _run(argv: list[str]) -> tuple[int, str]:
    buffer = io.StringIO()
    with contextlib.redirect_stdout(buffer):
        code = main(argv)
    return code, buffer.getvalue()


@pytest.fixture(scope="module")
def gaits(tmp_path_factory):
    """``optimize --robot NAME --json`` once per robot: name -> (file, summary)."""
    out = {}
    for name in robot_names():
        path = tmp_path_factory.mktemp(name) / "ref.npz"
        flags = STAGES[name]["optimize"]
        code, text = _run(["optimize", "--robot", name, *flags, "--out", str(path), "--json",
                           "--quiet"])  # fmt: skip
        assert code == ExitCode.OK, name
        assert [p.name for p in path.parent.iterdir()] == ["ref.npz"]  # no temporary left
        out[name] = (path, json.loads(text))
    return out


def test_every_registered_robot_has_its_stages():
    assert set(STAGES) == set(robot_names())
    for name in robot_names():
        assert get_robot(name).name == name


@pytest.mark.parametrize("name", list(STAGES))
def test_optimize_finds_a_verified_gait(name, gaits):
    path, summary = gaits[name]
    assert path.is_file()
    if name == "biped7":  # the collocation gait, checked against the Pinocchio model
        assert summary["status"] == "Solve_Succeeded"
        assert max(summary["verify"]["residuals"].values()) < 1e-8
    else:  # the HZD gait, checked by a separate integration of its zero dynamics
        assert abs(summary["speed_m_s"] - 0.5) < 5e-3 and summary["periodicity_error"] < 1e-8
        assert abs(summary["poincare_eigenvalue"]) < 1.0


@pytest.mark.parametrize("name", list(STAGES))
def test_tune_gives_the_rules_and_their_certificate(name):
    code, text = _run(["tune", "--robot", name, *STAGES[name]["tune"], "--json"])
    result = json.loads(text)
    assert code in (ExitCode.OK, ExitCode.FELL_OR_NOT_CERTIFIED)
    assert result["satisfies_rules"] and 0 < result["mu1"] < result["mu2"]
    assert (result["authority"] is None) == (name != "biped7")  # the foot is biped7's


@pytest.mark.parametrize("name", list(STAGES))
def test_simulate_walks_the_optimised_gait(name, gaits, tmp_path, monkeypatch):
    path, _ = gaits[name]
    out = tmp_path / "run"
    if name == "rabbit":  # one finite-difference Jacobian of the Poincare map, not two
        from twistwalk.hzd import scenario

        short = functools.partial(scenario.RabbitScenario, poincare_steps=(3e-3,))
        monkeypatch.setattr(scenario, "RabbitScenario", short)
    argv = ["simulate", "--robot", name, *STAGES[name]["simulate"], "--reference", str(path)]
    code, text = _run([*argv, "--out", str(out)])
    assert code == ExitCode.OK, text[-2000:]
    summary = json.loads((out / "summary.json").read_text())
    if name == "rabbit":
        assert "RABBIT, hybrid engine: 1/1 steps, no fall" in text
        assert "settled within T^d after every impact: True" in text
        assert "all inside the unit circle" in text
        assert "certificate of these gains: FAIL" in text  # the rules' gains, honestly
        assert summary["verdict"]["ok"] and summary["engine"] == "hybrid"
        assert len(summary["poincare"]) == 1
        assert {p.name for p in out.iterdir()} >= {"phase_portrait.png", "outputs.png"}
    # view: the run's animated scene, written as a self-contained HTML page
    page = tmp_path / "walk.html"
    code, text = _run(["view", "--robot", name, str(out), "--html", str(page)])
    assert code == ExitCode.OK, text[-2000:]
    html = page.read_text()
    assert html.lstrip().lower().startswith("<!doctype html") or "<html" in html[:2000].lower()
    assert len(html) > 10_000  # the scene and its animation, not an empty page
    code, _ = _run([*argv, "--out", str(out)])
    assert code == ExitCode.FAILURE  # an existing run is kept, not overwritten


@pytest.mark.parametrize("name", list(STAGES))
def test_campaign_runs_stores_and_reports(name, gaits, tmp_path):
    spec = tmp_path / "one.toml"
    fields = {"name": "one", "steps": 1, **STAGES[name]["campaign"]}
    spec.write_text("".join(f"{k} = {json.dumps(v)}\n" for k, v in fields.items())
                    + "[grid]\npush_fx_N = [0.0]\n")  # fmt: skip
    out = tmp_path / "c"
    argv = ["campaign", str(spec), "--robot", name, "--out", str(out), "--workers", "1",
            "--quiet", "--no-figures", "--json"]  # fmt: skip
    if name == "rabbit":
        argv += ["--reference", str(gaits[name][0])]
    code, text = _run(argv)
    assert code == ExitCode.OK, text[-2000:]
    summary = json.loads(text)
    assert summary["new_rows"] == summary["total"] == 1 and summary["errors"] == 0
    header, row = (out / "results.csv").read_text().splitlines()
    values = dict(zip(header.split(","), row.split(","), strict=True))
    assert values["status"] == "ok" and values["fell"] == "False"
    assert (out / "report.md").is_file()


@pytest.mark.parametrize("name", list(STAGES))
def test_atlas_solves_and_verifies_a_cell(name, tmp_path):
    out = tmp_path / "a"
    code, text = _run(["atlas", "--robot", name, *STAGES[name]["atlas"], "--out", str(out),
                       "--no-figures", "--json"])  # fmt: skip
    assert code == ExitCode.OK, text[-2000:]
    summary = json.loads(text)
    assert summary["ok"] == summary["cells"] == 1
    index = json.loads((out / "atlas.json").read_text())
    assert index.get("robot", "biped7") == name
    (entry,) = index["cells"].values()
    assert entry["status"] == "ok" and (out / entry["file"]).is_file()
