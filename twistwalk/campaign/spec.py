"""Campaign specs: TOML files and built-in presets, as validated frozen dataclasses.

A spec names the number of steps, the controllers to compare (registry names
of :mod:`twistwalk.campaign.controllers`), fixed scenario settings and the
axes varied: a grid (every combination of the listed values) and/or seeded
uniform random samples on ranges (each sample combined with every grid point).
Every point is run with every controller. Example::

    name = "my-map"
    steps = 3
    controllers = ["paper", "implicit-cf", "pd"]
    push_step = 1                 # push_phase places the push in this step (0-based)
    design_push_force_N = [50.0, 2.5]   # the push the gains are tuned for

    [base]                        # fixed ScenarioOptions fields
    push_duration_s = 0.07

    [grid]
    push_fx_N = [0, 50, 100]
    push_phase = [0.2, 0.6]

    [random]
    samples = 4
    seed = 1
    [random.ranges]
    friction_coefficient = [0.3, 0.9]

Axis names: the scalar fields of :class:`~twistwalk.pipeline.ScenarioOptions`
(see :data:`SCENARIO_AXES`) and the derived axes ``push_fx_N`` / ``push_fz_N``
(components of ``push_force_N``) and ``push_phase`` (the push onset as a
fraction of the reference step time within step ``push_step``), and the model
scale factors ``mass_scale`` / ``inertia_scale`` of the simulated robot
(:data:`MODEL_AXES`). Axes declared for later (:data:`NOT_AVAILABLE_AXES`)
are refused with a :class:`NotAvailableError`.

Robots: a spec is biped7's unless it says ``robot = "NAME"``; another robot's spec
takes that robot's kinds, axes and controllers (its campaign backend,
:mod:`twistwalk.campaign.robots`; RABBIT's: :mod:`twistwalk.hzd.campaign`) and the
gait its runs walk (``CampaignSpec.gait``, whose digest the spec hash records).
biped7's specs, hashes and run ids are what they were without the key.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import tomllib

from twistwalk.campaign.controllers import controller
from twistwalk.campaign.errors import NotAvailableError, SpecError
from twistwalk.campaign.robots import backend
from twistwalk.robots.registry import DEFAULT_ROBOT, robot_names

__all__ = [
    "AXIS_KINDS",
    "NOT_AVAILABLE_AXES",
    "PRESETS",
    "SCENARIO_AXES",
    "CampaignSpec",
    "MODEL_AXES",
    "GridAxis",
    "RandomAxis",
    "RunSpec",
    "canonical_json",
    "load_spec",
    "preset",
]

#: Scalar ScenarioOptions fields usable as axes, with their kind.
SCENARIO_AXES: dict[str, str] = {
    "push": "bool",
    "push_start_s": "float",
    "push_duration_s": "float",
    "settling_time_s": "float",
    "r0": "float",
    "certified": "bool",
    "boundary_layer": "float",
    "dt_s": "float",
    "friction_coefficient": "float",
    "zmp_margin_m": "float",
    "tol_q_rad": "float",
    "tol_v_rad_s": "float",
    "initial_error_rad": "float",
    "seed": "int",
    "engine": "str",
    "mj_timeconst_s": "float",
    "mj_dampratio": "float",
    "mj_sphere_radius_m": "float",
    "mj_start_depth_m": "float",
    "delay_s": "float",
    "actuator_lag_s": "float",
    "rate_noise_rad_s": "float",
    "angle_noise_rad": "float",
    "quantisation_rad": "float",
    "parasitic_seed": "int",
}
#: The values a text axis takes.
AXIS_CHOICES: dict[str, tuple[str, ...]] = {"engine": ("twistwalk", "mujoco")}
#: Scale factors of the *simulated* robot (the controller keeps the nominal model):
#: every link's ``<mass>`` and every ``<inertia>`` of the URDF
#: (:func:`twistwalk.model.urdf.scaled_urdf_text`).
MODEL_AXES: dict[str, str] = {"mass_scale": "float", "inertia_scale": "float"}
#: Every axis name accepted, with its kind.
AXIS_KINDS: dict[str, str] = {
    **SCENARIO_AXES,
    **MODEL_AXES,
    "push_fx_N": "float",
    "push_fz_N": "float",
    "push_phase": "float",
}
#: Axes of the issue that the pipeline cannot run yet, with the reason (none now;
#: kept so that a declared-but-missing axis is refused with its reason).
NOT_AVAILABLE_AXES: dict[str, str] = {}

Value = bool | int | float | str


def canonical_json(obj: Any) -> str:
    """Return the canonical JSON text of ``obj`` (sorted keys, no spaces, exact floats)."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False)


