"""RABBIT's run file (``run.npz``) and its 3D view in Meshcat.

The run file
------------
:func:`run_arrays` turns a :class:`~twistwalk.hzd.simulate.WalkResult` into the arrays that
replay the walk in the world frame, and :func:`write_run_file` saves them (``run_rabbit``
with ``out`` writes ``out/run.npz``). Keys:

* ``time_s`` (n,): the control samples of every step, strictly increasing;
* ``q_e`` (n, 7), ``v_e`` (n, 7): the floating coordinates
  ``(x_hip, z_hip, pitch_torso, q_left_hip, q_left_knee, q_right_hip, q_right_knee)`` and
  their rates, world frame: the stance foot stands at ``(stance_foot_x_m[k], 0)`` during
  step ``k``, its x accumulated step after step;
* ``stance_side`` (n,) ``"left"``/``"right"`` and ``step_index`` (n,) per sample (step ``k``
  has the left leg in stance for even ``k``: the stance model's relabelling at each impact);
* ``step_start_s``, ``stance_foot_x_m`` (one per step), ``impact_time_s`` (one per completed
  step);
* ``hip_force_world_N`` (n, 2): the push acting at each sample (zero without a push);
  ``push_applied`` (), ``push_force_n`` (2,), ``push_window_s`` (2,): the scenario's push;
* ``robot`` = ``"rabbit"``, ``engine``, ``q_e_names``.

The first sample of step ``k + 1`` is at the impact ending step ``k`` (positions are
continuous through the impact); a walk ending on a touchdown in the hybrid engine also
gets its last impact's configuration as a final sample. No pickled object is stored.

The view
--------
:func:`load_rabbit_run` reads a run directory (a biped7 run is refused in one line),
:func:`build_rabbit_scene` draws it into a ``meshcat.Visualizer`` from the visuals of
``urdf/rabbit.urdf`` (Pinocchio's ``MeshcatVisualizer``), with the ground, one marker per
stance point, the hip push as an arrow, the texts over the scene and meshcat's animation
(play/pause/scrub in the "Animations" folder), and :func:`export_rabbit_html` writes the
self-contained HTML. The scene's building blocks are biped7's
(:mod:`twistwalk.viz.scene`); only the robot, its 7 coordinates and the point feet are
RABBIT's. meshcat is imported only by the functions that draw.
"""

from __future__ import annotations

import json
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from twistwalk.errors import ParameterError, ReferenceFileError, ShapeError
from twistwalk.hzd.model import RELABEL, RabbitModel
from twistwalk.hzd.simulate import HipPush, WalkResult
from twistwalk.robots.declarations import RABBIT
from twistwalk.robots.description import HIP_POINT

__all__ = [
    "Q_E_NAMES",
    "RabbitMotion",
    "build_rabbit_scene",
    "export_rabbit_html",
    "load_rabbit_run",
    "run_arrays",
    "write_run_file",
]

#: Names of the columns of ``q_e`` (Pinocchio's order of RABBIT's floating model), from
#: its description: ``x_hip_m``, ``z_hip_m``, ``pitch_torso_rad``, then ``<joint>_rad``.
Q_E_NAMES = (
    f"x_{HIP_POINT}_m", f"z_{HIP_POINT}_m", f"pitch_{RABBIT.root_link}_rad",
    *(f"{joint}_rad" for joint in RABBIT.joints),
)  # fmt: skip
SIDES = tuple(leg.side for leg in RABBIT.legs)
#: The columns of ``q_e`` with the legs exchanged: (0, 1, 2, 5, 6, 3, 4).
_LEG_SWAP = list(RABBIT.floating_leg_swap)
_HINT = "write one with 'twistwalk simulate --robot rabbit --out DIR'"


# =========================================================================== run file
def _floating(model: RabbitModel, x: np.ndarray, side: str, foot_x_m: float):
    """World ``(q_e, v_e)`` of stance states ``x`` (k, 10) with ``side`` in stance at foot_x."""
    qs, vs = [], []
    n = len(RABBIT.stance_coordinates)
    for row in x:
        q_e, v_e, _ = model.stance_to_floating(row[:n], row[n:])
        if side == "right":  # the stance model's leg is the right one: swap the joint pairs
            q_e, v_e = q_e[_LEG_SWAP], v_e[_LEG_SWAP]
        q_e[0] += foot_x_m
        qs.append(q_e)
        vs.append(v_e)
    return np.array(qs).reshape(-1, len(Q_E_NAMES)), np.array(vs).reshape(-1, len(Q_E_NAMES))


