"""Trajectory tables (docs/formats/vehicle-trajectory.md): exact at the tabulated times, monotone
between them, one-line errors."""

import dataclasses
import re
from pathlib import Path

import numpy as np
import pytest

from workbench.cli.main import main
from workbench.core.errors import InputFileError
from workbench.launch_vehicle.dispersions import vehicle_margins
from workbench.launch_vehicle.vehicle import read_vehicle

ROOT = Path(__file__).resolve().parents[2]
FROZEN = ROOT / "models" / "vehicles" / "large_booster_seed000.toml"
TRAJ = ROOT / "models" / "vehicles" / "large_booster_seed000_trajectory.toml"
_SKIP = ("name", "description", "source_path", "vehicle_name")


@pytest.fixture(scope="module")
def traj():
    return read_vehicle(TRAJ)


def _numbers(ft):
    return {f.name: getattr(ft, f.name) for f in dataclasses.fields(ft) if f.name not in _SKIP}


@pytest.mark.parametrize("name,time_s", [("liftoff", 8.0), ("max_q", 72.0), ("booster_burnout", 120.0)])
def test_at_a_tabulated_time_the_analysis_equals_the_frozen_file(traj, name, time_s):
    frozen = read_vehicle(FROZEN).time(name)
    ft = traj.at(time_s)
    assert _numbers(ft) == _numbers(frozen)
    assert traj.time(name) == dataclasses.replace(ft, name=name, description=traj.time(name).description)
    a, b = vehicle_margins(ft)[0].to_dict(), vehicle_margins(frozen)[0].to_dict()
    for key in ("margins", "modes", "crossings", "closed_loop_stable"):
        assert a[key] == b[key], key          # bit for bit


def test_the_shipped_table_spans_liftoff_to_burnout(traj):
    t = traj.trajectory.times_s
    assert t.size >= 10 and t[0] <= 8.0 and t[-1] == 120.0
    assert traj.default_time == "max_q" and set(traj.times) == {"liftoff", "max_q", "booster_burnout"}
    assert "[EST]" in TRAJ.read_text() and "Provenance" in TRAJ.read_text()


def test_pchip_never_overshoots_and_linear_is_linear(traj, tmp_path):
    tr = traj.trajectory
    dense = np.linspace(tr.start_s, tr.stop_s, 400)
    vals = np.array([tr.values_at(t) for t in dense])
    k = np.clip(np.searchsorted(tr.times_s, dense, side="right") - 1, 0, tr.times_s.size - 2)
    lo = np.minimum(tr.values[k], tr.values[k + 1])
    hi = np.maximum(tr.values[k], tr.values[k + 1])
    assert np.all(vals >= lo - 1e-9 * np.abs(lo)) and np.all(vals <= hi + 1e-9 * np.abs(hi))
    text = TRAJ.read_text().replace('interpolation = "pchip"', 'interpolation = "linear"')
    path = tmp_path / "lin.toml"
    path.write_text(text.replace("../filters/", str(FROZEN.parents[1] / "filters") + "/"))
    lin = read_vehicle(path)
    a, b = lin.at(64.0).rigid.mass_reduced_kg, lin.at(72.0).rigid.mass_reduced_kg
    assert lin.at(68.0).rigid.mass_reduced_kg == pytest.approx(0.5 * (a + b), rel=1e-12)
    # interpolated pendulum: the frequency follows that time's axial acceleration and length
    ft = traj.at(50.0)
    assert ft.slosh[0].frequency_rad_s == pytest.approx(np.sqrt(ft.rigid.axial_accel_m_s2 / _pendulum(traj, 50.0)),
                                                         rel=1e-12)


def _pendulum(traj, t):
    tr = traj.trajectory
    col = tr.places.index("trajectory.slosh[0].pendulum_length_m")
    return tr.values_at(t)[col]


def _broken(tmp_path, old, new, count=1):
    text = TRAJ.read_text()
    assert old in text
    path = tmp_path / "broken.toml"
    path.write_text(text.replace(old, new, count).replace("../filters/", str(FROZEN.parents[1] / "filters") + "/"))
    return path


@pytest.mark.parametrize("old,new,place,words", [
    ("flight_time_s = [4.0, 8.0, 20.0, 32.0", "flight_time_s = [4.0, 8.0, 32.0, 20.0",
     "trajectory.flight_time_s[3]", "increase strictly"),
    ("x_cp_m = [22.0, 22.0, 21.0,", "x_cp_m = [22.0, 21.0,", "trajectory.rigid_body.x_cp_m", "has 11 values"),
    ('frequency_hz = [2.88, 2.9,', 'frequency_hz = [1.7, 2.9,', "trajectory.bending[2].frequency_hz",
     "crosses bending mode 1"),
    ('interpolation = "pchip"', 'interpolation = "cubic"', "trajectory.interpolation", "must be one of"),
    ("damping_ratio = 0.02", "damping_ratio = [0.02, 0.02, 0.02, 0.02, 1.5, 0.02, 0.02, 0.02, 0.02, 0.02, 0.02, 0.02]",
     "trajectory.slosh[0].damping_ratio", "flight_time_s[4] = 44 s"),
    ("booster_burnout = 120.0", "booster_burnout = 130.0", "trajectory.events.booster_burnout", "outside"),
])
def test_a_broken_table_is_one_line_naming_file_and_key(tmp_path, old, new, place, words):
    path = _broken(tmp_path, old, new)
    with pytest.raises(InputFileError) as err:
        read_vehicle(path)
    msg = str(err.value)
    assert "\n" not in msg and msg.startswith(f"{path}: {place}: "), msg
    assert words in msg, msg


def test_time_outside_the_table_and_frozen_files(traj, capsys):
    with pytest.raises(InputFileError, match=re.escape("outside the table (4 to 120 s")):
        traj.at(121.0)
    with pytest.raises(InputFileError, match="no trajectory table"):
        read_vehicle(FROZEN).at(72.0)
    assert main(["margins", str(TRAJ), "--time-s", "130"]) == 2
    assert "outside the table" in capsys.readouterr().err


def test_margins_at_any_time_from_the_cli(capsys):
    code = main(["margins", str(TRAJ), "--time-s", "72.5"])
    out = capsys.readouterr().out
    assert code in (0, 1) and "t=72.5s" in out and "aero_gain_margin" in out


def test_criteria_overrides_reach_every_flight_time(traj):
    """``Vehicle.with_criteria``: the named times and any time of the table judge by the file's
    criteria with the overrides on top; the vehicle read from the file is unchanged."""
    from workbench.launch_vehicle.margins import Criteria

    over = traj.with_criteria({"rigid_phase_margin_deg": 35.0})
    assert traj.with_criteria({}) is traj
    for ft in (over.time("max_q"), over.at(50.0), over.at(8.0)):
        crit = Criteria.from_mapping(ft.criteria, "x", "criteria")
        assert crit.rigid_phase_margin_deg == 35.0
        base = Criteria.from_mapping(traj.at(ft.flight_time_s).criteria, "x", "criteria")
        assert base.rigid_phase_margin_deg == 30.0 and crit.aero_gain_margin_db == base.aero_gain_margin_db
    res = vehicle_margins(over.at(50.0))[0]
    assert res.margins["rigid_phase_margin"]["required"] == 35.0
    assert vehicle_margins(traj.at(50.0))[0].margins["rigid_phase_margin"]["required"] == 30.0
