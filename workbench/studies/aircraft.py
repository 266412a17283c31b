"""The aircraft study (seed 001): from SCT data to notch filters and verified margins.

Steps, each reported:

1. the loop-at-a-time margins of the SCT data without notch filters (exact from
   complex data, the n-loop magnitude bound of seed 001 Eq. 1-2 where only
   magnitudes are known);
2. optimal attenuation envelopes (Step 1 of seed 001) with constant weights
   (III.A.1), variable weights (III.A.2) and the minimax allocation, and the
   Bode limits table (seed 001 Table 1: the least lag at the crossover of every
   path for each cost function);
3. notch sections per sensor path (Step 2, III.B) designed to the chosen
   envelopes, with the four conditions of III.B checked;
4. every sensor and actuator margin recomputed with the filters (Fig. 5), exact
   and by the bound;
5. the number-of-sections study (III.C, Fig. 6): lag against ``N`` per path.

Summary rows: every allocation's feasibility, every path's envelope and gain
conditions, every margin with the filters (exact and bound).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from workbench.core.filters import Filter
from workbench.core.realization import round_sections
from workbench.envelopes.design import (
    EnvelopeProblem,
    minimax_envelopes,
    phase_table,
    variable_weight_envelopes,
    weighted_envelopes,
)
from workbench.figures.envelopes import plot_allocations
from workbench.figures.notch import plot_all_sections, plot_filters_vs_envelopes, plot_margins, plot_phase_lag_study
from workbench.figures.sct import plot_sct_responses
from workbench.io.numbers import numbers_text
from workbench.io.sct_hdf5 import read_sct
from workbench.notch.design import design_path
from workbench.notch.envelope import path_envelopes
from workbench.notch.result import NotchDesign
from workbench.notch.spec import NotchSpec
from workbench.notch.study import DEFAULT_EXTEND_TO, LagBudget, section_study
from workbench.notch.verify import verify_margins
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
)
from workbench.sct.loop_at_a_time import check_gain_stabilization
from workbench.studies.common import StudyOutcome, display_path
from workbench.studies.findings import COLOUR_NOTE, Explanation, findings_blocks

__all__ = ["run_aircraft_study", "loop_margin_rows", "notch_condition_rows"]

_ALLOCATIONS = ("weighted", "variable_weights", "minimax")
_ALLOCATION_LABEL = {"weighted": "constant weights", "variable_weights": "variable weights", "minimax": "minimax"}


# ------------------------------------------------------------------ summary rows
def loop_margin_rows(result, prefix: str) -> list[SummaryRow]:
    """One row per sensor and actuator loop of a :class:`~workbench.sct.loop_at_a_time.GainStabilizationResult`."""
    rows = []
    for r in result.rows:
        detail = r.method + ("" if r.status != "unproven" else
                             f"; bound invalid at {len(r.invalid_frequency_hz)} band frequencies (unproven)")
        rows.append(SummaryRow(f"{prefix}{r.point} loop {r.loop}", r.margin_db, "dB", r.required_margin_db,
                               r.margin_db - r.required_margin_db, ">=",
                               f"{r.frequency_hz:.4g} Hz, {r.configuration}", r.passed, detail))
    return rows


def notch_condition_rows(design: NotchDesign, prefix: str = "") -> list[SummaryRow]:
    """Seed 001 III.B conditions of every path's filter: below the envelope (1), each section
    below 10 dB (3), the cascade below 0.01 dB (4); met within the designer's tolerance."""
    spec = design.spec
    tol = spec.tolerance_db
    rows = []
    for p in design.paths.values():
        v = p.condition_violations
        rows.append(SummaryRow(f"{prefix}{p.name} filter above its envelope", p.max_violation_db, "dB", 0.0,
                               -p.max_violation_db, "<=", f"{p.violation_frequency_hz:.4g} Hz",
                               v["envelope"][0] <= tol, f"{p.n_sections} sections; tolerance {tol:g} dB", digits=3))
        peak = float(np.max(p.section_peak_gain_db))
        rows.append(SummaryRow(f"{prefix}{p.name} largest section gain", peak, "dB", spec.max_section_gain_db,
                               spec.max_section_gain_db - peak, "<=",
                               f"section {int(np.argmax(p.section_peak_gain_db)) + 1}",
                               v["section"][0] <= tol, "bounce-back limit (condition 3)"))
        rows.append(SummaryRow(f"{prefix}{p.name} cascade gain", p.max_gain_db, "dB", spec.max_gain_db,
                               spec.max_gain_db - p.max_gain_db, "<=", "all frequencies",
                               v["amplification"][0] <= tol, "no amplification (condition 4)", digits=3))
    return rows