def _coerce(axis: str, value: Any, where: str) -> Value:
    """Return ``value`` as the kind of ``axis`` or raise SpecError."""
    kind = AXIS_KINDS[axis]
    if kind == "str":
        if value not in AXIS_CHOICES[axis]:
            raise SpecError(
                f"{where}: {axis} = {value!r} must be one of {list(AXIS_CHOICES[axis])}"
            )
        return str(value)
    if kind == "bool":
        if not isinstance(value, bool):
            raise SpecError(f"{where}: {axis} = {value!r} must be true or false")
        return value
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise SpecError(f"{where}: {axis} = {value!r} must be a number")
    if kind == "int":
        if value != int(value):
            raise SpecError(f"{where}: {axis} = {value!r} must be a whole number")
        return int(value)
    if not math.isfinite(value):
        raise SpecError(f"{where}: {axis} = {value!r} must be finite")
    if axis in MODEL_AXES and not value > 0:
        raise SpecError(f"{where}: {axis} = {value!r} must be a scale factor > 0")
    return float(value)


def _check_axis_name(axis: str, where: str) -> None:
    if axis in NOT_AVAILABLE_AXES:
        raise NotAvailableError(
            f"{where}: axis {axis!r} is not available yet: {NOT_AVAILABLE_AXES[axis]}"
        )
    if axis not in AXIS_KINDS:
        raise SpecError(f"{where}: unknown axis {axis!r} (known: {', '.join(sorted(AXIS_KINDS))})")


@dataclass(frozen=True)
class GridAxis:
    """An axis with listed values (every combination with the other grid axes is run)."""

    name: str
    values: tuple[Value, ...]

    def __post_init__(self) -> None:
        where = f"[grid] {self.name}"
        _check_axis_name(self.name, where)
        if not self.values:
            raise SpecError(f"{where}: the list of values is empty")
        vals = tuple(_coerce(self.name, v, where) for v in self.values)
        if len(set(vals)) != len(vals):
            raise SpecError(f"{where}: values {list(vals)!r} repeat")
        object.__setattr__(self, "values", vals)


@dataclass(frozen=True)
class RandomAxis:
    """An axis sampled uniformly on ``[low, high]`` (seeded)."""

    name: str
    low: float
    high: float

    def __post_init__(self) -> None:
        where = f"[random.ranges] {self.name}"
        _check_axis_name(self.name, where)
        if AXIS_KINDS[self.name] != "float":
            raise SpecError(f"{where}: only real-valued axes can be sampled")
        lo, hi = (_coerce(self.name, v, where) for v in (self.low, self.high))
        if not lo < hi:
            raise SpecError(f"{where}: the range [{lo}, {hi}] must have low < high")
        object.__setattr__(self, "low", lo)
        object.__setattr__(self, "high", hi)


@dataclass(frozen=True)
class RunSpec:
    """One run: a point of the axes with one controller (picklable, sent to workers).

    ``run_id`` is a hash of everything that defines the run, so the same spec
    always gives the same ids (the resume key).
    """

    run_id: str
    index: int
    controller: str
    point: tuple[tuple[str, Value], ...]
    steps: int
    base: tuple[tuple[str, Value], ...]
    push_step: int
    design_push_force_N: tuple[float, float]
    robot: str = "biped7"
    #: The robot's gait when it is not the worker's own (RABBIT: the HZD gait); not compared.
    gait: Any = field(default=None, compare=False, repr=False)

    @property
    def params(self) -> dict[str, Value]:
        """The axis values of the run."""
        return dict(self.point)


