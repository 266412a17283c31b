"""Margins of one vehicle or of a set of perturbed vehicles (dispersions), vectorized.

:func:`vehicle_margins` is the whole launch-vehicle check of one flight time:
the Eq. 7 open loop (seed 000) on a mode-resolving grid, every crossing,
classified margins against the criteria, and the closed-loop verdict from the
sampled-data eigenvalues, cross-checked against the Nyquist count
``Z = P - W`` (``P`` open-loop unstable poles, ``W`` counter-clockwise
encirclements of -1).

:func:`run_dispersion` does the same for ``n`` perturbed vehicles at once
(bending frequency and slope, damping, slosh, aerodynamics, gains, delay --
the frequency-domain Monte Carlo of docs/launch_vehicle_model.md 3.4): one batched model
assembly, one batched eigen-decomposition, one batched response, one batched
crossing search.  It reports the worst case of every margin with the case that
produced it and that case's perturbations.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from workbench.core.errors import ValidationError
from workbench.io.atomic import atomic_write_json
from workbench.io.numbers import finite_or_none as _num
from workbench.launch_vehicle.autopilot import PDAutopilot
from workbench.launch_vehicle.closed_loop import closed_loop_poles
from workbench.launch_vehicle.loop import LoopModel, open_loop
from workbench.launch_vehicle.margins import BatchMargins, Criteria, ModeSet, compute_margins
from workbench.launch_vehicle.model import nominal_parameters
from workbench.launch_vehicle.result import MarginResult
from workbench.launch_vehicle.vehicle import FlightTime
from workbench.launch_vehicle.verdict import Verdict, judge

__all__ = ["MARGINAL_RATE_PER_S", "StabilityCheck", "analyze_loop", "vehicle_margins", "DispersionSpec",
           "DispersionSet", "sample_dispersions", "case_factors", "dispersion_from_factors", "DispersionResult",
           "run_dispersion", "acceptance"]


MARGINAL_RATE_PER_S = 1e-4
"""A closed loop is *marginal* when a closed-loop pole lies within this growth/decay
rate of the stability boundary (1/s: ``|ln|z|| / T`` digital, ``|Re s|`` analog), a
time constant of three hours: neither verdict means anything over a flight, and the
Nyquist curve then passes -1 so closely (a delay margin of ~1e-5 s) that a frequency
grid cannot resolve it, so the Nyquist count may disagree with the eigenvalues."""


@dataclass
class StabilityCheck:
    """Closed-loop verdicts per case ``[nc]``: eigenvalues and Nyquist, which must agree
    except in *marginal* cases (a closed-loop pole within :data:`MARGINAL_RATE_PER_S` of
    the boundary), which are reported as such; the verdict there is the eigenvalues'."""

    open_loop_unstable: np.ndarray      # P
    hidden_unstable: np.ndarray         # unstable plant poles the loop cannot see
    encirclements_ccw: np.ndarray       # W from the crossings
    winding_ccw: np.ndarray             # W from the unwrapped angle of 1 + L (independent)
    eig_unstable: np.ndarray            # closed-loop eigenvalues outside the stability region
    max_pole: np.ndarray                # max |z| (digital) or max Re s (analog)
    boundary_rate_per_s: np.ndarray     # distance of the nearest closed-loop pole to the boundary, 1/s
    pole_case: np.ndarray = None  # type: ignore[assignment]        # [K] the unstable closed-loop poles: case index
    pole_s: np.ndarray = None  # type: ignore[assignment]           # [K] and s-plane value, rad/s (digital: ln z / T)

    @property
    def marginal(self) -> np.ndarray:
        """A closed-loop pole (practically) on the stability boundary."""
        return self.boundary_rate_per_s < MARGINAL_RATE_PER_S

    @property
    def disagree(self) -> np.ndarray:
        """Nyquist count and eigenvalues disagree in a case that is *not* marginal (a defect)."""
        return ~self.agree & ~self.marginal

    @property
    def nyquist_unstable(self) -> np.ndarray:
        return self.open_loop_unstable + self.hidden_unstable - self.encirclements_ccw

    @property
    def stable(self) -> np.ndarray:
        return self.eig_unstable == 0

    @property
    def agree(self) -> np.ndarray:
        return self.nyquist_unstable == self.eig_unstable

    def verdict(self, bm: BatchMargins) -> Verdict:
        """The verdict of every case (:func:`workbench.launch_vehicle.verdict.judge` on these eigenvalues)."""
        return judge(bm, pole_case=self.pole_case, pole_s=self.pole_s, stable=self.stable,
                     nyquist_unstable=self.nyquist_unstable, marginal=self.marginal)

    def case(self, i: int, digital: bool) -> dict:
        return {"closed_loop_stable": bool(self.stable[i]),
                "closed_loop_unstable_poles": int(self.eig_unstable[i]),
                ("max_closed_loop_pole_magnitude" if digital else "max_closed_loop_pole_real_part_per_s"):
                    float(self.max_pole[i]),
                "open_loop_unstable_poles": int(self.open_loop_unstable[i]),
                "hidden_unstable_poles": int(self.hidden_unstable[i]),
                "nyquist_encirclements_ccw": int(self.encirclements_ccw[i]),
                "nyquist_unstable_poles": int(self.nyquist_unstable[i]),
                "nyquist_agrees_with_eigenvalues": bool(self.agree[i]),
                "marginal": bool(self.marginal[i]),
                "nearest_pole_to_boundary_per_s": float(self.boundary_rate_per_s[i])}


