"""One rate filter for the whole flight: the rate-path model, the cuts, the design loop (issue 19).

The truth is ``vehicle_margins`` on the filtered loop (compute_margins with the closed-loop
eigenvalues); the rate-path model ``L = A + R H`` must agree with it, and a whole-flight PASS must
mean a stable closed loop at every analysed time."""

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from workbench.core.errors import InputFileError
from workbench.core.filters import Filter, Section, tustin_section
from workbench.core.requirements import read_requirements
from workbench.launch_vehicle.dispersions import vehicle_margins
from workbench.launch_vehicle.flight_design import (
    Row,
    design_for_flight,
    flight_rows,
    rows_requirements,
    scaled_filter,
)
from workbench.launch_vehicle.flight_requirements import _base_autopilot, analysis_times
from workbench.launch_vehicle.margins import Criteria
from workbench.launch_vehicle.rate_path import margin_box, rate_path_loop
from workbench.launch_vehicle.vehicle import read_vehicle

ROOT = Path(__file__).resolve().parents[2]
TRAJ = ROOT / "models" / "vehicles" / "large_booster_seed000_trajectory.toml"
TABLE1 = ROOT / "models" / "filters" / "seed000_table1.toml"


@pytest.fixture(scope="module")
def traj():
    return read_vehicle(TRAJ)


def _lowpass(hz=1.2, zeta=0.5, T=0.02) -> Filter:
    w = 2 * math.pi * hz
    s = Section(np.array([0.0, 0.0, w * w]), np.array([1.0, 2 * zeta * w, w * w]), "s", None)
    return Filter([tustin_section(s, T)], name="low-pass")


def _at(v, t):
    ft = dataclasses.replace(v.at(t), name=f"t={t:g}s")
    return ft, Criteria.from_mapping(ft.criteria, "x", "criteria")


@pytest.fixture(scope="module")
def table1_filter():
    from workbench.bending_filter.design import design_filter
    return design_filter(read_requirements(TABLE1), 8, starts=2, seed=0).filter


@pytest.mark.parametrize("t", [8.0, 64.0, 120.0])
def test_rate_path_model_equals_the_filtered_loop(traj, table1_filter, t):
    """A + R H (the filter on the rate path only) gives the margins of the true filtered loop
    (a bending filter; the model's grid is the unfiltered loop's, so the verification stays the judge)."""
    ft, crit = _at(traj, t)
    filt = table1_filter
    rp = rate_path_loop(ft, _base_autopilot(ft), crit)
    model = rp.margins(filt, [1.0]).margin_slack()
    res, _, _ = vehicle_margins(ft, dataclasses.replace(_base_autopilot(ft), rate_filter=filt), crit)
    truth = {k: m["value"] - m["required"] for k, m in res.margins.items() if m["value"] is not None}
    truth.update({m["name"]: m["margin"] - m["required"] for m in res.modes if m["margin"] is not None})
    for k, v in truth.items():
        assert float(model[k][0]) == pytest.approx(v, abs=0.02), k


def test_margin_box_point_meets_the_margin_on_the_true_loop(traj):
    """A gain-only box (phase fixed) for the aero margin at 56 s: the filter scaled by that gain
    meets the margin with the asked slack on the true loop; unity fails it (5.64 dB < 6)."""
    ft, crit = _at(traj, 56.0)
    rp = rate_path_loop(ft, _base_autopilot(ft), crit)
    box = margin_box(rp, None, "aero_gain_margin", 0.1, gains_db=np.arange(0.0, 6.01, 0.25), phases_deg=[0.0])
    assert box.slack0 < 0 and box.gain_db is not None and box.gain_db > 0 and box.gain_sign > 0
    k = Filter([Section(np.array([10 ** (box.gain_db / 20)]), np.array([1.0]), "z", 0.02)], name="gain")
    res, _, _ = vehicle_margins(ft, dataclasses.replace(_base_autopilot(ft), rate_filter=k), crit)
    m = res.margins["aero_gain_margin"]
    assert m["value"] - m["required"] >= 0.1 - 1e-6


def test_rows_shift_gain_bounds_only():
    rows = [Row("gain", -1.0, 1.0, band_hz=(0.1, 0.6)), Row("phase", -20.0, None, frequency_hz=0.13)]
    req = rows_requirements(rows, 0.02, shift_db=0.9)
    assert req.gain[0].min_db == pytest.approx(-1.9) and req.gain[0].max_db == pytest.approx(0.1)
    assert req.phase[0].min_deg == -20.0
    f = scaled_filter(_lowpass(), 0.9)
    assert 20 * math.log10(abs(f.response(np.array([0.0]))[0])) == pytest.approx(0.9)