@dataclass(frozen=True)
class CampaignSpec:
    """A validated campaign spec (see the module docstring)."""

    name: str
    steps: int
    controllers: tuple[str, ...]
    grid: tuple[GridAxis, ...] = ()
    random: tuple[RandomAxis, ...] = ()
    samples: int = 0
    seed: int = 0
    base: tuple[tuple[str, Value], ...] = ()
    push_step: int = 1
    design_push_force_N: tuple[float, float] = (50.0, 2.5)
    description: str = field(default="", compare=False)
    robot: str = DEFAULT_ROBOT
    #: The gait every run walks, for a robot whose campaign takes one (RABBIT's
    #: :class:`~twistwalk.hzd.design.HzdGait`); its digest is part of the spec hash.
    gait: Any = field(default=None, compare=False, repr=False)

    def __post_init__(self) -> None:
        _validate_spec(self)

    def _robot_ident(self) -> dict[str, Any]:
        """Return what a robot other than the default adds to the spec and run ids."""
        if self.robot == DEFAULT_ROBOT:
            return {}
        return {"robot": self.robot, "gait_sha256": backend(self.robot).gait_digest(self.gait)}

    @property
    def axis_names(self) -> tuple[str, ...]:
        """Axis names in spec order (grid first, then random)."""
        return tuple(a.name for a in self.grid) + tuple(a.name for a in self.random)

    def points(self) -> list[dict[str, Value]]:
        """Every axis point (grid combinations, each with every random sample)."""
        grid = [
            dict(zip([a.name for a in self.grid], c, strict=True))
            for c in itertools.product(*(a.values for a in self.grid))
        ]
        if not self.random:
            return grid
        rng = np.random.default_rng(self.seed)
        lows = np.array([a.low for a in self.random])
        highs = np.array([a.high for a in self.random])
        draws = rng.uniform(lows, highs, size=(self.samples, len(self.random)))
        samples = [
            {a.name: float(x) for a, x in zip(self.random, row, strict=True)} for row in draws
        ]
        return [{**g, **s} for g in grid for s in samples]

    def runs(self) -> list[RunSpec]:
        """Every run, points outer and controllers inner, with their ids."""
        out = []
        extra = self._robot_ident()
        for point in self.points():
            for ctl in self.controllers:
                ident = {
                    "controller": ctl,
                    "point": point,
                    "steps": self.steps,
                    "base": dict(self.base),
                    "push_step": self.push_step,
                    "design_push_force_N": list(self.design_push_force_N),
                    **extra,
                }
                run_id = hashlib.sha256(canonical_json(ident).encode()).hexdigest()[:16]
                out.append(
                    RunSpec(
                        run_id,
                        len(out),
                        ctl,
                        tuple(point.items()),
                        self.steps,
                        self.base,
                        self.push_step,
                        self.design_push_force_N,
                        self.robot,
                        self.gait,
                    )
                )
        return out

    def to_dict(self) -> dict[str, Any]:
        """Return the spec as TOML-shaped data (what :meth:`from_dict` reads)."""
        d: dict[str, Any] = {
            "name": self.name,
            "steps": self.steps,
            "controllers": list(self.controllers),
            "push_step": self.push_step,
            "design_push_force_N": list(self.design_push_force_N),
            "base": dict(self.base),
            "grid": {a.name: list(a.values) for a in self.grid},
            **self._robot_ident(),
        }
        if self.random:
            d["random"] = {
                "samples": self.samples,
                "seed": self.seed,
                "ranges": {a.name: [a.low, a.high] for a in self.random},
            }
        return d

    @property
    def spec_hash(self) -> str:
        """SHA-256 (hex, 16 digits) of the canonical JSON of :meth:`to_dict`."""
        return hashlib.sha256(canonical_json(self.to_dict()).encode()).hexdigest()[:16]

    @classmethod
    def from_dict(cls, data: dict[str, Any], source: str = "spec") -> CampaignSpec:
        """Build and validate a spec from TOML-shaped data."""
        return _from_dict(data, source)


