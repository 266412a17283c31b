"""The launch-vehicle study (seed 000): from the unfiltered loop to a flown bending filter.

Steps, each reported:

1. the Eq. 7 open loop of seed 000 without a bending filter at every flight time
   (every crossing, classified margins, sampled-data closed-loop verdict);
2. the Eq. 9 rate-filter target at the first bending frequency of the chosen
   flight times: ``H_rat = (K_d G_rat)^-1 (r e^(j phi_b) - K_p H_att G_att)``
   (:func:`workbench.launch_vehicle.autopilot.required_rate_filter`), whose phase is the lag the
   bending filter must have there;
3. a requirement set derived from it: seed 000 Table 1 with its bending-mode phase
   rows replaced by one row per flight time at that time's bending frequency,
   ``target +- tolerance_deg``;
4. two optimal recursive filters by z-plane goal attainment (Eq. 1-6): to the
   derived set and to Table 1 itself, each with its finite-word-length study;
5. the margins with the chosen filter on the rate-gyro path at every flight time,
   and over a seeded dispersion (:func:`workbench.launch_vehicle.dispersions.run_dispersion`'s
   model: one batched loop for all cases).

The summary holds every requirement row of both designs, every margin of the
chosen filter at every flight time, the closed-loop verdicts and the worst
dispersed case of each margin.  A failing row is a finding, not an error: the
report is written and the command exits 1.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from workbench.bending_filter.design import design_filter
from workbench.core.realization import round_sections
from workbench.core.requirements import parse_requirements, read_requirements
from workbench.figures.bending_filter import plot_pole_zero_map, plot_response_with_masks
from workbench.figures.launch_vehicle import bode_figure, dispersion_figure, nichols_figure
from workbench.launch_vehicle.autopilot import PDAutopilot, required_rate_filter
from workbench.launch_vehicle.dispersions import (
    DispersionResult,
    DispersionSpec,
    analyze_loop,
    sample_dispersions,
    vehicle_margins,
)
from workbench.launch_vehicle.loop import open_loop
from workbench.launch_vehicle.margins import Criteria
from workbench.launch_vehicle.vehicle import read_vehicle
from workbench.report import (
    Check,
    Figure,
    InputFile,
    Paragraph,
    Report,
    Section,
    SummaryRow,
    Table,
    coefficient_table,
    summary_rows,
)
from workbench.studies.common import StudyOutcome, display_path
from workbench.studies.findings import COLOUR_NOTE, findings_blocks
from workbench.studies.launch_vehicle_flight import (
    acceptance,
    acceptance_rows,
    attitude_path_text,
    flight_campaign,
    flight_section,
    flown_design,
    run_flight,
    verification_rows,
)
from workbench.studies.launch_vehicle_rows import MARGIN_LABEL, dispersion_rows, explanations, finite, margin_rows
from workbench.studies.launch_vehicle_schedule import schedule_note, schedule_rows, schedule_section

__all__ = ["run_launch_vehicle_study", "derived_requirements", "margin_rows", "dispersion_rows", "Eq9Target"]

_NICHOLS_CASES = 40        # dispersed loops drawn on the Nichols chart (all cases are analysed)


@dataclasses.dataclass(frozen=True)
class Eq9Target:
    """Seed 000 Eq. 9 at one flight time: the rate-filter response at the bending frequency."""

    flight_time: str
    mode: str
    frequency_hz: float
    r: float                  # |G'_OL| with H_rat = 1 (Eq. 8), the magnitude kept
    phi_b_deg: float
    response: complex         # H_rat
    phase_deg: float          # its phase in (-360, 0], the required filter lag


# ------------------------------------------------------------------ computation
def _criteria(ft, overrides, study_path) -> Criteria:
    merged = dict(ft.criteria or {})
    merged.update(overrides or {})
    return Criteria.from_mapping(merged, study_path, "criteria")


def _mode_frequency_hz(result, mode: str) -> float:
    for m in result.modes:
        if m["name"] == mode:
            return float(m["frequency_hz"])
    raise KeyError(mode)


def eq9_target(ft, autopilot: PDAutopilot, mode: str, phi_b_deg: float, criteria: Criteria) -> Eq9Target:
    """Eq. 9 of seed 000 at the coupled frequency of ``mode`` (from the plant eigenvectors)."""
    res, loop, _ = vehicle_margins(ft, autopilot, criteria)
    f_b = _mode_frequency_hz(res, mode)
    g = loop.plant_response(np.array([0]), np.array([f_b]))[0]
    ha, _ = loop.filter_responses(np.array([f_b]))
    r = float(abs(loop.Kp[0] * ha[0] * g[0] + loop.Kd[0] * g[1]))
    h, ph = required_rate_filter(loop, f_b, r, phi_b_deg)
    return Eq9Target(ft.name, mode, f_b, r, float(phi_b_deg), h, float(ph))


def derived_requirements(base, targets: list[Eq9Target], tolerance_deg: float, replace_rows=(), drop_rows=(),
                         source: str = "<study>"):
    """Seed 000 Table 1 (``base``) with its bending-mode phase rows (``replace_rows``, and
    ``drop_rows``) replaced by one phase row per Eq. 9 target, ``target +- tolerance_deg``."""
    removed = set(replace_rows) | set(drop_rows)
    phase = [{"frequency_hz": p.frequency_hz, **({"min_deg": p.min_deg} if p.min_deg is not None else {}),
              **({"max_deg": p.max_deg} if p.max_deg is not None else {}), "rationale": p.rationale}
             for p in base.phase if p.index not in removed]
    for t in targets:
        phase.append({"frequency_hz": t.frequency_hz, "min_deg": t.phase_deg - tolerance_deg,
                      "max_deg": t.phase_deg + tolerance_deg,
                      "rationale": f"Eq. 9 target at {t.mode}, {t.flight_time} ({t.phase_deg:.2f} deg)"})
    phase.sort(key=lambda p: p["frequency_hz"])
    gain = [{"band_hz": list(g.band_hz), **({"min_db": g.min_db} if g.min_db is not None else {}),
             **({"max_db": g.max_db} if g.max_db is not None else {}), "weight": g.weight,
             "rationale": g.rationale} for g in base.gain]
    meta = {"name": f"{base.name} with Eq. 9 bending-mode phase", "domain": base.domain}
    if base.sample_time_s is not None:
        meta["sample_time_s"] = base.sample_time_s
    if base.order is not None:
        meta["order"] = base.order
    doc = {"meta": meta, "phase": phase, "gain": gain}
    if base.design:
        doc["design"] = dict(base.design)
    return parse_requirements(doc, source)


def _dispersion(ft, spec: DispersionSpec, n: int, seed: int, ap: PDAutopilot, crit: Criteria):
    """A seeded dispersion, keeping every case's loop on its grid for the figures."""
    cs = sample_dispersions(ft, spec, n, seed, ap)
    loop = open_loop(ft, ap, cs.params, Kp=cs.Kp, Kd=cs.Kd, delay_s=cs.delay_s)
    bm, st, f, L = analyze_loop(loop, crit)
    return DispersionResult(bm, st, cs, {"vehicle": ft.vehicle_name, "flight_time": ft.name, "seed": seed}), f, L


