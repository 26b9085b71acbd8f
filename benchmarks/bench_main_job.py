"""The main job, ``twistwalk simulate --out DIR`` (two runs, all figures), against its 6 s target.

Each repeat is a new process (``python -m twistwalk.cli simulate --out <new dir>``, the
featured defaults: the 8-step walk with and without the contact-feasible projection,
14 figures) on a warm cache (one untimed run first, so that the kernels are on disk).
Printed, best of ``--repeats``:

* the whole process's wall time, next to the target (issue 21: <= 6 s);
* the peer of the same repeat: the two simulations alone (``wall_time_s`` of both runs'
  ``summary.json``: ``Simulator.run`` only) and what is left for the rest (imports,
  tuning, authority, records, run.npz, figures);
* the same command with ``--no-figures`` (``--no-figures-too``): what the figures add.

The load average is printed with it: on a shared machine the times are upper bounds.

Run: python benchmarks/bench_main_job.py [--repeats 3] [--no-figures-too]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

TARGET_S = 6.0


def _main_job(out: Path, *extra: str) -> tuple[float, float]:
    """Run the main job once: (process wall s, the two simulations' wall s)."""
    cmd = [sys.executable, "-m", "twistwalk.cli", "simulate", "--out", str(out), *extra]
    t0 = time.perf_counter()
    done = subprocess.run(cmd, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - t0
    if done.returncode not in (0, 3):  # 3: the unprojected run falls, by design
        raise SystemExit(f"simulate failed ({done.returncode}):\n{done.stderr[-2000:]}")
    top = json.loads((out / "summary.json").read_text())
    sims = sum(
        json.loads((out / run / "summary.json").read_text())["wall_time_s"]
        for run in top["runs_order"]
    )
    return wall, sims


def _best(repeats: int, tmp: Path, tag: str, *extra: str) -> tuple[float, float, list[float]]:
    """Best of ``repeats``: (wall, its simulations, every wall)."""
    runs = [_main_job(tmp / f"{tag}{k}", *extra) for k in range(repeats)]
    wall, sims = min(runs)
    return wall, sims, [w for w, _ in runs]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--no-figures-too", action="store_true")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="tw-mainjob-") as tmp_dir:
        tmp = Path(tmp_dir)
        _main_job(tmp / "warm")  # the kernels on disk, the files in the page cache
        load = os.getloadavg()
        wall, sims, walls = _best(args.repeats, tmp, "run")
        plain = _best(args.repeats, tmp, "plain", "--no-figures") if args.no_figures_too else None
    print(f"twistwalk simulate --out DIR (2 runs, 14 figures), best of {args.repeats}; "
          f"load average {load[0]:.2f} (2 cores shared: times are upper bounds)")  # fmt: skip
    print(
        f"  whole process        {wall:6.2f} s   (target <= {TARGET_S:g} s; every repeat: "
        + ", ".join(f"{w:.2f}" for w in walls)
        + ")"
    )
    print(f"  peer, same repeat:   {sims:6.2f} s   the two simulations alone (Simulator.run)")
    print(f"  the rest             {wall - sims:6.2f} s   imports, tuning, authority, records, "
          "run.npz, figures")  # fmt: skip
    if plain is not None:
        print(f"  with --no-figures    {plain[0]:6.2f} s   (its simulations {plain[1]:.2f} s): "
              f"the figures add {wall - plain[0]:.2f} s")  # fmt: skip
    verdict = "met" if wall <= TARGET_S else "NOT met"
    print(f"target <= {TARGET_S:g} s: {verdict} ({wall:.2f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
