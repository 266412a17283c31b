"""Frequency-domain requirement files (``docs/formats/specs-toml.md``) and
their evaluation.

A :class:`Requirements` holds the phase rows (phase at one frequency, degrees,
continuous phase that is 0 at DC) and gain rows (gain over a closed band, dB)
that ONE response must meet: a filter alone or an open loop.  The same object
drives a designer (rows with ``weight > 0`` are goals, the rest hard
constraints, as in Eq. 6 of seed 000) and a check (:func:`evaluate`), which
gives a row per bound with the worst value, where it occurs, the bound, the
slack (positive when the row passes) and pass/fail.

Worst values are found on a grid refined until doubling it changes the answer by
at most 0.01 dB (0.01 deg), then polished by a bounded scalar search, so a
lightly damped peak between grid points is not missed.
"""

from __future__ import annotations

import csv
import io
import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import cast

import numpy as np
from scipy.optimize import minimize_scalar

from workbench.core.errors import InputFileError, ValidationError
from workbench.core.filters import Filter
from workbench.core.frequency_response import FrequencyResponse
from workbench.io._toml import number, read_toml, text, unknown_keys
from workbench.io.atomic import atomic_write_json, atomic_write_text
from workbench.io.limits import MAX_DESIGN_ORDER, MAX_DESIGN_STARTS, check_count
from workbench.io.numbers import number_text

__all__ = ["PhaseRequirement", "GainRequirement", "Requirements", "RequirementRow", "RequirementReport",
           "read_requirements", "parse_requirements", "evaluate", "check_filter", "continuous_phase_deg",
           "DESIGN_KEYS"]

# Optional [design] table (an extension of the convention, read by the designers):
# key -> (type, description).  Unknown keys are errors, as elsewhere in the file.
DESIGN_KEYS: dict[str, tuple[type, str]] = {
    "zero_radius_min": (float, "smallest zero radius in the z-plane"),
    "zero_radius_max": (float, "largest zero radius (below 1 - unit_circle_margin)"),
    "pole_radius_min": (float, "smallest pole radius"),
    "pole_radius_max": (float, "largest pole radius (below 1 - unit_circle_margin)"),
    "zero_angle_min_deg": (float, "smallest zero angle in the z-plane, deg"),
    "zero_angle_max_deg": (float, "largest zero angle, deg"),
    "pole_angle_min_deg": (float, "smallest pole angle, deg"),
    "pole_angle_max_deg": (float, "largest pole angle, deg"),
    "unit_circle_margin": (float, "eps of seed 000 Fig. 1: distance kept from the unit circle"),
    "pole_zero_separation_min": (float, "delta of seed 000 Eq. 5: least pole-zero distance"),
    "starts": (int, "number of multi-start points"),
    "seed": (int, "random seed of the multi-start"),
    "fixed_point_word_bits": (int, "word length (bits, sign included) of the fixed-point coefficient study"),
    "fixed_point_fraction_bits": (int, "fraction bits of the fixed-point format (default: best precision per form)"),
}

_META_KEYS = {"name", "domain", "sample_time_s", "order"}
_PHASE_KEYS = {"frequency_hz", "min_deg", "max_deg", "weight", "rationale"}
_GAIN_KEYS = {"band_hz", "min_db", "max_db", "weight", "rationale"}
_TOL_DB = 0.01
_MAX_PHASE_GRID = 200_000     # points of continuous_phase_deg's refined grid at most


@dataclass(frozen=True)
class PhaseRequirement:
    """Phase at ``frequency_hz`` within ``[min_deg, max_deg]`` (either may be None)."""

    index: int
    frequency_hz: float
    min_deg: float | None = None
    max_deg: float | None = None
    weight: float = 0.0
    rationale: str = ""

    @property
    def label(self) -> str:
        return f"phase[{self.index}]"


