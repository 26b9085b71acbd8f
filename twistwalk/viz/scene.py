"""The Meshcat scene of a walk: robot, ground, footprints, hip push, texts, animation.

The robot is drawn by Pinocchio's :class:`~pinocchio.visualize.MeshcatVisualizer`
from the visual primitives of the URDF (meshcat paths
``/meshcat/pinocchio/visuals/<link>_0``). The walk is played with meshcat's
animation API (:class:`meshcat.animation.Animation`), so the browser's
play/pause/reset buttons and the time scrubber of the "Animations" folder work:
for every display frame the placement of each visual geometry is computed with
Pinocchio from the 9-DOF floating coordinates and stored as position and
quaternion keyframes on the same meshcat path that ``MeshcatVisualizer`` uses.

:func:`build_scene` draws into any ``meshcat.Visualizer``; the motions come from
:mod:`twistwalk.viz.motion`, the server from :mod:`twistwalk.viz.server`.
meshcat is imported only inside the functions that need it.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from twistwalk.errors import ModelError, ParameterError
from twistwalk.viz.motion import (
    DEFAULT_FPS,
    Footprint,
    Frames,
    WalkMotion,
    _default_biped,
    find_footprints,
    resample,
)
from twistwalk.viz.overlay import OVERLAY_NODE, OVERLAY_PROPERTY, RunTexts, run_texts
from twistwalk.viz.server import import_meshcat

if TYPE_CHECKING:  # pragma: no cover
    from twistwalk.model.biped import Biped

#: Meshcat node (under ``/meshcat``) of the robot; MeshcatVisualizer's ``rootNodeName``.
ROBOT_NODE = "pinocchio"

#: Default arrow length per newton of hip force (m/N): 50 N -> 0.5 m.
DEFAULT_FORCE_SCALE_M_PER_N = 0.01

#: Lateral offset (m) of each leg's visuals in the URDF (left +y, right -y).
_LEG_Y_M = {"left": 0.08, "right": -0.08}
_SIDE_COLOR = {"left": 0x2659D9, "right": 0xD9331F}
_GROUND_COLOR = 0xB8BDB0
_ARROW_COLOR = 0xF2A600
#: The push arrow is drawn in front of the robot (camera side, -y) so that it is seen.
_ARROW_Y_M = -0.16
#: Lateral distance (m) between the robots of runs shown side by side.
LANE_SPACING_M = 1.2


@dataclass(frozen=True)
class SceneInfo:
    """What :func:`build_scene` drew.

    Attributes
    ----------
    robot_paths : tuple of str
        Meshcat paths of the robots' visual geometries (``/meshcat/pinocchio/visuals/...``
        for one run, ``/meshcat/pinocchio/<run>/visuals/...`` for several).
    link_names : tuple of str
        URDF links that have a visual, in the order of ``robot_paths``.
    n_frames : int
        Animation frames (of the longest run; shorter runs hold their last frame).
    fps, speed : float
        Display frame rate and playback speed.
    animation_duration_s : float
        Display time of the animation, ``(n_frames - 1) / fps``.
    motion_time_s : tuple of float
        (first, last) motion time shown.
    footprints : tuple of Footprint
        The footprints drawn (of every run).
    push_frames : int
        Number of frames in which a hip-push arrow is visible (summed over runs).
    scene_offset_m : tuple of float
        Translation applied to ``/meshcat`` so that the walk is centred on the
        camera's orbit target (the world origin of the three.js scene).
    run_names : tuple of str
        The runs shown, front (lane y = 0) to back.
    lane_y_m : tuple of float
        Lateral position (m) of each run's robot.
    texts : tuple of RunTexts
        The overlay texts of each run (status line per frame, fall banner).
    """

    robot_paths: tuple[str, ...]
    link_names: tuple[str, ...]
    n_frames: int
    fps: float
    speed: float
    animation_duration_s: float
    motion_time_s: tuple[float, float]
    footprints: tuple[Footprint, ...]
    push_frames: int
    scene_offset_m: tuple[float, float, float]
    run_names: tuple[str, ...] = ()
    lane_y_m: tuple[float, ...] = ()
    texts: tuple[RunTexts, ...] = ()


def _translation(x: float, y: float, z: float) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return T


def _arrow_pose(
    tip_xz: np.ndarray, force_xz: np.ndarray, scale: float, y_m: float = _ARROW_Y_M
) -> tuple[list, list, list]:
    """Position, quaternion (x, y, z, w) and scale of the unit arrow (local +y, tip at origin)."""
    fx, fz = float(force_xz[0]), float(force_xz[1])
    mag = math.hypot(fx, fz)
    phi = math.atan2(-fz, fx) if mag > 0 else 0.0
    # R = Ry(phi) Rz(-pi/2): maps local +y to the force direction (fx, 0, fz)/|F|
    qz = np.array([0.0, 0.0, -math.sin(math.pi / 4), math.cos(math.pi / 4)])  # x, y, z, w
    qy = np.array([0.0, math.sin(phi / 2), 0.0, math.cos(phi / 2)])
    q = _quat_mul(qy, qz)
    length = max(mag * scale, 1e-6)
    return [float(tip_xz[0]), y_m, float(tip_xz[1])], q.tolist(), [1.0, length, 1.0]


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of quaternions stored (x, y, z, w)."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ]
    )


def _visual_model(biped: Biped) -> Any:
    import pinocchio as pin

    try:
        return pin.buildGeomFromUrdf(
            biped.floating_model, str(biped.urdf_path), pin.GeometryType.VISUAL
        )
    except Exception as exc:  # Pinocchio raises RuntimeError/ValueError with its text
        raise ModelError(
            f"Pinocchio cannot read the visuals of URDF file {str(biped.urdf_path)!r}: {exc}"
        ) from None


def _load_robot(
    vis: Any, model: Any, visual_model: Any, root: str = ROBOT_NODE
) -> tuple[Any, list[str], tuple[str, ...]]:
    """Load the robot's visuals under ``/meshcat/<root>``: (visualizer, node names, links)."""
    import pinocchio as pin
    from pinocchio.visualize import MeshcatVisualizer

    viz = MeshcatVisualizer(model, None, visual_model)
    viz.initViewer(viewer=vis)
    viz.loadViewerModel(rootNodeName=root)
    geoms = list(visual_model.geometryObjects)
    node_names = [viz.getViewerNodeName(g, pin.GeometryType.VISUAL) for g in geoms]
    link_names = tuple(model.frames[g.parentFrame].name for g in geoms)
    return viz, node_names, link_names


