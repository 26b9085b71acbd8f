"""RABBIT's walking scenario: the gait, the tuning, the pushed walk and its measurements.

``run_rabbit(steps=20, push=True, engine="hybrid", out=None)`` designs (or loads) the HZD
gait, tunes the twisting gains for ``T^d`` (:func:`twistwalk.hzd.control.tune_rabbit`),
walks ``steps`` steps from the orbit with an initial output error and the paper's hip push,
measures the settling of every output after every impact, computes the closed-loop
Poincaré map's eigenvalues, and with ``out`` writes ``summary.json``, the figures and
``run.npz`` (the walk in the world frame, :mod:`twistwalk.hzd.view`) into a new directory
(an existing one is refused).

For the command line (``twistwalk simulate --robot rabbit``)::

    from twistwalk.hzd.scenario import run_rabbit
    run = run_rabbit(steps=args.steps, push=not args.no_push, engine=args.engine,
                     out=args.out, gait=args.reference)   # gait: an HzdGait .npz or None
    print(run.report())
    return 0 if run.ok else 1
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from twistwalk.control._checks import nonnegative, positive
from twistwalk.control.certificate import certified_gains
from twistwalk.errors import ParameterError, SimulationError
from twistwalk.hzd.control import OutputController, RabbitTuning, tune_rabbit
from twistwalk.hzd.design import HzdGait, design_gait
from twistwalk.hzd.feasible import PointFootLimits
from twistwalk.hzd.metrics import StepSettling, walk_settling
from twistwalk.hzd.model import THETA_ROW, RabbitModel
from twistwalk.hzd.outputs import VirtualConstraints
from twistwalk.hzd.poincare import (
    MujocoSectionMap,
    PoincareResult,
    find_mujoco_orbit,
    mujoco_poincare_jacobian,
    poincare_jacobian,
    section_state,
)
from twistwalk.hzd.simulate import EngineSettings, HipPush, HybridEngine, WalkResult
from twistwalk.hzd.stance import StanceModel
from twistwalk.output_paths import OutputDirError

#: Engines of :func:`run_rabbit`.
ENGINES = ("hybrid", "mujoco")

#: What the tuning promises and what it does not (written into the summary and the report).
PROMISE = (
    "The tuning rules (3)-(4) and the certificate concern each output y_i = q_a,i - h_d,i(theta) "
    "alone: after the pre-feedback it is a double integrator ddy_i = v_i + w_i with |w_i| <= N, "
    "and from |(y_i, dy_i)| <= r0 it reaches y_i = dy_i = 0 within T^d (in finite time) as long "
    "as the law's output is not cut by the point-foot projection. Nothing is promised about the "
    "phase theta and its rate: once y = 0 the robot moves on its zero dynamics, which the motors "
    "do not act on; they return to the periodic orbit only asymptotically, step after step, at "
    "the rate of the Poincare map's eigenvalue (the restricted map's slope), whatever the gains."
)


@dataclass(frozen=True)
class RabbitScenario:
    """The scenario's settings (they check themselves).

    Attributes
    ----------
    steps : int
        Steps to walk.
    push : bool
        Apply the hip push (the force is used for ``N`` either way).
    push_force_n : tuple of float
        Hip force (F_x, F_z): the paper's, unscaled (RABBIT: 32.0 kg, biped7: 33.4 kg).
    push_start_s, push_duration_s : float
        The paper's window.
    settling_time_s : float
        ``T^d``, shorter than the step (0.8 s).
    r0 : float
        Initial-error radius of the tuning.
    gains : str
        ``"rules"`` (the rules' gains) or ``"certified"`` (the certificate's search:
        the least ``mu2`` whose rigorous bound meets ``T^d``).
    law : str
        ``"implicit"`` (featured), ``"boundary_layer"`` or ``"twisting"``.
    period_s, dt_s : float
        Control period and RK4 step.
    initial_error_rad : float
        Offset added to the four joint angles of the orbit's post-impact state (the pitch
        re-solved so that both feet touch the ground).
    projection : bool
        Use the point-foot projection.
    tol_y_rad, tol_dy_rad_s : float
        Settling tolerances.
    poincare_steps : tuple of float
        Finite-difference steps of the Poincaré Jacobian (one Jacobian each; empty: none),
        in the engine that walks: the hybrid engine's map on the post-impact section, or
        MuJoCo's on the mid-stance section (:class:`twistwalk.hzd.poincare.MujocoSectionMap`).
    poincare_section_phase : float
        MuJoCo's section: ``theta`` at this fraction of the designed step.
    poincare_orbit_tol, poincare_orbit_steps : float, int
        MuJoCo's own orbit: walk (no push) until the section point moves less than the
        tolerance, at most this many steps.
    """

    steps: int = 20
    push: bool = True
    push_force_n: tuple[float, float] = (50.0, 2.5)
    push_start_s: float = 1.08
    push_duration_s: float = 0.07
    settling_time_s: float = 0.4
    r0: float = 0.05
    gains: str = "rules"
    law: str = "implicit"
    period_s: float = 1e-3
    dt_s: float = 2.5e-4
    initial_error_rad: float = 0.01
    projection: bool = True
    tol_y_rad: float = 1e-3
    tol_dy_rad_s: float = 1e-2
    poincare_steps: tuple[float, ...] = field(default=(1e-3, 3e-3))
    poincare_section_phase: float = 0.5
    poincare_orbit_tol: float = 1e-5
    poincare_orbit_steps: int = 40

    def __post_init__(self) -> None:
        if int(self.steps) != self.steps or self.steps < 1:
            raise ParameterError(f"steps={self.steps} must be a positive integer")
        for name in ("settling_time_s", "r0", "period_s", "dt_s", "tol_y_rad", "tol_dy_rad_s"):
            positive(name, getattr(self, name))
        nonnegative("initial_error_rad", self.initial_error_rad)
        if self.gains not in ("rules", "certified"):
            raise ParameterError(f"gains={self.gains!r}: use 'rules' or 'certified'")
        for s in self.poincare_steps:
            positive("poincare_steps", s)
        if not 0.0 < self.poincare_section_phase < 1.0:
            raise ParameterError(
                f"poincare_section_phase={self.poincare_section_phase} must be in (0, 1)"
            )
        positive("poincare_orbit_tol", self.poincare_orbit_tol)
        if int(self.poincare_orbit_steps) != self.poincare_orbit_steps or (
            self.poincare_orbit_steps < 1
        ):
            raise ParameterError(
                f"poincare_orbit_steps={self.poincare_orbit_steps} must be a positive integer"
            )
        HipPush(tuple(self.push_force_n), self.push_start_s, self.push_duration_s)


@dataclass(frozen=True)
class RabbitRun:
    """Everything :func:`run_rabbit` measured.

    Attributes
    ----------
    scenario : RabbitScenario
        The settings.
    gait : HzdGait
        The gait.
    tuning : RabbitTuning
        N, the rules and their certificate.
    mu1, mu2 : float
        The gains used.
    walk : WalkResult
        The run.
    settling : tuple of StepSettling
        Per step.
    poincare : tuple of PoincareResult
        One per finite-difference step.
    summary : dict
        JSON-ready summary.
    files : tuple of Path
        Written files (empty without ``out``).
    """

    scenario: RabbitScenario
    gait: HzdGait
    tuning: RabbitTuning
    mu1: float
    mu2: float
    walk: WalkResult
    settling: tuple[StepSettling, ...]
    poincare: tuple[PoincareResult, ...]
    summary: dict
    files: tuple[Path, ...] = ()

    @property
    def ok(self) -> bool:
        """Walked every step, settled after every impact, Poincaré eigenvalues inside."""
        return bool(self.summary["verdict"]["ok"])

    def report(self) -> str:
        """Return a few lines for the terminal."""
        s, v = self.summary, self.summary["verdict"]
        lines = [
            f"RABBIT, {s['engine']} engine: {s['walk']['completed_steps']}/{self.scenario.steps} "
            f"steps, {'FELL: ' + s['walk']['fall_reason'] if s['walk']['fell'] else 'no fall'}",
            f"gains mu1={self.mu1:.4g} mu2={self.mu2:.4g} ({self.scenario.gains}), "
            f"N={self.tuning.N:.4g} rad/s^2, T^d={self.scenario.settling_time_s} s",
            f"settled within T^d after every impact: {v['settled_every_step']} "
            f"(worst {_seconds(s['settling']['worst_s'])})",
        ]
        for p in self.poincare:
            lines.append(p.summary())
        lines.extend(_poincare_lines(s["poincare_details"]))
        lines.append(PROMISE)
        return "\n".join(lines)


def _seconds(t: float | None) -> str:
    return "never" if t is None else f"{t:.3g} s"


def _check_out(out) -> Path | None:
    if out is None:
        return None
    out = Path(out)
    if out.exists():
        raise OutputDirError(f"--out {str(out)!r} exists; give a new directory (runs are kept)")
    base = out.parent
    while not base.exists() and base != base.parent:
        base = base.parent
    if not base.is_dir() or not os.access(base, os.W_OK | os.X_OK):
        raise OutputDirError(f"--out {str(out)!r} cannot be created under {str(base)!r}")
    return out


def _gait(gait, model) -> HzdGait:
    if gait is None:
        return design_gait(model=model)
    if isinstance(gait, HzdGait):
        return gait
    return HzdGait.load(gait)


def orbit_post_impact_state(gait: HzdGait) -> np.ndarray:
    """Return the designed orbit's post-impact stance state (on the surface at theta+)."""
    vc = VirtualConstraints.of(gait)
    q, dq, _ = vc.surface(gait.theta_plus_rad)
    return np.concatenate([q, dq * np.sqrt(gait.w_plus_rad2_s2)])