@dataclass(frozen=True)
class GainRequirement:
    """Gain in dB over the closed band ``band_hz = (lo, hi)`` within ``[min_db, max_db]``."""

    index: int
    band_hz: tuple[float, float]
    min_db: float | None = None
    max_db: float | None = None
    weight: float = 0.0
    rationale: str = ""

    @property
    def label(self) -> str:
        return f"gain[{self.index}]"


@dataclass(frozen=True)
class Requirements:
    """A requirement set read from a spec TOML file (or built in code)."""

    phase: tuple[PhaseRequirement, ...] = ()
    gain: tuple[GainRequirement, ...] = ()
    name: str = ""
    domain: str | None = None
    sample_time_s: float | None = None
    order: int | None = None
    design: dict = field(default_factory=dict)
    source: str = ""

    @property
    def nyquist_hz(self) -> float:
        return 0.5 / cast(float, self.sample_time_s) if self.domain == "z" else math.inf

    @property
    def rows(self) -> tuple:
        return self.phase + self.gain

    @property
    def highest_frequency_hz(self) -> float:
        return max([p.frequency_hz for p in self.phase] + [g.band_hz[1] for g in self.gain], default=1.0)

    @property
    def lowest_frequency_hz(self) -> float:
        return min([p.frequency_hz for p in self.phase] + [g.band_hz[0] for g in self.gain], default=1.0)


# ----------------------------------------------------------------- reading
def _bounds(row: dict, lo_key: str, hi_key: str, path, place):
    lo = number(row[lo_key], path, f"{place}.{lo_key}") if lo_key in row else None
    hi = number(row[hi_key], path, f"{place}.{hi_key}") if hi_key in row else None
    if lo is None and hi is None:
        raise InputFileError(path, place, f"has neither {lo_key} nor {hi_key}")
    if lo is not None and hi is not None and lo > hi:
        raise InputFileError(path, f"{place}.{lo_key}", f"{lo:g} is above {hi_key} = {hi:g}")
    return lo, hi


def _weight(row, path, place) -> float:
    if "weight" not in row:
        return 0.0
    w = number(row["weight"], path, f"{place}.weight")
    if w < 0:
        raise InputFileError(path, f"{place}.weight", "must be >= 0")
    return w


def _rows(doc, key, path) -> list:
    rows = doc.get(key, [])
    if not isinstance(rows, list) or not all(isinstance(r, dict) for r in rows):
        raise InputFileError(path, key, f"must be an array of tables ([[{key}]])")
    return rows


