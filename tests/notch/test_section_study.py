"""Number-of-sections study (seed 001, III.C, Fig. 6), detuned designs and eroded envelopes."""

import numpy as np
import pytest

from workbench.core.errors import ValidationError
from workbench.core.filters import Filter, notch_section
from workbench.io.sct_hdf5 import SCTData
from workbench.notch.envelope import PathEnvelope
from workbench.notch.spec import NotchSpec
from workbench.notch.study import LagBudget, choose_sections, section_study

GRID = np.geomspace(0.1, 100.0, 700)


def test_choose_sections_rule():
    lags = [10.0, 6.0, 5.0, 4.95, 4.9, 4.86]
    assert choose_sections(lags, min_improvement_deg=0.1) == 3      # 5.0 -> 4.95 gains 0.05 < 0.1, later less
    assert choose_sections(lags, min_improvement_deg=1.5) == 2      # 6 -> 5 gains 1.0 < 1.5
    # a plateau then a drop: 5.0 -> 4.95 -> 4.9 gains little, but 4.9 -> 4.0 gains 0.9; the rule does not stop
    # at the plateau (from N = 3 to 6 the average gain is 0.33 deg per section)
    lags = [10.0, 6.0, 5.0, 4.95, 4.9, 4.0]
    assert choose_sections(lags, min_improvement_deg=0.1) == 6
    assert choose_sections(lags, min_improvement_deg=0.4) == 3      # 1.0/3 per section < 0.4 from N = 3
    assert choose_sections(lags, min_improvement_deg=1.5) == 2
    assert choose_sections(lags, min_improvement_deg=0.0) == 6      # never stops early
    assert choose_sections(lags, [False, False, True, True, True, True], 5.0) == 3   # first feasible pair
    assert choose_sections([3.0]) == 1
    with pytest.raises(ValidationError):
        choose_sections([])


def _three_mode_envelope():
    known = Filter([notch_section(2 * np.pi * f, 0.02, 2 * np.pi * f, z)
                    for f, z in ((7.0, 0.15), (13.0, 0.1), (19.0, 0.08))])
    g = np.minimum(known.gain_db(GRID) + 1.0, 0.0)
    g[g > -0.05] = 0.0
    return PathEnvelope("q", GRID, g)


def test_study_lag_decreases_toward_the_bode_floor():
    env = _three_mode_envelope()
    study = section_study([env], 3, NotchSpec(sample_rate_hz=None, n_starts=1), min_improvement_deg=0.1,
                          extend_to=0)
    ds = study.designs["q"]
    lags = [d.phase_lag_deg for d in ds]
    assert [d.n_sections for d in ds] == [1, 2, 3]
    assert ds[-1].feasible
    assert all(b <= a + 1e-9 for a, b in zip(lags, lags[1:], strict=False))     # nested: never worse with N + 1
    assert all(lag >= env.bode_limit_deg - 0.02 for lag in lags)             # Bode limit is a floor
    assert lags[-1] < lags[0]
    n = study.chosen["q"]
    assert n == choose_sections(lags, [d.feasible for d in ds], 0.1)
    csv_text = study.to_csv().splitlines()
    assert csv_text[0].startswith("path,n_sections,phase_lag_deg,bode_limit_deg") and len(csv_text) == 4
    assert "Bode" in study.table()
    picked = study.design_at()
    assert picked.paths["q"].n_sections == n
    with pytest.raises(ValidationError):
        study.design_at(5)


def _siso_data():
    """One sensor, one actuator: P = k w0^2 / (s^2 + 2 z w0 s + w0^2) per configuration, C = 1."""
    s = 2j * np.pi * GRID
    plant = {}
    for name, f0 in (("light", 12.5), ("heavy", 11.5)):
        w0 = 2 * np.pi * f0
        p = 0.06 * w0 ** 2 / (s ** 2 + 2 * 0.02 * w0 * s + w0 ** 2)
        plant[name] = p[:, None, None]
    return SCTData(GRID, ("de",), ("q",), plant, np.ones((GRID.size, 1, 1), complex),
                   structural_band_hz=(4.0, 60.0))