def _validate_spec(spec: CampaignSpec) -> None:
    """Check the whole spec; raise SpecError naming the field at fault."""
    if not spec.name:
        raise SpecError("spec: name must be a non-empty string")
    for key in ("steps", "push_step", "samples", "seed"):
        v = getattr(spec, key)
        if isinstance(v, bool) or not isinstance(v, int) or v < (1 if key == "steps" else 0):
            low = 1 if key == "steps" else 0
            raise SpecError(f"spec {spec.name!r}: {key} = {v!r} must be a whole number >= {low}")
    if not spec.controllers or len(set(spec.controllers)) != len(spec.controllers):
        raise SpecError(f"spec {spec.name!r}: controllers must be a non-empty list without repeats")
    if bool(spec.random) != (spec.samples > 0):
        raise SpecError(f"spec {spec.name!r}: [random] needs both samples >= 1 and ranges")
    names = [*spec.axis_names, *(k for k, _ in spec.base)]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise SpecError(
            f"spec {spec.name!r}: {', '.join(dup)} given more than once "
            "(grid, random and base must name different fields)"
        )
    if "push_phase" in names and "push_start_s" in names:
        raise SpecError(f"spec {spec.name!r}: push_phase and push_start_s exclude each other")
    for key, value in spec.base:
        _check_axis_name(key, "[base]")
        _coerce(key, value, "[base]")
    if len(spec.design_push_force_N) != 2 or not all(
        math.isfinite(f) for f in spec.design_push_force_N
    ):
        raise SpecError(f"spec {spec.name!r}: design_push_force_N must be two finite numbers")
    if spec.robot not in robot_names():
        raise SpecError(f"spec {spec.name!r}: robot {spec.robot!r} is not registered (the "
                        f"registered robots are {', '.join(robot_names())})")  # fmt: skip
    if spec.robot != DEFAULT_ROBOT:
        backend(spec.robot).validate_spec(spec)  # its axes, controllers and gait
        return
    if spec.gait is not None:
        raise SpecError(f"spec {spec.name!r}: biped7's runs walk its default reference; no gait")
    nominal = {"mu1": 1.0, "mu2": 2.0, "N": 0.5, "boundary_layer": 0.1}
    for name in spec.controllers:
        fixed = set(controller(name).overrides(nominal))
        clash = sorted(fixed & set(names))
        if clash:
            raise SpecError(
                f"spec {spec.name!r}: {', '.join(clash)} is set by controller "
                f"{name!r}; remove it from the spec or the controller list"
            )


