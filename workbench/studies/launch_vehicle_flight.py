"""The whole-flight pieces of the launch-vehicle study (issue 19): one bending filter designed to
vehicle-derived rows at every analysed flight time (:func:`workbench.launch_vehicle.flight_design.design_for_flight`),
its verification on the vehicle at every time, and the dispersion acceptance rule.

:func:`run_flight` designs and verifies; :func:`flown_design` gives the flown filter as a
:class:`~workbench.bending_filter.design.FilterDesignResult` for the study's design sections;
:func:`verification_rows`, :func:`reach_rows` and :func:`acceptance_rows` are summary rows;
:func:`dispersed_check` the check over the study's dispersed cases (what one filter can reach,
:mod:`workbench.launch_vehicle.flight_dispersed`); :func:`flight_section` the report section (rows,
rounds, per-time margins, dispersion acceptance, what one filter can reach, and their paragraphs).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from workbench.bending_filter.design import FilterDesignResult
from workbench.core.filters import Filter
from workbench.core.realization import round_sections
from workbench.core.requirements import evaluate
from workbench.launch_vehicle.dispersions import acceptance
from workbench.launch_vehicle.flight_design import FlightDesign, design_for_flight
from workbench.launch_vehicle.flight_requirements import analysis_times
from workbench.launch_vehicle.rate_path import rate_path_loop
from workbench.report import Paragraph, Section, SummaryRow, Table
from workbench.studies.campaign_section import AcceptanceRule, campaign_section

__all__ = ["run_flight", "dispersed_check", "flown_design", "verification_rows", "reach_rows", "acceptance",
           "acceptance_rows", "attitude_path_text", "reach_text", "dispersed_row_criteria", "flight_section",
           "flight_campaign"]


def run_flight(study, s, vehicle, table1, progress):
    """Design the whole-flight filter of study ``study`` (settings ``s``, ``s.flight``) for
    ``vehicle`` on top of ``table1`` and verify it at every analysed time; with the reach scan on
    (``reach_gain_db``, ``reach_phase_deg`` > 0, the flown filter dispersed), check it over the
    study's dispersed cases after every round (:func:`dispersed_check`), cutting rows for the
    criteria of ``dispersed_rows``.  With ``switch_times_s`` (and the dispersed cases), the scheduled
    set too (:func:`~workbench.launch_vehicle.flight_schedule.design_schedule`).  Returns
    ``(FlightDesign, FilterSchedule or None)``."""
    from workbench.launch_vehicle.flight_schedule import design_schedule

    f = s.flight
    times = analysis_times(vehicle, f.times)
    check = dispersed_check(study, s, vehicle, table1) if s.dispersed_check_on else None
    options = dict(base=table1, drop_base_phase=f.drop_phase_rows, orders=f.orders, starts=f.starts, seed=study.seed,
                   max_rounds=f.max_rounds, need_db=f.need_db, need_deg=f.need_deg, rate_gain_db=f.rate_gain_db)
    with progress.bar(f"launch vehicle: whole-flight filter ({len(times)} flight times"
                      + (f", {s.dispersion_cases} dispersed cases at {len(s.dispersion_flight_times)}" if check else "")
                      + ")", f.max_rounds) as bar:
        def say(msg):
            bar.advance()
        fd = design_for_flight(vehicle, times, **options, name=f"Whole-flight filter ({study.name})", progress=say,
                               dispersed=check if check is not None and f.dispersed_rows else None)
    if check is not None and not fd.dispersed:     # checked once, on the flown filter (or no round's rows passed)
        fd.dispersed = check(fd.filter)[0]
    schedule = None
    if f.switch_times_s:
        at = ", ".join(f"{x:g}" for x in f.switch_times_s)
        with progress.bar(f"launch vehicle: filter schedule (switch at {at} s)", len(f.switch_times_s) + 1) as bar:
            schedule = design_schedule(vehicle, times, fd, f.switch_times_s, check=check,
                                       rows_check=bool(f.dispersed_rows), progress=lambda msg: bar.advance(),
                                       **options)
    return fd, schedule


def dispersed_check(study, s, vehicle, table1):
    """The study's dispersed cases at its dispersed flight times (the same cases as its dispersion,
    seed ``study.seed``) as a :class:`~workbench.launch_vehicle.flight_dispersed.DispersedCheck`, Table 1
    (less the dropped phase rows) the base rows."""
    import types

    from workbench.launch_vehicle.autopilot import PDAutopilot
    from workbench.launch_vehicle.dispersions import DispersionSpec, sample_dispersions
    from workbench.launch_vehicle.flight_design import Row
    from workbench.launch_vehicle.flight_dispersed import DispersedCheck
    from workbench.launch_vehicle.margins import Criteria

    f = s.flight
    spec = DispersionSpec(**s.dispersion)
    drop = set(f.drop_phase_rows)
    base = types.SimpleNamespace(gain=list(table1.gain), phase=[p for k, p in enumerate(table1.phase) if k not in drop])
    times = {}
    for t in s.dispersion_flight_times:
        ft = vehicle.times[t]
        crit = Criteria.from_mapping({**(ft.criteria or {}), **(s.criteria or {})}, study.path, "criteria")
        ap = dataclasses.replace(PDAutopilot.from_flight_time(ft), rate_filter=None)
        times[t] = (ft, ap, crit, sample_dispersions(ft, spec, s.dispersion_cases, study.seed, ap))
    return DispersedCheck(times, f.acceptance_fraction, gain_db=f.reach_gain_db, phase_deg=f.reach_phase_deg,
                          base=base, damping_lo=min(spec.bending_damping_scale[0], spec.slosh_damping_scale[0]),
                          row_criteria=f.dispersed_rows, row_type=Row)


def flight_campaign(study, s, fd: FlightDesign, spec, progress,
                    schedule=None) -> tuple[list[SummaryRow], Section] | None:
    """With ``[flight] campaign_cases`` (> 0): the whole-flight dispersion campaign of the flown
    filter at every analysed time (:func:`~workbench.launch_vehicle.campaign.run_campaign` on a
    local Dask cluster, the study's seed and dispersion ``spec``), judged by the study's acceptance
    rule (:func:`~workbench.studies.campaign_section.campaign_section`); ``None`` without it.  With an
    adopted ``schedule`` (:class:`~workbench.launch_vehicle.flight_schedule.FilterSchedule`) each time
    flies its segment's filter.  The
    campaign's own files go to a temporary folder: the report keeps its summary."""
    import tempfile

    from workbench.launch_vehicle.campaign import run_campaign

    n = s.flight.campaign_cases
    if not n:
        return None
    times = [t.flight_time_s for t in fd.verification.times]
    with tempfile.TemporaryDirectory(prefix="workbench-flight-campaign-") as tmp, \
            progress.bar(f"launch vehicle: whole-flight campaign ({len(times)} times x {n} cases)", None) as bar:
        res = run_campaign(s.vehicle, times, n, f"{tmp}/campaign", seed=study.seed, spec=spec, criteria=s.criteria,
                           rate_filter=schedule if schedule is not None else fd.filter,
                           progress=lambda e: bar.advance(e["chunks_done"] - bar.done))
        summary = res.to_dict()
    title = "Whole-flight dispersion campaign" + (" (the scheduled filter set)" if schedule is not None else "")
    return campaign_section(summary, label="flight-campaign", title=title,
                            rule=AcceptanceRule(s.flight.acceptance_fraction),
                            prefix="whole-flight campaign, dispersed: ")


def flown_design(fd: FlightDesign) -> FilterDesignResult:
    """The design result of the *flown* filter: its rows (``fd.requirements``) evaluated on it,
    in double and after float32 rounding of its sections (gains kept); the search log and the
    word-length study are those of the designed (DC-normalized) filter."""
    f32 = Filter(round_sections(list(fd.filter.sections), "float32", keep_dc_gain=True))
    return dataclasses.replace(fd.design, requirements=fd.requirements, filter=fd.filter, report=fd.report,
                               float32_report=evaluate(fd.requirements, f32))


def verification_rows(fd: FlightDesign, prefix: str = "whole flight") -> list[SummaryRow]:
    """The flown filter's rows after float32 rounding of its sections (one row: the least slack),
    and one row per analysed time: the least slack of every margin there (PASS: every margin met
    and the closed loop stable)."""
    f32 = flown_design(fd).float32_report
    worst = min(f32.rows, key=lambda r: r.slack)
    rows = [SummaryRow("whole-flight filter: every row after float32 rounding: least slack", float(worst.slack),
                       worst.unit, 0.0, float(worst.slack), ">=", f"{worst.label} {worst.bound_kind}",
                       bool(f32.passed), "the flown 4th-order sections rounded to float32, gains kept")]
    for t in fd.verification.times:
        v = t.margins[t.worst_name]
        failing = [k for k, m in t.margins.items() if not m[3]]
        rows.append(SummaryRow(f"{prefix}, {t.time_label} ({t.flight_time_s:g} s): least margin slack",
                               float(t.worst_slack), v[1], 0.0, float(t.worst_slack), ">=", t.worst_name,
                               bool(t.passed), "closed loop " + ("stable" if t.closed_loop_stable else "UNSTABLE")
                               + (f"; failing: {', '.join(failing)}" if failing else "")))
    return rows + reach_rows(fd)


def _best(r) -> float:
    """The verified fraction of the rule factor when there is one, else the scan's upper bound."""
    if r.fraction_rule is not None:
        return r.fraction_rule
    return r.fraction_best if r.fraction_best_base is None else min(r.fraction_best, r.fraction_best_base)


def _status(r) -> str:
    return "reachable alone" if r.reachable else "excluded" if r.excluded else "open"


def reach_rows(fd: FlightDesign) -> list[SummaryRow]:
    """Per dispersed time and criterion that misses the rule: the most cases one constant change of
    the flown filter's response near that criterion's frequency meets (within the base rows; PASS:
    a factor meets the rule for that criterion alone, verified on every case; otherwise the value is
    the scan's upper bound)."""
    rows = []
    for t, (reach, _) in fd.dispersed.items():
        for r in reach:
            b = _best(r)
            g, p = (r.rule_gain_db, r.rule_phase_deg) if r.rule_gain_db is not None else (r.gain_db, r.phase_deg)
            rows.append(SummaryRow(f"dispersed reach, {t}: {r.criterion} met at best", 100 * b, "% of cases",
                                   100 * r.required_fraction, 100 * (b - r.required_fraction), ">=",
                                   f"{g:+.1f} dB, {p:+.0f} deg at {r.frequency_hz[1]:.3g} Hz",
                                   bool(r.reachable_in_base),
                                   f"one constant change of the whole-flight filter's response, this criterion "
                                   f"alone ({r.cases} cases; "
                                   f"{100 * r.fraction_now:.1f} % now; "
                                   + ("verified on every case)" if r.reachable else
                                      "an upper bound: excluded)" if r.excluded else
                                      "an upper bound: no factor tried verified on every case)")))
    return rows


def acceptance_rows(acc: dict, prefix: str = "dispersed") -> list[SummaryRow]:
    """Summary rows of the acceptance rule per flight time ``acc = {time: acceptance(...)}``."""
    rows = []
    for t, items in acc.items():
        for a in items:
            rows.append(SummaryRow(f"{prefix}, {t}: {a['criterion']} met", 100 * a["fraction"], "% of cases",
                                   100 * a["required_fraction"], 100 * (a["fraction"] - a["required_fraction"]),
                                   ">=", f"worst case {a['worst_case']}", bool(a["passed"]),
                                   f"{a['failed']} cases fail" + (f", worst slack {a['worst_slack']:+.2f}"
                                                                  if a["worst_slack"] is not None else "")))
    return rows


def _acceptance_text(acc: dict, fraction: float, designed_to: str = "the nominal rows", nominal: bool = True,
                     flown: str = "the whole-flight filter") -> str:
    bad = [(t, a) for t, items in acc.items() for a in items if not a["passed"]]
    rule = (f"Acceptance rule: at every dispersed flight time at least {100 * fraction:g} % of the cases meet each "
            "criterion and no case has an unstable closed loop.")
    if not bad:
        return rule + f" {flown[0].upper() + flown[1:]} meets it at every dispersed flight time."
    parts = [f"{a['criterion']} at {t}: {100 * a['fraction']:.1f} % of the cases meet it "
             f"({a['failed']} fail; worst case {a['worst_case']}"
             + (f", {a['worst_slack']:+.2f} from the criterion" if a["worst_slack"] is not None else "") + ")"
             for t, a in bad]
    return (rule + f" It is NOT met with {flown}: " + "; ".join(parts) + ". The whole-flight filter's nominal margins "
            + ("pass" if nominal else "do NOT all pass") + f" at every analysed flight time; it is designed "
            f"to {designed_to}.")


def reach_text(fd: FlightDesign) -> str:
    """The paragraph on what one rate filter can reach over the dispersed cases (computed, see
    :mod:`workbench.launch_vehicle.flight_dispersed`); empty without that analysis."""
    from workbench.launch_vehicle.flight_dispersed import time_conflicts

    items = [r for reach, _ in fd.dispersed.values() for r in reach]
    if not items:
        return ""
    r0 = items[0]
    g_lo, g_hi, p_lo, p_hi = r0.scanned
    text = (f"What one rate filter can reach over the dispersed cases. For every criterion that misses the rule "
            "(the modes the attitude path decides excepted, above), every dispersed case's loop is split as "
            "L = A + R H and the flown filter's response is multiplied by each constant change of a 5 x 5 scan "
            f"({g_lo:+g}..{g_hi:+g} dB, {p_lo:+g}..{p_hi:+g} deg) near that criterion's frequency (the model of the "
            "design loop's cuts; the cases that fail or nearly fail are scanned, the others counted as meeting it, "
            "so a best fraction is an upper bound; a factor that may meet the rule is then verified on every case). ")
    alone = [r for r in items if r.reachable]
    short = [r for r in items if r.excluded]
    open_ = [r for r in items if not r.reachable and not r.excluded]
    if alone:
        text += (f"{len(alone)} of {len(items)} criteria can each be met alone, within Table 1's rows, by one such "
                 "change (verified on every case): " + "; ".join(
                     f"{r.criterion} at {r.time_label} ({100 * r.fraction_now:.1f} % now) by "
                     f"{r.rule_gain_db:+.1f} dB, {r.rule_phase_deg:+.0f} deg at {r.frequency_hz[1]:.3g} Hz "
                     f"({100 * _best(r):.1f} %)" for r in alone)
                 + ". So these are not shown unreachable by the data: they are missed because one filter must give all "
                   "of these changes at once, at frequencies "
                 f"{min(r.frequency_hz[1] for r in alone):.3g}-{max(r.frequency_hz[1] for r in alone):.3g} Hz, "
                 f"which the flown filter, designed to {_designed_to(fd)}, does not. ")
    if short:
        parts = []
        for r in short:
            inside = (f", {100 * r.fraction_best_base:.1f} % within Table 1's rows there ({r.base_bounds})"
                      if r.fraction_best_base is not None and r.fraction_best_base < r.fraction_best else "")
            q = f"{r.quantile_slack:+.2f} {r.unit}" if np.isfinite(r.quantile_slack) else "n/a"
            parts.append(f"{r.criterion} at {r.time_label}: at best {100 * r.fraction_best:.1f} % of the cases "
                         f"(by {r.gain_db:+.1f} dB, {r.phase_deg:+.0f} deg at {r.frequency_hz[1]:.3g} Hz){inside}, "
                         f"{_best_short(r):.1f} points short of the rule; the rule's case misses it by {q}"
                         + (f"; {r.witness}" if r.witness else ""))
        text += ("Criteria no scanned change of the filter response meets in the rule's share of the cases (the "
                 "upper bound is below it): " + "; ".join(parts) + ". The conflicting cases are of one flight time, "
                 "so a filter schedule cannot help. ")
    if open_:
        text += ("Open (the scan does not exclude them, but no factor tried met the rule on every case): " + "; ".join(
            f"{r.criterion} at {r.time_label} (at most {100 * _best(r):.1f} %)" for r in open_) + ". ")
    conflicts = time_conflicts({t: v[0] for t, v in fd.dispersed.items()})
    if conflicts:
        text += ("Different flight times need changes no one filter gives at the same frequency, where a scheduled "
                 "set (one filter per flight-time segment) would help: " + "; ".join(
                     f"{a.criterion} at {a.time_label} and {b.criterion} at {b.time_label} near "
                     f"{a.frequency_hz[1]:.3g} Hz" for a, b in conflicts) + ".")
    else:
        text += "No two flight times need conflicting changes at one frequency: a filter schedule is not the lever."
    return text


def dispersed_row_criteria(fd: FlightDesign) -> list[str]:
    """The criteria the design loop cut dispersed rows for."""
    return list(dict.fromkeys(r.criterion for r in fd.rows if r.source == "dispersed"))


def _designed_to(fd: FlightDesign) -> str:
    names = dispersed_row_criteria(fd)
    return ("the nominal rows and dispersed rows for " + ", ".join(names)) if names else "the nominal rows"


def _best_short(r) -> float:
    return max(0.0, 100 * (r.required_fraction - _best(r)))


def _gain_text(fd: FlightDesign) -> str:
    low = {k: v for k, v in fd.unfiltered_aero.items() if v[0] < v[2]}
    text = (f"The designer normalizes the DC gain to 0 dB (seed 000 Eq. 3); the flown filter carries a passband gain "
            f"of {fd.rate_gain_db:+.2f} dB (inside the passband rows of the base set): on the rate path it raises "
            "both the aero gain margin and the rigid phase margin, which a minimum-phase low-pass otherwise trades "
            "against each other (each degree of lag it gives at the aero crossing it gives several times over "
            "at the rigid crossover).")
    if low:
        vals = [v[0] for v in low.values()]
        fs = [v[1] for v in low.values()]
        text += (f" Without any rate filter (an ideal filter, unity on the rigid band) the aero gain margin is "
                 f"{min(vals):.2f}-{max(vals):.2f} dB at {', '.join(low)} ({min(fs):.3g}-{max(fs):.3g} Hz), below "
                 f"its {next(iter(low.values()))[2]:g} dB: no filter that is unity there can meet it; the filter's "
                 "gain and lag at that frequency can.")
    return text


def attitude_path_text(acc: dict, times: dict, autopilots: dict, criteria: dict, damping_lo: float) -> str:
    """For every gain-stabilized mode that misses the acceptance rule: its peak with the attitude
    path alone (the rate path removed, ``H = 0``) against the criterion and the dispersion's damping
    range; empty when there is none.  ``H = 0`` is not a bound on what a rate filter can do (one near
    ``-A / R`` cancels the attitude path near the mode), and the text says so."""
    parts = []
    for t, items in acc.items():
        failing = [a["criterion"] for a in items if not a["passed"]]
        rp = None
        for name in failing:
            if rp is None:
                rp = rate_path_loop(times[t], autopilots[t], criteria[t])
                bm = rp.margins(None, [0.0])
            if name not in bm.modes.names:
                continue
            k = bm.modes.names.index(name)
            peak = float(bm.mode_peak_gain_db[0, k])
            need = criteria[t].for_kind(bm.modes.kinds[k])[0]
            if not np.isfinite(peak) or peak >= 0:
                continue
            room = -peak - need
            lift = 20 * np.log10(1 / damping_lo) if damping_lo > 0 else np.inf
            if room < lift:
                parts.append(f"{name} at {t}: the attitude path alone (the rate path removed) peaks at {peak:.2f} dB, "
                             f"{room:.2f} dB inside its {need:g} dB criterion, while the lowest damping scale of the "
                             f"dispersion ({damping_lo:g}) raises a lightly damped peak by {lift:.2f} dB")
    if not parts:
        return ""
    return ("Criteria the attitude path alone puts within the dispersion's damping lift: " + "; ".join(parts)
            + ". With a rate filter near the flown one these lightly damped cases stay decided by the attitude "
            "path (its filter) and the damping range; a rate filter meets them only by cancelling the attitude "
            "path near the mode (H near -A/R, tens of dB from the flown response), which the design does not "
            "attempt, so these modes are left out of the scan below.")


def flight_section(fd: FlightDesign, acc: dict, fraction: float, requirements_table, extra: str = "",
                   flown: str = "the whole-flight filter") -> Section:
    """The report section of the whole-flight filter; ``flown``: what flew in the dispersions of
    ``acc`` (the whole-flight filter, or a scheduled set)."""
    ver = fd.verification
    rounds = [(r.index, r.order, r.rate_gain_db, "PASS" if r.rows_passed else "FAIL", f"{r.times_passed}/{r.times}",
               len(r.failing), "; ".join(r.failing[:6]) + (" ..." if len(r.failing) > 6 else ""), len(r.cuts),
               r.seconds) for r in fd.rounds]
    per_time = []
    for t in ver.times:
        row = {k: m[0] - m[2] for k, m in t.margins.items()}
        per_time.append((t.time_label, t.flight_time_s, "PASS" if t.passed else "FAIL",
                         "stable" if t.closed_loop_stable else "UNSTABLE", row.get("aero_gain_margin"),
                         row.get("rigid_gain_margin"), row.get("rigid_phase_margin"), t.worst_name, t.worst_slack))
    body = [
        Paragraph(f"One rate-gyro bending filter for the whole flight, designed to rows derived from the vehicle at "
                  f"{len(ver.times)} flight times (the tabulated and named ones included) and checked on the "
                  "vehicle, not on the table: at every time the margins with the filter on the rate-gyro path "
                  "(`compute_margins` on the filtered sampled-data loop, with the closed-loop eigenvalues). "
                  "Where a margin fails, the rate-path model L = A + R H (the filter multiplies only the rate path) "
                  "gives the smallest constant change of the filter response near that margin's frequency that "
                  "meets it, and that becomes a row; the filter is redesigned until every margin passes. "
                  + (f"After every round the dispersed cases are checked too (the scan below), and for "
                     f"{', '.join(dispersed_row_criteria(fd))} the least change of the response that meets the rule "
                     "becomes rows (source dispersed, table below): a requirement from the dispersed vehicles, not "
                     "only the nominal one. " if dispersed_row_criteria(fd) else "")
                  + (f"Result: {sum(t.passed for t in ver.times)} of {len(ver.times)} flight times pass, order "
                  f"{fd.design.order} flown as {fd.form.replace('_', ' ')}, passband gain {fd.rate_gain_db:+.2f} dB, "
                  f"{len(fd.rounds)} rounds, "
                  f"{fd.seconds:.1f} s.")),
        Paragraph(_gain_text(fd)),
        requirements_table(fd.requirements, "flight-requirements",
                           "Requirement rows of the whole-flight filter (on the flown filter): Table 1's rows, the "
                           "vehicle-derived rows along the flight, and the cuts added at failing margins."),
        Table(("round", "order", "passband gain, dB", "rows", "times passing", "failing margins", "which",
               "cuts", "s"), rounds, "Design-verify-cut rounds.", "flight-rounds",
              (None, None, "+.2f", None, None, None, None, None, ".1f")),
        Table(("flight time", "t, s", "result", "closed loop", "aero GM slack, dB", "rigid GM slack, dB",
               "rigid PM slack, deg", "least-slack row", "slack"), per_time,
              "The whole-flight filter on the vehicle at every analysed flight time (slack: margin minus its "
              "criterion).", "flight-verification",
              (None, ".2f", None, None, "+.2f", "+.2f", "+.2f", None, "+.2f")),
    ]
    if fd.unreachable:
        body.append(Paragraph("Margins no constant change of the filter response could meet in the rate-path model "
                              "(the verification above is the judge): " + "; ".join(fd.unreachable[:10]) + "."))
    if acc:
        rows = [(t, a["criterion"], 100 * a["fraction"], a["failed"], a["worst_case"], a["worst_slack"],
                 "PASS" if a["passed"] else "FAIL") for t, items in acc.items() for a in items]
        body += [Paragraph(_acceptance_text(acc, fraction, _designed_to(fd), ver.passed, flown)),
                 *([Paragraph(extra)] if extra else []),
                 Table(("flight time", "criterion", "cases meeting, %", "cases failing", "worst case", "worst slack",
                        "rule"), rows, f"Dispersed cases meeting each criterion with {flown}.",
                       "flight-acceptance", (None, None, ".1f", None, None, "+.2f", None))]
    if fd.dispersed and any(v[0] for v in fd.dispersed.values()):
        reach = [(r.time_label, r.criterion, 100 * r.fraction_now, 100 * r.fraction_best,
                  None if r.fraction_best_base is None else 100 * r.fraction_best_base,
                  "none" if r.rule_gain_db is None else f"{r.rule_gain_db:+.1f} dB, {r.rule_phase_deg:+.0f} deg",
                  r.frequency_hz[1], f"{r.frequency_hz[0]:.3g}-{r.frequency_hz[2]:.3g}", r.scanned_cases,
                  _status(r))
                 for reach_t, _ in fd.dispersed.values() for r in reach_t]
        body += [Paragraph(reach_text(fd)),
                 Table(("flight time", "criterion", "meeting now, %", "at best, %", "within Table 1, %",
                        "least change meeting the rule", "at, Hz", "failing cases, Hz", "scanned cases", "verdict"),
                       reach, "What one constant change of the whole-flight filter's response near each criterion's "
                       "frequency reaches over the dispersed cases (each criterion alone).", "flight-reach",
                       (None, None, ".1f", ".1f", ".1f", None, ".3g", None, None, None))]
    return Section("One filter for the whole flight", body, label="whole-flight")
