"""``--robot NAME`` on every command: checked before any work, one line when refused."""

from __future__ import annotations

import json

import pytest

from twistwalk.cli import COMMANDS, ExitCode, main
from twistwalk.cli.robots import RUNNERS


def _one_line(capsys) -> str:
    captured = capsys.readouterr()
    assert captured.out == ""
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, lines
    return lines[0]


@pytest.mark.parametrize("command", ["optimize", "simulate", "view", "campaign", "atlas"])
def test_an_unknown_robot_is_one_line_before_any_work(command, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    argv = {"view": ["view", "run"], "campaign": ["campaign", "push-map"]}.get(command, [command])
    assert main([*argv, "--robot", "atlas"]) == ExitCode.FAILURE
    line = _one_line(capsys)
    assert line.startswith(f"twistwalk: error: {command} --robot: unknown robot 'atlas'")
    assert "biped7, rabbit" in line
    assert list(tmp_path.iterdir()) == []


def test_every_command_takes_the_flag(capsys):
    for command in COMMANDS:
        with pytest.raises(SystemExit):
            main([command, "--help"])
        assert "--robot NAME" in capsys.readouterr().out


def test_every_command_serves_rabbit():
    assert {c for c, r in RUNNERS if r == "rabbit"} == set(COMMANDS)


@pytest.mark.parametrize("command", ["campaign", "atlas"])
def test_a_command_without_a_rabbit_runner_says_so(command, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.delitem(RUNNERS, (command, "rabbit"))
    argv = {"campaign": ["campaign", "push-map"]}.get(command, [command])
    assert main([*argv, "--robot", "rabbit"]) == ExitCode.FAILURE
    line = _one_line(capsys)
    assert f"{command} --robot rabbit: not available for this robot yet" in line
    assert list(tmp_path.iterdir()) == []


def test_a_flag_rabbits_atlas_does_not_read_is_refused(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["atlas", "--robot", "rabbit", "--compare-cold", "1"]) == ExitCode.FAILURE
    assert "--compare-cold does not apply to this robot" in _one_line(capsys)
    assert list(tmp_path.iterdir()) == []


def test_a_flag_the_robot_does_not_read_is_refused(tmp_path, capsys):
    out = tmp_path / "g.npz"
    code = main(["optimize", "--robot", "rabbit", "--impact-mode", "released", "--out", str(out)])
    assert code == ExitCode.FAILURE
    line = _one_line(capsys)
    assert "--impact-mode does not apply to this robot" in line
    assert not out.exists()


def test_tune_rabbit_is_the_rules_without_biped7s_foot(capsys):
    argv = ["tune", "--robot", "rabbit", "--N", "26.3", "--r0", "0.05", "--settling-time", "0.4"]
    code = main([*argv, "--json"])
    result = json.loads(capsys.readouterr().out)
    assert result["authority"] is None and code == ExitCode.FELL_OR_NOT_CERTIFIED
    assert main([*argv, "--feasible"]) == ExitCode.FAILURE
    assert "--feasible does not apply to this robot" in _one_line(capsys)
