"""RABBIT's walk in both engines over a grid the landing update was not chosen on.

Each cell: a gait (one ``.npz`` per collocation grid, from ``twistwalk optimize --robot
rabbit --intervals N``), the hip push's forward force, MuJoCo's contact time constant and
the initial output error. Per cell it walks the hybrid engine (the rigid reference; the
contact time constant does not apply to it) and MuJoCo twice: without the update of the
virtual constraints at the landings (the landing's output error goes to the twisting
law, as before issue #22) and with it (the default). It
prints the steps walked, the fall reason, the worst settling time of the designed-surface
error and the last step's duration (the orbit's period; the design's is 0.80 s).

Usage (about 30 s per MuJoCo run of 6 steps on the shared machine)::

    python benchmarks/rabbit_mujoco_margin.py --gait 20=g20.npz --gait 30=g30.npz \\
        --gait 40=g40.npz --steps 6 --jobs 2
"""

from __future__ import annotations

import argparse
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from twistwalk.errors import ParameterError

#: The grid (the update's blend and thresholds were set on the 30-interval gait at 50 N,
#: 5 ms, 0.01 rad only).
FORCES_N = (40.0, 50.0, 60.0)
TIMECONSTS_S = (0.004, 0.005, 0.008)
ERRORS_RAD = (0.0, 0.01, 0.02)


def _cells(labels):
    """A cross of one factor at a time around (50 N, 5 ms, 0.01 rad), per gait."""
    out = []
    for g in labels:
        for f in FORCES_N:
            out.append((g, f, 0.005, 0.01))
        for tc in TIMECONSTS_S:
            if tc != 0.005:
                out.append((g, 50.0, tc, 0.01))
        for e in ERRORS_RAD:
            if e != 0.01:
                out.append((g, 50.0, 0.005, e))
    return out


def _setup(path, force, err):
    from twistwalk.hzd.design import HzdGait
    from twistwalk.hzd.model import RabbitModel
    from twistwalk.hzd.poincare import section_state
    from twistwalk.hzd.scenario import RabbitScenario, build_closed_loop, orbit_post_impact_state
    from twistwalk.hzd.simulate import HipPush

    gait = HzdGait.load(path)
    sc = RabbitScenario(poincare_steps=(), initial_error_rad=err, push_force_n=(force, 2.5))
    eng, *_ = build_closed_loop(gait, sc, RabbitModel())
    xo = orbit_post_impact_state(gait)
    x0 = section_state(eng, np.concatenate([xo[1:5] + err, xo[5:]]), float(xo[0]))
    return eng, x0, HipPush((force, 2.5), sc.push_start_s, sc.push_duration_s)


def _measure(walk) -> dict:
    from twistwalk.hzd.metrics import walk_settling

    times = [t for s in walk_settling(walk, 0.4) for t in s.settling_time_s]
    return {
        "steps": walk.completed_steps,
        "reason": walk.fall_reason,
        "worst_s": float(np.max(times)) if times else float("nan"),
        "last_step_s": float(walk.steps[-1].duration_s),
    }


def run_cell(job) -> dict:
    """One engine on one cell: ``job = (engine, path, force, tc, err, steps, locate)``."""
    engine, path, force, tc, err, steps, locate = job
    eng, x0, push = _setup(path, force, err)
    if engine == "hybrid":
        return _measure(eng.run(x0, steps, push))
    from twistwalk.hzd.mjcf import RabbitMujocoOptions
    from twistwalk.hzd.mujoco_engine import LANDING_BLEND_PHASE, run_mujoco

    blend = LANDING_BLEND_PHASE if engine == "mujoco-update" else None
    opts = RabbitMujocoOptions(timeconst_s=tc)
    walk = run_mujoco(
        eng, x0, steps, push, opts, landing_blend_phase=blend, locate_touchdown=locate
    )
    return _measure(walk)


def _fmt(r: dict | None, steps: int) -> str:
    if r is None:
        return "-"
    if r["steps"] >= steps and not r["reason"]:
        return f"{r['steps']}/{steps} T={r['worst_s']:.2f} P={r['last_step_s']:.2f}"
    return f"{r['steps']}/{steps} FELL"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--gait", action="append", required=True, help="LABEL=PATH.npz")
    ap.add_argument("--steps", type=int, default=6)
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument(
        "--touchdown",
        choices=("located", "sample"),
        default="located",
        help="MuJoCo's touchdown: located inside the step, the control clock restarted "
        "there (the default), or the first control sample with load on the swing foot",
    )
    ap.add_argument(
        "--runs",
        default="hybrid,mujoco-raw,mujoco-update",
        help="comma-separated columns to run: hybrid, mujoco-raw (no landing update), "
        "mujoco-update (the default engine); the others print as '-'",
    )
    args = ap.parse_args(argv)
    locate = args.touchdown == "located"
    runs = [r.strip() for r in args.runs.split(",") if r.strip()]
    unknown = set(runs) - {"hybrid", "mujoco-raw", "mujoco-update"}
    if unknown or not runs:
        raise ParameterError(f"--runs {args.runs!r}: use hybrid, mujoco-raw, mujoco-update")
    gaits = {}
    for g in args.gait:
        if "=" not in g:
            raise ParameterError(f"--gait {g!r}: give LABEL=PATH.npz")
        k, v = g.split("=", 1)
        gaits[k] = v
    cells = _cells(list(gaits))
    hyb_keys = sorted({(g, f, e) for g, f, _, e in cells})
    jobs = []
    if "hybrid" in runs:
        jobs += [("hybrid", gaits[g], f, 0.005, e, args.steps, locate) for g, f, e in hyb_keys]
    for mode in ("mujoco-raw", "mujoco-update"):
        if mode in runs:
            jobs += [(mode, gaits[g], f, tc, e, args.steps, locate) for g, f, tc, e in cells]
    with ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        res = list(pool.map(run_cell, jobs))
    keys = [(j[0], j[1], j[2], j[3] if j[0] != "hybrid" else None, j[4]) for j in jobs]
    out = dict(zip(keys, res, strict=True))
    print(f"{'gait':>5} {'F_x/N':>6} {'tc/ms':>6} {'err':>5} | {'hybrid':<22} | "
          f"{'MuJoCo, no update':<22} | {'MuJoCo, landing update':<22}")  # fmt: skip
    count = dict.fromkeys(("hybrid", "mujoco-raw", "mujoco-update"), 0)
    for g, f, tc, e in cells:
        row = [out.get(("hybrid", gaits[g], f, None, e))]
        row += [out.get((m, gaits[g], f, tc, e)) for m in ("mujoco-raw", "mujoco-update")]
        for m, r in zip(count, row, strict=True):
            count[m] += int(r is not None and r["steps"] >= args.steps and not r["reason"])
        cols = " | ".join(f"{_fmt(r, args.steps):<22}" for r in row)
        print(f"{g:>5} {f:6.0f} {tc * 1e3:6.1f} {e:5.2f} | {cols}")
    n = len(cells)
    names = {"hybrid": "hybrid", "mujoco-raw": "MuJoCo without update", "mujoco-update":
             "MuJoCo with update"}  # fmt: skip
    walked = ", ".join(f"{names[m]} {count[m]}/{n}" for m in count if m in runs)
    print(f"walked {args.steps}/{args.steps}: {walked}")
    print("T = worst settling of the designed-surface error (s), P = last step's duration (s)")
    print(f"MuJoCo's touchdown: {args.touchdown}")
    for (m, p, f, tc, e), r in out.items():
        if r["reason"]:
            print(f"  {m} {p} F={f} tc={tc} err={e}: {r['reason']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
