"""Wall time per walking step of RABBIT's two closed loops, compiled against the reference.

The scenario of ``twistwalk simulate --robot rabbit`` (the rules' gains, T^d = 0.4 s, the
point-foot projection, 0.01 rad initial error on the four joints, the paper's hip push,
h = 1 ms, dt = 0.25 ms), ``--steps`` steps, timed ``--repeats`` times in turn:

- hybrid engine, compiled (``HybridEngine(fast=True)`` with ``OutputController(fast=True)``:
  one compiled call per control period for the RK4 steps, one for the controller) against
  the Python reference in the same run (``fast=False`` for both: one CasADi call per RK4
  stage, the numpy outputs, pre-feedback, law and projection);
- MuJoCo engine (``run_mujoco``) with the compiled controller and with the reference one,
  and MuJoCo's own share: ``mj_step`` alone, replaying the torques the compiled run
  applied (the same number of ``mj_step`` calls from the same state, nothing else), so
  ``engine - mj_step`` is what the Python loop and the controller cost.

Printed: the best of each (ms per walking step, us per control sample), the ratios, the
controller alone (``control()`` over the hybrid walk's sampled states, compiled and
reference), the machine's load before and after. Both paths must walk alike (same
verdict and step count), else the exit code is 1.

Run: python benchmarks/bench_rabbit.py [--gait gait.npz] [--steps 3] [--repeats 3]
     [--no-mujoco]   (without --gait the default gait is designed first, about 40 s)
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

from twistwalk.hzd.control import OutputController
from twistwalk.hzd.design import HzdGait, design_gait
from twistwalk.hzd.model import RabbitModel
from twistwalk.hzd.scenario import RabbitScenario, build_closed_loop, scenario_push, start_state
from twistwalk.hzd.simulate import HybridEngine


def engines(gait: HzdGait):
    """The compiled engine and the reference one (same model, gains and settings)."""
    sc = RabbitScenario(poincare_steps=())
    model = RabbitModel()
    fast, *_ = build_closed_loop(gait, sc, model)
    ctl = fast.controller
    ref_ctl = OutputController(ctl.stance, ctl.constraints, ctl.settings, fast=False)
    ref = HybridEngine(model, fast.stance, ref_ctl, fast.settings, fast=False)
    return fast, ref, start_state(fast, gait, sc), scenario_push(sc)


def timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def bare_mj_steps(engine, x0, walk) -> float:
    """Seconds of ``mj_step`` alone, replaying the walk's held torques from its start."""
    import mujoco

    from twistwalk.hzd.mjcf import RabbitMujocoOptions, rabbit_mjcf

    xml = rabbit_mjcf(
        engine.model,
        engine.settings.dt_s,
        RabbitMujocoOptions(friction_coefficient=engine.settings.friction_mu),
    )
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    q_e, v_e, _ = engine.model.stance_to_floating(x0[:5], x0[5:])
    d.qpos[:], d.qvel[:] = q_e, v_e
    d.qpos[1] -= 1e-4
    mujoco.mj_forward(m, d)
    torques = [
        u if k % 2 == 0 else np.r_[u[2:], u[:2]]
        for k, s in enumerate(walk.steps)
        for u in s.torque_n_m
    ]
    t0 = time.perf_counter()
    for u in torques:
        d.ctrl[:] = u
        for _ in range(engine.substeps):
            mujoco.mj_step(m, d)
    return time.perf_counter() - t0


def controller_per_call_s(ctl, walk) -> float:
    """Seconds per :meth:`OutputController.control` call over the walk's sampled states."""
    xs = np.vstack([s.x for s in walk.steps])
    ctl.clear_correction()
    t0 = time.perf_counter()
    for x in xs:
        ctl.control(x[:5], x[5:])
    return (time.perf_counter() - t0) / len(xs)


