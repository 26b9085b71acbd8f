"""``twistwalk optimize`` imports what it needs: no numba, no scipy (issue 21, point 3).

The command solves the gait with CasADi/IPOPT and verifies it with Pinocchio
(:meth:`twistwalk.gaitopt.Reference.verify`, which stays): neither needs the
numba kernels of the simulator and the controller, so neither ``import
twistwalk`` nor the optimize path may load numba (about 0.5 s), nor the
closed-loop packages that import it (``twistwalk.pipeline``, ``twistwalk.control``,
``twistwalk.sim``), nor scipy (``scipy.optimize`` alone took 0.55 s; the initial
guess's inverse kinematics is CasADi's Newton rootfinder, scipy's least squares
only the fallback of an unreachable posture). Each check runs in a fresh
interpreter: this test process has imported them all already.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: What the optimize path must not load.
HEAVY = ("numba", "scipy", "twistwalk.pipeline", "twistwalk.control", "twistwalk.sim")


def _run(code: str, tmp_path: Path) -> dict:
    """Run ``code`` in a fresh interpreter of this checkout; return its last line's JSON."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.run(
        [sys.executable, "-c", code],
        env=env,
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


_LOADED = f"""
import json, sys
print(json.dumps({{m: m in sys.modules for m in {HEAVY!r} + ("pinocchio", "casadi")}}))
"""


def test_import_twistwalk_and_the_cli_load_no_numba(tmp_path):
    loaded = _run("import twistwalk, twistwalk.cli\n" + _LOADED, tmp_path)
    assert not any(loaded.values()), loaded


def test_the_optimize_path_loads_no_numba_nor_scipy(tmp_path):
    """Everything ``optimize`` imports, its verification (Pinocchio) and output included.

    The command's own module and flags, then what it runs: the options, the
    problem and its guess (built: its inverse kinematics runs), the bundled
    reference verified against the Pinocchio model, described and saved (no
    solve: the next test runs the whole command).
    """
    code = f"""
import sys
from twistwalk.cli import build_parser
from twistwalk.cli.optimize import _optimize_options
from twistwalk.output_paths import check_output_file
args = build_parser("optimize").parse_args(["optimize", "--out", "ref.npz", "--intervals", "10"])
options = _optimize_options(args)
check_output_file("ref.npz")
from twistwalk.gaitopt import GaitProblem, initial_guess, load_default_reference
from twistwalk.model import load_biped
biped = load_biped()
initial_guess(biped, options, "default")
ref = load_default_reference()
assert ref.verify(biped).passed()
ref.describe(biped)
ref.save("ref.npz")
assert "twistwalk.cli.simulate" not in sys.modules
{_LOADED}"""
    loaded = _run(code, tmp_path)
    assert loaded.pop("pinocchio") and loaded.pop("casadi"), "the path was not exercised"
    assert not any(loaded.values()), loaded


@pytest.mark.slow
def test_the_whole_optimize_command_loads_no_numba_nor_scipy(tmp_path):
    code = f"""
import sys
from twistwalk.cli import main
rc = main(["optimize", "--intervals", "10", "--out", "ref.npz", "--quiet"])
assert rc == 0, rc
{_LOADED}"""
    loaded = _run(code, tmp_path)
    assert (tmp_path / "ref.npz").exists()
    assert loaded.pop("pinocchio") and loaded.pop("casadi")
    assert not any(loaded.values()), loaded


def test_numba_import_registers_the_package_locator(tmp_path):
    """The cache locator and the shipped kernels wait for numba's import, then are set up."""
    code = """
import json, os, sys
import twistwalk
from twistwalk import _numba_cache as nc
before = "numba" in sys.modules
hooked = any(isinstance(f, nc._NumbaImportHook) for f in sys.meta_path)
from numba.core import caching, config
locators = [getattr(c, "_twistwalk", False) for c in caching.CacheImpl._locator_classes]
print(json.dumps({
    "numba_before": before, "hooked": hooked, "first_is_ours": locators[0],
    "ours": sum(locators),
    "hook_left": any(isinstance(f, nc._NumbaImportHook) for f in sys.meta_path),
    "loader_restored": "exec_module" not in vars(caching.__loader__),
    "cache_dir": config.CACHE_DIR, "cpu": config.CPU_NAME,
}))
"""
    got = _run(code, tmp_path)
    assert not got["numba_before"] and got["hooked"]
    assert got["first_is_ours"] and got["ours"] == 1
    assert not got["hook_left"] and got["loader_restored"]
    assert got["cache_dir"] == os.environ.get("NUMBA_CACHE_DIR", got["cache_dir"])
    if "NUMBA_CPU_NAME" not in os.environ:
        assert got["cpu"] == "generic"


def test_each_command_alone_parses_and_helps_as_in_the_full_parser():
    import argparse

    from twistwalk.cli import COMMANDS, build_parser

    def subparsers(parser):
        action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
        return action.choices

    full = subparsers(build_parser())
    assert tuple(full) == COMMANDS
    for name in COMMANDS:
        alone = subparsers(build_parser(name))
        assert tuple(alone) == COMMANDS
        assert alone[name].format_help() == full[name].format_help()
        assert alone[name].format_usage() == full[name].format_usage()


def test_the_pipeline_uses_the_one_output_check():
    """One definition: the pipeline re-exports ``twistwalk.output_paths``'s check."""
    from twistwalk import output_paths
    from twistwalk.pipeline import outputs

    assert outputs.check_output_file is output_paths.check_output_file
    assert outputs.OutputDirError is output_paths.OutputDirError