# ------------------------------------------------------------------ the study's extension beyond max_sections
class _FakePool:
    """Stands in for ``design_pool``: lags from a known curve per path, and a record of the calls (path, N,
    N of the warm starts) so that the nesting can be checked without running the optimiser."""

    def __init__(self, curves):
        self.curves, self.calls, self.lean = curves, [], []

    def __call__(self, env, n, spec, warm=(), method="compiled", lean=False):
        from types import SimpleNamespace

        self.calls.append((env.name, n, sorted(w.n_sections for w in warm)))
        self.lean.append((n, lean))
        lag = self.curves[env.name](n)
        return [SimpleNamespace(name=env.name, n_sections=n, phase_lag_deg=lag, bode_limit_deg=1.0,
                                excess_lag_deg=lag - 1.0, feasible=True, max_violation_db=-0.01,
                                violation_frequency_hz=10.0, inactive_sections=0)]


def _fake_study(monkeypatch, curves, **kw):
    import workbench.notch.study as ss

    fake = _FakePool(curves)
    monkeypatch.setattr(ss, "design_pool", fake)
    monkeypatch.setattr(ss, "digital_floor_deg", lambda env, spec: 1.0)
    envs = [PathEnvelope(name, GRID, np.zeros(GRID.size)) for name in curves]
    kw.setdefault("workers", 1)       # the fake records its calls in this process
    return section_study(envs, spec=NotchSpec(sample_rate_hz=None), **kw), fake


def _gains_curve(gains):
    """lag(N) = 1 + sum of the gains of the sections after N (the gain of section N + 1 is gains[N - 1])."""
    return lambda n: 1.0 + float(sum(gains[n - 1:]))


def test_extension_continues_a_path_until_the_rule_freezes_and_flags_the_cap(monkeypatch):
    # a: gains shrink fast, frozen at N = 3 inside N = 1..4 (3 -> 4 gains 0.05): not extended
    # b: every section up to the 12th gains >= 0.12, the 13th gains 0.05: extended, frozen at N = 12, studied to 13
    # c: never stops gaining 0.2 per section: extended to the cap, chosen N = the cap, flagged
    curves = {"a": _gains_curve([2.0, 0.5, 0.05, 0.01] + [0.001] * 30),
              "b": _gains_curve([1.0] * 3 + [0.12] * 8 + [0.05, 0.01] + [0.0] * 30),
              "c": lambda n: 10.0 - 0.2 * n}
    study, fake = _fake_study(monkeypatch, curves, max_sections=4, min_improvement_deg=0.1, extend_to=16)
    assert study.studied_sections == {"a": 4, "b": 13, "c": 16}
    assert study.chosen == {"a": 3, "b": 12, "c": 16}
    assert study.capped == {"a": False, "b": False, "c": True}
    assert study.extended == {"a": False, "b": True, "c": True}
    assert study.max_sections == 4 and study.extend_to == 16
    # nested: each N designed once per path, in order, warm-started from that path's N - 1 design
    for name, length in study.studied_sections.items():
        assert [(n, w) for p, n, w in fake.calls if p == name] == \
            [(n, [n - 1] if n > 1 else []) for n in range(1, length + 1)]
    # the designs beyond the study range (and only those) use the lean search
    assert all(lean == (n > 4) for n, lean in fake.lean) and any(lean for _, lean in fake.lean)
    # the extension's choice is the rule on the whole (extended) curve
    for name, ds in study.designs.items():
        assert study.chosen[name] == choose_sections([d.phase_lag_deg for d in ds], min_improvement_deg=0.1)

    # ragged table: blank cells where a path was not extended, the cap flagged in the header and a footnote
    table = study.table().splitlines()
    row5 = next(line for line in table if line.startswith("  5 "))
    assert len(row5.split()) == 3                                   # N, b, c: a has no N = 5
    assert "c+" in table[1] and "a+" not in table[1] and "b+" not in table[1]
    notes = study.notes()
    assert any(n.startswith("c: N NOT FROZEN") and "extension cap" in n for n in notes)
    assert any(n.startswith("b: extended beyond N = 4") and "froze N = 12" in n for n in notes)
    assert not any(n.startswith("a:") for n in notes)
    # CSV: same columns as before plus 'capped', one row per studied (path, N)
    lines = study.to_csv().splitlines()
    cols = lines[0].split(",")
    assert cols[:12] == ["path", "n_sections", "phase_lag_deg", "bode_limit_deg", "digital_floor_deg",
                         "excess_lag_deg", "excess_percent", "feasible", "max_violation_db",
                         "violation_frequency_hz", "inactive_sections", "chosen"] and cols[12] == "capped"
    assert len(lines) == 1 + 4 + 13 + 16
    rows = [dict(zip(cols, line.split(","), strict=True)) for line in lines[1:]]
    assert {r["path"] for r in rows if r["capped"] == "1"} == {"c"}
    assert [(r["path"], r["n_sections"]) for r in rows if r["chosen"] == "1"] == [("a", "3"), ("b", "12"), ("c", "16")]
    doc = study.to_dict()
    assert doc["capped"] is True and doc["extend_to"] == 16 and doc["max_sections"] == 4
    assert [(p["path"], p["n_sections_studied"], p["chosen_n_sections"], p["capped"]) for p in doc["paths"]] == \
        [("a", 4, 3, False), ("b", 13, 12, False), ("c", 16, 16, True)]
    # design_at: every path has N = 1..4; per-path N up to each path's own length; the chosen ones
    assert {p: d.n_sections for p, d in study.design_at(4).paths.items()} == {"a": 4, "b": 4, "c": 4}
    assert {p: d.n_sections for p, d in study.design_at().paths.items()} == study.chosen
    with pytest.raises(ValidationError, match="'a' was studied for N = 1..4"):
        study.design_at(13)