# ------------------------------------------------------------------ figures
def _response_figure(req, result, title: str):
    """Gain and continuous phase of a designed filter, exact and with its sections rounded to
    float32, with the requirement masks (seed 000 Fig. 2)."""
    lo = req.lowest_frequency_hz / 3
    hi = min(req.highest_frequency_hz * 1.6, 0.999 * req.nyquist_hz)
    flt = result.filter
    f32 = type(flt)(round_sections(list(flt.sections), "float32", keep_dc_gain=True))
    return plot_response_with_masks(req, flt.response, extra={"float32 sections": f32.response}, title=title,
                                    frequency_hz=np.geomspace(lo, hi, 1500), label="designed (double)")


# ------------------------------------------------------------------ tables
def _requirements_table(req, label: str, caption: str) -> Table:
    rows = []
    for p in req.phase:
        rows.append((p.label, f"{p.frequency_hz:.4g} Hz", p.min_deg, p.max_deg, "deg", p.weight, p.rationale))
    for g in req.gain:
        rows.append((g.label, f"{g.band_hz[0]:g}-{g.band_hz[1]:g} Hz", g.min_db, g.max_db, "dB", g.weight,
                     g.rationale))
    return Table(("row", "frequency", "min", "max", "unit", "weight", "rationale"), rows, caption, label,
                 (None, None, ".2f", ".2f", None, ".3g", None))


