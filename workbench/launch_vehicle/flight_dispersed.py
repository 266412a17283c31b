"""The whole-flight rate filter over dispersed vehicles: what one filter can reach, from the data.

:func:`~workbench.launch_vehicle.flight_design.design_for_flight` designs the rate filter to the
*nominal* vehicle at every analysed time; the study's acceptance rule is on the *dispersed*
vehicles (at least ``fraction`` of the cases meet each criterion, none unstable).  This module
asks, per dispersed flight time and per criterion that misses the rule, the question the design
loop asks of one failing margin (:func:`~workbench.launch_vehicle.rate_path.margin_box`), of every
case at once:

* :func:`dispersed_rate_path` splits every dispersed case's loop into its attitude and rate paths,
  ``L_i = A_i + R_i H`` (seed 000 Eq. 7; the filter multiplies the rate path only), on each case's
  own mode-resolving grid;
* :func:`reach_scan` multiplies the flown filter's response ``H0`` by each constant factor
  ``p = 10^(dg/20) e^(j dphi)`` of a grid and gives every case's slack of one criterion for each
  ``p`` (crossings refined on the model);
* :func:`dispersed_reach` reads off, per criterion that misses the rule, the fraction of cases
  meeting it for each ``p``, the best factor and the fraction there (also among the factors a base
  requirement set, seed 000 Table 1, allows), the slack of the rule's case there (the
  ``1 - fraction`` quantile), and a *witness*: two cases that no scanned factor serves both, or a
  case no factor serves.  A best fraction below the rule's means that no change of the filter
  response near that criterion's frequency, within the scanned ranges, meets the rule at that time:
  the cases of one flight time conflict, so a filter *schedule* (one filter per flight-time segment)
  cannot help either.  A best fraction at or above it is only an upper bound; the factor nearest to
  ``p = 1`` that may meet the rule is verified on every case, and only then is the criterion *alone*
  reachable (:func:`robust_rows` turns that factor into rows).  The model's assumption (a constant factor
  over the frequencies the margin depends on) is the one the design loop's cuts make; the spread
  of the criterion's frequency over the failing cases is reported with it;
* :func:`attitude_decided` names the gain-stabilized modes whose attitude path alone (the rate path
  removed, ``H = 0``) is within the dispersion's damping lift of the criterion: a rate filter meets
  their lightly damped cases only by cancelling the attitude path near the mode (``H`` near
  ``-A / R``), far from the flown response and outside the scan, so they are not scanned;
  :class:`DispersedCheck` runs the scan for several flight times after every design round and gives
  rows for chosen criteria (the ``dispersed`` hook of the design loop).

Rows from several criteria at once need not be jointly feasible: each criterion is scanned alone.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from workbench.core.filters import Filter
from workbench.launch_vehicle import _loop_kernels as loop_kernels
from workbench.launch_vehicle.autopilot import PDAutopilot
from workbench.launch_vehicle.dispersions import DispersionSet, acceptance, run_dispersion
from workbench.launch_vehicle.loop import open_loop
from workbench.launch_vehicle.margins import BatchMargins, Criteria, ModeSet, compute_margins
from workbench.launch_vehicle.rate_path import _gain_filter
from workbench.launch_vehicle.vehicle import FlightTime

__all__ = ["DispersedRatePath", "dispersed_rate_path", "reach_scan", "CriterionReach", "dispersed_reach",
           "robust_rows", "attitude_decided", "DispersedCheck", "time_conflicts", "GAINS_DB", "PHASES_DEG"]

GAINS_DB = np.arange(-3.0, 3.01, 0.5)          # the scanned constant changes of the filter response
PHASES_DEG = np.arange(-30.0, 30.1, 5.0)


@dataclass(frozen=True)
class DispersedRatePath:
    """``A_i`` and ``R_i`` of ``n`` dispersed cases of one flight time on grids ``frequency_hz [n, nf]``
    (and at 0 Hz / Nyquist: ``A_ends``, ``R_ends`` ``[n, 2]``)."""

    label: str
    frequency_hz: np.ndarray
    A: np.ndarray
    R: np.ndarray
    A_ends: np.ndarray
    R_ends: np.ndarray
    modes: ModeSet
    criteria: Criteria
    nyquist_hz: float | None
    loops: tuple = dataclasses.field(default=(), repr=False, compare=False)    # (L at H = 1, L at H = 2)

    @property
    def n(self) -> int:
        return self.A.shape[0]

    def margins(self, filt: Filter | None, p, cases=None, *, refine: bool = True) -> BatchMargins:
        """Margins of ``A_i + R_i H0 p_k`` for every factor ``p [m]`` and case ``i`` of ``cases``
        (default all): ``m * len(cases)`` results, factor-major (result ``k * len(cases) + j``);
        ``refine=False``: crossings and peaks interpolated on the grids (no model evaluation)."""
        p = np.atleast_1d(np.asarray(p, complex))
        idx = np.arange(self.n) if cases is None else np.asarray(cases, np.int64)
        ns, m = idx.size, p.size
        f = self.frequency_hz[idx]
        H0 = filt.response(f) if filt is not None else np.ones(f.shape, complex)
        ends = np.array([0.0, self.nyquist_hz or 0.0])
        E0 = filt.response(ends) if filt is not None else np.ones(2, complex)
        A, R = self.A[idx], self.R[idx]
        L = (A[None] + (R * H0)[None] * p[:, None, None]).reshape(m * ns, -1)
        Le = (self.A_ends[idx][None] + (self.R_ends[idx] * E0)[None] * p[:, None, None]).reshape(m * ns, 2)
        l1, l2 = self.loops

        def evaluate(case, freq):
            case, freq = np.asarray(case, np.int64), np.asarray(freq, float)
            shape = np.broadcast_shapes(case.shape, freq.shape)
            case, freq = np.broadcast_to(case, shape).ravel(), np.broadcast_to(freq, shape).ravel()
            i = idx[case % ns]
            L1, L2 = _evaluate(l1, i, freq), _evaluate(l2, i, freq)
            h = filt.response(freq) if filt is not None else 1.0
            return (2 * L1 - L2 + (L2 - L1) * h * p[case // ns]).reshape(shape)
        mo = self.modes
        modes = ModeSet(mo.names, mo.kinds, np.tile(mo.frequency_hz[idx], (m, 1)),
                        np.tile(mo.damping_ratio[idx], (m, 1)))
        return compute_margins(np.tile(f, (m, 1)), L, evaluate if refine else None, modes, self.criteria, L_dc=Le[:, 0],
                               L_nyquist=Le[:, 1] if self.nyquist_hz else None, nyquist_hz=self.nyquist_hz)


def _evaluate(loop, case, f) -> np.ndarray:
    """``loop`` at (case, f) pairs: compiled for any number of points when it can be."""
    if not loop.dense and loop_kernels.available():
        return loop_kernels.evaluate_modal(loop._kernel_data(), case, f)
    return loop.evaluate(case, f)


def dispersed_rate_path(ft: FlightTime, autopilot: PDAutopilot, criteria: Criteria, cases: DispersionSet, *,
                        points_per_decade: int = 100, points_per_mode: int = 24) -> DispersedRatePath:
    """``A_i``, ``R_i`` of the dispersed cases ``cases`` of ``ft`` with ``autopilot`` (its rate filter
    ignored; digital autopilots), each on its own mode-resolving grid."""
    ap = dataclasses.replace(autopilot, rate_filter=None)
    l1 = open_loop(ft, ap, cases.params, Kp=cases.Kp, Kd=cases.Kd, delay_s=cases.delay_s)
    l2 = open_loop(ft, dataclasses.replace(ap, rate_filter=_gain_filter(2.0, ap.sample_time_s)), cases.params,
                   Kp=cases.Kp, Kd=cases.Kd, delay_s=cases.delay_s)
    f = l1.grid(points_per_decade, points_per_mode)
    ny = l1.nyquist_hz
    ends = np.tile([0.0, ny or 0.0], (l1.nc, 1))
    L1, L2 = l1.evaluate_grid(f), l2.evaluate_grid(f)
    E1, E2 = l1.evaluate_grid(ends), l2.evaluate_grid(ends)
    R, Re = L2 - L1, E2 - E1
    names, kinds, fm, zm = l1.modes()
    return DispersedRatePath(ft.name, f, L1 - R, R, E1 - Re, Re, ModeSet(names, kinds, fm, zm), criteria, ny,
                             (l1, l2))


def _margin_frequency(bm: BatchMargins, name: str) -> np.ndarray:
    """Per case, the frequency (Hz) of criterion ``name`` (a mode: its peak)."""
    if name == "aero_gain_margin":
        return bm.aero_frequency_hz
    if name == "rigid_gain_margin":
        return bm.rigid_gm_frequency_hz
    if name == "rigid_phase_margin":
        return bm.rigid_pm_frequency_hz
    if name in bm.modes.names:
        return bm.mode_peak_frequency_hz[:, bm.modes.names.index(name)]
    return np.full(bm.aero_frequency_hz.shape, np.nan)


def reach_scan(drp: DispersedRatePath, filt: Filter | None, names, gains_db=GAINS_DB, phases_deg=PHASES_DEG,
               cases=None, *, chunk: int = 6_000) -> dict[str, np.ndarray]:
    """Slack of every criterion of ``names`` for every case of ``cases`` (default all) and every
    factor ``10^(g/20) e^(j phi)``: name -> ``[len(gains_db), len(phases_deg), len(cases)]``
    (``-inf`` where the margin is not found)."""
    G, P = np.meshgrid(np.asarray(gains_db, float), np.asarray(phases_deg, float), indexing="ij")
    p = (10 ** (G / 20) * np.exp(1j * np.radians(P))).ravel()
    idx = np.arange(drp.n) if cases is None else np.asarray(cases, np.int64)
    per = max(1, chunk // max(1, idx.size))
    out = {k: np.empty((p.size, idx.size)) for k in names}
    for k0 in range(0, p.size, per):
        sl = drp.margins(filt, p[k0:k0 + per], idx).margin_slack()
        for k in names:
            out[k][k0:k0 + per] = sl[k].reshape(-1, idx.size)
    return {k: np.where(np.isfinite(v), v, -np.inf).reshape(G.shape + (idx.size,)) for k, v in out.items()}


@dataclass(frozen=True)
class CriterionReach:
    """What constant changes of the filter response near one criterion's frequency reach over the
    dispersed cases of one flight time (:func:`dispersed_reach`).  Fractions are of all ``cases``;
    the scan ran on the cases that fail or nearly fail (the others are counted as meeting the
    criterion at every factor, so ``fraction_best`` is an upper bound)."""

    time_label: str
    criterion: str
    unit: str
    cases: int
    scanned_cases: int
    required_fraction: float
    fraction_now: float                 # the flown filter (p = 1)
    fraction_best: float                # the best factor of the scan (an upper bound, see above)
    gain_db: float                      # the best factor (the nearest to p = 1 among the best)
    phase_deg: float
    quantile_slack: float               # at the best factor: the slack of the rule's case (the 1 - fraction quantile)
    frequency_hz: tuple                 # the criterion's frequency over the cases failing now: min, median, max
    scanned: tuple                      # gain dB lo, hi; phase deg lo, hi
    witness: str = ""                   # two cases no factor serves both, or one no factor serves
    meets_rule: tuple = ()              # (gain lo, hi dB, phase lo, hi deg) of the factors that meet the rule
    rule_gain_db: float | None = None   # the factor nearest to p = 1 that meets the rule (within the base
                                        # rows when they bound it; None: none does)
    rule_phase_deg: float | None = None
    fraction_best_base: float | None = None     # the best factor the base rows allow at the median frequency
    base_bounds: str = ""               # the base rows there (absolute gain dB / phase deg of the flown filter)
    rule_cells: tuple = ()              # every scanned (gain dB, phase deg) that meets the rule (base rows aside)
    rule_candidates: tuple = ()         # the cells that may meet it within the base rows, nearest to p = 1 first
    fraction_rule: float | None = None  # the rule factor's fraction over ALL the cases (verified; None: no factor
                                        # tried met the rule on every case, and rule_gain_db is None)

    @property
    def reachable(self) -> bool:
        """A factor (within the base rows where they bound it) meets the rule, verified on every case."""
        return self.fraction_rule is not None and self.fraction_rule >= self.required_fraction

    @property
    def reachable_in_base(self) -> bool:
        return self.reachable

    @property
    def excluded(self) -> bool:
        """No scanned factor meets the rule: even the upper bound ``fraction_best`` is below it."""
        return _best_bound(self) < self.required_fraction

    @property
    def shortfall_pct(self) -> float:
        """Percentage points below the rule at the best factor (0 when reachable)."""
        return max(0.0, 100 * (self.required_fraction - self.fraction_best))

    def as_dict(self) -> dict:
        return {**dataclasses.asdict(self), "reachable": self.reachable, "excluded": self.excluded,
                "shortfall_pct": self.shortfall_pct}


def _best_bound(r: CriterionReach) -> float:
    """The upper bound of the best fraction (within the base rows where they bound it)."""
    return r.fraction_best if r.fraction_best_base is None else min(r.fraction_best, r.fraction_best_base)


def _describe(ok: np.ndarray, G: np.ndarray, P: np.ndarray) -> str:
    g, p = G[ok], P[ok]
    return f"gain {g.min():+.1f}..{g.max():+.1f} dB with phase {p.min():+.0f}..{p.max():+.0f} deg"


def _base_allowed(base, filt: Filter | None, f_m: float, G: np.ndarray, P: np.ndarray):
    """Which factors keep the flown filter inside the base rows at ``f_m`` (gain rows whose band holds
    it, phase rows within 3 %), and the rows' description; (None, "") when no row bounds it."""
    from workbench.core.requirements import continuous_phase_deg

    if base is None or filt is None or not math.isfinite(f_m):
        return None, ""
    h = complex(filt.response(np.array([f_m]))[0])
    g0, p0 = 20 * math.log10(abs(h)), float(continuous_phase_deg(filt.response, [f_m])[0])
    ok = np.ones(G.shape, bool)
    what = []
    for g in base.gain:
        if g.band_hz[0] <= f_m <= g.band_hz[1]:
            if g.min_db is not None:
                ok &= g0 + G >= g.min_db - 1e-9
            if g.max_db is not None:
                ok &= g0 + G <= g.max_db + 1e-9
            what.append(f"gain {'' if g.min_db is None else f'>= {g.min_db:g} '}"
                        f"{'' if g.max_db is None else f'<= {g.max_db:g} '}dB over {g.band_hz[0]:g}-{g.band_hz[1]:g} Hz"
                        f" ({g.rationale or 'base row'}; the flown filter has {g0:+.2f} dB there)")
    for ph in base.phase:
        if abs(ph.frequency_hz / f_m - 1) <= 0.03:
            if ph.min_deg is not None:
                ok &= p0 + P >= ph.min_deg - 1e-9
            if ph.max_deg is not None:
                ok &= p0 + P <= ph.max_deg + 1e-9
            what.append(f"phase at {ph.frequency_hz:g} Hz ({ph.rationale or 'base row'}; {p0:+.1f} deg now)")
    return (ok, "; ".join(what)) if what else (None, "")