def analyze_loop(loop: LoopModel, criteria: Criteria, *, points_per_decade: int = 100,
                 points_per_mode: int = 24) -> tuple[BatchMargins, StabilityCheck, np.ndarray, np.ndarray]:
    """Margins and stability of every case of a loop -> (margins, stability, grid, L)."""
    f = loop.grid(points_per_decade, points_per_mode)
    nc = loop.nc
    # the grid plus 0 Hz and (digital) the Nyquist frequency, in one evaluation
    ends = [np.zeros((nc, 1))] + ([np.full((nc, 1), loop.nyquist_hz)] if loop.digital else [])
    Lx = loop.evaluate_grid(np.concatenate([f] + ends, axis=1))
    L = Lx[:, :f.shape[1]]
    L_dc, L_ny = Lx[:, f.shape[1]], (Lx[:, f.shape[1] + 1] if loop.digital else None)
    names, kinds, fm, zm = loop.modes()
    modes = ModeSet(names, kinds, fm, zm)
    bm = compute_margins(f, L, loop.evaluate, modes, criteria, L_dc=L_dc, L_nyquist=L_ny,
                         nyquist_hz=loop.nyquist_hz, continuous_time=not loop.digital, refine=loop.refiner())
    P, hidden = loop.open_loop_unstable_poles()
    eig = closed_loop_poles(loop)                 # NaN-padded rows
    amax, amin = (np.nanmax, np.nanmin) if np.isnan(eig).any() else (np.max, np.min)
    with np.errstate(divide="ignore", invalid="ignore"):
        if loop.digital:
            mag = np.abs(eig)
            bad = mag >= 1.0
            unstable, mx = bad.sum(axis=1), amax(mag, axis=1)
            rate = amin(np.abs(np.log(mag)), axis=1) / loop.T
        else:
            bad = eig.real >= 0.0
            unstable, mx = bad.sum(axis=1), amax(eig.real, axis=1)
            rate = amin(np.abs(eig.real), axis=1)
    pole_case, col = np.nonzero(bad)
    pole_s = eig[pole_case, col]
    if loop.digital:            # the s-plane equivalent ln z / T (|Im| up to the Nyquist frequency)
        pole_s = np.log(pole_s.astype(complex)) / loop.T
    cr = bm.crossings
    inner = cr.endpoint == 0            # the refined crossings as extra samples of the curve
    L_cr = 10 ** (cr.gain_db[inner] / 20) * np.exp(1j * np.radians(cr.phase_deg[inner]))
    wind = loop.winding_ccw(f, L, L_dc, L_ny, extra=(cr.case[inner], cr.frequency_hz[inner], L_cr))
    st = StabilityCheck(P, hidden, bm.encirclements_ccw, wind, unstable, mx, rate, pole_case, pole_s)
    return bm, st, f, L