def run_arrays(
    walk: WalkResult,
    model: RabbitModel,
    push: HipPush,
    push_applied: bool,
    engine: str,
) -> dict[str, np.ndarray]:
    """Return the arrays of ``run.npz`` (see the module's docstring) for ``walk``.

    Parameters
    ----------
    walk : WalkResult
        The run (hybrid or MuJoCo engine; step ``k`` has the left leg in stance for even k).
    model : RabbitModel
        The robot (its :meth:`~RabbitModel.stance_to_floating`).
    push : HipPush
        The scenario's push; ``push_applied`` says whether it acted.
    engine : str
        The engine's name (stored).
    """
    parts: dict[str, list] = {k: [] for k in ("t", "q", "v", "side", "step")}

    def add(t, q, v, side, k):
        parts["t"].append(np.atleast_1d(t))
        parts["q"].append(q)
        parts["v"].append(v)
        parts["side"] += [side] * len(q)
        parts["step"] += [k] * len(q)

    for k, s in enumerate(walk.steps):
        side = SIDES[k % 2]
        if len(s.t_s):
            add(s.t_s, *_floating(model, s.x, side, s.stance_x_m), side, k)
    last = walk.steps[-1]
    t = np.concatenate(parts["t"])
    k, last = len(walk.steps) - 1, walk.steps[-1]
    if last.impact is not None and last.end_s > t[-1]:  # the last impact's configuration
        side = SIDES[k % 2]
        x_minus = np.concatenate([RELABEL @ last.impact.q_plus, np.zeros(len(RELABEL))])
        q, _ = _floating(model, x_minus[None], side, last.stance_x_m)
        v = last.impact.v_floating_minus.copy()
        if side == "right":
            v = v[_LEG_SWAP]
        add(last.end_s, q, v[None], side, k)
        t = np.concatenate(parts["t"])
    force = np.array([push.force(tk) if push_applied else np.zeros(2) for tk in t])
    return {
        "robot": np.array("rabbit"),
        "engine": np.array(str(engine)),
        "q_e_names": np.array(Q_E_NAMES),
        "time_s": t,
        "q_e": np.vstack(parts["q"]),
        "v_e": np.vstack(parts["v"]),
        "stance_side": np.array(parts["side"]),
        "step_index": np.array(parts["step"], dtype=np.int64),
        "step_start_s": np.array([s.start_s for s in walk.steps]),
        "stance_foot_x_m": np.array([s.stance_x_m for s in walk.steps]),
        "impact_time_s": np.array([s.end_s for s in walk.steps if s.touchdown]),
        "hip_force_world_N": force.reshape(-1, 2),
        "push_applied": np.array(bool(push_applied)),
        "push_force_n": np.asarray(push.force_n, dtype=float),
        "push_window_s": np.array([push.start_s, push.end_s]),
    }


def write_run_file(path: str | os.PathLike[str], arrays: dict[str, np.ndarray]) -> Path:
    """Save :func:`run_arrays`' output as a compressed npz (no pickled objects)."""
    path = Path(path)
    np.savez_compressed(path, **arrays)
    return path


# =========================================================================== reading
@dataclass(frozen=True)
class RabbitMotion:
    """A RABBIT run to show (read from ``run.npz`` and ``summary.json``).

    Attributes
    ----------
    time_s : numpy.ndarray
        Sample times (n,), strictly increasing, n >= 2.
    q_e : numpy.ndarray
        World floating coordinates (n, 7), :data:`Q_E_NAMES`.
    hip_force_world_N : numpy.ndarray
        Hip force (x, z) per sample (n, 2).
    step_index : numpy.ndarray
        Step of each sample (n,).
    stance_foot_x_m, step_start_s : numpy.ndarray
        Per step.
    engine : str
        The engine that ran it.
    fell : bool
        Whether the run fell; ``fall_reason`` says why.
    source : str
        The file.
    """

    time_s: np.ndarray
    q_e: np.ndarray
    hip_force_world_N: np.ndarray
    step_index: np.ndarray
    stance_foot_x_m: np.ndarray
    step_start_s: np.ndarray
    engine: str = "hybrid"
    fell: bool = False
    fall_reason: str = ""
    source: str = "<motion>"

    def __post_init__(self) -> None:
        t = np.asarray(self.time_s, dtype=float)
        n = t.size
        if t.ndim != 1 or n < 2 or np.any(np.diff(t) <= 0) or not np.all(np.isfinite(t)):
            raise ShapeError(f"{self.source}: time_s must be (n,) strictly increasing, n >= 2")
        shapes = {"q_e": (n, 7), "hip_force_world_N": (n, 2), "step_index": (n,)}
        for name, shape in shapes.items():
            a = np.asarray(getattr(self, name))
            if a.shape != shape or not np.all(np.isfinite(a)):
                raise ShapeError(f"{self.source}: {name} has shape {a.shape}, expected {shape}")
        k = len(self.stance_foot_x_m)
        if len(self.step_start_s) != k or int(np.max(self.step_index)) >= k:
            raise ShapeError(f"{self.source}: per-step arrays do not match step_index")


