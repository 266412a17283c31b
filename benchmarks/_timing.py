"""Timing helper shared by the benchmarks: median of repeated runs."""

import time

import numpy as np


def median_time(fn, repeat: int = 7, number: int = 1) -> float:
    """Median wall time in seconds of ``fn()`` over ``repeat`` runs of ``number`` calls."""
    fn()  # warm up (imports, caches)
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        times.append((time.perf_counter() - t0) / number)
    return float(np.median(times))


def report(name: str, ours: float, peer: float, peer_name: str, target: str) -> None:
    print(f"{name}: workbench {ours * 1e3:.2f} ms, {peer_name} {peer * 1e3:.2f} ms, "
          f"ratio {peer / ours:.1f}x ({target})")
