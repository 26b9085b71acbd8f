"""Closed-loop simulation speed: twistwalk's simulator against MuJoCo's Python loop.

Both engines simulate the same robot (MuJoCo's model is written from the
Pinocchio model of ``urdf/biped7.urdf``: same masses, inertias, joint
placements, contact corners as 5 mm spheres, friction 0.7, gravity 9.81) at the
same time step with the same controller written in Python: a squat of both
legs, feet flat on the ground, tracked by computed-torque feed-forward
(``M(q)`` and ``C v + g`` from the engine at the measured state) plus joint PD.

* twistwalk: ``Simulator.run`` with a four-argument controller that reads
  ``M`` and ``C v + g`` from the ``ContactState`` (the simulator's planar CRBA /
  RNEA, computed in the step's one compiled call: the per-step path, as for any
  Python controller), everything recorded (``SimResult``).
* MuJoCo: ``mj_step1`` (positions, velocities, ``M``, bias), ``mj_fullM``,
  the controller, ``mj_step2`` (its default soft-contact Newton solver,
  Euler integrator); nothing recorded.

Each engine runs ``--steps`` steps (default 20 000, 20 s at h = 1e-3 s),
``--repeats`` times, alternating; the best time of each is kept (the machine
may be shared). Printed: steps per second of both and their ratio (>= 1:
twistwalk is at least as fast), plus sanity figures of both runs.

Run: python benchmarks/bench_sim.py [--steps 20000] [--repeats 3]
(needs the ``bench`` extra: pip install mujoco)
"""

from __future__ import annotations

import argparse
import math
import os
import time

import numpy as np
import pinocchio as pin

from twistwalk.model import load_biped
from twistwalk.sim import DEFAULT_DT_S, Simulator

# joint PD gains (URDF order); the ankles drive a 0.7 kg foot whose inertia about the ankle is
# 5e-3 kg m^2, so their damping must stay below 2 I / h = 10 N m s/rad for an explicit PD to be
# stable in an engine whose contacts do not hold the foot rigidly (MuJoCo's are soft)
KP = np.array([1000.0, 1000.0, 300.0, 1000.0, 1000.0, 300.0])
KD = np.array([60.0, 60.0, 5.0, 60.0, 60.0, 5.0])
SPHERE_RADIUS_M = 0.005
SHAPE = np.array([-1.0, 2.0, -1.0, -1.0, 2.0, -1.0])


def squat_reference(t_s: float, amplitude_rad: float = 0.3, frequency_hz: float = 0.5):
    """Joint angles, rates, accelerations (URDF order) of a flat-footed squat."""
    w = 2.0 * math.pi * frequency_hz
    c, s = math.cos(w * t_s), math.sin(w * t_s)
    a = 0.5 * amplitude_rad
    return SHAPE * (a * (1.0 - c)), SHAPE * (a * w * s), SHAPE * (a * w * w * c)


def computed_torque(t_s, q9, v9, M, bias):
    """tau = M_jj qdd_d + (C v + g)_j + Kp (q_d - q) + Kd (qd_d - qd): the shared controller."""
    qd, vd, ad = squat_reference(t_s)
    return M[3:, 3:] @ ad + bias[3:] + KP * (qd - q9[3:]) + KD * (vd - v9[3:])


# ---------------------------------------------------------------------------- MuJoCo model


def mjcf_from_biped(biped, dt_s: float, friction: float) -> str:
    """MJCF of the planar biped: the toolkit's (``twistwalk.sim.mjcf``), energies off."""
    from twistwalk.sim.mjcf import mjcf_from_biped as toolkit_mjcf
    from twistwalk.sim.mujoco_engine import MujocoOptions

    options = MujocoOptions(friction_coefficient=friction, sphere_radius_m=SPHERE_RADIUS_M)
    return toolkit_mjcf(biped, dt_s, options, energy=False)


def run_mujoco(mujoco, model, q0: np.ndarray, n_steps: int) -> tuple[float, np.ndarray]:
    data = mujoco.MjData(model)
    data.qpos[:] = q0
    M = np.zeros((model.nv, model.nv))
    h = model.opt.timestep
    step1, step2, full_m = mujoco.mj_step1, mujoco.mj_step2, mujoco.mj_fullM
    ctrl, qpos, qvel, bias = data.ctrl, data.qpos, data.qvel, data.qfrc_bias
    t0 = time.perf_counter()
    for k in range(n_steps):
        step1(model, data)
        full_m(model, data, M)
        ctrl[:] = computed_torque(k * h, qpos.copy(), qvel.copy(), M, bias)
        step2(model, data)
    return time.perf_counter() - t0, data.qpos.copy()