def parse_requirements(doc: dict, path="<requirements>") -> Requirements:
    """A :class:`Requirements` from a parsed TOML document (errors name ``path``)."""
    unknown_keys(doc, {"meta", "phase", "gain", "design"}, path, "")
    meta = doc.get("meta", {})
    if not isinstance(meta, dict):
        raise InputFileError(path, "meta", "must be a table")
    unknown_keys(meta, _META_KEYS, path, "meta")
    name = text(meta.get("name", ""), path, "meta.name")
    domain = meta.get("domain")
    if domain is not None and domain not in ("s", "z"):
        raise InputFileError(path, "meta.domain", f"must be \"s\" or \"z\", got {domain!r}")
    t = None
    if domain == "z":
        if "sample_time_s" not in meta:
            raise InputFileError(path, "meta.sample_time_s", "is required when domain = \"z\"")
        t = number(meta["sample_time_s"], path, "meta.sample_time_s", positive=True)
    elif "sample_time_s" in meta:
        raise InputFileError(path, "meta.sample_time_s", "is only for domain = \"z\"")
    order = None
    if "order" in meta:
        order = number(meta["order"], path, "meta.order", integer=True)
        if order <= 0 or order % 2:
            raise InputFileError(path, "meta.order", f"must be a positive even integer, got {order}")
        check_count(order, MAX_DESIGN_ORDER, path, "meta.order", "as the filter order")
    nyq = 0.5 / t if t else math.inf

    phase = []
    for k, row in enumerate(_rows(doc, "phase", path)):
        place = f"phase[{k}]"
        unknown_keys(row, _PHASE_KEYS, path, place)
        if "frequency_hz" not in row:
            raise InputFileError(path, place, "missing key 'frequency_hz'")
        f = number(row["frequency_hz"], path, f"{place}.frequency_hz", positive=True)
        if f >= nyq:
            raise InputFileError(path, f"{place}.frequency_hz",
                                 f"{f:g} Hz is at or above the Nyquist frequency {nyq:g} Hz")
        lo, hi = _bounds(row, "min_deg", "max_deg", path, place)
        phase.append(PhaseRequirement(k, f, lo, hi, _weight(row, path, place),
                                      text(row.get("rationale", ""), path, f"{place}.rationale")))
    gain = []
    for k, row in enumerate(_rows(doc, "gain", path)):
        place = f"gain[{k}]"
        unknown_keys(row, _GAIN_KEYS, path, place)
        if "band_hz" not in row:
            raise InputFileError(path, place, "missing key 'band_hz'")
        band = row["band_hz"]
        if not isinstance(band, list) or len(band) != 2:
            raise InputFileError(path, f"{place}.band_hz", "must be [lo, hi]")
        lo_f = number(band[0], path, f"{place}.band_hz[0]", positive=True)
        hi_f = number(band[1], path, f"{place}.band_hz[1]", positive=True)
        if lo_f >= hi_f:
            raise InputFileError(path, f"{place}.band_hz", f"lo = {lo_f:g} must be below hi = {hi_f:g}")
        if hi_f >= nyq:
            raise InputFileError(path, f"{place}.band_hz",
                                 f"{hi_f:g} Hz is at or above the Nyquist frequency {nyq:g} Hz")
        lo, hi = _bounds(row, "min_db", "max_db", path, place)
        gain.append(GainRequirement(k, (lo_f, hi_f), lo, hi, _weight(row, path, place),
                                    text(row.get("rationale", ""), path, f"{place}.rationale")))
    if not phase and not gain:
        raise InputFileError(path, "", "has no [[phase]] or [[gain]] rows")

    design = doc.get("design", {})
    if not isinstance(design, dict):
        raise InputFileError(path, "design", "must be a table")
    unknown_keys(design, set(DESIGN_KEYS), path, "design")
    design = {k: number(v, path, f"design.{k}", integer=DESIGN_KEYS[k][0] is int) for k, v in design.items()}
    if "starts" in design:
        check_count(design["starts"], MAX_DESIGN_STARTS, path, "design.starts", "random starts")
    return Requirements(tuple(phase), tuple(gain), name, domain, t, order, design, str(path))


def read_requirements(path) -> Requirements:
    """Read a spec TOML file; every fault names the file, the table and the key.

    Parameters
    ----------
    path : str or os.PathLike
        The spec file (docs/formats/specs-toml.md): gain rows (dB) over bands (Hz), phase
        rows (deg) at frequencies (Hz), ``meta.domain`` and ``meta.sample_time_s`` (s).

    Returns
    -------
    Requirements
        The rows, ready for :func:`check_filter` or :func:`workbench.design_filter`.

    Raises
    ------
    InputFileError
        Any fault, naming the file, the table and the key (exit 2 from the CLI).

    References
    ----------
    seed 000 [Orr] Table 1 (the example requirements); docs/references.md.

    Examples
    --------
    >>> import workbench
    >>> from workbench.io.resources import model_path
    >>> req = workbench.read_requirements(model_path("filters/seed000_table1.toml"))
    >>> req.domain
    'z'
    """
    path = Path(path)
    doc = read_toml(path)
    return parse_requirements(doc, path)