def _set_stage(
    vis: Any, mg: Any, hip_x_m: np.ndarray, lane_y_m: tuple[float, ...] = (0.0,)
) -> tuple[float, float, float]:
    """Centre the walk, set background and camera, draw the ground; return the scene offset."""
    x_lo, x_hi = float(np.min(hip_x_m)) - 0.4, float(np.max(hip_x_m)) + 0.4
    y_c = 0.5 * (min(lane_y_m) + max(lane_y_m))
    x_c, z_c = 0.5 * (x_lo + x_hi), 0.6
    offset = (-x_c, -y_c, -z_c)
    vis.set_transform(_translation(*offset))
    vis["/Grid"].set_property("visible", False)
    vis["/Axes"].set_property("visible", False)
    vis["/Background"].set_property("top_color", [0.97, 0.97, 0.97])
    vis["/Background"].set_property("bottom_color", [0.80, 0.83, 0.88])
    width_y = max(lane_y_m) - min(lane_y_m)
    distance = max(2.0, 0.45 * (x_hi - x_lo) + 1.2) + 0.5 * width_y
    # the camera sits in meshcat's y-up "rotated" frame: (x, z_world, -y_world); it
    # looks at the world origin, where the offset above puts the middle of the walk.
    # Several lanes: seen from higher up, so that the robot behind shows above the other.
    rise = 0.25 + 0.45 * min(width_y, 1.0)
    vis["/Cameras/default/rotated/<object>"].set_property(
        "position", [0.0, rise * distance, distance]
    )
    ground_len = (x_hi - x_lo) + 3.0
    vis["ground"].set_object(
        mg.Box([ground_len, 1.2 + width_y, 0.02]), mg.MeshLambertMaterial(color=_GROUND_COLOR)
    )
    vis["ground"].set_transform(_translation(x_c, y_c, -0.01))
    return offset