# ------------------------------------------------------------------ grids
def _db(x):
    with np.errstate(divide="ignore"):
        return 20 * np.log10(np.abs(x))


def _plot_grid(env, flt: Filter) -> np.ndarray:
    f = env.frequency_hz
    return np.unique(np.concatenate([np.geomspace(f[0], f[-1], 2000), f]))


# ------------------------------------------------------------------ tables
def _margin_table(result, prefix: str, label: str, caption: str) -> Table:
    """Every loop of ``result``; the margin and the result are :class:`Check` cells of
    :func:`loop_margin_rows` (the summary's function), so they are marked exactly as the summary."""
    checks = loop_margin_rows(result, prefix)
    rows = [(r.point, r.loop, r.worst_gain_db, Check(c), r.required_margin_db, r.frequency_hz, r.configuration,
             r.method, Check(c, "PASS" if c.passed else "FAIL") if r.status != "unproven" else "UNPROVEN")
            for r, c in zip(result.rows, checks, strict=True)]
    return Table(("point", "loop", "worst gain, dB", "margin, dB", "required, dB", "at, Hz", "configuration",
                  "method", "result"), rows, caption, label,
                 (None, None, "+.2f", ".2f", ".3g", ".4g", None, None, None))


def _phase_table(rows, outputs, label: str, caption: str) -> Table:
    return Table(("cost function", "weights", *outputs),
                 [(r.label, "[" + " ".join(f"{w:.3g}" for w in r.weights) + "]", *r.phase_lag_deg) for r in rows],
                 caption, label, (None, None, *([".3f"] * len(outputs))))


def _sections_table(design: NotchDesign) -> Table:
    rows: list[tuple[Any, ...]] = []
    groups: list[int] = []
    for p in design.paths.values():
        groups.append(len(rows))
        for k, prm in enumerate(p.parameters, 1):
            rows.append((p.name if k == 1 else None, k, prm["domain"], prm["wn_hz"], prm["zn"], prm["wd_hz"],
                         prm["zd"], float(p.section_peak_gain_db[k - 1])))
    return Table(("path", "section", "domain", "wn, Hz", "zeta_n", "wd, Hz", "zeta_d", "peak gain, dB"), rows,
                 "Notch sections (seed 001 section form; a digital section is the Tustin transform pre-warped at "
                 "its own wn and wd).", "notch-sections", (None, None, None, ".5g", ".5g", ".5g", ".5g", ".3f"), groups)


def _word_length_rows(design: NotchDesign, envs: dict):
    """float32 rounding of every path's sections: response change, stability, envelope excess."""
    rows = []
    for name, p in design.paths.items():
        env = envs[name]
        f = _plot_grid(env, p.filter)
        f32 = Filter(round_sections(list(p.filter.sections), "float32"))
        d_db = float(np.max(np.abs(_db(f32.response(f)) - _db(p.filter.response(f)))))
        dig = [s for s in f32.sections if s.domain == "z"]
        rmax = max((float(np.max(np.abs(s.poles()))) for s in dig), default=float("nan"))
        zone = env.gain_db_at(f) < -1e-9          # where the envelope applies (the designer's condition 1)
        rise = float(np.max((_db(f32.response(f)) - _db(p.filter.response(f)))[zone])) if zone.any() else 0.0
        excess = p.max_violation_db + max(rise, 0.0)   # the designer's excess, moved by at most the rounding
        lag32 = -math.degrees(np.angle(f32.response(np.array([design.spec.crossover_hz]))[0]))
        rows.append((name, p.n_sections, d_db, rmax, bool(f32.is_stable()), excess, lag32))
    return rows


