"""Study files: one TOML file naming what to analyse and design, run end to end into a report.

A study (``models/studies/*.toml``) says which vehicle or data set to use, which
requirement files to design to, and the choices of the analysis (flight times,
Eq. 9 target, dispersion size, envelope weights, number of notch sections).
:func:`read_study` checks it completely before anything runs -- an unknown key,
a wrong type or a missing file is one error naming the study file and the key --
and :func:`workbench.studies.run.run_study` runs it and returns a :class:`StudyOutcome`
holding the :class:`~workbench.report.Report` that :func:`~workbench.report.write_report`
writes (``workbench run STUDY.toml``).

Two kinds of study (``[study] kind``):

* ``"launch_vehicle"`` (seed 000, :mod:`workbench.studies.launch_vehicle`): the
  Eq. 7 open loop without filter at every flight time, the Eq. 9 rate-filter
  phase target at the first bending frequency, bending filters designed by
  z-plane goal attainment to requirements derived from it and to Table 1, the
  margins with the chosen filter in the loop at every flight time and over a
  seeded dispersion;
* ``"aircraft"`` (seed 001, :mod:`workbench.studies.aircraft`): SCT data, optimal
  attenuation envelopes (weighted, variable weights, minimax) and their Bode
  phase limits, notch sections per sensor path, margin verification (exact and
  the Eq. 1-2 bound) and the number-of-sections study.

Paths in a study are relative to the study file; a path not found there is
looked up in the shipped ``models/`` (vehicles, requirement files) or ``data/``
(SCT data sets) folders (:mod:`workbench.io.resources`), so the shipped studies run
from an installed wheel too.  The keys are listed in ``docs/studies.md``.

Layering: this module (reading, the shared helpers) imports neither kind; the two
kinds import it, and :mod:`workbench.studies.run` (the dispatch) imports both.  The
studies are the report layer (the top of the pipeline, beside the CLI); they draw
their figures with matplotlib's object-oriented API and import no CLI module.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from types import EllipsisType
from typing import Any, overload

from workbench.core.errors import InputFileError, ValidationError
from workbench.core.requirements import read_requirements
from workbench.envelopes.design import MAX_VARIABLE_WEIGHT_GAIN
from workbench.io._toml import TomlTable, read_toml
from workbench.io.limits import MAX_DESIGN_ORDER, MAX_DESIGN_STARTS, MAX_DISPERSION_CASES, MAX_SECTIONS, MAX_WORKERS
from workbench.io.resources import shipped_root
from workbench.io.sct_hdf5 import read_sct
from workbench.launch_vehicle.campaign import DEFAULT_CHUNK_CASES
from workbench.launch_vehicle.margins import Criteria
from workbench.launch_vehicle.vehicle import read_vehicle
from workbench.studies.flight_settings import FlightSettings, parse_flight

__all__ = ["Study", "LaunchVehicleSettings", "AircraftSettings", "StudyOutcome", "read_study", "parse_study",
           "resolve_input", "display_path", "STUDY_KINDS"]

STUDY_KINDS = ("launch_vehicle", "aircraft", "campaign")
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")
_FREE_TEXT = {"notes", "description", "source"}


# ------------------------------------------------------------------ settings
@dataclass(frozen=True)
class DiskSettings:
    """The ``[disk]`` table of a study: the skew of the disk-margin section and its criteria
    (issue 21; the section is informational, its rows are not in the summary)."""

    skew: float = 0.0
    gain_margin_db: float = 6.0
    phase_margin_deg: float = 35.0


@dataclass(frozen=True)
class LaunchVehicleSettings:
    """The choices of a launch-vehicle study (seed 000); see ``docs/studies.md``."""

    vehicle: Path
    flight_times: tuple[str, ...]
    table1: Path
    eq9_flight_times: tuple[str, ...]
    eq9_mode: str
    eq9_phi_b_deg: float = -270.0
    eq9_tolerance_deg: float = 5.0
    eq9_replace_phase_rows: tuple[int, ...] = ()
    eq9_drop_phase_rows: tuple[int, ...] = ()
    order: int | None = None
    starts: int | None = None
    workers: int | None = None
    margins_filter: str = "eq9"
    dispersion_flight_times: tuple[str, ...] = ()
    dispersion_cases: int = 200
    dispersion: dict = field(default_factory=dict)   # DispersionSpec fields
    criteria: dict | None = None
    disk: DiskSettings = DiskSettings()
    flight: FlightSettings | None = None      # [flight]: one filter for the whole flight (issue 19)

    @property
    def dispersed_check_on(self) -> bool:
        """The whole-flight filter is checked on the dispersed cases after every design round: it is
        flown, there are dispersed flight times and the reach scan is on."""
        f = self.flight
        return (f is not None and f.reach_gain_db > 0 and f.reach_phase_deg > 0 and self.margins_filter == "flight"
                and bool(self.dispersion_cases) and bool(self.dispersion_flight_times))


@dataclass(frozen=True)
class AircraftSettings:
    """The choices of an aircraft study (seed 001); see ``docs/studies.md``."""

    data: Path
    configurations: tuple[str, ...] | None = None
    band_hz: tuple[float, float] | None = None
    margin_db: float = 8.0
    crossover_hz: float = 1.0
    min_gain_db: float = -60.0
    weights: tuple[float, ...] | None = None
    variable_weight_gains: tuple[float, ...] | None = None
    table_rows: tuple[tuple[float, ...], ...] | None = None
    design_on: str = "minimax"
    sections: object = "auto"          # "auto", an int, or {path: int}
    max_sections: int = 8
    study_paths: tuple[str, ...] = ()  # paths of the number-of-sections study (default all)
    min_improvement_deg: float = 0.1
    lag_budget: tuple[float, float] | None = (15.0, 0.5)   # acceptable lag: Bode + max(pct %, deg); None: off
    sample_rate_hz: float | None = 80.0
    analog_above_hz: float = 30.0
    starts: int = 3
    disk: DiskSettings = DiskSettings()


@dataclass(frozen=True)
class CampaignSettings:
    """The choices of a whole-flight campaign study (:mod:`workbench.studies.campaign`)."""

    vehicle: Path
    times: str
    cases: int
    data: Path
    chunk_cases: int = DEFAULT_CHUNK_CASES
    workers: int | None = None
    scheduler: str | None = None


@dataclass(frozen=True)
class Study:
    """A study file, read and checked: common ``[study]`` keys and the kind's settings."""

    path: Path
    name: str
    title: str
    kind: str
    seed: int
    description: str
    settings: LaunchVehicleSettings | AircraftSettings | CampaignSettings

    def with_seed(self, seed: int | None) -> Study:
        """The same study with another random seed (``--seed``), or itself for None."""
        if seed is None:
            return self
        if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2 ** 63:
            raise ValidationError(f"seed: must be an integer from 0 to 2**63 - 1, got {str(seed)[:30]}")
        return Study(self.path, self.name, self.title, self.kind, seed, self.description, self.settings)