def _load_npz(path: Path) -> dict[str, np.ndarray]:
    from twistwalk.viz.motion import read_run_arrays

    return read_run_arrays(path)


def load_rabbit_run(run_dir: str | os.PathLike[str]) -> RabbitMotion:
    """Read the RABBIT run in ``run_dir`` (``run.npz``; the fall from ``summary.json``).

    Raises
    ------
    ReferenceFileError
        If the directory or its ``run.npz`` is missing, or it is not a RABBIT run
        (e.g. a biped7 run: shown by ``twistwalk view DIR``).
    """
    d = Path(run_dir)
    if not d.is_dir():
        what = "is not a directory" if d.exists() else "does not exist"
        raise ReferenceFileError(f"view --robot rabbit: run directory {str(d)!r} {what} ({_HINT})")
    path = d / "run.npz"
    if not path.is_file():
        raise ReferenceFileError(f"view --robot rabbit: {str(d)!r} has no run.npz ({_HINT})")
    a = _load_npz(path)
    if str(a.get("robot", "")) != "rabbit" or "q_e" not in a:
        other = "a biped7 run (view it with 'twistwalk view DIR')" if "q9" in a else "no run"
        raise ReferenceFileError(
            f"view --robot rabbit: {str(path)!r} is not a RABBIT run but {other}; {_HINT}"
        )
    walk = _read_walk_summary(d / "summary.json")
    return RabbitMotion(
        time_s=a["time_s"], q_e=a["q_e"], hip_force_world_N=a["hip_force_world_N"],
        step_index=a["step_index"], stance_foot_x_m=a["stance_foot_x_m"],
        step_start_s=a["step_start_s"], engine=str(a["engine"]),
        fell=bool(walk.get("fell", False)), fall_reason=str(walk.get("fall_reason", "")),
        source=str(path),
    )  # fmt: skip


def _read_walk_summary(path: Path) -> dict:
    if not path.is_file():
        return {}
    try:
        walk = json.loads(path.read_text(encoding="utf-8")).get("walk", {})
    except (OSError, ValueError, AttributeError):
        raise ReferenceFileError(f"view --robot rabbit: cannot read {str(path)!r}") from None
    return walk if isinstance(walk, dict) else {}


# =========================================================================== scene
def _frames(motion: RabbitMotion, fps: float, speed: float):
    """Display frames: :func:`twistwalk.viz.motion.resample` on the 7 coordinates.

    ``resample`` interpolates each column of its ``q9`` on its own; RABBIT's 7 coordinates
    ride in the first 7 columns (x, z of the hip first, as the scene's push arrow expects)
    and two zero columns; the frames' ``q9[:, :7]`` is ``q_e``.
    """
    from twistwalk.viz.motion import WalkMotion, resample

    n = motion.time_s.size
    carrier = WalkMotion(
        time_s=motion.time_s,
        q9=np.column_stack([motion.q_e, np.zeros((n, 2))]),
        hip_force_world_N=motion.hip_force_world_N,
        contact_active=np.zeros((n, 4), dtype=bool),
        source=motion.source,
    )
    return resample(carrier, fps, speed)


def _stance_prints(motion: RabbitMotion):
    """One small footprint per step at its stance point (the scene's footprint boxes)."""
    from twistwalk.viz.motion import Footprint

    ends = [*motion.step_start_s[1:], motion.time_s[-1]]
    return tuple(
        Footprint(SIDES[k % 2], x - 0.02, x + 0.02, float(t0), float(t1))
        for k, (x, t0, t1) in enumerate(
            zip(motion.stance_foot_x_m, motion.step_start_s, ends, strict=True)
        )
    )


def _visuals(model: RabbitModel) -> Any:
    import pinocchio as pin

    from twistwalk.errors import ModelError

    try:
        return pin.buildGeomFromUrdf(model.pin_model, str(model.urdf), pin.GeometryType.VISUAL)
    except Exception as exc:  # Pinocchio raises RuntimeError/ValueError with its text
        raise ModelError(
            f"Pinocchio cannot read the visuals of {str(model.urdf)!r}: {exc}"
        ) from None


