"""MuJoCo as a second engine: :class:`MujocoSimulator`, the own simulator's interface on MuJoCo.

The same closed loop as :class:`~twistwalk.sim.stepper.Simulator` on MuJoCo's soft
contacts, so that a walk can be checked against a second contact model:

* the robot is :func:`~twistwalk.sim.mjcf.mjcf_from_biped` of the same Pinocchio model,
  checked against it when the simulator is built (M, C v + g, corner Jacobians to
  1e-9, :func:`~twistwalk.sim.mjcf.check_mjcf`);
* ``run`` takes and returns the same things (``q9``, ``v9``, the controller,
  :class:`~twistwalk.sim.forces.ExternalForce`, ``on_step``, ``post_fall_s``) and
  returns a :class:`~twistwalk.sim.result.SimResult`, so every record, report,
  figure and the 3D view work on a MuJoCo run; ``metadata["engine"]`` says
  ``"mujoco"``;
* the controller gets a :class:`MujocoContact` (the
  :class:`~twistwalk.sim.protocol.ContactView` protocol: ``frames``, ``active``,
  ``force_N``; plus the corners' kinematics for fall checks);
* the fall checks are the own engine's (:class:`~twistwalk.sim.events.FallDetector`,
  its thresholds by :func:`~twistwalk.sim.events.fall_code`, its user ``check``),
  on the same definitions of the corners, the foot pitch and the slip of a flat foot.

One step ``k``, with MuJoCo's split step: ``mj_step1`` (kinematics, collisions and
velocities at state k), the state's record and checks, the controller,
the push as ``J^T F`` at the torso frame origin (``mj_applyFT``, scaled by the
step's overlap with its window), ``mj_step2`` (forces, constraint solve,
integration), then the contact forces of that step (``mj_contactForce``,
constant over the step), read from a contact sensor per corner that the compiled
model adds to :attr:`MujocoSimulator.mjcf` (one read of ``sensordata``; MuJoCo's
contact list only when a corner has several contacts or a new contact frame).

What differs from the own engine, by nature: contacts are soft (a corner
penetrates by an amount set by ``timeconst_s`` and ``dampratio``, and a landing
takes several steps); the solver statistics are MuJoCo's (``pgs_iterations``: its
iterations, ``pgs_residual``: the gradient norm of its last iteration,
``penetration_residual``: the deepest corner penetration in m), and the
complementarity and cone residuals of a rigid contact do not exist (NaN).
``contact_mode`` is STICK for a loaded corner moving slower than 1 mm/s, SLIDE±
for a faster one, SEPARATE for a corner in MuJoCo's contact list without load,
NONE otherwise.

MuJoCo is optional (``pip install "twistwalk[mujoco]"``); it is imported when a
:class:`MujocoSimulator` is built, with an install hint if it is missing.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numba
import numpy as np
import pinocchio as pin

from twistwalk.errors import EngineUnavailableError, ParameterError, SimulationError
from twistwalk.model.biped import Biped
from twistwalk.sim._kernels import mujoco_loop as _loop
from twistwalk.sim._kernels.kinematics import trajectory_corners
from twistwalk.sim._kernels.layout import NJ, NV
from twistwalk.sim._kernels.modes import ContactMode
from twistwalk.sim._kernels.mujoco_loop import (
    FEET_SIZE,
    MUJOCO_MAX_VALUE,
    STATE_SIZE,
    observe_state,
    record_contacts,
    store_torques,
)
from twistwalk.sim.contact_state import _compiled_entry
from twistwalk.sim.events import FallDetector, describe_fall
from twistwalk.sim.forces import ExternalForce
from twistwalk.sim.mjcf import check_mjcf, mjcf_from_biped
from twistwalk.sim.options import DEFAULT_DT_S, DEFAULT_FRICTION, SimOptions
from twistwalk.sim.result import SimResult
from twistwalk.sim.simmodel import build_sim_model
from twistwalk.sim.stepper import _checked_torques, _initial

__all__ = [
    "MUJOCO_CONES",
    "MUJOCO_INTEGRATORS",
    "MUJOCO_SOLVERS",
    "MujocoContact",
    "MujocoOptions",
    "MujocoSimulator",
    "import_mujoco",
]

MUJOCO_SOLVERS = ("Newton", "CG", "PGS")
MUJOCO_CONES = ("pyramidal", "elliptic")
MUJOCO_INTEGRATORS = ("Euler", "implicitfast", "implicit", "RK4")
NONE, SEPARATE, STICK = int(ContactMode.NONE), int(ContactMode.SEPARATE), int(ContactMode.STICK)
SLIDE_POS, SLIDE_NEG = int(ContactMode.SLIDE_POS), int(ContactMode.SLIDE_NEG)
#: A loaded corner moving faster than this along the ground counts as sliding (m/s).
SLIDE_SPEED_M_S = 1e-3
#: Each corner's MuJoCo contact sensor: the number of its contacts, the first one's force
#: (contact frame, as ``mj_contactForce``), distance, normal and first tangent (11 numbers).
_SENSOR_DATA = "found force dist normal tangent"


def _sensor_name(corner: str) -> str:
    return f"twistwalk_contact_{corner}"


def _with_contact_sensors(mjcf: str, corners: Sequence[str]) -> str:
    """Return the MJCF with a contact sensor per corner geom (read every step; no effect on motion).

    A sensor naming only ``geom2`` matches every contact of that corner, its normal turned
    to point at the corner, so the sensor's numbers are the contact list's, with the signs
    of the engine's sum (corner second: as listed; first: the frame's normal and tangent
    and the force's second tangent negated).
    """
    sensors = "".join(
        f'<contact name="{_sensor_name(c)}" geom2="{c}" num="1" data="{_SENSOR_DATA}"/>'
        for c in corners
    )
    head, tail = mjcf.rsplit("</mujoco>", 1)
    return f"{head}  <sensor>{sensors}</sensor>\n</mujoco>{tail}"


def import_mujoco() -> Any:
    """Import and return ``mujoco``, or raise :class:`EngineUnavailableError` with the fix."""
    try:
        import mujoco
    except ImportError:
        raise EngineUnavailableError(
            "the MuJoCo engine needs the mujoco package: pip install 'twistwalk[mujoco]' "
            "(or pip install mujoco)"
        ) from None
    return mujoco


@dataclass(frozen=True)
class MujocoOptions:
    """MuJoCo's contact and solver settings (every contact corner alike).

    Attributes
    ----------
    timeconst_s : float
        Contact time constant of ``solref`` (s; MuJoCo's default 0.02). Must be at
        least twice the time step (MuJoCo would clamp it silently; refused here).
    dampratio : float
        Damping ratio of ``solref`` (MuJoCo's default 1).
    friction_coefficient : float
        Coulomb coefficient of the corners (the own engine's default 0.7).
    sphere_radius_m : float
        Radius of the contact sphere at each corner (m; the sphere's lowest point is
        the corner when the foot is flat).
    solver : {'Newton', 'CG', 'PGS'}
        MuJoCo's constraint solver.
    cone : {'pyramidal', 'elliptic'}
        Friction cone.
    integrator : {'Euler', 'implicitfast', 'implicit', 'RK4'}
        MuJoCo's integrator (Euler: semi-implicit, as the own engine's).
    iterations : int
        Solver iteration cap.
    tolerance : float
        Solver tolerance.
    start_depth_m : float
        The robot starts this much lower than the given state (m, default 1e-4): a soft
        contact carries load only when it is penetrated, and a foot placed exactly on
        the floor carries nothing in the first steps (at h = 2e-3 a perturbed start
        tips the free foot within 46 ms; docs/transfer.md). 1e-4 m is about the static
        penetration of the default contact (0.03-0.5 mm for time constants of
        0.005-0.04 s). 0: the given state.
    """

    timeconst_s: float = 0.02
    dampratio: float = 1.0
    friction_coefficient: float = DEFAULT_FRICTION
    sphere_radius_m: float = 0.005
    solver: str = "Newton"
    cone: str = "pyramidal"
    integrator: str = "Euler"
    iterations: int = 100
    tolerance: float = 1e-8
    start_depth_m: float = 1e-4

    def __post_init__(self) -> None:
        for name in ("timeconst_s", "dampratio", "friction_coefficient", "sphere_radius_m",
                     "tolerance"):  # fmt: skip
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ParameterError(f"MujocoOptions.{name}={value!r} must be a number")
            if not (math.isfinite(value) and value > 0):
                raise ParameterError(f"MujocoOptions.{name}={value!r} must be a finite number > 0")
        for name, allowed in (("solver", MUJOCO_SOLVERS), ("cone", MUJOCO_CONES),
                              ("integrator", MUJOCO_INTEGRATORS)):  # fmt: skip
            if getattr(self, name) not in allowed:
                raise ParameterError(
                    f"MujocoOptions.{name}={getattr(self, name)!r} must be one of {list(allowed)}"
                )
        if not (
            isinstance(self.start_depth_m, (int, float))
            and not isinstance(self.start_depth_m, bool)
            and 0.0 <= self.start_depth_m < 0.01
        ):
            raise ParameterError(
                f"MujocoOptions.start_depth_m={self.start_depth_m!r} must be a number in "
                "[0, 0.01) m"
            )  # fmt: skip
        it = self.iterations
        if isinstance(it, bool) or not isinstance(it, int) or it < 1:
            raise ParameterError(f"MujocoOptions.iterations={it!r} must be an integer >= 1")

    def check_time_step(self, dt_s: float) -> None:
        """Refuse a time constant below ``2 dt_s`` (MuJoCo would clamp it to that)."""
        if self.timeconst_s < 2.0 * dt_s:
            raise ParameterError(
                f"MuJoCo contact time constant {self.timeconst_s:g} s is below twice the time "
                f"step {dt_s:g} s (MuJoCo would clamp it); use --mj-timeconst-s >= "
                f"{2.0 * dt_s:g} or a smaller --dt"
            )

    def to_dict(self) -> dict[str, Any]:
        """Return the settings as a JSON-ready dict."""
        return dataclasses.asdict(self)


class MujocoContact:
    """What a controller and a fall check see of MuJoCo's contacts at the current state.

    Implements :class:`~twistwalk.sim.protocol.ContactView` (``frames``, ``active``,
    ``force_N``) and the corners' kinematics of the own engine's
    :class:`~twistwalk.sim.contact_state.ContactState` (``position_m``, ``velocity_m_s``,
    ``gap_m``, ``impulse_Ns``, ``touching``, ``foot_touching``, ``foot_flat``,
    ``touching_frames``). One object serves the whole run; the arrays are read-only
    views valid during the call (the corners' positions and heights may be views of
    MuJoCo's site positions; the forces and loaded flags are written at every step).
    ``active``, ``force_N``, ``position_m`` and ``gap_m`` are plain attributes (no
    property call: the controller reads ``active`` at every step).
    """

    def __init__(
        self,
        frames: tuple[str, ...],
        dt_s: float,
        velocity_fn: Any = None,
        site_xyz: np.ndarray | None = None,
    ) -> None:
        self.frames = frames
        self._velocity_fn = velocity_fn
        self._index = {name: i for i, name in enumerate(frames)}
        self.step = 0
        self.time_s = 0.0
        self._dt_s = dt_s
        m = len(frames)
        self._force = np.zeros((m, 2))
        self._active = np.zeros(m, dtype=bool)
        if site_xyz is None:  # own copies, written at every state
            self._position, self._gap = np.zeros((m, 2)), np.zeros(m)
        else:  # views of MuJoCo's (m, 3) corner site positions: current at every state
            self._position, self._gap = site_xyz[:, 0::2], site_xyz[:, 2]
        self._velocity = np.zeros((m, 2))
        self._velocity_view = _readonly(self._velocity)
        # plain attributes (read every step by the controller and the checks)
        #: (m,) bool: whether each corner carried a positive normal force during the last step.
        self.active = _readonly(self._active)
        #: (m, 2) (normal, tangential +x) force on each corner during the last step (N).
        self.force_N = _readonly(self._force)
        #: (m, 2) corner positions (x, z) at the current state.
        self.position_m = _readonly(self._position)
        #: (m,) corner heights above the ground at the current state.
        self.gap_m = _readonly(self._gap)

    @property
    def impulse_Ns(self) -> np.ndarray:
        """(m, 2) the last step's impulse, ``force_N * dt_s`` (a new array)."""
        return self._force * self._dt_s

    @property
    def velocity_m_s(self) -> np.ndarray:
        """(m, 2) corner velocities (x, z) at the current state (computed when read)."""
        if self._velocity_fn is not None:
            self._velocity_fn(self._velocity)
        return self._velocity_view

    def touching(self, frame: str) -> bool:
        """Whether corner ``frame`` carried a positive normal force during the last step."""
        try:
            return bool(self._active[self._index[frame]])
        except KeyError:
            raise KeyError(f"{frame!r} is not a contact frame: {self.frames}") from None

    def foot_touching(self, side: str) -> bool:
        """Whether the heel or the toe of foot ``side`` carried load during the last step."""
        return any(self._active[self._index[n]] for n in (f"{side}_heel", f"{side}_toe")
                   if n in self._index)  # fmt: skip

    def foot_flat(self, side: str) -> bool:
        """Whether both corners of foot ``side`` carried load during the last step."""
        names = (f"{side}_heel", f"{side}_toe")
        return all(n in self._index and bool(self._active[self._index[n]]) for n in names)

    def touching_frames(self) -> tuple[str, ...]:
        """Names of the corners loaded during the last step."""
        return tuple(n for n, i in self._index.items() if self._active[i])


class MujocoSimulator:
    """The walking closed loop on MuJoCo, with the interface of the own ``Simulator``.

    Parameters
    ----------
    biped : Biped
        The robot; MuJoCo's model is written from its floating model and checked
        against it.
    dt_s : float
        Time step (s).
    options : MujocoOptions or None
        Contact and solver settings (default ``MujocoOptions()``).
    fall_detector : FallDetector or None
        The own engine's fall checks (default ``FallDetector()``; None: off).

    Attributes
    ----------
    model, mujoco : mujoco.MjModel, module
        The compiled MuJoCo model and the module.
    mjcf : str
        The robot's MJCF text (:func:`~twistwalk.sim.mjcf.mjcf_from_biped`); the compiled
        ``model`` adds a contact sensor per corner (read by the run; no effect on the motion).
    check_error : float
        The largest difference to Pinocchio found by the check at build time.
    """

    engine = "mujoco"

    def __init__(
        self,
        biped: Biped,
        dt_s: float = DEFAULT_DT_S,
        options: MujocoOptions | None = None,
        fall_detector: FallDetector | None = FallDetector(),  # noqa: B008 (frozen, immutable)
    ) -> None:
        if not (isinstance(dt_s, (int, float)) and math.isfinite(dt_s) and dt_s > 0):
            raise ParameterError(f"dt_s={dt_s!r} must be a finite number > 0")
        self.options = options or MujocoOptions()
        self.options.check_time_step(dt_s)
        self.mujoco = import_mujoco()
        self.biped, self.dt_s, self.fall_detector = biped, float(dt_s), fall_detector
        self.contact_frames = biped.robot.contact_frames
        self.mjcf = mjcf_from_biped(biped, self.dt_s, self.options)
        self.model = self.mujoco.MjModel.from_xml_string(
            _with_contact_sensors(self.mjcf, self.contact_frames)
        )
        rng = np.random.default_rng(2024)
        self.check_error = check_mjcf(
            self.mujoco, self.model, biped, rng.uniform(-0.6, 0.6, (3, NV)),
            rng.uniform(-2.0, 2.0, (3, NV)),
        )  # fmt: skip
        # the own engine's planar corner kinematics, for the record (one definition)
        sim_opts = SimOptions(dt_s=self.dt_s, fall_detector=None)
        self.sim_model = build_sim_model(pin.Model(biped.floating_model), sim_opts)
        obj, name2id, model = self.mujoco.mjtObj, self.mujoco.mj_name2id, self.model
        self._sites = [name2id(model, obj.mjOBJ_SITE, n) for n in self.contact_frames]
        s0, m = self._sites[0], len(self._sites)
        #: the corner sites are consecutive (as mjcf_from_biped writes them): their rows of
        #: site_xpos are one view; else None (copied at every state)
        self._site_rows = slice(s0, s0 + m) if self._sites == list(range(s0, s0 + m)) else None
        index = {n: i for i, n in enumerate(self.contact_frames)}
        self._foot_corners = tuple((index[leg.heel], index[leg.toe]) for leg in biped.robot.legs)
        self._geom_corner = {name2id(model, obj.mjOBJ_GEOM, n): i
                             for i, n in enumerate(self.contact_frames)}  # fmt: skip
        self._sensor_adr = tuple(
            int(model.sensor_adr[name2id(model, obj.mjOBJ_SENSOR, _sensor_name(n))])
            for n in self.contact_frames
        )
        self._torso = name2id(model, obj.mjOBJ_BODY, biped.robot.root_link)

    def metadata(self) -> dict[str, Any]:
        """JSON-ready settings of the engine (``SimResult.metadata``)."""
        det = self.fall_detector
        return {
            "engine": self.engine,
            "mujoco_version": self.mujoco.__version__,
            "dt_s": self.dt_s,
            **self.options.to_dict(),
            "mjcf_check_max_error": self.check_error,
            "urdf_path": str(self.biped.urdf_path),
            "fall_detector": None if det is None else SimOptions(
                fall_detector=det).fall_detector_metadata(),
        }  # fmt: skip

    def run(
        self,
        q9_0: np.ndarray,
        v9_0: np.ndarray,
        duration_s: float,
        controller: Callable[..., np.ndarray] | None = None,
        external_forces: Sequence[Any] = (),
        on_step: Callable[[int, float, np.ndarray, np.ndarray], object] | None = None,
        t0_s: float = 0.0,
        post_fall_s: float = 0.0,
    ) -> SimResult:
        """Simulate from ``(q9_0, v9_0)`` for ``duration_s``; as :meth:`Simulator.run`.

        The controller is called as ``controller(t_s, q9, v9, contact)`` with a
        :class:`MujocoContact` (copies of ``q9``, ``v9``). A fall ends the run at
        the detecting state, or ``post_fall_s`` later with the checks off.
        """
        if not (math.isfinite(post_fall_s) and post_fall_s >= 0.0):
            raise ParameterError(f"post_fall_s must be finite and >= 0, got {post_fall_s}")
        if not (math.isfinite(duration_s) and duration_s >= 0.0):
            raise ParameterError(f"duration_s must be finite and >= 0, got {duration_s}")
        run = _MujocoRun(self, q9_0, v9_0, duration_s, controller, external_forces, t0_s)
        run.post_steps = int(round(post_fall_s / self.dt_s))
        return run.loop(on_step)


class _MujocoRun:
    """One run of a :class:`MujocoSimulator`: its buffers and the per-step work.

    MuJoCo's arrays of fixed size (``qpos``, ``qvel``, ``ctrl``, ``site_xpos``,
    ``energy``, ``sensordata``, the solver statistics) keep their buffers for the
    data's life: they are read once as views. Per step, what the contact list would
    give is read from the corners' contact sensors (one ``sensordata`` read; the
    contact list only when a corner has several contacts or a contact frame not seen
    before); the record is one preallocated row per step, split into the result's
    arrays after the run.
    """

    def __init__(self, sim: MujocoSimulator, q9_0, v9_0, duration_s, controller, forces, t0_s):
        self.sim, self.mj, self.h, self.t0_s = sim, sim.mujoco, sim.dt_s, float(t0_s)
        self.n = int(round(duration_s / self.h))
        self.data = d = self.mj.MjData(sim.model)
        d.qpos[:] = _initial(q9_0, "q9_0", t0_s)
        d.qpos[1] -= sim.options.start_depth_m  # the stance corners carry load
        d.time = self.t0_s  # MuJoCo's clock: a reset of the data shows as time 0
        d.qvel[:] = _initial(v9_0, "v9_0", t0_s)
        self.qpos, self.qvel, self.ctrl, self.qfrc = d.qpos, d.qvel, d.ctrl, d.qfrc_applied
        self.qpos_ro, self.qvel_ro = _readonly(d.qpos), _readonly(d.qvel)
        self.energy, self.sensors = d.energy, d.sensordata
        self.niter, self.gradient = d.solver_niter, d.solver.gradient
        rows = sim._site_rows
        self.site_xyz = d.site_xpos[rows] if rows is not None else None
        self.controller = controller
        self._forces(forces)
        self.contact = MujocoContact(sim.contact_frames, self.h, self._site_velocities,
                                     self.site_xyz)  # fmt: skip
        self._buffers()
        det = sim.fall_detector
        self.checked = det is not None  # the thresholds
        self.user_check = det.check if det is not None else None
        self.fell, self.fall_reason, self.fall_time = False, "", math.nan
        self.post_steps = 0

    def _forces(self, forces: Sequence[Any]) -> None:
        """Check the external forces; their weights and the steps they act in."""
        for f in forces:
            if not isinstance(f, ExternalForce):
                raise ParameterError(f"external_forces must hold ExternalForce, got {f!r}")
            root = self.sim.biped.robot.root_link
            if f.frame != root:
                raise SimulationError(
                    f"at step 0 (t = {self.t0_s} s): the MuJoCo engine applies external forces "
                    f"at the {root} frame only, got {f.frame!r}", 0, self.t0_s,
                )  # fmt: skip
        self.forces = tuple(forces)
        self.weights = np.array([f.weights(self.t0_s, self.h, self.n) for f in self.forces])
        on = (self.weights > 0.0).any(axis=0) if self.forces else np.zeros(0, dtype=bool)
        self.push_steps = frozenset(np.flatnonzero(on).tolist())
        self.pushed = False  # qfrc_applied holds a push of the last step

    def _buffers(self) -> None:
        n, m = self.n, len(self.sim.contact_frames)
        #: per state: q9, v9, MuJoCo's (potential, kinetic) energy, the feet's slip
        self.states = np.zeros((n + 1, STATE_SIZE))
        self.q9, self.v9 = self.states[:, :NV], self.states[:, NV : 2 * NV]
        self.energies = self.states[:, 2 * NV : 2 * NV + 2]
        self.slip = self.states[:, 2 * NV + 2 :]
        self.slip[:] = math.nan
        self.tau = np.zeros((n, NJ))
        #: per step: (normal, tangential) force of each corner, the listed corners' bits,
        #: the deepest penetration, the solver's iterations and its last gradient norm
        self.rec = np.zeros((n, 2 * m + 4))
        self.ext = np.zeros((n, len(self.forces), 2))
        self.zero_row = [0.0] * (2 * m)
        #: the contact frames seen (9 numbers), by their first 6; as rows for the kernel
        self.frames: dict[tuple[float, ...], list[float]] = {}
        det = self.sim.fall_detector
        thresholds = np.array([-math.inf] + [math.inf] * 3) if det is None else det.thresholds()
        #: the corner sites' positions: MuJoCo's rows, or a copy made at every state
        self.sites = self.site_xyz if self.site_xyz is not None else np.zeros((m, 3))
        #: the feet's state (:func:`observe_state`) and the fall thresholds
        self.feet = feet = np.zeros(FEET_SIZE)
        feet[4:6] = math.nan  # no foot flat yet
        feet[6:] = thresholds
        #: the kernels' ``places`` (the addresses of the arrays, the sizes) and the frames seen
        self.places = self._places(feet)
        self.frame_rows = np.zeros((0, 9))
        self.zero_tau = np.zeros(NJ)
        self.force_local = np.zeros(6)
        self.vel6 = np.zeros(6)
        self.site_obj = self.mj.mjtObj.mjOBJ_SITE

    def _places(self, feet: np.ndarray) -> np.ndarray:
        """Return the kernels' ``places`` (:func:`observe_state`): the arrays' addresses, sizes.

        The arrays are MuJoCo's (alive with the data) and the run's (never replaced).
        """
        c, m, L = self.contact, len(self.sim.contact_frames), _loop
        arrays = {L.QPOS: self.qpos, L.QVEL: self.qvel, L.ENERGY: self.energy,
                  L.SITES: self.sites, L.STATES: self.states, L.ACTIVE: c._active,
                  L.FEET: feet, L.SENSORS: self.sensors, L.REC: self.rec, L.NITER: self.niter,
                  L.FORCE: c._force, L.CTRL: self.ctrl, L.TORQUES: self.tau}  # fmt: skip
        dtypes = {L.NITER: np.int32, L.ACTIVE: np.bool_}
        places = np.zeros(L.ADR + m, dtype=np.int64)
        for at, a in arrays.items():
            if a.dtype != dtypes.get(at, np.float64) or not a.flags.c_contiguous:
                raise SimulationError(f"MuJoCo's arrays are not as the engine reads them: {a!r}")
            places[at] = a.ctypes.data
        g = self.gradient
        if g.dtype != np.float64 or g.strides[0] % 8:
            raise SimulationError("MuJoCo's solver statistics are not as the engine reads them")
        places[L.GRADIENT], places[L.GRADIENT_STRIDE] = g.ctypes.data, g.strides[0] // 8
        places[L.NV], places[L.M], places[L.N] = NV, m, self.n
        places[L.CORNERS : L.CORNERS + 4] = [i for pair in self.sim._foot_corners for i in pair]
        places[L.ADR :] = self.sim._sensor_adr
        return places

    # ------------------------------------------------------------------ the loop
    def loop(self, on_step) -> SimResult:
        """Run the steps (:meth:`run`); the per-step work inline, on locals.

        The kernels are called through their compiled entry points (the same argument
        types every step); the user check gets read-only views of ``qpos`` and ``qvel``
        when it says it keeps and changes neither (``state_views_ok``), else copies.
        """
        mj, model, d, c = self.mj, self.sim.model, self.data, self.contact
        step1, step2, h, t0 = mj.mj_step1, mj.mj_step2, self.h, self.t0_s
        push_steps, n, post_steps = self.push_steps, self.n, self.post_steps
        qpos, qvel, qpos_ro, qvel_ro = self.qpos, self.qvel, self.qpos_ro, self.qvel_ro
        controller, zero_tau = self.controller, self.zero_tau
        user_check, checked, det = self.user_check, self.checked, self.sim.fall_detector
        views = getattr(user_check, "state_views_ok", False) is True
        copy_sites = self.site_xyz is None
        places = self.places
        observe = _entry(observe_state, (0, places))
        record = _entry(record_contacts, (0, places, self.frame_rows))
        store = _entry(store_torques, (0, zero_tau, places))
        ndarray, f64, shape, strides = np.ndarray, zero_tau.dtype, zero_tau.shape, zero_tau.strides
        n_done, stop_at, fell = n, n, False
        for k in range(n + 1):
            t = t0 + k * h
            step1(model, d)
            c.step = k
            c.time_s = t
            if copy_sites:
                self._copy_sites()
            code, value = observe(k, places)
            if not fell:  # the user check, then the thresholds (observe_state's)
                if user_check is not None:
                    if views:
                        reason = user_check(t, qpos_ro, qvel_ro, c)
                    else:
                        reason = user_check(t, qpos.copy(), qvel.copy(), c)
                    if reason:
                        fell = self._fall(str(reason), t)
                if not fell and code != 0 and checked:
                    fell = self._fall(describe_fall(code, value, det), t)
                if fell:
                    stop_at = min(n, k + post_steps)
            if k == n or (fell and k >= stop_at):
                n_done = k
                break
            if controller is None:
                tau = zero_tau
            else:
                tau = controller(t, qpos.copy(), qvel.copy(), c)
                if (type(tau) is not ndarray or tau.dtype is not f64 or tau.shape != shape
                        or tau.strides != strides):  # fmt: skip
                    tau = _checked_torques(tau, k, t)
            if not store(k, tau, places):
                self._bad_torques(k, t, tau)
            if self.pushed or k in push_steps:
                self._push(k)
            step2(model, d)
            if record(k, places, self.frame_rows):  # declined: MuJoCo's contact list
                self._contacts_listed(k)
            if d.time < t + 0.5 * h:  # a bad acceleration: MuJoCo reset the data (time 0)
                if fell:
                    n_done = k
                    break
                raise SimulationError(
                    f"at step {k} (t = {t:.6g} s): MuJoCo met a non-finite or huge "
                    "acceleration (mjWARN_BADQACC) and reset the state", k, t,
                )  # fmt: skip
            if on_step is not None:
                on_step(k + 1, t + h, qpos_ro, qvel_ro)
        return self._result(n_done)

    def _copy_sites(self) -> None:
        """Copy the corner sites to the contact's own arrays (sites not consecutive in MuJoCo)."""
        c = self.contact
        self.sites[:] = xyz = self.data.site_xpos[self.sim._sites]
        c._position[:], c._gap[:] = xyz[:, 0::2], xyz[:, 2]

    def _site_velocities(self, out: np.ndarray) -> None:
        """Write the corner sites' (x, z) velocities at the current state into ``out``."""
        mj, model, d, vel6 = self.mj, self.sim.model, self.data, self.vel6
        for i, sid in enumerate(self.sim._sites):
            mj.mj_objectVelocity(model, d, self.site_obj, sid, vel6, 0)
            out[i, 0], out[i, 1] = vel6[3], vel6[5]

    def _fall(self, reason: str, t: float) -> bool:
        self.fell, self.fall_reason, self.fall_time = True, reason, t
        return True

    def _bad_torques(self, k: int, t: float, tau: np.ndarray) -> None:
        raise SimulationError(
            f"at step {k} (t = {t:.6g} s): torques {tau} are not finite or beyond "
            f"MuJoCo's {MUJOCO_MAX_VALUE:g} (MuJoCo would zero every control silently)",
            k, t,
        )  # fmt: skip

    def _push(self, k: int) -> None:
        """``qfrc_applied`` = the external forces of step k at the torso origin (J^T F)."""
        d = self.data
        self.qfrc[:] = 0.0
        self.pushed = False
        for j, f in enumerate(self.forces):
            w = float(self.weights[j, k])
            if w <= 0.0:
                continue
            F = w * np.array([f.force_world_N[0], 0.0, f.force_world_N[1]])
            self.mj.mj_applyFT(self.sim.model, d, F, np.zeros(3), d.xpos[self.sim._torso],
                               self.sim._torso, self.qfrc)  # fmt: skip
            self.ext[k, j] = (F[0], F[2])
            self.pushed = True

    def _contacts_listed(self, k: int) -> None:
        """Step k's corner forces from MuJoCo's contact list (``mj_contactForce``)."""
        mj, model, d = self.mj, self.sim.model, self.data
        fl, corner_of = self.force_local, self.sim._geom_corner
        row = self.zero_row[:]
        listed, deepest = 0, 0.0
        ncon = d.ncon
        if ncon:  # each attribute of MuJoCo's contact list is a new array: read them once
            cons = d.contact
            geom1, geom2 = cons.geom1.tolist(), cons.geom2.tolist()
            dist, frames = cons.dist.tolist(), cons.frame.tolist()
        for i in range(ncon):
            corner, sign = corner_of.get(geom2[i]), 1.0
            if corner is None:
                corner, sign = corner_of.get(geom1[i]), -1.0
            if corner is None:
                continue
            listed |= 1 << corner
            deepest = max(deepest, -dist[i])
            mj.mj_contactForce(model, d, i, fl)
            f0, f1, f2 = fl[0], fl[1], fl[2]
            f = frames[i]  # rows: normal, tangent 1, tangent 2 (world)
            self.frames[tuple(f[:6])] = f
            row[2 * corner] += sign * (f[2] * f0 + f[5] * f1 + f[8] * f2)
            row[2 * corner + 1] += sign * (f[0] * f0 + f[3] * f1 + f[6] * f2)
        loaded = sum(1 << i for i, fn in enumerate(row[0::2]) if fn > 0.0)
        self._record_step(k, row, listed, loaded, deepest)

    def _record_step(self, k: int, row: list[float], listed: int, loaded: int,
                     deepest: float) -> None:  # fmt: skip
        """Record step k's contact row and solver statistics; update the contact view."""
        niter = self.niter[0]
        self.rec[k] = (*row, listed, deepest, niter, self.gradient[niter - 1] if niter else 0.0)
        c = self.contact
        c._force.flat[:] = row
        c._active[:] = [loaded >> i & 1 for i in range(len(c.frames))]
        self.frame_rows = np.array(list(self.frames.values()))  # the frames seen, as rows

    def _result(self, n: int) -> SimResult:
        nan = np.full(n, np.nan)
        q9, v9 = self.q9[: n + 1].copy(), self.v9[: n + 1].copy()  # C arrays
        m = len(self.sim.contact_frames)
        pos, vel = np.zeros((n + 1, m, 2)), np.zeros((n + 1, m, 2))
        trajectory_corners(q9, v9, self.sim.sim_model, pos, vel)
        rec = self.rec[:n]
        force = rec[:, : 2 * m].reshape(n, m, 2)
        listed = (rec[:, 2 * m].astype(np.int64)[:, None] >> np.arange(m)) & 1 == 1
        iters = rec[:, 2 * m + 2].astype(np.int64)
        mode = np.where(listed, SEPARATE, NONE).astype(np.int8)
        loaded = force[:, :, 0] > 0.0
        vx = vel[:n, :, 0]
        slide = np.where(vx > 0.0, SLIDE_POS, SLIDE_NEG)
        mode[loaded] = np.where(np.abs(vx) <= SLIDE_SPEED_M_S, STICK, slide)[loaded]
        return SimResult(
            dt_s=self.h,
            time_s=self.t0_s + self.h * np.arange(n + 1),
            q9=q9,
            v9=v9,
            torque_Nm=self.tau[:n].copy(),
            contact_frames=self.sim.contact_frames,
            contact_impulse_Ns=force * self.h,
            contact_active=loaded,
            contact_mode=mode,
            contact_candidates=listed.sum(axis=1, dtype=np.int64),
            pgs_iterations=iters,
            pgs_residual=rec[:, 2 * m + 3].copy(),
            pgs_converged=iters < self.sim.options.iterations,
            complementarity_residual=nan,
            cone_residual=nan.copy(),
            penetration_residual=rec[:, 2 * m + 1].copy(),
            external_force_frames=tuple(f.frame for f in self.forces),
            external_force_N=self.ext[:n].copy(),
            corner_position_m=pos,
            corner_velocity_m_s=vel,
            kinetic_energy_J=self.energies[: n + 1, 1].copy(),
            potential_energy_J=self.energies[: n + 1, 0].copy(),
            foot_slip_m=self.slip[: n + 1].copy(),
            ground_height_m=0.0,
            fell=self.fell,
            fall_reason=self.fall_reason,
            fall_time_s=self.fall_time,
            metadata={
                **self.sim.metadata(),
                "external_forces": [
                    dict(dataclasses.asdict(f), force_world_N=list(f.force_world_N))
                    for f in self.forces
                ],
            },
        )


def _entry(kernel: Any, args: tuple) -> Any:
    """Return the compiled entry point of ``kernel`` for the types of ``args`` (or the kernel)."""
    entry = _compiled_entry(kernel, args)
    if entry is kernel:
        try:
            kernel.compile(tuple(numba.typeof(a) for a in args))
        except Exception:  # a numba without these internals: the dispatcher
            return kernel
        entry = _compiled_entry(kernel, args)
    return entry


def _readonly(a: np.ndarray) -> np.ndarray:
    view = a.view()
    view.flags.writeable = False
    return view