# ------------------------------------------------------------------ the study
def run_aircraft_study(study, progress):
    """Run a ``kind = "aircraft"`` study; returns a :class:`~workbench.studies.common.StudyOutcome`."""
    s = study.settings
    data = read_sct(s.data)
    band = s.band_hz or data.structural_band_hz
    outputs = tuple(data.outputs)

    progress.note("aircraft: margins without notch filters")
    unfiltered = check_gain_stabilization(data, s.margin_db, band, None, "auto")

    problem = EnvelopeProblem.from_sct(data, margin_db=s.margin_db, band_hz=band, crossover_hz=s.crossover_hz,
                                       min_gain_db=s.min_gain_db, configurations=s.configurations, path=s.data)
    weights = np.asarray(s.weights if s.weights is not None else np.ones(len(outputs)))
    gains = None if s.variable_weight_gains is None else np.asarray(s.variable_weight_gains)
    envelopes = {}
    with progress.bar("aircraft: envelopes", 4) as bar:
        envelopes["weighted"] = weighted_envelopes(problem, weights)
        bar.advance()
        envelopes["variable_weights"] = variable_weight_envelopes(problem, gains)
        bar.advance()
        envelopes["minimax"] = minimax_envelopes(problem)
        bar.advance()
        rows = None if s.table_rows is None else [np.asarray(r) for r in s.table_rows]
        table = phase_table(problem, rows)
        bar.advance()
    for key in _ALLOCATIONS:
        r = envelopes[key].phase_rows[-1]
        table.append(type(r)(f"Study: {_ALLOCATION_LABEL[key]}", r.weights, r.phase_lag_deg))
    chosen_env = envelopes[s.design_on]

    spec = NotchSpec(crossover_hz=s.crossover_hz, sample_rate_hz=s.sample_rate_hz, analog_above_hz=s.analog_above_hz,
                     n_starts=s.starts, seed=study.seed)
    envs = {e.name: e for e in path_envelopes(chosen_env, spec.crossover_hz, outputs)}
    # the study of `workbench notch --sections auto` (seed 001 III.C, Fig. 6): nested designs with the
    # beam, the lag budget, the paths in parallel, and -- where N is the rule's -- the extension of a path
    # the rule has not frozen by max_sections
    auto = s.sections == "auto"
    extend_to = max(DEFAULT_EXTEND_TO, s.max_sections) if auto else None
    cap = f", extended up to {extend_to}" if extend_to else ""
    with progress.bar(f"aircraft: number-of-sections study (N = 1..{s.max_sections}{cap})",
                      len(s.study_paths) * s.max_sections) as bar:
        def advanced(path, design):
            if design.n_sections <= s.max_sections:
                bar.advance()
        sstudy = section_study([envs[name] for name in s.study_paths], s.max_sections, spec,
                               min_improvement_deg=s.min_improvement_deg, progress=advanced, extend_to=extend_to,
                               lag_budget=None if s.lag_budget is None else LagBudget(*s.lag_budget))
    study_designs = sstudy.designs
    wanted = {}
    for name in outputs:
        n = s.sections[name] if isinstance(s.sections, dict) else s.sections
        wanted[name] = int(sstudy.chosen[name] if n == "auto" else n)
    paths = {}
    extra = [n for n in outputs if not (n in study_designs and wanted[n] <= len(study_designs[n]))]
    with progress.bar("aircraft: notch designs", max(len(extra), 1)) as bar:
        for name in outputs:
            if name in extra:
                paths[name] = design_path(envs[name], wanted[name], spec)
                bar.advance()
            else:
                paths[name] = study_designs[name][wanted[name] - 1]
        if not extra:
            bar.advance()
    design = NotchDesign(paths, spec, str(s.data))

    progress.note("aircraft: margins with the notch filters")
    check = verify_margins(data, design.filters, s.margin_db, band)

    summary = []
    for key in _ALLOCATIONS:
        res = envelopes[key]
        bad = int(np.sum(~res.frequency_feasible))
        summary.append(SummaryRow(f"envelopes ({_ALLOCATION_LABEL[key]}): infeasible band frequencies", float(bad),
                                  "points", 0.0, float(-bad), "<=", f"{int(res.in_band.sum())} in-band points",
                                  bad == 0, f"largest lag {float(np.max(res.phase_lag_deg)):.3f} deg", digits=0))
    summary += notch_condition_rows(design)
    summary += loop_margin_rows(check.exact, "with filters, exact: ")
    summary += loop_margin_rows(check.bound, "with filters, bound: ")

    report = _report(study, s, data, band, unfiltered, envelopes, table, chosen_env, envs, design, sstudy, check,
                     spec, wanted, summary)
    return StudyOutcome(report, {"data": data, "unfiltered": unfiltered, "envelopes": envelopes, "phase_table": table,
                                 "design": design, "section_study": sstudy, "margins": check})