def vehicle_margins(ft: FlightTime, autopilot: PDAutopilot | None = None, criteria: Criteria | None = None,
                    **grid) -> tuple[MarginResult, LoopModel, np.ndarray]:
    """Every margin of one flight time's autopilot loop (seed 000 Eq. 7), classified and judged.

    Parameters
    ----------
    ft : FlightTime
        One flight time of a vehicle file (:func:`workbench.read_vehicle`, then ``.time(name)``).
    autopilot : PDAutopilot, optional
        The PD autopilot with its filters; default: the flight time's own gains (``Kp``
        in rad/rad, ``Kd`` in s), sample time (s) and loop delay (s), without filters.
    criteria : Criteria, optional
        The margin criteria (dB, deg, s); default: the file's ``[criteria]`` table
        (missing keys: the defaults of :class:`~workbench.launch_vehicle.margins.Criteria`,
        after NASA SP-8036).
    **grid
        Frequency-grid options of :func:`analyze_loop` (``points_per_decade``, ...).

    Returns
    -------
    result : MarginResult
        Every gain and phase crossing, the aero/rigid/slosh/bending margins against the
        criteria and the closed-loop verdict (sampled-data eigenvalues checked against the
        Nyquist count); ``result.passed`` is the verdict.
    loop : LoopModel
        The open loop, broken at the actuator command (``1 + L`` convention).
    grid_hz : numpy.ndarray
        The frequencies (Hz) the crossings were searched on.

    References
    ----------
    seed 000 [Orr] Eq. 7 (the loop) and section 3 (criteria); [SP-8036]; docs/references.md.

    Examples
    --------
    >>> import workbench
    >>> from workbench.io.resources import model_path
    >>> ft = workbench.read_vehicle(model_path("vehicles/large_booster_seed000.toml")).time("max_q")
    >>> result, loop, grid_hz = workbench.vehicle_margins(ft)
    >>> print(result.table())  # doctest: +SKIP
    """
    crit = criteria or Criteria.from_mapping(ft.criteria, ft.source_path or "<vehicle>",
                                             f"times.{ft.name}.criteria")
    loop = open_loop(ft, autopilot)
    bm, st, f, _ = analyze_loop(loop, crit, **grid)
    res = MarginResult.from_batch(bm, 0, st.verdict(bm))
    ap = loop.autopilot
    res.stability = {**st.case(0, loop.digital), **res.stability}
    res.info = {"vehicle": ft.vehicle_name, "flight_time": ft.name, "flight_time_s": ft.flight_time_s,
                "sample_time_s": ap.sample_time_s, "loop_delay_s": ap.delay_s, "Kp": ap.Kp, "Kd_s": ap.Kd_s,
                "attitude_sensor": ap.attitude_sensor, "rate_weights": ap.rate_weights,
                "attitude_filter": ap.attitude_filter.name if ap.attitude_filter else None,
                "rate_filter": ap.rate_filter.name if ap.rate_filter else None,
                "discretization": list(ap.discretization),
                "grid_points": int(1 + np.count_nonzero(f[0, 1:] != f[0, :-1])), **res.info}     # distinct points
    return res, loop, f[0]


# ------------------------------------------------------------------ dispersions
@dataclass(frozen=True)
class DispersionSpec:
    """Uniform dispersions (half-ranges are fractions of the nominal value).

    ``bending_damping_scale`` and ``slosh_damping_scale`` are (low, high)
    multipliers of the nominal damping; ``delay_added_s`` (low, high) seconds added
    to the loop delay, or ``delay_choices_s`` a list of added delays to draw from.
    Case 0 is always the nominal vehicle.
    """

    bending_frequency: float = 0.10
    bending_slope: float = 0.20
    bending_damping_scale: tuple[float, float] = (0.5, 1.0)
    slosh_frequency: float = 0.10
    slosh_damping_scale: tuple[float, float] = (0.5, 2.0)
    normal_force_slope: float = 0.10
    gain: float = 0.10
    delay_added_s: tuple[float, float] = (0.0, 0.0)
    delay_choices_s: tuple[float, ...] | None = None


@dataclass
class DispersionSet:
    """``n`` perturbed vehicles: batched plant parameters, gains and delays, and the
    random factors that made them (``factors``: name -> ``[n]`` or ``[n, k]``)."""

    params: dict
    Kp: np.ndarray
    Kd: np.ndarray
    delay_s: np.ndarray
    factors: dict

    @property
    def n(self) -> int:
        return self.Kp.size