def word_length_summary_rows(result, prefix: str) -> list[SummaryRow]:
    """The finite-word-length rows that count for a design's verdict (the shipped 4th-order
    sections after float32 rounding, and in fixed point when the requirement file asks)."""
    rows = []
    for w in result.word_length_rows():
        if not w["counts"]:
            continue
        slack = w["min_slack"]
        v = math.nan if slack is None else float(slack)
        rows.append(SummaryRow(f"{prefix}{w['form'].replace('_', ' ')} in {w['format']}: least slack", v, "dB/deg",
                               0.0, v, ">=", "after rounding the shipped sections", bool(w["passed"]),
                               w["reason"] or "every requirement row still met", digits=3))
    return rows


def _word_length_table(result, prefix: str, label: str, caption: str) -> Table:
    counted = {r.name: r for r in word_length_summary_rows(result, prefix)}
    rows = []
    for form, entry in result.word_length.items():
        for fmt, item in entry.items():
            name = f"{prefix}{form.replace('_', ' ')} in {fmt}: least slack"
            ok = bool(item.get("passed"))
            verdict: Check | str
            if name in counted:
                verdict = Check(counted[name], "PASS" if counted[name].passed else "FAIL")
            elif form == "fourth_order_sections" and fmt == "double":
                verdict = ("passes" if ok else "fails") + " (the summary's rows)"
            else:
                verdict = ("passes" if ok else "fails") + " (information)"
            rows.append((form.replace("_", " "), fmt, item.get("max_pole_radius"), bool(item.get("stable")),
                         item.get("min_slack"), verdict,
                         ", ".join(item.get("failed_rows", [])) or item.get("error", "")))
    return Table(("form", "arithmetic", "max pole radius", "stable", "least slack", "result", "failing rows"),
                 rows, caption, label, (None, None, ".9f", None, "+.3f", None, None))


def _margin_tables(results: dict, label: str) -> list[Table]:
    """Rows: flight time x filter. Every value is a :class:`Check` of :func:`margin_rows`'s row, the
    function the summary uses, so a value is marked exactly when its summary row fails."""
    rigid: list[tuple[Any, ...]] = []
    modes: list[tuple[Any, ...]] = []
    groups: list[int] = []
    mode_names = None
    for t, per_filter in results.items():
        groups.append(len(rigid))
        for filt_name, res in per_filter.items():
            by = {r.name.split(": ", 1)[1]: r for r in margin_rows(res, f"{t}, {filt_name}: ")}
            mode_names = [x["name"] for x in res.modes]
            poles = by["closed-loop unstable poles"]
            rigid.append((t, filt_name, Check(poles, "stable" if poles.passed else "UNSTABLE"),
                          *[Check(by[MARGIN_LABEL[k]]) for k in ("aero_gain_margin", "rigid_gain_margin",
                                                                   "rigid_phase_margin", "delay_margin")]))
            modes.append((t, filt_name, *[Check(by[f"{x['name']} margin"],
                                               f"{finite(x['margin']):.1f} {x['unit']}") for x in res.modes]))
    mark = "\u2717 and dark: below its requirement, the same verdict as the summary"
    return [Table(("flight time", "rate filter", "closed loop", "aero GM, dB", "rigid GM, dB", "rigid PM, deg",
                   "delay margin, s"), rigid,
                  "Rigid-body margins and closed-loop stability at every flight time without a bending filter and "
                  f"with each designed filter on the rate-gyro path ({mark}).", label,
                  (None, None, None, ".2f", ".2f", ".2f", ".3f"), groups),
            Table(("flight time", "rate filter", *[n.replace("_", " ") for n in (mode_names or ())]), modes,
                  f"Slosh and bending-mode margins, same loops ({mark}; dB: gain-stabilized, deg: "
                  "phase-stabilized).", f"{label}-modes", None, groups)]


