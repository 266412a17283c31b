"""A second core for one path's design once the study's other paths are done (issue 18).

The study runs its paths in forked workers (:func:`workbench.notch.design._parallel_map`); the
longest path (q on the generic fighter, N = 1..15) then runs alone on one core for the last
minute or so.  The parent sets a shared event (:func:`set_idle_event`) when fewer tasks are
left than half the workers; a worker that sees it forks one helper process and hands it half
of each batch of independent work (the screening's runs of one stage, the finals).  Each item is
computed on its own and the results are gathered in item order, never by completion time, so the
designs are the same, bit for bit, with or without the helper.  Package-internal.
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Callable, Sequence

_idle = None          # a multiprocessing Event: set while a core is free (set in the workers by the pool)
_helper: list = []    # [process, connection] of this worker's helper, once started


def set_idle_event(event) -> None:
    global _idle
    _idle = event


def _serve(conn) -> None:
    """The helper's loop: ``(fn, items)`` in, ``[fn(*item) for item in items]`` out; None stops it."""
    while (job := conn.recv()) is not None:
        fn, items = job
        try:
            conn.send((True, [fn(*item) for item in items]))
        except Exception as exc:          # handed back to the worker, which raises it
            conn.send((False, RuntimeError(f"notch helper process: {exc!r}")))
    conn.close()


def _connection():
    if not _helper:
        ctx = multiprocessing.get_context("fork")
        mine, theirs = ctx.Pipe()
        proc = ctx.Process(target=_serve, args=(theirs,), daemon=True)
        proc.start()
        theirs.close()
        _helper[:] = [proc, mine]
    return _helper[1]


def helper_map(fn: Callable, items: Sequence[tuple]) -> list:
    """``[fn(*item) for item in items]``; while a core is idle, every other item in the helper process.

    ``fn`` must be a module-level function and the items and results picklable.
    """
    items = list(items)
    if len(items) < 2 or _idle is None or not _idle.is_set():
        return [fn(*item) for item in items]
    conn = _connection()
    conn.send((fn, items[1::2]))
    out = [None] * len(items)
    try:
        out[::2] = [fn(*item) for item in items[::2]]
    except BaseException:
        stop_helper()           # its reply to this job is never read: a later job must not take it
        raise
    ok, theirs = conn.recv()
    if not ok:
        stop_helper()
        raise theirs
    out[1::2] = theirs
    return out


def stop_helper() -> None:
    """Stop and reap this process's helper (its CPU time then counts in the worker's children)."""
    if _helper:
        proc, conn = _helper
        _helper.clear()
        conn.send(None)
        conn.close()
        proc.join()
