"""The commands for RABBIT (``--robot rabbit``): the HZD gait, the pushed walk, its 3D view."""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path

__all__ = ["optimize_rabbit", "simulate_rabbit", "view_rabbit"]


def optimize_rabbit(args: argparse.Namespace) -> int:
    """``twistwalk optimize --robot rabbit``: design the HZD gait, verify it, write ``--out``.

    Prints J, the speed, the step length, the required friction ratio, the
    independent periodicity check and the restricted Poincaré eigenvalue. Exit 1
    (an :class:`~twistwalk.errors.InfeasibleGaitError`) when the gait is not found,
    and when the verified orbit is not stable (|λ| >= 1) nothing is written.
    """
    from twistwalk.errors import InfeasibleGaitError
    from twistwalk.hzd.design import design_gait
    from twistwalk.hzd.gait import HzdProblem
    from twistwalk.output_paths import check_output_file

    out = Path(args.out)
    if out.suffix != ".npz":
        out = out.with_name(out.name + ".npz")
    check_output_file(out)
    figure = out.with_name(out.stem + "_phase.png") if args.plot else None
    if figure is not None:
        check_output_file(figure, "--plot")
    changes = {"speed_m_s": args.speed, "intervals": args.intervals}
    problem = HzdProblem(**{k: v for k, v in changes.items() if v is not None})
    if not args.quiet:
        print(f"twistwalk optimize --robot rabbit: solving the HZD gait ({problem.intervals} "
              "intervals) ...", file=sys.stderr)  # fmt: skip
    gait = design_gait(problem)
    if not abs(gait.poincare_eigenvalue) < 1.0:
        raise InfeasibleGaitError(
            f"optimize --robot rabbit: the verified orbit is not stable (restricted Poincare "
            f"eigenvalue {gait.poincare_eigenvalue:.4f}); nothing written to {str(out)!r}",
            status="unstable",
            violated="poincare_eigenvalue",
        )
    _save_atomically(gait, out)
    if figure is not None:
        _phase_figure(gait, figure)
    if args.json:
        print(json.dumps(_gait_json(gait, out), indent=2))
    else:
        print(gait.summary())
        print(f"|lambda| < 1: the orbit is stable.  wrote {out}")
    return 0


def _save_atomically(gait: object, out: Path) -> None:
    """Write the gait beside ``out`` and rename: a failed write leaves ``out`` as it was."""
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(suffix=".npz", dir=out.parent, prefix=f".{out.stem}.")
    os.close(fd)
    try:
        gait.save(tmp)  # type: ignore[attr-defined]
        os.replace(tmp, out)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def _phase_figure(gait: object, path: Path) -> None:
    from twistwalk.hzd.plots import plot_phase_portrait

    plot_phase_portrait(gait, path)  # type: ignore[arg-type]


def _gait_json(gait: object, out: Path) -> dict[str, object]:
    keys = (
        "cost_n2_m_s", "speed_m_s", "step_length_m", "step_time_s", "friction_ratio_required",
        "friction_ratio_step", "friction_ratio_impact", "normal_force_min_n", "torque_max_n_m",
        "periodicity_error", "periodicity_error_design", "poincare_eigenvalue",
        "poincare_eigenvalue_design",
    )  # fmt: skip
    return {"robot": "rabbit", "out": str(out), **{k: float(getattr(gait, k)) for k in keys}}


#: Where ``simulate --robot rabbit`` writes when ``--out`` is not given.
RABBIT_OUT = "runs/rabbit"


def simulate_rabbit(args: argparse.Namespace) -> int:
    """``twistwalk simulate --robot rabbit``: the pushed walk under twisting control of y.

    ``--engine twistwalk`` (the default) runs RABBIT's own reference engine, the rigid
    hybrid model (:mod:`twistwalk.hzd.simulate`); ``--engine mujoco`` runs MuJoCo. The
    flags not given keep RABBIT's scenario defaults (:class:`~twistwalk.hzd.scenario.
    RabbitScenario`: T^d = 0.4 s, 0.01 rad initial error), not biped7's. The closed-loop
    Poincaré map is the walking engine's (MuJoCo's on a mid-stance section, at MuJoCo's
    own orbit). Exit 3 when the robot fell, 0 otherwise, in both engines: a walk that does
    not settle or a map with an eigenvalue outside the unit circle is a verdict, printed
    ("verdict: NOT ok (...)") and in ``summary.json`` (``verdict.ok``), not an exit code.
    """
    from dataclasses import replace

    from twistwalk.cli.common import ExitCode, _number
    from twistwalk.cli.robots import flags_given
    from twistwalk.errors import ParameterError
    from twistwalk.hzd.scenario import RabbitScenario, run_rabbit

    given = flags_given(args)
    out = args.out if "out" in given else RABBIT_OUT
    steps = _number("--steps", args.steps)
    if steps != int(steps) or steps < 1:
        raise ParameterError(f"--steps {args.steps!r} must be a whole number >= 1")
    changes: dict[str, object] = {"gains": "certified" if args.certified else "rules"}
    if "settling_time" in given:
        changes["settling_time_s"] = _number("--settling-time", args.settling_time)
    if "initial_error" in given:
        changes["initial_error_rad"] = _number("--initial-error", args.initial_error)
    scenario = replace(RabbitScenario(), **changes)
    engine = "mujoco" if args.engine == "mujoco" else "hybrid"
    run = run_rabbit(steps=int(steps), push=not args.no_push, engine=engine, out=out,
                     gait=args.reference, scenario=scenario)  # fmt: skip
    if args.json:
        print(json.dumps(run.summary, indent=2, default=float))
    else:
        print(run.report())
        print(_certificate_line(run))
        print(_verdict_line(run))
        print(f"wrote {out}")
    return int(ExitCode.FELL_OR_NOT_CERTIFIED if run.walk.fell else ExitCode.OK)


