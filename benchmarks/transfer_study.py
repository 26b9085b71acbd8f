"""Does the featured walk transfer to MuJoCo (soft contacts)? The tables of docs/transfer.md.

Two controllers, each in both engines:

* ``old``: today's FEATURED (implicit law at step h, contact-feasible projection, balance
  barrier, authority-adapted stance ankle, landing pitch 0.15 rad);
* ``candidate``: the same with the implicit law solved at step λ = 20 ms
  (``law_time_constant_s``) and a landing that counts only with the foot within
  0.05 rad of flat (``landing_pitch_max_rad``).

Tables (``--table``):

* ``grid``: 48 cells, h ∈ {2e-4, 5e-4, 1e-3, 2e-3} s × MuJoCo contact time constant
  ∈ {0.005, 0.01, 0.02, 0.04} s × initial error ∈ {0, 0.02, 0.05} rad, the paper's
  push on. Our engine has no contact time constant: its 12 distinct cells are run
  once (:func:`twistwalk.pipeline.run_scenario`).
* ``margin``: ±20 % on each featured parameter one at a time (DCM band, DCM rate,
  ZMP margin, the gains μ1, μ2, the landing pitch and λ) on the default cells.
* ``push``: 0.07 s hip pushes centred at the middle of step 3, +x and −x, MuJoCo
  h = 1e-3 s, default contact (0.02 s).
* ``chatter``: the stance-ankle torque change per step before the push, and the
  MuJoCo settling reached after each impact.

MuJoCo closed loop: the model of ``bench_sim.mjcf_from_biped`` (5 mm corner spheres,
friction 0.7, Euler) with ``<geom solref="TC 1"/>``; the compiled controller is called
once per ``mj_step`` with the corners that carried a positive normal force during the
last step. The robot starts 0.1 mm into the ground (the soft contact's static
penetration is 0.03-0.5 mm; exactly at 0 the contacts of a perturbed start are not in
MuJoCo's set at t = 0 and the first torques swing the free foot). A walk is a fall if
the hip is below 0.5 m, |torso pitch| > 1 rad, or the stance foot is pitched more than
0.2 rad outside a landing's resolution (``scenario._StanceFootCheck``); it walks if none
of these happens and it lands ``steps`` times.

Run: PYTHONPATH=. python benchmarks/transfer_study.py [--table grid|margin|push|chatter|all]
(needs mujoco: pip install mujoco). Deterministic; about 15 min for ``all`` on one core.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from twistwalk.control.metrics import tolerance_settling_times  # noqa: E402
from twistwalk.gaitopt import load_default_reference  # noqa: E402
from twistwalk.model import load_biped  # noqa: E402
from twistwalk.model.conventions import CONTACT_FRAMES  # noqa: E402
from twistwalk.model.feet import corner_positions, foot_pitch_rad  # noqa: E402
from twistwalk.pipeline import run_scenario  # noqa: E402
from twistwalk.pipeline import scenario as sc  # noqa: E402
from twistwalk.sim import ExternalForce  # noqa: E402

STEPS_H_S = (2e-4, 5e-4, 1e-3, 2e-3)
CONTACT_TC_S = (0.005, 0.01, 0.02, 0.04)
INITIAL_ERRORS_RAD = (0.0, 0.02, 0.05)
SINK_M = 1e-4
CANDIDATE = {"law_time_constant_s": 0.02, "landing_pitch_max_rad": 0.05}
CONTROLLERS = {"old": {}, "candidate": CANDIDATE}

BIPED = load_biped()
REF = load_default_reference()
_TUNING: dict = {}


def _mujoco():
    try:
        import mujoco
    except ImportError:
        raise SystemExit("MuJoCo is not installed: pip install mujoco") from None
    return mujoco


class _Contact:
    """What the controller reads of MuJoCo's contacts: frames, active corners (and forces)."""

    def __init__(self, mujoco, model) -> None:
        self.frames = CONTACT_FRAMES
        self._geom = {
            mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, n): i
            for i, n in enumerate(CONTACT_FRAMES)
        }
        self.active = np.zeros(4, dtype=bool)
        self.normal_N = np.zeros(4)
        self._f = np.zeros(6)

    def update(self, mujoco, model, data) -> None:
        self.active[:] = False
        self.normal_N[:] = 0.0
        for i in range(data.ncon):
            c = data.contact[i]
            for g in (c.geom1, c.geom2):
                k = self._geom.get(g)
                if k is not None:
                    mujoco.mj_contactForce(model, data, i, self._f)
                    if self._f[0] > 0.0:
                        self.active[k] = True
                        self.normal_N[k] += self._f[0]