def _draw_footprints(
    vis: Any, mg: Any, prints: tuple[Footprint, ...], y_m: float = 0.0, prefix: str = ""
) -> None:
    """Draw one flat translucent box per footprint under ``/meshcat/footprints[/prefix]``."""
    base = f"footprints/{prefix}" if prefix else "footprints"
    vis[base].delete()
    for i, fp in enumerate(prints):
        length = max(fp.toe_x_m - fp.heel_x_m, 1e-3)
        node = vis[f"{base}/{i:02d}_{fp.side}"]
        node.set_object(
            mg.Box([length, 0.07, 0.002]),
            mg.MeshLambertMaterial(color=_SIDE_COLOR[fp.side], opacity=0.55, transparent=True),
        )
        x = 0.5 * (fp.heel_x_m + fp.toe_x_m)
        node.set_transform(_translation(x, y_m + _LEG_Y_M[fp.side], 0.001))


def _draw_arrow(vis: Any, mg: Any, path: str = "push/arrow") -> Any:
    """Draw the (hidden) unit push arrow, tip at its origin along local +y; return its node."""
    arrow = vis[path]
    arrow["shaft"].set_object(mg.Cylinder(0.8, 0.012), mg.MeshLambertMaterial(color=_ARROW_COLOR))
    arrow["shaft"].set_transform(_translation(0.0, -0.6, 0.0))
    arrow["head"].set_object(
        mg.Cylinder(0.2, radiusTop=0.0, radiusBottom=0.035),
        mg.MeshLambertMaterial(color=_ARROW_COLOR),
    )
    arrow["head"].set_transform(_translation(0.0, -0.1, 0.0))
    arrow.set_property("visible", False)
    return arrow


def _text_panel(mg: Any, text: str, size_m: float, color: int = 0xFFFFFF) -> tuple[Any, Any]:
    """Geometry and material of a square panel showing ``text`` (meshcat's ``_text`` texture).

    The panel lies in the local x-y plane; :data:`_FACE_CAMERA` turns it upright,
    facing the default camera (-y).
    """
    texture = mg.GenericTexture(
        {"type": "_text", "text": text, "font_size": 56, "font_face": "sans-serif"}
    )
    # front side only: the back face would show the text mirrored through the panel
    material = mg.MeshBasicMaterial(map=texture, transparent=True, color=color, side=0)
    return mg.Box([size_m, size_m, 0.001]), material


#: Rotation by +90 degrees about x: local z -> world -y, local y -> world z.
_FACE_CAMERA = np.array([[1, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]], dtype=float)


def _placed(x: float, y: float, z: float) -> np.ndarray:
    T = _FACE_CAMERA.copy()
    T[:3, 3] = (x, y, z)
    return T


