"""The featured walk in both engines: does it walk, how, and how fast.

The same scenario (the featured controller, the bundled gait, the paper's 50 N hip
push, 8 steps) is run by :func:`twistwalk.pipeline.run_scenario` in the own engine
and in MuJoCo (``engine="mujoco"``, default soft contacts): the same controller
object (:func:`twistwalk.pipeline.scenario.build_controller`), the same fall checks
(hip height, torso pitch, a touching foot's pitch, the stance foot tipped), the same
report. Printed per engine: walked or fell (when and why), the landings, the step
lengths and the speed, the longest tolerance settling, the chattering (torque total
variation of the stance ankle), and the wall time of the simulation.

Speed peer, in the same run: MuJoCo's bare Python loop (``mj_step`` and the same
controller, the contact ``active`` flags from ``mj_contactForce``, nothing recorded or
checked: the loop this benchmark used to time), against the MuJoCo engine's full loop
(recording, contact forces, fall checks: the wall time of ``MujocoSimulator.run`` in
:func:`run_scenario`). The two are timed in turn, ``--repeats`` times each (the load of a
shared machine moves both alike); printed: the best of each, and the median and range of
the per-repeat ratios. The bare loop runs MuJoCo's model of the biped without the engine's
corner contact sensors (``MujocoSimulator.mjcf``), so it does not pay for them.

The bare loop is not the same work as the scenario, and the difference is all on the
engine's side: it runs no fall check at all, not even the scenario's stance-foot check
(``FallDetector.check``, a Python call every step of the engine's ~29 us step),
records nothing, applies
neither the push nor the engine's start depth (``MujocoOptions.start_depth_m``), so it
walks another trajectory (the same controller, two contacts a step on average in both).

Exit code: 0 when both engines walk or both fall, 1 when they disagree on walking
(the walk does not transfer), 2 for bad arguments.

Run: python benchmarks/bench_walking_mujoco.py [--dt 2e-4] [--steps 8] [--repeats 3]
     [--initial-error 0] [--no-push] [--mj-timeconst-s 0.02]
(needs mujoco: pip install 'twistwalk[mujoco]')
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time

import numpy as np

from twistwalk.gaitopt import load_default_reference
from twistwalk.model import load_biped
from twistwalk.pipeline import featured_options, run_scenario
from twistwalk.pipeline.scenario import build_controller, make_simulator


def bare_mujoco_steps_per_s(biped, ref, opts, n_steps: int) -> float:
    """MuJoCo's bare loop with the same controller: mj_step, the controller, nothing else."""
    sim = make_simulator(biped, opts, None)  # its checked MJCF, without the engine's sensors
    mj = sim.mujoco
    model = mj.MjModel.from_xml_string(sim.mjcf)
    data = mj.MjData(model)
    q9, v9 = biped.stance_to_floating(ref.q[0], ref.v[0], ref.stance)
    data.qpos[:], data.qvel[:] = q9, v9
    ctl = build_controller(opts, biped=biped, reference=ref)
    geoms = {mj.mj_name2id(model, mj.mjtObj.mjOBJ_GEOM, n): i for i, n in
             enumerate(sim.contact_frames)}  # fmt: skip

    class Contact:
        frames = sim.contact_frames
        active = np.zeros(4, dtype=bool)

    force = np.zeros(6)
    h = opts.dt_s
    t0 = time.perf_counter()
    for k in range(n_steps):
        data.ctrl[:] = ctl(k * h, data.qpos.copy(), data.qvel.copy(), Contact)
        mj.mj_step(model, data)
        Contact.active[:] = False
        for i in range(data.ncon):
            c = data.contact[i]
            corner = geoms.get(c.geom2, geoms.get(c.geom1))
            if corner is not None:
                mj.mj_contactForce(model, data, i, force)
                Contact.active[corner] |= force[0] > 0.0
    return n_steps / (time.perf_counter() - t0)


