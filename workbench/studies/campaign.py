"""The ``campaign`` study kind: a whole-flight dispersion campaign (issue 20) as a report.

A study file with ``[study] kind = "campaign"`` names a trajectory vehicle file and the
campaign's choices (``[campaign]``: ``times``, ``cases``, optional ``chunk_cases``,
``workers`` or ``scheduler``, and ``data``, the folder of the campaign's own files,
default ``reports/<name>_campaign``, resumed when it exists).
:func:`run_campaign_study` runs :func:`workbench.launch_vehicle.campaign.run_campaign` and
builds the report from :func:`workbench.studies.campaign_section.campaign_section`: per margin
the worst value over the flight against its criterion (summary), the acceptance rule and its
verdict, the worst cases, the per-time table, each margin against flight time and the
unstable fraction.
"""

from __future__ import annotations

from pathlib import Path

from workbench.launch_vehicle.campaign import parse_times, run_campaign
from workbench.report import QUIET, InputFile, Report
from workbench.studies.campaign_section import campaign_section
from workbench.studies.common import StudyOutcome

__all__ = ["run_campaign_study"]


def run_campaign_study(study, progress=None) -> StudyOutcome:
    """Run the campaign of ``study`` (kind ``"campaign"``) and build its report (not written)."""
    progress = progress or QUIET
    s = study.settings
    with progress.bar(f"campaign {study.name}", None) as bar:
        res = run_campaign(s.vehicle, parse_times(s.times), s.cases, s.data, seed=study.seed,
                           chunk_cases=s.chunk_cases, workers=s.workers, scheduler=s.scheduler,
                           progress=lambda e: bar.advance(e["chunks_done"] - bar.done))
    rows, section = campaign_section(res.to_dict(), label="campaign", title="Campaign", data=str(s.data))
    report = Report(study.title, study.name, rows, [section],
                    [InputFile.from_path(s.vehicle, "trajectory vehicle", Path(s.vehicle).name)],
                    seed=study.seed, abstract=study.description)
    return StudyOutcome(report, {"campaign": res})
