"""The walking controller in compiled code: :class:`CompiledWalkingController`.

A drop-in for :class:`~twistwalk.control.walking.WalkingController` (same
arguments, same callback, same :meth:`~WalkingController.log`), whose every call
runs in one numba kernel (:mod:`twistwalk.control._kernels.walking`): landing and
scuff detection from the floating model's foot corners, the stance coordinates,
the reference (its quintic coefficients as an array), the twisting law (all
three, the implicit one as its case enumeration), the stance model's D, C, G
(a planar CRBA / RNEA, :mod:`twistwalk.control._kernels.dynamics`, whose
constants are read off the Pinocchio models and checked against Pinocchio to
1e-10 when the controller is built: :func:`check_chain`), the contact-feasible
set at the measured state (with the balance barrier's two capture-point rows when
``dcm_barrier`` is given), the pre-feedback (9) and the saturation.

DAQP cannot be called from compiled code: with ``qp="daqp"``, when the
projection is on and the command violates a row of the feasible set, the kernel
returns and the controller solves the QP in Python (one DAQP call,
:func:`twistwalk.control.feasible.project_acceleration`'s first solve; an empty
set takes the Python least-violation path), then finishes the call in the
kernel. By default (``qp="compiled"``) the QP is solved in the kernel too
(:mod:`twistwalk.control._kernels.qp`, equal to DAQP to 1e-13 on every projected
call of the default walk), and only an empty feasible set goes back to Python.

Of the contact state it reads ``frames`` and ``active`` (which corners touched
during the last step); the corners' positions and velocities it computes from
``q9``, ``v9`` with its own planar kinematics (the simulator's ContactState
computes the same ones).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from twistwalk._numba_cache import announce_compile
from twistwalk.control._kernels.dynamics import chain_dynamics
from twistwalk.control._kernels.layout import (
    BLOCKS,
    N_COLS,
    Col,
    CtlModel,
    CtlState,
    Flag,
    PlanarChain,
)
from twistwalk.control._kernels.packed import (
    controller_call_packed,
    controller_finish_packed,
    pack_model,
    pack_state,
)
from twistwalk.control._kernels.walking import (
    IMPACT,
    N_SET_ROWS,
    NEEDS_PROJECTION,
    SCUFF_START,
)
from twistwalk.control.feasible import (
    CONTACT_ROWS,
    DCM_ROWS,
    FeasibleSet,
    ProjectionStatus,
    _solve,
    _torque_limits_stance,
    project_acceleration,
)
from twistwalk.control.walking import LAWS, ControllerLog, WalkingController
from twistwalk.errors import ModelError, ParameterError
from twistwalk.model.biped import GRAVITY_M_S2
from twistwalk.model.conventions import SIDES, stance_to_urdf_matrix
from twistwalk.robots.declarations import BIPED7

if TYPE_CHECKING:
    from twistwalk.model.biped import Biped

__all__ = [
    "QP_SOLVERS",
    "QP_TOL",
    "CompiledWalkingController",
    "build_ctl_model",
    "check_chain",
    "planar_chain",
]

#: Solvers of the projection's QP (:class:`CompiledWalkingController`'s ``qp``).
QP_SOLVERS = ("compiled", "daqp")
#: The foot corners the kernels read, in the robot declaration's order.
_CORNERS: tuple[str, ...] = BIPED7.contact_frames
_CHECK_TOL = 1e-10
#: Rows of the feasible set with the balance barrier's two (the kernel's buffers).
_ROWS_MAX = N_SET_ROWS + len(DCM_ROWS)
#: Violation tolerance of the compiled QP (normalised rows, the acceleration scaled by sqrt(w)).
QP_TOL = 1e-9


# --------------------------------------------------------------------------- constants
def _column_kinds(mdl: pin.Model, jid: int) -> tuple[int, ...]:
    name = mdl.joints[jid].shortname()
    if mdl.nvs[jid] == 3:  # the composite PX.PZ.RY root of Biped's floating model
        return (0, 1, 2)
    for key, kind in (("RY", 2), ("PX", 0), ("PZ", 1)):
        if name.endswith(key):
            return (kind,)
    raise ModelError(f"joint {mdl.names[jid]!r} ({name}) is not a planar x-z joint")


def planar_chain(mdl: pin.Model, points: tuple[str, ...]) -> PlanarChain:
    """Read the planar constants of ``mdl`` (:class:`PlanarChain`) and the named point frames.

    Raises :class:`~twistwalk.errors.ModelError` if a placement is rotated or a joint
    is not planar (the check against Pinocchio, :func:`check_chain`, catches the rest).
    """
    n = mdl.nv
    parent = np.full(n, -1, dtype=np.int64)
    kind = np.zeros(n, dtype=np.int64)
    placement = np.zeros((n, 2))
    mass = np.zeros(n)
    lever = np.zeros((n, 2))
    inertia = np.zeros(n)
    support = np.zeros((n, n), dtype=np.int64)
    last = {0: -1}
    for jid in range(1, mdl.njoints):
        i0, nv = mdl.idx_vs[jid], mdl.nvs[jid]
        pl = mdl.jointPlacements[jid]
        if not np.allclose(pl.rotation, np.eye(3), atol=1e-12):
            raise ModelError(f"joint {mdl.names[jid]!r} has a rotated placement")
        for k, kd in enumerate(_column_kinds(mdl, jid)):
            col = i0 + k
            parent[col] = last[mdl.parents[jid]] if k == 0 else col - 1
            kind[col] = kd
            if k == 0:
                placement[col] = (pl.translation[0], pl.translation[2])
        last[jid] = i0 + nv - 1
        body = mdl.inertias[jid]
        mass[last[jid]] = body.mass
        lever[last[jid]] = (body.lever[0], body.lever[2])
        inertia[last[jid]] = body.inertia[1, 1]
    for col in range(n):
        j = col
        while j >= 0:
            support[col, j] = 1
            j = parent[j]
    cols = np.zeros(len(points), dtype=np.int64)
    offsets = np.zeros((len(points), 2))
    for i, name in enumerate(points):
        frame = mdl.frames[mdl.getFrameId(name)]
        cols[i] = last[frame.parentJoint]
        t = frame.placement.translation
        offsets[i] = (t[0], t[2])
    g = mdl.gravity.linear
    return PlanarChain(
        parent=parent, kind=kind, placement_xz=placement, mass_kg=mass, lever_xz=lever,
        inertia_yy=inertia, support=support, gravity_xz=np.array([g[0], g[2]]),
        point_col=cols, point_offset_xz=offsets,
    )  # fmt: skip


def _scratch() -> np.ndarray:
    return np.zeros((60, 9))


def check_chain(mdl: pin.Model, chain: PlanarChain, points: tuple[str, ...], seed: int) -> None:
    """Compare the compiled CRBA / RNEA and point kinematics with Pinocchio at random states.

    D (``crba``), C + G (``rnea`` at a = 0), G (``computeGeneralizedGravity``), and
    each point's position, velocity and Jacobian, to 1e-10 at three random states.

    Raises
    ------
    ModelError
        On a disagreement (the model is not the planar chain the kernels assume).
    """
    from twistwalk.control._kernels.dynamics import chain_dynamics, point_state

    rng = np.random.default_rng(seed)
    d = mdl.createData()
    n = mdl.nv
    for _ in range(3):
        q = rng.uniform(-0.6, 0.6, n)
        v = rng.uniform(-2.0, 2.0, n)
        D, C, G = np.zeros((n, n)), np.zeros(n), np.zeros(n)
        mJ, rho, f, jac = np.zeros((2, n)), np.zeros(3), np.zeros((8, n)), np.zeros((3, n))
        chain_dynamics(chain, q, v, D, C, G, mJ, rho, f, jac)
        M = pin.crba(mdl, d, q).copy()
        M = np.triu(M) + np.triu(M, 1).T
        checks = {
            "D (crba)": (D, M),
            "C + G (rnea)": (C + G, pin.rnea(mdl, d, q, v, np.zeros(n)).copy()),
            "G (gravity)": (G, pin.computeGeneralizedGravity(mdl, d, q).copy()),
        }
        pin.computeJointJacobians(mdl, d, q)
        pin.forwardKinematics(mdl, d, q, v)
        pin.updateFramePlacements(mdl, d)
        J, out = np.zeros((2, n)), np.zeros(5)
        for i, name in enumerate(points):
            fid = mdl.getFrameId(name)
            point_state(chain, f, i, v, J, out)
            J6 = pin.getFrameJacobian(mdl, d, fid, pin.LOCAL_WORLD_ALIGNED)
            checks[f"{name} position"] = (out[:2].copy(), d.oMf[fid].translation[[0, 2]])
            checks[f"{name} Jacobian"] = (J.copy(), J6[[0, 2], :])
            checks[f"{name} velocity"] = (out[2:4].copy(), (J6 @ v)[[0, 2]])
        for what, (mine, theirs) in checks.items():
            err = float(np.max(np.abs(mine - theirs)))
            if not err <= _CHECK_TOL * (1.0 + float(np.max(np.abs(theirs)))):
                raise ModelError(
                    f"compiled planar dynamics of {mdl.name!r}: {what} differs from "
                    f"Pinocchio's by {err:.3g} (> {_CHECK_TOL}); the model is not a planar "
                    "x-z chain of y rotations with translated placements"
                )


def build_ctl_model(ctl: WalkingController, compiled_qp: bool = True) -> CtlModel:
    """Compile-ready constants of the Python controller ``ctl`` (checked against Pinocchio).

    ``compiled_qp``: solve the projection's QP in the kernel (else in Python by DAQP).
    """
    biped: Biped = ctl.biped
    floating = planar_chain(biped.floating_model, _CORNERS)
    check_chain(biped.floating_model, floating, _CORNERS, seed=1)
    stance = {}
    for k, side in enumerate(SIDES):
        mdl = biped.stance_models[side]
        stance[side] = planar_chain(mdl, ("hip",))
        check_chain(mdl, stance[side], ("hip",), seed=2 + k)
    proj = ctl.projector
    lim = proj.limits if proj is not None else None
    foot_mass, foot_x = np.zeros(2), np.zeros(2)
    for k, side in enumerate(SIDES):
        m = biped.stance_models[side]
        foot = biped.floating_model.inertias[biped.floating_joint_ids[f"{side}_ankle"]]
        foot_mass[k] = foot.mass
        foot_x[k] = m.frames[m.getFrameId("stance_foot")].placement.act(foot.lever)[0]
    heel, toe, h = biped.heel_x_m, biped.toe_x_m, biped.sole_depth_m
    length = toe - heel
    zm = lim.zmp_margin_m if lim is not None else 0.0
    mu = lim.friction_coefficient if lim is not None else 1.0
    alpha = np.array(
        [
            [0.0, -1.0, 0.0],
            [-h / length, -(toe - zm) / length, -1.0 / length],
            [h / length, (heel + zm) / length, 1.0 / length],
            [1.0, -mu, 0.0],
            [-1.0, -mu, 0.0],
        ]
    )
    c_rows = np.array([-(lim.min_normal_force_N if lim is not None else 0.0), 0, 0, 0, 0.0])
    ref = ctl.reference
    bar = ctl.dcm_barrier
    return CtlModel(
        floating=floating,
        stance_left=stance["left"],
        stance_right=stance["right"],
        P=np.stack([stance_to_urdf_matrix(s) for s in SIDES]),
        coeffs=np.ascontiguousarray(ref._coefficients),
        q_end=np.array(ref.q[-1]),
        v_end=np.array(ref.v[-1]),
        epsilon=ctl.epsilon.copy(),
        torque_limit_Nm=ctl.torque_limit_Nm.copy(),
        alpha=alpha,
        c_rows=c_rows,
        push_bound_N=np.array(lim.external_hip_force_bound_N if lim is not None else (0.0, 0.0)),
        tau_lim_stance=np.stack([_torque_limits_stance(biped, s) for s in SIDES]),
        foot_mass_kg=foot_mass,
        foot_com_x_m=foot_x,
        weights=np.array(proj.weights if proj is not None else np.ones(6), dtype=float),
        step_time_s=ref.step_time_s,
        intervals=ref.intervals,
        mu1=np.array(ctl.mu1, dtype=float),
        mu2=np.array(ctl.mu2, dtype=float),
        h_s=ctl.law_h_s if ctl.law_h_s is not None else 1.0,
        law=LAWS.index(ctl.law),
        project=proj is not None,
        compiled_qp=compiled_qp,
        qp_tol=QP_TOL,
        push_held_torques=lim is None or lim.push_model == "torques_held",
        rest_speed_m_s=ctl.rest_speed_m_s,
        impact_window_s=ctl.impact_window_s,
        landing_window_start_s=ctl.landing_window_start_s,
        step_length_m=ctl.step_length_m,
        step_length_tol_m=ctl.step_length_tol_m,
        landing_pitch_max_rad=ctl.landing_pitch_max_rad,
        heel_x_m=biped.heel_x_m,
        sole_depth_m=biped.sole_depth_m,
        gravity_m_s2=GRAVITY_M_S2,
        dcm=bar is not None,
        dcm_omega_1_s=bar.omega_1_s if bar is not None else 1.0,
        dcm_band_m=bar.band_m if bar is not None else 1.0,
        dcm_rate_1_s=bar.rate_1_s if bar is not None else 1.0,
    )


def _new_state(ctl: WalkingController) -> CtlState:
    flags = np.zeros(len(Flag), dtype=np.int64)
    flags[Flag.STANCE] = SIDES.index(ctl.stance)
    return CtlState(
        t_impact=np.array([ctl.t_impact_s]), flags=flags, D=np.zeros((6, 6)), C=np.zeros(6),
        G=np.zeros(6), set_G=np.zeros((_ROWS_MAX, 6)), set_h=np.zeros(_ROWS_MAX),
        a_cmd=np.zeros(6), tau=np.zeros(6), row=np.zeros(N_COLS), scratch=_scratch(),
        qp_a=np.zeros(6), qp_work=np.zeros((_ROWS_MAX + 5 + 6 + 2, _ROWS_MAX)),
    )  # fmt: skip


def _entry(dispatcher: Any, args: tuple) -> Any:
    """Return the compiled entry point of ``dispatcher`` for ``args``' types (or the dispatcher).

    Calling it skips numba's type resolution of the NamedTuple arguments on every call;
    it is only valid for arguments of those types, which the controller guarantees.
    """
    try:
        from numba import typeof

        cres = dispatcher.overloads.get(tuple(typeof(a) for a in args))
        if cres is not None:
            return cres.entry_point
    except Exception:  # a numba without these internals: keep the dispatcher
        pass
    return dispatcher


class CompiledWalkingController(WalkingController):
    """:class:`WalkingController` whose calls run in compiled code (module docstring).

    Same parameters, callback and log as the Python controller; the two agree to
    1e-10 over a whole walk (``tests/control/test_compiled_controller.py``).

    Parameters
    ----------
    *args, **kwargs
        Those of :class:`WalkingController`.
    qp : {'compiled', 'daqp'}
        Who solves the projection's QP when the command is not feasible: the kernel
        (:mod:`twistwalk.control._kernels.qp`, default; an empty set still goes to
        the Python least-violation path) or DAQP, in one Python call.
    """

    def __init__(self, *args: Any, qp: str = "compiled", **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        if qp not in QP_SOLVERS:
            raise ParameterError(f"qp={qp!r} must be one of {list(QP_SOLVERS)}")
        self.qp = qp
        announce_compile((controller_call_packed, chain_dynamics))
        self._cm = build_ctl_model(self, compiled_qp=qp == "compiled")
        self._mf, self._mi = pack_model(self._cm)
        self._sf, self._flags, self._st = pack_state(_new_state(self))
        self._log = np.zeros((1024, N_COLS))
        self._n = 0
        self._corner_index: np.ndarray | None = None
        self._frames: tuple[str, ...] | None = None
        self._no_active = np.zeros(4, dtype=np.bool_)
        self._call = controller_call_packed
        self._finish = controller_finish_packed
        if self.projector is not None:
            w = self.projector.weights
            self._H = np.diag(2.0 * w)
            self._w2 = 2.0 * w

    def _indices(self, contact: Any) -> np.ndarray:
        return self._corner_rows(tuple(getattr(contact, "frames", _CORNERS)))

    def _corner_rows(self, frames: tuple[str, ...]) -> np.ndarray:
        """Rows of the four foot corners in the contact ``frames`` (-1: not a contact)."""
        if frames != self._frames:
            self._frames = frames
            self._corner_index = np.array(
                [frames.index(c) if c in frames else -1 for c in _CORNERS], dtype=np.int64
            )
        return self._corner_index  # type: ignore[return-value]

    def __call__(
        self, t_s: float, q9: np.ndarray, v9: np.ndarray, contact: Any = None
    ) -> np.ndarray:
        """Return the joint torques (URDF order, N m) for the state at ``t_s``."""
        k = self._n
        if k == self._log.shape[0]:
            self._log = np.concatenate([self._log, np.zeros_like(self._log)])
        if contact is None:
            active, idx, has = self._no_active, np.arange(4, dtype=np.int64), False
        else:
            active, idx, has = contact.active, self._indices(contact), True
        q9 = np.ascontiguousarray(q9, dtype=float)
        v9 = np.ascontiguousarray(v9, dtype=float)
        args = (self._mf, self._mi, self._sf, self._flags, float(t_s), q9, v9, active, idx, has,
                self._log, k)  # fmt: skip
        bits = self._call(*args)
        if self._call is controller_call_packed:
            self._call = _entry(controller_call_packed, args)
        return self._after_call(k, bits, t_s)

    def _after_call(self, k: int, bits: int, t_s: float) -> np.ndarray:
        """Finish call ``k`` after the kernel returned ``bits``: the QP in Python, the events."""
        if bits & NEEDS_PROJECTION:
            self._project_call(k)
        if bits & IMPACT:
            self.stance = SIDES[int(self._st.flags[Flag.STANCE])]
            self.steps = int(self._st.flags[Flag.STEPS])
            self.t_impact_s = float(self._st.t_impact[0])
            self.impact_times_s.append(float(t_s))
        if bits & SCUFF_START:
            self.scuff_times_s.append(float(t_s))
        self._n = k + 1
        return self._st.tau.copy()

    # ------------------------------------------------------------ the simulator's compiled loop
    def _loop_state(self, frames: tuple[str, ...], n_calls: int) -> tuple:
        """Return what the simulator's compiled loop needs of the controller for ``n_calls`` calls.

        ``(mf, mi, sf, flags, log, corner rows, index of the next call)``; the log is
        grown to hold them (:func:`twistwalk.sim._kernels.closed_loop.closed_loop`).
        """
        k = self._n
        size = self._log.shape[0]
        if k + n_calls + 1 > size:
            grown = np.zeros((max(k + n_calls + 1, 2 * size), N_COLS))
            grown[:size] = self._log
            self._log = grown
        return (self._mf, self._mi, self._sf, self._flags, self._log,
                self._corner_rows(frames), k)  # fmt: skip

    def _loop_sync(self, n_calls: int) -> None:
        """Take over ``n_calls`` calls made by the compiled loop (events from their log rows).

        As :meth:`__call__` would have: impact and scuff times, stance, steps and
        the impact time of the last landing, the call count.
        """
        k = self._n
        rows = self._log[k : k + n_calls]
        self.impact_times_s.extend(rows[rows[:, Col.IMPACT_EVENT] != 0.0, Col.TIME].tolist())
        self.scuff_times_s.extend(rows[rows[:, Col.SCUFF_START] != 0.0, Col.TIME].tolist())
        self.stance = SIDES[int(self._st.flags[Flag.STANCE])]
        self.steps = int(self._st.flags[Flag.STEPS])
        self.t_impact_s = float(self._st.t_impact[0])
        self._n = k + n_calls

    def _loop_finish(self, bits: int, t_s: float) -> np.ndarray:
        """Finish the call the compiled loop left to Python (``bits``: NEEDS_PROJECTION)."""
        return self._after_call(self._n, bits, t_s)

    def _project_call(self, k: int) -> None:
        """Solve the projection QP for the kernel's set and command; finish the call.

        As the Python controller: DAQP on the call's rows; an empty set with the
        balance barrier's rows is projected without them (BALANCE_RELAXED); an
        empty contact-feasible set takes the Python least-violation path.
        """
        st = self._st
        a_cmd = st.a_cmd.copy()
        m = int(st.flags[Flag.SET_ROWS])
        a, flag = _solve(self._H, -self._w2 * a_cmd, st.set_G[:m], st.set_h[:m])
        relaxed = flag != 1 and m > N_SET_ROWS  # no projection with the barrier's rows
        if relaxed:
            m = N_SET_ROWS
        if flag == 1:
            status = ProjectionStatus.PROJECTED
        elif flag == -1 or relaxed:  # the Python path, as the reference
            fset = FeasibleSet(st.set_G[:m].copy(), st.set_h[:m].copy(), self._names(m),
                               len(CONTACT_ROWS))  # fmt: skip
            out = project_acceleration(fset, a_cmd, self.projector.weights)  # type: ignore[union-attr]
            status, a = ProjectionStatus(out.status), np.asarray(out.acceleration)
        else:
            status = ProjectionStatus.SOLVER_FAILED
        ad = st.row[N_SCALAR_AD : N_SCALAR_AD + 6]
        u_law = st.row[N_SCALAR_U : N_SCALAR_U + 6].copy()
        if status == ProjectionStatus.INFEASIBLE:
            self.infeasible_count += 1
        if relaxed and status == ProjectionStatus.UNCHANGED:
            u, changed, status = u_law, False, ProjectionStatus.BALANCE_RELAXED
        elif status in (ProjectionStatus.SOLVER_FAILED, ProjectionStatus.UNCHANGED):
            u, changed = u_law, False
        else:
            if relaxed and status == ProjectionStatus.PROJECTED:
                status = ProjectionStatus.BALANCE_RELAXED
            self.zmp_bounded += 1
            u, changed = np.asarray(a, dtype=float) - ad, True
        args = (self._mf, self._mi, self._sf, self._flags, np.ascontiguousarray(u), changed,
                int(status), self._log, k)  # fmt: skip
        self._finish(*args)
        if self._finish is controller_finish_packed:
            self._finish = _entry(controller_finish_packed, args)

    @staticmethod
    def _names(m: int = N_SET_ROWS) -> tuple[str, ...]:
        from twistwalk.control.feasible import _TORQUE_ROWS

        return (CONTACT_ROWS + _TORQUE_ROWS + DCM_ROWS)[:m]

    @property
    def in_impact_phase(self) -> bool:
        """Whether the last call fell in a landing's resolution (twisting term held at 0)."""
        return bool(self._st.flags[Flag.LANDING])

    def log(self) -> ControllerLog:
        """Return the per-call record so far (the Python controller's :class:`ControllerLog`)."""
        rows = self._log[: self._n]
        self.zmp_bounded = int(np.count_nonzero(rows[:, Col.ZMP_BOUNDED]))
        self.infeasible_count = int(
            np.count_nonzero(rows[:, Col.STATUS] == ProjectionStatus.INFEASIBLE)
        )
        blocks = {name: rows[:, _block(name)].copy() for name in BLOCKS}
        blocks["saturated"] = blocks["saturated"] != 0.0
        return ControllerLog(
            time_s=rows[:, Col.TIME].copy(),
            t_ref_s=rows[:, Col.T_REF].copy(),
            stance=rows[:, Col.STANCE].astype(int),
            step_index=rows[:, Col.STEP_INDEX].astype(int),
            **blocks,
            impact_phase=rows[:, Col.IMPACT_PHASE] != 0.0,
            zmp_bounded=rows[:, Col.ZMP_BOUNDED] != 0.0,
            projection_status=rows[:, Col.STATUS].astype(int),
            scuff=rows[:, Col.SCUFF] != 0.0,
            impact_times_s=rows[rows[:, Col.IMPACT_EVENT] != 0.0, Col.TIME].copy(),
            scuff_times_s=rows[rows[:, Col.SCUFF_START] != 0.0, Col.TIME].copy(),
        )


def _block(name: str) -> slice:
    start = len(Col) + 6 * BLOCKS.index(name)
    return slice(start, start + 6)


N_SCALAR_AD = _block("a_ref").start
N_SCALAR_U = _block("u").start