def describe(name: str, res) -> dict:
    s = res.summary
    n = res.run_full.calls  # every step simulated, the post-fall ones included
    tv = s.get("torque_total_variation_Nm_per_s") or [float("nan")]
    row = {
        "engine": name,
        "walked": not s["fell"] and s["steps_completed"] == s["steps_requested"],
        "fell": s["fell"],
        "fall": f"t = {s['fall_time_s']:.3f} s in step {s['fall_step']}: {s['fall_reason']}"
        if s["fell"] else "-",
        "landings": s["impact_times_s"],
        "step_lengths_m": s["step_lengths_m"],
        "speed_m_s": (float(res.run.q9[-1, 0] - res.run.q9[0, 0]) / float(res.run.time_s[-1]))
        if res.run.calls > 1 else float("nan"),
        "settling_max_s": s["tolerance_settling_max_s"],
        "stance_ankle_tv": tv[0],
        "steps_per_s": n / res.wall_time_s,
    }  # fmt: skip
    return row


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--dt", type=float, default=None, help="time step (default featured)")
    parser.add_argument("--steps", type=int, default=8)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--initial-error", type=float, default=0.0)
    parser.add_argument("--no-push", action="store_true")
    parser.add_argument("--mj-timeconst-s", type=float, default=0.02)
    args = parser.parse_args()
    try:
        import mujoco
    except ImportError:
        print("MuJoCo is not installed: pip install 'twistwalk[mujoco]'", file=sys.stderr)
        return 2
    biped, ref = load_biped(), load_default_reference()
    base = featured_options(steps=args.steps, initial_error_rad=args.initial_error,
                            push=not args.no_push, mj_timeconst_s=args.mj_timeconst_s,
                            **({} if args.dt is None else {"dt_s": args.dt}))  # fmt: skip
    own = None
    for _ in range(max(1, args.repeats)):
        res = run_scenario(biped, ref, dataclasses.replace(base, engine="twistwalk"))
        own = res if own is None or res.wall_time_s < own.wall_time_s else own
    opts = dataclasses.replace(base, engine="mujoco")
    best, bare, ratios = None, 0.0, []
    for _ in range(max(1, args.repeats)):  # in turn: the machine's load moves both alike
        res = run_scenario(biped, ref, opts)
        n_bare = min(int(res.sim.n_steps), 20000)  # MuJoCo's walk, up to its fall
        b = bare_mujoco_steps_per_s(biped, ref, opts, n_bare)
        ratios.append(describe("mujoco", res)["steps_per_s"] / b)
        best = res if best is None or res.wall_time_s < best.wall_time_s else best
        bare = max(bare, b)
    rows = [describe("twistwalk", own), describe("mujoco", best)]
    push = "off" if args.no_push else f"{base.push_force_N} N at {base.push_start_s} s"
    print(f"featured controller, {args.steps} steps, h = {base.dt_s:g} s, push {push}, initial "
          f"error {args.initial_error} rad; MuJoCo {mujoco.__version__}, contact time constant "
          f"{args.mj_timeconst_s} s")  # fmt: skip
    for r in rows:
        verdict = "WALKED" if r["walked"] else ("FELL " + r["fall"] if r["fell"] else "STOPPED")
        print(f"  {r['engine']:9s}: {verdict}")
        print(f"    landings (s): {np.array2string(np.array(r['landings']), precision=3)}")
        print(f"    step lengths (m): {np.array2string(np.array(r['step_lengths_m']), precision=4)}"
              f"; mean speed {r['speed_m_s']:.3f} m/s (reference "
              f"{ref.options.step_length_m / ref.step_time_s:.3f})")  # fmt: skip
        settle = "never" if r["settling_max_s"] is None else f"{r['settling_max_s']:.3f} s"
        print(
            f"    longest tolerance settling: {settle}; stance-ankle torque total variation "
            f"{r['stance_ankle_tv']:.3g} N m/s; {r['steps_per_s']:.0f} steps/s"
        )
    ratio = rows[1]["steps_per_s"] / bare
    print(f"  MuJoCo engine loop {rows[1]['steps_per_s']:.0f} steps/s against MuJoCo's bare Python "
          f"loop with the same controller {bare:.0f} steps/s (same run, in turn, best of "
          f"{len(ratios)}): {ratio:.2f}x; per repeat {np.median(ratios):.2f}x median, "
          f"{min(ratios):.2f}-{max(ratios):.2f}x")  # fmt: skip
    agree = rows[0]["walked"] == rows[1]["walked"]
    print("engines agree on walking: " + ("yes" if agree else "NO (the walk does not transfer)"))
    return 0 if agree else 1


if __name__ == "__main__":
    sys.exit(main())
