"""The figures stay the same pictures: each drawn from a fixed synthetic run, against a reference.

The reference PNGs under ``tests/viz/data/figures/`` were drawn by the figure code of
main 8fd265c (before the figures were made faster) from :func:`synthetic_run`, with
this environment's matplotlib (3.11.2) and FreeType. A figure passes when its size is
the reference's, the mean absolute difference of its RGBA values is at most
:data:`MEAN_ABS_MAX` (of 255) and at most :data:`CHANGED_FRACTION_MAX` of its pixels
differ by more than :data:`CHANGED_LEVEL` in some channel (antialiasing noise passes;
a moved tick, another line width or colour does not: see the last test).

Regenerate the references only on purpose (a new matplotlib, a figure changed on
purpose): ``python tests/viz/test_figure_pixels.py --write``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

DATA = Path(__file__).resolve().parent / "data" / "figures"
MEAN_ABS_MAX = 0.25
CHANGED_LEVEL = 32
CHANGED_FRACTION_MAX = 1e-3

#: Keyword arguments of each figure drawn (the main job's, :func:`outputs._figure_jobs`).
FIGURE_KWARGS = {
    "feet_heights.png": {},
    "feet_velocities.png": {},
    "phase_portraits.png": {"fall_time_s": 2.912},
    "stick_diagram.png": {"fall_time_s": 2.912},
    "convergence_joint1.png": {
        "tolerance_settling_s": [[0.12, 0.0, 0.0, 0.0, 0.0, 0.0], [None] * 6, [0.3] * 6],
        "tol_q_rad": 1e-3,
        "tol_v_rad_s": 1e-2,
        "epsilon": 0.1,
    },
    "torques.png": {},
    "contact_forces.png": {},
}


def synthetic_run(n: int = 6000, dt_s: float = 5e-4) -> dict[str, np.ndarray]:
    """A run.npz-like mapping (the keys the figures read): 5.6 steps, a push, noise (seeded)."""
    rng = np.random.default_rng(21)
    t = np.arange(n) * dt_s
    step_s = 0.53
    step = (t // step_s).astype(int)
    phase = (t % step_s) / step_s
    impacts = np.arange(1, int(t[-1] // step_s) + 1) * step_s
    lift = np.sin(np.pi * phase) ** 2 * 0.04
    left_swing = step % 2 == 1
    heights = np.zeros((n, 4))
    heights[:, 0] = heights[:, 1] = np.where(left_swing, lift, 0.0)  # left heel, toe
    heights[:, 2] = heights[:, 3] = np.where(left_swing, 0.0, lift)
    heights[:, [1, 3]] += 0.004 * np.sin(2 * np.pi * phase)[:, None]
    x = 0.27 * (step + phase)[:, None] + np.array([-0.05, 0.15, -0.05, 0.15])
    corners = np.stack([x, heights + 1e-4 * rng.standard_normal((n, 4))], axis=-1)
    velocity = np.gradient(corners, dt_s, axis=0) + 0.01 * rng.standard_normal((n, 4, 2))
    j = np.arange(6)
    q_ref = 0.3 * np.sin(2 * np.pi * phase[:, None] + j) * (1 + 0.1 * j)
    v_ref = 0.3 * 2 * np.pi / step_s * np.cos(2 * np.pi * phase[:, None] + j) * (1 + 0.1 * j)
    since = (t - step * step_s)[:, None]
    decay = np.exp(-since / 0.03) * (0.05 + 0.01 * j) + 1e-6 * rng.standard_normal((n, 6))
    e1 = decay * np.cos(40 * since)
    e2 = -decay * 40 * np.sin(40 * since) + 1e-5 * rng.standard_normal((n, 6))
    torque = 40 * np.sin(2 * np.pi * phase[:, None] + 0.5 * j) + 3 * rng.standard_normal((n, 6))
    impulse = np.zeros((n, 4, 2))
    stance = np.where(left_swing[:, None], [0, 0, 1, 1], [1, 1, 0, 0])
    impulse[:, :, 0] = stance * (0.08 + 0.01 * rng.standard_normal((n, 4))) * dt_s * 100
    impulse[:, :, 1] = stance * 0.01 * np.sin(4 * np.pi * phase)[:, None] * dt_s * 100
    hip = np.stack([0.27 * (step + phase), 0.85 + 0.02 * np.cos(2 * np.pi * phase)], axis=-1)
    skeleton = np.empty((n, 10, 2))
    skeleton[:, 0] = hip + [0.0, 0.48]
    skeleton[:, 1] = hip
    for side, cols in ((0, (2, 3, 4, 5)), (1, (6, 7, 8, 9))):
        swing = 0.2 * np.sin(2 * np.pi * phase + np.pi * side)
        knee = hip + 0.4 * np.stack([np.sin(swing), -np.cos(swing)], axis=-1)
        ankle = knee + 0.4 * np.stack([np.sin(0.5 * swing), -np.cos(0.5 * swing)], axis=-1)
        skeleton[:, cols[0]], skeleton[:, cols[1]] = knee, ankle
        skeleton[:, cols[2]] = ankle + [-0.05, -0.05]
        skeleton[:, cols[3]] = ankle + [0.15, -0.05]
    push = np.zeros((n, 2))
    push[(t >= 1.08) & (t < 1.15)] = (50.0, 2.5)
    return {
        "time_s": t,
        "dt_s": np.asarray(dt_s),
        "step_index": step,
        "impact_times_s": impacts,
        "external_force_world_N": push,
        "corner_position_m": corners,
        "corner_velocity_m_s": velocity,
        "contact_impulse_Ns": impulse,
        "q_stance": q_ref + e1,
        "v_stance": v_ref + e2,
        "q_ref": q_ref,
        "v_ref": v_ref,
        "e1": e1,
        "e2": e2,
        "torque_stance_Nm": torque,
        "skeleton_m": skeleton,
    }


def draw_all(out: Path) -> list[Path]:
    """Draw every figure of :data:`FIGURE_KWARGS` from :func:`synthetic_run` into ``out``."""
    from twistwalk.viz.plots import FIGURE_KEYS, FIGURES

    run = synthetic_run()
    return [  # each from only the arrays it says it reads
        FIGURES[name]({k: run[k] for k in FIGURE_KEYS[name]}, out / name, **kw)
        for name, kw in FIGURE_KWARGS.items()
    ]


def _rgba(path: Path) -> np.ndarray:
    from PIL import Image

    with Image.open(path) as im:
        return np.asarray(im.convert("RGBA"), dtype=np.int16)


def picture_difference(path: Path, reference: Path) -> tuple[float, float] | None:
    """Return (mean |difference|, fraction of pixels changed) against the reference.

    None when the sizes differ.
    """
    a, b = _rgba(path), _rgba(reference)
    if a.shape != b.shape:
        return None
    diff = np.abs(a - b)
    return float(diff.mean()), float(np.mean(diff.max(axis=2) > CHANGED_LEVEL))


def _same_picture(path: Path, reference: Path) -> str | None:
    """Why ``path`` is not the reference's picture (None when it is)."""
    d = picture_difference(path, reference)
    if d is None:
        shapes = _rgba(path).shape[:2], _rgba(reference).shape[:2]
        return f"{path.name}: size {shapes[0]} != reference {shapes[1]}"
    mean, changed = d
    if mean > MEAN_ABS_MAX or changed > CHANGED_FRACTION_MAX:
        return f"{path.name}: mean |diff| {mean:.3f} (max {MEAN_ABS_MAX}), {changed:.2%} changed"
    return None