def sample_dispersions(ft: FlightTime, spec: DispersionSpec, n: int, seed: int = 0,
                       autopilot: PDAutopilot | None = None) -> DispersionSet:
    """Draw ``n`` cases (case 0 nominal) from ``spec``, reproducibly from ``seed``."""
    if n < 1:
        raise ValidationError("sample_dispersions: n must be >= 1")
    rng = np.random.default_rng(seed)
    nb, ns = len(ft.bending), len(ft.slosh)

    def sym(half, shape):
        x = 1.0 + rng.uniform(-half, half, size=(n,) + shape)
        x[0] = 1.0
        return x

    def rng_scale(lohi, shape):
        x = rng.uniform(lohi[0], lohi[1], size=(n,) + shape)
        x[0] = 1.0
        return x
    fac = {"bending_frequency": sym(spec.bending_frequency, (nb,)),
           "bending_slope": sym(spec.bending_slope, (nb,)),
           "bending_damping": rng_scale(spec.bending_damping_scale, (nb,)),
           "slosh_frequency": sym(spec.slosh_frequency, (ns,)),
           "slosh_damping": rng_scale(spec.slosh_damping_scale, (ns,)),
           "normal_force_slope": sym(spec.normal_force_slope, ()),
           "Kp": sym(spec.gain, ()), "Kd": sym(spec.gain, ())}
    if spec.delay_choices_s is not None:
        added = rng.choice(np.asarray(spec.delay_choices_s, float), size=n)
    else:
        added = rng.uniform(spec.delay_added_s[0], spec.delay_added_s[1], size=n)
    added[0] = 0.0
    fac["delay_added_s"] = added
    return dispersion_from_factors(ft, fac, autopilot)


def case_factors(spec: DispersionSpec, nb: int, ns: int, seed: int, cases) -> dict:
    """The random factors of the cases ``cases`` (indices), each drawn from its own generator,
    ``numpy.random.SeedSequence(seed, spawn_key=(case,))``: a case's factors depend on
    ``(seed, case)`` only, never on which other cases are drawn with it.  Case 0 is the
    nominal vehicle.  Same factors and ranges as :func:`sample_dispersions` (a different
    stream: ``nb`` bending and ``ns`` slosh modes, one uniform draw per factor in the
    order bending frequency, slope, damping, slosh frequency, damping, normal-force
    slope, Kp, Kd, delay)."""
    cases = np.asarray(cases, np.int64).ravel()
    width = 3 * nb + 2 * ns + 4
    u = np.empty((cases.size, width))
    for r, c in enumerate(cases.tolist()):
        u[r] = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(c,))).random(width)
    cols = iter(np.split(u, np.cumsum([nb, nb, nb, ns, ns, 1, 1, 1]), axis=1))

    def between(lo, hi, x):
        return lo + (hi - lo) * x
    fac = {"bending_frequency": between(1 - spec.bending_frequency, 1 + spec.bending_frequency, next(cols)),
           "bending_slope": between(1 - spec.bending_slope, 1 + spec.bending_slope, next(cols)),
           "bending_damping": between(*spec.bending_damping_scale, next(cols)),
           "slosh_frequency": between(1 - spec.slosh_frequency, 1 + spec.slosh_frequency, next(cols)),
           "slosh_damping": between(*spec.slosh_damping_scale, next(cols)),
           "normal_force_slope": between(1 - spec.normal_force_slope, 1 + spec.normal_force_slope, next(cols))[:, 0],
           "Kp": between(1 - spec.gain, 1 + spec.gain, next(cols))[:, 0],
           "Kd": between(1 - spec.gain, 1 + spec.gain, next(cols))[:, 0]}
    x = next(cols)[:, 0]
    if spec.delay_choices_s is not None:
        choices = np.asarray(spec.delay_choices_s, float)
        fac["delay_added_s"] = choices[np.minimum((x * choices.size).astype(np.int64), choices.size - 1)]
    else:
        fac["delay_added_s"] = between(*spec.delay_added_s, x)
    nominal = cases == 0
    for k, v in fac.items():
        v[nominal] = 0.0 if k == "delay_added_s" else 1.0
    return fac


def dispersion_from_factors(ft: FlightTime, fac: dict, autopilot: PDAutopilot | None = None) -> DispersionSet:
    """The perturbed vehicles of ``fac`` (as drawn by :func:`sample_dispersions` or
    :func:`case_factors`) around ``ft`` and its autopilot."""
    ap = autopilot or PDAutopilot.from_flight_time(ft)
    p0 = nominal_parameters(ft)
    p = dict(p0)
    p["bending_frequency_rad_s"] = p0["bending_frequency_rad_s"] * fac["bending_frequency"]
    p["slope_sensor"] = p0["slope_sensor"] * fac["bending_slope"][..., None]
    p["bending_damping_ratio"] = p0["bending_damping_ratio"] * fac["bending_damping"]
    p["slosh_frequency_rad_s"] = p0["slosh_frequency_rad_s"] * fac["slosh_frequency"]
    p["slosh_damping_ratio"] = p0["slosh_damping_ratio"] * fac["slosh_damping"]
    p["normal_force_slope_N_per_rad"] = p0["normal_force_slope_N_per_rad"] * fac["normal_force_slope"]
    return DispersionSet(p, ap.Kp * fac["Kp"], ap.Kd_s * fac["Kd"], ap.delay_s + fac["delay_added_s"], fac)