@dataclass
class StudyOutcome:
    """What :func:`workbench.studies.run.run_study` returns: the report to write and the numbers behind it.

    The result protocol: :attr:`passed` (every summary row of the report), :meth:`table`
    (the summary rows as text), :meth:`to_dict`, :meth:`save` (the whole report folder,
    :func:`workbench.report.write_report`)."""

    report: Any                  # workbench.report.Report
    results: dict                # the computed objects, by name (for tests and scripts)

    @property
    def passed(self) -> bool:
        """Every summary row of the report passes."""
        return bool(self.report.passed)

    def table(self) -> str:
        """The report's summary, one row a line: check, value, unit, bound, slack, result, where."""
        rows = [r.cells()[:7] for r in self.report.summary]
        head = ("check", "value", "unit", "bound", "slack", "result", "where")
        widths = [max(len(x[i]) for x in [head, *rows]) for i in range(len(head))]
        lines = ["  ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)).rstrip() for row in [head, *rows]]
        lines.insert(1, "-" * len(lines[0]))
        return "\n".join(lines + [self.report.verdict_text()])

    def to_dict(self) -> dict:
        """The verdict and every summary row (JSON-ready)."""
        return {"study": self.report.study_name, "passed": self.passed, "seed": self.report.seed,
                "summary": [{"check": r.name, "value": r.value, "unit": r.unit, "bound": r.bound,
                             "slack": r.slack, "relation": r.relation, "where": r.where, "passed": r.passed,
                             "detail": r.detail} for r in self.report.summary]}

    def save(self, folder, *, force: bool = False) -> list[Path]:
        """Write the report folder (``report.html``, ``report.pdf``, figures, ``summary.csv``), replaced
        whole and atomically (:func:`workbench.report.write_report`)."""
        from workbench.report import write_report

        files = write_report(self.report, folder, force=force)
        return [files.html, files.pdf, files.summary_csv, *files.figures, files.checksums]


# ------------------------------------------------------------------ reading helpers
class _Table(TomlTable):
    """A study table being read: typed getters whose errors name the file and the key;
    :meth:`finish` rejects every key that was not asked for."""

    FREE_KEYS = frozenset(_FREE_TEXT)

    def number(self, k: str, default: float | EllipsisType = ..., *, lo: float | None = None,
               hi: float | None = None, lo_open: bool = False) -> float:
        v = self.raw(k, default)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise self.error(k, f"must be a finite number, got {v!r}")
        v = float(v)
        if lo is not None and (v <= lo if lo_open else v < lo):
            raise self.error(k, f"must be {'>' if lo_open else '>='} {lo:g}, got {v:g}")
        if hi is not None and v > hi:
            raise self.error(k, f"must be <= {hi:g}, got {v:g}")
        return v

    @overload
    def integer(self, k: str, default: int | EllipsisType = ..., *, lo: int | None = None,
                hi: int | None = None) -> int: ...

    @overload
    def integer(self, k: str, default: None, *, lo: int | None = None, hi: int | None = None) -> int | None: ...

    def integer(self, k: str, default: int | None | EllipsisType = ..., *, lo: int | None = None,
                hi: int | None = None) -> int | None:
        """An integer key, ``>= lo``; above ``hi`` (a limit of docs/formats/limits.md) refused."""
        v = self.raw(k, default)
        if v is None:
            return v
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.error(k, f"must be an integer, got {v!r}")
        if lo is not None and v < lo:
            raise self.error(k, f"must be >= {lo}, got {v}")
        if hi is not None and v > hi:
            raise self.error(k, f"is {v:,}; the limit is {hi:,} (docs/formats/limits.md)")
        return v

    @overload
    def strings(self, k: str, default: tuple[str, ...] | EllipsisType = ...) -> tuple[str, ...]: ...

    @overload
    def strings(self, k: str, default: None) -> tuple[str, ...] | None: ...

    def strings(self, k: str, default: tuple[str, ...] | None | EllipsisType = ...) -> tuple[str, ...] | None:
        v = self.raw(k, default)
        if not isinstance(default, EllipsisType) and v is default and not isinstance(v, list):
            return default
        if not isinstance(v, list) or not all(isinstance(x, str) for x in v) or not v:
            raise self.error(k, f"must be a non-empty list of strings, got {v!r}")
        if len(set(v)) != len(v):
            raise self.error(k, f"lists a name twice: {v!r}")
        return tuple(v)

    @overload
    def numbers(self, k: str, default: tuple[float, ...] | EllipsisType = ..., *, n: int | None = None,
                lo: float | None = None) -> tuple[float, ...]: ...

    @overload
    def numbers(self, k: str, default: None, *, n: int | None = None,
                lo: float | None = None) -> tuple[float, ...] | None: ...

    def numbers(self, k: str, default: tuple[float, ...] | None | EllipsisType = ..., *, n: int | None = None,
                lo: float | None = None) -> tuple[float, ...] | None:
        v = self.raw(k, default)
        if v is None:
            return None
        if not isinstance(default, EllipsisType) and v is default and not isinstance(v, list):
            return default
        if not isinstance(v, list) or not v or not all(
                isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in v):
            raise self.error(k, f"must be a non-empty list of finite numbers, got {v!r}")
        if n is not None and len(v) != n:
            raise self.error(k, f"must have {n} numbers, got {len(v)}")
        if lo is not None and any(x < lo for x in v):
            raise self.error(k, f"every number must be >= {lo:g}, got {v!r}")
        return tuple(float(x) for x in v)

    @overload
    def pair(self, k: str, default: tuple[float, float] | EllipsisType = ..., *,
             lo: float | None = None) -> tuple[float, float]: ...

    @overload
    def pair(self, k: str, default: None, *, lo: float | None = None) -> tuple[float, float] | None: ...

    def pair(self, k: str, default: tuple[float, float] | None | EllipsisType = ..., *,
             lo: float | None = None) -> tuple[float, float] | None:
        """Two numbers ``[a, b]`` (:meth:`numbers` with ``n=2``)."""
        v = self.numbers(k, default, n=2, lo=lo)
        return None if v is None else (v[0], v[1])

    def indices(self, k: str) -> tuple[int, ...]:
        v = self.raw(k, [])
        if not isinstance(v, list) or not all(isinstance(x, int) and not isinstance(x, bool) and x >= 0 for x in v):
            raise self.error(k, f"must be a list of row indices (integers >= 0, counting from 0), got {v!r}")
        return tuple(v)

    def sub(self, k: str, required: bool = False) -> _Table:
        return super().sub(k, ... if required else {})


def resolve_input(study_path: Path, relative: str, shipped: str, place: str) -> Path:
    """The file a study names: relative to the study file, else in the shipped ``models/`` or
    ``data/`` folder (``shipped`` is ``"models"`` or ``"data"``), else an error naming both."""
    p = Path(relative).expanduser()
    if p.is_absolute():
        candidates = [p]
    else:
        root = shipped_root()
        candidates = [study_path.parent / p, root / shipped / p, root / p]
    for c in candidates:
        try:
            found = c.is_file()
        except OSError:          # e.g. a name too long for the file system: not there
            found = False
        if found:
            return c.resolve()
    raise InputFileError(study_path, place, f"file {relative!r} not found (looked in "
                         + ", ".join(str(c) for c in candidates) + ")")


def display_path(path) -> str:
    """How a report names an input: relative to the working folder when inside it, else
    relative to the shipped folder (``models/...``, ``data/...``), else absolute."""
    p = Path(path).resolve()
    for base in (Path.cwd().resolve(), shipped_root().resolve()):
        try:
            return p.relative_to(base).as_posix()
        except ValueError:
            continue
    return str(p)


# ------------------------------------------------------------------ parsing
def _launch_vehicle(doc: _Table, path: Path) -> LaunchVehicleSettings:
    vt = doc.sub("vehicle", required=True)
    vehicle_path = resolve_input(path, vt.text("file"), "models", vt.key("file"))
    vehicle = read_vehicle(vehicle_path)
    names = tuple(vehicle.times)

    def check_times(t: _Table, k: str, default):
        got = t.strings(k, default)
        for n in got:
            if n not in names:
                raise t.error(k, f"no flight time {n!r} in {vehicle_path.name} (have {', '.join(names)})")
        return got

    flight_times = check_times(vt, "flight_times", names)
    vt.finish()

    rt = doc.sub("requirements", required=True)
    table1 = resolve_input(path, rt.text("table1"), "models", rt.key("table1"))
    base = read_requirements(table1)
    et = rt.sub("eq9", required=True)
    eq9_times = check_times(et, "flight_times", (vehicle.time(None).name,))
    bending = [m.name for m in vehicle.times[eq9_times[0]].bending]
    if not bending:
        raise et.error(None, f"{vehicle_path.name} has no bending mode for Eq. 9")
    mode = et.text("mode", bending[0])
    for t in eq9_times:
        have = [m.name for m in vehicle.times[t].bending]
        if mode not in have:
            raise et.error("mode", f"no bending mode {mode!r} at flight time {t!r} (have {', '.join(have)})")
    phi_b = et.number("phi_b_deg", -270.0, lo=-720.0, hi=360.0)
    tol = et.number("tolerance_deg", 5.0, lo=0.0, lo_open=True)
    replace = et.indices("replace_phase_rows")
    drop = et.indices("drop_phase_rows")
    for k, rows in (("replace_phase_rows", replace), ("drop_phase_rows", drop)):
        for i in rows:
            if i >= len(base.phase):
                raise et.error(k, f"{table1.name} has phase rows 0..{len(base.phase) - 1}, not {i}")
    et.finish()
    rt.finish()

    dt = doc.sub("design")
    order = dt.integer("order", None, lo=2, hi=MAX_DESIGN_ORDER)
    if order is not None and order % 2:
        raise dt.error("order", f"must be even, got {order}")
    starts = dt.integer("starts", None, lo=1, hi=MAX_DESIGN_STARTS)
    workers = dt.integer("workers", None, lo=1, hi=MAX_WORKERS)
    margins_filter = dt.text("margins_filter", "eq9", choices=("eq9", "table1", "flight"))
    dt.finish()
    modes = tuple(dict.fromkeys([f"slosh_{m.name}" for ft in vehicle.times.values() for m in ft.slosh]
                                + [m.name for ft in vehicle.times.values() for m in ft.bending]))
    flight = (parse_flight(doc.sub("flight"), len(base.phase), MAX_DESIGN_ORDER, MAX_DESIGN_STARTS,
                           vehicle.trajectory is not None, modes,
                           None if vehicle.trajectory is None
                           else (vehicle.trajectory.start_s, vehicle.trajectory.stop_s))
              if doc.has("flight") else None)
    if margins_filter == "flight" and flight is None:
        raise dt.error("margins_filter", "\"flight\" needs a [flight] table")

    st = doc.sub("dispersion")
    d_times = check_times(st, "flight_times", ())
    cases = st.integer("cases", 200, lo=1, hi=MAX_DISPERSION_CASES)
    spec: dict[str, float | tuple[float, ...]] = {}
    for k in ("bending_frequency", "bending_slope", "slosh_frequency", "normal_force_slope", "gain"):
        if st.has(k):
            spec[k] = st.number(k, lo=0.0, hi=0.9)
    for k in ("bending_damping_scale", "slosh_damping_scale", "delay_added_s"):
        if st.has(k):
            v = st.numbers(k, n=2, lo=0.0)
            if v[0] > v[1]:
                raise st.error(k, f"must be [low, high] with low <= high, got {list(v)}")
            spec[k] = v
    if st.has("delay_choices_s"):
        spec["delay_choices_s"] = st.numbers("delay_choices_s", lo=0.0)
    st.finish()

    criteria = None
    if doc.has("criteria"):
        raw = doc.raw("criteria")
        if not isinstance(raw, dict):
            raise InputFileError(path, "criteria", "must be a table")
        Criteria.from_mapping(raw, path, "criteria")          # checks names and values now
        criteria = dict(raw)
    settings = LaunchVehicleSettings(vehicle_path, flight_times, table1, eq9_times, mode, phi_b, tol, replace, drop,
                                     order, starts, workers, margins_filter, d_times, cases, spec, criteria,
                                     _disk(doc), flight)
    if flight is not None and flight.switch_times_s and not settings.dispersed_check_on:
        raise InputFileError(path, "flight.switch_times_s", "a filter schedule is judged on the dispersed cases: it "
                             "needs design.margins_filter = \"flight\", [dispersion] flight_times and the reach scan "
                             "(reach_gain_db and reach_phase_deg > 0)")
    return settings


def _disk(doc: _Table) -> DiskSettings:
    """``[disk]``: ``skew`` (-1 T-based, 0 balanced, 1 S-based), ``gain_margin_db`` and
    ``phase_margin_deg`` (the criteria of the disk-margin section; default 6 dB / 35 deg)."""
    t = doc.sub("disk")
    out = DiskSettings(t.number("skew", 0.0, lo=-10.0, hi=10.0), t.number("gain_margin_db", 6.0, lo=0.0, hi=60.0),
                       t.number("phase_margin_deg", 35.0, lo=0.0, hi=90.0))
    t.finish()
    return out


def _aircraft(doc: _Table, path: Path) -> AircraftSettings:
    dt = doc.sub("data", required=True)
    data_path = resolve_input(path, dt.text("file"), "data", dt.key("file"))
    data = read_sct(data_path)
    cfgs = dt.strings("configurations", None)
    if cfgs is not None:
        for c in cfgs:
            if c not in data.plant:
                raise dt.error("configurations", f"no configuration {c!r} in {data_path.name} "
                               f"(have {', '.join(data.configurations)})")
    band = dt.pair("band_hz", None, lo=0.0)
    if band is not None and not 0 < band[0] < band[1]:
        raise dt.error("band_hz", f"must be [lo, hi] with 0 < lo < hi, got {list(band)}")
    dt.finish()
    if data.controller is None:
        raise InputFileError(data_path, "/controller", "missing: the envelopes and margins need the control law")
    ny = len(data.outputs)

    et = doc.sub("envelopes")
    margin_db = et.number("margin_db", 8.0, lo=0.0, lo_open=True)
    crossover = et.number("crossover_hz", 1.0, lo=0.0, lo_open=True)
    min_gain = et.number("min_gain_db", -60.0, hi=-1e-9)
    weights = et.numbers("weights", None, n=ny, lo=0.0)
    if weights is not None and not any(w > 0 for w in weights):
        raise et.error("weights", "must not all be zero")
    gains = et.numbers("variable_weight_gains", None, n=ny, lo=0.0)
    if gains is not None and max(gains) > MAX_VARIABLE_WEIGHT_GAIN:
        raise et.error("variable_weight_gains", f"each gain must lie in [0, {MAX_VARIABLE_WEIGHT_GAIN:g}], "
                                                f"got {max(gains):g}")
    rows = et.raw("table_rows", None)
    if rows is not None:
        if not isinstance(rows, list) or not rows:
            raise et.error("table_rows", "must be a non-empty list of weight lists")
        out = []
        for i, r in enumerate(rows):
            if not isinstance(r, list) or len(r) != ny or not all(
                    isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) and x >= 0
                    for x in r) or not any(x > 0 for x in r):
                raise et.error(f"table_rows[{i}]", f"must be {ny} non-negative numbers (one per sensor: "
                               f"{', '.join(data.outputs)}), not all zero; got {r!r}")
            out.append(tuple(float(x) for x in r))
        rows = tuple(out)
    design_on = et.text("design_on", "minimax", choices=("weighted", "variable_weights", "minimax"))
    et.finish()

    nt = doc.sub("notch")
    sections = nt.raw("sections", "auto")
    if isinstance(sections, dict):
        for k, v in sections.items():
            if k not in data.outputs:
                raise nt.error(f"sections.{k}", f"no sensor path {k!r} (have {', '.join(data.outputs)})")
            if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= MAX_SECTIONS:
                raise nt.error(f"sections.{k}", f"must be an integer from 1 to {MAX_SECTIONS}, got {v!r}")
        missing = [o for o in data.outputs if o not in sections]
        if missing:
            raise nt.error("sections", f"gives no number of sections for {', '.join(missing)}")
        sections = dict(sections)
    elif sections != "auto" and (isinstance(sections, bool) or not isinstance(sections, int)
                                 or not 1 <= sections <= MAX_SECTIONS):
        raise nt.error("sections", f"must be \"auto\", an integer from 1 to {MAX_SECTIONS} or a table path = N, "
                                   f"got {sections!r}")
    max_sections = nt.integer("max_sections", 8, lo=1, hi=MAX_SECTIONS)
    study_paths = nt.strings("study_paths", tuple(data.outputs))
    for n in study_paths:
        if n not in data.outputs:
            raise nt.error("study_paths", f"no sensor path {n!r} (have {', '.join(data.outputs)})")
    auto = [o for o in data.outputs if sections == "auto" and o not in study_paths]
    if auto:
        raise nt.error("sections", f"\"auto\" picks N from the number-of-sections study, which does not include "
                       f"{', '.join(auto)} (notch.study_paths); give those paths a number")
    min_impr = nt.number("min_improvement_deg", 0.1, lo=0.0)
    budget = nt.raw("lag_budget", None)
    if budget is None:
        budget = (15.0, 0.5)
    elif budget == "off":
        budget = None
    elif isinstance(budget, list):
        budget = nt.pair("lag_budget", lo=0.0)
    else:
        raise nt.error("lag_budget", f"must be [percent, deg] (the acceptable lag: Bode limit + max(percent %, "
                       f"deg)) or \"off\", got {budget!r}")
    rate = nt.number("sample_rate_hz", 80.0, lo=0.0)
    analog_above = nt.number("analog_above_hz", 30.0, lo=0.0, lo_open=True)
    starts = nt.integer("starts", 3, lo=1, hi=MAX_DESIGN_STARTS)
    nt.finish()
    if rate and crossover >= rate / 2:
        raise InputFileError(path, "notch.sample_rate_hz", f"half the sample rate ({rate / 2:g} Hz) must be above "
                             f"envelopes.crossover_hz ({crossover:g} Hz)")
    return AircraftSettings(data_path, cfgs, band, margin_db, crossover, min_gain, weights, gains, rows, design_on,
                            sections, max_sections, study_paths, min_impr, budget, rate or None, analog_above,
                            starts, _disk(doc))


