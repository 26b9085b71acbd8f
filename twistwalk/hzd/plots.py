"""Figures of the HZD gait (matplotlib, Agg backend)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from twistwalk.hzd.design import HzdGait  # noqa: E402


def plot_phase_portrait(gait: HzdGait, path: str | Path, transients=None) -> Path:
    """Draw the zero dynamics' phase portrait (theta, dtheta) with the periodic orbit.

    The orbit is the verified step; the switching surface of the zero dynamics is the line
    ``theta = theta_minus`` (the swing foot touches the ground there), from which the
    impact jumps to ``theta = theta_plus`` with ``dtheta+ = delta dtheta-``.

    Parameters
    ----------
    gait : HzdGait
        The gait.
    path : path-like
        Output PNG.
    transients : sequence of (theta, dtheta) array pairs, optional
        Other trajectories of the zero dynamics to overlay (e.g. converging steps).

    Returns
    -------
    pathlib.Path
        The written file.
    """
    path = Path(path)
    th, thd = gait.orbit_theta_rad, gait.orbit_theta_dot_rad_s
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    for k, (a, b) in enumerate(transients or []):
        ax.plot(a, b, color="0.6", lw=0.9, label="perturbed steps (converging)" if k == 0 else None)
    ax.plot(th, thd, color="C0", lw=2, label="periodic orbit (verified step)")
    th_plus_dot = np.sqrt(gait.w_plus_rad2_s2)
    ax.plot(
        [th[-1], gait.theta_plus_rad],
        [thd[-1], th_plus_dot],
        "C3--",
        lw=1.2,
        label="impact + relabelling",
    )
    top = 1.15 * max(thd.max(), th_plus_dot)
    ax.axvline(
        gait.theta_minus_rad, color="k", lw=1.0, label=r"switching surface $\theta=\theta^-$"
    )
    ax.axvline(gait.theta_plus_rad, color="k", lw=0.8, ls=":", label=r"$\theta=\theta^+$")
    ax.plot([th[-1]], [thd[-1]], "C3o", ms=5)
    ax.plot([gait.theta_plus_rad], [th_plus_dot], "C2o", ms=5)
    ax.set_xlabel(r"$\theta$ stance leg angle (rad)")
    ax.set_ylabel(r"$\dot\theta$ (rad/s)")
    ax.set_ylim(0, top)
    ax.set_title(
        f"RABBIT HZD zero dynamics: v = {gait.speed_m_s:.2f} m/s, "
        f"L = {gait.step_length_m:.2f} m, λ = {gait.poincare_eigenvalue:.3f}"
    )
    ax.legend(loc="lower right", fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