def _reach(label, name, unit, slack0, f0, S, G, P, scanned, fraction, allowed=None) -> CriterionReach:
    n = slack0.size
    ok = S >= 0                                     # [ng, nph, ns]
    far = n - S.shape[2]                            # cases not scanned: counted as meeting it
    frac = (ok.sum(axis=2) + far) / n
    best = float(frac.max())
    dist = np.abs(G) + 0.2 * np.abs(P)
    cand = np.flatnonzero(np.isclose(frac.ravel(), best))
    a, b = np.unravel_index(int(cand[np.argmin(dist.ravel()[cand])]), G.shape)
    # the rule's case at the best factor: the (1 - fraction) quantile of every case's slack (unscanned: +inf)
    k = n - math.ceil(fraction * n - 1e-9)         # the case with exactly a fraction >= ``fraction`` at or above it
    col = np.sort(S[a, b])
    q = float(col[k]) if k < col.size else math.inf
    fail = slack0 < 0
    fr = f0[fail]
    fr = fr[np.isfinite(fr)]
    fq = (float(fr.min()), float(np.median(fr)), float(fr.max())) if fr.size else (math.nan,) * 3
    flat = ok.reshape(-1, ok.shape[2])             # [cells, ns]
    served = flat.any(axis=0)
    witness = ""
    if (~served).any():
        never = np.flatnonzero(~served)
        best_s = S.reshape(-1, ok.shape[2]).max(axis=0)
        witness = (f"{never.size} case(s) meet it with no scanned change, the furthest by "
                   f"{float(best_s[never].min()):+.2f} {unit} at best")
    else:
        F = flat.astype(np.float32)
        overlap = F.T @ F                           # [ns, ns] cells serving both
        ii, jj = np.nonzero(np.triu(overlap == 0))
        if ii.size:
            size = flat.sum(axis=0)
            kk = int(np.argmax(size[ii] + size[jj]))
            i, j = int(ii[kk]), int(jj[kk])
            witness = (f"two cases no single change serves: one meets it only at "
                       f"{_describe(flat[:, i].reshape(G.shape), G, P)}, the other only at "
                       f"{_describe(flat[:, j].reshape(G.shape), G, P)}")
    meets = frac >= fraction
    rule = ((float(G[meets].min()), float(G[meets].max()), float(P[meets].min()), float(P[meets].max()))
            if meets.any() else ())
    fb, bounds = None, ""
    pick = meets
    if allowed is not None:
        ok_b, bounds = allowed(fq[1])
        if ok_b is not None:
            fb = float(frac[ok_b].max()) if ok_b.any() else 0.0
            pick = meets & ok_b                 # the least change the base rows allow
    order = [int(i) for i in np.argsort(np.where(pick, dist, np.inf).ravel(), kind="stable") if pick.ravel()[i]]
    rule_cand = tuple((float(G.ravel()[i]), float(P.ravel()[i])) for i in order)
    cells = tuple((float(g), float(ph)) for g, ph in zip(G[meets], P[meets], strict=True))
    return CriterionReach(label, name, unit, n, int(S.shape[2]), fraction, float(np.mean(slack0 >= 0)), best,
                          float(G[a, b]), float(P[a, b]), q, fq, scanned, witness, rule, None, None, fb, bounds, cells,
                          rule_cand)