def tune_closed_loop(
    stance: StanceModel,
    constraints: VirtualConstraints,
    gains: str,
    settling_time_s: float,
    r0: float,
    design_force_n,
    certificate: bool = True,
) -> tuple[RabbitTuning, float, float]:
    """Tune for the design push: ``(tuning, mu1, mu2)``, the rules' gains or the certificate's.

    ``certificate=False`` skips the rules' certificate in the tuning (campaigns, which
    certify the ``"certified"`` gains only).
    """
    tuning = tune_rabbit(
        stance, constraints, settling_time_s, r0, design_force_n, certificate=certificate
    )
    if gains == "certified":
        cg = certified_gains(tuning.N, r0, settling_time_s)
        return tuning, float(cg.mu1), float(cg.mu2)
    return tuning, float(tuning.rules.mu1), float(tuning.rules.mu2)


def build_closed_loop(
    gait: HzdGait,
    scenario: RabbitScenario,
    model: RabbitModel | None = None,
    *,
    stance: StanceModel | None = None,
    constraints: VirtualConstraints | None = None,
    tuning: tuple[RabbitTuning, float, float] | None = None,
):
    """Tune the gains and build the engine: returns ``(engine, tuning, mu1, mu2)``.

    ``stance``, ``constraints`` (the gait's) and ``tuning`` (a :func:`tune_closed_loop`
    result) may be given to reuse them (a campaign's worker caches them); by default they
    are built, the tuning for ``scenario.push_force_n``.
    """
    model = RabbitModel() if model is None else model
    stance = StanceModel(model) if stance is None else stance
    vc = VirtualConstraints.of(gait) if constraints is None else constraints
    sc = scenario
    if tuning is None:
        tuning = tune_closed_loop(stance, vc, sc.gains, sc.settling_time_s, sc.r0, sc.push_force_n)
    tuned, mu1, mu2 = tuning
    settings = tuned.settings(
        mu1=mu1,
        mu2=mu2,
        period_s=sc.period_s,
        law=sc.law,
        limits=PointFootLimits() if sc.projection else None,
    )
    ctl = OutputController(stance, vc, settings)
    engine = HybridEngine(model, stance, ctl, EngineSettings(dt_s=sc.dt_s))
    return engine, tuned, mu1, mu2


