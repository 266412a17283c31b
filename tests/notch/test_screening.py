"""The compiled designer's screening: resumable exchange runs and the successive-halving stages (issue 18)."""

import numpy as np
import pytest

from tests.notch.test_kernels import _envelope
from workbench.notch.design import _halving
from workbench.notch.optimizer import _optimise, _Run
from workbench.notch.problem import _PathProblem
from workbench.notch.spec import NotchSpec
from workbench.notch.starts import _cluster_start, _domains


@pytest.mark.parametrize("rounds, n, keep", [(10, 39, 4), (10, 5, 4), (10, 4, 4), (2, 9, 4), (3, 12, 1), (1, 7, 2)])
def test_halving_survivors_run_every_round_of_the_reference_screening(rounds, n, keep):
    stages = _halving(rounds, n, keep)
    assert sum(r for r, _ in stages) == rounds                  # the survivors: as many rounds as every start had
    kept = [k for _, k in stages]
    assert kept == sorted(kept, reverse=True) and kept[-1] == min(n, keep)
    assert kept[0] <= n and all(r >= 1 for r, _ in stages)


def test_a_run_continued_is_the_run_in_one_go():
    env = _envelope("q", ((9.0, 0.15), (17.0, 0.1)))
    spec = NotchSpec(n_starts=1, max_rounds=12)
    theta0 = _cluster_start(env, 2)

    def prob():
        return _PathProblem(env, spec, _domains(theta0, spec))

    whole, it_whole = _optimise(prob(), theta0, max_rounds=7)
    run = _Run(prob(), theta0)
    run.advance(2).advance(3)
    key_mid = run.key()
    run.advance(2)
    parts, it_parts = run.finish()
    assert np.array_equal(whole, parts) and it_whole == it_parts
    assert run.key() <= key_mid                                   # the ranking key never gets worse


def test_the_trace_says_where_the_time_went_and_changes_nothing():
    from workbench.notch.design import design_pool
    env = _envelope("q", ((9.0, 0.15), (17.0, 0.1)))
    spec = NotchSpec(n_starts=2, max_rounds=12)
    one = design_pool(env, 1, spec)
    trace: list = []
    plain = design_pool(env, 2, spec, warm=one[:2])
    traced = design_pool(env, 2, spec, warm=one[:2], trace=trace)
    assert [d.phase_lag_deg for d in traced] == pytest.approx([d.phase_lag_deg for d in plain], abs=1e-9)
    (t,) = trace
    assert t["n_sections"] == 2 and t["starts"] > t["warm_starts"] > 0
    assert all(t[k] >= 0.0 for k in ("screen_cpu_s", "finals_cpu_s", "hops_cpu_s"))
    kinds = [k for k, _ in t["candidates"]]
    assert kinds.count("hop") == spec.n_starts - 1
    assert all(k == "hop" or k.startswith(("warm final (", "cold final (")) for k in kinds)
    best = min(key for _, key in t["candidates"])
    assert t["winner"] == "N - 1 design plus an inactive section" or \
        (best == (0, pytest.approx(traced[0].phase_lag_deg)) and t["winner"] in kinds)


def test_the_lean_search_has_no_split_starts_and_no_basin_hopping():
    from workbench.notch.design import design_pool
    env = _envelope("q", ((9.0, 0.15), (17.0, 0.1)))
    spec = NotchSpec(n_starts=2, max_rounds=12)
    one = design_pool(env, 1, spec)
    full: list = []
    lean: list = []
    design_pool(env, 2, spec, warm=one[:2], trace=full)
    res = design_pool(env, 2, spec, warm=one[:2], lean=True, trace=lean)
    splits = sum(w.n_sections for w in one[:2])                       # each warm design: one split per section
    assert (lean[0]["starts"], lean[0]["warm_starts"]) == (full[0]["starts"] - splits,
                                                           full[0]["warm_starts"] - splits)
    assert [k for k, _ in lean[0]["candidates"] if k == "hop"] == []
    assert [k for k, _ in full[0]["candidates"] if k == "hop"] == ["hop"] * (spec.n_starts - 1)
    assert res[0].n_sections == 2 and res[0].phase_lag_deg <= min(d.phase_lag_deg for d in one if d.feasible) + 1e-9


def test_a_second_process_for_the_runs_changes_no_bit():
    """With the idle event set, the screening's runs and the finals go half to a helper process
    (:mod:`workbench.notch._helper`); the designs, iterations and starts are the same, bit for bit."""
    import multiprocessing

    from workbench.notch import _helper
    from workbench.notch.design import design_pool
    env = _envelope("q", ((9.0, 0.15), (17.0, 0.1)))
    spec = NotchSpec(n_starts=2, max_rounds=12)
    one = design_pool(env, 1, spec)
    alone = design_pool(env, 2, spec, warm=one[:2])
    idle = multiprocessing.get_context("fork").Event()
    idle.set()
    _helper.set_idle_event(idle)
    try:
        helped = design_pool(env, 2, spec, warm=one[:2])
        assert _helper._helper                                        # the helper did run
    finally:
        _helper.stop_helper()
        _helper.set_idle_event(None)
    assert len(helped) == len(alone)
    for a, b in zip(alone, helped, strict=True):
        assert np.array_equal(a.theta, b.theta) and (a.iterations, a.starts) == (b.iterations, b.starts)


def test_the_helper_gives_items_in_order_and_hands_back_its_errors():
    import math
    import multiprocessing

    from workbench.notch import _helper
    idle = multiprocessing.get_context("fork").Event()
    assert _helper.helper_map(math.sqrt, [(4.0,), (9.0,)]) == [2.0, 3.0]     # no event: in this process
    idle.set()
    _helper.set_idle_event(idle)
    try:
        assert _helper.helper_map(math.sqrt, [(x * x,) for x in range(7)]) == [float(x) for x in range(7)]
        with pytest.raises(RuntimeError, match="helper process"):
            _helper.helper_map(math.sqrt, [(4.0,), (-1.0,)])                  # the second item fails in the helper
        assert not _helper._helper                                            # and the helper was stopped
        with pytest.raises(ValueError):
            _helper.helper_map(math.sqrt, [(-1.0,), (16.0,)])                 # the first fails here, the helper's
        assert _helper.helper_map(math.sqrt, [(25.0,), (36.0,)]) == [5.0, 6.0]  # reply is not read by the next job
    finally:
        _helper.stop_helper()
        _helper.set_idle_event(None)
