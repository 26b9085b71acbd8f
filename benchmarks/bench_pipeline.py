"""Speed of the 8-step walking scenario's closed loop, next to MuJoCo's Python loop.

The scenario (``run_scenario``: tuning reused, the simulation loop timed, best of
``--repeats``) with the compiled walking controller, for the featured controller
(``twistwalk simulate``'s default: implicit law, projection with the balance barrier,
adapted ankle gains, h = 2e-4 s), the implicit law with the projection at h = 1e-3 s
(the default when issue 14 set the target), without the projection,
and the paper's boundary-layer controller; the same default controller in Python
(:class:`~twistwalk.control.walking.WalkingController`, the reference
implementation) for comparison. Speed is steps of simulated time (h = 1e-3 s) per
wall second. The peer: MuJoCo's Python loop running a computed-torque controller
(``bench_sim.py``), measured in the same run.

Run: python benchmarks/bench_pipeline.py [--repeats 3] (MuJoCo optional: pip install mujoco)
"""

from __future__ import annotations

import argparse
import time

from twistwalk.control.feasible import FeasibleProjector
from twistwalk.control.walking import WalkingController
from twistwalk.gaitopt import load_default_reference
from twistwalk.model import load_biped
from twistwalk.pipeline import ScenarioOptions, featured_options, run_scenario, tune_for_scenario
from twistwalk.pipeline.scenario import contact_limits
from twistwalk.sim import ExternalForce, Simulator

TARGET_STEPS_S = 15_000


def _python_controller_sps(biped, ref, opts, tuning) -> float:
    """Steps/s of the same scenario loop with the Python reference controller."""
    ctl = WalkingController(
        biped, ref, tuning["mu1"], tuning["mu2"], opts.boundary_layer, stance=ref.stance,
        law=opts.law, control_period_s=opts.dt_s,
        projector=FeasibleProjector(biped, contact_limits(opts)) if opts.contact_feasible else None,
    )  # fmt: skip
    q9, v9 = biped.stance_to_floating(ref.q[0], ref.v[0], ref.stance)
    sim = Simulator(biped, dt_s=opts.dt_s, friction_coefficient=opts.friction_coefficient)
    push = ExternalForce("torso", tuple(opts.push_force_N), opts.push_start_s, opts.push_duration_s)
    t0 = time.perf_counter()
    res = sim.run(q9, v9, (opts.steps + 1) * ref.step_time_s, ctl, [push])
    return (len(res.q9) - 1) / (time.perf_counter() - t0)


def _mujoco_sps(biped, n_steps: int, repeats: int) -> float | None:
    try:
        import mujoco
    except ImportError:
        return None
    from bench_sim import mjcf_from_biped, run_mujoco

    model = mujoco.MjModel.from_xml_string(mjcf_from_biped(biped, 1e-3, 0.7))
    q0, _ = biped.standing_state()
    run_mujoco(mujoco, model, q0, 200)
    return n_steps / min(run_mujoco(mujoco, model, q0, n_steps)[0] for _ in range(repeats))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    biped, ref = load_biped(), load_default_reference()
    t0 = time.perf_counter()
    tuning = tune_for_scenario(biped, ref, ScenarioOptions())
    print(f"tuning (N over the reference, rules, certificate): {time.perf_counter() - t0:.2f} s")
    default = ScenarioOptions(law="implicit", contact_feasible=True)
    run_scenario(biped, ref, ScenarioOptions(steps=1, push=False), tuning=tuning)  # warm numba
    run_scenario(biped, ref, ScenarioOptions(steps=1, law="implicit", contact_feasible=True),
                 tuning=tuning)  # fmt: skip
    featured = featured_options()
    run_scenario(biped, ref, featured_options(steps=1), tuning=tuning)  # warm numba
    results = {}
    for label, opts in (
        ("featured (simulate's default), push", featured),
        ("default (implicit + projection), push", default),
        ("implicit, no projection, push", ScenarioOptions(law="implicit")),
        ("paper controller (boundary layer), push", ScenarioOptions()),
    ):
        best = None
        for _ in range(args.repeats):
            r = run_scenario(biped, ref, opts, tuning=tuning)
            best = r if best is None or r.wall_time_s < best.wall_time_s else best
        s = best.summary
        sps = s["simulated_time_s"] / opts.dt_s / best.wall_time_s
        results[label] = sps
        print(
            f"{label:<42} simulated {s['simulated_time_s']:5.2f} s in {best.wall_time_s:5.2f} s: "
            f"{sps:7.0f} steps/s (fell={s['fell']}; compiled controller, best of {args.repeats})"
        )
    py = max(_python_controller_sps(biped, ref, default, tuning) for _ in range(args.repeats))
    print(f"{'default, Python reference controller':<42} {py:7.0f} steps/s")
    for key in ("featured (simulate's default), push", "default (implicit + projection), push"):
        sps = results[key]
        verdict = "MET" if sps >= TARGET_STEPS_S else "NOT MET"
        print(f"target: {key.split(',')[0]} >= {TARGET_STEPS_S} steps/s: {sps:.0f} ({verdict})")
    sps = results["default (implicit + projection), push"]
    print(f"  implicit + projection: {sps / py:.1f}x the Python controller")
    mj = _mujoco_sps(biped, 20_000, args.repeats)
    if mj is None:
        print("MuJoCo not installed: no peer figure (pip install mujoco)")
    else:
        print(f"peer: MuJoCo Python loop, computed-torque squat: {mj:.0f} steps/s; "
              f"ratio default controller / MuJoCo {sps / mj:.2f}")  # fmt: skip


if __name__ == "__main__":
    main()
