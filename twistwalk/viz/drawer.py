"""Drawing a run's figures in worker processes: :class:`FigureDrawer`.

A light module (numpy and the standard library; matplotlib only in the workers), so
that ``twistwalk simulate`` forks the workers before it imports the simulation's
stack: they import matplotlib and warm up on the other core meanwhile, and what they
unpickle (this module's functions, arrays, a robot's declaration) needs nothing the
parent imported later. :mod:`twistwalk.pipeline.outputs` re-exports the names.
"""

from __future__ import annotations

import io
from collections.abc import Mapping
from typing import Any

import numpy as np

__all__ = ["FigureDrawer", "figure_jobs"]

#: The figures in the order they are sent to the workers: the longest first, so that
#: the workers end together (measured on the featured run).
_LONGEST_FIRST = (
    "phase_portraits.png", "torques.png", "convergence_joint1.png", "feet_velocities.png",
    "contact_forces.png", "stick_diagram.png", "feet_heights.png",
)  # fmt: skip

Job = tuple[str, Mapping[str, np.ndarray], dict]


def figure_jobs(result: Any, robot: Any = None) -> list[Job]:
    """Return the figures of a run: ``(name, the arrays it reads, keyword arguments)`` each.

    ``result``: a :class:`~twistwalk.pipeline.scenario.ScenarioResult` (its ``summary``,
    ``options`` and ``run``); ``robot``: the robot's description or declaration (None:
    the default robot's, :func:`twistwalk.robots.get_robot`).
    """
    from twistwalk.viz.plots import FIGURE_KEYS, FIGURES

    jobs = []
    for name in sorted(FIGURES, key=lambda n: _LONGEST_FIRST.index(n)):
        kwargs: dict[str, Any] = {}
        if name in ("stick_diagram.png", "phase_portraits.png"):
            kwargs = {"fall_time_s": result.summary["fall_time_s"]}
        if name == "convergence_joint1.png":
            kwargs = {
                "tolerance_settling_s": result.summary["tolerance_settling_s"],
                "tol_q_rad": result.summary["tol_q_rad"],
                "tol_v_rad_s": result.summary["tol_v_rad_s"],
                "epsilon": result.options.boundary_layer
                if result.summary["layer_left_any"] is not None
                else None,
            }
        if robot is not None:
            kwargs["robot"] = robot
        # the figures show the run up to the sample that detected a fall (the metrics' part)
        arrays = {key: np.asarray(result.run[key]) for key in FIGURE_KEYS[name]}
        jobs.append((name, arrays, kwargs))
    return jobs


def _draw_png(job: Job) -> bytes:
    """Draw one figure job; return its PNG bytes."""
    from twistwalk.viz.plots import FIGURES

    name, arrays, kwargs = job
    buf = io.BytesIO()
    FIGURES[name](arrays, buf, **kwargs)
    return buf.getvalue()


def _warm_up_jobs() -> list[Job]:
    """Return a small figure job: matplotlib imported, its fonts, mathtext and legends used."""
    t = np.linspace(0.0, 1.0, 8)
    wave = np.exp(-np.outer(t, np.arange(1, 7)))
    arrays = {"time_s": t, "e1": wave, "e2": wave, "impact_times_s": np.array([0.5]),
              "external_force_world_N": np.zeros((8, 2))}  # fmt: skip
    return [("convergence_joint1.png", arrays, {"epsilon": 0.1})]


#: The worker's share of the cores (a semaphore), set by :func:`_start_worker`.
_SLOTS: Any = None


def _start_worker(slots: Any, warm_up: bool) -> None:
    """Start a figure worker: keep ``slots``, draw :func:`_warm_up_jobs` in one (``warm_up``).

    The warm-up imports matplotlib and uses its fonts, mathtext and legends while the
    runs simulate. A failure in it is ignored (a failing initializer would make the
    pool start workers forever); the same failure shows in the figure jobs.
    """
    global _SLOTS
    _SLOTS = slots
    if not warm_up:
        return
    with slots:
        try:
            for job in _warm_up_jobs():
                _draw_png(job)
        except Exception:  # noqa: BLE001 - a warm-up only, see above
            return


def _draw_png_in_slot(job: Job) -> bytes:
    """Draw one figure job in a worker, in one of the slots (:class:`FigureDrawer`)."""
    with _SLOTS:
        return _draw_png(job)


def _cores() -> int:
    import os

    return os.cpu_count() or 1


class FigureDrawer:
    """Draw the figures of runs in worker processes, from the moment each run is done.

    Made before the simulations, it forks one worker per core (Linux ``fork``),
    which import matplotlib and draw a small figure meanwhile (``warm_up``). Until
    this process waits for the figures (:meth:`pngs`) it keeps one core: one
    worker fewer draws at a time (on 2 cores, the simulation keeps its own).
    :meth:`submit` sends a run's figure jobs (only the arrays each figure reads,
    the longest figures first) and :meth:`pngs` waits for their PNG bytes. Without
    ``fork`` or with one core no worker is started: :meth:`pngs` draws them here.
    The bytes are the same either way (the same code draws them). Use it as a
    context manager (the workers end with it).
    """

    def __init__(self, workers: int | None = None, warm_up: bool = True) -> None:
        import multiprocessing as mp

        n = _cores() if workers is None else int(workers)
        self._pool = self._held = None
        if n >= 2 and "fork" in mp.get_all_start_methods():
            ctx = mp.get_context("fork")
            slots = ctx.BoundedSemaphore(n)
            slots.acquire()  # this process's core, until it waits for the figures
            self._held = slots
            self._pool = ctx.Pool(n, initializer=_start_worker, initargs=(slots, warm_up))
        self._jobs: dict[str, list[tuple[str, Any]]] = {}

    def _release(self) -> None:
        """Give this process's slot to the workers (it waits for them now)."""
        if self._held is not None:
            self._held.release()
            self._held = None

    @property
    def parallel(self) -> bool:
        """Whether worker processes draw the figures."""
        return self._pool is not None

    def submitted(self, key: str) -> bool:
        """Whether the figures of run ``key`` were submitted."""
        return key in self._jobs

    def submit(self, key: str, result: Any, robot: Any = None) -> None:
        """Start drawing the figures of ``result`` (run ``key``; submitted once).

        ``robot``: the run's robot description or declaration (:func:`figure_jobs`).
        """
        jobs = figure_jobs(result, robot)
        if self._pool is None:
            self._jobs[key] = [(job[0], job) for job in jobs]
        else:
            self._jobs[key] = [
                (job[0], self._pool.apply_async(_draw_png_in_slot, (job,))) for job in jobs
            ]

    def pngs(self, key: str) -> dict[str, bytes]:
        """Wait for the figures of run ``key``; their PNG bytes by file name (FIGURES order)."""
        from twistwalk.viz.plots import FIGURES

        self._release()
        done = {
            name: _draw_png(job) if self._pool is None else job.get()
            for name, job in self._jobs.pop(key)
        }
        return {name: done[name] for name in FIGURES}

    def close(self) -> None:
        """End the workers (at once: a job still running is dropped)."""
        self._release()
        if self._pool is not None:
            self._pool.terminate()
            self._pool.join()
            self._pool = None

    def __enter__(self) -> FigureDrawer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
