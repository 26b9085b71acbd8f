"""The paper's figures (and a few more) drawn from a closed-loop run.

Every function takes ``run``, a mapping of arrays with the keys of ``run.npz``
written by :func:`twistwalk.pipeline.run_scenario` (documented in
:mod:`twistwalk.pipeline`; :data:`FIGURE_KEYS` names the ones each figure reads),
and an output path (or a binary file); it writes one PNG and returns the path.
Figures are drawn on :class:`matplotlib.figure.Figure` objects without pyplot, so
the global backend is left alone.

Corner labels follow the paper (Figs. 2-4): P1 right toe, P2 right heel,
P3 left toe, P4 left heel (:func:`paper_corners`). The names of joints and corners
come from the robot's description (``robot=``, default the default robot's).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

import numpy as np

from twistwalk.viz.skeleton import skeleton_segments


def _robot(robot):
    """Return the robot drawn: ``robot`` (a description or declaration), or the default robot's."""
    if robot is not None:
        return robot
    from twistwalk.robots import get_robot

    return get_robot()


@dataclass(frozen=True)
class _Corner:
    """One contact corner as the figures draw it (label, line style and colour)."""

    frame: str
    column: int  # in the robot's contact_frames order (the run's corner arrays)
    label: str
    style: str
    color: str


def paper_corners(robot=None) -> tuple[_Corner, ...]:
    """Return the contact corners in the paper's order (Figs. 2-4), from the robot's description.

    The right leg's first, toe before heel: P1 right toe, P2 right heel, P3 left toe,
    P4 left heel for the flat-footed biped; solid lines for toes, dashed for heels,
    red for the right leg, blue for the left.
    """
    robot = _robot(robot)
    frames = robot.contact_frames
    corners: list[_Corner] = []
    for leg, color in zip(reversed(robot.legs), ("tab:red", "tab:blue"), strict=True):
        for frame, style in zip(reversed(leg.contact_frames), ("-", "--"), strict=False):
            label = f"P{len(corners) + 1} ({frame.replace('_', ' ')})"
            corners.append(_Corner(frame, frames.index(frame), label, style, color))
    return tuple(corners)


class _FigureFactory:
    """Provide ``subplots`` without pyplot.

    Figures are plain :class:`matplotlib.figure.Figure` objects, so drawing them
    never changes the global backend (inline plots in notebooks keep working)
    and nothing needs closing.
    """

    @staticmethod
    def subplots(*args, **kwargs):
        from matplotlib.figure import Figure

        fig = Figure(figsize=kwargs.pop("figsize", None))
        _canvas_class()(fig)  # the canvas that savefig prints PNG with, attached at once
        return fig, fig.subplots(*args, **kwargs)

    @property
    def cm(self):
        import matplotlib

        return matplotlib.cm

    @staticmethod
    def close(fig) -> None:
        """Nothing to do for a pyplot-free figure."""


_CANVAS: list = []


def _canvas_class() -> type:
    """Return the figures' Agg canvas: its renderers share one mathtext parser.

    A figure is drawn by three renderers (the layout's, the tight box's, the PNG's),
    and each would parse every mathematical text (a ``$q_1$`` label, a log axis's
    tick labels) anew: with one parser, its cache serves them all and every figure of
    the process. The parse of a text at a resolution is the same whichever parser
    makes it, so the pixels are the same.
    """
    if not _CANVAS:
        from matplotlib.backends.backend_agg import FigureCanvasAgg

        class _Canvas(FigureCanvasAgg):
            _parser = None  # the first renderer's, then every renderer's

            def get_renderer(self):
                renderer = super().get_renderer()
                if _Canvas._parser is None:
                    _Canvas._parser = renderer.mathtext_parser
                renderer.mathtext_parser = _Canvas._parser
                return renderer

        def _forget_parser() -> None:  # a forked child opens its fonts anew
            _Canvas._parser = None

        # The parser holds FreeType faces that read their font files through file
        # descriptors: a forked child (a figure worker) sharing them with its parent and
        # siblings would read glyphs at each other's offsets ("invalid outline"), the
        # reason matplotlib clears its own font cache in a child (font_manager).
        os.register_at_fork(after_in_child=_forget_parser)
        _CANVAS.append(_Canvas)
    return _CANVAS[0]