@dataclass
class DispersionResult:
    """Margins of every case and the worst case per margin.

    The result protocol: :attr:`passed` (every case passes), :meth:`table`,
    :meth:`to_dict`, :meth:`save` (``dispersions.json``)."""

    margins: BatchMargins
    stability: StabilityCheck
    cases: DispersionSet
    info: dict = field(default_factory=dict)
    verdict: Verdict = None  # type: ignore[assignment]  # every case judged (default: from the stability check)

    def __post_init__(self):
        if self.verdict is None:
            self.verdict = self.stability.verdict(self.margins)

    def worst(self) -> dict:
        """Per margin: the worst value, its case index, and that case's perturbations."""
        out: dict[str, Any] = {}
        bm = self.margins
        values = {"aero_gain_margin_db": bm.aero_gain_margin_db, "rigid_gain_margin_db": bm.rigid_gain_margin_db,
                  "rigid_phase_margin_deg": bm.rigid_phase_margin_deg, "delay_margin_s": bm.delay_margin_s}
        mm = bm.mode_margin()
        for k, name in enumerate(bm.modes.names):
            values[f"{name}_margin_minus_required"] = mm[:, k]
        for key, v in values.items():
            i = int(np.argmin(v))
            out[key] = {"value": _num(v[i]), "case": i, "nominal": _num(v[0]),
                        "perturbation": self.case_factors(i)}
        i = int(np.argmax(self.stability.max_pole))
        st = self.stability
        marginal = np.flatnonzero(st.marginal)
        out["closed_loop"] = {"unstable_cases": int(np.sum(~st.stable)),
                              "worst_case": i, "max_pole": float(st.max_pole[i]),
                              "nyquist_disagreements": int(np.sum(st.disagree)),
                              "marginal_cases": marginal.tolist(),
                              "marginal_nyquist_disagreements": int(np.sum(~st.agree & st.marginal)),
                              "passed_cases": int(np.sum(self.verdict.passed)),
                              "failed_cases_per_row": {name: int(np.sum(~self.verdict.row_pass[:, r]))
                                                       for r, name in enumerate(self.verdict.rows)}}
        return out

    def case_factors(self, i: int) -> dict:
        return {k: (np.asarray(v)[i].tolist()) for k, v in self.cases.factors.items()}

    def to_dict(self) -> dict:
        """The number of cases, the criteria and the worst case per margin (JSON-ready)."""
        return {"format": "workbench-lv-dispersion", "version": 1, **self.info, "cases": self.cases.n,
                "criteria": asdict(self.margins.criteria), "modes": list(self.margins.modes.names),
                "worst": self.worst()}

    @property
    def passed(self) -> bool:
        """Every dispersed case passes every row (its margins and the closed-loop verdict)."""
        return bool(np.all(self.verdict.passed))

    def save(self, folder) -> list[Path]:
        """Write :meth:`to_dict` as ``dispersions.json`` into ``folder`` (created if needed), atomically."""
        d = Path(folder)
        d.mkdir(parents=True, exist_ok=True)
        atomic_write_json(d / "dispersions.json", self.to_dict())
        return [d / "dispersions.json"]

    def table(self) -> str:
        """The worst case of every margin and the closed-loop counts, as plain text."""
        w = self.worst()
        cl = w["closed_loop"]
        marginal = ""
        if cl["marginal_cases"]:
            shown = ", ".join(str(c) for c in cl["marginal_cases"][:10]) + (", ..." if len(cl["marginal_cases"]) > 10
                                                                             else "")
            marginal = (f"; MARGINAL (a closed-loop pole within {MARGINAL_RATE_PER_S:g}/s of the boundary, verdict "
                        f"from the eigenvalues; Nyquist disagrees in {cl['marginal_nyquist_disagreements']}): "
                        f"{len(cl['marginal_cases'])} case(s): {shown}")
        lines = [f"dispersion: {self.cases.n} cases; {cl['passed_cases']} pass; closed loop unstable in "
                 f"{cl['unstable_cases']}"
                 f" (Nyquist/eigenvalue disagreements: {cl['nyquist_disagreements']}){marginal}",
                 f"{'margin':40s} {'nominal':>10s} {'worst':>10s}  case"]
        for k, v in w.items():
            if k == "closed_loop":
                continue
            lines.append(f"{k:40s} {_fmt(v['nominal']):>10s} {_fmt(v['value']):>10s}  {v['case']}")
        return "\n".join(lines)


