"""``workbench demo``: run the built-in examples into ``reports/``.

It runs every capability that has landed on the shipped models and data, so a
new user sees the whole pipeline work; it must never fail on a clean install.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .._files import atomic_directory
from ..c_header import write_c_header
from ..filter_json import write_filter
from ..filters import Filter
from ..requirements import check_filter, read_requirements
from ..resources import model_path


def add_parser(sub) -> None:
    p = sub.add_parser("demo", help="run the built-in examples into reports/",
                       description="Run the built-in examples (shipped models and data) and write "
                                   "their results under OUT (default reports/demo).")
    p.add_argument("-o", "--output", type=Path, default=Path("reports/demo"), metavar="OUT")
    p.set_defaults(func=run)


def run(args) -> int:
    out = Path(args.output)
    with atomic_directory(out) as tmp:
        req = read_requirements(model_path("filters/seed000_table1.toml"))
        # A classical reference: an 8th-order elliptic low-pass at the Table 1 sample time,
        # to show what Table 1 asks beyond a textbook filter.
        import scipy.signal as ss

        z, p, k = ss.ellip(8, 1.0, 40.0, 1.9, fs=1 / req.sample_time_s, output="zpk")
        ref = Filter.from_zpk(z, p, k, "z", req.sample_time_s, name="elliptic reference (8th order)")
        report = check_filter(ref, req)
        write_filter(ref, tmp / "elliptic_reference.json")
        report.write_csv(tmp / "elliptic_reference_requirements.csv")
        write_c_header(ref, tmp / "elliptic_reference.h")
        print(f"Seed 000 Table 1 against an 8th-order elliptic low-pass ({int(np.sum([r.passed for r in report.rows]))}"
              f" of {len(report.rows)} rows pass):")
        print(report.table())
    print(f"wrote {out}/")
    return 0
