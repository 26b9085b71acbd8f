"""Result of a simulation run: time series, contact statistics, save/load.

Sampling: ``N`` steps of length ``dt_s`` give ``N + 1`` *states* at
``time_s[k] = t_0 + k dt_s`` (``q9``, ``v9``, the contact points' kinematics,
energies, foot slip: first axis ``N + 1``) and ``N`` *steps* (torques, contact
impulses and status, solver iterations and residuals, external forces: first
axis ``N``), step ``k`` going from state ``k`` to state ``k + 1`` (its start
time is ``time_s[k]``, see :attr:`SimResult.step_time_s`).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from twistwalk.errors import ReferenceFileError
from twistwalk.model.conventions import SIDES
from twistwalk.model.feet import foot_pitch_rad
from twistwalk.sim._kernels.modes import ContactMode

__all__ = [
    "CONTACT_MODE_NAMES",
    "ContactMode",
    "MODE_NONE",
    "MODE_SEPARATE",
    "MODE_SLIDE_NEG",
    "MODE_SLIDE_POS",
    "MODE_STICK",
    "ContactReport",
    "SimResult",
]

#: Contact status codes of :attr:`SimResult.contact_mode` (:class:`ContactMode`).
MODE_NONE = ContactMode.NONE  # not a candidate (gap and predicted gap above the margin)
MODE_SEPARATE = ContactMode.SEPARATE  # candidate, no normal impulse
MODE_STICK = ContactMode.STICK  # impulse, zero tangential velocity
MODE_SLIDE_POS = ContactMode.SLIDE_POS  # impulse, sliding towards +x (p_t = -mu p_n)
MODE_SLIDE_NEG = ContactMode.SLIDE_NEG  # impulse, sliding towards -x (p_t = +mu p_n)

#: Names of the codes, ``CONTACT_MODE_NAMES[code + 1]``.
CONTACT_MODE_NAMES: tuple[str, ...] = ("none", "separate", "stick", "slide+", "slide-")

_FORMAT_VERSION = 1


@dataclass(frozen=True)
class ContactReport:
    """Summary of the contact solver's work over a run (:meth:`SimResult.contact_report`).

    Attributes
    ----------
    n_steps : int
        Steps simulated.
    n_contact_steps : int
        Steps with at least one candidate contact (a contact problem solved).
    iterations_max, iterations_mean : float
        PGS sweeps per contact step (exact solver: mode combinations examined).
    n_not_converged : int
        Contact steps whose solver stopped at its iteration cap.
    residual_max : float
        Largest natural-map residual (dimensionless).
    complementarity_max_Ns_m_s : float
        Largest complementarity / dissipation residual (impulse x velocity).
    cone_max_Ns : float
        Largest friction-cone violation (impulse).
    penetration_velocity_max_m_s : float
        Largest violation of the biased Signorini condition (velocity).
    penetration_depth_max_m : float
        Deepest penetration of a contact point below the ground over the run.
    active_fraction : dict
        Per contact frame, the fraction of steps it took a normal impulse.
    sliding_steps : dict
        Per contact frame, the number of steps it slid.
    max_foot_slip_m : dict
        Per foot, the largest slip while flat on the ground (NaN: never flat).
    max_foot_pitch_touching_rad : dict
        Per foot, the largest absolute pitch at a state reached by a step in
        which its heel or toe carried a normal impulse (NaN: never touched).
    """

    n_steps: int
    n_contact_steps: int
    iterations_max: float
    iterations_mean: float
    n_not_converged: int
    residual_max: float
    complementarity_max_Ns_m_s: float
    cone_max_Ns: float
    penetration_velocity_max_m_s: float
    penetration_depth_max_m: float
    active_fraction: dict[str, float]
    sliding_steps: dict[str, int]
    max_foot_slip_m: dict[str, float]
    max_foot_pitch_touching_rad: dict[str, float]

    def __str__(self) -> str:
        lines = [
            f"contact steps: {self.n_contact_steps} of {self.n_steps}",
            f"solver iterations: mean {self.iterations_mean:.2f}, max {self.iterations_max:.0f}; "
            f"not converged: {self.n_not_converged}",
            f"residuals: natural map {self.residual_max:.2e}, complementarity "
            f"{self.complementarity_max_Ns_m_s:.2e} N s m/s, cone {self.cone_max_Ns:.2e} N s, "
            f"penetration velocity {self.penetration_velocity_max_m_s:.2e} m/s",
            f"deepest penetration: {self.penetration_depth_max_m * 1e3:.4f} mm",
            "active fraction: "
            + ", ".join(f"{k} {v:.3f}" for k, v in self.active_fraction.items()),
            "sliding steps: " + ", ".join(f"{k} {v}" for k, v in self.sliding_steps.items()),
            "max slip of a flat foot: "
            + ", ".join(f"{k} {v * 1e3:.4f} mm" for k, v in self.max_foot_slip_m.items()),
            "max |pitch| of a touching foot: "
            + ", ".join(f"{k} {v:.4f} rad" for k, v in self.max_foot_pitch_touching_rad.items()),
        ]
        return "\n".join(lines)


@dataclass(frozen=True)
class SimResult:
    """Everything a simulation run produced (arrays are read-only).

    Attributes
    ----------
    dt_s : float
        Time step.
    time_s : numpy.ndarray
        Times of the states, (N + 1,).
    q9, v9 : numpy.ndarray
        States of the floating model, (N + 1, 9).
    torque_Nm : numpy.ndarray
        Joint torques applied over each step, URDF joint order, (N, 6).
    contact_frames : tuple of str
        Contact point names, the order of every per-contact axis.
    contact_impulse_Ns : numpy.ndarray
        (normal, tangential) impulse of each contact over each step,
        (N, m, 2); force = impulse / dt_s.
    contact_active : numpy.ndarray
        Whether each contact took a positive normal impulse, (N, m) bool.
    contact_mode : numpy.ndarray
        Status code of each contact, (N, m) int8: ``MODE_NONE`` (-1, not a
        candidate), ``MODE_SEPARATE``, ``MODE_STICK``, ``MODE_SLIDE_POS``,
        ``MODE_SLIDE_NEG``.
    contact_candidates : numpy.ndarray
        Number of candidate contacts of each step, (N,).
    pgs_iterations : numpy.ndarray
        Solver iterations of each step, (N,) (0 without candidates).
    pgs_residual : numpy.ndarray
        Natural-map residual of each step's contact solution, (N,).
    pgs_converged : numpy.ndarray
        Whether the solver met its tolerance, (N,) bool.
    complementarity_residual, cone_residual, penetration_residual : numpy.ndarray
        Physical residuals of each step's contact solution, (N,) (see
        :mod:`twistwalk.sim.contact`).
    external_force_frames : tuple of str
        Frames of the external forces.
    external_force_N : numpy.ndarray
        Mean external force over each step, (N, n_forces, 2) world (x, z).
    corner_position_m, corner_velocity_m_s : numpy.ndarray
        Contact points' (x, z) position and velocity at each state, (N + 1, m, 2).
    kinetic_energy_J, potential_energy_J : numpy.ndarray
        Energies at each state, (N + 1,); the potential energy is
        ``-m g . com`` with the run's gravity vector (zero at the origin).
    foot_slip_m : numpy.ndarray
        Per state, slip of the left and right foot since it became flat on
        the ground (NaN when it is not flat), (N + 1, 2).
    ground_height_m : float
        Height of the ground.
    fell : bool
        Whether the fall detector ended the run.
    fall_reason : str
        Why (empty if not fallen).
    fall_time_s : float
        Time of the state at which the fall was detected (NaN if none).
    metadata : dict
        The simulator's parameters (JSON-serialisable).
    """

    dt_s: float
    time_s: np.ndarray
    q9: np.ndarray
    v9: np.ndarray
    torque_Nm: np.ndarray
    contact_frames: tuple[str, ...]
    contact_impulse_Ns: np.ndarray
    contact_active: np.ndarray
    contact_mode: np.ndarray
    contact_candidates: np.ndarray
    pgs_iterations: np.ndarray
    pgs_residual: np.ndarray
    pgs_converged: np.ndarray
    complementarity_residual: np.ndarray
    cone_residual: np.ndarray
    penetration_residual: np.ndarray
    external_force_frames: tuple[str, ...]
    external_force_N: np.ndarray
    corner_position_m: np.ndarray
    corner_velocity_m_s: np.ndarray
    kinetic_energy_J: np.ndarray
    potential_energy_J: np.ndarray
    foot_slip_m: np.ndarray
    ground_height_m: float = 0.0
    fell: bool = False
    fall_reason: str = ""
    fall_time_s: float = math.nan
    metadata: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, np.ndarray):
                value.flags.writeable = False
        n = self.torque_Nm.shape[0]
        if self.time_s.shape != (n + 1,):
            raise ValueError(
                f"SimResult: time_s has shape {self.time_s.shape}, expected ({n + 1},) for "
                f"{n} steps"
            )

    # ------------------------------------------------------------------ views
    @property
    def n_steps(self) -> int:
        """Number of steps simulated."""
        return int(self.torque_Nm.shape[0])

    @property
    def step_time_s(self) -> np.ndarray:
        """Start time of each step, (N,)."""
        return self.time_s[:-1]

    @property
    def contact_force_N(self) -> np.ndarray:
        """Mean contact force over each step (impulse / dt), (N, m, 2)."""
        return self.contact_impulse_Ns / self.dt_s

    @property
    def total_energy_J(self) -> np.ndarray:
        """Kinetic plus potential energy at each state, (N + 1,)."""
        return self.kinetic_energy_J + self.potential_energy_J

    @property
    def hip_position_m(self) -> np.ndarray:
        """Hip (torso frame origin) position (x, z) at each state, (N + 1, 2)."""
        return self.q9[:, :2]

    @property
    def foot_pitch_rad(self) -> np.ndarray:
        """Absolute pitch of the left and right foot at each state, (N + 1, 2) (toe down > 0).

        From the foot's heel and toe corners
        (:func:`twistwalk.model.feet.foot_pitch_rad`); for a foot whose corners
        are not both contact frames, the sum of the torso and leg joint angles.
        """
        q = self.q9
        out = np.stack([q[:, 2] + q[:, 3:6].sum(axis=1), q[:, 2] + q[:, 6:9].sum(axis=1)], axis=1)
        for s, side in enumerate(SIDES):
            names = (f"{side}_heel", f"{side}_toe")
            if all(name in self.contact_frames for name in names):
                heel, toe = (self.corner_position_m[:, self.frame_index(n)] for n in names)
                out[:, s] = foot_pitch_rad(heel, toe)
        return out

    def frame_index(self, frame: str) -> int:
        """Index of contact ``frame`` in the per-contact axes."""
        try:
            return self.contact_frames.index(frame)
        except ValueError:
            raise KeyError(
                f"{frame!r} is not a contact frame of this run: {self.contact_frames}"
            ) from None

    # ------------------------------------------------------------------ summary
    def contact_report(self) -> ContactReport:
        """Summary statistics of the contacts and of the contact solver over the run."""
        has = self.contact_candidates > 0
        it = self.pgs_iterations[has]
        depth = self.ground_height_m - self.corner_position_m[:, :, 1]
        slip = {}
        pitch_touching = {}
        pitch = np.abs(self.foot_pitch_rad[1:])
        for s, side in enumerate(SIDES):
            col = self.foot_slip_m[:, s]
            slip[side] = float(np.nanmax(col)) if np.any(np.isfinite(col)) else math.nan
            corners = [
                i for i, f in enumerate(self.contact_frames) if f in (f"{side}_heel", f"{side}_toe")
            ]
            touching = self.contact_active[:, corners].any(axis=1) if corners else None
            pitch_touching[side] = (
                float(pitch[touching, s].max())
                if touching is not None and touching.any()
                else math.nan
            )

        def mx(a: np.ndarray) -> float:
            return float(a.max()) if a.size else 0.0

        n = max(self.n_steps, 1)
        return ContactReport(
            n_steps=self.n_steps,
            n_contact_steps=int(has.sum()),
            iterations_max=mx(it),
            iterations_mean=float(it.mean()) if it.size else 0.0,
            n_not_converged=int((~self.pgs_converged & has).sum()),
            residual_max=mx(self.pgs_residual[has]),
            complementarity_max_Ns_m_s=mx(self.complementarity_residual),
            cone_max_Ns=mx(self.cone_residual),
            penetration_velocity_max_m_s=mx(self.penetration_residual),
            penetration_depth_max_m=max(0.0, mx(depth)),
            active_fraction={
                name: float(self.contact_active[:, i].sum()) / n
                for i, name in enumerate(self.contact_frames)
            },
            sliding_steps={
                name: int((self.contact_mode[:, i] >= MODE_SLIDE_POS).sum())
                for i, name in enumerate(self.contact_frames)
            },
            max_foot_slip_m=slip,
            max_foot_pitch_touching_rad=pitch_touching,
        )

    # ------------------------------------------------------------------ files
    def save(self, path: str | Path) -> Path:
        """Write the result to one ``.npz`` file (arrays + JSON metadata); returns the path."""
        path = Path(path)
        arrays: dict[str, np.ndarray] = {}
        meta: dict[str, Any] = {"format_version": _FORMAT_VERSION}
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, np.ndarray):
                arrays[f.name] = value
            elif isinstance(value, tuple):
                meta[f.name] = list(value)
            else:
                meta[f.name] = value
        if isinstance(meta.get("fall_time_s"), float) and math.isnan(meta["fall_time_s"]):
            meta["fall_time_s"] = None
        arrays["__metadata__"] = np.array(json.dumps(meta))
        with path.open("wb") as fh:
            np.savez_compressed(fh, **arrays)
        return path

    @classmethod
    def load(cls, path: str | Path) -> SimResult:
        """Read a file written by :meth:`save`.

        Raises
        ------
        ReferenceFileError
            If the file is missing, unreadable or not a simulation result.
        """
        path = Path(path)
        try:
            with np.load(path, allow_pickle=False) as npz:
                data = {k: npz[k] for k in npz.files}
        except (OSError, ValueError) as exc:
            raise ReferenceFileError(
                f"cannot read simulation result {str(path)!r}: {exc}"
            ) from None
        if "__metadata__" not in data:
            raise ReferenceFileError(f"{str(path)!r} is not a simulation result (no metadata)")
        meta = json.loads(str(data.pop("__metadata__")))
        if meta.pop("format_version", None) != _FORMAT_VERSION:
            raise ReferenceFileError(f"{str(path)!r}: unknown simulation result format")
        kwargs: dict[str, Any] = {}
        for f in fields(cls):
            if f.name in data:
                kwargs[f.name] = data[f.name]
            elif f.name in meta:
                value = meta[f.name]
                if f.name in ("contact_frames", "external_force_frames"):
                    value = tuple(value)
                if f.name == "fall_time_s" and value is None:
                    value = math.nan
                kwargs[f.name] = value
            else:
                raise ReferenceFileError(f"{str(path)!r}: simulation result lacks {f.name!r}")
        return cls(**kwargs)