# ------------------------------------------------------------------ the study
def run_launch_vehicle_study(study, progress):
    """Run a ``kind = "launch_vehicle"`` study; returns a :class:`~workbench.studies.common.StudyOutcome`."""
    s = study.settings
    seed = study.seed
    vehicle = read_vehicle(s.vehicle).with_criteria(s.criteria or {})    # one verdict per margin
    times = {t: vehicle.times[t] for t in dict.fromkeys(s.flight_times + s.eq9_flight_times
                                                        + s.dispersion_flight_times)}
    crit = {t: _criteria(ft, s.criteria, study.path) for t, ft in times.items()}
    base_ap = {t: dataclasses.replace(PDAutopilot.from_flight_time(ft), rate_filter=None)
               for t, ft in times.items()}

    # 1-2: unfiltered loop and Eq. 9
    unfiltered = {}
    with progress.bar("launch vehicle: unfiltered margins", len(s.flight_times)) as bar:
        for t in s.flight_times:
            unfiltered[t] = vehicle_margins(times[t], base_ap[t], crit[t])
            bar.advance()
    targets = [eq9_target(times[t], base_ap[t], s.eq9_mode, s.eq9_phi_b_deg, crit[t]) for t in s.eq9_flight_times]

    # 3-4: requirement sets and designs
    table1 = read_requirements(s.table1)
    derived = derived_requirements(table1, targets, s.eq9_tolerance_deg, s.eq9_replace_phase_rows,
                                   s.eq9_drop_phase_rows, source=f"{study.path} (Table 1 with Eq. 9 phase rows)")
    designs = {}
    with progress.bar("launch vehicle: bending filter designs", 2) as bar:
        for key, req in (("eq9", derived), ("table1", table1)):
            designs[key] = design_filter(req, s.order, s.starts, seed, s.workers)
            bar.advance()
    names = {"eq9": "Eq. 9 filter", "table1": "Table 1 filter"}
    flight, schedule = run_flight(study, s, vehicle, table1, progress) if s.flight is not None else (None, None)
    flown = schedule if schedule is not None and schedule.adopted else None     # a filter per segment
    if flight is not None:          # one filter for the whole flight (issue 19)
        designs["flight"], names["flight"] = flown_design(flight), "whole-flight filter"
    for key, res in designs.items():
        res.filter = res.filter.with_name(f"{names[key]} ({study.name})", res.filter.metadata)
    chosen = designs[s.margins_filter].filter
    cols = {**names, **({"flight": "scheduled filter set"} if flown else {})}     # the loops flown, by filter
    segment_designs = {}            # the schedule's own segment filters, for the design section
    for k, seg in enumerate(flown.segments if flown else ()):
        if seg.source == "segment design" and seg.design is not None:
            segment_designs[f"segment_{k}"] = flown_design(seg.design)
            names[f"segment_{k}"] = f"Segment {k} filter ({seg.span})"

    def filter_at(key, t):          # the filter flown at flight time t
        return flown.filter_at(times[t].flight_time_s) if key == "flight" and flown else designs[key].filter

    # 5: margins with each filter, and dispersions with the chosen one
    filtered = {t: {} for t in s.flight_times}
    with progress.bar("launch vehicle: margins with the filters", len(designs) * len(s.flight_times)) as bar:
        for t in s.flight_times:
            filtered[t]["none"] = unfiltered[t]
            for key in designs:
                ap = dataclasses.replace(base_ap[t], rate_filter=filter_at(key, t))
                filtered[t][cols[key]] = vehicle_margins(times[t], ap, crit[t])
                bar.advance()
    spec = DispersionSpec(**s.dispersion)
    dispersions = {}
    with progress.bar(f"launch vehicle: dispersions ({s.dispersion_cases} cases)",
                      len(s.dispersion_flight_times)) as bar:
        for t in s.dispersion_flight_times:
            ap = dataclasses.replace(base_ap[t], rate_filter=filter_at(s.margins_filter, t))
            dispersions[t] = _dispersion(times[t], spec, s.dispersion_cases, seed, ap, crit[t])
            bar.advance()

    # summary
    summary = []
    summary += summary_rows(designs["eq9"].report, prefix="Eq. 9 filter: ")
    summary += word_length_summary_rows(designs["eq9"], "Eq. 9 filter: ")
    summary += summary_rows(designs["table1"].report, prefix="Table 1 filter: ")
    summary += word_length_summary_rows(designs["table1"], "Table 1 filter: ")
    chosen_name = cols[s.margins_filter]
    for t in s.flight_times:
        summary += margin_rows(filtered[t][chosen_name][0], f"{t}, {chosen_name}: ")
    for t, (disp, _, _) in dispersions.items():
        summary += dispersion_rows(disp, f"{t}, dispersed: ")
    acc = {}
    if flight is not None:
        summary[:0] = (list(summary_rows(flight.report, prefix="whole-flight filter: ")) + verification_rows(flight)
                       + (schedule_rows(schedule) if schedule is not None else []))
        if s.margins_filter == "flight":
            acc = {t: acceptance(d[0], s.flight.acceptance_fraction) for t, d in dispersions.items()}
            summary += acceptance_rows(acc)
    campaign = (flight_campaign(study, s, flight, spec, progress, flown)
                if flight and s.margins_filter == "flight" else None)
    summary += campaign[0] if campaign else []

    report = _report(study, vehicle, s, targets, table1, derived, {**designs, **segment_designs}, names, chosen_name,
                     unfiltered, filtered, dispersions, crit, summary, filter_at)
    if flight is not None:
        spec0 = DispersionSpec(**s.dispersion)
        extra = " ".join(x for x in (schedule_note(schedule, {t: times[t].flight_time_s for t in acc}),
                                     attitude_path_text(acc, times, base_ap, crit, min(
                                         spec0.bending_damping_scale[0], spec0.slosh_damping_scale[0]))) if x)
        report = dataclasses.replace(report, sections=tuple(report.sections) + (
            flight_section(flight, acc, s.flight.acceptance_fraction, _requirements_table, extra,
                           "the scheduled filter set" if flown else "the whole-flight filter"),)
            + ((schedule_section(schedule, flight),) if schedule is not None else ())
            + ((campaign[1],) if campaign else ()))
    return StudyOutcome(report, {"targets": targets, "derived_requirements": derived, "designs": designs,
                                 "unfiltered": {t: v[0] for t, v in unfiltered.items()},
                                 "filtered": {t: {k: v[0] for k, v in d.items()} for t, d in filtered.items()},
                                 "dispersions": {t: v[0] for t, v in dispersions.items()},
                                 "chosen_filter": chosen, "flight": flight, "schedule": schedule,
                                 "flight_name": cols.get("flight")})


