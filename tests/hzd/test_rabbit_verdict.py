"""The verdict line of ``simulate --robot rabbit`` names what failed (the exit code does not)."""

from types import SimpleNamespace

from twistwalk.cli.rabbit import _verdict_line


def _run(**verdict):
    flags = {"walked": True, "settled_every_step": True, "poincare_all_inside_unit_circle": True}
    return SimpleNamespace(summary={"verdict": {**flags, **verdict}})


def test_the_verdict_line_is_ok_only_when_everything_holds():
    assert _verdict_line(_run()).startswith("verdict: ok (walked every step;")
    line = _verdict_line(_run(poincare_all_inside_unit_circle=False))
    assert line == "verdict: NOT ok (not: Poincaré eigenvalues all inside the unit circle)"
    line = _verdict_line(_run(walked=False, settled_every_step=False))
    assert "NOT ok" in line and "walked every step" in line and "settled within T^d" in line