def start_state(engine: HybridEngine, gait: HzdGait, scenario: RabbitScenario) -> np.ndarray:
    """Return the scenario's initial stance state.

    The orbit's post-impact state with the joints off by ``scenario.initial_error_rad``,
    the pitch solved from both feet on the ground.
    """
    x_orbit = orbit_post_impact_state(gait)
    z = np.concatenate([x_orbit[1:5] + scenario.initial_error_rad, x_orbit[5:]])
    return section_state(engine, z, float(x_orbit[0]))


def scenario_push(scenario: RabbitScenario) -> HipPush | None:
    """Return the scenario's hip push, or None if ``scenario.push`` is off."""
    sc = scenario
    return HipPush(tuple(sc.push_force_n), sc.push_start_s, sc.push_duration_s) if sc.push else None


def run_rabbit(
    steps: int = 20,
    push: bool = True,
    engine: str = "hybrid",
    out: str | Path | None = None,
    gait: HzdGait | str | Path | None = None,
    scenario: RabbitScenario | None = None,
) -> RabbitRun:
    """Walk RABBIT under the twisting control of its virtual constraints and measure it.

    Parameters
    ----------
    steps : int
        Steps to walk (overrides ``scenario.steps``).
    push : bool
        Apply the hip push (overrides ``scenario.push``).
    engine : str
        ``"hybrid"`` (:mod:`twistwalk.hzd.simulate`, the reference) or ``"mujoco"``.
    out : path-like, optional
        New directory for ``summary.json``, the figures and ``run.npz`` (an existing one is refused,
        before any work).
    gait : HzdGait or path-like, optional
        The gait (an ``.npz`` of :meth:`HzdGait.save`); None designs the default one
        (about 30 s).
    scenario : RabbitScenario, optional
        The other settings.

    Returns
    -------
    RabbitRun
        The measurements; ``run.ok`` is the verdict.

    Raises
    ------
    OutputDirError
        If ``out`` exists or cannot be created.
    ParameterError
        On an unknown engine or bad settings.
    """
    if engine not in ENGINES:
        raise ParameterError(f"engine={engine!r} is unknown; use one of {ENGINES}")
    out_dir = _check_out(out)
    base = RabbitScenario() if scenario is None else scenario
    sc = RabbitScenario(**{**asdict(base), "steps": int(steps), "push": bool(push)})
    model = RabbitModel()
    gait = _gait(gait, model)
    eng, tuning, mu1, mu2 = build_closed_loop(gait, sc, model)
    x_orbit = orbit_post_impact_state(gait)
    x0, hip_push = start_state(eng, gait, sc), scenario_push(sc)
    if engine == "mujoco":
        from twistwalk.hzd.mujoco_engine import run_mujoco  # lazy: optional dependency

        walk = run_mujoco(eng, x0, sc.steps, hip_push)
    else:
        walk = eng.run(x0, sc.steps, hip_push)
    settling = walk_settling(walk, sc.settling_time_s, sc.tol_y_rad, sc.tol_dy_rad_s)
    poinc, details = _poincare(engine, eng, x_orbit, sc)
    summary = _summary(engine, sc, gait, tuning, mu1, mu2, walk, settling, poinc)
    summary["poincare_details"] = details
    run = RabbitRun(sc, gait, tuning, mu1, mu2, walk, settling, poinc, summary)
    if out_dir is not None:
        files = _write(out_dir, run)
        run = RabbitRun(sc, gait, tuning, mu1, mu2, walk, settling, poinc, summary, files)
    return run