def model_xml(h_s: float, tc_s: float, friction: float = 0.7) -> str:
    """The bench's MJCF with the contact time constant ``tc_s`` (damping ratio 1)."""
    from bench_sim import mjcf_from_biped

    xml = mjcf_from_biped(BIPED, h_s, friction)
    return xml.replace(
        '<default><geom contype="0"', f'<default><geom solref="{tc_s} 1" contype="0"'
    )


def _tuning(opts: sc.ScenarioOptions) -> dict:
    key = (opts.push_force_N, opts.r0, opts.settling_time_s, opts.gains)
    if key not in _TUNING:
        _TUNING[key] = sc.tune_for_scenario(BIPED, REF, opts)
    return _TUNING[key]


def controller(opts: sc.ScenarioOptions):
    """The scenario's compiled controller (authority-adapted gains when asked)."""
    tuning = _tuning(opts)
    if opts.authority_gains:
        auth = sc.authority_report(BIPED, REF, opts, tuning)
        tuning = sc.with_authority_gains(tuning, auth["authority"]["per_joint_rad_s2"])
    return sc._controller(BIPED, REF, opts, tuning)


def walk_mujoco(opts: sc.ScenarioOptions, tc_s: float, push=None, record: bool = False) -> dict:
    """Walk ``opts`` in MuJoCo; ``push`` = (start s, duration s, (Fx, Fz) N) or the paper's."""
    mujoco = _mujoco()
    h = opts.dt_s
    model = mujoco.MjModel.from_xml_string(model_xml(h, tc_s, opts.friction_coefficient))
    data = mujoco.MjData(model)
    ctl = controller(opts)
    direction = sc.initial_error_direction(BIPED, REF, opts.initial_error_rad)
    q9, v9 = BIPED.stance_to_floating(
        REF.q[0] + opts.initial_error_rad * direction, REF.v[0], REF.stance
    )
    data.qpos[:] = q9
    data.qvel[:] = v9
    data.qpos[1] -= SINK_M
    mujoco.mj_forward(model, data)
    contact = _Contact(mujoco, model)
    n = int(round((opts.steps + 1) * REF.step_time_s / h))
    start, dur, force = push or (opts.push_start_s, opts.push_duration_s, opts.push_force_N)
    weights = ExternalForce("torso", tuple(force), start, dur).weights(0.0, h, n)
    F = np.array([force[0], 0.0, force[1]]) if opts.push else np.zeros(3)
    torso = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "torso")
    reason, normals = None, []
    for k in range(n):
        data.ctrl[:] = ctl(k * h, data.qpos.copy(), data.qvel.copy(), contact)
        data.qfrc_applied[:] = 0.0
        if weights[k] > 0.0:
            mujoco.mj_applyFT(
                model, data, weights[k] * F, np.zeros(3), data.xpos[torso], torso, data.qfrc_applied
            )
        mujoco.mj_step(model, data)
        contact.update(mujoco, model, data)
        if record:
            normals.append(contact.normal_N.copy())
        q = data.qpos
        if not np.all(np.isfinite(q)):
            reason = "not finite"
        elif q[1] < 0.5:
            reason = f"hip_low at {(k + 1) * h:.3f} s"
        elif abs(q[2]) > 1.0:
            reason = f"torso_pitch at {(k + 1) * h:.3f} s"
        else:
            c = corner_positions(BIPED, q)[0]
            i = CONTACT_FRAMES.index(f"{ctl.stance}_heel")
            pitch = float(foot_pitch_rad(c[i], c[i + 1]))
            if abs(pitch) > 0.2 and not ctl.in_impact_phase:
                reason = f"stance foot tipped ({pitch:.2f} rad) at {(k + 1) * h:.3f} s"
        if reason:
            break
    walked = reason is None and ctl.steps >= opts.steps
    out = {
        "walked": walked,
        "reason": reason or ("" if walked else f"{ctl.steps} landings"),
        "ctl": ctl,
    }
    if record:
        out["normal_N"] = np.array(normals)
    return out