def _report(study, s, data, band, unfiltered, envelopes, table, chosen_env, envs, design, sstudy, check, spec,
            wanted, summary):
    outputs = tuple(data.outputs)
    sec1 = [Paragraph(f"SCT data set `{s.data.name}`: {data.title or 'untitled'}; inputs {', '.join(data.inputs)}, "
                      f"sensors {', '.join(outputs)}, {len(data.configurations)} configurations "
                      f"({', '.join(data.configurations)}), {data.frequency_hz.size} frequencies "
                      f"{data.frequency_hz[0]:g}-{data.frequency_hz[-1]:g} Hz. Loop u = -C F y, y = P u; each "
                      f"sensor and actuator loop broken in turn with the others closed; required margin "
                      f"{s.margin_db:g} dB (MIL-F-9490D) in {band[0]:g}-{band[1]:g} Hz."),
            Figure(plot_sct_responses(data, data.inputs[0]),
                   f"Responses from {data.inputs[0]} to every sensor, worst case over the configurations "
                   "(seed 001 Fig. 1 style).", "sct-responses"),
            _margin_table(unfiltered, "without filters: ", "margins-unfiltered", "Loop-at-a-time margins without "
                          "notch filters (exact where the data is complex, bound where magnitude-only).")]
    sec2 = [Paragraph("At every in-band frequency, the largest sensor-filter gains that keep every bounded "
                      "broken-loop gain (seed 001 Eqs. 1-2, n loops) below the requirement in every configuration "
                      "(a geometric program), collated into envelopes; the least phase lag at "
                      f"{s.crossover_hz:g} Hz that each envelope implies follows from Bode's gain-phase integral. "
                      f"Constant weights {numbers_text(envelopes['weighted'].weights, '.4g')}, variable weights "
                      "(seed 001 III.A.2) and the minimax allocation (least largest lag). The notch filters are "
                      f"designed to the **{_ALLOCATION_LABEL[s.design_on]}** envelopes (`envelopes.design_on`)."),
            Figure(plot_allocations(envelopes, _ALLOCATION_LABEL),
                   "Optimal attenuation envelopes of the three allocations.", "envelopes"),
            _phase_table(table, outputs, "bode-limits", f"Bode limits: least phase lag (deg) at {s.crossover_hz:g} Hz "
                         "in each sensor path for each cost function (seed 001 Table 1 layout; one path at a time, "
                         "then all ones, then the study's three allocations).")]
    cond = {r.name: r for r in notch_condition_rows(design)}
    design_rows = [(p.name, p.n_sections, p.phase_lag_deg, p.bode_limit_deg, p.excess_lag_deg,
                    Check(cond[f"{p.name} filter above its envelope"]), Check(cond[f"{p.name} cascade gain"]),
                    Check(cond[f"{p.name} largest section gain"]), "met" if p.feasible else "NOT MET")
                   for p in design.paths.values()]
    t = spec.sample_time_s
    sec3 = [Paragraph(f"Per path a cascade of second-order sections (seed 001 III.B) minimizing the lag at "
                      f"{spec.crossover_hz:g} Hz below the envelope, each section a notch (zeta_n < zeta_d), each "
                      f"below {spec.max_section_gain_db:g} dB, the cascade below {spec.max_gain_db:g} dB; digital "
                      f"sections at {spec.sample_rate_hz or 0:g} Hz (T = {t!r} s), analog from "
                      f"{spec.analog_above_hz:g} Hz. Sections per path: "
                      + ", ".join(f"{k} = {v}" for k, v in wanted.items())
                      + (" (rule of III.C where `notch.sections = \"auto\"`)." if s.sections == "auto" else ".")),
            Table(("path", "N", "lag, deg", "Bode limit, deg", "excess, deg", "above envelope, dB", "cascade max, dB",
                   "largest section, dB", "envelope"), design_rows, "Notch designs per sensor path (the three "
                  "condition columns are the summary's rows, marked \u2717 when not met; above envelope: the largest "
                  "excess of the cascade over the envelope where it requires attenuation, on the designer's "
                  "verification grid).", "notch-designs", (None, None, ".3f", ".3f", ".3f", None, None, None, None)),
            Figure(plot_filters_vs_envelopes(design, envs),
                   "Notch filters (solid) against the attenuation envelopes (black dashed), seed 001 Fig. 3 style; "
                   "digital filters are marked at the Nyquist frequency (shaded above it: their images).",
                   "filters-vs-envelopes"),
            Figure(plot_all_sections(design, envs), "Gain of every individual section, per path (seed 001 Fig. 4 "
                   "style).", "individual-sections"),
            _sections_table(design)]
    for name, p in design.paths.items():
        sec3.append(coefficient_table(p.filter, caption=f"Coefficients of the {name} notch filter as flown: "
                                      f"{len(p.filter.sections)} sections (digital at T = {t!r} s, analog in s). "
                                      "Descending powers; shortest decimals that round-trip to the IEEE doubles.",
                                      label=f"coefficients-{name.lower()}"))
    sec3.append(Table(("path", "N", "max change, dB", "max pole radius", "stable", "above envelope, dB",
                       "lag, deg"), _word_length_rows(design, envs),
                      "Finite word length: every path's sections rounded to float32 (largest change of the gain, "
                      "largest digital pole radius, lag at the crossover). Above envelope: the excess of the table "
                      "of notch designs plus the largest gain increase the rounding causes where the envelope "
                      "applies (an upper bound of the rounded filter's excess, same definition).",
                      "notch-word-length", (None, None, ".2e", ".9f", None, "+.4f", ".3f")))
    sec4 = [Paragraph("Every loop recomputed with the designed filters in the sensor paths (seed 001 Fig. 5): exact "
                      "from the complex data and by the n-loop magnitude bound."),
            Figure(plot_margins(check, unfiltered), "Broken-loop gain of every sensor and actuator loop, worst "
                   "configuration, with the notch filters: exact (solid) and bound (dotted); grey: without filters.",
                   "margins-vs-frequency"),
            _margin_table(check.exact, "with filters, exact: ", "margins-exact", "Margins with the notch filters, "
                          "exact."),
            _margin_table(check.bound, "with filters, bound: ", "margins-bound", "Margins with the notch filters, "
                          "magnitude bound (Eqs. 1-2).")]
    srows = []
    for row in sstudy.rows():
        srows.append((row["path"], row["n_sections"], row["phase_lag_deg"], row["bode_limit_deg"],
                      row["excess_lag_deg"], "yes" if row["feasible"] else "no",
                      "rule's N" if row["chosen"] else "", "flown" if wanted[row["path"]] == row["n_sections"] else ""))
    reconcile = []
    for name in sstudy.designs:
        ds, rule, flown = sstudy.designs[name], sstudy.chosen[name], wanted[name]
        lag_f = design.paths[name].phase_lag_deg
        if rule == flown:
            reconcile.append(f"**{name}**: the rule's N = {rule} is the N flown (Section 3).")
            continue
        why = ("`notch.sections` fixes it" if s.sections != "auto" else "the study file says so")
        lag_r = ds[rule - 1].phase_lag_deg if rule <= len(ds) else math.nan
        reconcile.append(f"**{name}**: the rule would take N = {rule} ({lag_r:.3f} deg at the crossover); the filters "
                         f"of Section 3 fly N = {flown} ({lag_f:.3f} deg), because {why}: {lag_f - lag_r:+.3f} deg "
                         f"of lag for {flown - rule:+d} section{'s' if abs(flown - rule) != 1 else ''}, every margin "
                         "of Section 4 is computed with the flown N.")
    for note in sstudy.notes():
        reconcile.append(note.replace("NOT FROZEN", "not frozen").replace("NOT reached", "not reached") + ".")
    budget = ("" if s.lag_budget is None else
              f" and whose lag is within the budget (Bode limit + max({s.lag_budget[0]:g} %, {s.lag_budget[1]:g} "
              "deg); a path that no N studied brings within it: the rule alone)")
    ext = sstudy.extend_to
    sec5 = [Paragraph(f"Each studied path designed with N = 1..{s.max_sections} sections, nested (the N design "
                      "starts from the best N - 1 designs plus one section)"
                      + (f", a path whose N the rule has not frozen there continued up to N = {ext}" if ext else "")
                      + "; the rule picks the smallest N at which one "
                      f"more section gains less than {s.min_improvement_deg:g} deg (seed 001 III.C){budget}."),
            Figure(plot_phase_lag_study(sstudy, wanted), "Phase lag at the crossover against the number of sections "
                   "(seed 001 Fig. 6 style); square: the N the rule picks, diamond: the N flown.",
                   "phase-lag-vs-sections"),
            *[Paragraph(t) for t in reconcile],
            Table(("path", "N", "lag, deg", "Bode limit, deg", "excess, deg", "envelope met", "rule", "flown"), srows,
                  "Number-of-sections study (rule's N: the N the rule of III.C picks among those studied; flown: "
                  "the N of the filters in Sections 3 and 4).", "section-study",
                  (None, None, ".3f", ".3f", ".3f", None, None, None))]
    sections = [Section("SCT data and margins without filters", sec1, label="sct"),
                Section("Attenuation envelopes and Bode limits", sec2, label="envelopes-section"),
                Section("Notch filters", sec3, label="notch"),
                Section("Margins with the notch filters", sec4, label="margins"),
                Section("Number of sections", sec5, label="sections-study"),
                _disk_section(data, design.filters, s.disk)]
    inputs = [InputFile.from_path(p, role, display_path(p))
              for p, role in ((study.path, "study"), (s.data, "SCT data"))]
    abstract = study.description or "Seed 001 aircraft study: envelopes, Bode limits, notch sections, margins."
    return Report(study.title, study.name, summary, sections, inputs, seed=study.seed, abstract=abstract,
                  findings=_findings(summary, s, unfiltered, check, design))


