"""Whole-flight stability campaigns: every margin along the trajectory over dispersed vehicles, on Dask.

:func:`run_campaign` analyses a trajectory vehicle file (docs/formats/vehicle-trajectory.md)
at every flight time of ``times_s`` for ``cases`` vehicles: case 0 is the nominal vehicle,
case ``i > 0`` the dispersed vehicle drawn from ``numpy.random.SeedSequence(seed,
spawn_key=(i,))`` (:func:`~workbench.launch_vehicle.dispersions.case_factors`), the same
perturbation at every flight time.  The work is cut into chunks, one flight time and up to
``chunk_cases`` cases each, and every chunk is one vectorized
:func:`~workbench.launch_vehicle.dispersions.run_dispersion` on a ``dask.distributed``
worker: a :class:`~distributed.LocalCluster` of worker processes (one thread each) by
default, or any running cluster (``scheduler="tcp://HOST:PORT"``); the code path is the
same.  Every case is analysed in a fixed block of :data:`BLOCK_CASES` cases (a chunk holds
whole blocks), so its margins never depend on the chunking: the results are identical,
bit for bit, whatever the number of workers and the chunk size (on workers of one
machine type and library versions: a vectorized analysis is exact to rounding only).

Output folder (written file by file, :func:`workbench.io.atomic.incremental_directory`):

* ``chunks/KEY_tTIME_cSTART-STOP.parquet``: each chunk as it completes (``KEY`` hashes the
  vehicle file, the autopilot with its filters, the seed and the dispersion); a run
  with the same inputs computes only the chunks that are missing (resume);
* ``margins.parquet``: one row per (flight time, case): ``flight_time_s``, ``case``,
  ``closed_loop_stable``, ``passed``, ``aero_gain_margin`` (dB), ``rigid_gain_margin``
  (dB), ``rigid_phase_margin`` (deg), ``delay_margin`` (s), ``<mode>_margin`` (as in the
  margins JSON: dB below 0 dB when gain-stabilized, deg when phase-stabilized),
  ``<mode>_margin_minus_required`` and ``<row>_passed`` (the verdict's rows);
* ``summary.json``: per margin and flight time the nominal value, minimum, 1/50/99
  percentiles, fraction of cases whose row passes, the worst case and its perturbation;
  per flight time the unstable and passing fractions;
* ``worst_cases.csv``: per margin and flight time, the worst case and its perturbation.

Memory is flat in the number of flight times; per flight time it holds that time's rows.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import os
import pickle
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from workbench.core.errors import InputFileError, ValidationError
from workbench.io.atomic import atomic_directory, incremental_directory, note_input
from workbench.io.numbers import finite_or_none as _num
from workbench.launch_vehicle.autopilot import PDAutopilot
from workbench.launch_vehicle.dispersions import (
    DispersionResult,
    DispersionSpec,
    analyze_loop,
    case_factors,
    dispersion_from_factors,
    run_dispersion,
)
from workbench.launch_vehicle.loop import open_loop
from workbench.launch_vehicle.margins import Criteria
from workbench.launch_vehicle.vehicle import read_vehicle

__all__ = ["RIGID_MARGINS", "BLOCK_CASES", "DEFAULT_CHUNK_CASES", "parse_times", "run_campaign", "CampaignResult",
           "chunk_margins", "local_cluster"]

RIGID_MARGINS = {"aero_gain_margin": ("dB", "aero_gain_margin_db"), "rigid_gain_margin": ("dB", "rigid_gain_margin_db"),
                 "rigid_phase_margin": ("deg", "rigid_phase_margin_deg"), "delay_margin": ("s", "delay_margin_s")}
FORMAT_VERSION = 1
BLOCK_CASES = 50
"""Cases per vectorized analysis (:func:`chunk_margins`); a chunk holds whole blocks."""
DEFAULT_CHUNK_CASES = 1000
"""Cases per task by default: one task is about 0.7 s of work on a quiet core, so Dask's few
milliseconds per task are under 1 %, and a killed campaign loses at most one task per worker."""


def parse_times(text: str) -> np.ndarray:
    """``"START:STOP:STEP"`` (s, STOP included when a whole number of steps reaches it) or
    a comma-separated list -> flight times, s, strictly increasing."""
    try:
        if ":" in text:
            start, stop, step = (float(x) for x in text.split(":"))
            if not step > 0 or stop < start:
                raise ValueError
            n = int(math.floor((stop - start) / step + 1e-9)) + 1
            t = np.round(start + step * np.arange(n), 9)
        else:
            t = np.array([float(x) for x in text.split(",")])
    except ValueError:
        raise ValidationError(f"--times {text!r}: must be START:STOP:STEP (s, STEP > 0) or T1,T2,...") from None
    if t.size == 0 or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise ValidationError(f"--times {text!r}: the flight times must be finite and increasing")
    return t


# ------------------------------------------------------------------ one chunk (on a worker)
def chunk_margins(ft, autopilot: PDAutopilot, criteria: Criteria, spec: DispersionSpec, seed: int,
                  start: int, stop: int, **grid) -> dict:
    """The margins of cases ``start .. stop-1`` of one flight time -> columns (name -> array).

    The cases are :func:`case_factors` of ``(seed, case)`` around ``ft``, analysed by
    :func:`~workbench.launch_vehicle.dispersions.run_dispersion` in fixed blocks of
    :data:`BLOCK_CASES` cases (block ``k``: cases ``k B .. (k + 1) B - 1``, always whole;
    the cases past ``stop`` are computed and dropped).  A vectorized analysis is exact only
    to rounding across batch shapes (the grid band and shared roots come from the batch,
    numpy's elementwise loops differ in the last bit with the array size), so a case is
    always computed in the same block, with the same neighbours: its margins do not
    depend on the chunk size nor on the worker.  A case that needs the dense
    (matrix-exponential) fallback would put its whole block on the numpy path, so it is
    analysed on its own (batched with a copy of itself).  Runs on the caller's threads (a
    worker limits BLAS to one thread).
    """
    if start % BLOCK_CASES:
        raise ValidationError(f"chunk_margins: start must be a multiple of {BLOCK_CASES}")
    pieces = [_block(ft, autopilot, criteria, spec, seed, b0, grid) for b0 in range(start, stop, BLOCK_CASES)]
    cols = {k: np.concatenate([p[k] for p in pieces])[:stop - start] for k in pieces[0]}
    return cols


def _block(ft, autopilot, criteria, spec, seed, b0, grid) -> dict:
    cases = np.arange(b0, b0 + BLOCK_CASES)
    fac = case_factors(spec, len(ft.bending), len(ft.slosh), seed, cases)
    cs = dispersion_from_factors(ft, fac, autopilot)
    loop = open_loop(ft, autopilot, cs.params, Kp=cs.Kp, Kd=cs.Kd, delay_s=cs.delay_s)
    if not loop.dense:                  # the usual block: run_dispersion's analysis on the loop built here
        bm, st, _, _ = analyze_loop(loop, criteria, **grid)
        parts = [(np.arange(cases.size), _columns(DispersionResult(bm, st, cs), cases.size))]
    else:
        dense = sorted(loop.dense)
        regular = np.setdiff1d(np.arange(cases.size), dense)
        parts = []
        for rows in ([regular] if regular.size else []) + [np.array([d]) for d in dense]:
            batch = rows if rows.size > 1 else np.repeat(rows, 2)       # a batch of one takes another code path
            sub = dispersion_from_factors(ft, {k: np.asarray(v)[batch] for k, v in fac.items()}, autopilot)
            dr = run_dispersion(ft, autopilot=autopilot, criteria=criteria, cases=sub, **grid)
            parts.append((rows, _columns(dr, rows.size)))
    order = np.argsort(np.concatenate([rows for rows, _ in parts]), kind="stable")
    cols = {"flight_time_s": np.full(cases.size, ft.flight_time_s), "case": cases.astype(np.int64)}
    for name in parts[0][1]:
        cols[name] = np.concatenate([c[name] for _, c in parts])[order]
    return cols


def _columns(dr, n: int) -> dict:
    """The first ``n`` cases of a dispersion result as campaign columns."""
    bm, v = dr.margins, dr.verdict
    cols = {"closed_loop_stable": np.asarray(v.stable[:n], bool), "passed": np.asarray(v.passed[:n], bool)}
    for name, (_, attr) in RIGID_MARGINS.items():
        cols[name] = np.asarray(getattr(bm, attr)[:n], float)
    gain_stab = bm.mode_stabilization()[:n] == "gain"
    for k, name in enumerate(bm.modes.names):
        cols[f"{name}_margin"] = np.where(gain_stab[:, k], -bm.mode_peak_gain_db[:n, k],
                                          bm.mode_phase_margin_deg[:n, k])
    for r, row in enumerate(v.rows):
        if row not in RIGID_MARGINS:
            cols[f"{row}_margin_minus_required"] = np.asarray(v.slack[:n, r], float)
    for r, row in enumerate(v.rows):
        cols[f"{row}_passed"] = np.asarray(v.row_pass[:n, r], bool)
    return cols


# ------------------------------------------------------------------ the plan
@dataclass(frozen=True)
class _Chunk:
    index: int          # flight-time index
    time_s: float
    start: int
    stop: int
    name: str


def _key(vehicle_path: Path, autopilots, criteria, spec, seed, grid) -> str:
    h = hashlib.sha256()
    h.update(b"workbench-lv-campaign/1\0")
    h.update(vehicle_path.read_bytes())
    h.update(pickle.dumps((autopilots, criteria, asdict(spec), int(seed), sorted(grid.items())), protocol=4))
    return h.hexdigest()


def _plan(key: str, times_s, cases: int, chunk_cases: int) -> list[_Chunk]:
    out = []
    for i, t in enumerate(times_s):
        for a in range(0, cases, chunk_cases):
            b = min(a + chunk_cases, cases)
            out.append(_Chunk(i, float(t), a, b, f"chunks/{key[:16]}_t{t:010.4f}_c{a:07d}-{b:07d}.parquet"))
    return out


# ------------------------------------------------------------------ the result
@dataclass
class CampaignResult:
    """A finished campaign: its summary document (``summary.json``), the output folder and
    the chunk counts.  ``passed``: every case passes at every flight time."""

    document: dict
    folder: Path
    reused_chunks: int = 0
    computed_chunks: int = 0
    info: dict = field(default_factory=dict)

    @property
    def passed(self) -> bool:
        """Every dispersed case meets every criterion, closed loop stable, at every flight time."""
        return all(f == 1.0 for f in self.document["closed_loop"]["passed_fraction"])

    def to_dict(self) -> dict:
        """The summary document as ``summary.json`` holds it (per margin and time: nominal,
        minimum, percentiles, fraction meeting, worst case)."""
        return self.document

    def table(self) -> str:
        """A terminal table: per margin the requirement, the worst value, where and which case."""
        s = self.document
        times = s["flight_time_s"]
        lines = [f"campaign: {s['vehicle']}: {len(times)} flight times ({times[0]:g} to {times[-1]:g} s) x "
                 f"{s['cases']} cases = {s['analyses']} analyses; chunks: {self.computed_chunks} computed, "
                 f"{self.reused_chunks} reused",
                 f"{'margin':34s} {'required':>9s} {'worst':>10s} {'at t, s':>8s} {'case':>6s} {'min pass %':>10s}"]
        for name, m in s["margins"].items():
            w = m["worst"]
            lines.append(f"{name:34s} {_fmt(m['required']):>9s} {_fmt(w['value']):>10s} {_fmt(w['flight_time_s']):>8s} "
                         f"{w['case']:>6d} {100 * min(m['fraction_passed']):>10.1f}")
        cl = s["closed_loop"]
        lines.append(f"closed loop unstable: at most {100 * max(cl['unstable_fraction']):.1f} % of the cases at one "
                     f"time; every row passes in at least {100 * min(cl['passed_fraction']):.1f} %")
        return "\n".join(lines)

    def save(self, folder) -> None:
        """Write ``summary.json`` and ``worst_cases.csv`` again, into another folder."""
        with atomic_directory(folder) as tmp:
            for name in ("summary.json", "worst_cases.csv"):
                (tmp / name).write_bytes((self.folder / name).read_bytes())


def _fmt(x):
    return "none" if x is None else f"{x:.4g}"


# ------------------------------------------------------------------ the run
def _client(workers, scheduler, client):
    """(client, cluster-to-close) for the three ways of running."""
    if client is not None:
        return client, None
    from distributed import Client

    if scheduler:
        return Client(scheduler), None
    cluster = local_cluster(workers)
    return Client(cluster), cluster


def local_cluster(workers: int | None = None):
    """The local Dask cluster a campaign starts: ``workers`` processes (default: the cores this
    process may use), one thread each, no dashboard.

    Dask's nanny starts every worker with ``MALLOC_TRIM_THRESHOLD_=65536`` (its
    ``distributed.nanny.pre-spawn-environ``), which makes glibc hand memory back to the system
    after every few small arrays: the vectorized analysis allocates thousands of them per block
    and a one-worker campaign ran 48 to 58 % slower on such workers than without it (measured by
    ``benchmarks/bench_campaign.py --dask-malloc``).  This cluster's workers keep glibc's default (dynamic)
    threshold and still get one BLAS/OpenMP thread.  Workers started by hand (``dask worker``)
    get Dask's setting unless the environment says otherwise (README).

    Returns
    -------
    distributed.LocalCluster
        Close it (or use it as a context manager) when done.
    """
    import dask
    from distributed import LocalCluster

    n = workers or (len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()) or 1
    environ = {k: v for k, v in dict(dask.config.get("distributed.nanny.pre-spawn-environ", {})).items()
               if k != "MALLOC_TRIM_THRESHOLD_"}
    environ.update({"OMP_NUM_THREADS": 1, "MKL_NUM_THREADS": 1, "OPENBLAS_NUM_THREADS": 1})
    with dask.config.set({"distributed.nanny.pre-spawn-environ": environ}):
        return LocalCluster(n_workers=int(n), threads_per_worker=1, processes=True, dashboard_address=None,
                            silence_logs=40)


def _write_chunk(folder, chunk: _Chunk, cols: dict) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    with folder.write_path(chunk.name, ".parquet") as tmp:
        pq.write_table(pa.table(cols), tmp)


def run_campaign(vehicle, times_s, cases: int, out, *, seed: int = 0, spec: DispersionSpec | None = None,
                 attitude_filter=None, rate_filter=None, autopilot_changes: dict | None = None,
                 criteria: dict | None = None, workers: int | None = None, scheduler: str | None = None, client=None,
                 chunk_cases: int = DEFAULT_CHUNK_CASES, force: bool = False, progress=None,
                 points_per_decade: int = 100, points_per_mode: int = 24) -> CampaignResult:
    """Run (or resume) a whole-flight dispersion campaign into the folder ``out``.

    Parameters
    ----------
    vehicle : path-like
        A trajectory vehicle file (docs/formats/vehicle-trajectory.md).
    times_s : sequence of float
        Flight times, s, inside the table (:func:`parse_times`).
    cases : int
        Cases per flight time, the nominal case 0 included (>= 1).
    out : path-like
        The output folder (new, or one a campaign wrote: it is resumed).
    seed : int
        Seed of the dispersed cases (case ``i`` draws from ``SeedSequence(seed, spawn_key=(i,))``).
    spec : DispersionSpec, optional
        The dispersion ranges (default :class:`DispersionSpec`).
    attitude_filter, rate_filter : Filter, optional
        Filters put on the autopilot's paths (replace the file's); ``rate_filter`` may also be a
        schedule, an object with ``filter_at(t_s)``
        (:class:`~workbench.launch_vehicle.flight_schedule.FilterSchedule`): each time flies its own.
    autopilot_changes : dict, optional
        Other :meth:`PDAutopilot.from_flight_time` changes (``sample_time_s=0`` analog, ``delay_s``).
    criteria : dict, optional
        Margin criteria (``Criteria`` keys) over the file's at every time (:meth:`Vehicle.with_criteria`,
        e.g. a study's ``[criteria]``), checked first; they enter the run's key, so a folder of a run with
        other criteria is recomputed, not resumed.
    workers : int, optional
        Worker processes of the local cluster (default: the cores this process may use).
    scheduler : str, optional
        ``tcp://HOST:PORT`` of a running Dask scheduler to use instead of a local cluster.
    client : distributed.Client, optional
        An existing client (then neither ``workers`` nor ``scheduler``).
    chunk_cases : int
        Cases per chunk (per task), rounded to whole blocks of :data:`BLOCK_CASES`; the
        results do not depend on it.
    force : bool
        Write into a folder holding files the workbench did not write (they stay).
    progress : callable, optional
        Called after every chunk with a dict: ``chunks_done``, ``chunks_total``, ``reused``,
        ``analyses_done``, ``analyses_total``, ``elapsed_s``, ``rate_per_s`` (computed
        analyses per second of this run), ``eta_s``.
    points_per_decade, points_per_mode : int
        The analysis grid (:func:`~workbench.launch_vehicle.dispersions.analyze_loop`).

    Returns
    -------
    CampaignResult
        The summary; the files are in ``out``.
    """
    if cases < 1 or chunk_cases < 1:
        raise ValidationError("run_campaign: cases and chunk_cases must be >= 1")
    if sum(x is not None for x in (workers, scheduler, client)) > 1:
        raise ValidationError("run_campaign: give workers, scheduler or client, not several")
    vehicle_path = Path(vehicle)
    if criteria:
        Criteria.from_mapping(dict(criteria), "run_campaign", "criteria")      # one line naming the key
    veh = read_vehicle(vehicle_path).with_criteria(criteria or {})
    note_input(vehicle_path)
    times_s = np.asarray(times_s, float)
    spec = spec or DispersionSpec()
    changes = dict(autopilot_changes or {})
    if attitude_filter is not None:
        changes["attitude_filter"] = attitude_filter
    rate_at = getattr(rate_filter, "filter_at", None)       # a schedule: each time its segment's filter
    if rate_filter is not None and rate_at is None:
        changes["rate_filter"] = rate_filter
    fts = [veh.at(t) for t in times_s]
    aps = [PDAutopilot.from_flight_time(ft, **({**changes, "rate_filter": rate_at(t)} if rate_at else changes))
           for ft, t in zip(fts, times_s, strict=True)]
    crits = [Criteria.from_mapping(ft.criteria, str(vehicle_path), "criteria") for ft in fts]
    grid = {"points_per_decade": points_per_decade, "points_per_mode": points_per_mode}
    key = _key(vehicle_path, aps, crits[0], spec, seed, grid)
    chunk_cases = BLOCK_CASES * max(1, round(chunk_cases / BLOCK_CASES))     # whole blocks
    plan = _plan(key, times_s, cases, chunk_cases)
    outputs = ["margins.parquet", "summary.json", "worst_cases.csv", "campaign.json"]
    with incremental_directory(out, force=force) as folder:
        wanted = {c.name for c in plan}
        folder.forget({f for f in folder.files if f.startswith("chunks/") and f.endswith(".parquet")
                       and f not in wanted})
        done = {c.name for c in plan if folder.path_of(c.name).is_file()}
        folder.plan(sorted(wanted) + outputs)
        folder.write_json("campaign.json", {
            "format": "workbench-lv-campaign-run", "version": FORMAT_VERSION, "key": key,
            "vehicle": str(vehicle_path), "flight_time_s": times_s.tolist(), "cases": cases, "seed": seed,
            "chunk_cases": chunk_cases, "dispersion": asdict(spec), "criteria": dict(criteria or {}),
            "status": "running"})
        todo = [c for c in plan if c.name not in done]
        reused = len(plan) - len(todo)
        t0 = time.monotonic()
        state = {"analyses": sum(c.stop - c.start for c in plan if c.name in done), "computed": 0, "chunks": reused}
        total = len(times_s) * cases

        def report(chunk: _Chunk | None):
            if chunk is not None:
                n = chunk.stop - chunk.start
                state["computed"] += n
                state["analyses"] += n
                state["chunks"] += 1
            elapsed = time.monotonic() - t0
            rate = state["computed"] / elapsed if elapsed > 0 else 0.0
            left = total - state["analyses"]
            if progress:
                progress({"chunks_done": state["chunks"], "chunks_total": len(plan), "reused": reused,
                          "analyses_done": state["analyses"], "analyses_total": total, "elapsed_s": elapsed,
                          "rate_per_s": rate, "eta_s": left / rate if rate > 0 else None})
        report(None)
        if todo:
            _compute(folder, todo, fts, aps, crits, spec, seed, workers, scheduler, client, grid, report,
                     vehicle_path)
        summary = _merge(folder, plan, times_s, cases, seed, spec, veh, fts)
        summary["chunks"] = {"total": len(plan), "reused": reused, "computed": len(todo)}
        folder.write_json("summary.json", summary)
        folder.write_json("campaign.json", {**json.loads(folder.path_of("campaign.json").read_text()),
                                            "status": "complete"})
    return CampaignResult(summary, Path(folder.path), reused, len(todo))


def _compute(folder, todo, fts, aps, crits, spec, seed, workers, scheduler, client, grid, report, vehicle_path):
    from distributed import as_completed

    cl, cluster = _client(workers, scheduler, client)
    futures = []
    try:
        by_time = {}
        for c in todo:
            if c.index not in by_time:        # each flight time's inputs sent once
                by_time[c.index] = cl.scatter([(fts[c.index], aps[c.index], crits[c.index])])[0]
        owner = {}
        for c in todo:
            fut = cl.submit(_run_chunk, by_time[c.index], spec, seed, c.start, c.stop, grid, pure=False)
            owner[fut.key] = c
            futures.append(fut)
        for fut in as_completed(futures):
            c = owner[fut.key]
            try:
                cols = fut.result()
            except ValidationError as exc:      # a numerical fault of this vehicle: name the file and time
                raise InputFileError(vehicle_path, f"flight_time_s {c.time_s:g} (cases {c.start} to {c.stop - 1})",
                                     str(exc)) from None
            fut.release()
            _write_chunk(folder, c, cols)
            report(c)
    finally:
        for fut in futures:
            if not fut.done():
                fut.cancel()
        if cluster is not None:
            cl.close()
            cluster.close()
        elif client is None:
            cl.close()


_ONE_THREAD: list[Any] = []


def _run_chunk(inputs, spec, seed, start, stop, grid):
    """The task on a worker: one BLAS/OpenMP thread per worker process (set once; Dask's nanny
    sets the same through the environment), then :func:`chunk_margins`."""
    if not _ONE_THREAD:
        from threadpoolctl import threadpool_limits

        _ONE_THREAD.append(threadpool_limits(1))
    ft, ap, crit = inputs
    return chunk_margins(ft, ap, crit, spec, seed, start, stop, **grid)


# ------------------------------------------------------------------ merge and summary
def _perturbation(spec, seed, case, nb, ns) -> dict:
    fac = case_factors(spec, nb, ns, seed, [case])
    return {k: np.asarray(v)[0].tolist() for k, v in fac.items()}


def _merge(folder, plan, times_s, cases, seed, spec, veh, fts) -> dict:
    """Write ``margins.parquet`` (chunk by chunk, in time then case order) and
    ``worst_cases.csv``; return the summary."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    by_time: dict[int, list[Any]] = {}
    for c in plan:
        by_time.setdefault(c.index, []).append(c)
    nb, ns = len(fts[0].bending), len(fts[0].slosh)
    margins: dict[str, Any] = {}
    closed: dict[str, list[Any]] = {"unstable_fraction": [], "passed_fraction": []}
    worst_rows: list[Any] = []
    with folder.write_path("margins.parquet", ".parquet") as tmp:
        writer = None
        try:
            for i, t in enumerate(times_s):
                table = pa.concat_tables([pq.read_table(folder.path_of(c.name)) for c in by_time[i]])
                writer = writer or pq.ParquetWriter(tmp, table.schema)
                writer.write_table(table)
                cols = {n: table.column(n).to_numpy() for n in table.column_names}
                closed["unstable_fraction"].append(float(np.mean(~cols["closed_loop_stable"])))
                closed["passed_fraction"].append(float(np.mean(cols["passed"])))
                _summarize_time(margins, cols, fts[i], float(t), spec, seed, nb, ns, worst_rows)
        finally:
            if writer is not None:
                writer.close()
    for m in margins.values():
        k = int(np.argmin(np.where(np.isnan(m["min"]), -np.inf, m["min"])))
        m["worst"] = {"value": _num(m["min"][k]), "flight_time_s": float(times_s[k]), "case": m["worst_case"][k],
                      "perturbation": m["worst_perturbation"][k]}
        for key in ("nominal", "min", "p1", "p50", "p99"):
            m[key] = [_num(x) for x in m[key]]
    _write_worst(folder, worst_rows)
    return {"format": "workbench-lv-campaign", "version": FORMAT_VERSION, "vehicle": veh.name,
            "vehicle_file": veh.path, "flight_time_s": [float(t) for t in times_s], "cases": cases,
            "analyses": cases * len(times_s), "seed": seed, "dispersion": asdict(spec),
            "case_rule": "case 0 nominal; case i > 0 from numpy SeedSequence(seed, spawn_key=(i,)), the same "
                         "perturbation at every flight time",
            "margins": margins, "closed_loop": closed}