def _rows_changed(replace, drop) -> str:
    def names(rows):
        return ", ".join(f"phase[{i}]" for i in rows)
    parts = []
    if replace:
        parts.append(f"{names(replace)} replaced by the Eq. 9 rows")
    if drop:
        parts.append(f"{names(drop)} dropped")
    return " and ".join(parts) if parts else "kept, the Eq. 9 rows added"


def _criteria_text(s) -> str:
    """Which margin criteria judge the study: the vehicle file's, with the study's ``[criteria]`` on top."""
    if not s.criteria:
        return "Margin criteria: the vehicle file's `[criteria]` at each flight time."
    over = ", ".join(f"`{k} = {v:g}`" for k, v in s.criteria.items())
    return (f"Margin criteria: the vehicle file's `[criteria]` at each flight time, with the study's `[criteria]` "
            f"on top ({over}), in every verdict of this report.")


def _disk_section(filtered, chosen_name, flight_times, disk):
    """Disk margins with the chosen filter at every flight time, at the study's skew and against
    its ``[disk]`` criteria (issue 21; informational)."""
    from workbench.core.disk_result import DiskCriteria
    from workbench.launch_vehicle.disk import loop_disk_margins
    from workbench.studies.disk_section import disk_margin_section

    crit = DiskCriteria(disk.gain_margin_db, disk.phase_margin_deg)
    results = []
    for t in flight_times:
        res, loop, _ = filtered[t][chosen_name]
        results.append(loop_disk_margins(loop, disk.skew, stable=res.closed_loop_stable, criteria=crit))
    return disk_margin_section(results, "disk-margins", crit, title=f"Disk margins with the {chosen_name}")


