"""Benchmark: whole-flight campaigns on Dask (issue 20) -- rate, parallel efficiency, overhead.

Vehicle: ``models/vehicles/large_booster_seed000_trajectory.toml`` (2 slosh tanks, 4 bending
modes, 50 Hz autopilot), default dispersion.

1. **In process** (the peer): the same cases, the same blocks of 50, each block one
   :func:`~workbench.launch_vehicle.dispersions.run_dispersion` call in this process (one
   BLAS thread), no Dask, no files -> analyses per second.
2. **Campaign, warm cluster** of 1 and then 2 worker processes (one thread each), the
   same analyses through :func:`~workbench.launch_vehicle.campaign.run_campaign` (Dask
   tasks, Parquet chunks, merge, summary) -> analyses per second; parallel efficiency
   ``rate(2) / (2 rate(1))``; Dask and output overhead ``1 - rate(1) / rate(in process)``
   (the campaign's default chunks, ``--chunk-cases``).  Every BLAS runs one thread (set before
   numpy is imported), in process as on a Dask worker.  The clusters are the campaign's own
   (:func:`~workbench.launch_vehicle.campaign.local_cluster`: Dask's nanny setting
   ``MALLOC_TRIM_THRESHOLD_=65536`` removed, which made a one-worker campaign 48 to 58 % slower;
   ``--dask-malloc`` keeps it, to show the difference).
   The workers are warmed first (imports, compiled kernels), as on a running cluster.
3. **Memory** (``--memory``): the peak resident memory of the campaign's own process and of its
   worker, each campaign in a fresh interpreter, at 1,000 and at 20,000 cases of one flight time:
   flat in the number of cases when the results stream to Parquet chunk by chunk.
4. **The full campaign** (``--full``): 151 flight times x 1,000 cases = 151,000 analyses,
   ``run_campaign`` from a cold start (the local cluster is started and stopped inside the
   timing) -> wall time.

Targets (2 cores): 151,000 analyses in at most 5 min; efficiency at least 85 %; overhead
under 10 %.  No timing is asserted anywhere.  The machines are shared: the load average is
printed with the numbers.
Run:  PYTHONPATH=. python benchmarks/bench_campaign.py [--times 6] [--cases 2000] [--full] [--memory]
On a machine shared with other users, parallel efficiency needs both cores: as root,
``echo 0 > /proc/sys/kernel/sched_autogroup_enabled`` (else ``nice`` acts only inside one
login session), run under ``nice -n -20``, then set it back to 1 (README's figures).
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):   # one thread in process, as a
    os.environ.setdefault(_var, "1")                                          # Dask worker has (before numpy)

import argparse  # noqa: E402
import shutil  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from threadpoolctl import threadpool_limits  # noqa: E402

from workbench.launch_vehicle.autopilot import PDAutopilot  # noqa: E402
from workbench.launch_vehicle.campaign import BLOCK_CASES, DEFAULT_CHUNK_CASES, local_cluster, run_campaign  # noqa: E402
from workbench.launch_vehicle.dispersions import (  # noqa: E402
    DispersionSpec,
    case_factors,
    dispersion_from_factors,
    run_dispersion,
)
from workbench.launch_vehicle.margins import Criteria  # noqa: E402
from workbench.launch_vehicle.vehicle import read_vehicle  # noqa: E402

TRAJ = Path(__file__).resolve().parents[1] / "models" / "vehicles" / "large_booster_seed000_trajectory.toml"


def in_process(times, cases) -> float:
    """Seconds for the analyses of ``times x cases`` by run_dispersion, block by block, here."""
    veh, spec = read_vehicle(TRAJ), DispersionSpec()
    fts = [veh.at(t) for t in times]
    aps = [PDAutopilot.from_flight_time(ft) for ft in fts]
    crit = Criteria.from_mapping(fts[0].criteria)
    t0 = time.perf_counter()
    with threadpool_limits(1):
        for ft, ap in zip(fts, aps, strict=True):
            for b0 in range(0, cases, BLOCK_CASES):
                fac = case_factors(spec, len(ft.bending), len(ft.slosh), 0, np.arange(b0, b0 + BLOCK_CASES))
                run_dispersion(ft, autopilot=ap, criteria=crit, cases=dispersion_from_factors(ft, fac, ap))
    return time.perf_counter() - t0


def on_cluster(times, cases, workers, root, chunk_cases, dask_malloc=False) -> float:
    from distributed import Client, LocalCluster

    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                           silence_logs=40) if dask_malloc else local_cluster(workers)
    with cluster, Client(cluster) as client:
        run_campaign(TRAJ, times[:1], BLOCK_CASES * workers, root / f"warm{workers}", client=client,
                     chunk_cases=BLOCK_CASES)                          # imports and kernels on every worker
        t0 = time.perf_counter()
        run_campaign(TRAJ, times, cases, root / f"run{workers}{dask_malloc}", client=client,
                     chunk_cases=chunk_cases)
        return time.perf_counter() - t0


def _peak_memory(cases: int, root: Path) -> tuple[float, float]:
    """(this process, the worker) peak resident MiB of a one-time ``cases`` campaign, measured in a
    fresh interpreter (``ru_maxrss`` of itself and of its waited-for children)."""
    import json
    import subprocess
    import sys

    code = ("import json, resource, sys\n"
            "from workbench.launch_vehicle.campaign import run_campaign\n"
            "if __name__ == '__main__':\n"
            f"    run_campaign({str(TRAJ)!r}, [64.0], {cases}, {str(root / f'mem{cases}')!r}, workers=1)\n"
            "    print(json.dumps([resource.getrusage(resource.RUSAGE_SELF).ru_maxrss,\n"
            "                      resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss]))\n")
    script = root / f"mem{cases}.py"
    script.write_text(code)
    out = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, check=True)
    me, child = json.loads(out.stdout.strip().splitlines()[-1])
    return me / 1024, child / 1024


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--times", type=int, default=6, help="flight times of the rate runs")
    ap.add_argument("--cases", type=int, default=2000, help="cases per flight time of the rate runs (x 50)")
    ap.add_argument("--chunk-cases", type=int, default=DEFAULT_CHUNK_CASES, help="cases per task")
    ap.add_argument("--dask-malloc", action="store_true",
                    help="also one worker with Dask's MALLOC_TRIM_THRESHOLD_ (the setting local_cluster removes)")
    ap.add_argument("--full", action="store_true", help="also the 151 x 1,000 campaign")
    ap.add_argument("--memory", action="store_true", help="also the peak memory at 1,000 and 20,000 cases")
    ap.add_argument("--full-cases", type=int, default=1000)
    args = ap.parse_args()
    times = np.linspace(8.0, 120.0, args.times)
    n = args.times * args.cases
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} (shared machine)")
    root = Path(tempfile.mkdtemp(prefix="bench_campaign_"))
    try:
        in_process(times[:1], BLOCK_CASES)                              # warm: imports, compiled kernels
        t_in = in_process(times, args.cases)
        t1 = on_cluster(times, args.cases, 1, root, args.chunk_cases)
        t2 = on_cluster(times, args.cases, 2, root, args.chunk_cases)
        r_in, r1, r2 = n / t_in, n / t1, n / t2
        print(f"{n} analyses ({args.times} flight times x {args.cases} cases, chunks of "
              f"{args.chunk_cases})")
        print(f"in process (run_dispersion, blocks of {BLOCK_CASES}): {t_in:.1f} s, {r_in:.0f} analyses/s, "
              f"{1e3 / r_in:.2f} ms per analysis")
        print(f"campaign, 1 worker: {t1:.1f} s, {r1:.0f} analyses/s; overhead {100 * (1 - r1 / r_in):.1f} % "
              f"(target < 10 %)")
        print(f"campaign, 2 workers: {t2:.1f} s, {r2:.0f} analyses/s; parallel efficiency "
              f"{100 * r2 / (2 * r1):.0f} % (target >= 85 %)")
        if args.dask_malloc:
            td = on_cluster(times, args.cases, 1, root, args.chunk_cases, dask_malloc=True)
            print(f"campaign, 1 worker with Dask's MALLOC_TRIM_THRESHOLD_=65536: {td:.1f} s, {n / td:.0f} "
                  f"analyses/s ({100 * (td / t1 - 1):.0f} % slower than local_cluster's worker)")
        print(f"load average after: {os.getloadavg()[0]:.1f}")
        if args.memory:
            for c in (1000, 20000):
                me, child = _peak_memory(c, root)
                print(f"memory, 1 flight time x {c} cases: campaign process {me:.0f} MiB, worker {child:.0f} MiB "
                      f"(peak resident)")
        if args.full:
            ft = np.linspace(4.0, 120.0, 151)
            t0 = time.perf_counter()
            res = run_campaign(TRAJ, ft, args.full_cases, root / "full", chunk_cases=args.chunk_cases)
            wall = time.perf_counter() - t0
            na = 151 * args.full_cases
            print(f"full campaign: 151 flight times x {args.full_cases} cases = {na} analyses in {wall:.0f} s "
                  f"({wall / 60:.1f} min, {na / wall:.0f} analyses/s, cold start, default workers; "
                  f"target <= 5 min); {res.computed_chunks} chunks; load average {os.getloadavg()[0]:.1f}")
    finally:
        shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    main()