# -------------------------------------------------------------- evaluation
@dataclass(frozen=True)
class RequirementRow:
    """One bound of one requirement, evaluated."""

    label: str            # e.g. "gain[3]"
    kind: str             # "gain" or "phase"; "stability" or "domain" (rows of check_filter)
    bound_kind: str       # "max" or "min"
    rationale: str
    band_hz: tuple[float, float]   # (f, f) for a phase row
    worst: float          # dB or deg
    worst_frequency_hz: float
    bound: float
    slack: float          # > 0 when the row passes
    unit: str             # "dB" or "deg"
    weight: float = 0.0

    @property
    def passed(self) -> bool:
        return self.slack >= 0

    def to_dict(self) -> dict:
        return {"requirement": self.label, "kind": self.kind, "bound_kind": self.bound_kind,
                "rationale": self.rationale, "band_lo_hz": self.band_hz[0], "band_hi_hz": self.band_hz[1],
                "worst": self.worst, "worst_frequency_hz": self.worst_frequency_hz, "bound": self.bound,
                "slack": self.slack, "unit": self.unit, "weight": self.weight, "passed": self.passed}


@dataclass(frozen=True)
class RequirementReport:
    """All rows of one evaluation, with the result protocol: :attr:`passed`, :meth:`table`,
    :meth:`to_dict`, :meth:`save` (``requirements.csv`` and ``requirements.json``).

    ``rows``: one per bound of the requirement file; ``checks``: the filter's own checks
    (:func:`check_filter`: stable, in the file's domain).  Both must pass."""

    rows: tuple[RequirementRow, ...]
    name: str = ""
    checks: tuple[RequirementRow, ...] = ()

    @property
    def passed(self) -> bool:
        """Every requirement row and every check of the filter passes."""
        return all(r.passed for r in self.rows + self.checks)

    @property
    def failed(self) -> tuple[RequirementRow, ...]:
        return tuple(r for r in self.rows + self.checks if not r.passed)

    def table(self) -> str:
        """The rows as a plain-text table for the terminal, with the count that pass."""
        head = (f"{'requirement':<12} {'bound':>5} {'where':>17} {'worst':>10} {'at Hz':>9} {'limit':>9} "
                f"{'slack':>9}  result  rationale")
        lines = [head, "-" * len(head)]
        for r in self.rows + self.checks:
            where = f"{r.band_hz[0]:g} Hz" if r.kind == "phase" else \
                f"{r.band_hz[0]:g}-{r.band_hz[1]:g} Hz" if r.kind == "gain" else "whole filter"
            lines.append(f"{r.label:<12} {r.bound_kind:>5} {where:>17} {r.worst:>7.2f} {r.unit:<3}"
                         f"{r.worst_frequency_hz:>8.4g} {r.bound:>9.2f} {r.slack:>+9.2f}  "
                         f"{'PASS' if r.passed else 'FAIL':<6}  {r.rationale}")
        everything = self.rows + self.checks
        lines.append(f"{sum(r.passed for r in everything)} of {len(everything)} rows pass")
        return "\n".join(lines)

    def to_csv(self) -> str:
        buf = io.StringIO()
        everything = self.rows + self.checks
        keys = list(RequirementRow.to_dict(everything[0]).keys()) if everything else ["requirement"]
        w = csv.DictWriter(buf, fieldnames=keys, lineterminator="\n")
        w.writeheader()
        for r in everything:
            d = r.to_dict()
            d["passed"] = "PASS" if r.passed else "FAIL"
            w.writerow({k: (number_text(v) if isinstance(v, float) else v) for k, v in d.items()})
        return buf.getvalue()

    def to_dict(self) -> dict:
        """The verdict and every row (JSON-ready: non-finite numbers become null when written)."""
        return {"name": self.name, "passed": self.passed, "rows": [r.to_dict() for r in self.rows],
                "checks": [r.to_dict() for r in self.checks]}

    def save(self, folder) -> list[Path]:
        """Write ``requirements.csv`` (:meth:`to_csv`) and ``requirements.json`` (:meth:`to_dict`)
        into ``folder`` (created if needed), each atomically."""
        d = Path(folder)
        d.mkdir(parents=True, exist_ok=True)
        atomic_write_text(d / "requirements.csv", self.to_csv())
        atomic_write_json(d / "requirements.json", self.to_dict())
        return [d / "requirements.csv", d / "requirements.json"]


