"""Figures of a reference gait: joint trajectories, torques, stance-foot margins.

Used by ``twistwalk optimize --plot``. Curves are drawn from
:meth:`Reference.evaluate` on a fine grid (lines) with the collocation points
(dots); torques and reaction are recomputed with the Pinocchio model on the
fine grid.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from twistwalk.model.conventions import STANCE_JOINTS


def _subplots(*args, figsize=None, **kwargs):
    # pyplot-free figures: the global backend (e.g. a notebook's inline one) is left alone
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize)
    return fig, fig.subplots(*args, **kwargs)


def _save(fig, path: Path) -> Path:
    fig.savefig(path, dpi=120, bbox_inches="tight")
    return path


def _joints_figure(ref, t: np.ndarray, x1: np.ndarray, x2: np.ndarray, path: Path) -> Path:
    fig, axes = _subplots(2, 1, figsize=(9, 7), sharex=True)
    for j, name in enumerate(STANCE_JOINTS):
        (line,) = axes[0].plot(t, x1[:, j], label=name)
        axes[0].plot(ref.t_s, ref.q[:, j], ".", color=line.get_color())
        axes[1].plot(t, x2[:, j], color=line.get_color())
        axes[1].plot(ref.t_s, ref.v[:, j], ".", color=line.get_color())
    axes[0].set_ylabel("$q^d$ (rad)")
    axes[1].set_ylabel("q̇^d (rad/s)")
    axes[1].set_xlabel("time since impact (s)")
    axes[0].legend(ncol=3, fontsize=8)
    axes[0].set_title(f"reference gait, J = {ref.cost:.1f} N² m s ({ref.report.status})")
    for ax in axes:
        ax.grid(alpha=0.3)
    return _save(fig, path)


def _torques_figure(ref, t: np.ndarray, tau: np.ndarray, path: Path) -> Path:
    fig, ax = _subplots(figsize=(9, 4.5))
    for j, name in enumerate(STANCE_JOINTS):
        (line,) = ax.plot(t, tau[:, j], label=name)
        ax.plot(ref.t_s, ref.tau[:, j], ".", color=line.get_color())
    ax.set_xlabel("time since impact (s)")
    ax.set_ylabel("Γ^d (N m)")
    ax.legend(ncol=3, fontsize=8)
    ax.grid(alpha=0.3)
    return _save(fig, path)


def _margins_figure(ref, biped, t: np.ndarray, x1, x2, x2d, path: Path) -> Path:
    o, st, T = ref.options, ref.stance, ref.step_time_s
    reac = [biped.stance_reaction(x1[i], x2[i], x2d[i], st) for i in range(len(t))]
    fx = np.array([r.force_x_N for r in reac])
    fz = np.array([r.force_z_N for r in reac])
    zmp = np.array([r.zmp_x_m for r in reac])
    fig, axes = _subplots(3, 1, figsize=(9, 8), sharex=True)
    axes[0].plot(t, zmp, label="ZMP x")
    axes[0].axhline(biped.heel_x_m + o.zmp_margin_m, color="k", ls="--", lw=0.8)
    axes[0].axhline(biped.toe_x_m - o.zmp_margin_m, color="k", ls="--", lw=0.8, label="bounds")
    axes[0].set_ylabel("ZMP from ankle (m)")
    axes[0].legend(fontsize=8)
    axes[1].plot(t, o.friction_coefficient * fz - np.abs(fx), label="μ Fz − |Fx|")
    axes[1].plot(t, fz - o.min_normal_force_N, label="Fz − Fz_min")
    axes[1].axhline(0.0, color="k", lw=0.8)
    axes[1].set_ylabel("margin (N)")
    axes[1].legend(fontsize=8)
    kins = [biped.stance_kinematics(x1[i], None, st) for i in range(len(t))]
    env = o.clearance_m * np.sin(np.pi * t / T) ** 2
    for point in biped.robot.points.swing_contacts:  # swing heel and toe
        label = f"{point.replace('_', ' ')} z"
        axes[2].plot(t, [k[point].position_m[1] for k in kins], label=label)
    axes[2].plot(t, env, "k--", lw=0.8, label="clearance envelope")
    axes[2].set_ylabel("height (m)")
    axes[2].set_xlabel("time since impact (s)")
    axes[2].legend(fontsize=8)
    for ax in axes:
        ax.grid(alpha=0.3)
    return _save(fig, path)


def plot_reference(reference, prefix: str | Path, biped=None) -> list[Path]:
    """Write ``<prefix>_joints.png``, ``<prefix>_torques.png`` and ``<prefix>_margins.png``.

    Parameters
    ----------
    reference : Reference
        The gait.
    prefix : str or Path
        Path prefix of the figures.
    biped : Biped, optional
        The robot (loaded from the bundled URDF if omitted).

    Returns
    -------
    list of Path
        The files written.
    """
    if biped is None:
        from twistwalk.model import load_biped

        biped = load_biped()
    ref, st = reference, reference.stance
    prefix = Path(prefix)
    prefix.parent.mkdir(parents=True, exist_ok=True)
    t = np.linspace(0.0, ref.step_time_s, 20 * ref.intervals + 1)
    x1, x2, x2d = ref.evaluate(t)
    tau = np.array([biped.stance_inverse_dynamics(x1[i], x2[i], x2d[i], st) for i in range(len(t))])
    return [
        _joints_figure(ref, t, x1, x2, Path(f"{prefix}_joints.png")),
        _torques_figure(ref, t, tau, Path(f"{prefix}_torques.png")),
        _margins_figure(ref, biped, t, x1, x2, x2d, Path(f"{prefix}_margins.png")),
    ]


__all__ = ["plot_reference"]
