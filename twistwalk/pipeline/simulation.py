"""The scenario's simulation: the engine, the progress bar, the run cut at the walk's end.

:data:`ENGINES` and :func:`make_simulator` (the own simulator or MuJoCo, with
:func:`mujoco_options`), ``_Progress`` (the simulated time on a stream) and
``_end_of_walk`` (the run cut before the impact after the requested ones, with
``_cut_record`` and ``_cut_sim``; :data:`POST_FALL_S`). Re-exported by
:mod:`twistwalk.pipeline.scenario`.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import TYPE_CHECKING, Any

import numpy as np

from twistwalk.sim.stepper import Simulator

if TYPE_CHECKING:
    from twistwalk.model.biped import Biped
    from twistwalk.pipeline.records import RunRecord
    from twistwalk.pipeline.scenario import ScenarioOptions
    from twistwalk.sim.events import FallDetector
    from twistwalk.sim.result import SimResult

__all__ = ["COMPLIANT_ENGINES", "ENGINES", "POST_FALL_S", "make_simulator", "mujoco_options"]

#: The simulation engines of :attr:`ScenarioOptions.engine`: the own simulator, MuJoCo.
ENGINES: tuple[str, ...] = ("twistwalk", "mujoco")
#: The engines whose contact is compliant (it has a time constant: MuJoCo's ``solref``);
#: the own engine's contact is rigid (complementarity, solved by PGS).
COMPLIANT_ENGINES: frozenset[str] = frozenset({"mujoco"})


class _Progress:
    """Progress of the simulated time on ``stream``: a tqdm bar on a terminal, else lines.

    Not a terminal (a file, a pipe): one plain line per tenth of the run, no
    carriage returns. :meth:`close` ends the bar (with the time of a fall) so
    that the next message starts on its own line. It acts every
    :attr:`every_n_steps` steps only (the own engine's compiled loop calls it there).
    """

    every_n_steps = 50

    def __init__(self, total_s: float, stream: Any) -> None:
        self.total_s, self.stream = total_s, stream
        self.tty = bool(getattr(stream, "isatty", lambda: False)())
        self.last = 0.0
        self.bar = None
        if self.tty:
            from tqdm import tqdm

            self.bar = tqdm(
                total=round(total_s, 3), file=stream, unit="s", leave=True,
                desc="  simulating", bar_format="{desc} {bar} {n:.2f}/{total:.2f} s "
                "[{elapsed}<{remaining}]{postfix}",
            )  # fmt: skip

    def __call__(self, step: int, t_s: float, q9: np.ndarray, v9: np.ndarray) -> None:
        if step % self.every_n_steps:
            return
        if self.bar is not None:
            self.bar.update(round(t_s - self.last, 6))
            self.last = t_s
        elif t_s - self.last >= 0.1 * self.total_s - 1e-12:
            self.last = t_s
            self.stream.write(f"  simulating: t = {t_s:.2f} / {self.total_s:.2f} s\n")
            self.stream.flush()

    def close(self, end_s: float, fall_time_s: float | None = None) -> None:
        """End the progress at ``end_s`` (a fall: said on the same line, then a new line)."""
        tail = "" if fall_time_s is None else (
            f" (fell at t = {fall_time_s:.3f} s; simulated on to show the fall)"
        )  # fmt: skip
        if self.bar is not None:
            if tail:
                self.bar.set_postfix_str(tail.strip(" ()"), refresh=False)
            self.bar.update(round(end_s - self.last, 6))
            self.bar.close()
        else:
            self.stream.write(f"  simulating: done, t = {end_s:.2f} / {self.total_s:.2f} s{tail}\n")
        self.stream.flush()


def mujoco_options(options: ScenarioOptions) -> Any:
    """Return the :class:`~twistwalk.sim.mujoco_engine.MujocoOptions` of the scenario."""
    from twistwalk.sim.mujoco_engine import MujocoOptions

    return MujocoOptions(
        timeconst_s=options.mj_timeconst_s,
        dampratio=options.mj_dampratio,
        friction_coefficient=options.friction_coefficient,
        sphere_radius_m=options.mj_sphere_radius_m,
        solver=options.mj_solver,
        cone=options.mj_cone,
        integrator=options.mj_integrator,
        start_depth_m=options.mj_start_depth_m,
    )


def make_simulator(
    sim_biped: Biped, options: ScenarioOptions, fall_detector: FallDetector | None
) -> Any:
    """Return the scenario's engine: the own :class:`Simulator` or a ``MujocoSimulator``.

    Both have ``run(q9, v9, duration_s, controller, pushes, on_step=, post_fall_s=)``
    returning a :class:`~twistwalk.sim.result.SimResult`, and the same fall checks.
    """
    if options.engine == "mujoco":
        from twistwalk.sim.mujoco_engine import MujocoSimulator

        return MujocoSimulator(
            sim_biped, options.dt_s, mujoco_options(options), fall_detector=fall_detector
        )
    return Simulator(
        sim_biped,
        dt_s=options.dt_s,
        friction_coefficient=options.friction_coefficient,
        fall_detector=fall_detector,
    )


#: Time simulated after a detected fall (s) so that the fall can be seen (``run.npz``
#: marks these samples ``post_fall``; no metric counts them).
POST_FALL_S = 0.5


def _cut_record(run: RunRecord, m: int) -> RunRecord:
    """Return the first ``m`` calls of ``run`` (the impacts and scuffs up to them)."""
    from twistwalk.pipeline.records import _PER_CALL_SHAPES

    if m >= run.calls:
        return run
    t_end = float(run.time_s[m - 1]) + 1e-12
    cut = {name: getattr(run, name)[:m] for name in _PER_CALL_SHAPES}
    cut["impact_times_s"] = run.impact_times_s[run.impact_times_s <= t_end]
    cut["scuff_times_s"] = run.scuff_times_s[run.scuff_times_s <= t_end]
    return replace(run, **cut)


def _cut_sim(res: SimResult, steps: int) -> SimResult:
    """Return the first ``steps`` steps of ``res`` (states: ``steps + 1``)."""
    import dataclasses

    n = res.torque_Nm.shape[0]
    if steps >= n:
        return res
    cut = {}
    for f in dataclasses.fields(res):
        v = getattr(res, f.name)
        if isinstance(v, np.ndarray) and v.ndim >= 1 and v.shape[0] in (n, n + 1):
            cut[f.name] = v[: steps + (v.shape[0] - n)]
    return replace(res, **cut)


def _end_of_walk(run: RunRecord, sim: SimResult, options: ScenarioOptions) -> tuple[Any, Any]:
    """Cut the run before the impact after the requested ones (the walk asked for ends there).

    ``options.steps`` impacts and the settling window after the last one are
    the walk; an impact ending that window ends the run: its sample, the call
    before it (whose time step holds the landing impulse, as
    :func:`~twistwalk.pipeline.analysis.stance_zmp_margin_m` says) and anything
    later, a fall included, are not part of the walk.
    """
    impacts = np.asarray(run.impact_times_s)
    if impacts.size <= options.steps:
        return run, sim
    t_stop = float(impacts[options.steps])
    if sim.fell and sim.fall_time_s <= t_stop:
        return run, sim
    m = int(round((t_stop - float(run.time_s[0])) / options.dt_s)) - 1
    cut_sim = _cut_sim(sim, m)
    if cut_sim.fell:
        cut_sim = replace(cut_sim, fell=False, fall_reason="", fall_time_s=math.nan)
    return _cut_record(run, m), cut_sim
