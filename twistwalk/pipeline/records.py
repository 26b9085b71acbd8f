"""The typed record of a walking run: :class:`RunRecord`, the content of ``run.npz``.

A :class:`RunRecord` joins, per controller call n (aligned with the
simulator's states), the simulator's result and the controller's log; it is
built by :func:`record_run` and written to / read from ``run.npz`` by
:meth:`RunRecord.to_npz_dict` / :meth:`RunRecord.from_npz` (the field names
are the file's array names, documented in :mod:`twistwalk.pipeline`). It is a
read-only mapping from those names to arrays too, so the figures
(:mod:`twistwalk.viz.plots`) read a record and a loaded ``run.npz`` alike.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field, fields
from typing import TYPE_CHECKING, Any

import numpy as np

from twistwalk.errors import ShapeError
from twistwalk.model.biped import ROBOT
from twistwalk.model.feet import corner_positions
from twistwalk.viz.skeleton import skeleton_point_names

if TYPE_CHECKING:
    from twistwalk.control.walking import ControllerLog
    from twistwalk.gaitopt.reference import Reference
    from twistwalk.model.biped import Biped
    from twistwalk.pipeline.scenario import ScenarioOptions
    from twistwalk.sim.result import SimResult

__all__ = [
    "SKELETON_POINTS",
    "PlanarPose",
    "RunRecord",
    "corner_points",
    "planar_joint_poses",
    "record_run",
    "skeleton_points",
]

#: The stick-figure points of ``skeleton_m``, in order: the model's robot's
#: (:func:`~twistwalk.viz.skeleton.skeleton_point_names`; torso mark, hip, then each
#: leg's joints below the hip and its contact corners, left leg first).
SKELETON_POINTS: tuple[str, ...] = skeleton_point_names(ROBOT)

#: Shape after the first (per-call) axis of every per-call array of a record.
_PER_CALL_SHAPES: dict[str, tuple[int, ...]] = {
    "time_s": (),
    "q9": (9,),
    "v9": (9,),
    "torque_Nm": (6,),
    "external_force_world_N": (2,),
    "contact_active": (4,),
    "contact_impulse_Ns": (4, 2),
    "corner_position_m": (4, 2),
    "corner_velocity_m_s": (4, 2),
    "pgs_iterations": (),
    "pgs_residual": (),
    "kinetic_energy_J": (),
    "potential_energy_J": (),
    "stance": (),
    "step_index": (),
    "t_ref_s": (),
    "q_stance": (6,),
    "v_stance": (6,),
    "q_ref": (6,),
    "v_ref": (6,),
    "a_ref": (6,),
    "e1": (6,),
    "e2": (6,),
    "u": (6,),
    "torque_stance_Nm": (6,),
    "saturated": (6,),
    "impact_phase": (),
    "zmp_bounded": (),
    "projection_status": (),
    "scuff": (),
    "skeleton_m": (len(SKELETON_POINTS), 2),
    "measured_q9": (9,),
    "measured_v9": (9,),
    "commanded_torque_Nm": (6,),
}
#: Arrays of the parasitic loop, absent from older files (then: the true state, the torques).
_PARASITIC_DEFAULTS = {"measured_q9": "q9", "measured_v9": "v9", "commanded_torque_Nm": "torque_Nm"}

#: Fields stored as 0-d arrays in ``run.npz``.
_SCALARS = ("dt_s", "settling_time_s", "step_length_ref_m")


@dataclass(frozen=True, eq=False)
class RunRecord(Mapping[str, np.ndarray]):
    """Everything recorded of a walking run, per controller call (n calls).

    The attributes are the arrays of ``run.npz`` (same names, same values;
    shapes and meanings in :mod:`twistwalk.pipeline`). Per-call arrays have
    first axis n; ``impact_times_s`` holds the impacts detected up to the last
    recorded call, ``scuff_times_s`` the scuffs (swing-foot touches not taken
    as a landing) up to it; ``projection_status`` (n,) is the
    :class:`~twistwalk.control.feasible.ProjectionStatus` value of each call
    (-1: no projection), ``zmp_bounded`` (n,) whether the projection changed the
    command, ``scuff`` (n,) whether the call saw a scuff;
    ``initial_error_direction`` (6,) is the direction of the initial error
    (max-norm 1, zeros when none); ``epsilon`` (6,) is the boundary layer per joint; ``dt_s``,
    ``settling_time_s`` and ``step_length_ref_m`` are numbers (0-d arrays in
    the file). Indexing by name (``record["time_s"]``) gives the file's array.
    """

    time_s: np.ndarray
    q9: np.ndarray
    v9: np.ndarray
    torque_Nm: np.ndarray
    external_force_world_N: np.ndarray
    contact_active: np.ndarray
    contact_impulse_Ns: np.ndarray
    corner_position_m: np.ndarray
    corner_velocity_m_s: np.ndarray
    pgs_iterations: np.ndarray
    pgs_residual: np.ndarray
    kinetic_energy_J: np.ndarray
    potential_energy_J: np.ndarray
    stance: np.ndarray
    step_index: np.ndarray
    t_ref_s: np.ndarray
    q_stance: np.ndarray
    v_stance: np.ndarray
    q_ref: np.ndarray
    v_ref: np.ndarray
    a_ref: np.ndarray
    e1: np.ndarray
    e2: np.ndarray
    u: np.ndarray
    torque_stance_Nm: np.ndarray
    saturated: np.ndarray
    impact_phase: np.ndarray
    zmp_bounded: np.ndarray
    projection_status: np.ndarray
    scuff: np.ndarray
    impact_times_s: np.ndarray
    epsilon: np.ndarray
    dt_s: float
    settling_time_s: float
    step_length_ref_m: float
    skeleton_m: np.ndarray
    scuff_times_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    initial_error_direction: np.ndarray = field(default_factory=lambda: np.zeros(6))
    measured_q9: np.ndarray | None = None
    measured_v9: np.ndarray | None = None
    commanded_torque_Nm: np.ndarray | None = None

    def __post_init__(self) -> None:
        n = np.shape(self.time_s)[0] if np.ndim(self.time_s) == 1 else -1
        if n < 0:
            raise ShapeError(f"time_s has shape {np.shape(self.time_s)}, expected (n,)")
        for name, source in _PARASITIC_DEFAULTS.items():  # no parasitic loop: what it saw
            if getattr(self, name) is None:
                object.__setattr__(self, name, getattr(self, source))
        for name, tail in _PER_CALL_SHAPES.items():
            shape = np.shape(getattr(self, name))
            if shape != (n, *tail):
                raise ShapeError(f"{name} has shape {shape}, expected {(n, *tail)} (n = {n} calls)")
        if np.ndim(self.impact_times_s) != 1:
            raise ShapeError(f"impact_times_s has shape {np.shape(self.impact_times_s)}, "
                             "expected (m,)")  # fmt: skip
        if np.ndim(self.scuff_times_s) != 1:
            raise ShapeError(f"scuff_times_s has shape {np.shape(self.scuff_times_s)}, "
                             "expected (k,)")  # fmt: skip
        if np.shape(self.initial_error_direction) != (6,):
            shape = np.shape(self.initial_error_direction)
            raise ShapeError(f"initial_error_direction has shape {shape}, expected (6,)")
        if np.shape(self.epsilon) != (6,):
            raise ShapeError(f"epsilon has shape {np.shape(self.epsilon)}, expected (6,)")

    @property
    def calls(self) -> int:
        """Number of recorded controller calls n."""
        return int(self.time_s.shape[0])

    # ------------------------------------------------------------ the run.npz view
    def __getitem__(self, name: str) -> np.ndarray:
        """Return the ``run.npz`` array of that name (numbers as 0-d arrays)."""
        if name not in _NAMES:
            raise KeyError(name)
        value = getattr(self, name)
        return np.asarray(value) if name in _SCALARS else value

    def __iter__(self) -> Iterator[str]:
        """Iterate over the ``run.npz`` array names, in file order."""
        return iter(_NAMES)

    def __len__(self) -> int:
        """Return the number of arrays in ``run.npz``."""
        return len(_NAMES)

    __hash__ = object.__hash__

    def __eq__(self, other: object) -> bool:
        """Identity (arrays have no single truth value)."""
        return self is other

    def to_npz_dict(self) -> dict[str, np.ndarray]:
        """Return the arrays of ``run.npz`` by name (the file's content, in order)."""
        return {name: self[name] for name in _NAMES}

    @classmethod
    def from_npz(cls, arrays: Mapping[str, Any]) -> RunRecord:
        """Build a record from the arrays of a ``run.npz`` (e.g. ``np.load(path)``)."""
        missing = [name for name in _NAMES if name not in arrays and name not in
                   _PARASITIC_DEFAULTS]  # fmt: skip
        if missing:
            raise ShapeError(f"run.npz lacks the arrays {missing}; write it with write_outputs")
        values: dict[str, Any] = {}
        for name in _NAMES:
            if name not in arrays:
                continue
            arr = np.asarray(arrays[name])
            values[name] = float(arr) if name in _SCALARS else arr
        return cls(**values)


_NAMES: tuple[str, ...] = tuple(f.name for f in fields(RunRecord))


@dataclass(frozen=True, eq=False)
class PlanarPose:
    """World placements of one joint frame for n states, in the sagittal plane.

    The rotation is R = [[r00, 0, r02], [0, 1, 0], [r20, 0, r22]] (a pitch about +y)
    and the origin (x_m, z_m); every attribute has shape (n,).
    """

    r00: np.ndarray
    r02: np.ndarray
    r20: np.ndarray
    r22: np.ndarray
    x_m: np.ndarray
    z_m: np.ndarray

    def __post_init__(self) -> None:
        shapes = {np.shape(getattr(self, f.name)) for f in fields(self)}
        if len(shapes) != 1 or len(next(iter(shapes))) != 1:
            raise ShapeError(f"PlanarPose arrays have shapes {sorted(shapes)}; all must be (n,)")

    def point_xz(self, offset_m: np.ndarray) -> np.ndarray:
        """World (x, z) of a point at ``offset_m`` (x, y, z) in the frame: (n, 2).

        Pinocchio's ``SE3.act`` (``R @ p + t``), term by term in its order.
        """
        ox, _, oz = (float(v) for v in offset_m)
        return np.stack(
            [
                (self.r00 * ox + self.r02 * oz) + self.x_m,
                (self.r20 * ox + self.r22 * oz) + self.z_m,
            ],
            axis=-1,
        )

    def child(self, offset_m: np.ndarray, pitch_rad: np.ndarray) -> PlanarPose:
        """Pose of a revolute-y joint at ``offset_m`` (x, y, z) here, turned by ``pitch_rad``.

        Pinocchio's ``oMi = oMparent * (placement * Ry(q))`` with an identity placement
        rotation, product by product in its order (so the result is bit-identical).
        """
        c, s = np.cos(pitch_rad), np.sin(pitch_rad)
        origin = self.point_xz(offset_m)
        return PlanarPose(
            r00=self.r00 * c + self.r02 * -s,
            r02=self.r00 * s + self.r02 * c,
            r20=self.r20 * c + self.r22 * -s,
            r22=self.r20 * s + self.r22 * c,
            x_m=origin[:, 0],
            z_m=origin[:, 1],
        )


def _planar_chain(model: Any) -> list[tuple[int, int]] | None:
    """(parent, q index) of the joints 2.. of a planar chain, or None if the model is not one.

    A planar chain: joint 1 a composite PX, PZ, RY and every other joint an RY, all
    placements without rotation.
    """
    if model.njoints < 2 or model.joints[1].shortname() != "JointModelComposite":
        return None
    root = model.joints[1].extract()
    kinds = [j.shortname() for j in root.joints]
    eye = np.eye(3)
    if (
        kinds != ["JointModelPX", "JointModelPZ", "JointModelRY"]
        or not all(np.array_equal(p.homogeneous, np.eye(4)) for p in root.jointPlacements)
        or not np.array_equal(model.jointPlacements[1].homogeneous, np.eye(4))
    ):
        return None
    chain = []
    for i in range(2, model.njoints):
        if model.joints[i].shortname() != "JointModelRY" or not np.array_equal(
            model.jointPlacements[i].rotation, eye
        ):
            return None
        chain.append((model.parents[i], model.idx_qs[i]))
    return chain


def planar_joint_poses(model: Any, q9: np.ndarray) -> list[PlanarPose] | None:
    """World pose of every joint of a planar 9-DOF model for all rows of ``q9`` (n, 9).

    Index i is Pinocchio's joint i (0, the universe, is None) and equals
    ``forwardKinematics``' ``oMi[i]`` bit for bit (the same products in the same
    order, numpy over all rows at once). None when the model is not a planar chain
    (root PX, PZ, RY and revolute-y joints): then use Pinocchio.
    """
    chain = _planar_chain(model)
    if chain is None:
        return None
    q9 = np.asarray(q9, dtype=float)
    qr = model.idx_qs[1]
    c, s = np.cos(q9[:, qr + 2]), np.sin(q9[:, qr + 2])
    # the composite's placement is a product with identities: sums with zeros (-0.0 -> 0.0)
    root = (c + 0.0, s + 0.0, -s + 0.0, c + 0.0, q9[:, qr] + 0.0, q9[:, qr + 1] + 0.0)
    poses: list[Any] = [None, PlanarPose(*root)]
    for i, (parent, iq) in enumerate(chain, start=2):
        poses.append(poses[parent].child(model.jointPlacements[i].translation, q9[:, iq]))
    return poses


def corner_points(biped: Biped, q9: np.ndarray) -> np.ndarray:
    """Return the contact corners of every state, (n, 4, 2), as ``feet.corner_positions``.

    The same numbers, bit for bit, all states at once (:func:`planar_joint_poses`);
    :func:`~twistwalk.model.feet.corner_positions` itself for a model that is not a
    planar chain.
    """
    q9 = np.asarray(q9, dtype=float)
    poses = planar_joint_poses(biped.floating_model, q9) if len(q9) else None
    return corner_positions(biped, q9) if poses is None else _corners(biped, poses)


def _corners(biped: Biped, poses: list[PlanarPose]) -> np.ndarray:
    """Return the contact corners (n, 4, 2) from the poses of :func:`planar_joint_poses`."""
    fm = biped.floating_model
    frames = [fm.frames[biped.frame_ids[name]] for name in biped.robot.contact_frames]
    return np.stack(
        [poses[f.parentJoint].point_xz(f.placement.translation) for f in frames], axis=1
    )


def skeleton_points(biped: Biped, q9: np.ndarray) -> np.ndarray:
    """Stick-figure points (x, z) of every state, (n, points, 2), in :data:`SKELETON_POINTS` order.

    The torso mark is the point at twice the torso's centre of mass offset; the
    heel and toe points are the contact corners
    (:func:`twistwalk.model.feet.corner_positions`). All states at once
    (:func:`planar_joint_poses`: the numbers of Pinocchio's
    ``forwardKinematics``, bit for bit); Pinocchio state by state for a model that
    is not a planar chain.
    """
    q9 = np.asarray(q9, dtype=float)
    fm = biped.floating_model
    names = skeleton_point_names(biped.robot)
    out = np.empty((len(q9), len(names), 2))
    if not len(q9):
        return out
    poses = planar_joint_poses(fm, q9)
    if poses is None:
        _joint_points_pinocchio(biped, q9, out)
        corners = corner_positions(biped, q9)
    else:
        out[:, 0] = poses[1].point_xz(2.0 * fm.inertias[1].lever)
        out[:, 1] = np.stack([poses[1].x_m, poses[1].z_m], axis=-1)
        for col, name in _joint_points(biped.robot):
            pose = poses[fm.getJointId(name)]
            out[:, col] = np.stack([pose.x_m, pose.z_m], axis=-1)
        corners = _corners(biped, poses)
    for i, frame in enumerate(biped.robot.contact_frames):
        out[:, names.index(frame)] = corners[:, i]
    return out


def _joint_points(robot: Any) -> tuple[tuple[int, str], ...]:
    """Return the skeleton's columns that are joint origins, and their joints (below the hip)."""
    names = skeleton_point_names(robot)
    return tuple((names.index(j), j) for leg in robot.legs for j in leg.joints[1:])


def _joint_points_pinocchio(biped: Biped, q9: np.ndarray, out: np.ndarray) -> None:
    """Fill the torso, hip and joint points of ``out`` by Pinocchio, state by state."""
    import pinocchio as pin

    fm, fd = biped.floating_model, biped.floating_data
    joint_points = _joint_points(biped.robot)
    ids = [fm.getJointId(name) for _, name in joint_points]
    lever = fm.inertias[1].lever  # torso CoM in the torso frame
    for k, q in enumerate(q9):
        pin.forwardKinematics(fm, fd, q)
        torso = fd.oMi[1]
        out[k, 0] = (torso.act(2.0 * lever))[[0, 2]]
        out[k, 1] = torso.translation[[0, 2]]
        for (col, _), jid in zip(joint_points, ids, strict=True):
            out[k, col] = fd.oMi[jid].translation[[0, 2]]


def record_run(
    biped: Biped,
    sim: SimResult,
    log: ControllerLog,
    options: ScenarioOptions,
    reference: Reference,
    initial_error_direction: np.ndarray | None = None,
    parasitic: dict[str, np.ndarray] | None = None,
) -> RunRecord:
    """Join the simulator's result and the controller's log into a :class:`RunRecord`.

    ``parasitic``: :meth:`~twistwalk.sim.parasitic.ParasiticLoop.record` of the run's
    loop (what the controller measured and commanded); None: the true state and torques.
    """
    n = min(len(log.time_s), len(sim.torque_Nm))
    if np.max(np.abs(log.time_s[:n] - sim.time_s[:n]), initial=0.0) > 1e-9:
        raise RuntimeError("controller log and simulation are not aligned")  # a bug, not input
    idx = [sim.contact_frames.index(f) for f in biped.robot.contact_frames]
    ext = sim.external_force_N[:n].sum(axis=1) if sim.external_force_N.size else np.zeros((n, 2))
    impacts = log.impact_times_s
    scuffs = log.scuff_times_s
    if n:
        impacts = impacts[impacts <= sim.time_s[n - 1] + 1e-12]
        scuffs = scuffs[scuffs <= sim.time_s[n - 1] + 1e-12]
    direction = np.zeros(6) if initial_error_direction is None else initial_error_direction
    q9 = sim.q9[:n]
    return RunRecord(
        time_s=sim.time_s[:n],
        q9=q9,
        v9=sim.v9[:n],
        torque_Nm=sim.torque_Nm[:n],
        external_force_world_N=ext,
        contact_active=sim.contact_active[:n][:, idx],
        contact_impulse_Ns=sim.contact_impulse_Ns[:n][:, idx],
        corner_position_m=sim.corner_position_m[:n][:, idx],
        corner_velocity_m_s=sim.corner_velocity_m_s[:n][:, idx],
        pgs_iterations=sim.pgs_iterations[:n],
        pgs_residual=sim.pgs_residual[:n],
        kinetic_energy_J=sim.kinetic_energy_J[:n],
        potential_energy_J=sim.potential_energy_J[:n],
        stance=log.stance[:n],
        step_index=log.step_index[:n],
        t_ref_s=log.t_ref_s[:n],
        q_stance=log.q[:n],
        v_stance=log.v[:n],
        q_ref=log.q_ref[:n],
        v_ref=log.v_ref[:n],
        a_ref=log.a_ref[:n],
        e1=log.e1[:n],
        e2=log.e2[:n],
        u=log.u[:n],
        torque_stance_Nm=log.torque_stance_Nm[:n],
        saturated=log.saturated[:n],
        impact_phase=log.impact_phase[:n],
        zmp_bounded=log.zmp_bounded[:n],
        projection_status=log.projection_status[:n],
        scuff=log.scuff[:n],
        impact_times_s=impacts,
        scuff_times_s=np.asarray(scuffs, dtype=float),
        initial_error_direction=np.asarray(direction, dtype=float),
        epsilon=np.full(6, options.boundary_layer),
        dt_s=float(options.dt_s),
        settling_time_s=float(options.settling_time_s),
        step_length_ref_m=float(reference.options.step_length_m),
        skeleton_m=skeleton_points(biped, q9),
        **({} if parasitic is None else {
            "measured_q9": parasitic["measured_q9"][:n],
            "measured_v9": parasitic["measured_v9"][:n],
            "commanded_torque_Nm": parasitic["commanded_torque_Nm"][:n],
        }),
    )  # fmt: skip
