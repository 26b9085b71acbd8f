"""Every bad input of issue 13 answered in one line, to the letter, with its exit code.

None of these runs a simulation: each is refused before any work (and before any
output line), so each test also checks that nothing was written.
"""

import json

import numpy as np
import pytest

from twistwalk.cli import EPILOG, ExitCode, main


def _one_line(capsys):
    captured = capsys.readouterr()
    assert captured.out == ""
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, lines
    return lines[0]


def test_exit_codes_have_one_meaning_each_and_are_in_every_help(capsys):
    assert [int(c) for c in ExitCode] == [0, 1, 2, 3]
    assert EPILOG == (
        "exit codes: 0 ok; 1 bad input or failure (one line 'twistwalk: error: ...' on stderr); "
        "2 usage error (unknown option, missing argument); 3 simulate: the robot fell; tune: the "
        "gains are not certified (the certificate's verdict is not PASS)"
    )
    for argv in ([], ["simulate"], ["tune"], ["optimize"], ["view"]):
        with pytest.raises(SystemExit):
            main([*argv, "--help"])
        assert "3 simulate: the robot fell" in " ".join(capsys.readouterr().out.split())
    with pytest.raises(SystemExit) as exc:
        main(["simulate", "--no-such-flag"])
    assert exc.value.code == ExitCode.USAGE == 2


def test_out_is_a_file(tmp_path, capsys):
    f = tmp_path / "afile"
    f.write_text("x")
    assert main(["simulate", "--out", str(f)]) == 1
    assert _one_line(capsys) == (
        f"twistwalk: error: --out {str(f)!r} is a file, not a directory; give a directory"
    )
    assert main(["simulate", "--out", str(f / "sub")]) == 1
    assert _one_line(capsys) == (
        f"twistwalk: error: --out {str(f / 'sub')!r} cannot be created: {str(f)!r} is a file; "
        "give another directory"
    )


def test_out_not_writable(tmp_path, capsys, monkeypatch):
    import tempfile

    def refuse(*args, **kwargs):
        raise OSError(30, "Read-only file system")

    monkeypatch.setattr(tempfile, "TemporaryFile", refuse)  # a read-only mount
    out = tmp_path / "ro" / "run"
    assert main(["simulate", "--out", str(out)]) == 1
    assert _one_line(capsys) == (
        f"twistwalk: error: --out {str(out)!r} is not writable (its parent {str(tmp_path)!r} is "
        "not writable); choose a writable directory with --out"
    )
    ref = tmp_path / "ref.npz"
    assert main(["optimize", "--out", str(ref)]) == 1
    assert _one_line(capsys) == (
        f"twistwalk: error: --out {str(ref)!r} cannot be written: {str(tmp_path)!r} is not "
        "writable; choose a writable directory with --out"
    )
    assert not out.exists() and not ref.exists()


def test_earlier_run_refused_without_overwrite(tmp_path, capsys):
    (tmp_path / "summary.json").write_text(json.dumps({"files": ["summary.json"]}))
    assert main(["simulate", "--out", str(tmp_path)]) == 1
    assert _one_line(capsys) == (
        f"twistwalk: error: --out {str(tmp_path)!r} holds an earlier run (summary.json); pass "
        "--overwrite to replace its files, or choose another --out"
    )


def test_memory_estimate_refuses_huge_runs(tmp_path, capsys):
    out = tmp_path / "big"
    assert main(["simulate", "--steps", "100000", "--dt", "1e-3", "--out", str(out)]) == 1
    assert _one_line(capsys) == (
        "twistwalk: error: --steps 100000 with --dt 0.001 needs about 318.0 GB of memory "
        "(53000530 samples x 2 run(s) x 3000 bytes), above --max-memory-gb 2; lower --steps, or "
        "raise --max-memory-gb"
    )
    assert not out.exists()


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--zmp-margin-m", "-0.5"], "--zmp-margin-m '-0.5' must be a finite number >= 0"),
        (["--settling-time", "0"], "--settling-time '0' must be a finite number > 0"),
        (["--dt", "0"], "--dt '0' must be a finite number > 0"),
        (["--max-memory-gb", "0"], "--max-memory-gb '0' must be a number > 0"),
        (["--dcm-band-m", "-1"], "--dcm-band-m '-1' must be a finite number > 0"),
        (["--dcm-rate", "x"], "--dcm-rate 'x' is not a number"),
        (
            ["--dcm-barrier", "--no-contact-feasible"],
            "--dcm-barrier needs the contact-feasible projection (its rows are added to it); "
            "leave out --no-contact-feasible, or --dcm-barrier",
        ),
    ],
)
def test_simulate_options_checked_before_anything_is_printed(tmp_path, capsys, argv, message):
    out = tmp_path / "never"
    assert main(["simulate", *argv, "--out", str(out)]) == 1
    assert _one_line(capsys) == f"twistwalk: error: {message}"
    assert not out.exists()