def _summarize_time(margins, cols, ft, t, spec, seed, nb, ns, worst_rows) -> None:
    crit = Criteria.from_mapping(ft.criteria, ft.source_path, "criteria")
    case = cols["case"]
    names = list(RIGID_MARGINS) + [c[:-len("_margin_minus_required")] for c in cols
                                   if c.endswith("_margin_minus_required")]
    for name in names:
        if name in RIGID_MARGINS:
            unit, attr = RIGID_MARGINS[name]
            values, required, col = cols[name], float(getattr(crit, attr)), name
        else:
            col = f"{name}_margin_minus_required"
            values, unit, required = cols[col], "dB or deg (margin minus required)", 0.0
        m = margins.setdefault(col, {"column": col, "unit": unit, "required": required, "nominal": [], "min": [],
                                     "p1": [], "p50": [], "p99": [], "fraction_passed": [], "worst_case": [],
                                     "worst_perturbation": []})
        finite = np.where(np.isnan(values), -np.inf, values)      # a missing margin counts as the worst
        w = int(np.argmin(finite))
        m["nominal"].append(float(values[case == 0][0]) if np.any(case == 0) else math.nan)
        m["min"].append(float(values[w]))
        with np.errstate(invalid="ignore"):
            p1, p50, p99 = np.nanpercentile(values, [1, 50, 99]) if np.any(~np.isnan(values)) else (math.nan,) * 3
        m["p1"].append(float(p1))
        m["p50"].append(float(p50))
        m["p99"].append(float(p99))
        m["fraction_passed"].append(float(np.mean(cols[f"{name}_passed"])))
        m["worst_case"].append(int(case[w]))
        pert = _perturbation(spec, seed, int(case[w]), nb, ns)
        m["worst_perturbation"].append(pert)
        row = {"margin": col, "flight_time_s": t, "case": int(case[w]), "value": _num(values[w]),
               "required": required, "nominal": _num(m["nominal"][-1])}
        for k, v in pert.items():
            row.update({f"{k}[{j}]": x for j, x in enumerate(v)} if isinstance(v, list) else {k: v})
        worst_rows.append(row)


def _write_worst(folder, rows) -> None:
    buf = io.StringIO()
    fields = list(dict.fromkeys(k for r in rows for k in r))
    w = csv.DictWriter(buf, fieldnames=fields, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: ("" if v is None else (repr(v) if isinstance(v, float) else v)) for k, v in r.items()})
    folder.write_text("worst_cases.csv", buf.getvalue())
