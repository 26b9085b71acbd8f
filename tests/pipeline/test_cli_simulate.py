import json

import pytest

from twistwalk.cli import main
from twistwalk.pipeline.report import format_summary_table


def test_simulate_json_short_run(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(
        [
            "simulate",
            "--steps",
            "2",
            "--no-push",
            "--no-figures",
            "--no-compare",
            "--out",
            str(out),
            "--json",
        ]
    )
    captured = capsys.readouterr()
    summary = json.loads(captured.out)
    assert code == 0
    assert summary["steps_completed"] == 2 and summary["fell"] is False
    run = out / "implicit-contact-feasible"
    assert summary["runs_order"] == ["implicit-contact-feasible"]
    assert (out / "summary.json").is_file() and (run / "run.npz").is_file()
    assert sorted(summary["files"]) == [
        "implicit-contact-feasible/run.npz", "implicit-contact-feasible/summary.json",
        "summary.json",
    ]
    assert "simulating" in captured.err  # progress on stderr
    assert "\r" not in captured.err  # not a terminal: plain lines


def test_simulate_fall_exits_3_and_still_writes(tmp_path, capsys):
    out = tmp_path / "fall"
    code = main(
        [
            "simulate",
            "--steps",
            "3",
            "--gains",
            "1,1",
            "--no-figures",
            "--no-compare",
            "--out",
            str(out),
        ]
    )
    text = capsys.readouterr().out
    summary = json.loads((out / "implicit-contact-feasible" / "summary.json").read_text())
    if summary["fell"]:
        assert code == 3 and "FELL" in text
    else:
        assert code == 0 and not summary["all_settled_within_Td"]


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--steps", "two"], "twistwalk: error: --steps 'two' is not a number"),
        (["--steps", "1.5"], "twistwalk: error: --steps '1.5' must be a whole number >= 1"),
        (
            ["--push-force-N", "50"],
            "twistwalk: error: --push-force-N '50' is not 2 comma-separated numbers",
        ),
        (["--gains", "1,x"], "twistwalk: error: --gains '1,x' is not 2 comma-separated numbers"),
        (
            ["--boundary-layer", "-1"],
            "twistwalk: error: --boundary-layer '-1' must be a finite number > 0",
        ),
        (
            ["--initial-error", "-0.1"],
            "twistwalk: error: --initial-error '-0.1' must be a finite number >= 0",
        ),
        (["--zmp-margin-m", "x"], "twistwalk: error: --zmp-margin-m 'x' is not a number"),
    ],
)
def test_simulate_bad_options_one_line(tmp_path, capsys, argv, message):
    out = tmp_path / "never"
    assert main(["simulate", *argv, "--out", str(out)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [message]
    assert not out.exists()


def test_simulate_law_projection_and_initial_error_reach_the_outputs(tmp_path, capsys):
    out = tmp_path / "run"
    argv = ["simulate", "--steps", "1", "--no-push", "--no-figures", "--out", str(out)]
    code = main([*argv, "--law", "implicit", "--contact-feasible", "--initial-error", "0.02"])
    text = capsys.readouterr().out
    top = json.loads((out / "summary.json").read_text())
    summary = json.loads((out / "implicit-contact-feasible" / "summary.json").read_text())
    assert code in (0, 3)
    assert top["runs_order"] == ["implicit-contact-feasible", "implicit-unprojected"]
    assert (out / "implicit-unprojected" / "run.npz").is_file()
    assert summary["scenario"]["law"] == "implicit"
    assert summary["scenario"]["contact_feasible"] is True
    assert summary["scenario"]["initial_error_rad"] == 0.02
    assert top["comparison"]["other_run"]["contact_feasible"] is False  # side by side
    assert "QP infeasible" in text and "acceleration authority" in text
    assert summary["authority"]["fits_per_joint"][:3] == [False] * 3


def test_simulate_missing_reference_file(tmp_path, capsys):
    missing = tmp_path / "nope.npz"
    assert main(["simulate", "--reference", str(missing), "--out", str(tmp_path / "o")]) == 1
    assert capsys.readouterr().err.strip() == (
        f"twistwalk: error: --reference: reference file {str(missing)!r} does not exist; give "
        "a file written by 'twistwalk optimize --out FILE', or leave --reference out for the "
        "bundled one"
    )


def test_simulate_records_the_authority_adapted_gains(tmp_path, capsys):
    """Default --authority-gains: the stance ankle (authority 0.70 < mu2 - mu1) is adapted."""
    argv = ["simulate", "--steps", "1", "--no-push", "--no-figures", "--no-compare", "--json"]

    def run_summary(name):
        return json.loads((tmp_path / name / "implicit-contact-feasible/summary.json").read_text())

    def gains(name):
        return run_summary(name)["gains"]

    assert main([*argv, "--out", str(tmp_path / "a")]) == 0
    g = gains("a")
    assert g["adapted_joints"] == ["stance_ankle"]
    assert g["raised_joints"] == ["swing_ankle"] and g["raise_fraction"] == 0.1
    s, d = g["mu1"] + g["mu2"], g["mu2"] - g["mu1"]
    for j, (m1, m2) in enumerate(zip(g["mu1_per_joint"], g["mu2_per_joint"], strict=True)):
        if j == 5:  # raised to its room, within the rules: a larger sum
            assert m1 + m2 > s + 100 and m2 - m1 > d
            continue
        assert abs(m1 + m2 - s) < 1e-9
        assert (m2 - m1 < d - 1e-9) == (j == 0)
    assert "measured, not certified" in g["note"] and "within the tuning rules" in g["note"]
    capsys.readouterr()
    summary = run_summary("a")
    table = format_summary_table(summary)
    assert "per-joint gains mu1: [18.06, 12.08, 12.08, 12.08, 12.08, 60.52]" in table
    assert "adapted to the authority: stance_ankle (outside the tuning rules" in table
    assert "raised to its room: swing_ankle" in table
    assert "the gains of stance_ankle were adapted" in summary["verdict"]
    assert main([*argv, "--authority-raise-fraction", "none", "--out", str(tmp_path / "c")]) == 0
    g = gains("c")
    assert g["raised_joints"] == [] and g["mu1_per_joint"][5] == g["mu1_per_joint"][4]
    capsys.readouterr()
    assert main([*argv, "--no-authority-gains", "--authority-raise-fraction", "0.2",
                 "--out", str(tmp_path / "d")]) == 1  # fmt: skip
    err = capsys.readouterr().err.strip()
    assert err.startswith("twistwalk: error: --authority-raise-fraction needs the authority")
    assert len(err.splitlines()) == 1
    assert main([*argv, "--no-authority-gains", "--out", str(tmp_path / "b")]) == 0
    g = gains("b")
    assert "adapted_joints" not in g and "mu1_per_joint" not in g
    summary = run_summary("b")
    assert "per-joint gains" not in format_summary_table(summary)
    assert "adapted" not in summary["verdict"]


@pytest.mark.parametrize(
    ("argv", "barrier"),
    [
        ([], True),  # the featured default
        (["--no-dcm-barrier"], False),
        (["--dcm-barrier"], True),
        (["--no-contact-feasible"], False),  # the barrier is rows of the projection
    ],
)
def test_the_balance_barrier_follows_its_flag_and_the_projection(argv, barrier):
    from twistwalk.cli import _simulate_options, build_parser

    args = build_parser().parse_args(["simulate", *argv, "--dcm-band-m", "0.03"])
    options = _simulate_options(args)
    assert options.dcm_barrier is barrier
    assert options.dcm_band_m == 0.03 and options.dcm_rate_1_s == 30.0
    assert options.contact_feasible is ("--no-contact-feasible" not in argv)
