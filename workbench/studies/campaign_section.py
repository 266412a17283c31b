"""The whole-flight campaign section of a study report (issue 20), usable by any study.

:func:`campaign_section` turns a campaign summary (the ``to_dict()`` of a
:class:`~workbench.launch_vehicle.campaign.CampaignResult`, or a ``summary.json`` read back)
into summary rows (per margin the worst value over the flight against its criterion) and one
:class:`~workbench.report.document.Section`: what was run, the acceptance rule and whether the
campaign meets it, the worst cases with the parameters they drew, the unstable and passing
fractions against flight time, and each margin against flight time (nominal, 1-99 % band,
minimum, criterion).  The ``campaign`` study kind (:mod:`workbench.studies.campaign`) is this
section alone; a launch-vehicle study adds it when its file has a ``[campaign]`` table.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from workbench.core.errors import ValidationError
from workbench.figures.campaign import margin_figure, unstable_fraction_figure
from workbench.report.document import Figure, Paragraph, Section, SummaryRow, Table

__all__ = ["AcceptanceRule", "campaign_section", "acceptance"]


@dataclass(frozen=True)
class AcceptanceRule:
    """When a dispersed campaign is accepted: at every flight time at least
    ``fraction_meeting`` of the cases meet each criterion, and at most
    ``unstable_fraction`` of them have an unstable closed loop (default: 99 % meet, none
    unstable; the nominal vehicle is judged by the summary rows, not by this rule)."""

    fraction_meeting: float = 0.99
    unstable_fraction: float = 0.0

    def __post_init__(self):
        for name in ("fraction_meeting", "unstable_fraction"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0.0 <= v <= 1.0:
                raise ValidationError(f"acceptance rule: {name} must be a number from 0 to 1, got {v!r}")

    def text(self) -> str:
        meet = f"{100 * self.fraction_meeting:g} %"
        unstable = "none" if self.unstable_fraction == 0 else f"at most {100 * self.unstable_fraction:g} %"
        return f"at every flight time at least {meet} of the cases meet each criterion and {unstable} is unstable"


def acceptance(summary: dict, rule: AcceptanceRule | None = None) -> tuple[bool, list[str]]:
    """Whether the campaign ``summary`` meets ``rule``, and one sentence per criterion that does
    not (where, how short, from the data)."""
    rule = rule or AcceptanceRule()
    t = summary["flight_time_s"]
    misses = []
    for column, m in summary["margins"].items():
        frac = np.asarray(m["fraction_passed"], float)
        k = int(np.argmin(frac))
        if frac[k] < rule.fraction_meeting:
            misses.append(f"{column}: {100 * frac[k]:.1f} % of the cases meet it at {t[k]:g} s "
                          f"({100 * rule.fraction_meeting:g} % required); the worst case is {m['worst']['case']} at "
                          f"{m['worst']['flight_time_s']:g} s ({_fmt(m['worst']['value'])} against "
                          f"{m['required']:g})")
    unstable = np.asarray(summary["closed_loop"]["unstable_fraction"], float)
    k = int(np.argmax(unstable))
    if unstable[k] > rule.unstable_fraction:
        misses.append(f"closed loop: {100 * unstable[k]:.1f} % of the cases are unstable at {t[k]:g} s "
                      f"({100 * rule.unstable_fraction:g} % allowed)")
    return not misses, misses


def _fewest(fraction_passed, times) -> str:
    """Where the fewest cases pass (it need not be where the worst value is)."""
    k = int(np.argmin(fraction_passed))
    return f"{100 * fraction_passed[k]:.1f} % of the cases pass at {times[k]:g} s, the fewest over the flight"


def _fmt(x) -> str:
    return "none" if x is None else f"{x:.4g}"


def campaign_section(summary: dict, *, label: str = "campaign", title: str = "Whole-flight campaign",
                     data: str | None = None, rule: AcceptanceRule | None = None,
                     prefix: str = "") -> tuple[list[SummaryRow], Section]:
    """Summary rows and the report section of a campaign ``summary`` (see the module).

    Parameters
    ----------
    summary : dict
        The campaign summary (``CampaignResult.to_dict()`` or ``summary.json``).
    label : str
        The section's label; its figures and tables are labelled ``label-...``.
    title : str
        The section's title.
    data : str, optional
        Where the campaign's own files are (said in the text).
    rule : AcceptanceRule, optional
        The acceptance rule stated and judged (default :class:`AcceptanceRule`).
    prefix : str
        Put before every summary row's name (a study with several campaigns).

    Returns
    -------
    rows : list of SummaryRow
        Per margin the worst value over every flight time and case against its criterion, named
        ``PREFIXworst COLUMN`` with the column's underscores as spaces (so that the name wraps).
    section : Section
    """
    rule = rule or AcceptanceRule()
    t = summary["flight_time_s"]
    rows, figures, worst = [], [], []
    for column, m in summary["margins"].items():
        w = m["worst"]
        value = np.nan if w["value"] is None else float(w["value"])
        unit = m["unit"] if len(m["unit"]) < 6 else "dB/deg"
        rows.append(SummaryRow(f"{prefix}worst {column.replace('_', ' ')}", value, unit, float(m["required"]),
                               value - float(m["required"]), ">=", f"t = {w['flight_time_s']:g} s, case {w['case']}",
                               detail=_fewest(m["fraction_passed"], t)))
        pert = ", ".join(f"{k} {_pert(v)}" for k, v in (w.get("perturbation") or {}).items())
        worst.append((column, w["value"], float(m["required"]), w["flight_time_s"], w["case"],
                      100 * min(m["fraction_passed"]), pert))
        slug = column.replace("_", "-").lower()
        figures.append(Figure(margin_figure(summary, column), f"{column} against flight time: nominal, 1-99 % of "
                              f"the {summary['cases']} cases, minimum, criterion", f"{label}-margin-{slug}"))
    ok, misses = acceptance(summary, rule)
    cl = summary["closed_loop"]
    where = f"; files in {data}" if data else ""
    intro = Paragraph(f"{summary['analyses']} analyses: {len(t)} flight times from {t[0]:g} to {t[-1]:g} s x "
                      f"{summary['cases']} cases ({summary['case_rule']}){where}. Acceptance rule: {rule.text()}.")
    verdict = Paragraph("The campaign meets its acceptance rule." if ok else
                        "The campaign does not meet its acceptance rule: " + "; ".join(misses) + ".")
    worst_table = Table(("margin", "worst", "required", "at t, s", "case", "fewest passing, %", "perturbation"),
                        worst, caption="the worst case of every margin over the flight, and what it drew",
                        label=f"{label}-worst", formats=(None, ".4g", ".4g", ".4g", None, ".1f", None))
    per_time = Table(("flight time, s", "unstable, %", "every row passes, %"),
                     [(ti, 100 * u, 100 * p) for ti, u, p in zip(t, cl["unstable_fraction"], cl["passed_fraction"],
                                                                 strict=True)],
                     caption="closed-loop verdicts per flight time", label=f"{label}-verdicts",
                     formats=(".4g", ".1f", ".1f"))
    body = [intro, verdict, worst_table,
            Figure(unstable_fraction_figure(summary), "unstable and passing fractions against flight time",
                   f"{label}-unstable-fraction"), per_time, *figures]
    return rows, Section(title, body, label=label)


def _pert(v) -> str:
    if isinstance(v, list):
        return "[" + ", ".join(f"{x:.3g}" for x in v) + "]"
    return f"{v:.3g}" if isinstance(v, float) else str(v)