def _poincare(engine: str, eng: HybridEngine, x_orbit, sc: RabbitScenario):
    """Return the Jacobians of the walking engine's Poincaré map and their details.

    The hybrid engine: on the post-impact section at the designed orbit (one Newton step).
    MuJoCo: its own orbit first (walked without the push on the mid-stance section), then
    the Jacobians there. A fall inside the map is reported in ``details["error"]`` (and the
    verdict is then not ok), not raised.
    """
    t_wall = time.perf_counter()
    details: dict = {"engine": engine, "error": None, "fd_steps": list(sc.poincare_steps)}
    results: list[PoincareResult] = []
    if not sc.poincare_steps:
        return (), details
    n_dims = 9  # a column per coordinate, two runs each, and the Newton step's check
    try:
        if engine == "mujoco":
            results = _mujoco_poincare(eng, x_orbit, sc, details)
            runs = details["orbit"]["steps_walked"] + 1 + (2 * n_dims + 1) * len(results)
        else:
            results = [poincare_jacobian(eng, x_orbit, step=s) for s in sc.poincare_steps]
            runs = (2 * n_dims + 2) * len(results)
    except SimulationError as exc:
        details["error"], runs = str(exc), None
    details["section"] = results[0].section if results else None
    details["map_evaluations"] = runs
    details["wall_s"] = time.perf_counter() - t_wall
    details["step_agreement"] = _agreement(results)
    return tuple(results), details