def walk_own(opts: sc.ScenarioOptions) -> dict:
    """Walk ``opts`` in our engine; the worst (e1, e2) settling after impacts 1..steps."""
    r = run_scenario(BIPED, REF, opts, tuning=_tuning(opts))
    worst = 0.0
    for s in r.steps:
        if 1 <= s.index <= opts.steps and not (s.duration_s is not None and s.duration_s < 0.1):
            for x in s.tolerance_settling_s:
                worst = math.inf if x is None else max(worst, x)
    walked = not r.sim.fell and r.log.impact_times_s.size >= opts.steps
    return {"walked": walked, "worst_settling_s": worst, "result": r}


def table_grid() -> None:
    print("## Grid (push on): walks / cells; W walks, . falls; cells ordered h, then TC, then IE")
    for name, ch in CONTROLLERS.items():
        marks = []
        for h in STEPS_H_S:
            for tc in CONTACT_TC_S:
                for ie in INITIAL_ERRORS_RAD:
                    opts = sc.featured_options(dt_s=h, initial_error_rad=ie, **ch)
                    marks.append("W" if walk_mujoco(opts, tc)["walked"] else ".")
        s = "".join(marks)
        print(
            f"MuJoCo {name:9s}: {s.count('W')}/48  "
            + " ".join(s[i : i + 12] for i in range(0, 48, 12))
        )
        own = []
        for h in STEPS_H_S:
            for ie in INITIAL_ERRORS_RAD:
                r = walk_own(sc.featured_options(dt_s=h, initial_error_rad=ie, **ch))
                own.append(("W" if r["walked"] else ".", r["worst_settling_s"]))
        s = "".join(m for m, _ in own)
        print(
            f"own    {name:9s}: {s.count('W')}/12 distinct cells (x4 contact settings = "
            f"{4 * s.count('W')}/48)  " + " ".join(s[i : i + 3] for i in range(0, 12, 3))
        )
        print(
            "  own worst (e1, e2) settling after impacts at h = 2e-4, IE 0/0.02/0.05: "
            + ", ".join(f"{w:.3f} s" for _, w in own[:3])
        )


def _variants(base: sc.ScenarioOptions) -> list[tuple[str, dict]]:
    g = _tuning(base)
    out = [("nominal", {})]
    for f in (0.8, 1.2):
        out += [
            (f"dcm_band x{f}", {"dcm_band_m": base.dcm_band_m * f}),
            (f"dcm_rate x{f}", {"dcm_rate_1_s": base.dcm_rate_1_s * f}),
            (f"zmp_margin x{f}", {"zmp_margin_m": base.zmp_margin_m * f}),
            (f"gains x{f}", {"gains": (g["mu1"] * f, g["mu2"] * f)}),
            (f"landing_pitch x{f}", {"landing_pitch_max_rad": base.landing_pitch_max_rad * f}),
        ]
        if base.law_time_constant_s is not None:
            out.append((f"lambda x{f}", {"law_time_constant_s": base.law_time_constant_s * f}))
    return out


