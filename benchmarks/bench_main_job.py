"""The main job, ``twistwalk simulate --out DIR`` (two runs, all figures), against its 6 s target.

Each repeat is a new process (``python -m twistwalk.cli simulate --out <new dir>``, the
featured defaults: the 8-step walk with and without the contact-feasible projection,
14 figures) on a warm cache (one untimed run first, so that the kernels are on disk).
Printed, best of ``--repeats``:

* the whole process's wall time, next to the target (issue 21: <= 6 s);
* the peer of the same repeat: the two simulations alone (``wall_time_s`` of both runs'
  ``summary.json``: ``Simulator.run`` only) and what is left for the rest (imports,
  tuning, authority, records, run.npz, figures);
* the same command with ``--no-figures`` (``--no-figures-too``): what the figures add;
* with ``--against TREE``: the same command from another source tree (``PYTHONPATH=TREE``,
  e.g. a ``git worktree`` of the previous main), alternated with this one repeat by
  repeat, so that both meet the same load.

The load average is printed with it: on a shared machine the times are upper bounds.

Run: python benchmarks/bench_main_job.py [--repeats 3] [--no-figures-too] [--against TREE]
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


def _main_job(out: Path, *extra: str, tree: Path | None = None) -> tuple[float, float]:
    """Run the main job once (from ``tree``'s sources if given): (process wall s, sims' s)."""
    cmd = [sys.executable, "-m", "twistwalk.cli", "simulate", "--out", str(out), *extra]
    env = None if tree is None else {**os.environ, "PYTHONPATH": str(tree)}
    t0 = time.perf_counter()
    done = subprocess.run(cmd, capture_output=True, text=True, check=False, env=env,
                          cwd=None if tree is None else tree)  # fmt: skip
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


def _against(repeats: int, tmp: Path, tree: Path) -> None:
    """Alternate this tree's main job with ``tree``'s, repeat by repeat; print both."""
    _main_job(tmp / "against-warm", tree=tree)
    ours, theirs = [], []
    for k in range(repeats):
        ours.append(_main_job(tmp / f"ours{k}")[0])
        theirs.append(_main_job(tmp / f"theirs{k}", tree=tree)[0])
    for name, walls in (("this tree", ours), (str(tree), theirs)):
        print(
            f"  alternated, {name}: best {min(walls):.2f} s (every repeat: "
            + ", ".join(f"{w:.2f}" for w in walls)
            + ")"
        )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--no-figures-too", action="store_true")
    parser.add_argument("--against", type=Path, default=None, metavar="TREE",
                        help="also run another source tree's main job, alternated")  # fmt: skip
    args = parser.parse_args()
    if args.against is not None and not (args.against / "twistwalk" / "__init__.py").is_file():
        raise SystemExit(
            f"--against {args.against}: not a twistwalk source tree (no twistwalk/__init__.py)"
        )
    with tempfile.TemporaryDirectory(prefix="tw-mainjob-") as tmp_dir:
        tmp = Path(tmp_dir)
        _main_job(tmp / "warm")  # the kernels on disk, the files in the page cache
        load = os.getloadavg()
        wall, sims, walls = _best(args.repeats, tmp, "run")
        plain = _best(args.repeats, tmp, "plain", "--no-figures") if args.no_figures_too else None
        if args.against is not None:
            _against(args.repeats, tmp, args.against.resolve())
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
