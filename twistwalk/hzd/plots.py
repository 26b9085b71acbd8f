"""Figures of the HZD gait (matplotlib, Agg backend)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from twistwalk.hzd.design import HzdGait  # noqa: E402
from twistwalk.robots.declarations import RABBIT  # noqa: E402


def plot_phase_portrait(
    gait: HzdGait,
    path: str | Path,
    transients=None,
    transient_label: str = "perturbed steps (converging)",
) -> Path:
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
    transient_label : str
        Legend entry of the transients.

    Returns
    -------
    pathlib.Path
        The written file.
    """
    path = Path(path)
    th, thd = gait.orbit_theta_rad, gait.orbit_theta_dot_rad_s
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    for k, (a, b) in enumerate(transients or []):
        ax.plot(a, b, color="0.6", lw=0.9, label=transient_label if k == 0 else None)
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


def plot_outputs(steps, settling_time_s: float, path: str | Path, tol_rad: float = 1e-3) -> Path:
    """Draw ``|y_i|`` of a closed-loop run against time, with the impacts and ``T^d``.

    Parameters
    ----------
    steps : sequence of twistwalk.hzd.simulate.StepLog
        The run's steps.
    settling_time_s : float
        ``T^d``: each step's window ``[impact, impact + T^d]`` is shaded.
    path : path-like
        Output PNG.
    tol_rad : float
        The settling tolerance, drawn as a line.

    Returns
    -------
    pathlib.Path
        The written file.
    """
    path = Path(path)
    actuated = [c for c in RABBIT.stance_coordinates if c not in RABBIT.unactuated_stance]
    names = [c.replace("_", " ") for c in actuated]
    fig, ax = plt.subplots(figsize=(8.0, 4.2))
    for k, log in enumerate(steps):
        ax.axvspan(
            log.start_s,
            log.start_s + settling_time_s,
            color="0.92",
            lw=0,
            label=r"$[t_{impact}, t_{impact} + T^d]$" if k == 0 else None,
        )
        for i in range(4):
            y = np.maximum(np.abs(log.y_rad[:, i]), 1e-12)
            ax.semilogy(log.t_s, y, color=f"C{i}", lw=0.9, label=names[i] if k == 0 else None)
        ax.axvline(log.start_s, color="0.5", lw=0.5)
    ax.axhline(tol_rad, color="k", ls="--", lw=1.0, label=f"tolerance {tol_rad:g} rad")
    ax.set_xlabel("time (s)")
    ax.set_ylabel(r"$|y_i|$ (rad)")
    ax.set_ylim(1e-10, 1.0)
    ax.set_title("RABBIT: virtual-constraint errors under the implicit twisting law")
    ax.legend(loc="upper right", fontsize=7, ncol=2)
    ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