def _campaign(doc: _Table, path: Path, name: str) -> CampaignSettings:
    vt = doc.sub("vehicle", required=True)
    vehicle_path = resolve_input(path, vt.text("file"), "models", vt.key("file"))
    vehicle = read_vehicle(vehicle_path)
    vt.finish()
    if vehicle.trajectory is None:
        raise vt.error("file", f"{vehicle_path.name} has no trajectory table (docs/formats/vehicle-trajectory.md)")
    ct = doc.sub("campaign", required=True)
    times = ct.text("times")
    from workbench.launch_vehicle.campaign import parse_times

    try:
        ts = parse_times(times)
    except ValidationError as exc:
        raise ct.error("times", str(exc)) from None
    if ts[0] < vehicle.trajectory.start_s or ts[-1] > vehicle.trajectory.stop_s:
        raise ct.error("times", f"{times!r} leaves the table of {vehicle_path.name} "
                       f"({vehicle.trajectory.start_s:g} to {vehicle.trajectory.stop_s:g} s)")
    settings = CampaignSettings(vehicle_path, times, ct.integer("cases", lo=1),
                                Path(ct.text("data", f"reports/{name}_campaign")),
                                ct.integer("chunk_cases", DEFAULT_CHUNK_CASES, lo=1), ct.integer("workers", None, lo=1),
                                ct.text("scheduler", None))
    ct.finish()
    return settings