def _geometry_poses(model: Any, visual_model: Any, q9: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Position (g, k, 3) and quaternion (g, k, 4; x, y, z, w) of every visual at every frame.

    Each quaternion track is kept on one hemisphere (smooth interpolation).
    """
    import pinocchio as pin

    n_geoms = len(visual_model.geometryObjects)
    data = model.createData()
    geom_data = visual_model.createData()
    pos = np.empty((n_geoms, len(q9), 3))
    quat = np.empty((n_geoms, len(q9), 4))
    for k, q in enumerate(q9):
        pin.forwardKinematics(model, data, q)
        pin.updateGeometryPlacements(model, data, visual_model, geom_data)
        for g in range(n_geoms):
            M = geom_data.oMg[g]
            pos[g, k] = M.translation
            quat[g, k] = pin.Quaternion(M.rotation).coeffs()  # x, y, z, w
    flip = np.sum(quat[:, 1:] * quat[:, :-1], axis=2) < 0
    sign = np.concatenate([np.ones((n_geoms, 1)), np.cumprod(np.where(flip, -1.0, 1.0), 1)], 1)
    quat *= sign[:, :, None]
    return pos, quat


def _robot_clips(
    meshcat: Any, vis: Any, node_names: list[str], pos: np.ndarray, quat: np.ndarray, fps: float
) -> dict[str, Any]:
    """Animation clips (position and quaternion tracks) of the robot's visuals, by path."""
    clip_type = meshcat.animation.AnimationClip
    track_type = meshcat.animation.AnimationTrack
    keys = list(range(pos.shape[1]))
    clips = {}
    for g, name in enumerate(node_names):
        tracks = {
            "position": track_type("position", "vector3", keys, pos[g].tolist()),
            "quaternion": track_type("quaternion", "quaternion", keys, quat[g].tolist()),
        }
        clips[vis[name].path] = clip_type(tracks=tracks, fps=fps)
    return clips


def _arrow_clip(
    meshcat: Any, frames: Frames, scale_m_per_N: float, y_m: float = _ARROW_Y_M
) -> tuple[Any, np.ndarray]:
    """Animation clip of the push arrow (pose, scale, visibility) and the frames it acts in."""
    clip_type = meshcat.animation.AnimationClip
    track_type = meshcat.animation.AnimationTrack
    keys = list(range(frames.n_frames))
    tip = frames.q9[:, :2]
    poses = [_arrow_pose(tip[k], frames.hip_force_world_N[k], scale_m_per_N, y_m) for k in keys]
    acting = np.hypot(*frames.hip_force_world_N.T) > 0.0
    clip = clip_type(
        tracks={
            "position": track_type("position", "vector3", keys, [p[0] for p in poses]),
            "quaternion": track_type("quaternion", "quaternion", keys, [p[1] for p in poses]),
            "scale": track_type("scale", "vector3", keys, [p[2] for p in poses]),
            "visible": track_type("visible", "boolean", keys, [bool(a) for a in acting]),
        },
        fps=frames.fps,
    )
    return clip, acting


def _shown_clip(meshcat: Any, fps: float, visible: np.ndarray, xz: np.ndarray, y_m: float) -> Any:
    """Clip of a camera-facing marker: visible where ``visible``, at (x, y_m, z) per frame."""
    clip_type = meshcat.animation.AnimationClip
    track_type = meshcat.animation.AnimationTrack
    keys = list(range(len(visible)))
    position = [[float(x), y_m, float(z)] for x, z in xz]
    return clip_type(
        tracks={
            "position": track_type("position", "vector3", keys, position),
            "visible": track_type("visible", "boolean", keys, [bool(v) for v in visible]),
        },
        fps=fps,
    )


def _hold(frames: Frames, n: int) -> Frames:
    """``frames`` lengthened to ``n`` frames by holding the last one (no force while held)."""
    extra = n - frames.n_frames
    if extra <= 0:
        return frames
    return Frames(
        fps=frames.fps,
        speed=frames.speed,
        time_s=np.concatenate([frames.time_s, np.full(extra, frames.time_s[-1])]),
        q9=np.concatenate([frames.q9, np.repeat(frames.q9[-1:], extra, axis=0)]),
        hip_force_world_N=np.concatenate([frames.hip_force_world_N, np.zeros((extra, 2))]),
    )


def _as_runs(motion: Any) -> list[Any]:
    """Turn a WalkMotion, a ShownRun or a sequence of ShownRun into a list of ShownRun."""
    from twistwalk.viz.runs import ShownRun

    if isinstance(motion, WalkMotion):
        return [ShownRun(name=Path(motion.source).parent.name or motion.source, motion=motion)]
    if isinstance(motion, ShownRun):
        return [motion]
    runs = list(motion)
    if not runs or not all(isinstance(r, ShownRun) for r in runs):
        raise ParameterError("build_scene needs a WalkMotion or a non-empty sequence of ShownRun")
    names = [r.name for r in runs]
    if len(set(names)) != len(names):
        raise ParameterError(f"the runs shown need distinct names, got {names}")
    return runs


_NODE_NAME = re.compile(r"[^A-Za-z0-9_.-]+")


@dataclass(frozen=True)
class _RunScene:
    """What :func:`_draw_run` drew for one run."""

    paths: tuple[str, ...]
    links: tuple[str, ...]
    footprints: tuple[Footprint, ...]
    push_frames: int
    texts: RunTexts


def _draw_run(
    meshcat: Any, vis: Any, anim: Any, run: Any, frames: Frames, biped: Biped, lane: tuple
) -> _RunScene:
    """Robot, footprints, push arrow and labels of one run in its lane; clips into ``anim``."""
    mg = meshcat.geometry
    y_m, key, force_scale = lane
    model = biped.floating_model
    visual_model = _visual_model(biped)
    root = ROBOT_NODE if key is None else f"{ROBOT_NODE}/{key}"
    viz, node_names, link_names = _load_robot(vis, model, visual_model, root)
    prints = find_footprints(run.motion, biped)
    _draw_footprints(vis, mg, prints, y_m, key or "")
    base = "push" if key is None else f"push/{key}"
    arrow = _draw_arrow(vis, mg, f"{base}/arrow")
    pos, quat = _geometry_poses(model, visual_model, frames.q9)
    pos[:, :, 1] += y_m
    anim.clips.update(_robot_clips(meshcat, vis, node_names, pos, quat, frames.fps))
    arrow_clip, acting = _arrow_clip(meshcat, frames, force_scale, y_m + _ARROW_Y_M)
    anim.clips[arrow.path] = arrow_clip
    label = vis[f"{base}/label"]
    peak = float(np.max(np.hypot(*frames.hip_force_world_N.T), initial=0.0))
    label.set_object(*_text_panel(mg, f"push {peak:.0f} N", 0.45))
    label.set_property("visible", False)
    label.set_transform(_placed(float(frames.q9[0, 0]), y_m - 0.2, 1.0))
    hip_xz = frames.q9[:, :2] + np.array([-0.3, 0.1])  # over the shaft, behind the hip
    anim.clips[label.path] = _shown_clip(meshcat, frames.fps, acting, hip_xz, y_m - 0.2)
    r = run.motion
    texts = run_texts(
        run.name, frames.time_s, float(r.time_s[-1]), frames.hip_force_world_N,
        run.step_index, r.time_s, run.fell, run.fall_time_s, run.fall_reason,
    )  # fmt: skip
    if texts.fall_from >= 0:
        _draw_fall_marker(meshcat, vis, anim, key, frames, texts.fall_from, y_m)
    if key is not None:
        name_panel = vis[f"labels/{key}"]
        name_panel.set_object(*_text_panel(mg, run.name, 0.9))
        name_panel.set_transform(_placed(float(frames.q9[0, 0]) - 0.75, y_m, 0.55))
    viz.display(frames.q9[0])
    return _RunScene(
        paths=tuple(vis[name].path.lower() for name in node_names),
        links=link_names,
        footprints=prints,
        push_frames=int(np.count_nonzero(acting)),
        texts=texts,
    )


def _draw_fall_marker(
    meshcat: Any, vis: Any, anim: Any, key: str | None, frames: Frames, fall_from: int, y_m: float
) -> None:
    """Draw a red disc on the ground under the hip and a red "FELL" panel from the fall on."""
    mg = meshcat.geometry
    base = "fall" if key is None else f"fall/{key}"
    visible = np.arange(frames.n_frames) >= fall_from
    x_fall = float(frames.q9[fall_from, 0])
    disc = vis[f"{base}/disc"]
    disc.set_object(mg.Cylinder(0.004, 0.22), mg.MeshLambertMaterial(color=0xC8102E, opacity=0.6))
    disc.set_property("visible", False)
    # meshcat's cylinders stand along local y: turned so (y -> z) they lie on the ground;
    # the clip animates the position only, so the rotation stays
    disc.set_transform(_placed(x_fall, y_m, 0.003))
    ground = np.column_stack([np.full(frames.n_frames, x_fall), np.full(frames.n_frames, 0.003)])
    anim.clips[disc.path] = _shown_clip(meshcat, frames.fps, visible, ground, y_m)
    panel = vis[f"{base}/label"]
    panel.set_object(*_text_panel(mg, "FELL", 0.6))
    panel.set_property("visible", False)
    panel.set_transform(_placed(x_fall, y_m, 1.55))
    above = np.column_stack([np.full(frames.n_frames, x_fall), np.full(frames.n_frames, 1.55)])
    anim.clips[panel.path] = _shown_clip(meshcat, frames.fps, visible, above, y_m)


# Long by its docstring (8 parameters) and the 13 fields of the SceneInfo it returns;
# drawing each run is _draw_run, the code is ~40 lines.
def build_scene(
    vis: Any,
    motion: Any,
    biped: Biped | None = None,
    fps: float = DEFAULT_FPS,
    speed: float = 1.0,
    play: bool = True,
    repetitions: int = 1,
    force_scale_m_per_N: float = DEFAULT_FORCE_SCALE_M_PER_N,
) -> SceneInfo:
    """Draw the robot(s), ground, footprints, hip push and texts in ``vis``; load the animation.

    Parameters
    ----------
    vis : meshcat.Visualizer
        The visualizer (its root path, ``/meshcat``).
    motion : WalkMotion, ShownRun or sequence of ShownRun
        The walk, or the runs to show side by side (lanes ``LANE_SPACING_M`` apart
        in +y, the first in front, each with its name written next to it).
    biped : Biped, optional
        The robot (default: the bundled URDF).
    fps : float
        Display frames per second of the animation.
    speed : float
        Playback speed (motion seconds per display second).
    play : bool
        Start playing as soon as a browser shows the scene.
    repetitions : int
        How many times the animation plays (meshcat's option).
    force_scale_m_per_N : float
        Arrow length per newton of hip force.

    Returns
    -------
    SceneInfo
        Paths, frame count and what was drawn.

    Notes
    -----
    The animation ends on the last recorded state of every run (a run that ends
    earlier than another holds its last frame), and meshcat clamps the clips
    when they finish, so a run that fell ends on, and keeps showing, the posture
    in which it fell, with its fall banner.
    """
    meshcat = import_meshcat()
    biped = _default_biped(biped)
    runs = _as_runs(motion)
    resampled = [resample(r.motion, fps, speed) for r in runs]
    n = max(f.n_frames for f in resampled)
    frames = [_hold(f, n) for f in resampled]
    lanes = tuple(i * LANE_SPACING_M for i in range(len(runs)))
    offset = _set_stage(vis, meshcat.geometry, np.concatenate([f.q9[:, 0] for f in frames]), lanes)
    anim = meshcat.animation.Animation(default_framerate=frames[0].fps)
    multi = len(runs) > 1
    drawn = []
    keys: list[str | None] = []
    for i, run in enumerate(runs):  # meshcat path names: safe characters, distinct
        key = _NODE_NAME.sub("_", run.name) if multi else None
        keys.append(f"{key}_{i}" if key is not None and key in keys else key)
    for run, fr, y, key in zip(runs, frames, lanes, keys, strict=True):
        drawn.append(_draw_run(meshcat, vis, anim, run, fr, biped, (y, key, force_scale_m_per_N)))
    vis[OVERLAY_NODE].set_property(
        OVERLAY_PROPERTY, {"fps": frames[0].fps, "runs": [d.texts.as_json() for d in drawn]}
    )
    vis.set_animation(anim, play=play, repetitions=int(repetitions))
    return SceneInfo(
        robot_paths=tuple(p for d in drawn for p in d.paths),
        link_names=tuple(link for d in drawn for link in d.links),
        n_frames=n,
        fps=frames[0].fps,
        speed=frames[0].speed,
        animation_duration_s=(n - 1) / frames[0].fps,
        motion_time_s=(
            min(float(r.motion.time_s[0]) for r in runs),
            max(float(r.motion.time_s[-1]) for r in runs),
        ),
        footprints=tuple(fp for d in drawn for fp in d.footprints),
        push_frames=sum(d.push_frames for d in drawn),
        scene_offset_m=offset,
        run_names=tuple(r.name for r in runs),
        lane_y_m=lanes,
        texts=tuple(d.texts for d in drawn),
    )


__all__ = [
    "DEFAULT_FORCE_SCALE_M_PER_N",
    "LANE_SPACING_M",
    "ROBOT_NODE",
    "SceneInfo",
    "build_scene",
]
