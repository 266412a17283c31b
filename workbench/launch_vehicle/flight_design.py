"""One rate-gyro bending filter for the whole flight: design, verify on the vehicle, cut, repeat.

Seed 000 designs the bending filter so that the *vehicle* is stable with margin; this module
closes that loop over every analysed flight time (issue 19):

1. **rows from the vehicle** (:func:`flight_rows`): at every time, from the rate-path model
   ``L = A + R H`` (:mod:`workbench.launch_vehicle.rate_path`) of the unfiltered loop --

   * a phase window at the phase-stabilized mode's coupled frequency (default
     ``bending_1``), and at that frequency moved by ``-+ frequency_uncertainty``: the
     constant filter phases that keep the mode's phase margin at least
     ``criterion + window_margin_deg``, the connected window that holds the Eq. 9 target
     (seed 000 Eq. 9, :func:`~workbench.launch_vehicle.autopilot.required_rate_filter`);
   * a gain-stabilization row per higher bending mode (its unfiltered peak + the criterion),
     one row per mode over the union of its bands along the flight, at the tightest bound;
   * the rigid-body phase budget at each time's crossover (``PM - criterion``);

   plus the base set (seed 000 Table 1's passband and stop-band rows).  Phase rows within
   ``merge_tolerance`` in frequency are merged (their intersection; a lag budget at the
   highest frequency of the group, where it is tightest).
2. **design** with the z-plane designer (goal attainment on the stop-band rows, hard
   phase rows), order ``auto`` (the lowest even order from ``orders`` whose design passes
   every row).  The designer normalizes the DC gain to 1 (seed 000 Eq. 3); the flown
   filter may carry a passband gain ``rate_gain_db`` (within the base set's passband rows),
   the rate-path gain the aero margin needs (see below): gain rows are given to the
   designer shifted by it, and every row is checked again on the flown filter.
3. **verify on the vehicle** (:func:`~workbench.launch_vehicle.flight_requirements.verify_on_vehicle`,
   ``compute_margins`` on the true filtered loop at every time: the judge).
4. **cut**: at every failing margin, the rate-path model says which constant change of the
   filter response (gain dB, phase deg) near that margin's frequency meets it with
   ``need_db`` / ``need_deg`` to spare (:func:`~workbench.launch_vehicle.rate_path.margin_box`);
   it becomes a row at that frequency (and, for a gain rise below the passband, a rise of
   ``rate_gain_db``).  Redesign, verify, repeat until every margin passes or ``max_rounds``.

With a ``dispersed`` check (:class:`~workbench.launch_vehicle.flight_dispersed.DispersedCheck`) every
round whose design meets its rows is also checked over dispersed vehicles, and the rows it returns
(the least change meeting the acceptance rule for chosen criteria) are cut with the nominal ones.

The result records every round: the rows added, the failing margins, the verdicts.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field, replace

import numpy as np

from workbench.bending_filter.design import FilterDesignResult, design_filter
from workbench.core.errors import ValidationError
from workbench.core.filters import Filter
from workbench.core.realization import round_sections
from workbench.core.requirements import (
    RequirementReport,
    Requirements,
    continuous_phase_deg,
    evaluate,
    parse_requirements,
)
from workbench.launch_vehicle.flight_requirements import (
    VehicleVerification,
    _base_autopilot,
    _eq9,
    _flight_time,
    _scaled_mode,
    analysis_times,
    verify_on_vehicle,
)
from workbench.launch_vehicle.margins import Criteria
from workbench.launch_vehicle.rate_path import RatePathLoop, margin_box, rate_path_loop
from workbench.launch_vehicle.vehicle import FlightTime, Vehicle

__all__ = ["Row", "flight_rows", "rows_requirements", "FlightDesign", "DesignRound", "design_for_flight",
           "scaled_filter"]


@dataclass(frozen=True)
class Row:
    """One requirement row on the flown rate filter: ``kind`` ``"phase"`` (``frequency_hz``,
    ``lo``/``hi`` deg) or ``"gain"`` (``band_hz``, ``lo``/``hi`` dB); ``weight`` > 0: a goal."""

    kind: str
    lo: float | None
    hi: float | None
    frequency_hz: float = math.nan
    band_hz: tuple[float, float] = (math.nan, math.nan)
    weight: float = 0.0
    rationale: str = ""
    source: str = ""            # base, eq9, gain_stab, rigid, cut, dispersed
    criterion: str = ""         # the margin a cut or dispersed row is for (e.g. "rigid_gain_margin")

    def as_dict(self, shift_db: float = 0.0) -> dict:
        if self.kind == "phase":
            d: dict = {"frequency_hz": float(self.frequency_hz)}
            keys = ("min_deg", "max_deg")
            lo, hi = self.lo, self.hi
        else:
            d = {"band_hz": [float(self.band_hz[0]), float(self.band_hz[1])]}
            keys = ("min_db", "max_db")
            lo = None if self.lo is None else self.lo - shift_db
            hi = None if self.hi is None else self.hi - shift_db
        if lo is not None:
            d[keys[0]] = float(lo)
        if hi is not None:
            d[keys[1]] = float(hi)
        d["weight"] = float(self.weight)
        d["rationale"] = self.rationale
        return d


def rows_requirements(rows, sample_time_s: float, *, name: str = "", order: int | None = None,
                      shift_db: float = 0.0, design: dict | None = None, source: str = "<flight rows>") -> Requirements:
    """The rows as a z-domain :class:`Requirements` (gain bounds shifted by ``-shift_db``).

    Rows derived from the vehicle can reach the Nyquist frequency (a gain-stabilization band around a
    mode near it, a cut at a margin's frequency there), where a discrete filter's response folds back:
    such a gain band is clipped to end at 0.999 of Nyquist (one wholly above keeps a band just below it),
    and its rationale says so.  A phase row is not moved (above Nyquist the phase is the folded
    frequency's, negated, so its bound would not carry over); one at or above Nyquist is refused.
    """
    rows = [_below_nyquist(r, 0.5 / float(sample_time_s)) for r in rows]
    meta: dict = {"name": name or "rate filter requirements", "domain": "z", "sample_time_s": float(sample_time_s)}
    if order is not None:
        meta["order"] = int(order)
    doc: dict = {"meta": meta, "phase": [r.as_dict() for r in rows if r.kind == "phase"],
                 "gain": [r.as_dict(shift_db) for r in rows if r.kind == "gain"]}
    if design:
        doc["design"] = dict(design)
    return parse_requirements(doc, source)


def _below_nyquist(row: Row, nyquist_hz: float) -> Row:
    top = 0.999 * nyquist_hz
    if row.kind == "phase":         # a discrete filter's phase above Nyquist is the fold's, negated: left as is
        return row
    lo, hi = row.band_hz
    if not hi >= top:
        return row
    band = (lo, top) if lo < 0.99 * nyquist_hz else (0.99 * nyquist_hz, top)
    return replace(row, band_hz=band, rationale=f"{row.rationale} (band {lo:.4g}..{hi:.4g} Hz clipped below the "
                                                 f"Nyquist frequency {nyquist_hz:.4g} Hz)")


def _base_rows(base: Requirements | None, drop_phase=()) -> list[Row]:
    if base is None:
        return []
    out = [Row("phase", p.min_deg, p.max_deg, frequency_hz=p.frequency_hz, weight=p.weight,
               rationale=f"base: {p.rationale}", source="base")
           for k, p in enumerate(base.phase) if k not in set(drop_phase)]
    out += [Row("gain", g.min_db, g.max_db, band_hz=(g.band_hz[0], g.band_hz[1]), weight=g.weight,
                rationale=f"base: {g.rationale}", source="base") for g in base.gain]
    return out


def _phase_window(rp: RatePathLoop, mode: str, target_deg: float, need_deg: float, step_deg: float = 2.5):
    """The connected window of constant filter phases (deg, around ``target_deg``) that keep
    ``mode``'s margin slack >= ``need_deg`` in the rate-path model, or None."""
    ph = np.arange(-180.0, 180.0, step_deg)
    slack = rp.margins(None, np.exp(1j * np.radians(target_deg + ph))).margin_slack()[mode]
    ok = np.isfinite(slack) & (slack >= need_deg)
    if not ok.any():
        return None
    # the connected run holding the point nearest the target (wrapping at +-180)
    start = int(np.argmin(np.where(ok, np.abs(ph), np.inf)))
    n = ph.size
    lo = hi = start
    while ok[(lo - 1) % n] and (start - lo) < n - 1:
        lo -= 1
    while ok[(hi + 1) % n] and (hi - lo) < n - 1:
        hi += 1
    return target_deg + ph[start] + (lo - start) * step_deg, target_deg + ph[start] + (hi - start) * step_deg


def _time_rows(ft: FlightTime, crit: Criteria, *, mode: str, phi_b_deg: float, u: float,
               window_margin_deg: float, eq9_windows: bool, rate_gain_db: float,
               rigid_need_deg: float, aero_need_db: float, rigid_hold_db: float | None) -> tuple[list[Row], dict]:
    label = ft.name
    rows: list[Row] = []
    ap = _base_autopilot(ft)
    p_req = crit.for_kind("bending")[1]
    for factor, what in ((1.0 - u, f"frequency -{u:.0%}"), (1.0, "nominal"), (1.0 + u, f"frequency +{u:.0%}")):
        if (u == 0 and factor != 1.0) or not eq9_windows:
            continue
        fv = ft if factor == 1.0 else _scaled_mode(ft, mode, factor)
        f_b, target = _eq9(fv, mode, phi_b_deg)
        rp = rate_path_loop(fv, ap, crit)
        win = _phase_window(rp, mode, target, p_req + window_margin_deg)
        if win is None:
            raise ValidationError(f"{label}: no constant rate-filter phase keeps {mode} {p_req + window_margin_deg:g} "
                                  f"deg from a critical line ({what})")
        rows.append(Row("phase", win[0], win[1], frequency_hz=f_b, source="eq9",
                        rationale=f"{label} {mode} ({what}): phase window {win[0]:.1f}..{win[1]:.1f} deg at "
                                  f"{f_b:.4g} Hz holds Eq. 9 target {target:.1f} deg; "
                                  f"margin >= {p_req + window_margin_deg:g} deg"))
    rp = rate_path_loop(ft, ap, crit)
    bm = rp.margins(None, [1.0])
    info = {"rate_path": rp}
    for k, name in enumerate(bm.modes.names):
        if bm.modes.kinds[k] != "bending" or name == mode:
            continue
        pk, f_pk = float(bm.mode_peak_gain_db[0, k]), float(bm.mode_peak_frequency_hz[0, k])
        need = pk + crit.for_kind("bending")[0]
        if not math.isfinite(pk) or need <= 0:
            continue
        rows.append(Row("gain", None, -need, band_hz=(f_pk / (1 + u), f_pk * (1 + u)), weight=1.0, source="gain_stab",
                        rationale=f"{label} {name}: unfiltered peak {pk:.2f} dB at {f_pk:.4g} Hz needs {need:.2f} dB "
                                  f"attenuation"))
    # the rigid-body phase budget: the largest constant lag at the flown passband gain that keeps
    # the rigid phase margin rigid_need_deg above its criterion, placed at that loop's crossover
    k_gain = 10 ** (rate_gain_db / 20)
    hold_db = rate_gain_db - (rigid_hold_db or 0.0)
    lags = np.arange(0.0, -60.1, -0.5)
    bl = rp.margins(None, 10 ** (hold_db / 20) * np.exp(1j * np.radians(lags)))
    slack = bl.rigid_phase_margin_deg - crit.rigid_phase_margin_deg
    ok = np.isfinite(slack) & (slack >= rigid_need_deg)
    if ok[0]:
        j = int(np.argmin(ok)) - 1 if not ok.all() else ok.size - 1
        f_c = float(bl.rigid_pm_frequency_hz[j])
        if rigid_hold_db is not None:
            rows.append(Row("gain", hold_db, None, band_hz=(f_c / 1.1, f_c * 1.1), source="rigid",
                            rationale=f"{label} rigid body: the gain at least {hold_db:+.2f} dB about the crossover"))
        rows.append(Row("phase", float(lags[j]), None, frequency_hz=f_c, source="rigid",
                        rationale=f"{label} rigid body: at {hold_db:+.2f} dB a lag of {-lags[j]:.1f} deg at the "
                                  f"crossover {f_c:.4g} Hz leaves {slack[j]:.2f} deg above the "
                                  f"{crit.rigid_phase_margin_deg:g} deg phase margin (unfiltered "
                                  f"{float(bm.rigid_phase_margin_deg[0]):.2f} deg)"))
    # the aero (gain-reduction) margin: the least constant lag at the flown passband gain that gives it
    # aero_need_db above its criterion, at that loop's aero crossing, with the gain held there
    lags = np.arange(0.0, -40.1, -0.5)
    ba = rp.margins(None, k_gain * np.exp(1j * np.radians(lags)))
    slack = ba.aero_gain_margin_db - crit.aero_gain_margin_db
    if np.isfinite(slack[0]) and slack[0] < aero_need_db:
        ok = np.isfinite(slack) & (slack >= aero_need_db)
        if ok.any():
            j = int(np.argmax(ok))
            f_a = float(ba.aero_frequency_hz[j])
            why = (f"{label} aero: at {rate_gain_db:+.2f} dB a lag of {-lags[j]:.1f} deg at the aero crossing "
                   f"{f_a:.4g} Hz gives {slack[j]:+.2f} dB above the {crit.aero_gain_margin_db:g} dB aero gain "
                   f"margin (none: {float(bm.aero_gain_margin_db[0]):.2f} dB)")
            rows.append(Row("phase", None, float(lags[j]), frequency_hz=f_a, source="aero", rationale=why))
            rows.append(Row("gain", rate_gain_db - 0.1, None, band_hz=(f_a / 1.25, f_a * 1.25), source="aero",
                            rationale=why + "; the gain held there"))
    return rows, info


def _merge_band(rows: list[Row], what: str) -> list[Row]:
    """Gain rows -> one row over the union of their bands at the tightest bounds."""
    if not rows:
        return []
    los = [r.lo for r in rows if r.lo is not None]
    his = [r.hi for r in rows if r.hi is not None]
    return [Row("gain", max(los) if los else None, min(his) if his else None,
                band_hz=(min(r.band_hz[0] for r in rows), max(r.band_hz[1] for r in rows)), source=rows[0].source,
                rationale=f"{what} ({len(rows)} times: {'; '.join(r.rationale.split(':')[0] for r in rows)})")]


def _merge_gain_stab(rows: list[Row]) -> list[Row]:
    """One row per mode: the union of its bands along the flight at the tightest bound."""
    by_mode: dict[str, list[Row]] = {}
    for r in rows:
        by_mode.setdefault(r.rationale.split(":")[0].split()[-1], []).append(r)
    out = []
    for name, rs in by_mode.items():
        hi = min(r.hi for r in rs if r.hi is not None)
        band = (min(r.band_hz[0] for r in rs), max(r.band_hz[1] for r in rs))
        worst = min(rs, key=lambda r: r.hi if r.hi is not None else math.inf)
        out.append(Row("gain", None, hi, band_hz=band, weight=1.0, source="gain_stab",
                       rationale=f"{name} gain stabilization along the flight ({len(rs)} times; tightest "
                                 f"{worst.rationale.split(':', 1)[1].strip()} at {worst.rationale.split()[0]})"))
    return out


def _merge_phase(rows: list[Row], tol: float) -> list[Row]:
    """Phase rows of one source within ``tol`` (relative) in frequency -> one row: the
    intersection of their bounds, at the highest frequency of the group for a lag budget
    (min only), at the lowest for a least lag (max only), else at their mean frequency."""
    out: list[Row] = []
    for src in dict.fromkeys(r.source for r in rows):
        group: list[Row] = []
        for r in sorted((r for r in rows if r.source == src), key=lambda r: r.frequency_hz) + [None]:
            if r is not None and group and r.frequency_hz <= group[0].frequency_hz * (1 + tol):
                group.append(r)
                continue
            if group:
                los = [g.lo for g in group if g.lo is not None]
                his = [g.hi for g in group if g.hi is not None]
                lo, hi = (max(los) if los else None), (min(his) if his else None)
                if lo is not None and hi is not None and lo > hi:      # no intersection: keep them apart
                    out += group
                else:
                    f = (group[-1].frequency_hz if hi is None else group[0].frequency_hz if lo is None
                         else float(np.mean([g.frequency_hz for g in group])))
                    why = group[0].rationale if len(group) == 1 else \
                        f"{len(group)} rows merged ({'; '.join(g.rationale for g in group)})"
                    out.append(Row("phase", lo, hi, frequency_hz=f, source=src, rationale=why))
            group = [r] if r is not None else []
    return out


def flight_rows(vehicle: Vehicle, times=None, *, base: Requirements | None = None, drop_base_phase=(),
                eq9_mode: str = "bending_1", phi_b_deg: float = -360.0, frequency_uncertainty: float = 0.1,
                window_margin_deg: float = 15.0, merge_tolerance: float = 0.02, eq9_windows: bool = False,
                rate_gain_db: float = 0.0, rigid_need_deg: float = 1.5, aero_need_db: float = 0.15,
                rigid_hold_db: float | None = None, criteria: Criteria | None = None) -> tuple[list[Row], dict]:
    """The vehicle-derived rows at every time (module docstring, step 1), merged, with the
    base set's rows (``drop_base_phase``: indices of base phase rows the derived ones replace).
    Returns (rows, {time label: rate-path loop of the unfiltered vehicle})."""
    times = analysis_times(vehicle) if times is None else list(times)
    derived: list[Row] = []
    loops = {}
    for label, t in times:
        ft = _flight_time(vehicle, label, t)
        crit = criteria or Criteria.from_mapping(ft.criteria, ft.source_path or "<vehicle>", "criteria")
        rows, info = _time_rows(ft, crit, mode=eq9_mode, phi_b_deg=phi_b_deg, u=frequency_uncertainty,
                                window_margin_deg=window_margin_deg, eq9_windows=eq9_windows,
                                rate_gain_db=rate_gain_db, rigid_need_deg=rigid_need_deg,
                                aero_need_db=aero_need_db, rigid_hold_db=rigid_hold_db)
        derived += rows
        loops[label] = info["rate_path"]
    gains = _merge_gain_stab([r for r in derived if r.source == "gain_stab"])
    gains += _merge_band([r for r in derived if r.source == "aero" and r.kind == "gain"],
                         "aero gain margin: the passband gain held at the aero crossings")
    gains += _merge_band([r for r in derived if r.source == "rigid" and r.kind == "gain"],
                         "rigid phase margin: the passband gain held about the crossovers")
    phases = _merge_phase([r for r in derived if r.kind == "phase"], merge_tolerance)
    return _base_rows(base, drop_base_phase) + phases + gains, loops


def scaled_filter(filt: Filter, gain_db: float, name: str | None = None) -> Filter:
    """``filt`` times ``10^(gain_db/20)`` (folded into its first section's numerator)."""
    if gain_db == 0:
        return filt
    s = list(filt.sections)
    s[0] = dataclasses.replace(s[0], num=s[0].num * 10 ** (gain_db / 20))
    return Filter(s, name=name or filt.name, metadata=dict(filt.metadata))


@dataclass(frozen=True)
class DesignRound:
    """One design-verify round: the order, rate gain, the flown filter's verdict on the rows
    and on the vehicle, and the cuts made after it."""

    index: int
    order: int
    rate_gain_db: float
    rows_passed: bool
    times_passed: int
    times: int
    failing: tuple[str, ...]        # "label: margin slack" of every failing margin
    cuts: tuple[str, ...]           # rationale of every row added
    seconds: float


@dataclass
class FlightDesign:
    """The outcome of :func:`design_for_flight`: the flown filter, its requirement set (rows on
    the flown filter), the design result (of the DC-normalized filter), the verification on the
    vehicle and the rounds."""

    filter: Filter
    requirements: Requirements
    rows: list[Row]
    rate_gain_db: float
    design: FilterDesignResult
    report: RequirementReport          # the flown filter on ``requirements`` (independent evaluation)
    verification: VehicleVerification
    rounds: list[DesignRound] = field(default_factory=list)
    unreachable: list[str] = field(default_factory=list)
    seconds: float = 0.0
    unfiltered_aero: dict = field(default_factory=dict)   # label -> (aero gain margin dB, Hz, criterion dB), no filter
    form: str = "fourth_order_sections"     # the flown realization (biquads when 4th-order sections miss in float32)
    dispersed: dict = field(default_factory=dict)   # time label -> [CriterionReach] (launch_vehicle.flight_dispersed)

    @property
    def passed(self) -> bool:
        """Every row passes on the flown filter and every margin at every analysed time."""
        return self.report.passed and self.verification.passed


def _margin_frequency(res, key: str) -> float | None:
    if key in res.margins:
        return res.margins[key]["frequency_hz"]
    for m in res.modes:
        if m["name"] == key:
            return m["peak_frequency_hz"]
    return None


def design_for_flight(vehicle: Vehicle, times=None, *, base: Requirements | None = None, drop_base_phase=(),
                      orders=(8, 10, 12), starts: int = 8, seed: int = 0, max_rounds: int = 8,
                      need_db: float = 0.2, need_deg: float = 1.5, rate_gain_db: float | None = None,
                      name: str = "", progress=None, extra_rows=(), dispersed=None, **row_options) -> FlightDesign:
    """Design one rate filter for every analysed time of ``vehicle`` (module docstring).

    Parameters
    ----------
    vehicle : Vehicle
        A trajectory vehicle (or named flight times).
    times : list of (label, s), optional
        Default :func:`~workbench.launch_vehicle.flight_requirements.analysis_times` (>= 20).
    base : Requirements, optional
        Rows every design keeps (seed 000 Table 1); its passband rows bound ``rate_gain_db``.
    drop_base_phase : sequence of int
        Base phase rows the derived ones replace.
    orders : sequence of int
        Even orders tried, lowest first (``auto``): the first whose design passes every row.
    starts, seed : int
        Multi-start of the designer.
    max_rounds : int
        Design-verify-cut rounds at most.
    need_db, need_deg : float
        Slack a cut asks for on a failing margin (dB, deg).
    rate_gain_db : float, optional
        The passband gain of the flown filter (dB); default the least ``max_db`` of the base
        set's two-sided (passband) gain rows less 0.1 dB, 0 without a base: at max-q the
        rate-path gain raises both the aero gain margin and the rigid phase margin.
    extra_rows : sequence of Row
        Rows added to the derived ones (e.g. from dispersed vehicles,
        :func:`~workbench.launch_vehicle.flight_dispersed.robust_rows`).
    dispersed : callable, optional
        ``dispersed(flown, round) -> (info, rows, short)`` after every round whose design meets its
        rows (e.g. :class:`~workbench.launch_vehicle.flight_dispersed.DispersedCheck`): ``rows`` are cut
        with the nominal ones (a dispersed requirement), ``short`` counts the criteria still missing
        the rule (fewer is better among designs that pass as many nominal times), ``info`` is kept
        as :attr:`FlightDesign.dispersed`.
    **row_options
        Those of :func:`flight_rows`.

    Returns
    -------
    FlightDesign
    """
    t_start = time.perf_counter()
    say = progress or (lambda msg: None)
    times = analysis_times(vehicle) if times is None else list(times)
    if rate_gain_db is None:
        caps = [g.max_db for g in (base.gain if base is not None else ()) if g.max_db is not None
                and g.min_db is not None]
        rate_gain_db = (min(caps) - 0.1) if caps else 0.0
    gain_db = float(rate_gain_db)
    rows, loops = flight_rows(vehicle, times, base=base, drop_base_phase=drop_base_phase, rate_gain_db=gain_db,
                              **row_options)
    rows = rows + list(extra_rows)
    sample = next(iter(loops.values())).sample_time_s
    aero = {}
    for lab, rp in loops.items():
        b0 = rp.margins(None, [1.0])
        aero[lab] = (float(b0.aero_gain_margin_db[0]), float(b0.aero_frequency_hz[0]), rp.criteria.aero_gain_margin_db)
    order_list = sorted(int(o) for o in orders)
    oi = 0
    rounds: list[DesignRound] = []
    unreachable: list[str] = []
    label_time = dict(times)
    best = None
    best_score: tuple = ()
    good_rows: list[Row] | None = None          # the rows of the last design that met every row
    last_cuts: list[list[Row]] = []
    for k in range(max_rounds):
        t0 = time.perf_counter()
        while True:
            req_d = rows_requirements(rows, sample, name=name, order=order_list[oi], shift_db=gain_db)
            res = design_filter(req_d, order_list[oi], starts, seed)
            if res.passed or oi == len(order_list) - 1:
                break
            oi += 1
        req = rows_requirements(rows, sample, name=name, order=order_list[oi])
        flown, form = _flown_form(res, gain_db, req, name or "whole-flight rate filter")
        report = evaluate(req, flown)
        if not report.passed and good_rows is not None:
            # the last cuts made the rows infeasible at every order: back to the rows that worked, with the
            # cut of the worst failing margin only (the others wait for the next round)
            rounds.append(DesignRound(k, order_list[oi], gain_db, False, 0, len(times), (),
                                      ("rows infeasible: rejected " + "; ".join(c.rationale for g in last_cuts
                                                                                 for c in g),),
                                      time.perf_counter() - t0))
            say(f"round {k}: order {order_list[oi]}: the cut rows are infeasible, back to the previous rows")
            if len(last_cuts) <= 1:
                break
            last_cuts = last_cuts[:1]
            rows = _replace_cuts(good_rows, last_cuts[0])
            continue
        ver = verify_on_vehicle(flown, vehicle, times)
        failing = []
        groups: list[list[Row]] = []
        placed: dict[str, list[float]] = {}
        candidates = []
        for tv, mres in zip(ver.times, ver.results, strict=True):
            for key, (val, unit, reqd, ok) in tv.margins.items():
                if not ok and key != "delay_margin":
                    failing.append(f"{tv.time_label}: {key} {val - reqd:+.2f}")
                    candidates.append(((val - reqd) / (5.0 if unit == "deg" else 1.0), tv, mres, key, val, unit,
                                       reqd))
        for _, tv, mres, key, val, unit, reqd in sorted(candidates, key=lambda c: c[0]):
            f_m = _margin_frequency(mres, key)
            if f_m is None or not math.isfinite(f_m):
                unreachable.append(f"round {k}: {tv.time_label} {key}: no frequency to place a row")
                continue
            if any(math.isclose(f_m, f, rel_tol=0.03) for f in placed.get(key, [])):
                continue        # the worst time of this margin near this frequency has its cut already
            need = need_deg if unit == "deg" else need_db
            mode = _mode_kind(mres, key)
            # a gain-stabilized mode is attenuated, never raised; a phase-stabilized one is moved in phase only
            gains = (np.arange(-4.0, 0.01, 0.25) if mode == "gain" else
                     np.zeros(1) if mode == "phase" else None)
            box = margin_box(_loop(loops, vehicle, tv.time_label, label_time), flown, key, need, gains_db=gains,
                             phases_deg=np.arange(-60.0, 60.1, 2.5) if gains is not None and gains.size == 1
                             else None)
            if box.gain_db is None:
                unreachable.append(f"round {k}: {tv.time_label} {key}: no constant change of the filter response "
                                   f"reaches {need:g} (best slack {box.slack:+.2f})")
                continue
            assert box.phase_deg is not None
            placed.setdefault(key, []).append(f_m)
            h = complex(flown.response(np.array([f_m]))[0])
            # the rows' phase is continuous from DC (the designer's and the evaluator's convention)
            g0, p0 = 20 * math.log10(abs(h)), float(continuous_phase_deg(flown.response, [f_m])[0])
            why = f"cut {k}: {tv.time_label} {key} {val - reqd:+.2f} at {f_m:.4g} Hz"
            group = []
            # the model point holds where the slack depends on the response: bound each coordinate on the side
            # that loses slack, at the model point (a coordinate the margin does not depend on stays free)
            if box.phase_sign:
                b = p0 + box.phase_deg
                lo, hi = (b, None) if box.phase_sign > 0 else (None, b)
                group.append(Row("phase", lo, hi, frequency_hz=f_m, source="cut", criterion=key,
                                 rationale=f"{why}: phase {'>=' if lo is not None else '<='} {b:.1f} deg"))
            if box.gain_sign:
                g = g0 + box.gain_db
                lo, hi = (g, None) if box.gain_sign > 0 else (None, g)
                group.append(Row("gain", lo, hi, band_hz=(f_m / 1.05, f_m * 1.05), source="cut",
                                 criterion=key,
                                 rationale=f"{why}: gain {'>=' if lo is not None else '<='} {g:.2f} dB"))
            if group:
                groups.append(group)
        d_info: dict = {}
        d_rows: list[Row] = []
        d_short = 0
        if dispersed is not None and report.passed:
            d_info, d_rows, d_short = dispersed(flown, k)
            if d_rows:
                groups.append(list(d_rows))
        cuts = [c for g in groups for c in g]
        rounds.append(DesignRound(k, order_list[oi], gain_db, report.passed, sum(t.passed for t in ver.times),
                                  len(ver.times), tuple(failing), tuple(c.rationale for c in cuts),
                                  time.perf_counter() - t0))
        verdict = "PASS" if report.passed else "FAIL"
        say(f"round {k}: order {order_list[oi]}, rate gain {gain_db:+.2f} dB, rows {verdict},"
            f" {rounds[-1].times_passed}/{len(ver.times)} times pass")
        cand = FlightDesign(flown, req, list(rows), gain_db, res, report, ver, rounds, unreachable,
                            unfiltered_aero=aero, form=form, dispersed=d_info)
        score = (report.passed, sum(t.passed for t in ver.times), -d_short)
        if best is None or score >= best_score:
            best, best_score = cand, score
        if report.passed and ver.passed and not d_rows:
            break
        if not cuts or (not report.passed and good_rows is None):
            break           # nothing to cut, or a design that misses its own rows: cuts from it would mislead
        if report.passed:
            good_rows = list(rows)
        last_cuts = groups
        rows = _replace_cuts(rows, cuts)
    assert best is not None
    best.seconds = time.perf_counter() - t_start
    return best


def _flown_form(res: FilterDesignResult, gain_db: float, req: Requirements, name: str) -> tuple[Filter, str]:
    """The flown filter: the design's 4th-order sections (as seed 000 flies its filter) times the
    passband gain, or its biquads when only those meet every row after float32 rounding (poles
    and zeros near z = 1, as the aero and rigid rows ask for, are sensitive in 4th-order sections)."""
    out = None
    for form in ("fourth_order_sections", "biquads"):
        secs = list(res.forms.get(form, ())) or list(res.filter.sections)
        flt = scaled_filter(Filter(secs, name=name, metadata=dict(res.filter.metadata)), gain_db, name=name)
        try:
            ok = evaluate(req, Filter(round_sections(list(flt.sections), "float32", keep_dc_gain=True))).passed
        except ValidationError:
            ok = False
        if out is None:
            out = (flt, form)
        if ok:
            return flt, form
    assert out is not None
    return out


def _mode_kind(res, key: str) -> str | None:
    """``"gain"``/``"phase"``: how mode ``key`` is stabilized in ``res`` (None: not a mode)."""
    for m in res.modes:
        if m["name"] == key:
            return "gain" if (m.get("peak_gain_db") is not None and m["peak_gain_db"] < 0) else "phase"
    return None


def _replace_cuts(rows: list[Row], cuts: list[Row]) -> list[Row]:
    """Add cuts; a cut at the frequency of an earlier cut of the same kind and side replaces it
    when tighter (the earlier one is dropped)."""
    out = list(rows)
    for c in cuts:
        f = c.frequency_hz if c.kind == "phase" else math.sqrt(c.band_hz[0] * c.band_hz[1])
        same = [r for r in out if r.source == c.source and r.kind == c.kind and (r.lo is None) == (c.lo is None)
                and math.isclose(f, r.frequency_hz if r.kind == "phase" else math.sqrt(r.band_hz[0] * r.band_hz[1]),
                                 rel_tol=0.03)]
        # a cut on the other side at that frequency came from an earlier filter: a contradiction drops it
        other = [r for r in out if r.source == c.source and r.kind == c.kind and (r.lo is None) != (c.lo is None)
                 and math.isclose(f, r.frequency_hz if r.kind == "phase" else math.sqrt(r.band_hz[0] * r.band_hz[1]),
                                  rel_tol=0.03)
                 and ((c.lo is not None and r.hi is not None and c.lo > r.hi)
                      or (c.hi is not None and r.lo is not None and c.hi < r.lo))]
        for r in other:
            out.remove(r)
        for r in same:
            out.remove(r)
            if c.lo is not None and r.lo is not None and r.lo > c.lo:
                c = dataclasses.replace(c, lo=r.lo, rationale=f"{c.rationale}; {r.rationale}")
            if c.hi is not None and r.hi is not None and r.hi < c.hi:
                c = dataclasses.replace(c, hi=r.hi, rationale=f"{c.rationale}; {r.rationale}")
        out.append(c)
    return out


def _loop(loops: dict, vehicle: Vehicle, label: str, label_time: dict) -> RatePathLoop:
    if label not in loops:
        ft = _flight_time(vehicle, label, label_time[label])
        crit = Criteria.from_mapping(ft.criteria, ft.source_path or "<vehicle>", "criteria")
        loops[label] = rate_path_loop(ft, _base_autopilot(ft), crit)
    return loops[label]