def table_margin() -> None:
    cells = (
        (1e-3, 0.02, 0.0),
        (1e-3, 0.02, 0.02),
        (1e-3, 0.02, 0.05),
        (5e-4, 0.02, 0.0),
        (2e-3, 0.02, 0.0),
        (2e-4, 0.02, 0.05),
    )
    print(
        "## ±20 % one at a time; MuJoCo cells (h, TC, IE):", cells, "; own: h = 2e-4, IE 0 / 0.05"
    )
    for name, ch in CONTROLLERS.items():
        base = sc.featured_options(**ch)
        for vname, vch in _variants(base):
            mj = "".join(
                "W"
                if walk_mujoco(sc.with_options(base, dt_s=h, initial_error_rad=ie, **vch), tc)[
                    "walked"
                ]
                else "."
                for h, tc, ie in cells
            )
            own = [walk_own(sc.with_options(base, initial_error_rad=ie, **vch)) for ie in (0, 0.05)]
            own_s = " ".join(
                f"{'W' if r['walked'] else 'F'} {r['worst_settling_s']:.3f} s" for r in own
            )
            print(f"{name:9s} {vname:20s} MuJoCo {mj}   own {own_s}")


def table_push() -> None:
    T = REF.step_time_s
    start = 2 * T + T / 2 - 0.035
    print(f"## MuJoCo push boundary: 0.07 s from {start:.3f} s (mid-step 3), h = 1e-3, TC = 0.02")
    for name, ch in CONTROLLERS.items():
        opts = sc.featured_options(dt_s=1e-3, **ch)
        for sign in (1, -1):
            row = []
            for F in (25, 50, 75, 100, 125, 150, 200):
                r = walk_mujoco(opts, 0.02, (start, 0.07, (sign * F, 0.0)))
                row.append(f"{sign * F:+d} N {'W' if r['walked'] else 'F'}")
            print(f"{name:9s}: " + ", ".join(row))


def _ankle_change(log, t_max_s: float = 1.08) -> float:
    t = log.time_s
    m = ((t > 0.05) & (t < t_max_s))[1:] & (log.stance[1:] == log.stance[:-1])
    return float(np.abs(np.diff(log.torque_stance_Nm[:, 0]))[m].mean())


def table_chatter() -> None:
    print(
        "## Chatter before the push (mean |Δτ| of the stance ankle per step, N m) and the "
        "MuJoCo settling after impacts (h = 1e-3, TC = 0.02)"
    )
    for name, ch in CONTROLLERS.items():
        opts = sc.featured_options(dt_s=1e-3, **ch)
        r = walk_mujoco(opts, 0.02, record=True)
        log = r["ctl"].log()
        fn = r["normal_N"]
        st = log.stance[: len(fn)] == 0
        heel = np.where(st, fn[:, 0], fn[:, 2])
        toe = np.where(st, fn[:, 1], fn[:, 3])
        m = (log.time_s[: len(fn)] > 0.05) & (log.time_s[: len(fn)] < 1.08)
        switches = int(np.count_nonzero(np.diff((heel > toe)[m].astype(int))))
        line = (
            f"{name:9s} MuJoCo: walked {r['walked']}, ankle |Δτ| {_ankle_change(log):.2f} N m/step,"
            " "
            f"heel<->toe switches of the larger normal force {switches} in {m.sum()} steps"
        )
        for tol_v, label in ((1e-2, "(e1, e2)"), (1e6, "e1 only")):
            st_t = tolerance_settling_times(
                log.time_s,
                log.e1,
                log.e2,
                log.impact_times_s,
                tol_v=tol_v,
                impact_phase=log.impact_phase,
            )
            per = st_t.per_step_joint_s[1 : opts.steps + 1]
            worst = np.where(np.isnan(per), np.inf, per).max(axis=0)
            line += f"; {label} settling max per joint " + " ".join(f"{w:.3f}" for w in worst)
        print(line)
        for h in (2e-4, 1e-3):
            own = walk_own(sc.featured_options(dt_s=h, **ch))["result"]
            print(
                f"{name:9s} own h = {h:g}: ankle |Δτ| {_ankle_change(own.log):.2f} N m/step, "
                f"torque TV {np.round(own.summary['torque_total_variation_Nm_per_s'], 0)} N m/s"
            )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument(
        "--table", choices=("grid", "margin", "push", "chatter", "all"), default="all"
    )
    args = parser.parse_args()
    _mujoco()
    for name, fn in (
        ("chatter", table_chatter),
        ("grid", table_grid),
        ("push", table_push),
        ("margin", table_margin),
    ):
        if args.table in (name, "all"):
            fn()


if __name__ == "__main__":
    main()
