"""The second vehicle of the launch-vehicle study (issue 19): the estimated medium two-stage
launcher (``models/vehicles/medium_two_stage_trajectory.toml``) through the same whole-flight
study as the seed-000 booster (``models/studies/launch_vehicle_medium_two_stage.toml``).

Fast tests: the study reads with the same ``[flight]`` keys as the seed-000 study; the vehicle
file's series obey the rules its header states (the gain rule, the stations), so they were
derived, not tuned; the vehicle differs from the seed booster (frequencies, slosh, gains); and the
loop figures ``docs/launch_vehicle_second.md`` quotes (``lv2-peak:`` markers: a mode's peak in the
loop without a rate filter, or with the attitude path alone).

Slow tests (``-m slow``): the shipped vehicle file and base set are what
``models/vehicles/medium_two_stage_derivation.py`` derives; the study end to end through the
CLI: every analysed flight time (at least 20, the named ones included) passes every nominal
margin with a stable closed loop with one filter, the filter meets its rows after float32
rounding, every failing row is a dispersed one and no dispersed case is unstable; and the
``lv2:`` figures of the document are that run's rows.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib

import pytest

from tests.test_docs_figures import assert_quoted, quoted_figures
from workbench.io.resources import model_path
from workbench.launch_vehicle.flight_requirements import _base_autopilot, analysis_times
from workbench.launch_vehicle.margins import Criteria
from workbench.launch_vehicle.rate_path import rate_path_loop
from workbench.launch_vehicle.vehicle import read_vehicle
from workbench.studies.common import LaunchVehicleSettings, read_study

STUDY = model_path("studies/launch_vehicle_medium_two_stage.toml")
SEED_STUDY = model_path("studies/launch_vehicle_seed000.toml")
VEHICLE = model_path("vehicles/medium_two_stage_trajectory.toml")
SEED_VEHICLE = model_path("vehicles/large_booster_seed000_trajectory.toml")
VEHICLES = {"medium": VEHICLE, "cr826": model_path("vehicles/cr826_generic_booster.toml")}


def test_the_second_study_reads_with_the_same_flight_keys():
    st = read_study(STUDY)
    s = st.settings
    assert st.kind == "launch_vehicle" and isinstance(s, LaunchVehicleSettings)
    assert s.vehicle == VEHICLE.resolve() and s.margins_filter == "flight" and s.flight is not None
    assert s.flight_times == ("liftoff", "max_q", "meco") and s.dispersion_cases == 1000
    ours = tomllib.loads(STUDY.read_text(encoding="utf-8"))["flight"]
    seed = tomllib.loads(SEED_STUDY.read_text(encoding="utf-8"))["flight"]
    # switch times are times of each vehicle's own flight: the seed study states one, this one none
    # (a switch at 29 s was tried: no segment design was better, docs/launch_vehicle_second.md)
    assert set(ours) == set(seed) - {"switch_times_s"}
    assert {k: v for k, v in ours.items() if k != "drop_phase_rows"} == \
        {k: v for k, v in seed.items() if k not in ("drop_phase_rows", "switch_times_s")}


def test_the_vehicle_series_follow_the_rules_of_its_header():
    """Header items 3, 6 and 7: the gimbal at s = 0, the c.p. at s = 60 m, the IMU at s = 57 m and
    the mid-body gyro at s = 32 m; the PD gains placed at w_n = 0.6 rad/s, zeta = 0.7 with the
    aero floor -- recomputed from the file's own rigid-body rows (4-digit rounding)."""
    v = read_vehicle(VEHICLE)
    tr = v.trajectory
    assert len(tr.times_s) == 17 and tr.start_s == 4.0 and tr.stop_s == 152.0
    assert dict(tr.events) == {"liftoff": 10.0, "max_q": 48.5, "meco": 152.0}
    for t in tr.times_s:
        ft = v.at(float(t))
        rb = ft.rigid
        cg = -rb.x_gimbal_m
        assert math.isclose(rb.x_cp_m + cg, 60.0, abs_tol=0.06), t
        x = {s.name: s.x_m + cg for s in ft.sensors}
        assert math.isclose(x["IMU"], 57.0, abs_tol=0.06) and math.isclose(x["midbody"], 32.0, abs_tol=0.06), t
        mu_c = rb.thrust_gimballed_N * cg / rb.pitch_inertia_reduced_kg_m2
        mu_a = rb.normal_force_slope_N_per_rad * rb.x_cp_m / rb.pitch_inertia_reduced_kg_m2
        kp = max((0.6 ** 2 + mu_a) / mu_c, 2.5 * mu_a / mu_c)
        ap = _base_autopilot(ft)
        assert math.isclose(ap.Kp, kp, rel_tol=2e-3), t
        assert math.isclose(ap.Kd_s, 2 * 0.7 * 0.6 / mu_c, rel_tol=2e-3), t


def test_the_vehicle_differs_from_the_seed_booster():
    ours, seed = read_vehicle(VEHICLE), read_vehicle(SEED_VEHICLE)

    def ranges(v):
        fts = [v.at(float(t)) for t in v.trajectory.times_s]
        f1 = [ft.bending[0].frequency_rad_s / (2 * math.pi) for ft in fts]
        slosh = [s.frequency_rad_s / (2 * math.pi) for ft in fts for s in ft.slosh]
        return (min(f1), max(f1)), (min(slosh), max(slosh)), [s.name for s in fts[0].sensors]
    (f1_o, sl_o, sens_o), (f1_s, sl_s, sens_s) = ranges(ours), ranges(seed)
    assert f1_o[1] / f1_o[0] > 2.0 > f1_s[1] / f1_s[0]          # mode 1 doubles along this flight
    assert sl_o[1] > 0.9 > 0.6 > sl_s[1]                           # slosh up to the first bending mode
    assert sens_o != sens_s and ours.trajectory.stop_s != seed.trajectory.stop_s


