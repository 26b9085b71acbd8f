"""Robustness campaigns: many walking scenarios on Dask, stored, resumable, reported.

``twistwalk campaign SPEC --out DIR`` (see :mod:`twistwalk.campaign.spec` for
specs and presets, :mod:`~twistwalk.campaign.controllers` for the compared
controllers, :mod:`~twistwalk.campaign.store` for the SQLite store,
:mod:`~twistwalk.campaign.dask_exec` for the execution and
:mod:`~twistwalk.campaign.report` for the maps and the markdown report).
Importing this package does not import dask; running a campaign does.
A robot other than biped7 runs through the same machinery with its own run
function (:mod:`~twistwalk.campaign.robots`; RABBIT: :mod:`twistwalk.hzd.campaign`).
"""

from twistwalk.campaign.controllers import CONTROLLERS, Controller, register_controller
from twistwalk.campaign.dask_exec import CampaignSummary, connect, run_campaign
from twistwalk.campaign.errors import (
    CampaignError,
    CampaignInterrupted,
    MissingDependencyError,
    NotAvailableError,
    SpecError,
    SpecMismatchError,
)
from twistwalk.campaign.runner import run_task
from twistwalk.campaign.spec import PRESETS, CampaignSpec, RunSpec, load_spec, preset
from twistwalk.campaign.store import ResultStore

__all__ = [
    "CONTROLLERS",
    "PRESETS",
    "CampaignError",
    "CampaignInterrupted",
    "CampaignSpec",
    "CampaignSummary",
    "Controller",
    "MissingDependencyError",
    "NotAvailableError",
    "ResultStore",
    "RunSpec",
    "SpecError",
    "SpecMismatchError",
    "connect",
    "load_spec",
    "preset",
    "register_controller",
    "run_campaign",
    "run_task",
]
