"""The filter schedule (issue 19): segments and their switch times, the filter flown at a time, the
comparison on the dispersed vehicles, its files, the study keys, and a campaign that flies it.

The schedule designed in the shipped study is checked in tests/studies/test_study.py (one run per
session)."""

import json
import math
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from workbench.core.filters import Filter
from workbench.launch_vehicle.autopilot import PDAutopilot
from workbench.launch_vehicle.flight_requirements import VehicleVerification
from workbench.launch_vehicle.flight_schedule import FilterSchedule, Segment, _better, segment_times, shortfalls
from workbench.launch_vehicle.vehicle import read_vehicle

ROOT = Path(__file__).resolve().parents[2]
TRAJ = ROOT / "models" / "vehicles" / "large_booster_seed000_trajectory.toml"


def _lowpass(corner_hz: float, ts: float, name: str) -> Filter:
    """A first-order digital low-pass with unit DC gain (a pole at exp(-2 pi f ts), a zero at z = -1)."""
    p = math.exp(-2 * math.pi * corner_hz * ts)
    return Filter.from_zpk([-1.0], [p], (1 - p) / 2, domain="z", sample_time_s=ts, name=name)


def _schedule(f0: Filter, f1: Filter, switch: float = 40.0) -> FilterSchedule:
    empty = VehicleVerification("", ())
    return FilterSchedule((switch,), (Segment(-math.inf, switch, f0, "segment design", empty),
                                      Segment(switch, math.inf, f1, "whole-flight filter", empty)))


def test_segment_times_split_the_flight_and_share_the_switch_times():
    times = [("a", 4.0), ("liftoff", 8.0), ("b", 36.0), ("max_q", 72.0), ("c", 120.0)]
    segs = segment_times(times, [36.0, 100.0])
    assert [[lab for lab, _ in s] for s in segs] == [["a", "liftoff", "switch 36s"],
                                                     ["switch 36s", "max_q", "switch 100s"],
                                                     ["switch 100s", "c"]]
    # an analysed time at a switch time is analysed once per segment, as the switch
    assert all(t != 36.0 or lab == "switch 36s" for s in segs for lab, t in s)
    assert segment_times(times, []) == [times]


def test_the_filter_flown_at_a_time_is_its_segments_and_at_a_switch_the_new_one():
    ts = 0.02
    f0, f1 = _lowpass(8.0, ts, "early"), _lowpass(3.0, ts, "late")
    s = _schedule(f0, f1)
    assert s.filter_at(8.0) is f0 and s.filter_at(39.999) is f0
    assert s.filter_at(40.0) is f1 and s.filter_at(120.0) is f1
    assert s.adopted and s.index_at(-1e9) == 0 and s.index_at(1e9) == 1


def test_shortfalls_and_the_comparison():
    acc = {"liftoff": {"bending_1": 0.714, "bending_2": 0.839, "aero_gain_margin": 0.995, "closed loop stable": 1.0},
           "max_q": {"closed loop stable": 0.999}}
    short = shortfalls(acc, 0.99)
    assert set(short) == {("liftoff", "bending_1"), ("liftoff", "bending_2"), ("max_q", "closed loop stable")}
    assert short[("liftoff", "bending_1")] == pytest.approx(27.6) and short[("max_q", "closed loop stable")] == \
        pytest.approx(0.1)
    # fewer criteria missing the rule wins, even if the one left is further short ...
    assert _better({("t", "b2"): 27.8}, {("t", "b1"): 27.6, ("t", "b2"): 15.1})
    # ... and with as many, the fewer points short in all
    assert _better({("t", "b1"): 1.0}, {("t", "b2"): 2.0}) and not _better({("t", "b1"): 2.0}, {("t", "b2"): 2.0})
    assert not _better({("t", "b1"): 1.0, ("t", "b2"): 1.0}, {("t", "b3"): 9.0})


def test_a_schedule_saves_itself(tmp_path):
    ts = 0.02
    s = _schedule(_lowpass(8.0, ts, "early"), _lowpass(3.0, ts, "late"))
    files = s.save(tmp_path / "out")
    assert [f.name for f in files] == ["schedule.json", "schedule.txt", "segment_0_filter.json",
                                       "segment_1_filter.json"]
    d = json.loads((tmp_path / "out" / "schedule.json").read_text())
    assert d["switch_times_s"] == [40.0] and d["adopted"] is True
    assert d["segments"][0]["start_s"] is None and d["segments"][1]["stop_s"] is None
    assert d["segments"][0]["filter"] == "early" and "segment design" in (tmp_path / "out" / "schedule.txt").read_text()


class _Check:
    """A stand-in for DispersedCheck: the fractions meeting each criterion per filter name."""

    fraction = 0.99

    def __init__(self, times, fractions):
        self.flight_time_s, self.fractions = dict(times), fractions

    def only(self, labels):
        return self

    def acceptance(self, filt, labels=None):
        return {t: dict(self.fractions[filt.name][t]) for t in (labels or self.flight_time_s)}