def _plt() -> _FigureFactory:
    return _FigureFactory()


def _impacts(ax, run: Mapping[str, np.ndarray]) -> None:
    for t in np.asarray(run["impact_times_s"]).ravel():
        ax.axvline(float(t), color="0.8", lw=0.8, zorder=0)


def _push(ax, run: Mapping[str, np.ndarray]) -> None:
    f = np.asarray(run["external_force_world_N"])
    on = np.linalg.norm(f, axis=1) > 0
    if on.any():
        t = np.asarray(run["time_s"])
        ax.axvspan(
            float(t[on][0]), float(t[on][-1]), color="orange", alpha=0.2, lw=0, label="hip push"
        )


#: PNG deflate level of the figures: the fastest (the pixels are the same at every
#: level; 40 % less encoding time than PIL's default 6, files about 8 % larger).
PNG_COMPRESS_LEVEL = 1


def _save(fig, path: str | Path | BinaryIO) -> Path | BinaryIO:
    """Lay the figure out and write it as PNG to ``path`` (a file name or a binary file)."""
    if isinstance(path, (str, os.PathLike)):
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, format="png", dpi=SAVE_DPI, bbox_inches=_tight_bbox_in(fig),
                pil_kwargs={"compress_level": PNG_COMPRESS_LEVEL})  # fmt: skip
    _plt().close(fig)
    return path


#: Resolution of the PNG files (dots per inch).
SAVE_DPI = 110


def _tight_bbox_in(fig):
    """Return the area that ``bbox_inches="tight"`` saves (inches; legends sit outside).

    The same box as :meth:`matplotlib.figure.Figure.savefig` computes for "tight" (the
    figure's tight box at the saving resolution, padded by ``savefig.pad_inches``),
    without the extra draw that savefig makes first to find it: given the box, it
    draws the figure once. The laid-out figure (``tight_layout``) holds everything the
    box needs.
    """
    import matplotlib

    dpi = fig.dpi
    fig.set_dpi(SAVE_DPI)
    try:
        box = fig.get_tightbbox(fig.canvas.get_renderer())
    finally:
        fig.set_dpi(dpi)
    pad = matplotlib.rcParams["savefig.pad_inches"]
    return box.padded(pad, pad)


def _legend_outside(ax, **kwargs) -> None:
    """Legend to the right of the axes: it never covers the data."""
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, **kwargs)


def _corner_series(
    run: Mapping[str, np.ndarray], key: str, comp: int, corners: tuple[_Corner, ...]
) -> dict[_Corner, np.ndarray]:
    arr = np.asarray(run[key])
    return {c: arr[:, c.column, comp] for c in corners}


def _plot_corners(ax, t: np.ndarray, series: dict[_Corner, np.ndarray], lw: float) -> None:
    """One line per corner, in the paper's order, colours and labels."""
    for c, y in series.items():
        ax.plot(t, y, c.style, color=c.color, lw=lw, label=c.label)