def _mujoco_poincare(eng, x_orbit, sc, details: dict) -> list:
    smap = MujocoSectionMap(eng, sc.poincare_section_phase)
    orbit = find_mujoco_orbit(smap, x_orbit, sc.poincare_orbit_tol, sc.poincare_orbit_steps)
    base = orbit.section
    p0 = smap(base, base.z)
    details["orbit"] = {
        "start": "the designed orbit's post-impact state, no push, no initial error",
        "steps_walked": len(orbit.residuals),
        "section_residuals": list(orbit.residuals),
        "step_durations_s": list(orbit.step_durations_s),
        "fixed_point_residual_lifted": float(np.max(np.abs(p0 - base.z))),
        "section_point_z": [float(v) for v in base.z],
        "theta_dot_rad_s": float(THETA_ROW @ base.z[4:]),
    }
    return [mujoco_poincare_jacobian(smap, base, s, p0) for s in sc.poincare_steps]


def _agreement(results) -> dict | None:
    """How the Jacobians of the different finite-difference steps agree."""
    if len(results) < 2:
        return None
    radii = [p.spectral_radius for p in results]
    ref = results[0]
    return {
        "spectral_radii": radii,
        "spectral_radius_spread": float(max(radii) - min(radii)),
        "eigenvalue_difference_max": float(
            max(np.max(np.abs(p.eigenvalues - ref.eigenvalues)) for p in results[1:])
        ),
        "jacobian_difference_max": float(
            max(np.max(np.abs(p.jacobian - ref.jacobian)) for p in results[1:])
        ),
    }


def _poincare_lines(details: dict) -> list[str]:
    """Return the report's lines about the map, besides the eigenvalues."""
    lines = []
    orbit = details.get("orbit")
    if orbit is not None:
        lines.append(
            f"MuJoCo's own orbit: {orbit['steps_walked']} steps walked without the push, the "
            f"section point moved {orbit['section_residuals'][-1]:.2e} in the last one; "
            f"step {orbit['step_durations_s'][-1]:.3f} s, theta_dot at the section "
            f"{orbit['theta_dot_rad_s']:.4f} rad/s; |P(z) - z| = "
            f"{orbit['fixed_point_residual_lifted']:.2e} at the lifted point"
        )
    agree = details.get("step_agreement")
    if agree is not None:
        radii = ", ".join(f"{r:.4f}" for r in agree["spectral_radii"])
        lines.append(
            f"finite-difference steps {details['fd_steps']}: spectral radii {radii} "
            f"(eigenvalues differ by at most {agree['eigenvalue_difference_max']:.2e})"
        )
    if details.get("error"):
        lines.append(f"Poincaré map NOT computed: {details['error']}")
    if details["fd_steps"] and details["map_evaluations"] is not None:
        lines.append(
            f"Poincaré map cost: {details['map_evaluations']} one-step runs, "
            f"{details['wall_s']:.0f} s of wall time"
        )
    return lines


def _walk_numbers(walk: WalkResult) -> dict:
    logs = [s for s in walk.steps if len(s.t_s)]
    F = np.vstack([s.reaction_n for s in logs])
    status = np.concatenate([s.projection_status for s in logs])
    loaded = F[:, 1] > 1.0  # MuJoCo: the landing foot carries nothing at its first sample
    return {
        "completed_steps": walk.completed_steps,
        "fell": walk.fell,
        "fall_reason": walk.fall_reason,
        "duration_s": float(walk.steps[-1].end_s),
        "stance_foot_advance_m": float(walk.steps[-1].stance_x_m - walk.steps[0].stance_x_m),
        "step_durations_s": [float(s.duration_s) for s in walk.steps],
        # the hybrid engine: the post-impact rate; MuJoCo: the rate at the touchdown sample,
        # before the soft contact has resolved the landing (not a post-impact value)
        "theta_dot_at_step_start_rad_s": [float(THETA_ROW @ s.x[0, 5:]) for s in logs],
        "normal_force_min_n": float(F[:, 1].min()),
        "friction_ratio_max": float(np.max(np.abs(F[loaded, 0] / F[loaded, 1]))),
        "unloaded_stance_samples": int(np.sum(~loaded)),
        "torque_max_n_m": float(max(np.abs(s.torque_n_m).max() for s in logs)),
        "projection_active_fraction": float(np.mean(status != 0)),
        "projection_infeasible_samples": int(np.sum(status == 2)),
    }