def _ver(name, passed, labels):
    from workbench.launch_vehicle.flight_requirements import TimeVerification
    return VehicleVerification(name, tuple(TimeVerification(lab, t, passed, True if passed else False, "m", 0.0, {})
                                           for lab, t in labels))


class _Design:
    def __init__(self, filt, passed, times):
        self.filter, self.passed, self.rounds = filt, passed, [1]
        self.verification = _ver(filt.name, passed, times)
        self.design = type("D", (), {"order": 8})()


@pytest.fixture
def stubbed(monkeypatch):
    """design_schedule with the designer and the nominal verification stubbed: ``run(own_passes,
    whole_at_switch, fractions)`` -> the schedule and the segment designs made."""
    import workbench.launch_vehicle.flight_schedule as fs

    ts = 0.02
    whole_f, own_f = _lowpass(8.0, ts, "whole"), _lowpass(3.0, ts, "own")
    times = [("liftoff", 8.0), ("max_q", 72.0)]

    def run(own_passes=True, whole_at_switch=True, fractions=None, check=True):
        made = []

        def design(vehicle, seg, **kw):
            made.append([lab for lab, _ in seg])
            return _Design(own_f, own_passes, seg)
        monkeypatch.setattr(fs, "design_for_flight", design)
        monkeypatch.setattr(fs, "verify_on_vehicle", lambda f, v, t, criteria=None: _ver(f.name, whole_at_switch, t))
        whole = _Design(whole_f, True, times)
        vehicle = type("V", (), {"name": "stub"})()
        chk = _Check({"liftoff": 8.0, "max_q": 72.0}, fractions) if check else None
        return fs.design_schedule(vehicle, times, whole, [36.0], check=chk), made
    return run


def _fractions(liftoff_whole, liftoff_own, max_q=None):
    ok = {"bending_1": 1.0, "bending_2": 1.0, "closed loop stable": 1.0}
    mq = {**ok, **(max_q or {})}
    return {"whole": {"liftoff": {**ok, **liftoff_whole}, "max_q": mq},
            "own": {"liftoff": {**ok, **liftoff_own}, "max_q": mq}}


def test_a_better_segment_design_is_adopted_and_the_good_segment_is_not_redesigned(stubbed):
    sch, made = stubbed(fractions=_fractions({"bending_1": 0.714, "bending_2": 0.839}, {"bending_2": 0.712}))
    assert [s.source for s in sch.segments] == ["segment design", "whole-flight filter"]
    assert made == [["liftoff", "switch 36s"]]            # max-q meets the rule with the whole-flight filter
    seg = sch.segments[0]
    assert set(seg.short_whole) == {("liftoff", "bending_1"), ("liftoff", "bending_2")}
    assert "worse with it: bending_2 at liftoff" in seg.reason and seg.reason.endswith("better on the segment's "
                                                                                      "dispersed vehicles")
    assert seg.decision == "adopted: better on the segment's dispersed vehicles"
    assert sch.filter_at(8.0).name == "own" and sch.filter_at(72.0).name == "whole"


def test_a_segment_design_with_unstable_cases_is_not_adopted(stubbed):
    sch, _ = stubbed(fractions=_fractions({"bending_1": 0.714, "bending_2": 0.839}, {"closed loop stable": 0.999}))
    assert not sch.adopted and sch.segments[0].short_own == {("liftoff", "closed loop stable"): pytest.approx(0.1)}
    assert "not adopted" in sch.segments[0].reason


def test_a_segment_design_that_fails_nominally_is_not_adopted(stubbed):
    sch, _ = stubbed(own_passes=False, fractions=_fractions({"bending_1": 0.714}, {}))
    assert not sch.adopted and sch.segments[0].reason.endswith("its rows or its nominal margins fail")
    assert sch.segments[0].design is not None and sch.segments[0].filter.name == "whole"


def test_where_the_whole_flight_filter_fails_at_a_switch_a_passing_design_is_adopted(stubbed):
    sch, made = stubbed(whole_at_switch=False, fractions=_fractions({}, {"bending_2": 0.98}))
    assert [s.source for s in sch.segments] == ["segment design", "segment design"] and len(made) == 2
    assert "fails a nominal margin here (switch 36s)" in sch.segments[0].reason
    # without a check: redesigned only for the nominal failure, and the reason says there was no check
    sch, made = stubbed(check=False)
    assert made == []
    assert all(s.reason.startswith("no dispersed check") for s in sch.segments)
    assert all(s.decision == s.reason for s in sch.segments)


