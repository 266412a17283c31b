"""The filter schedule of the launch-vehicle study (issue 19): summary rows and the report section of
a :class:`~workbench.launch_vehicle.flight_schedule.FilterSchedule` (one rate filter per flight-time
segment, switched at the study's ``[flight] switch_times_s``)."""

from __future__ import annotations

from workbench.launch_vehicle.flight_design import FlightDesign
from workbench.launch_vehicle.flight_dispersed import time_conflicts
from workbench.launch_vehicle.flight_schedule import FilterSchedule
from workbench.report import Paragraph, Section, SummaryRow, Table
from workbench.studies.launch_vehicle_flight import flown_design

__all__ = ["schedule_rows", "schedule_note", "schedule_section"]


def schedule_rows(schedule: FilterSchedule) -> list[SummaryRow]:
    """With the schedule adopted: per segment, the least margin slack of its filter over its analysed
    times and switch times (PASS: every margin met, the closed loop stable, at every one), and the
    rows of each segment's own design after float32 rounding of its sections; none otherwise (the
    whole-flight filter's rows stand)."""
    if not schedule.adopted:
        return []
    rows = []
    for k, seg in enumerate(schedule.segments):
        ver = seg.verification.times
        ok = sum(v.passed for v in ver)
        failing = [v.time_label for v in ver if not v.passed]
        rows.append(SummaryRow(f"filter schedule, segment {k} ({seg.span}): flight times passing", float(ok),
                               "times", float(len(ver)), float(ok - len(ver)), ">=",
                               ("failing: " + ", ".join(failing)) if failing else "every margin, closed loop stable",
                               bool(seg.verification.passed),
                               f"the {seg.source}, order {seg.filter.order}, at the segment's analysed times and its "
                               "switch times", digits=0))
        if seg.source == "segment design" and seg.short_own is not None:
            n_own, n_whole = len(seg.short_own), len(seg.short_whole)
            rows.append(SummaryRow(f"filter schedule, segment {k}: criteria missing the rule", float(n_own),
                                   "criteria", float(n_whole), float(n_whole - n_own), "<=",
                                   ", ".join(f"{c} at {t}" for t, c in seg.short_own) or "none", None,
                                   "at the segment's dispersed flight times; the bound is the whole-flight filter's "
                                   "count there (" + (", ".join(f"{c} at {t}" for t, c in seg.short_whole) or "none")
                                   + ")", digits=0))
        if seg.source == "segment design" and seg.design is not None:
            f32 = flown_design(seg.design).float32_report
            w = min(f32.rows, key=lambda r: r.slack)
            rows.append(SummaryRow(f"filter schedule, segment {k}: every row after float32 rounding: least slack",
                                   float(w.slack), w.unit, 0.0, float(w.slack), ">=", f"{w.label} {w.bound_kind}",
                                   bool(f32.passed), "the segment filter's sections rounded to float32, gains kept"))
    return rows


def schedule_note(schedule: FilterSchedule | None, labels) -> str:
    """One sentence for the dispersion paragraphs: which filter each dispersed time flies; empty
    when no segment flies its own filter.  ``labels``: time label -> flight time, s."""
    if schedule is None or not schedule.adopted:
        return ""
    parts = [f"{t} ({ts:g} s): segment {schedule.index_at(ts)}, the "
             f"{schedule.segments[schedule.index_at(ts)].source}" for t, ts in labels.items()]
    return ("The dispersed results are those of the scheduled filter set (section 'Filter schedule'): "
            + "; ".join(parts) + ".")


def _short(d: dict | None) -> str:
    if d is None:
        return "not designed"
    if not d:
        return "none"
    return "; ".join(f"{c} at {t} ({v:.1f} points)" for (t, c), v in d.items())


def schedule_section(schedule: FilterSchedule, whole: FlightDesign) -> Section:
    """The report section: why a schedule, the segments and what each flies, and the flown set on
    the vehicle at every analysed and switch time."""
    sw = ", ".join(f"{x:g} s" for x in schedule.switch_times_s)
    conflicts = time_conflicts({t: v[0] for t, v in whole.dispersed.items()}) if whole.dispersed else []
    if not whole.dispersed:
        why = "No dispersed scan ran (no dispersed flight times or the scan is off): only the nominal verdict decides. "
    elif conflicts:
        why = ("The dispersed scan finds flight times that need changes of the response no one filter gives at one "
               "frequency: " + "; ".join(f"{a.criterion} at {a.time_label} and {b.criterion} at {b.time_label} near "
                                         f"{a.frequency_hz[1]:.3g} Hz" for a, b in conflicts) + ". ")
    else:
        why = ("The dispersed scan finds no two flight times with conflicting needs at one frequency; the schedule is "
               "tried because the study states switch times. ")
    lead = (f"A scheduled set of rate filters, switched at {sw} (`[flight] switch_times_s`). {why}"
            "In every segment where the whole-flight filter misses the acceptance rule, that segment's own filter is "
            "designed with the same design-verify-cut loop on the segment's analysed times and its switch times, and "
            "adopted only if its rows and nominal margins pass there and it is better on the segment's dispersed "
            "vehicles (fewer unstable cases first, then fewer criteria missing the rule, then, with as many, fewer "
            "points short in all), judged on the true filtered loop of every case; where the whole-flight filter "
            "itself fails a nominal margin in a segment, a segment design that passes is adopted. Every filter is "
            "verified at the switch times that bound its segment, so at "
            "each switch both the filter switched from and the one switched to meet every margin; the switching "
            "transient itself (the new filter's state at the switch) is not analysed here: a flight implementation "
            "initializes it from the old filter's output or cross-fades. "
            + ("Result: " + "; ".join(f"segment {k} ({seg.span}) flies the {seg.source}" for k, seg in
                                      enumerate(schedule.segments)) + "."
               if schedule.adopted else "Result: no segment design was adopted (the decisions below); the "
                                        "whole-flight filter is flown throughout."))
    seg_rows = [(k, seg.span, seg.source, seg.filter.order,
                 f"{sum(v.passed for v in seg.verification.times)}/{len(seg.verification.times)}",
                 _short(seg.short_whole), _short(seg.short_own), seg.decision)
                for k, seg in enumerate(schedule.segments)]
    per_time = []
    for k, seg in enumerate(schedule.segments):
        for v in seg.verification.times:
            per_time.append((v.time_label, v.flight_time_s, k, seg.source, "PASS" if v.passed else "FAIL",
                             "stable" if v.closed_loop_stable else "UNSTABLE", v.worst_name, v.worst_slack))
    body = [Paragraph(lead),
            Table(("segment", "span", "filter flown", "order", "nominal times passing",
                   "missing the rule, whole-flight filter", "missing the rule, segment design", "decision"),
                  seg_rows, "The segments of the flight, the filter each flies, and the criteria missing the "
                  "acceptance rule at its dispersed flight times (percentage points short).", "schedule-segments"),
            Table(("flight time", "t, s", "segment", "filter", "result", "closed loop", "least-slack row", "slack"),
                  per_time, "The scheduled set on the vehicle at every analysed flight time and at the switch times "
                  "(each switch time under both filters it joins).", "schedule-verification",
                  (None, ".2f", None, None, None, None, None, "+.2f"))]
    return Section("Filter schedule", body, label="filter-schedule")