def test_tune_names_its_flags(capsys):
    assert main(["tune", "--N", "9.243", "--r0", "0.1", "--settling-time", "0"]) == 1
    assert _one_line(capsys) == "twistwalk: error: --settling-time '0' must be a number > 0"
    assert main(["tune", "--N", "9.243", "--r0", "0", "--settling-time", "0.5"]) == 1
    assert _one_line(capsys) == "twistwalk: error: --r0 '0' must be a number > 0"


_HINT = (
    "; give a file written by 'twistwalk optimize --out FILE', or leave --reference out for the "
    "bundled one"
)


def _bad_references(tmp_path):
    rand = tmp_path / "random.npz"
    rand.write_bytes(np.random.default_rng(0).bytes(2000))
    folder = tmp_path / "folder.npz"
    folder.mkdir()
    run = tmp_path / "run.npz"
    np.savez(run, time_s=np.zeros(3), q9=np.zeros((3, 9)), e1=np.zeros((3, 6)))
    return [
        (rand, "is not a .npz archive of arrays (it cannot be read as one); a reference is "
         "written by 'twistwalk optimize'"),
        (folder, "is a directory, not a file"),
        (run, "is a run recording (run.npz of 'twistwalk simulate'), not a reference; a "
         "reference is written by 'twistwalk optimize'"),
        (tmp_path / "missing.npz", "does not exist"),
    ]  # fmt: skip


@pytest.mark.parametrize("command", ["simulate", "tune"])
def test_bad_reference_files(tmp_path, capsys, command):
    for path, what in _bad_references(tmp_path):
        argv = (
            ["simulate", "--out", str(tmp_path / "o")]
            if command == "simulate"
            else ["tune", "--N", "9.243", "--r0", "0.1", "--settling-time", "0.5"]
        )
        assert main([*argv, "--reference", str(path)]) == 1
        line = _one_line(capsys)
        assert line == f"twistwalk: error: --reference: reference file {str(path)!r} {what}{_HINT}"
        assert "unsafely" not in line and "pickle" not in line
    assert not (tmp_path / "o").exists()


def test_optimize_iteration_limit_is_not_called_infeasible(tmp_path, capsys):
    out = tmp_path / "ref.npz"
    assert main(["optimize", "--max-iter", "3", "--quiet", "--out", str(out)]) == 1
    assert _one_line(capsys) == (
        "twistwalk: error: IPOPT stopped at the iteration limit (--max-iter, default 300) with "
        "status Maximum_Iterations_Exceeded before converging (this says nothing about whether "
        f"a gait exists); {str(out)!r} not written; raise --max-iter"
    )
    assert not out.exists()


def test_given_gains_that_break_the_rules_are_warned_about_in_one_line():
    from twistwalk.cli import _rules_warning

    rules = {"satisfies_rules": False, "violations": ["mu1=1 <= N=9.24", "mu2=1 <= mu1+N=10.2"]}
    tuning = {"source": "given", "mu1": 1.0, "mu2": 1.0, "rules": rules}
    assert _rules_warning(tuning) == (
        "twistwalk: warning: --gains 1,1 break the tuning rules (3)-(4): mu1=1 <= N=9.24; "
        "mu2=1 <= mu1+N=10.2; the settling time T^d is not promised"
    )
    assert _rules_warning({**tuning, "source": "rules"}) is None
    assert _rules_warning({**tuning, "rules": {**rules, "satisfies_rules": True}}) is None


def test_tune_certified_labels_its_gains_certified_and_exits_0(capsys):
    argv = ["tune", "--N", "9.243", "--r0", "0.1", "--settling-time", "0.5", "--certified"]
    assert main([*argv, "--samples", "200"]) == 0
    out = capsys.readouterr().out
    assert "(given" not in out and "  mu1 = 24.1898 (certified; bound 11.9574)" in out
    # the rules' gains do not meet T^d: not certified, exit code 3
    assert main([*argv[:-1], "--samples", "200"]) == 3
