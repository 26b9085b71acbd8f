"""The controllers a campaign compares: a registry name -> ScenarioOptions overrides.

Each entry is a function of the *nominal* tuning (the paper's gains for the
spec's design push, see :func:`twistwalk.campaign.runner.nominal_tuning`)
returning the :class:`~twistwalk.pipeline.ScenarioOptions` fields that make
the controller. New laws are added with :func:`register_controller`.

The PD baseline
---------------
Inside its layer the boundary-layer law (10) is
``u = -mu1 e2/(|e2| + eps) - mu2 e1/(|e1| + eps)``; its linear part at the
origin is the PD ``u = -kp e1 - kd e2`` with ``kp = mu2/eps`` and
``kd = mu1/eps``. The baseline is that PD, with the same pre-feedback (9) and
the same torque limits: it runs the same law with the layer ``E =
``:data:`PD_LAYER` and the gains scaled by ``E/eps``, so that ``kp`` and
``kd`` (hence the natural frequency ``sqrt(kp)`` and damping ratio
``kd/(2 sqrt(kp))`` of each joint's error dynamics) equal those of the paper's
law, and the layer holds every error with ``(e1^2 + e2^2)/2 <= E``. There
``x/(|x| + E)`` differs from ``x/E`` by a relative ``|x|/(|x| + E)``: below
1 % for errors under 10 rad (rad/s). With the default tuning (mu1 = 12.08,
mu2 = 24.39, eps = 0.1) this is kp = 243.9 s^-2, kd = 120.8 s^-1 (natural
frequency 15.6 rad/s, damping ratio 3.87).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from twistwalk.campaign.errors import SpecError
from twistwalk.featured import FEATURED

__all__ = [
    "CONTROLLERS",
    "LAW_ENTRIES",
    "PD_LAYER",
    "PAPER_LAYER",
    "Controller",
    "controller",
    "pd_gains",
    "register_controller",
]

#: The paper's boundary layer eps_i (every joint).
PAPER_LAYER = 0.1
#: Layer of the PD baseline: large enough for the law to be linear on every error met.
PD_LAYER = 1000.0

Overrides = Callable[[Mapping[str, float]], dict[str, Any]]


@dataclass(frozen=True)
class Controller:
    """A controller of the registry.

    Attributes
    ----------
    name : str
        Registry name (used in specs and result rows).
    description : str
        One line for the report.
    overrides : callable
        ``f(nominal) -> dict`` of ScenarioOptions fields; ``nominal`` holds
        ``mu1``, ``mu2``, ``N`` and ``boundary_layer`` of the nominal tuning.
    """

    name: str
    description: str
    overrides: Overrides

    def __post_init__(self) -> None:
        if not self.name or not self.name.replace("-", "").replace("_", "").isalnum():
            raise SpecError(f"controller name {self.name!r} must be letters, digits, '-' or '_'")
        if not callable(self.overrides):
            raise SpecError(f"controller {self.name!r}: overrides must be callable")


def pd_gains(mu1: float, mu2: float, eps: float = PAPER_LAYER) -> dict[str, float]:
    """Return ``kp``, ``kd`` of the linear part of (10) and the PD baseline's settings."""
    kp, kd = mu2 / eps, mu1 / eps
    return {
        "kp": kp,
        "kd": kd,
        "natural_frequency_rad_s": kp**0.5,
        "damping_ratio": kd / (2.0 * kp**0.5),
        "mu1": kd * PD_LAYER,
        "mu2": kp * PD_LAYER,
        "boundary_layer": PD_LAYER,
    }


def _law(law: str, layer: float, feasible: bool) -> Overrides:
    """Return the overrides of a twisting law (``layer``: eps of (10), else unused)."""

    def overrides(nominal: Mapping[str, float]) -> dict[str, Any]:
        return {"law": law, "boundary_layer": layer, "contact_feasible": feasible}

    return overrides


def _remedy(nominal: Mapping[str, float]) -> dict[str, Any]:
    return {"law": "boundary-layer", "boundary_layer": PAPER_LAYER, "contact_feasible": True,
            "zmp_margin_m": 0.01}  # fmt: skip


