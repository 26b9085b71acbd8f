"""Execution time of the notebooks (issue 8: the first five within 5 minutes in short mode).

Runs every ``notebooks/*.ipynb`` with nbclient in a ``python3`` kernel of this
interpreter, in short mode (``TWISTWALK_SHORT=1``) unless ``--full``, and prints
the wall time of each and the total against the 300 s budget. ``--save DIR``
writes the executed notebooks (with their outputs) there, to read them.

    python benchmarks/bench_notebooks.py [--full] [--save DIR] [NAME ...]
"""

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import nbclient
import nbformat

ROOT = Path(__file__).resolve().parents[1]
BUDGET_S = 300.0


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("names", nargs="*", help="notebook file names (default: all)")
    parser.add_argument("--full", action="store_true", help="full mode (TWISTWALK_SHORT unset)")
    parser.add_argument("--save", default=None, metavar="DIR", help="write executed notebooks")
    args = parser.parse_args()
    paths = sorted((ROOT / "notebooks").glob("*.ipynb"))
    if args.names:
        paths = [p for p in paths if p.name in args.names]
    with tempfile.TemporaryDirectory() as tmp:
        spec = Path(tmp) / "kernels" / "python3"
        spec.mkdir(parents=True)
        argv = [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"]
        (spec / "kernel.json").write_text(
            json.dumps({"argv": argv, "language": "python", "display_name": "Python 3"})
        )
        os.environ["JUPYTER_PATH"] = tmp
        if args.full:
            os.environ.pop("TWISTWALK_SHORT", None)
        else:
            os.environ["TWISTWALK_SHORT"] = "1"
        total = 0.0
        for path in paths:
            nb = nbformat.read(path, as_version=4)
            client = nbclient.NotebookClient(
                nb, kernel_name="python3", timeout=3600, resources={"metadata": {"path": tmp}}
            )
            t0 = time.perf_counter()
            client.execute()
            seconds = time.perf_counter() - t0
            total += seconds
            print(f"{path.name:36s} {seconds:7.1f} s", flush=True)
            if args.save:
                out = Path(args.save)
                out.mkdir(parents=True, exist_ok=True)
                nbformat.write(nb, out / path.name)
    mode = "full" if args.full else "short"
    print(
        f"{'total (' + mode + ' mode)':36s} {total:7.1f} s"
        + ("" if args.full else f"  (budget {BUDGET_S:.0f} s)")
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