def build_rabbit_scene(
    vis: Any,
    motion: RabbitMotion,
    fps: float = 30.0,
    speed: float = 1.0,
    play: bool = True,
    force_scale_m_per_N: float = 0.01,
    model: RabbitModel | None = None,
):
    """Draw RABBIT's walk into ``vis`` (a ``meshcat.Visualizer``) and load its animation.

    Returns
    -------
    twistwalk.viz.scene.SceneInfo
        Paths of the robot's visuals (``/meshcat/pinocchio/visuals/...``), frames, etc.
    """
    from twistwalk.viz import scene as sc
    from twistwalk.viz.overlay import OVERLAY_NODE, OVERLAY_PROPERTY, run_texts
    from twistwalk.viz.server import import_meshcat

    meshcat = import_meshcat()
    mg = meshcat.geometry
    model = RabbitModel() if model is None else model
    frames = _frames(motion, fps, speed)
    q_e = frames.q9[:, :7]
    offset = sc._set_stage(vis, mg, frames.q9[:, 0])
    visual_model = _visuals(model)
    viz, node_names, links = sc._load_robot(vis, model.pin_model, visual_model)
    prints = _stance_prints(motion)
    sc._draw_footprints(vis, mg, prints)
    anim = meshcat.animation.Animation(default_framerate=frames.fps)
    pos, quat = sc._geometry_poses(model.pin_model, visual_model, q_e)
    anim.clips.update(sc._robot_clips(meshcat, vis, node_names, pos, quat, frames.fps))
    arrow = sc._draw_arrow(vis, mg)
    arrow_clip, acting = sc._arrow_clip(meshcat, frames, force_scale_m_per_N)
    anim.clips[arrow.path] = arrow_clip
    label = vis["push/label"]
    peak = float(np.max(np.hypot(*frames.hip_force_world_N.T), initial=0.0))
    label.set_object(*sc._text_panel(mg, f"push {peak:.0f} N", 0.45))
    label.set_property("visible", False)
    hip_xz = frames.q9[:, :2] + np.array([-0.3, 0.1])
    anim.clips[label.path] = sc._shown_clip(meshcat, frames.fps, acting, hip_xz, -0.2)
    fall_s = float(motion.time_s[-1]) if motion.fell else None
    name = f"RABBIT ({motion.engine})"
    texts = run_texts(
        name, frames.time_s, float(motion.time_s[-1]), frames.hip_force_world_N,
        motion.step_index, motion.time_s, motion.fell, fall_s, motion.fall_reason,
    )  # fmt: skip
    if texts.fall_from >= 0:
        sc._draw_fall_marker(meshcat, vis, anim, None, frames, texts.fall_from, 0.0)
    vis[OVERLAY_NODE].set_property(OVERLAY_PROPERTY, {"fps": frames.fps, "runs": [texts.as_json()]})
    vis.set_animation(anim, play=play, repetitions=1)
    viz.display(q_e[0])
    return sc.SceneInfo(
        robot_paths=tuple(vis[n].path.lower() for n in node_names),
        link_names=links,
        n_frames=frames.n_frames,
        fps=frames.fps,
        speed=frames.speed,
        animation_duration_s=(frames.n_frames - 1) / frames.fps,
        motion_time_s=(float(motion.time_s[0]), float(motion.time_s[-1])),
        footprints=prints,
        push_frames=int(np.count_nonzero(acting)),
        scene_offset_m=offset,
        run_names=(name,),
        lane_y_m=(0.0,),
        texts=(texts,),
    )


def export_rabbit_html(
    motion: RabbitMotion,
    out_path: str | os.PathLike[str],
    fps: float = 30.0,
    speed: float = 1.0,
):
    """Write the animated scene of ``motion`` to a self-contained HTML file.

    Returns
    -------
    twistwalk.viz.html_export.HtmlExport
        The file, its size, the time taken and the scene.

    Raises
    ------
    ParameterError
        If the output directory does not exist or the file cannot be written.
    """
    import html

    from twistwalk.viz.html_export import HtmlExport
    from twistwalk.viz.view import MeshcatView

    out = Path(out_path)
    if not out.parent.is_dir():
        raise ParameterError(f"--html {str(out)!r}: directory {str(out.parent)!r} does not exist")
    for name, value in (("fps", fps), ("speed", speed)):
        if not (math.isfinite(value) and value > 0):
            raise ParameterError(f"--{name} {value} must be > 0")
    t0 = time.perf_counter()
    with MeshcatView() as view:
        with view._answering():  # a silent server: one line, not a ZMQ traceback
            scene = build_rabbit_scene(view.vis, motion, fps=fps, speed=speed)
        page = view.static_html()
    title = html.escape(f"twistwalk: RABBIT {motion.source}")
    page = page.replace("<title>MeshCat</title>", f"<title>{title}</title>", 1)
    data = page.encode("utf-8")
    try:
        out.write_bytes(data)
    except OSError as exc:
        raise ParameterError(f"--html {str(out)!r}: cannot write the file: {exc}") from None
    return HtmlExport(path=out, size_bytes=len(data), seconds=time.perf_counter() - t0, scene=scene)