def _verified(drp: DispersedRatePath, filt: Filter | None, r: CriterionReach, tries: int) -> CriterionReach:
    """``r`` with its rule factor verified on every case: the first of ``r.rule_candidates`` (at most
    ``tries``) whose fraction over all the cases meets the rule (the scan's fractions count the
    unscanned cases as meeting it, an upper bound that cannot show a factor meets the rule)."""
    for g, ph in r.rule_candidates[:tries]:
        sl = drp.margins(filt, [10 ** (g / 20) * np.exp(1j * np.radians(ph))]).margin_slack()[r.criterion]
        frac = float(np.mean(np.isfinite(sl) & (sl >= 0)))
        if frac >= r.required_fraction:
            return dataclasses.replace(r, rule_gain_db=g, rule_phase_deg=ph, fraction_rule=frac)
    return r


def dispersed_reach(drp: DispersedRatePath, filt: Filter | None, fraction: float, *, names=None,
                    gains_db=GAINS_DB, phases_deg=PHASES_DEG, near: int = 40, base=None,
                    verify: int = 4) -> list[CriterionReach]:
    """For every criterion (of ``names``, default all but the delay margin) that fewer than
    ``fraction`` of ``drp``'s cases meet with ``filt``: :class:`CriterionReach` (module docstring).

    The scan runs on the cases that fail any of those criteria with ``filt`` and, per criterion,
    the ``near`` passing cases of least slack; the fractions count the other cases as meeting the
    criterion at every factor (an upper bound).  ``base`` (a :class:`~workbench.core.requirements.Requirements`
    on the flown filter, e.g. seed 000 Table 1): also the best fraction among the factors its rows
    allow at the criterion's median frequency (``fraction_best_base``).  The rule factor is then verified on
    every case (``verify``: the nearest candidates to ``p = 1`` tried, :attr:`CriterionReach.fraction_rule`), so
    ``reachable`` is shown, and ``excluded`` (the upper bound below the rule) is shown too; a criterion that is
    neither is open: the scan does not exclude it and no factor tried was verified."""
    bm0 = drp.margins(filt, [1.0])
    slack = bm0.margin_slack()
    names = [k for k in (names or slack) if k != "delay_margin"]
    short = [k for k in names if np.mean(slack[k] >= 0) < fraction]
    if not short:
        return []
    pick = set()
    for k in short:
        s = np.where(np.isfinite(slack[k]), slack[k], -np.inf)
        order = np.argsort(s)
        nfail = int(np.sum(s < 0))
        pick.update(order[:nfail + near].tolist())
    cases = np.array(sorted(pick), np.int64)
    gains_db, phases_deg = np.asarray(gains_db, float), np.asarray(phases_deg, float)
    S = reach_scan(drp, filt, short, gains_db, phases_deg, cases)
    G, P = np.meshgrid(gains_db, phases_deg, indexing="ij")
    scanned = (float(gains_db[0]), float(gains_db[-1]), float(phases_deg[0]), float(phases_deg[-1]))
    out = []
    for k in short:
        unit = "deg" if k == "rigid_phase_margin" else "dB"
        if k in bm0.modes.names and bm0.modes.kinds[bm0.modes.names.index(k)] == "slosh":
            unit = "dB or deg"
        s0 = np.where(np.isfinite(slack[k]), slack[k], -np.inf)
        r = _reach(drp.label, k, unit, s0, _margin_frequency(bm0, k), S[k], G, P, scanned, fraction,
                   lambda f_m: _base_allowed(base, filt, f_m, G, P))
        out.append(_verified(drp, filt, r, verify))
    return out


