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


def interleaved_times(ours, peer, blocks: int = 9, ours_per_block: int = 10,
                      peer_per_block: int = 3) -> tuple[float, float]:
    """Median wall times (s) of ``ours()`` and ``peer()`` timed in alternating blocks.

    On a shared machine the load changes within seconds; alternating blocks give
    both sides the same conditions, and the medians discard the spikes.
    """
    ours()
    peer()
    t_ours, t_peer = [], []
    for _ in range(blocks):
        for fn, n, out in ((ours, ours_per_block, t_ours), (peer, peer_per_block, t_peer)):
            for _ in range(n):
                t0 = time.perf_counter()
                fn()
                out.append(time.perf_counter() - t0)
    return float(np.median(t_ours)), float(np.median(t_peer))


def report(name: str, ours: float, peer: float, peer_name: str, target: str) -> None:
    print(f"{name}: workbench {ours * 1e3:.2f} ms, {peer_name} {peer * 1e3:.2f} ms, "
          f"ratio {peer / ours:.1f}x ({target})")
