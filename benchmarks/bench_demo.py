"""Benchmark: wall time of the two shipped studies, as ``workbench demo`` runs them (issue 7).

Target: both studies (``models/studies/launch_vehicle_seed000.toml`` and
``models/studies/aircraft_seed001.toml``), computation and report writing, in under
2 minutes on the 2-core CI machine.

By default both studies run in this process exactly as ``workbench run`` runs them
(:func:`workbench.studies.common.run_study`, then :func:`workbench.report.write_report` into a
temporary folder), each stage timed; ``--demo`` instead times the ``workbench demo``
command as a subprocess (the whole demo, whatever steps it has).  Prints the times and
the ratio against the target; no timing is asserted anywhere.  Run:

    PYTHONPATH=. python benchmarks/bench_demo.py [--demo]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
STUDIES = ("launch_vehicle_seed000.toml", "aircraft_seed001.toml")
TARGET_S = 120.0


def run_in_process(out_root: Path) -> float:
    from workbench.report import QUIET, write_report
    from workbench.studies.common import read_study
    from workbench.studies.run import run_study

    total = 0.0
    for name in STUDIES:
        t0 = time.perf_counter()
        study = read_study(ROOT / "models" / "studies" / name)
        t1 = time.perf_counter()
        outcome = run_study(study, QUIET)
        t2 = time.perf_counter()
        write_report(outcome.report, out_root / study.name)
        t3 = time.perf_counter()
        total += t3 - t0
        print(f"{study.name}: read {t1 - t0:5.1f} s, run {t2 - t1:6.1f} s, report {t3 - t2:5.1f} s, "
              f"total {t3 - t0:6.1f} s ({outcome.report.verdict_text()})", flush=True)
    return total


def run_demo(out_root: Path) -> float:
    t0 = time.perf_counter()
    res = subprocess.run([sys.executable, "-m", "workbench.cli.main", "demo", "-o", str(out_root / "demo")],
                         cwd=ROOT, capture_output=True, text=True)
    seconds = time.perf_counter() - t0
    print(res.stdout[-1500:])
    if res.returncode not in (0, 1):
        print(res.stderr[-2000:], file=sys.stderr)
        raise SystemExit(f"workbench demo failed (exit {res.returncode})")
    return seconds


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--demo", action="store_true", help="time `workbench demo` as a subprocess instead")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="bench-demo-") as tmp:
        seconds = run_demo(Path(tmp)) if args.demo else run_in_process(Path(tmp))
    what = "workbench demo" if args.demo else "both studies (run + report)"
    verdict = "within" if seconds <= TARGET_S else "OVER"
    print(f"{what}: {seconds:.1f} s wall, target {TARGET_S:.0f} s: ratio {seconds / TARGET_S:.2f} of the target "
          f"({verdict} the 2-minute target)")


if __name__ == "__main__":
    main()