def _summary(engine, sc, gait, tuning, mu1, mu2, walk, settling, poinc) -> dict:
    times = [t for s in settling for t in s.settling_time_s]
    worst = None if any(np.isnan(times)) else float(np.max(times))
    settled = all(s.within_target for s in settling) and len(settling) == sc.steps
    walked = (not walk.fell) and walk.completed_steps == sc.steps
    stable = bool(poinc) and all(p.stable for p in poinc)
    cert = tuning.certificate
    return {
        "robot": "rabbit",
        "engine": engine,
        "scenario": asdict(sc),
        "gait": {
            "speed_m_s": gait.speed_m_s,
            "step_length_m": gait.step_length_m,
            "step_time_s": gait.step_time_s,
            "restricted_poincare_eigenvalue": gait.poincare_eigenvalue,
            "friction_ratio_required": gait.friction_ratio_required,
        },
        "tuning": {
            "N_rad_s2": tuning.N,
            "N_per_output_rad_s2": [float(v) for v in tuning.N_per_output],
            "N_source": "sup over the orbit of max_i |(H M^-1 J_hip^T F_push)_i|",
            "rules_mu1": float(tuning.rules.mu1),
            "rules_mu2": float(tuning.rules.mu2),
            "rules_binding": list(tuning.rules.binding),
            "mu1": mu1,
            "mu2": mu2,
            "gains": sc.gains,
            "certificate_bound_s": None if cert is None else float(cert.bound.bound_s),
            "certificate_verdict": None if cert is None else cert.verdict,
        },
        "walk": _walk_numbers(walk),
        "settling": {
            "steps": [s.as_dict() for s in settling],
            "worst_s": worst,
            "target_s": sc.settling_time_s,
        },
        "poincare": [p.as_dict() for p in poinc],
        "poincare_engine": engine,
        "verdict": {
            "walked": walked,
            "settled_every_step": settled,
            "poincare_all_inside_unit_circle": stable,
            "ok": walked and settled and stable,
        },
        "promise": PROMISE,
    }


def _write(out_dir: Path, run: RabbitRun) -> tuple[Path, ...]:
    from twistwalk.hzd.plots import plot_outputs, plot_phase_portrait
    from twistwalk.hzd.view import run_arrays, write_run_file

    out_dir.mkdir(parents=True)
    summary = out_dir / "summary.json"
    summary.write_text(json.dumps(run.summary, indent=2, default=_json_default))
    tr = [(s.x[:, :5] @ THETA_ROW, s.x[:, 5:] @ THETA_ROW) for s in run.walk.steps if len(s.t_s)]
    portrait = plot_phase_portrait(
        run.gait, out_dir / "phase_portrait.png", tr, transient_label="closed-loop steps"
    )
    outputs = plot_outputs(run.walk.steps, run.scenario.settling_time_s, out_dir / "outputs.png")
    sc = run.scenario
    push = HipPush(tuple(sc.push_force_n), sc.push_start_s, sc.push_duration_s)
    arrays = run_arrays(run.walk, RabbitModel(), push, sc.push, run.summary["engine"])
    replay = write_run_file(out_dir / "run.npz", arrays)
    return (summary, portrait, outputs, replay)


def _json_default(obj):
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def main(argv: list[str] | None = None) -> int:
    """``python -m twistwalk.hzd.scenario``: run the scenario, print the report, exit 0 if ok."""
    import argparse

    ap = argparse.ArgumentParser(prog="python -m twistwalk.hzd.scenario", description=__doc__)
    ap.add_argument("--steps", type=int, default=20, help="steps to walk")
    ap.add_argument("--no-push", action="store_true", help="walk without the hip push")
    ap.add_argument("--engine", choices=ENGINES, default="hybrid", help="simulator")
    ap.add_argument("--out", type=Path, default=None, help="new directory for the results")
    ap.add_argument("--gait", type=Path, default=None, help="HZD gait .npz (default: design)")
    ap.add_argument("--no-poincare", action="store_true", help="skip the Poincaré Jacobians")
    args = ap.parse_args(argv)
    sc = RabbitScenario(poincare_steps=() if args.no_poincare else (1e-3, 3e-3))
    run = run_rabbit(args.steps, not args.no_push, args.engine, args.out, args.gait, sc)
    print(run.report())
    for f in run.files:
        print(f"wrote {f}")
    return 0 if run.ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
