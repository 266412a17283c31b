"""Section-level notch-filter design: Step 2 of seed 001 (section III.B).

Per sensor path, a cascade of ``N`` second-order notch sections (seed 001,
section III.B)::

    F_k(s) = ((s/wn)^2 + 2 zn s/wn + 1) / ((s/wd)^2 + 2 zd s/wd + 1)

is tuned to minimise the phase lag it adds at the rigid-body crossover
``w_c`` (default 1 Hz) subject to the four conditions of seed 001, III.B:

1. ``|F(jw)| <= X_env(w)`` -- the cascade's gain at or below the attenuation
   envelope at every frequency (here: minus a small ``clearance_db``);
2. ``zn < zd`` -- each section is a notch;
3. ``|F_k(jw)| < 10 dB`` -- limited bounce-back of every section;
4. ``|F(jw)| < 0.01 dB`` -- no overall amplification;

plus one engineering condition the seed states as an observation (Fig. 4:
"the low frequency gain of each filter section is 0 dB ... noninterference with
the control law gains over the rigid-body bandwidth"): ``|F| >= -ripple`` below
``passband_hz`` (default twice the crossover), without which a section moved
below the crossover would buy phase LEAD with rigid-body attenuation.

Analog and digital sections (seed 001, section II).  A digital section runs at
the flight computer's sample time ``T`` and is the Tustin transform of the
analog section pre-warped so that its numerator and denominator frequencies
land exactly at ``wn`` and ``wd``: the prototype uses ``w' = (2/T) tan(w T/2)``
for both, then ``s = (2/T)(z-1)/(z+1)``.  Its true discrete response obeys the
Tustin identity ``F_d(e^{j w T}) = F_a(j (2/T) tan(w T / 2))`` exactly, which is
how the optimiser evaluates it (and :meth:`Filter.response` cross-checks it).
Sections placed at or above ``analog_above_hz`` (seed: 30-50 Hz at an 80 Hz
computer, where digital sections lose effect near half the sample rate) are
analog.

Algorithm (deterministic).  The envelope's structure gives the starts: one
section per cluster of requirement regions (adjacent regions merged across
their smallest log gaps, the widest split when ``N`` exceeds the regions) and
a greedy deficit placement (a section at the deepest unmet requirement, its
width from the run it covers); with ``warm`` the ``N - 1`` design plus one
near-identity section (nested study, lag non-increasing in ``N``).  Each start
is optimised jointly with SLSQP (analytic Jacobians) in an exchange loop
with a trust region: the semi-infinite constraints are imposed at the local
maxima of each constraint function near activity (and their neighbours),
every step is verified on the dense verification grid (the envelope grid split
four times where there is a requirement, each section's own frequencies, and
an extension to ten times the top frequency), a step that violates there is
refused, its violators join the set and the region shrinks.  An infeasible
start goes through phase-1 steps (minimise the largest violation ``t``); if
``t`` stays positive the envelope cannot be met with ``N`` sections, and the
result says by how many dB and where.  Finally, in the nested study, the
``N`` design is never worse than the ``N - 1`` design: if no start beats it,
the result is that design plus one inactive section (``inactive_sections``).

Modules: :mod:`workbench.notch.spec` (:class:`NotchSpec`), :mod:`workbench.notch.envelope`
(:class:`PathEnvelope`, eroded envelopes, Bode and digital floors), :mod:`workbench.notch.sections`
(section responses, gradients and filters), :mod:`workbench.notch.problem` (grids, bounds,
constraints, the exchange set), :mod:`workbench.notch.optimizer` (SLSQP steps and restoration),
:mod:`workbench.notch.starts`, :mod:`workbench.notch.result` (:class:`PathDesign`,
:class:`NotchDesign`) and this one, the entry points :func:`design_path`, :func:`design_pool` and
:func:`design_filters`.
"""

from __future__ import annotations