def _peak_db(vehicle: str, time: str, mode: str, path: str) -> float:
    """``mode``'s peak (dB) at flight time ``time``: in the loop without a rate filter
    (``loop``), with the attitude path alone (``attitude``), or that without the vehicle's
    attitude filter (``attitude-unfiltered``)."""
    v = read_vehicle(VEHICLES[vehicle])
    ft = v.time(time) if time in v.times else v.at(float(time))
    ap = _base_autopilot(ft)
    if path == "attitude-unfiltered":
        ap = dataclasses.replace(ap, attitude_filter=None)
    rp = rate_path_loop(ft, ap, Criteria.from_mapping(ft.criteria, "<vehicle>", "criteria"))
    bm = rp.margins(None, [1.0 if path == "loop" else 0.0])
    return float(bm.mode_peak_gain_db[0, bm.modes.names.index(mode)])


def test_the_documented_loop_figures_are_computed():
    figs = [f for f in quoted_figures() if f[3] == "lv2-peak"]
    assert len(figs) >= 4
    for doc, line, printed, _, key in figs:
        vehicle, time, mode, path = (w.strip() for w in key.split("|"))
        assert_quoted(printed, _peak_db(vehicle, time, mode, path), f"{doc}:{line} ({key})")


def test_without_its_attitude_filter_no_rate_filter_could_gain_stabilize_bending_2():
    """Header item 8: bending_2 through the attitude path alone is above -6 dB at liftoff without
    the attitude low-pass, below it with."""
    assert _peak_db("medium", "liftoff", "bending_2", "attitude-unfiltered") > -6.0
    assert _peak_db("medium", "liftoff", "bending_2", "attitude") < -6.0


@pytest.mark.slow
def test_the_shipped_files_are_the_derivation():
    """``models/vehicles/medium_two_stage_derivation.py --check``: the vehicle file and the base
    requirement set are what the stated models give (a few seconds of beam and ascent)."""
    import importlib.util

    path = model_path("vehicles/medium_two_stage_derivation.py")
    spec = importlib.util.spec_from_file_location("medium_two_stage_derivation", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    # numbers to the files' 4 significant digits (a value at a rounding edge may print one digit apart with
    # another LAPACK), everything else exactly
    _same(tomllib.loads(VEHICLE.read_text(encoding="utf-8")), tomllib.loads(mod.vehicle_toml()), "vehicle")
    _same(tomllib.loads(model_path("filters/medium_two_stage_requirements.toml").read_text(encoding="utf-8")),
          tomllib.loads(mod.requirements_toml(VEHICLE)), "requirements")


def _same(a, b, where):
    if isinstance(a, dict):
        assert isinstance(b, dict) and set(a) == set(b), where
        for k in a:
            _same(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, list) and a and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in a):
        # a series: to 4 digits of its own scale (a mode slope designed to be zero at a gyro is eigenvector
        # noise, 1e-8 of the series, whose digits differ with the LAPACK build and its threads)
        scale = max(abs(x) for x in a)
        assert isinstance(b, list) and len(b) == len(a), where
        assert b == pytest.approx(a, rel=2e-3, abs=2e-3 * scale), where
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _same(x, y, f"{where}[{i}]")
    elif isinstance(a, (int, float)) and not isinstance(a, bool):
        assert isinstance(b, (int, float)) and b == pytest.approx(a, rel=2e-3, abs=1e-9), where
    else:
        assert a == b, where


# ------------------------------------------------------------------ slow: the study run
@pytest.fixture(scope="module")
def second_study_run(tmp_path_factory):
    from tests.studies.test_study import _run_study_cli

    out = tmp_path_factory.mktemp("second_vehicle") / "lv2"
    rc, outcome = _run_study_cli(STUDY, out)
    return rc, outcome, out


@pytest.mark.slow
def test_the_second_vehicle_passes_every_nominal_margin_with_one_filter(second_study_run):
    rc, outcome, out = second_study_run
    res, report = outcome.results, outcome.report
    assert (out / "report.html").is_file() and (out / "summary.csv").is_file()
    fl = res["flight"]
    v = read_vehicle(VEHICLE)
    times = fl.verification.times
    assert len(times) >= 20 and [t.time_label for t in times] == [lab for lab, _ in analysis_times(v, 20)]
    assert {"liftoff", "max_q", "meco"} <= {t.time_label for t in times}
    assert all(t.passed and t.closed_loop_stable for t in times)
    assert fl.passed and fl.report.passed
    rows = {r.name: r for r in report.summary}
    assert rows["whole-flight filter: every row after float32 rounding: least slack"].passed
    for t, by_filter in res["filtered"].items():
        r = by_filter["whole-flight filter"]
        assert r.passed and r.closed_loop_stable, t
    # the failures are dispersed ones only, and no dispersed case is unstable
    assert rc == 1 and report.failed
    for r in report.failed:
        assert "dispersed" in r.name, r.name
    for t in res["dispersions"]:
        assert rows[f"{t}, dispersed: closed-loop unstable cases"].value == 0
        assert rows[f"dispersed, {t}: closed loop stable met"].passed


@pytest.mark.slow
def test_the_documented_study_figures_are_the_run(second_study_run):
    _, outcome, _ = second_study_run
    rows = {r.name: r for r in outcome.report.summary}
    figs = [f for f in quoted_figures() if f[3] == "lv2"]
    assert len(figs) >= 4
    for doc, line, printed, _, key in figs:
        assert key in rows, f"{doc}:{line}: no summary row {key!r}"
        assert_quoted(printed, float(rows[key].value), f"{doc}:{line} (lv2: {key})")
