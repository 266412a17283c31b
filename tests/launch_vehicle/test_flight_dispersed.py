"""What one rate filter can reach over dispersed vehicles (issue 19): the batched rate-path model
of the dispersed cases agrees with the dispersion on the true filtered loop, the scan's fractions
are upper bounds that include the flown filter, and its rows and schedule test read it right."""

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from workbench.core.filters import Filter, Section, tustin_section
from workbench.launch_vehicle.autopilot import PDAutopilot
from workbench.launch_vehicle.dispersions import DispersionSpec, run_dispersion, sample_dispersions
from workbench.launch_vehicle.flight_design import Row
from workbench.launch_vehicle.flight_dispersed import (
    CriterionReach,
    DispersedCheck,
    attitude_decided,
    dispersed_rate_path,
    dispersed_reach,
    reach_scan,
    robust_rows,
    time_conflicts,
)
from workbench.launch_vehicle.margins import Criteria
from workbench.launch_vehicle.vehicle import read_vehicle

ROOT = Path(__file__).resolve().parents[2]
VEHICLE = ROOT / "models" / "vehicles" / "large_booster_seed000.toml"


def _lowpass(hz=1.2, zeta=0.5, T=0.02) -> Filter:
    w = 2 * math.pi * hz
    s = Section(np.array([0.0, 0.0, w * w]), np.array([1.0, 2 * zeta * w, w * w]), "s", None)
    return Filter([tustin_section(s, T)], name="low-pass")


@pytest.fixture(scope="module")
def setup():
    ft = read_vehicle(VEHICLE).time("max_q")
    crit = Criteria.from_mapping(ft.criteria, "x", "criteria")
    ap = dataclasses.replace(PDAutopilot.from_flight_time(ft), rate_filter=None)
    cases = sample_dispersions(ft, DispersionSpec(), 24, 7, ap)
    return ft, crit, ap, cases, dispersed_rate_path(ft, ap, crit, cases)


def test_dispersed_rate_path_equals_the_dispersion_with_the_filter(setup):
    """A_i + R_i H of every dispersed case gives the margins run_dispersion finds on the filtered loops."""
    ft, crit, ap, cases, drp = setup
    filt = _lowpass()
    truth = run_dispersion(ft, autopilot=dataclasses.replace(ap, rate_filter=filt), criteria=crit, cases=cases)
    model = drp.margins(filt, [1.0]).margin_slack()
    for k, v in truth.margins.margin_slack().items():
        ok = np.isfinite(v)
        assert np.array_equal(ok, np.isfinite(model[k])), k
        assert np.allclose(model[k][ok], v[ok], atol=0.05), (k, np.max(np.abs(model[k][ok] - v[ok])))


def test_scan_holds_the_flown_filter_and_factor_major_order(setup):
    """The scan's (0 dB, 0 deg) cell is the flown filter; a case subset and several factors keep order."""
    _, _, _, _, drp = setup
    filt = _lowpass()
    base = drp.margins(filt, [1.0]).margin_slack()
    cases = np.array([3, 0, 11])
    S = reach_scan(drp, filt, ["rigid_phase_margin", "aero_gain_margin"], [-1.0, 0.0, 1.0], [-10.0, 0.0], cases)
    assert S["rigid_phase_margin"].shape == (3, 2, 3)
    for k in S:
        ref = np.where(np.isfinite(base[k][cases]), base[k][cases], -np.inf)
        assert np.allclose(S[k][1, 1], ref, atol=1e-9)
    # more gain on the rate path at the rigid crossover moves it and changes the phase margin: cells differ
    assert not np.allclose(S["rigid_phase_margin"][0, 1], S["rigid_phase_margin"][2, 1])


def test_reach_is_an_upper_bound_that_includes_the_flown_filter(setup):
    """Every criterion short of the rule is scanned; its best fraction is at least the flown filter's,
    the fraction now is the model's, and the best factor is one of the scanned cells."""
    _, _, _, _, drp = setup
    filt = _lowpass(hz=0.9, zeta=0.4)            # a poor filter: some criteria miss a strict rule
    slack = drp.margins(filt, [1.0]).margin_slack()
    out = dispersed_reach(drp, filt, 1.0, gains_db=[-2.0, 0.0, 2.0], phases_deg=[-20.0, 0.0, 20.0], near=4)
    short = {k for k, v in slack.items() if k != "delay_margin" and np.mean(v >= 0) < 1.0}
    assert short and {r.criterion for r in out} == short
    assert any(r.reachable for r in out) and any(r.excluded for r in out)      # both branches below are run
    for r in out:
        assert r.fraction_best >= r.fraction_now - 1e-12
        assert math.isclose(r.fraction_now, float(np.mean(slack[r.criterion] >= 0)))
        assert r.gain_db in (-2.0, 0.0, 2.0) and r.phase_deg in (-20.0, 0.0, 20.0)
        # the scan's fraction is an upper bound; reachable only with a factor verified on every case
        assert (r.rule_gain_db is None) == (not r.reachable) and (r.fraction_rule is None) == (not r.reachable)
        assert not (r.reachable and r.excluded) and r.excluded == (r.fraction_best < 1.0)
        if r.reachable:
            assert r.fraction_rule <= r.fraction_best + 1e-12
            p = 10 ** (r.rule_gain_db / 20) * np.exp(1j * np.radians(r.rule_phase_deg))
            exact = drp.margins(filt, [p]).margin_slack()[r.criterion]
            assert np.all(np.isfinite(exact) & (exact >= 0))                # every case, computed anew
        assert r.scanned_cases <= drp.n


