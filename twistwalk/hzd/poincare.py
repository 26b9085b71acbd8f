"""The closed-loop Poincaré map of RABBIT and its Jacobian by finite differences.

Two engines, two sections. The hybrid engine (below): just after the impact. MuJoCo
(:class:`MujocoSectionMap`, at the end): its soft landing has no post-impact state, so the
section is the stance leg's phase at mid-stance; the coordinates are the same 9.

Hybrid section: just after an impact (relabelled, the controller's clock at zero). A post-impact
stance state ``(q, v)`` has both feet on the ground, ``p_swing,z(q) = 0``, so its
independent coordinates are ``z = (q_a, v)`` (the four joint angles and the five
velocities, 9 numbers); the torso pitch ``q_0`` is solved from the foot-height constraint.
``P(z)`` runs one closed-loop step of the engine (no push) and returns the coordinates of
the next post-impact state. Its Jacobian is taken by central differences, one column per
coordinate; the run is stable to first order iff every eigenvalue lies inside the unit
circle.

What to expect: the twisting law brings ``y`` and ``dy`` (8 of the 9 directions) to zero in
finite time, within the step, so their eigenvalues are (numerically) zero; the remaining
one is the zero dynamics' own, the restricted Poincaré map's slope, which no tuning of
the output controller changes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import newton

from twistwalk.control._checks import positive
from twistwalk.errors import ParameterError, SimulationError
from twistwalk.hzd.mujoco_engine import LANDING_BLEND_PHASE, SIDES, MujocoLoop
from twistwalk.hzd.simulate import HybridEngine
from twistwalk.robots.declarations import RABBIT

#: The hybrid engine's section, in words.
HYBRID_SECTION = "just after the impact (relabelled), the pitch solved from both feet on the ground"

#: Names of the section coordinates: the actuated stance coordinates, then all the rates.
SECTION_COORDS = (
    *(c for c in RABBIT.stance_coordinates if c not in RABBIT.unactuated_stance),
    *(f"d_{c}" for c in RABBIT.stance_coordinates),
)


def section_coordinates(x) -> np.ndarray:
    """``z = (q[1:], v)`` of a post-impact state ``x = (q, v)``."""
    x = np.asarray(x, dtype=float)
    return np.concatenate([x[1:5], x[5:]])


def section_state(engine: HybridEngine, z, pitch_guess_rad: float) -> np.ndarray:
    """Return the post-impact state of coordinates ``z`` (its pitch puts the swing foot at 0)."""
    z = np.asarray(z, dtype=float)

    def height(pitch):
        q = np.concatenate([[pitch], z[:4]])
        return engine.stance.terms(q, np.zeros(5)).p_swing_m[1]

    pitch = newton(height, pitch_guess_rad, tol=1e-15, maxiter=50)
    return np.concatenate([[pitch], z])


def closed_loop_map(engine: HybridEngine, z, pitch_guess_rad: float) -> np.ndarray:
    """``P(z)``: one closed-loop step from the section back to it.

    Raises
    ------
    SimulationError
        If the step ends in a fall.
    """
    x = section_state(engine, z, pitch_guess_rad)
    _, x_next, reason = engine.step(x, 0.0, 0.0, None)
    if x_next is None:
        raise SimulationError(f"Poincaré map: the step from the section falls ({reason})")
    return section_coordinates(x_next)


@dataclass(frozen=True)
class PoincareResult:
    """The closed-loop Poincaré map's Jacobian at a point of the section.

    Attributes
    ----------
    z : numpy.ndarray
        The point (9), normally the fixed point's estimate.
    residual : float
        ``max |P(z) - z|`` (how far ``z`` is from a fixed point).
    jacobian : numpy.ndarray
        9 x 9, central differences.
    eigenvalues : numpy.ndarray
        Complex, sorted by decreasing modulus.
    step : float
        Finite-difference step (absolute, in rad and rad/s).
    engine : str
        The closed loop's engine (``"hybrid"`` or ``"mujoco"``).
    section : str
        The section, in words.
    """

    z: np.ndarray
    residual: float
    jacobian: np.ndarray
    eigenvalues: np.ndarray
    step: float
    engine: str = "hybrid"
    section: str = HYBRID_SECTION

    @property
    def spectral_radius(self) -> float:
        """Largest eigenvalue modulus."""
        return float(np.max(np.abs(self.eigenvalues)))

    @property
    def stable(self) -> bool:
        """Every eigenvalue strictly inside the unit circle."""
        return self.spectral_radius < 1.0

    def summary(self) -> str:
        """Every eigenvalue, and the verdict."""
        lines = [
            f"{self.engine} engine's closed-loop Poincaré map at |P(z) - z| = "
            f"{self.residual:.2e} (FD step {self.step:g}; section: {self.section})"
        ]
        for k, lam in enumerate(self.eigenvalues):
            lines.append(
                f"  lambda_{k + 1} = {lam.real:+.6f} {lam.imag:+.6f}i   |lambda| = {abs(lam):.6f}"
            )
        verdict = "all inside" if self.stable else "NOT all inside"
        lines.append(f"  spectral radius {self.spectral_radius:.6f}: {verdict} the unit circle")
        return "\n".join(lines)

    def as_dict(self) -> dict:
        """JSON-ready."""
        return {
            "residual": self.residual,
            "eigenvalues_real": [float(v.real) for v in self.eigenvalues],
            "eigenvalues_imag": [float(v.imag) for v in self.eigenvalues],
            "eigenvalue_moduli": [float(abs(v)) for v in self.eigenvalues],
            "spectral_radius": self.spectral_radius,
            "all_inside_unit_circle": self.stable,
            "fd_step": self.step,
            "engine": self.engine,
            "section": self.section,
            "coordinates": list(SECTION_COORDS),
        }


def poincare_jacobian(
    engine: HybridEngine, x_plus, step: float = 1e-3, refine: bool = True
) -> PoincareResult:
    """Jacobian of the closed-loop Poincaré map near the post-impact state ``x_plus``.

    Parameters
    ----------
    engine : HybridEngine
        The closed loop.
    x_plus : array_like
        A post-impact state near the fixed point (e.g. the designed orbit's).
    step : float
        Central-difference step. It must stay small enough for the implicit law to stay
        on its linear piece near the origin (``|e| << h^2 (mu1 + mu2)``).
    refine : bool
        Correct ``z`` by one Newton step, ``z += (I - J)^-1 (P(z) - z)``, and report the
        residual there (the Jacobian is the one computed at the given point).
    """
    positive("step", step)
    x_plus = np.asarray(x_plus, dtype=float)
    pitch = float(x_plus[0])
    return fd_jacobian(
        lambda z: closed_loop_map(engine, z, pitch), section_coordinates(x_plus), step, refine
    )


def fd_jacobian(map_, z0, step: float, refine: bool = True, p0=None, **labels) -> PoincareResult:
    """Central differences of ``map_`` (R^9 -> R^9) at ``z0``, its eigenvalues, one Newton step.

    ``p0``: ``map_(z0)`` if already known (the map is deterministic). ``labels``: the
    :class:`PoincareResult`'s ``engine`` and ``section``.
    """
    positive("step", step)
    z0 = np.asarray(z0, dtype=float)
    n = z0.size
    p0 = map_(z0) if p0 is None else np.asarray(p0, dtype=float)
    J = np.empty((n, n))
    for k in range(n):
        e = np.zeros(n)
        e[k] = step
        J[:, k] = (map_(z0 + e) - map_(z0 - e)) / (2.0 * step)
    z, residual = z0, float(np.max(np.abs(p0 - z0)))
    if refine:
        z = z0 + np.linalg.solve(np.eye(n) - J, p0 - z0)
        residual = float(np.max(np.abs(map_(z) - z)))
    lam = np.linalg.eigvals(J)
    lam = lam[np.argsort(-np.abs(lam))]
    return PoincareResult(z, residual, J, lam, float(step), **labels)


# ----------------------------------------------------------------------------- MuJoCo
#: Default section of the MuJoCo map: the phase at this fraction of the designed step.
MUJOCO_SECTION_PHASE = 0.5


@dataclass(frozen=True)
class MujocoSection:
    """A point of the MuJoCo closed loop on the section ``theta = theta_s``.

    Attributes
    ----------
    state : numpy.ndarray
        MuJoCo's full integration state there (``mjSTATE_INTEGRATION``: time, qpos, qvel,
        the solver's warm start, ctrl, applied forces).
    stance : str
        The leg in stance (``"left"`` or ``"right"``).
    step_start_s : float
        World time of the step's start (the touchdown), for the fall checks.
    z : numpy.ndarray
        Section coordinates (9, :data:`SECTION_COORDS`), in stance labels.
    """

    state: np.ndarray
    stance: str
    step_start_s: float
    z: np.ndarray

    @property
    def time_s(self) -> float:
        """MuJoCo's time at the section."""
        return float(self.state[0])


class MujocoSectionMap:
    """The MuJoCo closed loop's Poincaré map on the mid-stance section ``theta = theta_s``.

    ``theta_s = theta+ + section_phase (theta- - theta+)`` of the designed gait: the
    stance leg's phase, crossed once per step, away from the landing (the landing update
    must have blended out before it; checked). The crossing is found between MuJoCo steps
    and the last step shortened to land on it. Each application restarts the
    controller's sampling at the section (as the hybrid engine's map restarts it at the
    impact), runs one step through the touchdown (the legs swap roles) to the next
    crossing, and reads the state in the new stance labels: a step-to-step map.

    The coordinates: MuJoCo's 14 (``x, z`` of the hip, pitch, four joints and their
    rates) less the hip's ``x`` (translation invariance: the map commutes with a shift,
    which would give an eigenvalue of exactly 1 that says nothing about stability) and
    less the pitch (fixed by ``theta = theta_s``), less the stance foot's contact state
    (its penetration and its velocity, 2 + 2 numbers that the soft contact, time
    constant 5 ms, sets within milliseconds): ``z`` = the stance-pinned model's
    ``(q_a, v)``, 9 numbers. :meth:`lift` turns ``z`` into a MuJoCo state with the
    stance foot at the base point's position and velocity (penetration and creep kept),
    the hip placed by the kinematics, and the base point's solver warm start.
    """

    def __init__(
        self,
        engine: HybridEngine,
        section_phase: float = MUJOCO_SECTION_PHASE,
        options=None,
        landing_blend_phase: float | None = LANDING_BLEND_PHASE,
    ) -> None:
        if not 0.0 < float(section_phase) < 1.0:
            raise ParameterError(f"section_phase={section_phase} must be in (0, 1)")
        self.engine = engine
        self.loop = MujocoLoop(engine, options, landing_blend_phase)
        vc = engine.controller.constraints
        self.section_phase = float(section_phase)
        self.theta_s = float(vc.theta_plus_rad + section_phase * vc.delta_theta_rad)
        self.label = f"theta = {self.theta_s:.4f} rad ({section_phase:g} of the designed step)"

    def _here(self, step_start_s: float) -> MujocoSection:
        r = self.loop.r
        return MujocoSection(
            self.loop.state(), r.stance, step_start_s, section_coordinates(r.stance_state())
        )

    def first(self, x0) -> MujocoSection:
        """Place the robot at the stance state ``x0`` and walk to the section (no landing)."""
        self.loop.place(x0)
        while True:
            _, reason, at = self.loop.period(None, None, self.theta_s)
            if reason:
                raise SimulationError(f"MuJoCo Poincaré map: fell before the section ({reason})")
            if at:
                return self._here(0.0)

    def advance(self, sec: MujocoSection) -> MujocoSection:
        """One step: from the section point ``sec`` through a touchdown to the next crossing.

        Raises
        ------
        SimulationError
            On a fall, or if the section is reached with the landing update in force.
        """
        loop = self.loop
        loop.restore(sec.state, sec.stance, sec.step_start_s)
        landed = False
        while True:
            touchdown, reason, at = loop.period(None, None, self.theta_s if landed else None)
            if reason:
                raise SimulationError(f"MuJoCo Poincaré map: the step falls ({reason})")
            if touchdown:
                loop.touchdown()
                landed = True
            if at:
                break
        corr = loop.ctl.correction
        if loop.landing.active or (corr is not None and corr.theta_end_rad > self.theta_s):
            raise SimulationError(
                f"MuJoCo Poincaré map: the section {self.label} comes before the landing "
                "update has blended out; take a later section_phase"
            )
        return self._here(loop.t0)

    def lift(self, base: MujocoSection, z) -> MujocoSection:
        """Return the MuJoCo state of coordinates ``z`` beside ``base`` (class docstring)."""
        loop, model = self.loop, self.engine.model
        z = np.asarray(z, dtype=float)
        loop.restore(base.state, base.stance, base.step_start_s)
        mj, r = loop.mujoco, loop.r
        mj.mj_forward(r.m, r.d)
        jac = np.zeros((3, r.m.nv))
        mj.mj_jacSite(r.m, r.d, jac, None, r.site[base.stance])
        foot = np.array(r.d.site_xpos[r.site[base.stance]])[[0, 2]]
        foot_v = (jac @ r.d.qvel)[[0, 2]]
        q_s = np.concatenate([[self.theta_s - z[0] - 0.5 * z[1]], z[:4]])
        q_e, v_e, _ = model.stance_to_floating(q_s, z[4:])
        q_e[:2] += foot
        v_e[:2] += foot_v
        if base.stance != SIDES[0]:
            q_e[2:], v_e[2:] = r.relabel(q_e[2:]), r.relabel(v_e[2:])
        loop.restore(base.state, base.stance, base.step_start_s)
        r.d.qpos[:], r.d.qvel[:] = q_e, v_e
        r.changed()
        return MujocoSection(loop.state(), base.stance, base.step_start_s, z.copy())

    def __call__(self, base: MujocoSection, z) -> np.ndarray:
        """``P(z)``: the next section's coordinates from the lifted ``z``."""
        return self.advance(self.lift(base, z)).z


@dataclass(frozen=True)
class MujocoOrbit:
    """MuJoCo's own periodic orbit, found by walking (no push) on the section map.

    Attributes
    ----------
    section : MujocoSection
        The last section point (the fixed point's estimate).
    residuals : tuple of float
        ``max |z_{k+1} - z_k|`` step after step.
    step_durations_s : tuple of float
        Time between consecutive sections.
    """

    section: MujocoSection
    residuals: tuple[float, ...]
    step_durations_s: tuple[float, ...]


def find_mujoco_orbit(
    smap: MujocoSectionMap, x0, tol: float = 1e-5, max_steps: int = 40
) -> MujocoOrbit:
    """Walk without the push from ``x0`` until the section point moves less than ``tol``."""
    positive("tol", tol)
    sec = smap.first(x0)
    residuals, durations = [], []
    while len(residuals) < max_steps:
        nxt = smap.advance(sec)
        residuals.append(float(np.max(np.abs(nxt.z - sec.z))))
        durations.append(nxt.time_s - sec.time_s)
        sec = nxt
        if residuals[-1] < tol:
            break
    return MujocoOrbit(sec, tuple(residuals), tuple(durations))


def mujoco_poincare_jacobian(
    smap: MujocoSectionMap, base: MujocoSection, step: float, p0=None
) -> PoincareResult:
    """Central differences of the MuJoCo section map at ``base`` (lifted), one Newton step."""
    return fd_jacobian(
        lambda z: smap(base, z), base.z, step, True, p0, engine="mujoco", section=smap.label
    )