def _findings(summary, s, unfiltered, check, design) -> list:
    """With and without the filters, the smallest margins, every FAIL and near-miss explained."""
    def met(result):
        return sum(bool(r.passed) for r in result.rows), len(result.rows)

    u, e, b = met(unfiltered), met(check.exact), met(check.bound)
    lead = [f"Without notch filters {u[0]} of {u[1]} loops meet {s.margin_db:g} dB; with them {e[0]} of {e[1]} "
            f"(exact) and {b[0]} of {b[1]} (magnitude bound, seed 001 Eqs. 1-2)."]
    loops = sorted(loop_margin_rows(check.exact, "with filters, exact: ")
                   + loop_margin_rows(check.bound, "with filters, bound: "), key=lambda r: r.slack)
    lead.append("Smallest margins with the filters: " + "; ".join(
        f"{r.name} {r.value:.2f} dB at {r.where} ({r.slack:+.2f} dB)" for r in loops[:3]) + ".")
    unf = {f"{r.point} loop {r.loop}": r for r in unfiltered.rows}
    explain = {}
    for prefix, result in (("with filters, exact: ", check.exact), ("with filters, bound: ", check.bound)):
        for r in result.rows:
            u0 = unf.get(f"{r.point} loop {r.loop}")
            explain[f"{prefix}{r.point} loop {r.loop}"] = Explanation(
                f"{r.point} loop {r.loop}, configuration {r.configuration}, {r.frequency_hz:.4g} Hz",
                "" if u0 is None else f"without filters this loop's margin is {u0.margin_db:.2f} dB "
                f"({u0.configuration}, {u0.frequency_hz:.4g} Hz)",
                f"the notch filters of the sensor paths at {r.frequency_hz:.3g} Hz (`notch.sections`, the "
                f"`{s.design_on}` envelopes) and the SCT data of configuration {r.configuration}")
    for p in design.paths.values():
        for what in ("filter above its envelope", "largest section gain", "cascade gain"):
            explain[f"{p.name} {what}"] = Explanation(
                f"path {p.name}, {p.n_sections} sections",
                f"the lag-optimal cascade rides its constraint at {p.violation_frequency_hz:.4g} Hz",
                f"the `{s.design_on}` envelope of path {p.name} and `notch.sections`")
    return findings_blocks(summary, explain, lead=lead, closing=[COLOUR_NOTE])


def _disk_section(data, filters, disk):
    """Disk margins with the notch filters, loop-at-a-time and multiloop, at the study's skew and
    against its ``[disk]`` criteria (issue 21; informational)."""
    from workbench.core.disk_result import DiskCriteria
    from workbench.sct.disk import sct_disk_margins
    from workbench.studies.disk_section import disk_margin_section

    crit = DiskCriteria(disk.gain_margin_db, disk.phase_margin_deg)
    return disk_margin_section([sct_disk_margins(data, disk.skew, filters, multiloop=True, criteria=crit)],
                               "disk-margins", crit, title="Disk margins with the notch filters")