def test_robust_rows_bound_the_side_the_change_moved():
    filt = _lowpass()
    r = CriterionReach("max_q", "rigid_phase_margin", "deg", 10, 10, 0.99, 0.8, 1.0, 0.0, 10.0, 1.0,
                       (0.15, 0.18, 0.2), (-2, 2, -20, 20), "", (0, 0, 10, 20), 1.0, 10.0)
    rows = robust_rows([r], filt, Row)
    assert all(x.criterion == "rigid_phase_margin" and x.source == "dispersed" for x in rows)
    assert {(x.kind, x.lo is not None, x.hi is not None) for x in rows} == {("phase", True, False),
                                                                            ("gain", True, False)}
    ph = next(x for x in rows if x.kind == "phase")
    assert ph.frequency_hz == 0.18 and ph.lo == pytest.approx(
        float(np.degrees(np.angle(filt.response(np.array([0.18]))[0]))) + 10.0, abs=1e-6)
    assert robust_rows([dataclasses.replace(r, rule_gain_db=None, rule_phase_deg=None)], filt, Row) == []


def test_time_conflicts_need_different_times_same_frequency_and_no_common_change():
    def reach(t, f, cells):
        return CriterionReach(t, "x", "dB", 10, 10, 0.99, 0.5, 1.0, 0.0, 0.0, 0.0, (f, f, f), (-2, 2, -20, 20),
                              rule_gain_db=0.0, rule_phase_deg=0.0, rule_cells=cells)
    a, b = reach("liftoff", 0.75, ((0.0, -10.0),)), reach("max_q", 0.74, ((-2.0, 0.0),))
    assert time_conflicts({"liftoff": [a], "max_q": [b]}) == [(a, b)]
    c = reach("max_q", 0.74, ((0.0, -10.0), (-2.0, 0.0)))
    assert time_conflicts({"liftoff": [a], "max_q": [c]}) == []                  # a common change serves both
    assert time_conflicts({"liftoff": [a], "max_q": [reach("max_q", 1.3, ((-2.0, 0.0),))]}) == []
    assert time_conflicts({"max_q": [dataclasses.replace(a, time_label="max_q"), b]}) == []


def test_attitude_decided_names_bending_2_at_max_q(setup):
    """The attitude path alone decides bending 2 at max-q (seed 000 booster, damping scale 0.5)."""
    ft, crit, ap, _, _ = setup
    assert "bending_2" in attitude_decided(ft, ap, crit, 0.5)
    assert attitude_decided(ft, ap, crit, 1.0) == []


@pytest.mark.slow
def test_shipped_study_reach_is_of_the_study_dispersion(launch_vehicle_study_run):
    """The shipped study scans the cases its dispersion judges: the reach's fraction now is the
    acceptance fraction of every scanned criterion, each criterion short of the rule is scanned or
    decided by the attitude path, and the nominal design still passes at every analysed time."""
    from workbench.studies.launch_vehicle_flight import acceptance
    _, outcome, _ = launch_vehicle_study_run
    res = outcome.results
    fd = res["flight"]
    assert fd.passed and set(fd.dispersed) == set(res["dispersions"])
    from workbench.launch_vehicle.vehicle import read_vehicle
    from workbench.studies.common import read_study
    sch = res["schedule"]
    vehicle = read_vehicle(read_study(ROOT / "models" / "studies" / "launch_vehicle_seed000.toml").settings.vehicle)
    for t, (reach, skipped) in fd.dispersed.items():
        seg = None if sch is None else sch.segments[sch.index_at(vehicle.times[t].flight_time_s)]
        if seg is not None and seg.source == "segment design":
            # this time flew the schedule's segment filter: the whole-flight filter's fractions are the
            # schedule judge's (the same cases, the true loop)
            whole = {c: 100 * 0.99 - v for (k, c), v in seg.short_whole.items() if k == t}
            for r in reach:
                assert math.isclose(100 * r.fraction_now, whole[r.criterion], abs_tol=0.1), (t, r.criterion)
            continue
        acc = {a["criterion"]: a for a in acceptance(res["dispersions"][t], 0.99)}
        short = {k for k, a in acc.items() if not a["passed"] and k not in ("delay_margin", "closed loop stable")}
        assert short <= {r.criterion for r in reach} | set(skipped), t
        for r in reach:
            assert math.isclose(r.fraction_now, acc[r.criterion]["fraction"], abs_tol=1e-3), (t, r.criterion)
            assert r.fraction_best >= r.fraction_now
    names = {r.name for r in outcome.report.summary}
    assert any(n.startswith("dispersed reach, max_q: ") for n in names)
    # what the README and docs/launch_vehicle_flight.md say of this run in words: the design cut dispersed rows
    # for the rigid gain margin, which meets the rule at every named time; every criterion still short can be
    # met alone within Table 1's rows; bending 1 at liftoff and LOX slosh at max-q conflict (a schedule's case);
    # the LOX slosh criterion at max-q is the tightest, and bending 2 is the attitude path's
    from workbench.launch_vehicle.flight_dispersed import time_conflicts
    from workbench.studies.launch_vehicle_flight import _best, dispersed_row_criteria
    assert dispersed_row_criteria(fd) == ["rigid_gain_margin"]
    for t, d in res["dispersions"].items():
        assert {a["criterion"]: a for a in acceptance(d, 0.99)}["rigid_gain_margin"]["passed"], t
    items = [r for reach, _ in fd.dispersed.values() for r in reach]
    assert items and all(r.reachable_in_base for r in items)
    pairs = time_conflicts({t: v[0] for t, v in fd.dispersed.items()})
    assert {frozenset({(a.time_label, a.criterion), (b.time_label, b.criterion)}) for a, b in pairs} == \
        {frozenset({("liftoff", "bending_1"), ("max_q", "slosh_LOX")})}
    tight = min(items, key=_best)
    assert (tight.time_label, tight.criterion) == ("max_q", "slosh_LOX")
    assert "bending_2" in fd.dispersed["max_q"][1]