def test_a_lag_below_the_bode_limit_is_flagged(monkeypatch):
    # the fake designs' Bode limit is 1.0 deg: 'low' drops 0.2 deg under it from N = 3, 'ok' stays within 0.05
    curves = {"low": lambda n: max(3.0 - n, 0.8), "ok": lambda n: max(3.0 - n, 0.96)}
    study, _ = _fake_study(monkeypatch, curves, max_sections=4, extend_to=0)
    notes = study.notes()
    assert [n.split(":")[0] for n in notes if "BELOW the Bode limit" in n] == ["low"]
    assert "N = 3, 4" in next(n for n in notes if n.startswith("low:")) and "0.200 deg" in study.table()


def test_extension_off_and_its_validation(monkeypatch):
    curves = {"c": lambda n: 10.0 - 0.2 * n}
    for off in (None, 0, 4):
        study, fake = _fake_study(monkeypatch, curves, max_sections=4, extend_to=off)
        assert study.studied_sections == {"c": 4} and len(fake.calls) == 4
        assert study.capped == {"c": True} and study.extend_to is None      # still gaining: said, not hidden
        assert "largest N studied" in study.notes()[0]
    study, _ = _fake_study(monkeypatch, curves, max_sections=1, extend_to=None)
    assert study.capped == {"c": False}                 # one N: nothing to judge
    for bad in (3, -1, 2.5, True, "16"):
        with pytest.raises(ValidationError, match="extend_to"):
            _fake_study(monkeypatch, curves, max_sections=4, extend_to=bad)
    with pytest.raises(ValidationError, match="min_improvement_deg"):
        _fake_study(monkeypatch, curves, max_sections=4, min_improvement_deg=-0.1)


@pytest.mark.slow
def test_extension_with_real_designs_freezes_or_flags_the_cap():
    """Two analog modes, studied from N = 1 only: the second section pays (about 9 deg), the third about
    0.2 deg. With a 0.5 deg threshold the rule freezes N = 2 after designing N = 3; the same designs under
    a 0.1 deg threshold are still gaining at the cap N = 3, and say so."""
    grid = np.geomspace(0.1, 100.0, 300)
    known = Filter([notch_section(2 * np.pi * f, 0.02, 2 * np.pi * f, z) for f, z in ((8.0, 0.12), (20.0, 0.08))])
    g = np.minimum(known.gain_db(grid) + 1.0, 0.0)
    g[g > -0.05] = 0.0
    env = PathEnvelope("q", grid, g)
    study = section_study([env], 1, NotchSpec(sample_rate_hz=None, n_starts=1), min_improvement_deg=0.5,
                          extend_to=3)
    lags = [d.phase_lag_deg for d in study.designs["q"]]
    assert len(lags) == 3 and study.extended == {"q": True}
    assert lags[0] - lags[1] > 5.0 and 0.1 < lags[1] - lags[2] < 0.5
    assert all(lag >= env.bode_limit_deg - 0.02 for lag in lags) and all(d.feasible for d in study.designs["q"])
    assert study.chosen == {"q": 2} and study.capped == {"q": False}
    assert study.design_at().paths["q"].n_sections == 2
    strict = type(study)(study.designs, study.spec, 0.1, study.digital_floor_deg, 3, 1)
    assert strict.chosen == {"q": 3} and strict.capped == {"q": True}
    assert "N NOT FROZEN" in strict.table() and "extension cap" in strict.notes()[0]