def _featured(nominal: Mapping[str, float]) -> dict[str, Any]:
    return dict(FEATURED)


def _featured_at_h(nominal: Mapping[str, float]) -> dict[str, Any]:
    return {k: v for k, v in FEATURED.items() if k != "dt_s"}


def _pd(nominal: Mapping[str, float]) -> dict[str, Any]:
    g = pd_gains(nominal["mu1"], nominal["mu2"], nominal["boundary_layer"])
    return {
        "boundary_layer": g["boundary_layer"],
        "gains": (g["mu1"], g["mu2"]),
        "certified": False,
        "law": "boundary-layer",
        "contact_feasible": False,
    }


CONTROLLERS: dict[str, Controller] = {}


def register_controller(name: str, description: str, overrides: Overrides) -> Controller:
    """Add (or replace) a controller of the registry and return it."""
    entry = Controller(name, description, overrides)
    CONTROLLERS[name] = entry
    return entry


def controller(name: str) -> Controller:
    """Return the registered controller ``name`` or raise :class:`SpecError`."""
    try:
        return CONTROLLERS[name]
    except KeyError:
        known = ", ".join(sorted(CONTROLLERS))
        raise SpecError(f"controller {name!r} is not registered (known: {known})") from None


#: The twisting laws of the registry: name -> (law, eps, projection, description).
#: ``-cf``: with the contact-feasible projection (ZMP margin ``zmp_margin_m``,
#: 0.01 m by default). For the sign and implicit laws eps is unused (set to the
#: paper's so that they share its tuning and cannot be an axis).
LAW_ENTRIES: dict[str, tuple[str, float, bool, str]] = {
    "paper": ("boundary-layer", PAPER_LAYER, False,
              "the paper's boundary-layer twisting (9)+(10), eps = 0.1, no projection"),
    "paper-cf": ("boundary-layer", PAPER_LAYER, True,
                 "the paper's law (eps = 0.1) with the contact-feasible projection"),
    "bl-1e-2": ("boundary-layer", 0.01, False, "boundary-layer twisting, eps = 0.01"),
    "bl-1e-2-cf": ("boundary-layer", 0.01, True,
                   "boundary-layer twisting, eps = 0.01, contact-feasible projection"),
    "bl-1e-3": ("boundary-layer", 0.001, False, "boundary-layer twisting, eps = 0.001"),
    "bl-1e-3-cf": ("boundary-layer", 0.001, True,
                   "boundary-layer twisting, eps = 0.001, contact-feasible projection"),
    "sign": ("sign", PAPER_LAYER, False, "explicit twisting (2) with sign(), no layer"),
    "sign-cf": ("sign", PAPER_LAYER, True,
                "explicit twisting (2) with the contact-feasible projection"),
    "implicit": ("implicit", PAPER_LAYER, False,
                 "implicit (backward-Euler) twisting, h = dt, no projection"),
    "implicit-cf": ("implicit", PAPER_LAYER, True,
                    "implicit twisting with the contact-feasible projection "
                    "(the rules' gains, the spec's h)"),
}  # fmt: skip

for _name, (_l, _eps, _cf, _desc) in LAW_ENTRIES.items():
    register_controller(_name, _desc, _law(_l, _eps, _cf))
register_controller(
    "zmp-remedy",
    "the paper's law with the contact-feasible projection at ZMP margin 0.01 m (as paper-cf, "
    "with the margin fixed; it replaces the ZMP-aware stance-ankle bound, issue 12)",
    _remedy,
)
register_controller(
    "featured",
    "the featured controller, the default of `twistwalk simulate` (twistwalk/featured.py: "
    "implicit twisting, projection, stance-ankle gains adapted to the authority, its h)",
    _featured,
)
register_controller(
    "featured-h",
    "the featured controller at the spec's time step (every FEATURED field but dt_s, which the "
    "spec sets: an axis or [base])",
    _featured_at_h,
)
register_controller(
    "pd",
    "computed-torque PD, same pre-feedback, kp = mu2/eps, kd = mu1/eps of the paper's law",
    _pd,
)