def _fmt(x):
    return "none" if x is None else f"{x:.4g}"


def run_dispersion(ft: FlightTime, spec: DispersionSpec | None = None, n: int = 1000, seed: int = 0, *,
                   autopilot: PDAutopilot | None = None, criteria: Criteria | None = None,
                   cases: DispersionSet | None = None, **grid) -> DispersionResult:
    """Margins of ``n`` dispersed vehicles (vectorized) and the worst case of each margin.

    Parameters
    ----------
    ft : FlightTime
        The nominal flight time.
    spec : DispersionSpec, optional
        The 3-sigma dispersions (fractions of the nominal frequencies, dampings, slopes,
        gains; added delay in s); default :class:`DispersionSpec`.
    n : int
        Number of cases (case 0 is the nominal vehicle).
    seed : int
        Seed of the random draw: the same seed gives the same cases.
    autopilot : PDAutopilot, optional
        The autopilot (default: the flight time's own, without filters).
    criteria : Criteria, optional
        The margin criteria (dB, deg, s); default: the file's ``[criteria]``.
    cases : DispersionSet, optional
        Cases drawn beforehand (:func:`sample_dispersions`), instead of ``spec``/``n``/``seed``.
    **grid
        Frequency-grid options of :func:`analyze_loop`.

    Returns
    -------
    DispersionResult
        The margins of every case, the closed-loop verdict per case and the worst case
        per margin; ``passed`` when every case passes.

    References
    ----------
    seed 000 [Orr] Eq. 7; [SP-8036] (dispersed-vehicle margins); docs/references.md.

    Examples
    --------
    >>> from workbench.io.resources import model_path
    >>> import workbench
    >>> from workbench.io.resources import model_path
    >>> ft = workbench.read_vehicle(model_path("vehicles/large_booster_seed000.toml")).time("max_q")
    >>> print(workbench.run_dispersion(ft, n=100, seed=1).table())  # doctest: +SKIP
    """
    ap = autopilot or PDAutopilot.from_flight_time(ft)
    cs = cases or sample_dispersions(ft, spec or DispersionSpec(), n, seed, ap)
    crit = criteria or Criteria.from_mapping(ft.criteria, ft.source_path or "<vehicle>",
                                             f"times.{ft.name}.criteria")
    loop = open_loop(ft, ap, cs.params, Kp=cs.Kp, Kd=cs.Kd, delay_s=cs.delay_s)
    bm, st, _, _ = analyze_loop(loop, crit, **grid)
    return DispersionResult(bm, st, cs, {"vehicle": ft.vehicle_name, "flight_time": ft.name, "seed": seed})


def acceptance(disp: DispersionResult, fraction: float) -> list[dict]:
    """Per criterion of the verdict (and the closed loop): the fraction of dispersed cases that
    meet it, the worst case, and whether ``fraction`` of the cases meet it (the closed loop:
    none unstable)."""
    v, st = disp.verdict, disp.stability
    slack = disp.margins.margin_slack()
    n = disp.cases.n
    out = []
    for r, name in enumerate(v.rows):
        ok = v.row_pass[:, r]
        s = slack.get(name)
        worst = int(np.argmin(s)) if s is not None else int(np.argmin(ok))
        out.append({"criterion": name, "fraction": float(np.mean(ok)), "failed": int(n - ok.sum()),
                    "worst_case": worst, "worst_slack": float(s[worst]) if s is not None else None,
                    "required_fraction": fraction, "passed": bool(np.mean(ok) >= fraction)})
    bad = int(np.sum(~st.stable))
    out.append({"criterion": "closed loop stable", "fraction": 1 - bad / n, "failed": bad,
                "worst_case": int(np.argmax(st.max_pole)), "worst_slack": None, "required_fraction": 1.0,
                "passed": bad == 0})
    return out