# ---------------------------------------------------------- the lag budget (seed 001: "an acceptable phase lag")
def test_choose_sections_with_an_acceptable_lag():
    lags = [10.0, 5.0, 4.95, 4.90, 4.85, 4.80]          # settles at N = 2: 0.05 deg per section after it
    assert choose_sections(lags, min_improvement_deg=0.1) == 2
    assert choose_sections(lags, min_improvement_deg=0.1, acceptable_deg=100.0) == 2     # every N acceptable
    assert choose_sections(lags, min_improvement_deg=0.1, acceptable_deg=4.86) == 5      # first settled within
    assert choose_sections(lags, min_improvement_deg=0.1, acceptable_deg=4.80) == 6      # within only at the end
    assert choose_sections(lags, min_improvement_deg=0.1, acceptable_deg=4.0) == 2       # never: the rule alone
    # within the budget but the next section still pays: not there yet
    assert choose_sections([10.0, 4.0, 3.0, 2.95], min_improvement_deg=0.1, acceptable_deg=4.5) == 3
    # an infeasible design does not count as within
    assert choose_sections(lags, [True] * 4 + [False, True], 0.1, acceptable_deg=4.86) == 6
    with pytest.raises(ValidationError, match="acceptable_deg"):
        choose_sections(lags, acceptable_deg=float("nan"))


def test_lag_budget_values_and_validation():
    b = LagBudget()
    assert (b.excess_percent, b.excess_deg) == (15.0, 0.5)
    assert b.acceptable_deg(4.0) == pytest.approx(4.6)                     # 15 % is more than 0.5 deg
    assert b.acceptable_deg(2.404) == pytest.approx(2.904)                 # 0.5 deg is more than 15 %
    assert LagBudget(0.0, 0.0).acceptable_deg(1.0) == 1.0
    for bad in ({"excess_percent": -1.0}, {"excess_deg": float("nan")}, {"excess_deg": True}, {"excess_percent": "5"}):
        with pytest.raises(ValidationError, match="lag budget"):
            LagBudget(**bad)


def test_a_path_outside_its_lag_budget_is_extended_until_within_and_settled(monkeypatch):
    # fake Bode limit 1.0 deg, so the default budget is 1.5 deg
    # d: 0.06 deg per section from N = 4 (the rule alone freezes N = 4 at 1.60 deg); within the budget at N = 6
    # e: flat at 2.0 deg from N = 8, never within: extended to the cap, N by the rule alone, said in a note
    curves = {"d": _gains_curve([1.0] * 3 + [0.06] * 10 + [0.0] * 30),
              "e": lambda n: 1.0 + _gains_curve([1.0] * 3 + [0.06] * 5 + [0.0] * 30)(n)}
    alone, _ = _fake_study(monkeypatch, curves, max_sections=4, extend_to=16, lag_budget=None)
    assert alone.chosen == {"d": 4, "e": 4} and alone.studied_sections == {"d": 5, "e": 5}
    assert alone.budget_met == {} and alone.to_dict()["lag_budget"] is None
    study, _ = _fake_study(monkeypatch, curves, max_sections=4, extend_to=16)
    assert study.studied_sections == {"d": 7, "e": 16}
    assert study.chosen == {"d": 6, "e": 4} and study.capped == {"d": False, "e": False}
    assert study.budget_met == {"d": True, "e": False}
    assert study.acceptable_deg == {"d": pytest.approx(1.5), "e": pytest.approx(1.5)}
    note = next(n for n in study.notes() if n.startswith("e: lag budget NOT reached"))
    assert "within 1.500 deg (best 2.000)" in note and "N = 4 by the rule alone" in note
    assert not any(n.startswith("d: lag budget") for n in study.notes())
    assert ("d: extended beyond N = 4 to N = 7; more sections stop paying from N = 4 (1.600 deg), above its lag "
            "budget of 1.500 deg; within the budget the rule froze N = 6") in study.notes()
    assert "bud." in study.table() and "within the lag budget" in study.table().splitlines()[0]
    doc = study.to_dict()
    assert doc["lag_budget"] == {"excess_percent": 15.0, "excess_deg": 0.5}
    assert [(p["path"], p["chosen_n_sections"], p["lag_budget_met"]) for p in doc["paths"]] == \
        [("d", 6, True), ("e", 4, False)]
    cols = study.to_csv().splitlines()[0].split(",")
    assert cols[12:] == ["capped", "acceptable_lag_deg"]                    # appended: earlier columns unchanged