def run_ours(sim: Simulator, q0: np.ndarray, n_steps: int):
    def controller(t_s, q9, v9, contact):
        return computed_torque(t_s, q9, v9, contact.mass_matrix, contact.nonlinear_effects)

    t0 = time.perf_counter()
    res = sim.run(q0, np.zeros(9), n_steps * sim.dt_s, controller)
    return time.perf_counter() - t0, res


def run_ours_own_dynamics(sim: Simulator, biped, q0: np.ndarray, n_steps: int):
    """Variant: the controller computes M and C v + g itself with Pinocchio (two more calls)."""
    model = pin.Model(biped.floating_model)
    data = model.createData()

    def controller(t_s, q9, v9):
        M = pin.crba(model, data, q9)  # Pinocchio >= 3 fills both triangles
        b = pin.nonLinearEffects(model, data, q9, v9)
        return computed_torque(t_s, q9, v9, M, b)

    t0 = time.perf_counter()
    res = sim.run(q0, np.zeros(9), n_steps * sim.dt_s, controller)
    return time.perf_counter() - t0, res


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--steps", type=int, default=20_000)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    try:
        import mujoco
    except ImportError:
        raise SystemExit(
            "MuJoCo is not installed: pip install 'twistwalk[bench]' (or mujoco)"
        ) from None

    biped = load_biped()
    h = DEFAULT_DT_S
    sim = Simulator(biped, dt_s=h)
    q0, _ = biped.standing_state()
    model = mujoco.MjModel.from_xml_string(mjcf_from_biped(biped, h, sim.friction_coefficient))
    # same dynamics at the initial state (a check of the MJCF)
    data = mujoco.MjData(model)
    data.qpos[:] = q0
    mujoco.mj_forward(model, data)
    M_mj = np.zeros((9, 9))
    mujoco.mj_fullM(model, data, M_mj)
    M_pin, b_pin = biped.floating_dynamics(q0, np.zeros(9))
    print(
        f"model check at the standing state: max |M_mujoco - M_pinocchio| = "
        f"{np.abs(M_mj - M_pin).max():.1e}, max |bias| diff = "
        f"{np.abs(data.qfrc_bias - b_pin).max():.1e}"
    )
    # warm-up (numba compilation / caches)
    run_ours(sim, q0, 200)
    run_mujoco(mujoco, model, q0, 200)

    best_ours, best_mj, best_own = math.inf, math.inf, math.inf
    for _ in range(args.repeats):
        el, res = run_ours(sim, q0, args.steps)
        best_ours = min(best_ours, el)
        el, q_mj = run_mujoco(mujoco, model, q0, args.steps)
        best_mj = min(best_mj, el)
    el, res_own = run_ours_own_dynamics(sim, biped, q0, args.steps)
    best_own = min(best_own, el)

    n = args.steps
    ours_sps, mj_sps, own_sps = n / best_ours, n / best_mj, n / best_own
    report = res.contact_report()
    print(f"{n} closed-loop steps at h = {h} s (best of {args.repeats}):")
    print(f"  twistwalk Simulator.run (PGS, recorded): {ours_sps:10.0f} steps/s")
    print(f"  MuJoCo {mujoco.__version__} Python loop (step1/step2):  {mj_sps:10.0f} steps/s")
    ratio = ours_sps / mj_sps
    verdict = "MET" if ratio >= 1.0 else "NOT MET"
    load = os.getloadavg()[0]
    print(f"  ratio twistwalk / MuJoCo: {ratio:.2f} (target >= 1.0: {verdict}; load {load:.1f})")
    print(
        f"  (twistwalk with the controller calling Pinocchio itself: {own_sps:.0f} steps/s, "
        f"ratio {own_sps / mj_sps:.2f})"
    )
    print(
        f"twistwalk run: fell={res.fell}, hip height {res.q9[:, 1].min():.4f}.."
        f"{res.q9[:, 1].max():.4f} m, PGS iterations mean {report.iterations_mean:.2f} "
        f"max {report.iterations_max:.0f}, not converged {report.n_not_converged}, "
        f"max residual {report.residual_max:.1e}, "
        f"penetration {report.penetration_depth_max_m:.1e} m"
    )
    print(
        f"final hip height: twistwalk {res.q9[-1, 1]:.4f} m, MuJoCo {q_mj[1]:.4f} m "
        f"(MuJoCo's soft contacts sink by a few mm); final knee angles: twistwalk "
        f"{res.q9[-1, 4]:.4f}, MuJoCo {q_mj[4]:.4f} rad"
    )


if __name__ == "__main__":
    main()