def _verdict_line(run: object) -> str:
    """One line: the verdict and what failed."""
    v = run.summary["verdict"]  # type: ignore[attr-defined]
    parts = {
        "walked": "walked every step",
        "settled_every_step": "settled within T^d after every impact",
        "poincare_all_inside_unit_circle": "Poincaré eigenvalues all inside the unit circle",
    }
    failed = [text for key, text in parts.items() if not v[key]]
    if not failed:
        return "verdict: ok (" + "; ".join(parts.values()) + ")"
    return "verdict: NOT ok (not: " + "; ".join(failed) + ")"


def _certificate_line(run: object) -> str:
    """Say whether the rules' gains are certified for T^d (the rigorous bound)."""
    tuning = run.summary["tuning"]  # type: ignore[attr-defined]
    bound = tuning["certificate_bound_s"]
    td = run.scenario.settling_time_s  # type: ignore[attr-defined]
    if bound is None:
        return "certificate of the rules' gains: not evaluated"
    used = "these gains" if tuning["gains"] == "rules" else "the rules' gains (not used here)"
    met = bound <= td
    return (
        f"certificate of {used}: {'PASS' if met else 'FAIL'}, rigorous worst case {bound:.3g} s "
        f"against T^d = {td} s" + ("" if met else "; --certified takes gains that meet it")
    )


def view_rabbit(args: argparse.Namespace) -> int:
    """``twistwalk view --robot rabbit DIR``: RABBIT's walk in Meshcat, or ``--html FILE``.

    DIR is a run written by ``simulate --robot rabbit --out DIR`` (its ``run.npz``); a
    biped7 run or a missing directory is refused in one line. With ``--html`` the
    self-contained animated page is written and the command exits; otherwise a Meshcat
    server is started, its URL printed, and it serves until Ctrl-C.
    """
    from twistwalk.errors import ParameterError
    from twistwalk.hzd.view import export_rabbit_html, load_rabbit_run

    if args.run_dir is None:
        raise ParameterError("view --robot rabbit needs DIR, a run of 'simulate --robot rabbit'")
    for name in ("speed", "fps"):
        if not getattr(args, name) > 0:
            raise ParameterError(f"--{name} {getattr(args, name)} must be > 0")
    motion = load_rabbit_run(args.run_dir)
    steps = len(motion.stance_foot_x_m)
    what = f"RABBIT run {args.run_dir} ({motion.engine} engine, {steps} steps)"
    if args.html is not None:
        res = export_rabbit_html(motion, args.html, fps=args.fps, speed=args.speed)
        print(
            f"wrote {res.path}: {what}, {res.scene.n_frames} frames at {args.fps:g} fps, "
            f"{res.size_bytes / 1e6:.2f} MB in {res.seconds:.1f} s",
            flush=True,
        )
        return 0
    return _serve_rabbit(args, motion, what)


def _serve_rabbit(args: argparse.Namespace, motion: object, what: str) -> int:
    """Show ``motion`` on a live Meshcat server until Ctrl-C (or SIGTERM)."""
    from twistwalk.cli.view import serve_until_stopped
    from twistwalk.hzd.view import build_rabbit_scene
    from twistwalk.viz import MeshcatView

    with MeshcatView(host=args.host) as view:
        for port in view.server.skipped_web_ports:
            print(f"port {port} is in use; trying the next one", flush=True)
        with view._answering():  # a silent server: one line, not a ZMQ traceback
            scene = build_rabbit_scene(view.vis, motion, fps=args.fps, speed=args.speed)
        print(f"{what}: {scene.n_frames} frames, {scene.animation_duration_s:.2f} s", flush=True)
        serve_until_stopped(view, open_browser=not args.no_open)
    return 0