def robust_rows(reach, filt: Filter, row_type, cut: int = 0) -> list:
    """Rows on the flown filter ``filt`` from the reachable criteria of ``reach``: at the median
    frequency of the criterion over its failing cases, the filter's gain and phase moved by the
    factor nearest to ``p = 1`` that meets the rule (a gain row over the failing cases' frequency
    spread, a phase row at the median; each bound on the side the factor moved).  ``row_type``:
    :class:`~workbench.launch_vehicle.flight_design.Row`."""
    from workbench.core.requirements import continuous_phase_deg

    out = []
    for r in reach:
        if r.rule_gain_db is None or (r.rule_gain_db == 0 and r.rule_phase_deg == 0):
            continue
        lo_f, f_m, hi_f = r.frequency_hz
        if not math.isfinite(f_m):
            continue
        h = complex(filt.response(np.array([f_m]))[0])
        g0, p0 = 20 * math.log10(abs(h)), float(continuous_phase_deg(filt.response, [f_m])[0])
        why = (f"dispersed {cut}: {r.time_label} {r.criterion} met by {100 * r.fraction_now:.1f} % at "
               f"{f_m:.4g} Hz; {r.rule_gain_db:+.1f} dB, {r.rule_phase_deg:+.0f} deg meets "
               f"{100 * r.required_fraction:g} %")
        if r.rule_phase_deg:
            b = p0 + r.rule_phase_deg
            lo, hi = (b, None) if r.rule_phase_deg > 0 else (None, b)
            out.append(row_type("phase", lo, hi, frequency_hz=f_m, source="dispersed", criterion=r.criterion,
                                rationale=f"{why}: phase {'>=' if lo is not None else '<='} {b:.1f} deg"))
        if r.rule_gain_db:
            g = g0 + r.rule_gain_db
            lo, hi = (g, None) if r.rule_gain_db > 0 else (None, g)
            out.append(row_type("gain", lo, hi, band_hz=(lo_f / 1.03, hi_f * 1.03), source="dispersed",
                                criterion=r.criterion,
                                rationale=f"{why}: gain {'>=' if lo is not None else '<='} {g:.2f} dB"))
    return out


