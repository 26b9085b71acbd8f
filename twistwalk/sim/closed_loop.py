"""The compiled closed loop of a :class:`~twistwalk.sim.stepper.Simulator` run: ``CompiledLoop``.

When the controller is a :class:`~twistwalk.control.compiled.CompiledWalkingController`
and the fall checks and forces are the standard ones, :meth:`Simulator.run
<twistwalk.sim.stepper.Simulator.run>` hands chunks of steps to one compiled call
(:func:`twistwalk.sim._kernels.closed_loop.closed_loop`) and takes back, through its
per-step Python path, only the steps with an event. :meth:`CompiledLoop.plan` decides
(and records why not in ``SimResult.metadata["loop"]``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from twistwalk.control.compiled import CompiledWalkingController
from twistwalk.errors import SimulationError
from twistwalk.sim._kernels.closed_loop import EV_PROJECT, EV_PYTHON, EV_STATUS, closed_loop
from twistwalk.sim.contact_state import _compiled_entry

if TYPE_CHECKING:
    from twistwalk.sim.stepper import _Run

__all__ = ["CompiledLoop"]


def _why_not(run: _Run, on_step: Callable[..., object] | None) -> str | None:
    """Why the run cannot take the compiled loop (None: it can)."""
    sim, ctl = run.sim, run.controller
    if not sim.compiled_loop:
        return "Simulator.compiled_loop is False"
    if run.kernel is None:
        return f"contact_method={sim.contact_method!r} (the compiled loop is the PGS step's)"
    if not (
        isinstance(ctl, CompiledWalkingController)
        and type(ctl).__call__ is CompiledWalkingController.__call__
    ):
        return f"the controller is a {type(ctl).__name__}, not a CompiledWalkingController"
    check = run.user_check
    if check is not None:
        inner = getattr(run.detector, "check", None)
        if getattr(inner, "stance_foot_tip_rad", None) is None or inner.ctl is not ctl:
            return "a user fall check (FallDetector.check) other than the stance-foot check"
        if not set(sim.biped.robot.contact_frames) <= set(sim.contact_frames):
            return "the stance-foot check needs the four foot corners as contacts"
    every = getattr(on_step, "every_n_steps", None) if on_step is not None else None
    if on_step is not None and not (isinstance(every, int) and every >= 1):
        return "an on_step callback without an every_n_steps attribute"
    return None


class CompiledLoop:
    """The compiled chunks of one run (module docstring).

    ``advance(k, on_step)`` runs from step ``k`` until a step Python must take (or the
    run's end) and returns ``(k, ended)``: ``ended`` when a failed step ended a
    post-fall run.
    """

    def __init__(self, run: _Run, every: int | None) -> None:
        self.run = run
        self.ctl: CompiledWalkingController = run.controller  # type: ignore[assignment]
        check = getattr(run.detector, "check", None)
        self.tip_rad = float(check.stance_foot_tip_rad) if run.user_check is not None else 0.0
        self.every = every
        self.frames = run.sim.contact_frames
        self.active = np.zeros(len(self.frames), dtype=np.bool_)
        self.kernel: Any = closed_loop
        self.chunks = 0
        self.kernel_steps = 0
        run.loop_meta = {"path": "compiled", "chunks": 0, "kernel_steps": 0}

    @classmethod
    def plan(cls, run: _Run, on_step: Callable[..., object] | None) -> CompiledLoop | None:
        """Return the run's compiled loop, or None (the reason in ``run.loop_meta``)."""
        reason = _why_not(run, on_step)
        if reason is not None:
            run.loop_meta = {"path": "per-step", "reason": reason}
            return None
        return cls(run, getattr(on_step, "every_n_steps", None))

    def advance(self, k: int, on_step: Callable[..., object] | None) -> tuple[int, bool]:
        """Run compiled chunks from step ``k``; ``(k, ended)`` (class docstring)."""
        run, ctl = self.run, self.ctl
        h, t0 = run.h, run.t0_s
        while True:
            limit = run.stop_at if run.fell else run.n_steps
            if k >= limit:
                return k, False
            k_end = limit if self.every is None else min(limit, (k // self.every + 1) * self.every)
            k_new, event, info = self._chunk(k, k_end)
            if event == EV_PROJECT:
                ctl._loop_sync(k_new - k)
                run.pending_tau = ctl._loop_finish(info, t0 + k_new * h)
                return k_new, False
            if event == EV_STATUS:
                ctl._loop_sync(k_new - k + 1)
                try:
                    run._check(info, k_new, t0 + k_new * h)
                except SimulationError:
                    if not run.fell:
                        raise
                    run.n_done = max(k_new - 1, run.fall_k)  # as the per-step path
                    return k_new, True
            ctl._loop_sync(k_new - k)
            if event == EV_PYTHON:
                return k_new, False
            k = k_new
            if on_step is not None and self.every is not None and k % self.every == 0:
                on_step(k, t0 + k * h, run.q_ro, run.v_ro)

    def _chunk(self, k: int, k_end: int) -> tuple[int, int, int]:
        run = self.run
        mf, mi, sf, flags, log, idx, call0 = self.ctl._loop_state(self.frames, k_end - k)
        tip = 0.0 if run.fell else self.tip_rad
        args = (run.model, run.data, run.trace, run.chain, run.ext_w, run.ext_F,
                run.ext_rec, mf, mi, sf, flags, log, idx, self.active, tip, run.t0_s, k,
                k_end, call0)  # fmt: skip
        k_new, event, info = self.kernel(*args)
        if self.kernel is closed_loop:
            self.kernel = _compiled_entry(closed_loop, args)
        self.chunks += 1
        self.kernel_steps += k_new - k
        run.loop_meta.update(chunks=self.chunks, kernel_steps=self.kernel_steps)
        return k_new, event, info
