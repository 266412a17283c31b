"""``workbench campaign``: every margin along the trajectory over dispersed vehicles, on Dask.

A thin shell over :func:`workbench.launch_vehicle.campaign.run_campaign`: parses the
flight times and options, shows progress (analyses done, rate, time left) on stderr and
prints the summary table.  Exit 0 when every case passes at every flight time, 1
otherwise, 2 on bad input.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Any

from workbench.cli._args import add_quiet, non_negative_int, positive_int


def add_parser(sub) -> None:
    p = sub.add_parser(
        "campaign", help="margins along the whole trajectory over dispersed vehicles (Dask)",
        description="Analyse a trajectory vehicle file (docs/formats/vehicle-trajectory.md) at every flight time "
                    "of --times for --cases vehicles (case 0 nominal, case i dispersed from SeedSequence(seed, i)), "
                    "on a dask.distributed LocalCluster (--workers) or a running cluster (--scheduler). Writes "
                    "OUT/margins.parquet, OUT/summary.json, OUT/worst_cases.csv; a rerun with the same arguments "
                    "resumes (reuses the finished chunks). Exit 0 every case passes, 1 some case fails, 2 bad input.")
    p.add_argument("vehicle", type=Path, metavar="VEHICLE.toml")
    p.add_argument("--times", required=True, metavar="START:STOP:STEP",
                   help="flight times, s (STOP included), or a list T1,T2,...")
    p.add_argument("--cases", type=positive_int, required=True, metavar="N",
                   help="cases per flight time, the nominal case 0 included")
    p.add_argument("--seed", type=non_negative_int, default=0, metavar="S", help="seed of the dispersed cases")
    p.add_argument("--filters", nargs="+", default=[], metavar="[rate=|attitude=]FILTER.json",
                   help="filter JSON files on the autopilot paths (as in workbench margins)")
    p.add_argument("--analog", action="store_true", help="treat the autopilot as analog")
    p.add_argument("--delay-s", type=float, metavar="SECONDS", help="replace the file's loop delay, s")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=positive_int, metavar="N",
                       help="worker processes of the local cluster (default: the cores)")
    where.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="use a running Dask scheduler")
    p.add_argument("--chunk-cases", type=positive_int, metavar="K",
                   help="cases per task (default 1000, rounded to blocks of 50; the results do not depend on it)")
    p.add_argument("-o", "--output", type=Path, required=True, metavar="OUT", help="output folder")
    p.add_argument("--force", action="store_true",
                   help="write into a folder holding files the workbench did not write (they stay)")
    p.add_argument("--no-figures", action="store_true",
                   help="do not draw OUT/figures/ (each margin against flight time, the unstable fraction)")
    add_quiet(p)
    p.set_defaults(func=run)


def _duration(s) -> str:
    if s is None:
        return "?"
    return f"{s:.0f} s" if s < 90 else f"{int(s // 60)} min {s % 60:02.0f} s"


class _Progress:
    """Progress lines on stderr: at most one every few seconds (redrawn in place on a terminal)."""

    def __init__(self, quiet: bool, interval_s: float = 5.0):
        self.quiet, self.interval, self.last = quiet, interval_s, -float("inf")
        self.tty = sys.stderr.isatty()

    def __call__(self, e: dict) -> None:
        if self.quiet:
            return
        now = time.monotonic()
        final = e["chunks_done"] == e["chunks_total"]
        if not final and now - self.last < (0.5 if self.tty else self.interval) and e["chunks_done"] != e["reused"]:
            return
        self.last = now
        when = f"done in {_duration(e['elapsed_s'])}" if final else f"{_duration(e['eta_s'])} left"
        line = (f"campaign: {e['analyses_done']}/{e['analyses_total']} analyses "
                f"({e['chunks_done']}/{e['chunks_total']} chunks, {e['reused']} reused), "
                f"{e['rate_per_s']:.0f}/s, {when}")
        sys.stderr.write(("\r" + line + "\x1b[K" + ("\n" if final else "")) if self.tty else line + "\n")
        sys.stderr.flush()


def _figures(summary: dict, out: Path, force: bool) -> None:
    """``OUT/figures/*.png``, listed in the folder's manifest before they are drawn."""
    from workbench.figures import save_figure
    from workbench.figures.campaign import margin_figure, unstable_fraction_figure
    from workbench.io.atomic import incremental_directory

    figs: dict[str, tuple[Any, Any]] = {f"figures/margin_{c}.png": (margin_figure, c) for c in summary["margins"]}
    figs["figures/unstable_fraction.png"] = (unstable_fraction_figure, None)
    with incremental_directory(out, force=force) as folder:
        folder.plan(figs)
        for rel, (draw, column) in figs.items():
            folder.path_of(rel).parent.mkdir(exist_ok=True)
            save_figure(draw(summary, column) if column else draw(summary), folder.path_of(rel))


def run(args) -> int:
    from workbench.cli.margins import _filters
    from workbench.io.atomic import check_output_folder
    from workbench.launch_vehicle.campaign import DEFAULT_CHUNK_CASES, parse_times, run_campaign

    times = parse_times(args.times)
    check_output_folder(args.output, force=args.force)
    changes = {"sample_time_s": 0.0} if args.analog else {}
    if args.delay_s is not None:
        changes["delay_s"] = args.delay_s
    result = run_campaign(args.vehicle, times, args.cases, args.output, seed=args.seed, **_filters(args.filters),
                          autopilot_changes=changes, workers=args.workers, scheduler=args.scheduler,
                          chunk_cases=args.chunk_cases or DEFAULT_CHUNK_CASES, force=args.force,
                          progress=_Progress(args.quiet))
    if not args.no_figures:
        _figures(result.to_dict(), args.output, args.force)
    print(result.table())
    print(f"reused {result.reused_chunks} of {result.reused_chunks + result.computed_chunks} chunks; "
          f"wrote {args.output}/margins.parquet, summary.json, worst_cases.csv"
          f"{'' if args.no_figures else ', figures/'}")
    return 0 if result.passed else 1