@pytest.fixture(scope="module")
def drawn(tmp_path_factory):
    out = tmp_path_factory.mktemp("figures")
    return {p.name: p for p in draw_all(out)}


@pytest.mark.parametrize("name", list(FIGURE_KWARGS))
def test_figure_is_the_reference_picture(drawn, name):
    assert _same_picture(drawn[name], DATA / name) is None


def test_the_comparison_sees_a_changed_figure(tmp_path, monkeypatch):
    """A thicker line, a moved label, or a missing legend fails the comparison."""
    from twistwalk.viz import plots

    run = synthetic_run()
    original = plots._plot_corners
    monkeypatch.setattr(
        plots, "_plot_corners", lambda ax, t, series, lw: original(ax, t, series, lw * 1.5)
    )
    why = _same_picture(plots.plot_feet_heights(run, tmp_path / "feet_heights.png"),
                        DATA / "feet_heights.png")  # fmt: skip
    assert why is not None and "feet_heights.png" in why
    monkeypatch.setattr(plots, "_plot_corners", original)
    monkeypatch.setattr(plots, "_legend_outside", lambda ax, **kw: None)
    why = _same_picture(plots.plot_torques(run, tmp_path / "t.png"), DATA / "torques.png")
    assert why is None  # the torques have no legend: same picture
    why = _same_picture(plots.plot_contact_forces(run, tmp_path / "c.png"),
                        DATA / "contact_forces.png")  # fmt: skip
    assert why is not None


if __name__ == "__main__" and sys.argv[1:] == ["--write"]:
    DATA.mkdir(parents=True, exist_ok=True)
    for p in draw_all(DATA):
        print(p)


def _parser_is_forgotten() -> bool:
    from twistwalk.viz.plots import _canvas_class

    return _canvas_class()._parser is None


def test_a_forked_worker_does_not_inherit_the_shared_mathtext_parser():
    """The parser's fonts read their files through descriptors a fork would share."""
    import multiprocessing as mp

    from twistwalk.viz.plots import _canvas_class, _plt

    fig, ax = _plt().subplots()
    ax.set_xlabel("$q_1$")
    fig.canvas.draw()  # this process's renderer: the shared parser is set
    assert _canvas_class()._parser is not None
    with mp.get_context("fork").Pool(1) as pool:
        assert pool.apply(_parser_is_forgotten)
