"""Speed of the featured walk's closed loop in the own engine, next to MuJoCo's Python loop.

The featured 8-step walk (``twistwalk simulate``'s default: the compiled walking
controller with the implicit law, the projection with the balance barrier, adapted
ankle gains, the 50 N push, h = 2e-4 s) through :func:`run_scenario` (in-process,
tuning reused, the simulation timed), in:

* the own engine's compiled closed loop (the whole run in one numba call,
  ``SimResult.metadata["loop"]``);
* the own engine's per-step Python path (``Simulator.compiled_loop = False``; the
  same result bit for bit);
* MuJoCo through the same scenario (``engine="mujoco"``: the MuJoCo engine's Python
  loop, recording and fall checks) and MuJoCo's bare Python loop (``mj_step`` and the
  same controller, nothing recorded: ``bench_walking_mujoco.bare_mujoco_steps_per_s``),
  the peer, at the same h.

Each repeat times all four in turn (a shared machine's load moves them alike); printed:
the best of each, the ratios of the bests and the median of the per-repeat ratios, and
the targets of issue 21 (>= 50k steps/s, >= 2x MuJoCo's Python loop), MET or NOT MET.
Then, for information, the other controllers (compiled loop). Speed: simulated steps
per wall second.

Run: python benchmarks/bench_pipeline.py [--repeats 3] (MuJoCo optional: pip install mujoco)
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import statistics
import time

from twistwalk.gaitopt import load_default_reference
from twistwalk.model import load_biped
from twistwalk.pipeline import ScenarioOptions, featured_options, run_scenario, tune_for_scenario
from twistwalk.sim import Simulator

TARGET_STEPS_S = 50_000
TARGET_RATIO_MUJOCO = 2.0


def own_steps_per_s(res) -> float:
    """Simulated steps per wall second of an own-engine run (every step, post-fall ones too)."""
    loop = res.sim.metadata["loop"]
    return (loop.get("kernel_steps", 0) + loop["python_steps"]) / res.wall_time_s


def _run(biped, ref, opts, tuning, compiled: bool = True):
    saved = Simulator.compiled_loop
    Simulator.compiled_loop = compiled
    try:
        return run_scenario(biped, ref, opts, tuning=tuning)
    finally:
        Simulator.compiled_loop = saved


def _mujoco(biped, ref, opts):
    """(engine loop steps/s, bare loop steps/s), or None without MuJoCo."""
    try:
        import mujoco  # noqa: F401
    except ImportError:
        return None
    from bench_walking_mujoco import bare_mujoco_steps_per_s

    mj_opts = dataclasses.replace(opts, engine="mujoco")
    res = run_scenario(biped, ref, mj_opts)
    engine = res.run_full.calls / res.wall_time_s
    bare = bare_mujoco_steps_per_s(biped, ref, mj_opts, min(int(res.sim.n_steps), 20000))
    return engine, bare


def _verdict(ok: bool) -> str:
    return "MET" if ok else "NOT MET"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    biped, ref = load_biped(), load_default_reference()
    featured = featured_options()
    tuning = tune_for_scenario(biped, ref, featured)
    run_scenario(biped, ref, featured_options(steps=1), tuning=tuning)  # warm numba
    _run(biped, ref, featured_options(steps=1), tuning, compiled=False)
    _mujoco(biped, ref, featured_options(steps=1))  # warm MuJoCo's path (None without it)
    print(f"load average before: {os.getloadavg()[0]:.2f} (2 cores; the figures move with it)")
    best = {"compiled": 0.0, "per-step": 0.0, "mujoco engine": 0.0, "mujoco bare": 0.0}
    ratios, last = [], None
    for _ in range(max(1, args.repeats)):
        last = _run(biped, ref, featured, tuning)
        fast = own_steps_per_s(last)
        slow = own_steps_per_s(_run(biped, ref, featured, tuning, compiled=False))
        mj = _mujoco(biped, ref, featured)
        best["compiled"] = max(best["compiled"], fast)
        best["per-step"] = max(best["per-step"], slow)
        if mj is not None:
            best["mujoco engine"] = max(best["mujoco engine"], mj[0])
            best["mujoco bare"] = max(best["mujoco bare"], mj[1])
            ratios.append(fast / mj[1])
    loop = last.sim.metadata["loop"]
    print(f"featured walk, {featured.steps} steps, h = {featured.dt_s:g} s, push "
          f"{featured.push_force_N} N; fell={last.sim.fell}; best of {args.repeats}")  # fmt: skip
    print(f"  own engine, compiled loop:        {best['compiled']:8.0f} steps/s "
          f"({loop['kernel_steps']} steps in {loop['chunks']} compiled call(s), "
          f"{loop['python_steps']} in Python)")  # fmt: skip
    print(f"  own engine, per-step Python path: {best['per-step']:8.0f} steps/s "
          f"(compiled loop {best['compiled'] / best['per-step']:.1f}x)")  # fmt: skip
    print(f"load average after: {os.getloadavg()[0]:.2f}")
    ok = best["compiled"] >= TARGET_STEPS_S
    print(f"target: compiled loop >= {TARGET_STEPS_S} steps/s: {best['compiled']:.0f} "
          f"({_verdict(ok)})")  # fmt: skip
    if not ratios:
        print("MuJoCo not installed: no peer figure; target >= 2x MuJoCo NOT MEASURED")
    else:
        print(f"  MuJoCo engine loop (run_scenario, engine='mujoco'): "
              f"{best['mujoco engine']:8.0f} steps/s")  # fmt: skip
        print(f"  MuJoCo bare Python loop, same controller, same h:   "
              f"{best['mujoco bare']:8.0f} steps/s (the peer)")  # fmt: skip
        ratio = best["compiled"] / best["mujoco bare"]
        print(
            f"target: compiled loop >= {TARGET_RATIO_MUJOCO:g}x MuJoCo's Python loop: "
            f"{ratio:.2f}x (per repeat median {statistics.median(ratios):.2f}x, "
            f"{min(ratios):.2f}-{max(ratios):.2f}x) ({_verdict(ratio >= TARGET_RATIO_MUJOCO)})"
        )
    for label, opts in (
        ("default (implicit + projection), h = 1e-3", ScenarioOptions(law="implicit",
                                                                      contact_feasible=True)),
        ("implicit, no projection, h = 1e-3", ScenarioOptions(law="implicit")),
        ("paper controller (boundary layer), h = 1e-3", ScenarioOptions()),
    ):  # fmt: skip
        _run(biped, ref, dataclasses.replace(opts, steps=1), tuning)
        t0 = time.perf_counter()
        sps = max(own_steps_per_s(_run(biped, ref, opts, tuning)) for _ in range(args.repeats))
        res = _run(biped, ref, opts, tuning)
        print(f"  {label:<44} {sps:8.0f} steps/s compiled loop (fell={res.sim.fell}; "
              f"{time.perf_counter() - t0:.1f} s)")  # fmt: skip


if __name__ == "__main__":
    main()