def line(name: str, wall_s: float, walk) -> str:
    steps = max(walk.completed_steps, 1)
    samples = sum(len(s.t_s) for s in walk.steps)
    return (
        f"  {name:34s} {1e3 * wall_s / steps:8.1f} ms/step  {1e6 * wall_s / samples:7.1f} us/sample"
        f"  ({walk.completed_steps} steps{', FELL' if walk.fell else ''})"
    )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--gait", default=None, help="HzdGait .npz (default: design the default)")
    ap.add_argument("--steps", type=int, default=3)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--no-mujoco", action="store_true")
    args = ap.parse_args()
    gait = design_gait() if args.gait is None else HzdGait.load(args.gait)
    fast, ref, x0, push = engines(gait)
    print(f"load before: {os.getloadavg()[0]:.2f} (1 min) on {os.cpu_count()} cores")
    fast.run(x0, 1, push)  # compiles the functions (once per process)
    best = {}

    def keep(name, wall, walk):
        if name not in best or wall < best[name][0]:
            best[name] = (wall, walk)

    mj = None
    if not args.no_mujoco:
        try:
            from twistwalk.hzd.mujoco_engine import run_mujoco as mj
        except ImportError:
            print("MuJoCo is not installed (pip install mujoco): its rows are skipped")
    for _ in range(max(1, args.repeats)):  # in turn: the load moves all alike
        keep("hybrid, compiled", *timed(lambda: fast.run(x0, args.steps, push)))
        keep("hybrid, reference", *timed(lambda: ref.run(x0, args.steps, push)))
        if mj is not None:
            keep("mujoco, compiled controller", *timed(lambda: mj(fast, x0, args.steps, push)))
            keep("mujoco, reference controller", *timed(lambda: mj(ref, x0, args.steps, push)))
            walk = best["mujoco, compiled controller"][1]
            keep("mujoco, mj_step alone (replay)", bare_mj_steps(fast, x0, walk), walk)
    print(f"RABBIT, {args.steps} steps with the push, best of {args.repeats}:")
    for name, (wall, walk) in best.items():
        print(line(name, wall, walk))
    h, hr = best["hybrid, compiled"], best["hybrid, reference"]
    print(f"hybrid engine: compiled {hr[0] / h[0]:.1f}x faster than the reference per step")
    calls = [
        [controller_per_call_s(e.controller, h[1]) for e in (fast, ref)]
        for _ in range(max(1, args.repeats))
    ]
    c_fast, c_ref = np.min(calls, axis=0)
    print(
        f"controller alone (control(), the hybrid walk's {sum(len(s.t_s) for s in h[1].steps)} "
        f"states): compiled {1e6 * c_fast:.1f} us/call, reference {1e6 * c_ref:.1f} us/call "
        f"({c_ref / c_fast:.1f}x)"
    )
    agree = (h[1].completed_steps, h[1].fell) == (hr[1].completed_steps, hr[1].fell)
    if mj is not None:
        m, mr = best["mujoco, compiled controller"], best["mujoco, reference controller"]
        bare = best["mujoco, mj_step alone (replay)"][0]
        print(
            f"mujoco engine: compiled controller {mr[0] / m[0]:.1f}x faster per step; its "
            f"Python part (engine - mj_step) {1e3 * (m[0] - bare) / m[1].completed_steps:.1f} "
            f"ms/step against {1e3 * (mr[0] - bare) / mr[1].completed_steps:.1f} with the "
            f"reference ({(mr[0] - bare) / (m[0] - bare):.1f}x); mj_step "
            f"{1e3 * bare / m[1].completed_steps:.1f} ms/step"
        )
        agree &= (m[1].completed_steps, m[1].fell) == (mr[1].completed_steps, mr[1].fell)
    print(f"load after: {os.getloadavg()[0]:.2f}")
    print("compiled and reference walk alike: " + ("yes" if agree else "NO"))
    return 0 if agree else 1


if __name__ == "__main__":
    sys.exit(main())