def plot_feet_heights(run: Mapping[str, np.ndarray], path: str | Path, robot=None) -> Path:
    """Paper Fig. 2: heights of the foot corners against time."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(9, 3.6))
    t = np.asarray(run["time_s"])
    _plot_corners(ax, t, _corner_series(run, "corner_position_m", 1, paper_corners(robot)), lw=1.1)
    _impacts(ax, run)
    _push(ax, run)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("height (m)")
    ax.set_title("Feet heights")
    _legend_outside(ax, fontsize=8)
    return _save(fig, path)


def plot_feet_velocities(run: Mapping[str, np.ndarray], path: str | Path, robot=None) -> Path:
    """Paper Figs. 3-4: horizontal (top) and vertical (bottom) velocities of the corners."""
    plt = _plt()
    fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    t = np.asarray(run["time_s"])
    corners = paper_corners(robot)
    for ax, comp, label in ((axes[0], 0, "horizontal"), (axes[1], 1, "vertical")):
        _plot_corners(ax, t, _corner_series(run, "corner_velocity_m_s", comp, corners), lw=1.0)
        _impacts(ax, run)
        _push(ax, run)
        ax.set_ylabel(f"{label} velocity (m/s)")
    axes[0].set_title("Feet velocities")
    _legend_outside(axes[0], fontsize=8)
    axes[1].set_xlabel("time (s)")
    return _save(fig, path)


def plot_phase_portraits(
    run: Mapping[str, np.ndarray],
    path: str | Path,
    fall_time_s: float | None = None,
    robot=None,
) -> Path:
    """Paper Figs. 5-7: q_i against q̇_i for the six stance coordinates, with the reference.

    The axes cover 99 % of the samples and the reference, so that the last
    samples of a fall do not set them (``fall_time_s`` is then noted).
    """
    plt = _plt()
    fig, axes = plt.subplots(2, 3, figsize=(12, 7))
    q, v = np.asarray(run["q_stance"]), np.asarray(run["v_stance"])
    qd, vd = np.asarray(run["q_ref"]), np.asarray(run["v_ref"])
    step = np.asarray(run["step_index"])
    names = _robot(robot).stance_coordinates
    for i, ax in enumerate(axes.ravel()):
        for k in np.unique(step):
            sel = step == k
            ax.plot(
                q[sel, i],
                v[sel, i],
                color="tab:blue",
                lw=0.9,
                label="simulated" if k == step[0] else None,
            )
        sel = step == step[-1]
        ax.plot(qd[sel, i], vd[sel, i], "--", color="k", lw=1.0, label="reference")
        _limits_from(ax, np.concatenate([q[:, i], qd[:, i]]), np.concatenate([v[:, i], vd[:, i]]))
        ax.set_xlabel(f"$q_{i + 1}$ {names[i]} (rad)")
        ax.set_ylabel(f"$\\dot q_{i + 1}$ (rad/s)")
    axes[0, 0].legend(fontsize=8)
    note = "" if fall_time_s is None else f"; up to the fall detected at t = {fall_time_s:.3f} s"
    fig.suptitle(
        "Phase portraits of the six joints (stance coordinates; axes: 99 % of the "
        f"samples and the reference{note})"
    )
    return _save(fig, path)


def _limits_from(ax, x: np.ndarray, y: np.ndarray) -> None:
    """Axes limits from the 0.5-99.5 % range of the data (a fall's last samples left out)."""
    for values, setter in ((x, ax.set_xlim), (y, ax.set_ylim)):
        finite = values[np.isfinite(values)]
        if finite.size < 2:
            continue
        lo, hi = np.percentile(finite, [0.5, 99.5])
        pad = 0.08 * (hi - lo) if hi > lo else 0.1
        setter(float(lo - pad), float(hi + pad))


def plot_stick_diagram(
    run: Mapping[str, np.ndarray],
    path: str | Path,
    step: int | None = None,
    n_frames: int = 12,
    fall_time_s: float | None = None,
    robot=None,
) -> Path:
    """Paper Fig. 8: stick figures of the biped through one step, coloured by time.

    ``step`` is numbered from 1 like every step number (default: the last
    step of the run, the one of the fall if it fell, ``fall_time_s``); a
    colour bar gives the time of each figure. The segments are the robot's
    (:func:`~twistwalk.viz.skeleton.skeleton_segments`): its first leg solid, the
    other dashed.
    """
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize

    plt = _plt()
    steps = np.asarray(run["step_index"]) + 1
    number = int(steps[-1]) if step is None else int(step)
    sel = np.flatnonzero(steps == number)
    if sel.size == 0:
        number = int(steps[-1])
        sel = np.flatnonzero(steps == number)
    idx = sel[np.linspace(0, sel.size - 1, n_frames).astype(int)]
    pts = np.asarray(run["skeleton_m"])  # (n, n_points, 2)
    t = np.asarray(run["time_s"])
    norm = Normalize(float(t[idx[0]]), float(t[idx[-1]]) if idx.size > 1 else float(t[idx[0]]) + 1)
    robot = _robot(robot)
    segments = [(a, b, ("-", "--")[leg]) for a, b, leg in skeleton_segments(robot)]
    fig, ax = plt.subplots(figsize=(9, 4.5))
    for k in idx:
        c = plt.cm.viridis(norm(float(t[k])))
        p = pts[k]
        for a, b, style in segments:
            ax.plot(p[[a, b], 0], p[[a, b], 1], style, color=c, lw=1.2)
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("z (m)")
    bar = fig.colorbar(ScalarMappable(norm=norm, cmap=plt.cm.viridis), ax=ax, shrink=0.8)
    bar.set_label("time (s)")
    fell = "" if fall_time_s is None else f", the step of the fall (t = {fall_time_s:.3f} s)"
    solid, dashed = (leg.side for leg in robot.legs)
    ax.set_title(f"Stick diagram of step {number}{fell} ({solid} leg solid, {dashed} leg dashed)")
    return _save(fig, path)


def plot_convergence_joint1(
    run: Mapping[str, np.ndarray],
    path: str | Path,
    tolerance_settling_s: list[list[float | None]] | None = None,
    tol_q_rad: float = 1e-3,
    tol_v_rad_s: float = 1e-2,
    epsilon: float | None = None,
    robot=None,
) -> Path:
    """Paper Fig. 9: |e1| and |e2| of joint 1 against the tolerances, settling instants marked.

    Log scale. ``tolerance_settling_s[k]`` is the tolerance settling of the six
    joints after impact k + 1 (``summary.json``'s ``tolerance_settling_s``):
    a green dotted line marks where joint 1 settled, a red cross at the impact
    where it never did. ``epsilon`` (optional) adds the boundary layer's radius
    sqrt(2ε) for comparison.
    """
    plt = _plt()
    t = np.asarray(run["time_s"])
    errs = (np.abs(np.asarray(run["e1"])[:, 0]), np.abs(np.asarray(run["e2"])[:, 0]))
    fig, axes = plt.subplots(2, 1, figsize=(9, 5.4), sharex=True)
    impacts = np.asarray(run["impact_times_s"]).ravel()
    rows = (("|e1| = |q1 − q1ᵈ|", "rad", tol_q_rad), ("|e2| = |q̇1 − q̇1ᵈ|", "rad/s", tol_v_rad_s))
    for ax, err, (label, unit, tol) in zip(axes, errs, rows, strict=True):
        ax.semilogy(t, np.maximum(err, 1e-9), lw=0.9, label=label)
        ax.axhline(tol, color="k", ls="--", lw=1.0, label=f"tolerance {tol:g} {unit}")
        if epsilon is not None:
            r = float(np.sqrt(2 * epsilon))
            ax.axhline(r, color="r", ls=":", lw=0.8, label=f"layer radius √(2ε) = {r:.3g}")
        labelled: set[str] = set()
        for k, times in enumerate(tolerance_settling_s or ()):
            if k >= len(impacts) or not times:
                continue
            name = "never settled (joint 1)" if times[0] is None else "tolerance settling (joint 1)"
            label = None if name in labelled else name
            labelled.add(name)
            if times[0] is None:
                ax.plot(impacts[k], tol, "x", color="r", ms=7, label=label)
            else:
                ax.axvline(impacts[k] + times[0], color="g", lw=0.9, ls=":", label=label)
        _impacts(ax, run)
        _push(ax, run)
        ax.set_ylabel(unit)
        _legend_outside(ax, fontsize=7)
    axes[1].set_xlabel("time (s)")
    joint1 = _robot(robot).stance_coordinates[0].replace("_", " ")
    axes[0].set_title(f"Joint 1 ({joint1}): errors against the tolerances (Fig. 9 analogue)")
    return _save(fig, path)


def plot_torques(
    run: Mapping[str, np.ndarray],
    path: str | Path,
    torque_limit_Nm: np.ndarray | None = None,
    robot=None,
) -> Path:
    """Joint torques (stance coordinates, as applied after saturation) against time."""
    plt = _plt()
    t = np.asarray(run["time_s"])
    tau = np.asarray(run["torque_stance_Nm"])
    fig, axes = plt.subplots(3, 2, figsize=(11, 7), sharex=True)
    names = _robot(robot).stance_coordinates
    for i, ax in enumerate(axes.T.ravel()):
        ax.plot(t, tau[:, i], lw=0.8)
        if torque_limit_Nm is not None:
            for s in (-1, 1):
                ax.axhline(s * float(np.asarray(torque_limit_Nm)[i]), color="r", ls=":", lw=0.8)
        _impacts(ax, run)
        _push(ax, run)
        ax.set_ylabel(f"Γ{i + 1} (N m)")
        ax.set_title(names[i], fontsize=9)
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")
    fig.suptitle(
        "Joint torques (stance coordinates, after saturation; shaded: hip push, "
        "grey lines: impacts)"
    )
    return _save(fig, path)


def plot_contact_forces(run: Mapping[str, np.ndarray], path: str | Path, robot=None) -> Path:
    """Plot normal (top) and tangential (bottom) contact forces per corner (impulse / h)."""
    plt = _plt()
    t = np.asarray(run["time_s"])
    dt = float(np.asarray(run["dt_s"]))
    imp = np.asarray(run["contact_impulse_Ns"])
    fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    corners = paper_corners(robot)
    for ax, comp, label in ((axes[0], 0, "normal"), (axes[1], 1, "tangential")):
        forces = {c: imp[:, c.column, comp] / dt for c in corners}
        _plot_corners(ax, t, forces, lw=0.8)
        _impacts(ax, run)
        _push(ax, run)
        ax.set_ylabel(f"{label} force (N)")
    _legend_outside(axes[0], fontsize=8)
    axes[1].set_xlabel("time (s)")
    axes[0].set_title("Contact forces")
    return _save(fig, path)


#: Figure functions and the file names the pipeline writes them to.
FIGURES = {
    "feet_heights.png": plot_feet_heights,
    "feet_velocities.png": plot_feet_velocities,
    "phase_portraits.png": plot_phase_portraits,
    "stick_diagram.png": plot_stick_diagram,
    "convergence_joint1.png": plot_convergence_joint1,
    "torques.png": plot_torques,
    "contact_forces.png": plot_contact_forces,
}

#: The ``run.npz`` arrays each figure reads (a worker process is sent only these).
FIGURE_KEYS: dict[str, tuple[str, ...]] = {
    "feet_heights.png": ("time_s", "corner_position_m", "impact_times_s",
                         "external_force_world_N"),
    "feet_velocities.png": ("time_s", "corner_velocity_m_s", "impact_times_s",
                            "external_force_world_N"),
    "phase_portraits.png": ("q_stance", "v_stance", "q_ref", "v_ref", "step_index"),
    "stick_diagram.png": ("step_index", "skeleton_m", "time_s"),
    "convergence_joint1.png": ("time_s", "e1", "e2", "impact_times_s", "external_force_world_N"),
    "torques.png": ("time_s", "torque_stance_Nm", "impact_times_s", "external_force_world_N"),
    "contact_forces.png": ("time_s", "dt_s", "contact_impulse_Ns", "impact_times_s",
                           "external_force_world_N"),
}  # fmt: skip
