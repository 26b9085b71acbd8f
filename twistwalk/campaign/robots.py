"""The robots a campaign runs: biped7's own machinery, or a robot's campaign backend.

A campaign's spec, store, Dask execution, resume and report are the same for every
robot; what differs is *one run* (the engine, the controller, the row's columns) and
what a spec of that robot may name (its kinds, axes and controllers). For biped7 that
is :mod:`twistwalk.campaign.runner` and the tables of :mod:`twistwalk.campaign.spec`;
any other robot names a backend module in :data:`BACKENDS`, which provides:

* ``PRESETS`` (kind -> TOML-shaped spec) and ``NOT_APPLICABLE`` (biped7's kinds that
  do not apply to it -> why, one line);
* ``validate_spec(spec)`` (its axes, controllers and gait; raises ``SpecError``) and
  ``gait_digest(gait)`` (what the spec hash records of the gait);
* ``metric_columns()`` (the row's compared columns, in CSV order);
* ``check_runs(runs)`` (every run's settings, before any is sent), ``run_task(run)``
  (one run -> its row, never raising for the run's own failure) and
  ``warm_worker(runs)`` (a worker's state built once).

Importing this module imports no backend; :func:`backend` imports the one asked for.
"""

from __future__ import annotations

import importlib
from types import ModuleType

from twistwalk.campaign.errors import NotAvailableError
from twistwalk.robots.registry import DEFAULT_ROBOT

__all__ = ["BACKENDS", "backend"]

#: Robot name -> the module of its campaign backend (biped7: the campaign package itself).
BACKENDS: dict[str, str] = {"rabbit": "twistwalk.hzd.campaign"}


def backend(robot: str) -> ModuleType:
    """Return the campaign backend of ``robot`` (not biped7's, which is the package's own).

    Raises
    ------
    NotAvailableError
        ``robot`` has no campaign backend.
    """
    if robot == DEFAULT_ROBOT or robot not in BACKENDS:
        served = ", ".join([DEFAULT_ROBOT, *sorted(BACKENDS)])
        raise NotAvailableError(f"robot {robot!r} has no campaign backend (campaigns run for "
                                f"{served})")  # fmt: skip
    return importlib.import_module(BACKENDS[robot])
