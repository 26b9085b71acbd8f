"""twistwalk.sim stage: time-stepping physics, knowing nothing of the controller but a callback.

* :mod:`twistwalk.sim.contact` -- the frictional contact solver (projected
  Gauss-Seidel for the simulator, mode enumeration as a reference).
* :mod:`twistwalk.sim.stepper` -- the Moreau-Jean time-stepping :class:`Simulator` (its loop).
* :mod:`twistwalk.sim.contact_state` -- :class:`ContactState`, what the controller sees.
* :mod:`twistwalk.sim.forces` -- :class:`ExternalForce`, a force over a time window.
* :mod:`twistwalk.sim.options` -- :class:`SimOptions`, the simulator's validated settings.
* :mod:`twistwalk.sim.simmodel` -- building the compiled constants and state of a run.
* ``twistwalk.sim._kernels`` (private) -- the compiled kernels: kinematics, linear algebra,
  contact modes, PGS and the step stages.
* :mod:`twistwalk.sim.events` -- fall detection (:class:`FallDetector`).
* :mod:`twistwalk.sim.result` -- :class:`SimResult`, saved to one npz file.
"""

from twistwalk.sim.contact import (
    MODE_NAMES,
    ContactSolution,
    classify_modes,
    contact_residuals,
    solve_contact,
)
from twistwalk.sim.events import FALL_REASONS, FallDetector
from twistwalk.sim.options import DEFAULT_DT_S, DEFAULT_FRICTION, SimOptions
from twistwalk.sim.result import CONTACT_MODE_NAMES, ContactMode, ContactReport, SimResult
from twistwalk.sim.stepper import ContactState, ExternalForce, Simulator

__all__ = [
    "CONTACT_MODE_NAMES",
    "DEFAULT_DT_S",
    "DEFAULT_FRICTION",
    "FALL_REASONS",
    "MODE_NAMES",
    "ContactMode",
    "ContactReport",
    "ContactSolution",
    "ContactState",
    "ExternalForce",
    "FallDetector",
    "SimOptions",
    "SimResult",
    "Simulator",
    "classify_modes",
    "contact_residuals",
    "solve_contact",
]