def _response_function(response, req: Requirements):
    """A callable ``f_hz -> complex [nf]``, frequencies worth sampling, and whether
    the response can be evaluated anywhere (model) or only on its own grid (data)."""
    if isinstance(response, Filter):
        if req.domain == "z" and response.domain != "s":
            t = response.sample_time_s
            if t is not None and not math.isclose(t, cast(float, req.sample_time_s), rel_tol=1e-9):
                raise ValidationError(f"the requirements are for sample_time_s = {req.sample_time_s:g} s, "
                                      f"the filter runs at {t:g} s")
        return response.response, _filter_hints(response), None
    if isinstance(response, FrequencyResponse):
        if response.ny != 1 or response.nu != 1:
            raise ValidationError(f"requirements apply to one response; this one is {response.ny}x{response.nu}")
        return None, np.zeros(0), response
    if callable(response):
        return response, np.zeros(0), None
    raise ValidationError(f"cannot evaluate requirements on a {type(response).__name__}")


def _filter_hints(filt: Filter) -> np.ndarray:
    """Natural frequencies (Hz) of the filter's poles and zeros: where peaks and dips are."""
    out = []
    for s in filt.sections:
        roots = np.concatenate([s.poles(), s.zeros()])
        if s.domain == "s":
            out.append(np.abs(roots) / (2 * np.pi))
        else:
            out.append(np.abs(np.angle(roots)) / (2 * np.pi * cast(float, s.sample_time_s)))
    f = np.concatenate(out) if out else np.zeros(0)
    return f[np.isfinite(f) & (f > 0)]


def continuous_phase_deg(function: Callable[[np.ndarray], np.ndarray], frequency_hz, *,
                         max_step_deg: float = 5.0, f_start_hz: float | None = None) -> np.ndarray:
    """Continuous phase in degrees at ``frequency_hz``, unwrapped upward from near DC.

    The response is followed from ``f_start_hz`` (default: 1e-4 of the lowest
    requested frequency) on a grid refined until the phase changes by at most
    ``max_step_deg`` between neighbours, so a lightly damped pole pair between
    requested points cannot flip the count by 360 deg.  The start value is the
    principal value there (0 for a filter with positive DC gain).  The refinement stops at
    ``_MAX_PHASE_GRID`` points: a response that is numerical noise (a high-order direct form near
    DC, whose phase jumps at every refinement) would otherwise double the grid each pass, to
    tens of millions of points; there the phase is as meaningless as the response, and a
    ``RuntimeWarning`` says so.
    """
    f_req = np.atleast_1d(np.asarray(frequency_hz, float))
    f0 = f_start_hz or f_req.min() * 1e-4
    grid = np.unique(np.concatenate([np.geomspace(f0, f_req.max(), 400), f_req]))
    h = function(grid)
    for _ in range(40):
        step = np.angle(h[1:] / h[:-1])
        bad = np.flatnonzero(np.abs(np.degrees(step)) > max_step_deg)
        if bad.size == 0:
            break
        if grid.size + bad.size > _MAX_PHASE_GRID:
            warnings.warn(f"continuous_phase_deg: the phase is not resolved within {_MAX_PHASE_GRID} points (the "
                          "response looks like numerical noise); the phase returned may be off by multiples of "
                          "360 deg", RuntimeWarning, stacklevel=2)
            break
        mid = np.sqrt(grid[bad] * grid[bad + 1])
        new_h = function(mid)
        grid = np.insert(grid, bad + 1, mid)
        h = np.insert(h, bad + 1, new_h)
    phase = np.concatenate([[np.angle(h[0])], np.angle(h[0]) + np.cumsum(np.angle(h[1:] / h[:-1]))])
    return np.degrees(phase[np.searchsorted(grid, f_req)])


def _gain_db(h):
    with np.errstate(divide="ignore"):
        return 20 * np.log10(np.abs(h))