def _from_dict(data: dict[str, Any], source: str) -> CampaignSpec:
    known = {
        "name",
        "description",
        "steps",
        "controllers",
        "push_step",
        "design_push_force_N",
        "base",
        "grid",
        "random",
        "robot",
    }
    extra = sorted(set(data) - known)
    if extra:
        raise SpecError(
            f"{source}: unknown key(s) {', '.join(extra)} (known: {', '.join(sorted(known))})"
        )
    for key in ("name", "steps", "controllers"):
        if key not in data:
            raise SpecError(f"{source}: missing key {key!r}")
    grid = data.get("grid", {})
    rnd = data.get("random", {})
    if not isinstance(grid, dict) or not isinstance(rnd, dict):
        raise SpecError(f"{source}: [grid] and [random] must be tables")
    for k, v in grid.items():
        if not isinstance(v, list):
            raise SpecError(f"{source}: [grid] {k} must be a list of values")
    ranges = rnd.get("ranges", {})
    for k, v in ranges.items():
        if not (isinstance(v, list) and len(v) == 2):
            raise SpecError(f"{source}: [random.ranges] {k} must be [low, high]")
    if set(rnd) - {"samples", "seed", "ranges"}:
        raise SpecError(f"{source}: [random] takes samples, seed and ranges only")
    design = data.get("design_push_force_N", (50.0, 2.5))
    if not isinstance(design, list | tuple) or len(design) != 2:
        raise SpecError(f"{source}: design_push_force_N must be [F_x, F_z]")
    ctls = data["controllers"]
    if not isinstance(ctls, list) or not all(isinstance(c, str) for c in ctls):
        raise SpecError(f"{source}: controllers must be a list of names")
    return CampaignSpec(
        name=str(data["name"]), steps=data["steps"], controllers=tuple(ctls),
        grid=tuple(GridAxis(k, tuple(v)) for k, v in grid.items()),
        random=tuple(RandomAxis(k, v[0], v[1]) for k, v in ranges.items()),
        samples=rnd.get("samples", 0), seed=rnd.get("seed", 0),
        base=tuple(sorted(data.get("base", {}).items())),
        push_step=data.get("push_step", 1),
        design_push_force_N=(float(design[0]), float(design[1])),
        description=str(data.get("description", "")),
        robot=str(data.get("robot", DEFAULT_ROBOT)),
    )  # fmt: skip


# --------------------------------------------------------------------------- presets
#: The paper's law, the best law (implicit twisting with the contact-feasible
#: projection, the default of ``twistwalk simulate``) and the PD baseline.
_ALL = ["paper", "implicit-cf", "pd"]
_FORCES = [0.0, 25.0, 50.0, 75.0, 100.0, 125.0, 150.0, 175.0, 200.0]
#: Built-in specs by name (TOML-shaped data).
PRESETS: dict[str, dict[str, Any]] = {
    "smoke": {
        "name": "smoke", "steps": 2, "controllers": ["paper", "zmp-remedy"],
        "description": "12 short runs for tests and CI: 3 forces x 2 onsets x 2 controllers",
        "grid": {"push_fx_N": [0.0, 50.0, 100.0], "push_phase": [0.2, 0.6]},
    },
    "push-map": {
        "name": "push-map", "steps": 3, "controllers": ["paper", "paper-cf", "implicit-cf", "pd"],
        "description": "hip push 0-200 N both ways (+-x) x onset over step 2's phase",
        "grid": {"push_fx_N": sorted({*_FORCES, *(-f for f in _FORCES)}),
                 "push_phase": [0.05, 0.2, 0.35, 0.5, 0.65, 0.8, 0.95]},
    },
    "initial-error": {
        "name": "initial-error", "steps": 3,
        "controllers": ["paper", "paper-cf", "implicit", "implicit-cf", "featured", "pd"],
        "description": "initial error max_i |e1_i(0)| 0-0.15 rad (e2(0) = 0), without and "
                       "with the paper's 50 N push",
        "grid": {"initial_error_rad": [0.0, 0.025, 0.05, 0.1, 0.15], "push": [False, True]},
    },
    "model-uncertainty": {
        "name": "model-uncertainty", "steps": 4, "controllers": _ALL,
        "description": "link masses and inertias of the simulated robot x0.7-1.3 (the "
                       "controller keeps the nominal model), with the paper's 50 N push",
        "grid": {"mass_scale": [0.7, 0.85, 1.0, 1.15, 1.3], "inertia_scale": [0.7, 1.0, 1.3]},
    },
    "transfer": {
        "name": "transfer", "steps": 8, "controllers": ["featured-h"],
        "description": "the paper's scenario (8 steps, 50 N push) in both engines: time step x "
                       "MuJoCo contact time constant x initial error (the own engine ignores the "
                       "time constant: its cells repeat)",
        "grid": {"engine": ["twistwalk", "mujoco"], "dt_s": [2e-4, 5e-4, 1e-3, 2e-3],
                 "mj_timeconst_s": [0.005, 0.01, 0.02, 0.04],
                 "initial_error_rad": [0.0, 0.02, 0.05]},
        "base": {"push_start_s": 1.08},
    },
    "parasitic": {
        "name": "parasitic", "steps": 8, "controllers": ["featured-h"],
        "description": "the paper's scenario at h = 1e-3 s in both engines with a measurement "
                       "delay, an actuator lag and rate noise, one at a time and together",
        "grid": {"engine": ["twistwalk", "mujoco"],
                 "delay_s": [0.0, 1e-3, 2e-3, 4e-3], "actuator_lag_s": [0.0, 2e-3, 5e-3, 1e-2],
                 "rate_noise_rad_s": [0.0, 0.02]},
        "base": {"dt_s": 1e-3, "push_start_s": 1.08},
    },
    "push-map-mujoco": {
        "name": "push-map-mujoco", "steps": 3, "controllers": ["featured-h"],
        "description": "mid-step hip pushes of 0.07 s, 0-200 N both ways, in both engines "
                       "(h = 1e-3 s): the recovery boundary per engine",
        "grid": {"engine": ["twistwalk", "mujoco"],
                 "push_fx_N": sorted({*_FORCES, *(-f for f in _FORCES)}),
                 "push_phase": [0.5]},
        "base": {"dt_s": 1e-3},
    },
    "friction": {
        "name": "friction", "steps": 4, "controllers": _ALL,
        "description": "ground friction 0.2-1.0, with and without the paper's 50 N push",
        "grid": {"friction_coefficient": [0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 1.0],
                 "push": [False, True]},
    },
}  # fmt: skip