def test_flight_rows_are_few_and_derived_at_every_time(traj):
    times = analysis_times(traj)
    rows, loops = flight_rows(traj, times, base=read_requirements(TABLE1), drop_base_phase=[0], rate_gain_db=0.9)
    assert set(loops) == {lab for lab, _ in times} and len(times) >= 20
    src = [r.source for r in rows]
    assert src.count("gain_stab") == 3                  # one row per higher bending mode along the flight
    assert "aero" in src and "rigid" in src
    assert len(rows) < 40                                # merged: readable
    aero = [r for r in rows if r.source == "aero" and r.kind == "phase"]
    assert all(r.hi < 0 and r.lo is None for r in aero)  # lag at the aero crossing, no lead


def test_flight_settings_reject_unknown_key(tmp_path):
    from workbench.studies.common import read_study
    src = (ROOT / "models" / "studies" / "launch_vehicle_seed000.toml").read_text()
    p = tmp_path / "s.toml"
    p.write_text(src.replace('../vehicles/', str(ROOT / "models" / "vehicles") + "/")
                 .replace('../filters/', str(ROOT / "models" / "filters") + "/")
                 .replace("max_rounds = 8", "max_rounds = 8\nmax_round = 3"))
    with pytest.raises(InputFileError, match="max_round"):
        read_study(p)


@pytest.mark.slow
def test_whole_flight_design_passes_every_time_and_is_stable(traj):
    """The shipped study's choices: one filter, every nominal margin at every analysed time, a
    stable closed loop there (the eigenvalues), every row on the flown filter."""
    study = read_requirements(TABLE1)
    fd = design_for_flight(traj, base=study, drop_base_phase=[0], orders=(8, 12), starts=12, seed=20261214)
    assert fd.passed, fd.verification.table()
    assert len(fd.verification.times) >= 20
    assert all(t.closed_loop_stable for t in fd.verification.times)
    names = {lab for lab, _ in analysis_times(traj)}
    assert {"liftoff", "max_q", "booster_burnout"} <= names


def test_attitude_path_bounds_a_dispersed_gain_stabilized_mode(traj):
    """bending_2 at max-q: the attitude path alone peaks within the damping dispersion of the
    6 dB criterion: the report names it, with the peak, the room and the damping lift."""
    from workbench.studies.launch_vehicle_flight import attitude_path_text
    ft = traj.times["max_q"]
    crit = Criteria.from_mapping(ft.criteria, "x", "criteria")
    acc = {"max_q": [{"criterion": "bending_2", "passed": False}, {"criterion": "bending_1", "passed": True}]}
    text = attitude_path_text(acc, {"max_q": ft}, {"max_q": _base_autopilot(ft)}, {"max_q": crit}, 0.5)
    assert "bending_2 at max_q" in text and "6.02 dB" in text
    rp = rate_path_loop(ft, _base_autopilot(ft), crit)
    k = rp.modes.names.index("bending_2")
    peak = float(rp.margins(None, [0.0]).mode_peak_gain_db[0, k])
    assert -peak - 6.0 < 6.02 and f"{peak:.2f} dB" in text


def test_rows_at_or_above_nyquist_are_clipped_below_it():
    # a cut at a margin near the Nyquist frequency (CR-826's rigid gain-margin crossing) was refused
    from workbench.launch_vehicle.flight_design import Row, rows_requirements
    rows = [Row("gain", None, -3.0, band_hz=(24.0 / 1.05, 24.0 * 1.05), source="cut", rationale="near"),
            Row("gain", None, -3.0, band_hz=(26.0, 27.0), source="cut", rationale="above"),
            Row("gain", -1.0, 1.0, band_hz=(0.1, 1.0), source="base", rationale="low"),
            Row("phase", -10.0, None, frequency_hz=20.0, source="cut", rationale="phase below")]
    req = rows_requirements(rows, 1 / 50)                     # Nyquist 25 Hz
    bands = [tuple(g.band_hz) for g in req.gain]
    assert bands[0] == pytest.approx((24.0 / 1.05, 0.999 * 25.0))
    assert bands[1] == pytest.approx((0.99 * 25.0, 0.999 * 25.0))
    assert bands[2] == pytest.approx((0.1, 1.0))
    assert req.phase[0].frequency_hz == 20.0
    assert "clipped below the Nyquist" in req.gain[1].rationale and "Nyquist" not in req.gain[2].rationale