def _worst_gain(function, band, sign, hints):
    """Max (sign=+1) or min (sign=-1) of the gain in dB over a closed band."""
    lo, hi = band
    inside = hints[(hints > lo) & (hints < hi)]
    prev = None
    for n in (64, 128, 256, 512, 1024, 2048, 4096, 8192, 16384):
        grid = np.unique(np.concatenate([np.geomspace(lo, hi, n), inside]))
        g = sign * _gain_db(function(grid))
        k = int(np.argmax(g))
        best = g[k]
        if prev is not None and abs(best - prev) <= _TOL_DB:
            break
        prev = best
    # polish: bounded search in log-frequency between the neighbours of the grid maximum
    a, b = np.log(grid[max(k - 1, 0)]), np.log(grid[min(k + 1, grid.size - 1)])
    if b > a:
        res = minimize_scalar(lambda x: -sign * _gain_db(function(np.array([np.exp(x)])))[0],
                              bounds=(a, b), method="bounded", options={"xatol": 1e-10})
        if -res.fun > best:
            return sign * -res.fun, float(np.exp(res.x))
    return sign * best, float(grid[k])


def _data_gain(fr: FrequencyResponse, band, sign):
    f = fr.frequency_hz
    lo, hi = band
    if lo < f[0] or hi > f[-1]:
        raise ValidationError(f"band {lo:g}-{hi:g} Hz lies outside the data's {f[0]:g}-{f[-1]:g} Hz")
    inside = f[(f > lo) & (f < hi)]
    grid = np.unique(np.concatenate([[lo, hi], inside]))
    g = sign * fr.interpolate(grid).magnitude_db[:, 0, 0]
    k = int(np.argmax(g))
    return sign * g[k], float(grid[k])


def evaluate(requirements: Requirements, response) -> RequirementReport:
    """Evaluate a :class:`Filter`, a SISO :class:`FrequencyResponse` or a callable
    ``f_hz -> complex`` against every row.

    A model (filter or callable) is sampled on grids refined until the worst value
    is stable to 0.01 dB; measured data is used on its own grid (band edges
    interpolated in log-frequency), its phase unwrapped from its lowest frequency.
    """
    function, hints, data = _response_function(response, requirements)
    rows = []
    for p in requirements.phase:
        if data is not None:
            ph = _data_phase(data, p.frequency_hz)
        else:
            ph = float(continuous_phase_deg(function, [p.frequency_hz])[0])
        for kind, bound in (("min", p.min_deg), ("max", p.max_deg)):
            if bound is None:
                continue
            slack = ph - bound if kind == "min" else bound - ph
            rows.append(RequirementRow(p.label, "phase", kind, p.rationale, (p.frequency_hz, p.frequency_hz),
                                       float(ph), p.frequency_hz, bound, float(slack), "deg", p.weight))
    for g in requirements.gain:
        for kind, bound, sign in (("max", g.max_db, 1), ("min", g.min_db, -1)):
            if bound is None:
                continue
            if data is not None:
                worst, at = _data_gain(data, g.band_hz, sign)
            else:
                worst, at = _worst_gain(function, g.band_hz, sign, hints)
            slack = bound - worst if kind == "max" else worst - bound
            rows.append(RequirementRow(g.label, "gain", kind, g.rationale, g.band_hz, float(worst), float(at),
                                       bound, float(slack), "dB", g.weight))
    return RequirementReport(tuple(rows), requirements.name)