def test_design_loop_cuts_the_dispersed_rows_and_keeps_their_check():
    """The design loop's ``dispersed`` hook: its rows are cut into the next round's rows (source
    ``dispersed``), its info is the returned design's, and a round that adds rows is not the last."""
    from workbench.core.requirements import read_requirements
    from workbench.launch_vehicle.flight_design import design_for_flight
    traj = read_vehicle(ROOT / "models" / "vehicles" / "large_booster_seed000_trajectory.toml")
    table1 = read_requirements(ROOT / "models" / "filters" / "seed000_table1.toml")
    calls = []

    def hook(flown, k):
        calls.append(k)
        rows = [Row("gain", None, 0.5, band_hz=(1.25, 1.35), source="dispersed", rationale=f"dispersed {k}: test")]
        return {"round": k}, (rows if k == 0 else []), 2 - min(k, 1)
    fd = design_for_flight(traj, [("max_q", 72.0)], base=table1, drop_base_phase=[0], orders=(8,), starts=1,
                           max_rounds=3, dispersed=hook)
    assert fd.report.passed and calls == [0, 1]           # round 0 cut a row, round 1 none: the loop ends there
    assert fd.rounds[0].cuts == ("dispersed 0: test",) and fd.dispersed == {"round": 1}
    assert [r.rationale for r in fd.rows if r.source == "dispersed"] == ["dispersed 0: test"]


def test_dispersed_check_scans_and_rows_only_the_chosen_criteria(setup):
    ft, crit, ap, cases, _ = setup
    filt = _lowpass(hz=0.9, zeta=0.4)
    chk = DispersedCheck({"max_q": (ft, ap, crit, cases)}, 1.0, base=None, row_criteria=("rigid_phase_margin",),
                         row_type=Row)
    info, rows, short = chk(filt, 0)
    reach, skip = info["max_q"]
    assert short == len(reach) and "bending_2" in skip and all(r.criterion != "bending_2" for r in reach)
    assert all(r.rationale.split(": ")[1].startswith("max_q rigid_phase_margin") for r in rows)
    pm = [r for r in reach if r.criterion == "rigid_phase_margin" and r.reachable]
    assert bool(rows) == bool(pm and (pm[0].rule_gain_db or pm[0].rule_phase_deg))


@pytest.mark.parametrize(("line", "match"), [
    ('dispersed_rows = ["rigid_gain_margn"]', "not a criterion"),
    ('dispersed_rows = ["bending_9"]', "not a criterion of this vehicle.*slosh_LOX.*bending_4"),  # no such mode
    ("reach_gain_db = 0.0", "needs the reach scan"),
    ("reach_phase_deg = -1.0", "reach_phase_deg"),
])
def test_flight_settings_check_the_dispersed_keys(tmp_path, line, match):
    from workbench.core.errors import InputFileError
    from workbench.studies.common import read_study
    src = (ROOT / "models" / "studies" / "launch_vehicle_seed000.toml").read_text()
    p = tmp_path / "s.toml"
    p.write_text(src.replace('../vehicles/', str(ROOT / "models" / "vehicles") + "/")
                 .replace('../filters/', str(ROOT / "models" / "filters") + "/")
                 .replace('dispersed_rows = ["rigid_gain_margin"]', line if line.startswith("dispersed")
                          else 'dispersed_rows = ["rigid_gain_margin"]\n' + line, 1))
    with pytest.raises(InputFileError, match=match):
        read_study(p)


def test_shipped_study_names_its_dispersed_rows():
    from workbench.studies.common import read_study
    f = read_study(ROOT / "models" / "studies" / "launch_vehicle_seed000.toml").settings.flight
    assert f.dispersed_rows == ("rigid_gain_margin",) and f.reach_gain_db > 0 and f.reach_phase_deg > 0
