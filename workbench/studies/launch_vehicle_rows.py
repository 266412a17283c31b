"""Summary rows and their explanations for the launch-vehicle study: the margins of one loop
(:func:`margin_rows`), the worst dispersed cases (:func:`dispersion_rows`), and why each row is what
it is and which input governs it (:func:`explanations`, for the report's findings).
"""

from __future__ import annotations

import math

import numpy as np

from workbench.launch_vehicle.dispersions import DispersionResult, DispersionSpec
from workbench.report import SummaryRow
from workbench.studies.findings import Explanation

__all__ = ["margin_rows", "dispersion_rows", "explanations", "finite", "MARGIN_LABEL"]

MARGIN_LABEL = {"aero_gain_margin": "aero gain margin", "rigid_gain_margin": "rigid gain margin",
                 "rigid_phase_margin": "rigid phase margin", "delay_margin": "delay margin"}


def finite(x) -> float:
    return math.inf if x is None else float(x)


def margin_rows(result, prefix: str) -> list[SummaryRow]:
    """Summary rows of one :class:`~workbench.launch_vehicle.result.MarginResult`: each classified margin,
    each mode, and the closed-loop verdict (unstable poles from the eigenvalues)."""
    rows = []
    for key, m in result.margins.items():
        v = finite(m["value"])
        where = "no such crossing (unlimited)" if m["frequency_hz"] is None else f"{m['frequency_hz']:.4g} Hz"
        rows.append(SummaryRow(f"{prefix}{MARGIN_LABEL.get(key, key)}", v, m["unit"], float(m["required"]),
                               v - float(m["required"]), ">=", where, bool(m["passed"]),
                               digits=3 if m["unit"] == "s" else 2))
    for m in result.modes:
        v = finite(m["margin"])
        rows.append(SummaryRow(f"{prefix}{m['name']} margin", v, m["unit"], float(m["required"]),
                               v - float(m["required"]), ">=",
                               f"peak {m['peak_gain_db']:.2f} dB at {m['peak_frequency_hz']:.4g} Hz",
                               bool(m["passed"]), f"{m['stabilization']}-stabilized"))
    st = result.stability
    z = int(st.get("closed_loop_unstable_poles", 0))
    rows.append(SummaryRow(f"{prefix}closed-loop unstable poles", float(z), "poles", 0.0, float(-z), "<=",
                           f"Nyquist P = {st.get('open_loop_unstable_poles')}, ccw W = "
                           f"{st.get('nyquist_encirclements_ccw')}, Z = {st.get('nyquist_unstable_poles')}",
                           z == 0, "eigenvalues of the sampled-data closed loop", digits=0))
    return rows


def dispersion_rows(disp: DispersionResult, prefix: str) -> list[SummaryRow]:
    """The worst dispersed case of every margin (value, requirement, which case) and the
    number of closed-loop unstable cases."""
    bm, crit = disp.margins, disp.margins.criteria
    rows = []
    scalar = {"aero_gain_margin": (bm.aero_gain_margin_db, "dB", crit.aero_gain_margin_db),
              "rigid_gain_margin": (bm.rigid_gain_margin_db, "dB", crit.rigid_gain_margin_db),
              "rigid_phase_margin": (bm.rigid_phase_margin_deg, "deg", crit.rigid_phase_margin_deg),
              "delay_margin": (bm.delay_margin_s, "s", crit.delay_margin_s)}
    for key, (vals, unit, req) in scalar.items():
        i = int(np.argmin(vals - req))
        rows.append(SummaryRow(f"{prefix}worst {MARGIN_LABEL[key]}", float(vals[i]), unit, float(req),
                               float(vals[i] - req), ">=", f"case {i} of {disp.cases.n}", None,
                               f"nominal {float(vals[0]):.4g} {unit}", digits=3 if unit == "s" else 2))
    slack = bm.mode_margin()
    greq, preq = bm.mode_required()
    for k, name in enumerate(bm.modes.names):
        i = int(np.argmin(slack[:, k]))
        phase_stab = bool(bm.mode_phase_stabilized[i, k])
        value = float(bm.mode_phase_margin_deg[i, k] if phase_stab else -bm.mode_peak_gain_db[i, k])
        req = float(preq[k] if phase_stab else greq[k])
        rows.append(SummaryRow(f"{prefix}worst {name} margin", value, "deg" if phase_stab else "dB", req,
                               float(slack[i, k]), ">=", f"case {i} of {disp.cases.n}", None,
                               f"{'phase' if phase_stab else 'gain'}-stabilized in that case"))
    st = disp.stability
    bad = int(np.sum(~st.stable))
    rows.append(SummaryRow(f"{prefix}closed-loop unstable cases", float(bad), "cases", 0.0, float(-bad), "<=",
                           f"of {disp.cases.n}", bad == 0,
                           f"Nyquist/eigenvalue disagreements: {int(np.sum(st.disagree))}, "
                           f"marginal cases: {int(np.sum(st.marginal))}", digits=0))
    return rows


_GOVERNS = {
    "aero gain margin": "the autopilot gains K_p, K_d and the aerodynamic normal-force slope at {t} ({vf}); "
                        "the low-frequency crossing they set",
    "rigid gain margin": "K_p, K_d at {t} ({vf}), the loop delay and the rate filter's gain near the crossing",
    "rigid phase margin": "K_d / K_p at {t} ({vf}), the loop delay and the rate filter's phase lag at the crossover",
    "delay margin": "the crossover frequency and phase margin at {t} ({vf}): K_p, K_d, the rate filter's lag",
    "closed-loop unstable poles": "every margin of {t}: the modes and gains of {vf} and the rate filter",
}