def _structural_rows(filt: Filter, requirements: Requirements) -> list[RequirementRow]:
    """The rows every filter check adds: the filter is stable (one row per domain of its
    sections: largest pole radius below 1, largest pole real part below 0 rad/s) and, when
    the requirement file declares a domain, every section is in that domain."""
    rows = []
    for dom, unit, bound, what in (("z", "|z|", 1.0, "pole radius"), ("s", "1/s", 0.0, "pole real part")):
        poles = np.concatenate([sec.poles() for sec in filt.sections if sec.domain == dom] + [np.zeros(0, complex)])
        if not any(sec.domain == dom for sec in filt.sections):
            continue
        if poles.size:
            k = int(np.argmax(np.abs(poles) if dom == "z" else poles.real))
            worst = float(np.abs(poles[k]) if dom == "z" else poles[k].real)
            t = cast(float, next(sec.sample_time_s for sec in filt.sections if sec.domain == dom)) \
                if dom == "z" else 0.0
            at = float(abs(np.angle(poles[k])) / (2 * np.pi * t) if dom == "z" else abs(poles[k]) / (2 * np.pi))
        else:
            worst, at = (0.0 if dom == "z" else -math.inf), math.nan
        slack = bound - worst if worst < bound else min(bound - worst, -np.finfo(float).tiny)   # on the boundary: FAIL
        rows.append(RequirementRow("stability", "stability", "max",
                                   f"the filter must be stable (largest {what} < {bound:g})",
                                   (0.0, filt.nyquist_hz), worst, at, bound, slack, unit))
    if requirements.domain in ("s", "z"):
        wrong = [k for k, sec in enumerate(filt.sections) if sec.domain != requirements.domain]
        want = "analog (s)" if requirements.domain == "s" else f"digital (z, T = {requirements.sample_time_s:g} s)"
        rows.append(RequirementRow("domain", "domain", "max",
                                   f"the requirements are for a {want} filter; sections in another domain: "
                                   f"{', '.join(str(k + 1) for k in wrong) or 'none'}",
                                   (0.0, filt.nyquist_hz), float(len(wrong)), math.nan, 0.0,
                                   -float(len(wrong)) if wrong else 0.0,
                                   "sections"))
    return rows


def check_filter(filt: Filter, requirements: Requirements) -> RequirementReport:
    """Evaluate a filter against requirements, first checking that they are for it.

    Parameters
    ----------
    filt : Filter
        The filter.
    requirements : Requirements
        The requirement rows (a spec file, ``meta.domain`` ``"s"`` or ``"z"``).

    Returns
    -------
    RequirementReport
        The requirement rows and, as ``checks``, a ``stability`` row (an unstable filter FAILs) and, when
        the file declares a domain, a ``domain`` row (an analog filter against a z-domain
        file, or a digital one against an s-domain file, FAILs; its rows are still evaluated
        on the filter's own response).

    Raises
    ------
    InputFileError
        A z-domain file whose sample time differs from the filter's digital sections, or
        rows at or above the filter's Nyquist frequency (naming the file's ``meta`` key).

    References
    ----------
    seed 000 [Orr] Table 1 and section 3 (the design criteria); docs/references.md.

    Examples
    --------
    >>> import workbench
    >>> from workbench.io.resources import model_path
    >>> req = workbench.read_requirements(model_path("filters/seed000_table1.toml"))
    >>> flt = workbench.read_filter("reports/table1_filter/filter.json")  # doctest: +SKIP
    >>> print(workbench.check_filter(flt, req).table())  # doctest: +SKIP
    """
    src = requirements.source or "<requirements>"
    digital_t = {s.sample_time_s for s in filt.sections if s.domain == "z"}
    if requirements.domain == "z":
        other = sorted(cast(float, t) for t in digital_t
                       if not math.isclose(cast(float, t), cast(float, requirements.sample_time_s), rel_tol=1e-9))
        if other:
            raise InputFileError(src, "meta.sample_time_s", f"is {requirements.sample_time_s:g} s but the filter "
                                                            f"has digital sections at {other[0]:g} s")
    if filt.nyquist_hz <= requirements.highest_frequency_hz:
        raise InputFileError(src, "", f"rows reach {requirements.highest_frequency_hz:g} Hz, at or above the "
                                      f"filter's Nyquist frequency {filt.nyquist_hz:g} Hz")
    report = evaluate(requirements, filt)
    return RequirementReport(report.rows, report.name, tuple(_structural_rows(filt, requirements)))


def _data_phase(fr: FrequencyResponse, f_hz: float) -> float:
    f = fr.frequency_hz
    if not f[0] <= f_hz <= f[-1]:
        raise ValidationError(f"phase at {f_hz:g} Hz lies outside the data's {f[0]:g}-{f[-1]:g} Hz")
    ph = fr.phase_deg()[:, 0, 0]
    return float(np.interp(np.log(f_hz), np.log(f), ph))
