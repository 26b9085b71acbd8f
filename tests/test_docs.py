"""The documentation site builds offline with warnings as errors, and documents the API."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_sphinx_builds_with_warnings_as_errors(tmp_path):
    try:
        import myst_nb  # noqa: F401
        import numpydoc  # noqa: F401
        import pydata_sphinx_theme  # noqa: F401
        import sphinx  # noqa: F401
    except ImportError as exc:
        if os.environ.get("CI") == "true":
            raise
        pytest.skip(f"the docs extra is not installed ({exc}): pip install '.[docs]'")
    src = tmp_path / "docs"
    shutil.copytree(ROOT / "docs", src, ignore=shutil.ignore_patterns(
        "_build", "api", "jupyter_execute", "notebooks"))  # fmt: skip
    (tmp_path / "notebooks").mkdir()
    for nb in (ROOT / "notebooks").glob("*.ipynb"):
        shutil.copy(nb, tmp_path / "notebooks" / nb.name)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = tmp_path / "html"
    proc = subprocess.run(
        [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html", str(src),
         str(out)], capture_output=True, text=True, env=env, timeout=900,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-4000:]
    api = out / "api"
    for name in ("twistwalk.sim.stepper.Simulator", "twistwalk.pipeline.scenario.run_scenario",
                 "twistwalk.sim.mujoco_engine.MujocoSimulator",
                 "twistwalk.pipeline.scenario.build_controller"):  # fmt: skip
        assert (api / f"{name}.html").is_file(), name
    assert (out / "notebooks" / "04_walking_and_push.html").is_file()
    assert (out / "cli.html").is_file() and (out / "engines.html").is_file()
