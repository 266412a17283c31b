"""Notch designer benchmark (issue 18): a single N = 4 design of all 5 paths, and the whole auto study.

1. All 5 sensor paths of the generic fighter at N = 4 sections: the designer
   (compiled kernels, one BLAS thread, starts screened by successive halving, paths in
   2 forked workers) against the designer as it was before issue 18
   (``method="reference"``: numpy, every start screened for the same number of rounds,
   paths one after the other, BLAS threads as they are), in the same run.  Prints both
   wall and CPU times (the machine is shared: the CPU ratio is the steadier one), the
   ratios and each path's lag for both.
2. ``--study``: the whole auto study (all five paths, N = 1..8 extended to 16, the
   lag budget, the 2-start default, as ``workbench notch ... --sections auto``) and
   the margins with the chosen filters.  The reference study took 21 minutes on a
   quiet 2-core machine (docs/notch.md), too long to rerun here: its wall time, chosen
   N and lags are the recorded figures below, and the ratio is against them.
3. ``--finite-difference``: also the N = 4 design with finite-difference SLSQP.
4. ``--trace q --trace-to 15``: where the time goes. One path's nested designs N = 1..15 (the beam
   of the study, one process, no other work), and per N the CPU seconds of the screening, the
   finals and the basin hopping, the starts, the best lag and which stage gave it
   (``design_pool(trace=...)``).  CPU seconds hardly depend on the machine's load.

    python benchmarks/bench_notch.py [--repeat 1] [--sections 4] [--study] [--workers 2]
    python benchmarks/bench_notch.py --trace q --trace-to 15
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from _timing import median_time  # noqa: E402

from workbench.envelopes.design import EnvelopeProblem, weighted_envelopes  # noqa: E402
from workbench.io.sct_hdf5 import read_sct  # noqa: E402
from workbench.notch.design import design_filters  # noqa: E402
from workbench.notch.envelope import path_envelopes  # noqa: E402
from workbench.notch.spec import NotchSpec  # noqa: E402

# the auto study before the screening by successive halving (docs/notch.md: commit 46972ce, 65 min
# wall on the shared 2-core machine at a load average of 7-17; the numpy designer before it, commit
# 9b2374c, 21 min on a quiet one): chosen N and its lag (deg) per path
REFERENCE_STUDY_S = 21 * 60.0
REFERENCE_CHOSEN = {"q": (14, 2.886), "nz": (6, 0.635), "p": (9, 1.330), "r": (6, 2.375), "ny": (4, 1.655)}


def cpu_s() -> float:
    """User + system CPU seconds of this process and its finished children (the forked workers)."""
    import resource
    a, b = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return a.ru_utime + a.ru_stime + b.ru_utime + b.ru_stime


def load() -> str:
    import os
    return f"load average {os.getloadavg()[0]:.1f}"


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=1, help="timed runs of the designer at N (median)")
    ap.add_argument("--sections", type=int, default=4)
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--study", action="store_true", help="also run the whole auto study")
    ap.add_argument("--finite-difference", action="store_true")
    ap.add_argument("--trace", metavar="PATH", help="only the per-stage trace of PATH's nested designs")
    ap.add_argument("--trace-to", type=int, default=15, metavar="N", help="last N of --trace (default 15)")
    args = ap.parse_args(argv)
    data = read_sct(ROOT / "data" / "generic_fighter_sct.h5")
    t0 = time.perf_counter()
    env = weighted_envelopes(EnvelopeProblem.from_sct(data), np.ones(len(data.outputs)))
    print(f"envelopes (weights 1,1,1,1,1): {time.perf_counter() - t0:.2f} s")
    envs = path_envelopes(env, 1.0)
    spec = NotchSpec()
    if args.trace:
        by_name = {e.name: e for e in envs}
        if args.trace not in by_name:
            ap.error(f"--trace: no path {args.trace!r} (paths: {', '.join(by_name)})")
        _trace(by_name[args.trace], spec, args.trace_to)
        return
    n = args.sections
    results = {}

    def ours():
        results["compiled"] = design_filters(envs, n, spec, workers=args.workers)

    c0 = cpu_s()
    t_ours = median_time(ours, repeat=args.repeat)
    c_ours = (cpu_s() - c0) / (args.repeat + 1)
    t0, c0 = time.perf_counter(), cpu_s()
    results["reference"] = design_filters(envs, n, spec, method="reference")
    t_ref, c_ref = time.perf_counter() - t0, cpu_s() - c0
    print(f"design of {len(envs)} paths at N = {n} ({load()}): designer {t_ours:.2f} s wall (median of "
          f"{args.repeat}), {c_ours:.1f} s CPU; reference {t_ref:.2f} s wall, {c_ref:.1f} s CPU; ratio "
          f"{t_ref / t_ours:.1f}x wall, {c_ref / c_ours:.1f}x CPU")
    cols = ["compiled", "reference"]
    if args.finite_difference:
        t0 = time.perf_counter()
        results["finite-difference"] = design_filters(envs, n, spec, analytic=False, method="reference")
        print(f"finite-difference SLSQP (reference) {time.perf_counter() - t0:.2f} s")
        cols.append("finite-difference")
    print(f"{'path':<6}{'Bode deg':>10}" + "".join(f"{c + ' deg':>22}" for c in cols))
    for name in results["compiled"].paths:
        line = f"{name:<6}{results['compiled'].paths[name].bode_limit_deg:>10.3f}"
        for c in cols:
            d = results[c].paths[name]
            line += f"{d.phase_lag_deg:>21.3f}{'' if d.feasible else '!'}"
        print(line if all(results[c].paths[name].feasible for c in cols) else line + "  (! not met)")
    if args.study:
        _study(data, envs, spec, args.workers)


def _trace(env, spec, last: int) -> None:
    """Per-N CPU seconds by stage of one path's nested designs (the study's beam of 2)."""
    from workbench.notch.design import design_pool
    print(f"path {env.name}, nested N = 1..{last} (beam 2, one process; CPU s; {load()})")
    print(f"{'N':>3}{'starts':>7}{'screen':>8}{'finals':>8}{'hops':>8}{'total':>8}{'lag deg':>9}  winner; "
          f"the finals' and hops' lags (deg; ! not feasible)")
    beam: list = []
    sums = np.zeros(3)
    for n in range(1, last + 1):
        trace: list = []
        pool = design_pool(env, n, spec, warm=beam, trace=trace)
        beam = [d for d in pool if d.feasible][:2] or pool[:1]
        t = trace[0]
        parts = np.array([t["screen_cpu_s"], t["finals_cpu_s"], t["hops_cpu_s"]])
        sums += parts
        cands = " ".join(f"{k[1]:.3f}" + ("" if k[0] == 0 else "!") for _, k in t["candidates"])
        print(f"{n:>3}{t['starts']:>7}" + "".join(f"{x:>8.1f}" for x in parts) + f"{parts.sum():>8.1f}"
              f"{pool[0].phase_lag_deg:>9.3f}  {t['winner']}; {cands}")
    pct = 100 * sums / max(sums.sum(), 1e-9)
    print(f"all: screening {sums[0]:.0f} s ({pct[0]:.0f} %), finals {sums[1]:.0f} s ({pct[1]:.0f} %), "
          f"basin hopping {sums[2]:.0f} s ({pct[2]:.0f} %)")


def _study(data, envs, spec, workers) -> None:
    from workbench.notch.study import LagBudget, section_study
    from workbench.notch.verify import verify_margins

    t0, c0, l0 = time.perf_counter(), cpu_s(), load()
    study = section_study(envs, 8, spec, extend_to=16, lag_budget=LagBudget(15, 0.5), workers=workers)
    t_study, c_study = time.perf_counter() - t0, cpu_s() - c0
    check = verify_margins(data, study.design_at().filters)
    print(f"\nauto study (5 paths, N = 1..8 extended to 16, lag budget, 2 starts; {l0} at the start, "
          f"{load()} at the end): {t_study:.1f} s wall, {c_study:.0f} s CPU; reference "
          f"{REFERENCE_STUDY_S:.0f} s (recorded, docs/notch.md), ratio {REFERENCE_STUDY_S / t_study:.1f}x")
    print(study.table())
    print(f"\n{'path':<6}{'N':>4}{'lag deg':>10}{'ref N':>7}{'ref lag':>9}{'diff':>8}  below Bode?")
    for p, ds in study.designs.items():
        c = study.chosen[p]
        d = ds[c - 1]
        rn, rl = REFERENCE_CHOSEN.get(p, (0, float("nan")))
        below = any(x.phase_lag_deg < x.bode_limit_deg for x in ds)
        print(f"{p:<6}{c:>4}{d.phase_lag_deg:>10.3f}{rn:>7}{rl:>9.3f}{d.phase_lag_deg - rl:>+8.3f}  "
              f"{'YES' if below else 'no'}")
    for name, res in (("exact", check.exact), ("bound", check.bound)):
        worst = min(res.rows, key=lambda r: r.margin_db)
        print(f"margins with the chosen filters ({name}): {'all met' if res.passed else 'NOT met'}, smallest "
              f"{worst.margin_db:.2f} dB ({worst.point} {worst.loop})")


if __name__ == "__main__":
    main()