# ---------------------------------------------------------- detuned notches (modal-frequency error)
def test_detuned_filter_is_the_design_moved_in_frequency():
    env = PathEnvelope("q", GRID, np.where((GRID > 10) & (GRID < 14), -12.0, 0.0))
    for rate in (None, 80.0):
        d = section_study([env], 1, NotchSpec(sample_rate_hz=rate, n_starts=1), extend_to=0).designs["q"][0]
        f = np.geomspace(1.0, 30.0, 200)
        np.testing.assert_allclose(d.detuned(0.0).response(f), d.filter.response(f), rtol=1e-12, atol=1e-14)
        up = d.detuned(3.0)
        assert up.metadata["detuned_percent"] == 3.0 and up.sections[0].domain == ("z" if rate else "s")
        if rate is None:            # analog: exactly the response on a frequency axis scaled by 1.03
            np.testing.assert_allclose(up.response(1.03 * f), d.filter.response(f), rtol=1e-10, atol=1e-13)
        else:                       # digital, pre-warped at the moved frequencies: the notch moves by 3 %
            fine = np.geomspace(5.0, 25.0, 20001)
            f0, f1 = (fine[np.argmin(np.abs(flt.response(fine)))] for flt in (d.filter, up))
            assert f1 / f0 == pytest.approx(1.03, abs=2e-3)
            assert np.min(np.abs(up.response(fine))) == pytest.approx(np.min(np.abs(d.filter.response(fine))), rel=0.02)
    with pytest.raises(ValidationError, match="shift_percent"):
        d.detuned(-100.0)


def test_eroded_envelope_is_the_window_minimum_never_looser():
    from scipy.ndimage import minimum_filter1d

    rng = np.random.default_rng(7)
    g = np.where((GRID > 5) & (GRID < 40), -rng.uniform(0, 15, GRID.size), 0.0)
    env = PathEnvelope("q", GRID, g)
    assert env.eroded(0.0) is env
    er = env.eroded(2.0)
    fine = np.geomspace(0.05, 200.0, 600001)
    du = np.log(fine[1] / fine[0])
    lo, hi = int(-np.log(0.98) / du), int(np.log(1.02) / du)      # floor: the brute window never wider
    size = lo + hi + 1                                             # window [i - lo, i + hi]
    centred = minimum_filter1d(env.gain_db_at(fine), size, mode="nearest")
    brute = centred[np.clip(np.arange(fine.size) - lo + size // 2, 0, fine.size - 1)]
    f = np.geomspace(1.0, 80.0, 30001)
    diff = er.gain_db_at(f) - np.interp(np.log(f), np.log(fine), brute)
    assert diff.max() < 2e-3                                   # never looser (the chords are only stricter)
    assert np.mean(np.abs(diff) < 0.05) > 0.8
    assert er.bode_limit_deg > env.bode_limit_deg
    with pytest.raises(ValidationError, match="frequency margin"):
        env.eroded(-1.0)
    with pytest.raises(ValidationError, match="frequency_margin_percent"):
        NotchSpec(frequency_margin_percent=100.0)


def test_a_design_with_a_frequency_margin_keeps_the_envelope_when_detuned():
    data = _siso_data()
    lpc = 20 * np.log10(np.max([np.abs(data.plant[c][:, 0, 0]) for c in data.configurations], axis=0))
    band = (GRID >= 4.0) & (GRID <= 60.0)
    g = np.where(band, np.minimum(0.0, -8.0 - lpc), 0.0)
    g[g > -1e-6] = 0.0
    env = PathEnvelope("q", GRID, g)
    f = np.geomspace(4.0, 60.0, 20001)
    excess = {}
    for margin in (0.0, 3.0):
        spec = NotchSpec(sample_rate_hz=None, n_starts=1, frequency_margin_percent=margin)
        d = section_study([env], 2, spec, extend_to=0).designs["q"][1]
        assert d.feasible and d.bode_limit_deg == pytest.approx(env.eroded(margin).bode_limit_deg)
        excess[margin] = max(float(np.max(d.detuned(s).gain_db(f) - env.gain_db_at(f))) for s in (-3.0, 3.0))
    assert excess[3.0] < 0.011         # moved by +-3 % the robust design still meets the envelope (0.01 dB: the
    #                                    no-amplification allowance where the envelope is 0 dB)
    assert excess[0.0] > 0.5           # the design without the margin does not