def attitude_decided(ft: FlightTime, autopilot: PDAutopilot, criteria: Criteria, damping_lo: float) -> list[str]:
    """The gain-stabilized modes whose attitude path alone (the rate path removed, ``H = 0``) peaks
    within ``20 log10(1 / damping_lo)`` dB of their criterion: the lowest damping scale of the
    dispersion raises a lightly damped peak by that much.  ``H = 0`` is not the best a rate filter can
    do (``H`` near ``-A / R`` cancels the attitude path near the mode), but such a filter is tens of dB
    from the flown response and outside the scan, so these modes are left out of it (the study's
    attitude-path paragraph states them)."""
    from workbench.launch_vehicle.rate_path import rate_path_loop

    bm = rate_path_loop(ft, autopilot, criteria).margins(None, [0.0])
    lift = 20 * math.log10(1 / damping_lo) if damping_lo > 0 else math.inf
    out = []
    for k, name in enumerate(bm.modes.names):
        peak = float(bm.mode_peak_gain_db[0, k])
        need = criteria.for_kind(bm.modes.kinds[k])[0]
        if math.isfinite(peak) and peak < 0 and -peak - need < lift:
            out.append(name)
    return out


class DispersedCheck:
    """The dispersed cases of several flight times, checked against the rule after a design round:
    ``check(filt, round) -> (info, rows, short)`` (the ``dispersed`` hook of
    :func:`~workbench.launch_vehicle.flight_design.design_for_flight`).

    ``times``: label -> ``(FlightTime, autopilot, Criteria, DispersionSet)``; the rate-path split of
    every case is built once.  ``info``: label -> ``(reach, attitude-decided modes)`` of ``filt``
    (:func:`dispersed_reach` on a 5 x 5 scan of ``+-gain_db``, ``+-phase_deg``; the modes the attitude
    path decides, :func:`attitude_decided`, are not scanned); ``rows``: :func:`robust_rows` of the
    criteria in ``row_criteria`` that can meet the rule alone (within ``base``); ``short``: how many
    scanned criteria miss the rule with ``filt``."""

    def __init__(self, times: dict, fraction: float, *, gain_db: float = 2.0, phase_deg: float = 20.0, base=None,
                 damping_lo: float = 0.5, row_criteria=(), row_type=None, near: int = 20):
        self.fraction, self.base, self.near = fraction, base, near
        self.gains = np.linspace(-gain_db, gain_db, 5)
        self.phases = np.linspace(-phase_deg, phase_deg, 5)
        self.row_criteria, self.row_type = tuple(row_criteria), row_type
        self.inputs = dict(times)
        self.flight_time_s = {label: float(v[0].flight_time_s) for label, v in times.items()}
        self.paths = {}
        self.skip = {}
        for label, (ft, ap, crit, cases) in times.items():
            self.paths[label] = dispersed_rate_path(ft, ap, crit, cases)
            self.skip[label] = attitude_decided(ft, ap, crit, damping_lo)

    def only(self, labels) -> DispersedCheck:
        """The same check restricted to the flight times ``labels`` (nothing recomputed)."""
        out = copy.copy(self)
        keep = list(labels)
        out.inputs = {k: self.inputs[k] for k in keep}
        out.flight_time_s = {k: self.flight_time_s[k] for k in keep}
        out.paths = {k: self.paths[k] for k in keep}
        out.skip = {k: self.skip[k] for k in keep}
        return out

    def acceptance(self, filt: Filter, labels=None) -> dict:
        """``{time: {criterion: fraction of the cases meeting it}}`` with ``filt`` on the rate path, on
        the true filtered loop of every case (:func:`~workbench.launch_vehicle.dispersions.run_dispersion`,
        the study's judge), the closed loop under ``"closed loop stable"``."""
        out = {}
        for label in (self.inputs if labels is None else labels):
            ft, ap, crit, cases = self.inputs[label]
            disp = run_dispersion(ft, autopilot=dataclasses.replace(ap, rate_filter=filt), criteria=crit, cases=cases)
            out[label] = {a["criterion"]: a["fraction"] for a in acceptance(disp, self.fraction)}
        return out

    def __call__(self, filt: Filter, round_index: int = 0) -> tuple[dict, list, int]:
        info = {}
        for label, drp in self.paths.items():
            names = [k for k in ("aero_gain_margin", "rigid_gain_margin", "rigid_phase_margin") + drp.modes.names
                     if k not in set(self.skip[label])]
            info[label] = (dispersed_reach(drp, filt, self.fraction, names=names, gains_db=self.gains,
                                           phases_deg=self.phases, near=self.near, base=self.base), self.skip[label])
        chosen = [r for reach, _ in info.values() for r in reach
                  if r.criterion in self.row_criteria and r.reachable_in_base]
        rows = robust_rows(chosen, filt, self.row_type, round_index) if chosen and self.row_type else []
        return info, rows, sum(len(reach) for reach, _ in info.values())


def time_conflicts(reach: dict, tolerance: float = 0.05) -> list[tuple]:
    """Pairs of criteria at *different* flight times that may each meet the rule (their ``rule_cells``,
    from the scan's upper bound, are not empty) whose median frequencies lie within ``tolerance``
    (relative) and that no common scanned change serves (their ``rule_cells`` are disjoint): one
    filter cannot serve both times there, a scheduled set could.  ``reach``: time label ->
    [CriterionReach]; returns ``(reach a, reach b)`` pairs."""
    items = [r for rs in reach.values() for r in rs if r.rule_cells]
    out = []
    for i, a in enumerate(items):
        for b in items[i + 1:]:
            if a.time_label == b.time_label:
                continue
            fa, fb = a.frequency_hz[1], b.frequency_hz[1]
            if math.isfinite(fa) and math.isfinite(fb) and abs(fa / fb - 1) <= tolerance \
                    and not set(a.rule_cells) & set(b.rule_cells):
                out.append((a, b))
    return out
