"""The own engine's compiled closed loop against its per-step Python path: bit for bit.

``Simulator.compiled_loop = False`` forces the per-step path (the reference); the
scenario outputs (the SimResult arrays, the controller log, the step reports, the
summary without its wall times) must be identical. Cases: the featured walk (the
push, every projection solved in the kernel), a walk that falls on the stance-foot
check (the paper's controller), and a stronger push that makes the featured
controller's feasible set empty (the Python least-violation path, from the kernel)
and ends in a fall of the FallDetector, simulated on after the fall.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

from twistwalk.control.walking import WalkingController
from twistwalk.gaitopt import load_default_reference
from twistwalk.model import load_biped
from twistwalk.pipeline import ScenarioOptions, featured_options, run_scenario, tune_for_scenario
from twistwalk.pipeline.scenario import _controller, _StanceFootCheck
from twistwalk.sim import ExternalForce, Simulator
from twistwalk.sim.events import FallDetector

WALL_KEYS = ("wall_time_s", "real_time_factor")


@pytest.fixture(scope="module")
def biped():
    return load_biped()


@pytest.fixture(scope="module")
def reference():
    return load_default_reference()


def _same(a, b, where: str) -> None:
    """Assert ``a`` and ``b`` are identical (arrays bit for bit, NaN equal to NaN)."""
    if dataclasses.is_dataclass(a) and not isinstance(a, type):
        assert type(a) is type(b), where
        for f in dataclasses.fields(a):
            _same(getattr(a, f.name), getattr(b, f.name), f"{where}.{f.name}")
    elif isinstance(a, dict):
        assert set(a) == set(b), where
        for key in a:
            _same(a[key], b[key], f"{where}[{key!r}]")
    elif isinstance(a, (list, tuple)) and not isinstance(a, str):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _same(x, y, f"{where}[{i}]")
    elif isinstance(a, (np.ndarray, float, np.floating)):
        x, y = np.asarray(a), np.asarray(b)
        assert x.shape == y.shape and x.dtype == y.dtype, where
        assert np.array_equal(x, y, equal_nan=x.dtype.kind in "fc"), where
    else:
        assert a == b, where


def _both_paths(biped, reference, options, monkeypatch):
    tuning = tune_for_scenario(biped, reference, options)
    fast = run_scenario(biped, reference, options, tuning=tuning)
    with monkeypatch.context() as m:
        m.setattr(Simulator, "compiled_loop", False)
        slow = run_scenario(biped, reference, options, tuning=tuning)
    return fast, slow


def _assert_identical(fast, slow) -> None:
    loop_fast = fast.sim.metadata["loop"]
    loop_slow = slow.sim.metadata["loop"]
    assert loop_fast["path"] == "compiled" and loop_fast["kernel_steps"] > 0
    assert loop_slow["path"] == "per-step"
    meta = {k: v for k, v in fast.sim.metadata.items() if k not in ("loop", "fall_detector")}
    slow_meta = {k: v for k, v in slow.sim.metadata.items() if k not in ("loop", "fall_detector")}
    _same(dataclasses.replace(fast.sim, metadata=meta),
          dataclasses.replace(slow.sim, metadata=slow_meta), "sim")  # fmt: skip
    _same(fast.log, slow.log, "log")
    _same(fast.run, slow.run, "run")
    _same(fast.run_full, slow.run_full, "run_full")
    _same(list(fast.steps), list(slow.steps), "steps")
    drop = {k: v for k, v in fast.summary.items() if k not in WALL_KEYS}
    _same(drop, {k: v for k, v in slow.summary.items() if k not in WALL_KEYS}, "summary")


def test_featured_walk_bit_identical(biped, reference, monkeypatch):
    fast, slow = _both_paths(biped, reference, featured_options(), monkeypatch)
    _assert_identical(fast, slow)
    assert not fast.sim.fell
    loop = fast.sim.metadata["loop"]
    # no event in the featured walk: the whole run in one compiled call
    assert loop["chunks"] == 1 and loop["python_steps"] == 0
    assert loop["kernel_steps"] == fast.sim.torque_Nm.shape[0]
    assert np.any(fast.sim.external_force_N != 0.0)  # the push went through the kernel


def test_stance_foot_fall_bit_identical(biped, reference, monkeypatch):
    fast, slow = _both_paths(biped, reference, ScenarioOptions(), monkeypatch)
    _assert_identical(fast, slow)
    assert fast.sim.fell and fast.sim.fall_reason.startswith("stance_foot_tipped")
    # the fall's step went through Python, the post-fall steps through the kernel again
    loop = fast.sim.metadata["loop"]
    assert loop["python_steps"] >= 1 and loop["chunks"] >= 2


def test_empty_feasible_set_and_detector_fall_bit_identical(biped, reference, monkeypatch):
    options = featured_options(push_force_N=(200.0, 2.5))
    fast, slow = _both_paths(biped, reference, options, monkeypatch)
    _assert_identical(fast, slow)
    assert fast.sim.fell and fast.sim.fall_reason.startswith("hip_low")
    assert fast.summary["events"]["infeasible_count"] > 0  # the Python least-violation path
    assert fast.sim.metadata["loop"]["python_steps"] >= fast.summary["events"]["infeasible_count"]


def _walk_sim(biped, reference, check=None):
    options = featured_options(steps=1, push_force_N=(80.0, 0.0), push_start_s=0.1)
    tuning = tune_for_scenario(biped, reference, options)
    ctl = _controller(biped, reference, options, tuning)
    q9, v9 = biped.stance_to_floating(reference.q[0], reference.v[0], reference.stance)
    det = FallDetector(check=check(ctl) if check else None)
    sim = Simulator(biped, dt_s=options.dt_s, fall_detector=det)
    push = ExternalForce("torso", (80.0, 0.0), 0.1, 0.05)
    return sim, ctl, (q9, v9, 0.3, ctl, [push])


def test_python_controller_and_user_check_take_the_per_step_path(biped, reference):
    sim, ctl, (q9, v9, _, _, push) = _walk_sim(biped, reference)
    py = WalkingController(biped, reference, ctl.mu1, ctl.mu2, 0.1, stance=reference.stance,
                           law="implicit", control_period_s=sim.dt_s)  # fmt: skip
    res = sim.run(q9, v9, 0.01, py, push)
    assert res.metadata["loop"]["path"] == "per-step"
    assert "WalkingController" in res.metadata["loop"]["reason"]
    other = Simulator(biped, dt_s=sim.dt_s, fall_detector=FallDetector(check=lambda *a: None))
    res = other.run(q9, v9, 0.01, ctl, push)
    assert res.metadata["loop"]["path"] == "per-step"
    assert "user fall check" in res.metadata["loop"]["reason"]
    res = sim.run(q9, v9, 0.01, ctl, push, on_step=lambda *a: None)
    assert res.metadata["loop"]["path"] == "per-step"
    assert "on_step" in res.metadata["loop"]["reason"]


class _Every:
    every_n_steps = 100

    def __init__(self):
        self.steps = []

    def __call__(self, k, t, q, v):
        self.steps.append(k)


def test_simulator_level_identity_push_and_progress(biped, reference, monkeypatch):
    """Simulator.run directly: a push through the kernel, on_step at its multiples."""
    runs = []
    for compiled in (True, False):
        with monkeypatch.context() as m:
            m.setattr(Simulator, "compiled_loop", compiled)
            sim, ctl, args = _walk_sim(biped, reference, check=_StanceFootCheck)
            every = _Every()
            res = sim.run(*args, on_step=every)
            runs.append((res, ctl.log(), every.steps))
    (fast, log_fast, steps_fast), (slow, log_slow, steps_slow) = runs
    assert fast.metadata["loop"]["path"] == "compiled"
    n = fast.torque_Nm.shape[0]
    assert [k for k in steps_slow if k % 100 == 0] == steps_fast == list(range(100, n + 1, 100))
    for f in dataclasses.fields(fast):
        if f.name != "metadata":
            _same(getattr(fast, f.name), getattr(slow, f.name), f.name)
    _same(log_fast, log_slow, "log")
    assert np.any(fast.external_force_N[:, 0, 0] == 80.0)


def test_mass_matrix_and_bias_are_pinocchio_s(biped):
    """The one definition of M and C v + g (the planar CRBA / RNEA) is Pinocchio's to 1e-10."""
    seen = {}

    def probe(t, q, v, contact):
        if "M" not in seen:
            seen.update(q=q.copy(), v=v.copy(), M=contact.mass_matrix.copy(),
                        b=contact.nonlinear_effects.copy())  # fmt: skip
        return np.zeros(6)

    sim = Simulator(biped, fall_detector=None)
    q9, _ = biped.standing_state()
    v9 = np.linspace(-0.5, 0.5, 9)
    sim.run(q9, v9, 2e-3, probe)
    model = pin.Model(biped.floating_model)
    data = model.createData()
    M = pin.crba(model, data, seen["q"])
    M = np.triu(M) + np.triu(M, 1).T
    np.testing.assert_allclose(seen["M"], M, atol=1e-10, rtol=0)
    b = pin.nonLinearEffects(model, data, seen["q"], seen["v"])
    np.testing.assert_allclose(seen["b"], b, atol=1e-10, rtol=0)