def test_better_puts_unstable_cases_first():
    assert not _better({("t", "closed loop stable"): 0.1}, {("t", "b1"): 27.6, ("t", "b2"): 15.1})
    assert _better({("t", "b1"): 27.6, ("t", "b2"): 15.1}, {("t", "closed loop stable"): 0.1})


@pytest.mark.parametrize(("line", "match"), [
    ("switch_times_s = [72.0, 36.0]", "switch_times_s: must increase strictly"),
    ("switch_times_s = [0.0]", "switch_times_s: every switch time must lie inside the trajectory"),
    ("switch_times_s = [36.0, 500.0]", "switch_times_s: every switch time must lie inside"),
    ('switch_times_s = ["36"]', "switch_times_s: must be a non-empty list of finite numbers"),
    ("switch_times_s = [36.0, 36.0]", "switch_times_s: must increase strictly"),
    ("switch_times_s = [36.0]\nmargins_filter = eq9", "flight.switch_times_s: a filter schedule is judged on the "
                                                      "dispersed cases"),
])
def test_the_study_checks_its_switch_times(tmp_path, line, match):
    from workbench.core.errors import InputFileError
    from workbench.studies.common import read_study
    src = (ROOT / "models" / "studies" / "launch_vehicle_seed000.toml").read_text()
    assert "switch_times_s = [36.0]" in src
    p = tmp_path / "s.toml"
    if line.endswith("margins_filter = eq9"):         # the schedule's own line kept, the flown filter changed
        line, src = "switch_times_s = [36.0]", src.replace('margins_filter = "flight"', 'margins_filter = "eq9"', 1)
    p.write_text(src.replace('../vehicles/', str(ROOT / "models" / "vehicles") + "/")
                 .replace('../filters/', str(ROOT / "models" / "filters") + "/")
                 .replace("switch_times_s = [36.0]", line, 1))
    with pytest.raises(InputFileError, match=match) as e:
        read_study(p)
    assert str(e.value).startswith(str(p)) and "\n" not in str(e.value)


def test_an_empty_switch_list_is_no_schedule(tmp_path):
    from workbench.studies.common import read_study
    src = (ROOT / "models" / "studies" / "launch_vehicle_seed000.toml").read_text()
    p = tmp_path / "s.toml"
    p.write_text(src.replace('../vehicles/', str(ROOT / "models" / "vehicles") + "/")
                 .replace('../filters/', str(ROOT / "models" / "filters") + "/")
                 .replace("switch_times_s = [36.0]", "switch_times_s = []", 1))
    assert read_study(p).settings.flight.switch_times_s == ()


def test_the_shipped_study_states_its_switch_time():
    from workbench.studies.common import read_study
    f = read_study(ROOT / "models" / "studies" / "launch_vehicle_seed000.toml").settings.flight
    assert f.switch_times_s == (36.0,)


@pytest.mark.slow
def test_a_campaign_flies_each_time_its_segments_filter(tmp_path):
    """A campaign over a schedule gives at every time the margins of a campaign with that segment's
    filter alone (Dask local cluster: slow)."""
    from workbench.launch_vehicle.campaign import run_campaign

    ts = PDAutopilot.from_flight_time(read_vehicle(TRAJ).at(8.0)).sample_time_s
    f0, f1 = _lowpass(8.0, ts, "early"), _lowpass(3.0, ts, "late")
    n = 40
    run_campaign(TRAJ, [8.0, 64.0], n, tmp_path / "both", workers=1, rate_filter=_schedule(f0, f1))
    run_campaign(TRAJ, [8.0], n, tmp_path / "early", workers=1, rate_filter=f0)
    run_campaign(TRAJ, [64.0], n, tmp_path / "late", workers=1, rate_filter=f1)
    both = _columns(tmp_path / "both")
    for name, t in (("early", 8.0), ("late", 64.0)):
        one = _columns(tmp_path / name)
        mine = both["flight_time_s"] == t
        assert mine.sum() == n
        for col in ("rigid_gain_margin", "rigid_phase_margin", "bending_1_margin"):
            np.testing.assert_allclose(both[col][mine], one[col], rtol=1e-9, atol=1e-9)
    # and the two filters do give different margins (the schedule is not the same filter twice)
    run_campaign(TRAJ, [8.0], n, tmp_path / "late8", workers=1, rate_filter=f1)
    late8 = _columns(tmp_path / "late8")
    early8 = both["rigid_phase_margin"][both["flight_time_s"] == 8.0]
    assert np.max(np.abs(late8["rigid_phase_margin"] - early8)) > 0.1


def _columns(out: Path) -> dict:
    """margins.parquet as numpy columns, sorted by (flight time, case)."""
    t = pq.read_table(out / "margins.parquet")
    cols = {k: t.column(k).to_numpy() for k in t.column_names}
    order = np.lexsort((cols["case"], cols["flight_time_s"]))
    return {k: v[order] for k, v in cols.items()}