def explanations(vehicle, s, designs, names, chosen_name, filtered, dispersions, filter_at=None) -> dict:
    """Why each summary row is what it is and which input governs it (for the findings);
    ``filter_at(key, time label)``: the filter flown there (a schedule's segment filter), default
    ``designs[key].filter``."""
    vf = f"`{s.vehicle.name}`"
    out = {}
    source = {"table1": f"`{s.table1.name}`",
              "eq9": f"the derived set (`{s.table1.name}` with the study's `requirements.eq9` rows)"}
    for key, res in designs.items():
        for r in res.report.rows:
            rat = f" ({r.rationale})" if r.rationale else ""
            out[f"{names[key]}: {r.label} {r.bound_kind}"] = Explanation(
                why=f"the {res.order}th-order filter's {r.kind} there is {r.worst:.2f} {r.unit}, the design's "
                    f"best trade-off at gamma = {res.gamma:+.3f} against the other rows",
                governs=f"row {r.label}{rat} of {source.get(key, 'the requirement file')}, and the filter order "
                        "(`design.order`)")
    for t, per in filtered.items():
        chosen = filter_at(s.margins_filter, t) if filter_at else designs[s.margins_filter].filter
        res = per[chosen_name][0]
        ts = f"{t} (t = {vehicle.times[t].flight_time_s:g} s)"
        for key, m in res.margins.items():
            lab = MARGIN_LABEL.get(key, key)
            f = m["frequency_hz"]
            others = "; ".join(f"{'without a bending filter' if k == 'none' else 'with the ' + k} "
                               f"{finite(v[0].margins[key]['value']):.4g} {m['unit']}"
                               for k, v in per.items() if k != chosen_name)
            why = others
            if f:
                h = chosen.response(np.array([f]))[0]
                why += (f"; the {chosen_name} gives {20 * np.log10(abs(h)):+.2f} dB and "
                        f"{np.degrees(np.angle(h)):+.1f} deg at {f:.4g} Hz")
            out[f"{t}, {chosen_name}: {lab}"] = Explanation(
                f"{ts}, rigid body, at {f:.4g} Hz" if f else ts, why, _GOVERNS.get(lab, "").format(t=t, vf=vf))
        for m in res.modes:
            fpk = float(m["peak_frequency_hz"])
            g = float(20 * np.log10(max(abs(chosen.response(np.array([fpk]))[0]), 1e-300)))
            out[f"{t}, {chosen_name}: {m['name']} margin"] = Explanation(
                f"{ts}, mode {m['name']} ({m['frequency_hz']:.4g} Hz, damping {m['damping_ratio']:.4g}), "
                f"{m['stabilization']}-stabilized",
                f"the loop peaks at {m['peak_gain_db']:.2f} dB at {fpk:.4g} Hz, where the {chosen_name} gives "
                f"{g:+.2f} dB" + (f"; {float(m['required']) - finite(m['margin']):.2f} dB more attenuation there "
                                  "would meet it" if m["stabilization"] == "gain" and not m["passed"] else ""),
                f"mode {m['name']} of {t} in {vf} (frequency, damping, gyro slope) and the "
                f"{chosen_name}'s attenuation at {fpk:.3g} Hz (its requirement rows)")
        poles = res.stability.get("unstable_poles", [])
        out[f"{t}, {chosen_name}: closed-loop unstable poles"] = Explanation(
            ts, ", ".join(str(p) for p in poles[:3]), _GOVERNS["closed-loop unstable poles"].format(t=t, vf=vf))
    spec = DispersionSpec(**s.dispersion)
    for t, (disp, _, _) in dispersions.items():
        bm = disp.margins
        for r in dispersion_rows(disp, f"{t}, dispersed: "):
            if not r.where.startswith("case "):
                continue
            i = int(r.where.split()[1])
            fac = disp.case_factors(i)
            mode = r.name.split("worst ", 1)[1].rsplit(" margin", 1)[0]
            if mode in bm.modes.names:
                k = bm.modes.names.index(mode)
                kind = bm.modes.kinds[k]
                j = [n for n, kd in zip(bm.modes.names, bm.modes.kinds, strict=True) if kd == kind].index(mode)
                keys = (("slosh_frequency", "slosh_damping") if kind == "slosh" else
                        ("bending_frequency", "bending_slope", "bending_damping"))
                drawn = [f"{kk.split('_', 1)[1]} x{fac[kk][j]:.3f}" for kk in keys]
                ranges = {"bending_damping": "bending_damping_scale", "slosh_damping": "slosh_damping_scale"}
                gov = (f"mode {mode} of {t} in {vf} and the dispersion ranges ("
                       + ", ".join(f"`{ranges.get(kk, kk)}` = {getattr(spec, ranges.get(kk, kk))}" for kk in keys)
                       + ")")
            else:
                drawn = [f"normal-force slope x{fac['normal_force_slope']:.3f}"]
                gov = (f"the rigid-body loop of {t} in {vf} and the dispersion ranges (`normal_force_slope` = "
                       f"{spec.normal_force_slope:g}, `gain` = {spec.gain:g})")
            drawn += [f"K_p x{fac['Kp']:.3f}", f"K_d x{fac['Kd']:.3f}", f"delay +{fac['delay_added_s']:g} s"]
            out[r.name] = Explanation(f"{t} (t = {vehicle.times[t].flight_time_s:g} s), dispersed case {i} of "
                                      f"{disp.cases.n} (seed {disp.info.get('seed', '')})",
                                      f"that case drew {', '.join(drawn)} ({r.detail})", gov)
    return out