import concurrent.futures
import math
import multiprocessing
import os
import time
from collections.abc import Mapping, Sequence

import numpy as np

from workbench.core.errors import ValidationError
from workbench.io.limits import MAX_SECTIONS
from workbench.notch._helper import helper_map, set_idle_event, stop_helper
from workbench.notch.envelope import PathEnvelope, path_envelopes
from workbench.notch.optimizer import _optimise, _Run
from workbench.notch.problem import _PathProblem
from workbench.notch.result import NotchDesign, PathDesign, _finish
from workbench.notch.sections import U_MIN
from workbench.notch.spec import NotchSpec
from workbench.notch.starts import (
    _allocation_starts,
    _cluster_start,
    _domains,
    _greedy_start,
    _insert_starts,
    _jitter,
    _split_starts,
)

__all__ = ["design_path", "design_pool", "design_filters", "METHODS"]

_HOP_JITTERS = 4          # jitters screened per basin-hopping step
_FIRST_DIV = 5            # compiled screening: every start ``short // 5`` rounds before the first cut
_SCREEN_KEEP = 4          # compiled screening: the starts still running at its last stage


def _halving(rounds: int, n: int, keep_last: int) -> list[tuple[int, int]]:
    """The compiled screening's stages ``(rounds, starts kept after)`` for ``n`` starts: every start
    ``rounds // 5`` rounds, the best third (at least ``keep_last``) ``rounds // 3`` more, the best
    ``keep_last`` the rest (2, 3 and 5 of 10), so that the survivors have run ``rounds`` rounds as every
    start does in the reference."""
    a = max(1, rounds // _FIRST_DIV)
    b = max(0, min(rounds // 3, rounds - a))
    mid = min(n, max(keep_last, math.ceil(n / 3)))
    stages = [(a, mid)]
    if b:
        stages.append((b, min(mid, keep_last)))
    if rounds - a - b > 0:
        stages.append((rounds - a - b, min(mid, keep_last)))
    stages[-1] = (stages[-1][0], min(n, keep_last))
    return stages


def _theta(x):
    """A screened start's point (a :class:`PathDesign` from the reference screening, else the array)."""
    return x.theta if isinstance(x, PathDesign) else x
# "compiled": the designer (compiled kernels, one BLAS thread, screening by successive halving);
# "reference": the designer before issue 18 (numpy, BLAS threads as they are, every start screened
# for the same number of rounds), kept for the benchmark
METHODS = ("compiled", "reference")


def _check_method(method: str) -> bool:
    """True for the compiled designer; :class:`ValidationError` for an unknown method."""
    if method not in METHODS:
        raise ValidationError(f"method: must be one of {METHODS}, got {method!r}")
    return method == "compiled"


def single_thread_blas():
    """A context in which BLAS uses one thread (restored afterwards).

    The designer's matrices are tiny (``4N x 4N`` normal equations, SLSQP on a
    few hundred rows): threads cost more than they save (3x on a loaded 2-core
    machine), and a threaded reduction's rounding depends on the thread count.
    One thread makes the result the same whatever the BLAS setting.
    """
    from threadpoolctl import threadpool_limits
    return threadpool_limits(limits=1, user_api="blas")


def design_path(envelope: PathEnvelope, n_sections: int, spec: NotchSpec | None = None, *,
                warm: PathDesign | Sequence[PathDesign] | None = None, analytic: bool = True,
                method: str = "compiled") -> PathDesign:
    """Design one path's ``n_sections``-section notch filter (seed 001, III.B).

    Starts: the three best allocations of sections to the envelope's requirement
    regions (:mod:`workbench.notch.starts`), its cluster structure and the greedy
    deficit placement; with ``warm`` (one or several ``N - 1`` designs, nested study) also each of
    them plus one near-identity section at each of the three places of largest
    Bode-weighted over-attenuation and each with every section split in two.  The starts are
    screened by short runs (an infeasible start first goes through the restoration of
    :mod:`workbench.notch.optimizer`): in the compiled designer, when there are more than eight
    (the warm starts of the nested study), by successive halving (every start ``short // 5``
    exchange rounds, ``short = spec.max_rounds // 4``; the best third continued ``short // 3``
    rounds more; the best four continued to ``short`` rounds in all), otherwise (and in the reference)
    every start ``short`` rounds; the best two and the best envelope-structure
    start are run to convergence; then ``spec.n_starts - 1`` basin-hopping steps (four
    deterministic jitters of the best, seed ``spec.seed``, each screened ``short`` rounds, the
    best finished).  Returns the feasible result with the least true lag, else the
    one closest to feasible (``feasible`` False, see :meth:`workbench.notch.result.PathDesign.message`);
    in the nested study never worse than the best ``warm`` design (plus one inactive section when no start
    beats it).  ``analytic=False`` uses finite
    differences (benchmark baseline only).  ``method`` (:data:`METHODS`): ``"compiled"``
    evaluates gains and lag with :mod:`workbench.notch._kernels` under one BLAS thread (the
    result does not depend on the thread setting) and screens by successive halving;
    ``"reference"`` is the designer before issue 18 (numpy, every start screened ``short``
    rounds; benchmark comparison).
    """
    return design_pool(envelope, n_sections, spec, warm=warm, analytic=analytic, method=method)[0]


def design_pool(envelope: PathEnvelope, n_sections: int, spec: NotchSpec | None = None, *,
                warm=None, analytic: bool = True, method: str = "compiled", lean: bool = False,
                trace: list | None = None) -> list[PathDesign]:
    """:func:`design_path`'s finished results, best first, distinct in lag (the nested study keeps the
    best few as the next ``N``'s warm starts: a beam, less dependent on one lucky or unlucky ``N``).

    ``lean``: the search of the study's extension beyond its range (:func:`workbench.notch.study.section_study`):
    no basin hopping.  On the generic fighter a jitter never gave the best design beyond N = 8 (q N = 9..15,
    p N = 9..10) while the hopping took 20 to 40 % of each design's CPU there (``benchmarks/bench_notch.py
    --trace``); inside N = 1..8 it does win (q at N = 2, 3, 4 and 7) and is kept.  No split starts either
    (they never won there, and are the costly infeasible starts), and no cut after the screening's first
    stage: every insertion and cold start runs the first two stages (``short // 5 + short // 3`` rounds),
    the best four the rest.  (Dropping the splits with the first cut kept, as for the full search, cut
    the cold start that wins q's N = 12 and the rule chose N = 16 instead of 14; without the cut, N = 14
    with 2.893 deg against 2.882, docs/notch.md.)

    ``trace`` (a list; benchmark use): one dict is appended saying where the CPU time of this design
    went (``screen_cpu_s``, ``finals_cpu_s``, ``hops_cpu_s``), the starts, and which stage gave the
    best design (``winner``: ``"warm final"``, ``"cold final"`` or ``"hop"``) with each candidate's key.
    """
    if _check_method(method):
        with single_thread_blas():
            return _design_pool(envelope, n_sections, spec, warm, analytic, True, lean, trace)
    return _design_pool(envelope, n_sections, spec, warm, analytic, False, lean, trace)


def _design_pool(envelope, n_sections, spec, warm, analytic, compiled, lean=False, trace=None) -> list[PathDesign]:
    spec = spec or NotchSpec()
    if not (isinstance(n_sections, (int, np.integer)) and 1 <= n_sections <= MAX_SECTIONS):
        raise ValidationError(f"n_sections: must be an integer from 1 to {MAX_SECTIONS} "
                              f"(docs/formats/limits.md), got {str(n_sections)[:30]}")
    envelope = envelope.eroded(spec.frequency_margin_percent)
    n = int(n_sections)
    warms = [] if warm is None else [warm] if isinstance(warm, PathDesign) else list(warm)
    warms = [w for w in warms if w.n_sections == n - 1]
    rng = np.random.default_rng([spec.seed, n, sum(map(ord, envelope.name))])
    probe = _PathProblem(envelope, spec, np.ones(n, bool) if spec.sample_rate_hz else np.zeros(n, bool))
    starts, origin = [], []          # origin: each start's kind, for the trace
    for w in warms:
        ins, spl = _insert_starts(probe, w), ([] if lean else _split_starts(w))
        starts += ins + spl
        origin += ["insert"] * len(ins) + ["split"] * len(spl)
    cold_starts = _allocation_starts(envelope, n) + [_cluster_start(envelope, n), _greedy_start(probe, n)]
    starts += cold_starts
    origin += ["cold"] * len(cold_starts)
    iters, tried = 0, 0
    short = max(2, spec.max_rounds // 4)

    def key(res, prob):
        return (0, res.phase_lag_deg) if res.feasible else (1, prob.max_violation(res.theta))

    def run(theta0, rounds=None):
        nonlocal iters, tried
        prob = _PathProblem(envelope, spec, _domains(theta0, spec), compiled)
        theta, it = _optimise(prob, theta0, analytic, rounds)
        iters += it
        tried += 1
        res = _finish(prob, theta, iters, tried)
        return key(res, prob), res

    def run_all(thetas, rounds=None):
        """``[run(t, rounds) for t in thetas]``; compiled, the runs in :func:`helper_map` (a second
        process while a core is idle), the results taken in order (the same designs either way)."""
        nonlocal iters, tried
        if not compiled:
            return [run(t, rounds) for t in thetas]
        out = []
        for theta0, (theta, it) in zip(thetas, helper_map(_optimise_start, [(envelope, spec, t, analytic, rounds)
                                                                           for t in thetas]), strict=True):
            iters += it
            tried += 1
            prob = _PathProblem(envelope, spec, _domains(theta0, spec), compiled)
            res = _finish(prob, theta, iters, tried)
            out.append((key(res, prob), res))
        return out

    def screen(thetas, keep_last, lean_cut=False):
        """Short runs of ``thetas``: every one ``short`` rounds (reference), or successive halving
        (compiled: all a few rounds, the better part continued, the best ``keep_last`` to ``short``;
        ``lean_cut``: no cut before the last stage)."""
        nonlocal iters, tried
        if not compiled or len(thetas) <= 2 * keep_last:   # a few starts (a cold design): every one in full
            return run_all(thetas, short)
        runs = helper_map(_new_run, [(envelope, spec, s, analytic) for s in thetas])
        tried += len(runs)
        alive = list(range(len(runs)))
        stages = _halving(short, len(runs), keep_last)
        if lean_cut:
            stages = [(sum(r for r, _ in stages[:-1]), len(runs)), stages[-1]]
        for rounds, keep in stages:
            for i, r in zip(alive, helper_map(_advance, [(runs[i], rounds) for i in alive]), strict=True):
                runs[i] = r
            alive = sorted(alive, key=lambda i: runs[i].key())[:keep]
        out = []
        for r in runs:
            theta, it = r.finish() if r.rounds >= short or r.done else (r.best if r.best is not None else r.theta,
                                                                        0)
            iters += r.iters + it
            out.append((r.key(), theta))
        return out

    clock = [time.process_time()]
    screened = screen(starts, _SCREEN_KEEP, lean)
    clock.append(time.process_time())
    order = sorted(range(len(starts)), key=lambda i: screened[i][0])
    # to convergence: the best two, and the best cold start (the envelope's own structure) for diversity
    cold = min(range(len(starts) - len(cold_starts), len(starts)), key=lambda i: screened[i][0])
    finals = order[:2] + ([cold] if cold not in order[:2] else [])
    done = run_all([_theta(screened[i][1]) for i in finals])
    best_key, best = min(done, key=lambda kr: kr[0])
    clock.append(time.process_time())
    for _ in range(0 if lean else max(spec.n_starts - 1, 0)):  # basin hopping (not when lean)
        hops = screen([_jitter(best.theta, rng) for _ in range(_HOP_JITTERS)], _HOP_JITTERS)
        cand = run(_theta(min(hops, key=lambda kr: kr[0])[1]))
        done.append(cand)
        if cand[0] < best_key:
            best_key, best = cand
    out: list[PathDesign] = []
    for _, res in sorted(done, key=lambda kr: kr[0]):
        if not out or abs(res.phase_lag_deg - out[-1].phase_lag_deg) > 1e-3 or res.feasible != out[-1].feasible:
            res.iterations, res.starts = iters, tried
            out.append(res)
    ref = min((w for w in warms if w.feasible), key=lambda w: w.phase_lag_deg, default=None)
    fallback = ref is not None and (not out[0].feasible or out[0].phase_lag_deg > ref.phase_lag_deg)
    if fallback:
        assert ref is not None
        out.insert(0, _with_inactive_section(envelope, ref, spec, iters, tried, compiled))
    if trace is not None:
        n_warm = len(starts) - len(cold_starts)
        kinds = [f"{'warm' if i < n_warm else 'cold'} final ({origin[i]}, screened {order.index(i) + 1})"
                 for i in finals] + ["hop"] * (len(done) - len(finals))
        trace.append({"n_sections": n, "starts": len(starts), "warm_starts": n_warm,
                      "screen_cpu_s": clock[1] - clock[0], "finals_cpu_s": clock[2] - clock[1],
                      "hops_cpu_s": time.process_time() - clock[2],
                      "candidates": [(kind, k) for kind, (k, _) in zip(kinds, done, strict=True)],
                      "winner": "N - 1 design plus an inactive section" if fallback else
                      kinds[min(range(len(done)), key=lambda i: done[i][0])]})
    return out


def _optimise_start(envelope, spec, theta0, analytic, rounds):
    """One compiled run of :func:`workbench.notch.optimizer._optimise` from ``theta0`` (for :func:`helper_map`)."""
    return _optimise(_PathProblem(envelope, spec, _domains(theta0, spec), True), theta0, analytic, rounds)


def _new_run(envelope, spec, theta0, analytic) -> _Run:
    """A compiled screening run from ``theta0`` (its restoration done; for :func:`helper_map`)."""
    return _Run(_PathProblem(envelope, spec, _domains(theta0, spec), True), theta0, analytic)


def _advance(run: _Run, rounds: int) -> _Run:
    return run.advance(rounds)


def _with_inactive_section(envelope: PathEnvelope, warm: PathDesign, spec: NotchSpec, iters: int,
                           tried: int, compiled: bool = True) -> PathDesign:
    """The ``N - 1`` design plus one inactive section (``u = U_MIN``: ~1e-5 dB deep).

    Used only when no start of the ``N``-section problem beats the ``N - 1``
    design, so that the study's lag never increases with ``N``; the result counts
    it in ``inactive_sections`` (one more section buys nothing: the selection
    rule stops there).
    """
    k = int(np.argmax(warm.theta[:, 0]))
    row = np.array([warm.theta[k, 0], warm.theta[k, 0], math.log(0.5), U_MIN])
    theta = np.vstack([warm.theta, row])
    dig = np.concatenate([warm.digital, [warm.digital[k]]])
    res = _finish(_PathProblem(envelope, spec, dig, compiled), theta, iters, tried)
    res.inactive_sections = warm.inactive_sections + 1
    return res


def design_filters(envelopes, n_sections: int | Mapping[str, int], spec: NotchSpec | None = None, *,
                   outputs: Sequence[str] | None = None, analytic: bool = True, method: str = "compiled",
                   workers: int | None = None) -> NotchDesign:
    """Design every path of an envelope set (``workbench.envelopes.design.EnvelopeResult``-like, or a
    list of :class:`PathEnvelope`) with ``n_sections`` (one number or per path name).

    The paths are independent: with ``method="compiled"`` they run in ``workers``
    forked processes (default ``min(2, cpu count)``), with the same result whatever
    ``workers``.
    """
    spec = spec or NotchSpec()
    _check_method(method)
    envs = list(envelopes) if isinstance(envelopes, (list, tuple)) else \
        path_envelopes(envelopes, spec.crossover_hz, outputs)
    tasks = [(env, n_sections[env.name] if isinstance(n_sections, Mapping) else n_sections, spec, analytic, method)
             for env in envs]
    if method == "compiled" and _parallel_workers(workers, len(tasks)) > 1:
        designs = _parallel_map(_design_one, tasks, workers)
    else:
        designs = [_design_one(*t) for t in tasks]
    return NotchDesign({env.name: d for env, d in zip(envs, designs, strict=True)}, spec,
                       getattr(envelopes, "source", ""))


def _design_one(env, n, spec, analytic, method) -> PathDesign:
    return design_path(env, n, spec, analytic=analytic, method=method)


def _parallel_workers(workers: int | None, tasks: int) -> int:
    """The number of processes for ``tasks`` independent tasks (default ``min(2, cpu count)``; 1 without fork)."""
    if "fork" not in multiprocessing.get_all_start_methods():
        return 1
    return max(1, min(min(2, os.cpu_count() or 1) if workers is None else int(workers), tasks))


# a worker's channel back to the parent for progress reports (set by the pool's initializer)
_worker_reports: list = []


def _start_worker(queue, idle) -> None:
    _worker_reports[:] = [queue]
    set_idle_event(idle)


def _run_task(fn, *args):
    """A worker's task: ``fn(*args)``, then its helper process (if any) stopped and reaped."""
    try:
        return fn(*args)
    finally:
        stop_helper()


def _report_to_parent(*item) -> None:
    """In a :func:`_parallel_map` worker with ``report``: send ``item`` to the parent's ``report``."""
    if _worker_reports:
        _worker_reports[0].put(item)


def _parallel_map(fn, tasks: Sequence[tuple], workers: int | None, report=None) -> list:
    """``[fn(*t) for t in tasks]`` in forked worker processes, in task order.

    Each task is computed on its own, deterministically, so the results do not
    depend on the number of workers.  The kernels are compiled before the fork.
    Once at most half the workers have a task left, the event of :mod:`workbench.notch._helper` is set:
    each remaining task may then take a second core for its independent runs (the same results).
    ``report(*item)`` is called in this process (from a thread) for every
    :func:`_report_to_parent` call in the workers, as it happens.
    """
    import threading

    from workbench.notch._kernels import warm_up
    warm_up()
    ctx = multiprocessing.get_context("fork")
    queue = ctx.SimpleQueue() if report is not None else None
    idle = ctx.Event()
    n_workers = _parallel_workers(workers, len(tasks))
    reader = None
    if queue is not None:
        def drain():
            while (item := queue.get()) is not None:
                report(*item)
        reader = threading.Thread(target=drain, daemon=True)
        reader.start()
    out: dict[int, object] = {}
    try:
        with concurrent.futures.ProcessPoolExecutor(max_workers=n_workers, mp_context=ctx,
                                                    initializer=_start_worker, initargs=(queue, idle)) as pool:
            futures = {pool.submit(_run_task, fn, *t): i for i, t in enumerate(tasks)}
            for fut in concurrent.futures.as_completed(futures):
                out[futures[fut]] = fut.result()
                if 2 * (len(tasks) - len(out)) <= n_workers:
                    idle.set()            # a core is free for each task still running
    finally:
        if queue is not None and reader is not None:
            queue.put(None)
            reader.join()
    return [out[i] for i in range(len(tasks))]