def preset(name: str, robot: str = DEFAULT_ROBOT) -> CampaignSpec:
    """Return the built-in spec ``name`` of ``robot`` (:data:`PRESETS` for biped7).

    Raises
    ------
    NotAvailableError
        ``name`` is a campaign kind of biped7 that does not apply to ``robot`` (one line
        naming the kind, the robot and why).
    SpecError
        ``name`` is no preset at all.
    """
    presets = PRESETS if robot == DEFAULT_ROBOT else backend(robot).PRESETS
    if name not in presets:
        known = ", ".join(sorted(presets))
        if robot != DEFAULT_ROBOT and name in PRESETS:
            why = backend(robot).NOT_APPLICABLE.get(name, "not ported to this robot yet")
            raise NotAvailableError(
                f"campaign kind {name!r} does not apply to robot {robot!r}: {why} (its kinds: "
                f"{known})"
            )
        of = "" if robot == DEFAULT_ROBOT else f" for {robot}"
        raise SpecError(f"SPEC {name!r} is neither a TOML file nor a preset (presets{of}: {known})")
    return CampaignSpec.from_dict(presets[name], f"preset {name!r}")


def load_spec(spec: str | Path, robot: str = DEFAULT_ROBOT) -> CampaignSpec:
    """Return the spec of a TOML file path or a preset name, for ``robot``.

    A TOML file names its robot with ``robot = "NAME"`` (default biped7); it must be
    ``robot`` (the command's ``--robot``), or be absent: then it is ``robot``.
    """
    path = Path(spec)
    if str(spec).endswith(".toml") or path.is_file():
        try:
            data = tomllib.loads(path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise SpecError(f"SPEC file {str(path)!r} does not exist") from None
        except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
            raise SpecError(f"SPEC file {str(path)!r} is not readable TOML: {exc}") from None
        named = data.setdefault("robot", robot)
        if named != robot:
            raise SpecError(
                f"SPEC file {str(path)!r} is a campaign of robot {named!r}, not of --robot "
                f"{robot}: give --robot {named}"
            )
        return CampaignSpec.from_dict(data, str(path))
    return preset(str(spec), robot)