def _loop_on_grid(triple):
    res, loop, f = triple
    return f, loop.evaluate(0, f)


def _report(study, vehicle, s, targets, table1, derived, designs, names, chosen_name, unfiltered, filtered,
            dispersions, crit, summary, filter_at=None):
    seed = study.seed
    tol = s.eq9_tolerance_deg
    # section 1: the vehicle without a bending filter
    sec1 = [Paragraph(f"Vehicle **{vehicle.name}** (`{s.vehicle.name}`), PD autopilot of seed 000 Eq. 7, "
                      "loop broken at the actuator command (1 + L convention), exact sampled-data response "
                      "(zero-order hold and loop delay). Margins are classified per crossing region; "
                      "closed-loop stability comes from the eigenvalues of the sampled-data closed loop and is "
                      "checked against the Nyquist count Z = P - W. " + _criteria_text(s))]
    for t in s.flight_times:
        res = unfiltered[t][0]
        st = res.stability
        sec1.append(Paragraph(f"**{t}** ({vehicle.times[t].flight_time_s:g} s) without bending filter: closed loop "
                              f"{'stable' if res.closed_loop_stable else 'UNSTABLE'} "
                              f"({st.get('closed_loop_unstable_poles')} unstable eigenvalues; Nyquist P = "
                              f"{st.get('open_loop_unstable_poles')}, Z = {st.get('nyquist_unstable_poles')})."))
    # section 2: Eq. 9
    eq9_rows = [(t.flight_time, t.mode, t.frequency_hz, t.r, 20 * math.log10(t.r), abs(t.response),
                 t.phi_b_deg, t.phase_deg, t.phase_deg - tol, t.phase_deg + tol) for t in targets]
    sec2 = [Paragraph("Seed 000 Eq. 9 gives the rate-filter response that places the open loop at r e^(j phi_b) at "
                      "the bending frequency, with the attitude path fixed: H_rat = (K_d G_rat)^-1 (r e^(j phi_b) - "
                      "K_p H_att G_att), r = |G'_OL| with H_rat = 1 (Eq. 8). Its phase is the lag the bending filter "
                      f"must have there; the derived requirement set asks for it within ±{tol:g} deg."),
            Table(("flight time", "mode", "frequency, Hz", "r", "r, dB", "|H_rat|", "phi_b, deg",
                   "H_rat phase, deg", "min, deg", "max, deg"), eq9_rows,
                  "Eq. 9 targets at the coupled bending frequency (plant eigenvectors).", "eq9-targets",
                  (None, None, ".4f", ".4g", ".2f", ".4g", ".1f", ".2f", ".2f", ".2f")),
            _requirements_table(derived, "derived-requirements",
                                "Derived requirement set: seed 000 Table 1 with its bending-mode phase rows "
                                + _rows_changed(s.eq9_replace_phase_rows, s.eq9_drop_phase_rows)
                                + " (study keys `requirements.eq9.replace_phase_rows`, `drop_phase_rows`)."),
            _requirements_table(table1, "table1-requirements", f"Seed 000 Table 1 (`{s.table1.name}`).")]
    # section 3: designs
    sec3 = []
    for key, res in designs.items():
        req = res.requirements
        label = key.replace("_", "-")
        binding = ", ".join(f"{r.label} {r.bound_kind}" for r in res.binding_rows()) or "none"
        sub = [Paragraph(f"Order {res.order} at {1 / res.settings.sample_time_s:g} Hz by z-plane goal attainment "
                         f"(seed 000 Eq. 1-6), {len(res.starts)} starts from seed {res.settings.seed}; goal "
                         f"attainment gamma = {res.gamma:+.3f}; every requirement "
                         f"{'met' if res.report.passed else 'NOT met'} by the shipped sections"
                         f" ({'and' if res.passed_float32 else 'but not'} after float32 rounding). "
                         f"Binding rows: {binding}."),
               Figure(_response_figure(req, res, f"{names[key]}: response and requirement masks"),
                      f"{names[key]}: gain and continuous phase with the requirement masks (shaded: forbidden), "
                      "exact and after float32 rounding of the sections.", f"{label}-response"),
               Figure(plot_pole_zero_map(res.filter.zeros(), res.filter.poles(), res.settings.bounds,
                                         title=f"{names[key]}: pole-zero map and sectors"),
                      f"{names[key]}: zeros, poles, unit circle and the design sectors (seed 000 Fig. 1).",
                      f"{label}-pole-zero"),
               coefficient_table(res.filter, label=f"{label}-coefficients"),
               _word_length_table(res, f"{names[key]}: ", f"{label}-word-length",
                                  f"{names[key]}: finite word length, each implementation form in double, float32 "
                                  "and fixed point (least requirement slack after rounding). Only the flown form "
                                  "counts for the verdict: the shipped 4th-order sections, in double (the "
                                  "requirement rows of the summary) and after float32 rounding (a summary row); "
                                  "biquads, the direct form and fixed point are alternatives (information), "
                                  "so their failures are not in the summary (fixed point counts only when the "
                                  "requirement file sets `[design] fixed_point_word_bits`).")]
        sec3.append(Section(names[key], sub, label=f"design-{label}"))
    # section 4: margins with the filters
    sec4 = [Paragraph(f"The **{chosen_name}** is flown on the rate-gyro path in the summary rows "
                      "(study key `design.margins_filter`); the table compares all three."),
            *_margin_tables({t: {k: v[0] for k, v in d.items()} for t, d in filtered.items()},
                            "margins-by-flight-time")]
    target_at = {t.flight_time: t for t in targets}
    for t in s.flight_times:
        chosen_triple = filtered[t][chosen_name]
        f_u, L_u = _loop_on_grid(unfiltered[t])
        f_c, L_c = _loop_on_grid(chosen_triple)
        target = target_at.get(t)
        point = None if target is None else (target.frequency_hz, 20 * np.log10(target.r),
                                             f"Eq. 9 point ({target.mode})")
        sec4.append(Figure(bode_figure(f_c, L_c, chosen_triple[0], f"{t}: open loop (seed 000 Eq. 7)",
                                       label=chosen_name, others=[("no bending filter", f_u, L_u)], point=point),
                           f"{t}: open-loop gain and continuous phase without and with the {chosen_name}; thin "
                           "vertical lines mark each crossing of the filtered loop (grey: its margin is met, red: "
                           "it fails); the phase axis spans the crossings of the filtered loop.",
                           f"bode-{t.replace('_', '-')}"))
        extra = ()
        if t in dispersions:
            _, fd, Ld = dispersions[t]
            idx = np.linspace(1, Ld.shape[0] - 1, min(_NICHOLS_CASES, Ld.shape[0] - 1)).astype(int) \
                if Ld.shape[0] > 1 else []
            extra = [(fd[i], Ld[i]) for i in idx]
        sec4.append(Figure(nichols_figure(f_c, L_c, crit[t].rigid_gain_margin_db, crit[t].rigid_phase_margin_deg,
                                          f"{t}: Nichols chart, {chosen_name}", extra),
                           f"{t}: Nichols chart with the {chosen_name}, exclusion zones ±"
                           f"{crit[t].rigid_gain_margin_db:g} dB × ±{crit[t].rigid_phase_margin_deg:g} deg about the "
                           "critical points" + (f"; {len(extra)} dispersed loops in grey" if extra else "") + ".",
                           f"nichols-{t.replace('_', '-')}"))
    sections = [Section("Vehicle without bending filter", sec1, label="unfiltered"),
                Section("Eq. 9 target and the derived requirements", sec2, label="eq9"),
                Section("Bending filter designs", sec3, label="designs"),
                Section("Margins with the filters", sec4, label="margins"),
                _disk_section(filtered, chosen_name, s.flight_times, s.disk)]
    # section 5: dispersions
    if dispersions:
        spec_text = ", ".join(f"{k} = {v}" for k, v in dataclasses.asdict(DispersionSpec(**s.dispersion)).items())
        sec5 = [Paragraph(f"Uniform dispersions (`workbench.launch_vehicle.dispersions.DispersionSpec`: {spec_text}), "
                          f"case 0 nominal, drawn with seed {seed}; all cases analysed in one batched loop with the "
                          f"{chosen_name}.")]
        for t, (disp, _, _) in dispersions.items():
            rows = [(r.name.split(": ", 1)[1], Check(r), r.unit, r.bound, r.slack, r.where, r.detail)
                    for r in dispersion_rows(disp, f"{t}, dispersed: ")]
            sec5.append(Table(("margin", "worst", "unit", "required", "slack", "where", "detail"), rows,
                              f"{t}: worst dispersed case of every margin ({disp.cases.n} cases).",
                              f"dispersion-{t.replace('_', '-')}", (None, None, None, ".3f", "+.3f", None, None)))
            sec5.append(Figure(dispersion_figure(disp, f"{t}: dispersed margins, {chosen_name}"),
                               f"{t}: dispersed margins ({disp.cases.n} cases, seed {seed}); red: closed loop "
                               "unstable or below the requirement; dashed: requirements.",
                               f"dispersion-scatter-{t.replace('_', '-')}"))
        sections.append(Section("Dispersions", sec5, label="dispersions"))
    inputs = [InputFile.from_path(p, role, display_path(p)) for p, role in
              ((study.path, "study"), (s.vehicle, "vehicle"), (s.table1, "requirements (seed 000 Table 1)"))]
    abstract = study.description or ("Seed 000 launch-vehicle study: Eq. 9 bending-filter target, optimal "
                                     "recursive filters, margins at every flight time and over dispersions.")
    explain = explanations(vehicle, s, designs, names, chosen_name, filtered, dispersions, filter_at)
    unstable = [t for t in s.flight_times if not unfiltered[t][0].closed_loop_stable]
    lead = [f"The {chosen_name} is flown (`design.margins_filter`). Without a bending filter the closed loop is "
            + (f"unstable at {', '.join(unstable)}" if unstable else "stable at every flight time")
            + f" (Section 1); with the {chosen_name} it is "
            + ("stable at every flight time" if all(filtered[t][chosen_name][0].closed_loop_stable
                                                    for t in s.flight_times) else "still unstable somewhere")
            + " (Section 4)."]
    findings = findings_blocks(summary, explain, lead=lead, closing=[COLOUR_NOTE])
    return Report(study.title, study.name, summary, sections, inputs, seed=seed, abstract=abstract,
                  findings=findings)
