"""Robustness campaigns: parameter grids and seeded Monte Carlo co-simulations on Dask.

Library API::

    from cosim.sweep import load_campaign, run_campaign, DaskExecutor, dask_client
    campaign = load_campaign("cosim/campaigns/mass_grid.toml", ["campaign.samples=4"])
    with dask_client(workers=2) as client:
        result = run_campaign(campaign, runner, executor=DaskExecutor(client))

``neurofmu sweep CAMPAIGN.toml`` (and ``python -m cosim.sweep``) is :func:`main`; see
``docs/sweeps.md``.
"""

from cosim.sweep.campaign import (
    Campaign,
    CampaignError,
    GridAxis,
    RandomAxis,
    apply_overrides,
    load_campaign,
    parse_campaign,
    parse_override,
)
from cosim.sweep.cli import main
from cosim.sweep.engine import CampaignResult, make_row, run_campaign
from cosim.sweep.execution import (
    DaskExecutor,
    Runner,
    RunOutcome,
    SerialExecutor,
    dask_client,
    execute_run,
)
from cosim.sweep.results import ResultStore, read_table
from cosim.sweep.runs import RunSpec, expand_runs, run_key
from cosim.sweep.summary import GroupSummary, summarize

__all__ = [
    "Campaign",
    "CampaignError",
    "CampaignResult",
    "DaskExecutor",
    "GridAxis",
    "GroupSummary",
    "RandomAxis",
    "ResultStore",
    "RunOutcome",
    "RunSpec",
    "Runner",
    "SerialExecutor",
    "apply_overrides",
    "dask_client",
    "execute_run",
    "expand_runs",
    "load_campaign",
    "main",
    "make_row",
    "parse_campaign",
    "parse_override",
    "read_table",
    "run_campaign",
    "run_key",
    "summarize",
]
