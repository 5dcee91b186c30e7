"""Campaigns: the paper's study (and users' own) in the in-process simulator.

- ``load_scenario(path) -> Scenario``: a base flight setup with tables laid over
  (config/scenarios/*.toml).
- ``load_campaign(path) -> Campaign``, ``expand(campaign) -> [TrialSpec]``: studies over
  scenarios, controllers and seeds (config/campaigns/*.toml).
- ``run_campaign(campaign, out_dir, executor=None) -> CampaignResult``: runs the trials on
  any concurrent.futures.Executor (local processes by default), resumably, and writes records,
  summary and figures (see runner.py for using a dask.distributed cluster).
- ``report.write_results(result, path)``: the results report beside the paper's numbers.
"""

from groundstation.campaign.campaigns import Campaign, Study, TrialSpec, expand, load_campaign
from groundstation.campaign.records import Aggregate, TrialRecord, VehicleMetrics, aggregate
from groundstation.campaign.runner import CampaignResult, run_campaign, run_trial
from groundstation.campaign.scenarios import Scenario, load_scenario

__all__ = [
    "Aggregate",
    "Campaign",
    "CampaignResult",
    "Scenario",
    "Study",
    "TrialRecord",
    "TrialSpec",
    "VehicleMetrics",
    "aggregate",
    "expand",
    "load_campaign",
    "load_scenario",
    "run_campaign",
    "run_trial",
]
