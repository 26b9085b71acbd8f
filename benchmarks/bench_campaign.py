"""Throughput of ``twistwalk campaign push-map`` on 2 workers, against issue 21's 25 s target.

Runs the whole command in a subprocess (``python -m twistwalk.cli campaign SPEC
--out TMP --workers W --json``, figures drawn unless ``--no-figures``) and prints
its wall time measured from outside, the summary's own wall time (``run_campaign``:
checks, cluster, warm-up, runs, store; not the report) and runs per second, the
chunk size and the number of tasks.

* Default: a fixed subset of push-map (pushes -150, -50, 0, 50, 150 N x 7 onsets
  x 4 controllers: 140 runs). ``--all``: the whole preset (476 runs); the 25 s
  target is judged on ``--all`` only.
* The peer, in the same run: the bare ``run_scenario`` in-process, serial, over
  the first ``--peer-runs`` runs of the same set (tuning given, as the campaign
  does; the authority report computed by ``run_scenario``; one untimed warm-up
  run first): runs/s, and times ``--workers`` as the ideal parallel rate. Next to
  it the campaign's own row path (``runner.run_task``) over the same runs.
* ``--baseline-tree DIR``: the same command with ``PYTHONPATH=DIR`` (a checkout of
  another commit, e.g. ``git archive 8fd265c | tar -x -C DIR``), interleaved
  with this tree's, repeat by repeat, and its rows compared with this tree's
  (every column but the wall time): the share of this tree's changes.

Run: python benchmarks/bench_campaign.py [--all] [--workers 2] [--repeats 1]
     [--peer-runs 24] [--no-figures] [--baseline-tree DIR [--baseline-first]]
Noisy on a shared machine: the load average is printed before and after.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TARGET_S = 25.0
SUBSET_FORCES_N = [-150.0, -50.0, 0.0, 50.0, 150.0]


def _subset_toml(path: Path) -> Path:
    """Write the subset spec (push-map with five push forces) as TOML; return its path."""
    from twistwalk.campaign.spec import PRESETS

    pm = PRESETS["push-map"]
    lines = [
        'name = "push-map-subset"',
        f"steps = {pm['steps']}",
        "controllers = [" + ", ".join(f'"{c}"' for c in pm["controllers"]) + "]",
        "[grid]",
        f"push_fx_N = {SUBSET_FORCES_N}",
        f"push_phase = {pm['grid']['push_phase']}",
    ]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def _run_cli(tree: Path, spec: str, out: Path, workers: int, figures: bool) -> dict:
    """Run the campaign command of ``tree``; return its summary with the outside wall time."""
    env = dict(os.environ, PYTHONPATH=str(tree))
    cmd = [sys.executable, "-m", "twistwalk.cli", "campaign", spec, "--out", str(out),
           "--workers", str(workers), "--json", "--quiet"]  # fmt: skip
    if not figures:
        cmd.append("--no-figures")
    t0, r0 = time.perf_counter(), resource.getrusage(resource.RUSAGE_CHILDREN)
    done = subprocess.run(cmd, env=env, cwd=tree, capture_output=True, text=True, check=False)
    wall, r1 = time.perf_counter() - t0, resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({done.returncode}):\n{done.stderr[-2000:]}")
    summary = json.loads(done.stdout)
    summary["command_wall_s"] = wall
    # CPU time of the command and its worker processes (reaped): less load-sensitive than wall
    summary["cpu_s"] = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    return summary


def _rows(out: Path) -> list[dict]:
    """The stored rows without the fields that are not compared (wall time, worker, date)."""
    from twistwalk.campaign.store import ResultStore

    store = ResultStore(out)
    try:
        skip = ("wall_time_s", "worker", "finished_utc")
        return [{k: v for k, v in r.items() if k not in skip} for r in store.rows()]
    finally:
        store.close()


def _peer(spec_name: str, n: int) -> tuple[float, float, int]:
    """Serial in-process runs/s of the first ``n`` runs: bare run_scenario, and run_task."""
    from twistwalk.campaign import load_spec, runner
    from twistwalk.pipeline import run_scenario

    runs = load_spec(spec_name).runs()[:n]
    biped, reference = runner.worker_state()
    runner.run_task(runs[0])  # warm-up (imports, kernels, tunings): not timed
    t0 = time.perf_counter()
    for run in runs:
        options, tuning = runner.run_options(run, reference.step_time_s)
        run_scenario(biped, reference, options, tuning=tuning,
                     sim_biped=runner.sim_biped(*runner.model_scales(run)))  # fmt: skip
    bare = len(runs) / (time.perf_counter() - t0)
    t0 = time.perf_counter()
    for run in runs:
        runner.run_task(run)
    task = len(runs) / (time.perf_counter() - t0)
    return bare, task, len(runs)


def _line(label: str, s: dict) -> str:
    return (f"{label}: {s['new_rows']} runs, command {s['command_wall_s']:.1f} s wall "
            f"({s['cpu_s']:.0f} CPU-s, every process), "
            f"run_campaign {s['wall_time_s']:.1f} s = {s['runs_per_s']:.2f} runs/s "
            f"(chunk {s.get('chunk_size', 1)}, {s.get('tasks', s['new_rows'])} tasks, "
            f"{s['workers']} workers)")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--all", action="store_true", help="the whole push-map (476 runs)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=1, help="best of N (per tree)")
    ap.add_argument("--peer-runs", type=int, default=24)
    ap.add_argument("--no-figures", action="store_true")
    ap.add_argument("--baseline-tree", type=Path, default=None)
    ap.add_argument("--baseline-first", action="store_true", help="run the baseline first")
    args = ap.parse_args()
    print(f"load average before: {os.getloadavg()}")
    with tempfile.TemporaryDirectory(prefix="bench-campaign-") as tmp:
        spec = "push-map" if args.all else str(_subset_toml(Path(tmp) / "subset.toml"))
        trees = {"this tree": ROOT}
        if args.baseline_tree is not None:
            trees["baseline tree"] = args.baseline_tree.resolve()
            if args.baseline_first:
                trees = dict(reversed(list(trees.items())))
        best: dict[str, dict] = {}
        for rep in range(args.repeats):
            for label, tree in trees.items():
                out = Path(tmp) / f"{label.split()[0]}-{rep}"
                s = _run_cli(tree, spec, out, args.workers, not args.no_figures)
                print(_line(f"  [{rep + 1}/{args.repeats}] {label}", s), flush=True)
                s["rows"] = _rows(out)
                if label not in best or s["command_wall_s"] < best[label]["command_wall_s"]:
                    best[label] = s
        bare, task, n = _peer(spec, args.peer_runs)
    this = best["this tree"]
    print(_line("best, this tree", this))
    if "baseline tree" in best:
        base = best["baseline tree"]
        print(_line("best, baseline tree", base))
        print(f"this tree / baseline: {base['command_wall_s'] / this['command_wall_s']:.2f}x "
              f"faster (command wall), {base['cpu_s'] / this['cpu_s']:.2f}x less CPU; rows "
              f"identical: {this['rows'] == base['rows']}")  # fmt: skip
    print(f"peer, in-process serial, first {n} runs: bare run_scenario {bare:.2f} runs/s "
          f"(x {args.workers} workers = {bare * args.workers:.2f} runs/s ideal); the "
          f"campaign's run_task {task:.2f} runs/s")  # fmt: skip
    rate = this["runs_per_s"]
    print(f"campaign / ideal parallel bare rate: {rate / (bare * args.workers):.2f}")
    if args.all:
        met = this["command_wall_s"] <= TARGET_S
        where = "" if args.workers == 2 else f" (measured on {args.workers} workers)"
        verdict = "met" if met else "NOT met"
        print(f"target: push-map <= {TARGET_S:.0f} s on 2 workers: "
              f"{this['command_wall_s']:.1f} s -> {verdict}{where}")  # fmt: skip
    else:
        print(f"target: push-map <= {TARGET_S:.0f} s: not judged on the subset (use --all)")
    print(f"load average after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