def parse_study(doc: dict, path) -> Study:
    """A :class:`Study` from a parsed TOML document; every fault names ``path`` and the key."""
    path = Path(path)
    root = _Table(doc, path, "")
    st = root.sub("study", required=True)
    kind = st.text("kind", choices=STUDY_KINDS)
    name = st.text("name", path.stem)
    if not _NAME.match(name):
        raise st.error("name", f"must be letters, digits, '_', '-' and '.', starting with a letter or digit "
                       f"(it names the report folder), got {name!r}")
    title = st.text("title", name)
    seed = st.integer("seed", 0, lo=0)
    description = st.raw("description", "")
    if not isinstance(description, str):
        raise st.error("description", f"must be a string, got {description!r}")
    st.finish()
    settings = (_launch_vehicle(root, path) if kind == "launch_vehicle" else
                _campaign(root, path, name) if kind == "campaign" else _aircraft(root, path))
    root.finish()
    return Study(path, name, title, kind, seed, description.strip(), settings)


def read_study(path) -> Study:
    """Read and check a study TOML file (every referenced file is opened and checked too).

    Parameters
    ----------
    path : str or os.PathLike
        The study ``.toml`` (keys in ``docs/studies.md``): ``[study]`` (kind, name,
        title, seed, description) and the kind's tables.

    Returns
    -------
    Study
        The common keys and the kind's settings (:class:`LaunchVehicleSettings`,
        :class:`AircraftSettings` or :class:`CampaignSettings`), ready for
        :func:`workbench.studies.run.run_study`.

    Raises
    ------
    InputFileError
        Naming the file and the dotted key: a missing, unknown or out-of-range key, or
        a referenced file (vehicle, requirements, SCT data) that does not read.

    References
    ----------
    seed 000 [Orr] (launch-vehicle studies: Table 1, Eq. 9); seed 001 [Singh 2008]
    (aircraft studies: sections III.A-III.C); docs/references.md.

    Examples
    --------
    >>> import workbench
    >>> from workbench.io.resources import model_path
    >>> study = workbench.read_study(model_path("studies/launch_vehicle_seed000.toml"))
    >>> study.kind, study.name
    ('launch_vehicle', 'launch_vehicle_seed000')
    """
    path = Path(path)
    return parse_study(read_toml(path), path)
