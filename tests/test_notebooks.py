"""The notebooks of notebooks/ execute without error in short mode (issue 8).

Each notebook is executed with nbclient in a fresh ``python3`` kernel that runs
the interpreter of this test session (a kernelspec written to a temporary
JUPYTER_PATH, so that no other installed kernel is picked up), with
``TWISTWALK_SHORT=1`` (the notebooks' short mode) and a temporary working
directory. The committed notebooks must carry no outputs.

Timing of the short mode (issue 8 asked for the first five within 5 minutes; the sixth,
RABBIT's, adds about a minute):
``python benchmarks/bench_notebooks.py``.
"""

import json
import sys
import time
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")
pytest.importorskip("ipykernel")

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOK_DIR = ROOT / "notebooks"
EXPECTED = (
    "01_model_and_dynamics.ipynb",
    "02_gait_optimisation.ipynb",
    "03_tuning_and_certificate.ipynb",
    "04_walking_and_push.ipynb",
    "05_meshcat.ipynb",
    "06_rabbit.ipynb",
)
#: Per-cell timeout (s); the whole short run takes well under a minute per notebook.
CELL_TIMEOUT_S = 300


@pytest.fixture(scope="session")
def kernel_env(tmp_path_factory):
    """JUPYTER_PATH with a python3 kernelspec for this interpreter."""
    base = tmp_path_factory.mktemp("jupyter")
    spec = base / "kernels" / "python3"
    spec.mkdir(parents=True)
    (spec / "kernel.json").write_text(
        json.dumps(
            {
                "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
                "display_name": "Python 3 (twistwalk tests)",
                "language": "python",
            }
        )
    )
    return {"JUPYTER_PATH": str(base)}


def test_the_six_notebooks_are_there():
    assert tuple(sorted(p.name for p in NOTEBOOK_DIR.glob("*.ipynb"))) == EXPECTED


@pytest.mark.parametrize("name", EXPECTED)
def test_notebook_is_committed_without_outputs(name):
    nb = nbformat.read(NOTEBOOK_DIR / name, as_version=4)
    nbformat.validate(nb)
    for i, cell in enumerate(nb.cells):
        if cell.cell_type == "code":
            assert cell.outputs == [], f"{name}: cell {i} has outputs"
            assert cell.execution_count is None, f"{name}: cell {i} has an execution count"
    assert nb.metadata["kernelspec"]["name"] == "python3"


@pytest.mark.slow
@pytest.mark.parametrize("name", EXPECTED)
def test_notebook_executes_in_short_mode(name, kernel_env, tmp_path, monkeypatch):
    for key, value in kernel_env.items():
        monkeypatch.setenv(key, value)
    monkeypatch.setenv("TWISTWALK_SHORT", "1")
    nb = nbformat.read(NOTEBOOK_DIR / name, as_version=4)
    client = nbclient.NotebookClient(
        nb,
        kernel_name="python3",
        timeout=CELL_TIMEOUT_S,
        resources={"metadata": {"path": str(tmp_path)}},
    )
    t0 = time.perf_counter()
    client.execute()  # raises CellExecutionError with the cell and its traceback on failure
    seconds = time.perf_counter() - t0
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    assert any(o.get("name") == "stdout" and "short mode" in o.get("text", "") for o in outputs), (
        "the notebook did not see TWISTWALK_SHORT=1"
    )
    print(f"{name}: {seconds:.1f} s")
