"""``workbench demo``: run the built-in examples into ``reports/demo``.

Each step is one of the workbench's own commands on the shipped models and
data, so a new user sees the pipeline work end to end and can repeat any step
by hand.  A step whose requirements or margins are not met (exit 1) is a
finding, shown in the summary; a step that cannot run (exit 2) fails the demo.
The output folder is replaced only when every step has run.
"""

from __future__ import annotations

import time
from pathlib import Path

from .._files import atomic_directory
from ..resources import data_path, model_path


def steps(out: Path) -> list[tuple[str, list[str]]]:
    """The demo's steps: (title, command-line arguments), writing under ``out``."""
    table1 = model_path("filters/seed000_table1.toml")
    fighter = data_path("generic_fighter_sct.h5")
    booster = model_path("vehicles/large_booster_seed000.toml")
    return [
        ("Seed-000-like booster at max-q, margins without bending filter (Eq. 7)",
         ["margins", str(booster), "--time", "max_q", "--json", str(out / "booster_margins_unfiltered.json"),
          "--save-response", str(out / "booster_open_loop_unfiltered.h5")]),
        ("Seed 000 Table 1 bending filter (z-plane goal attainment)",
         ["design-filter", str(table1), "-o", str(out / "bending_filter")]),
        ("Seed-000-like booster at max-q with the Table 1 filter on the rate gyro path",
         ["margins", str(booster), "--time", "max_q", "--filters", f"rate={out / 'bending_filter' / 'filter.json'}",
          "--json", str(out / "booster_margins_table1_filter.json")]),
        ("Generic fighter SCT margins without notch filters (seed 001 Eq. 1-2)",
         ["sct", "margins", str(fighter), "--json", str(out / "sct_margins_unfiltered.json"),
          "--csv", str(out / "sct_margins_unfiltered.csv")]),
        ("Generic fighter optimal attenuation envelopes, weights 1,1,1,1,1 (seed 001 Step 1)",
         ["envelopes", str(fighter), "--weights", "1,1,1,1,1", "-o", str(out / "envelopes")]),
    ]


def add_parser(sub) -> None:
    p = sub.add_parser("demo", help="run the built-in examples into reports/demo",
                       description="Run the built-in examples (shipped models and data) with the workbench's "
                                   "own commands and write their results under OUT (default reports/demo). "
                                   "Exit 0 when every step ran (unmet requirements are findings, listed), "
                                   "2 when a step could not run.")
    p.add_argument("-o", "--output", type=Path, default=Path("reports/demo"), metavar="OUT")
    p.set_defaults(func=run)


class _StepFailed(Exception):
    def __init__(self, title: str, rc: int):
        super().__init__(title)
        self.title, self.rc = title, rc


def run(args) -> int:
    from .main import main

    out = Path(args.output)
    summary = []
    try:
        with atomic_directory(out) as tmp:
            for title, argv in steps(tmp):
                print(f"\n== {title}\n   workbench {' '.join(argv)}".replace(str(tmp), str(out)), flush=True)
                t0 = time.perf_counter()
                rc = main(argv)
                summary.append((title, rc, time.perf_counter() - t0))
                if rc not in (0, 1):
                    raise _StepFailed(title, rc)  # leaves the previous OUT untouched
    except _StepFailed as exc:
        print(f"workbench demo: step failed (exit {exc.rc}): {exc.title}; {out} left as it was")
        return exc.rc
    print("\nDemo summary:")
    for title, rc, seconds in summary:
        print(f"  {'all met ' if rc == 0 else 'findings'}  {seconds:6.1f} s  {title}")
    print(f"wrote {out}/")
    return 0
