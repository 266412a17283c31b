"""Requirement evaluation on filters whose worst values are known in closed form."""

import numpy as np
import pytest

from workbench import Filter, InputFileError, Section
from workbench.core.frequency_response import FrequencyResponse
from workbench.core.requirements import (
    check_filter,
    continuous_phase_deg,
    evaluate,
    parse_requirements,
    read_requirements,
)
from workbench.io.resources import model_path


def reqs(text, tmp_path, name="r.toml"):
    p = tmp_path / name
    p.write_text(text)
    return read_requirements(p)


def resonance(fn_hz, zeta):
    wn = 2 * np.pi * fn_hz
    return Filter([Section([0, 0, 1.0], [1 / wn**2, 2 * zeta / wn, 1.0], "s")])


def test_lightly_damped_peak_is_found(tmp_path):
    # 0.5 % damping: peak 1/(2 z sqrt(1-z^2)) at fn sqrt(1 - 2 z^2), a very narrow spike.
    zeta, fn = 0.005, 7.3
    r = reqs("[[gain]]\nband_hz = [1.0, 20.0]\nmax_db = 45.0\n", tmp_path)
    peak_db = -20 * np.log10(2 * zeta * np.sqrt(1 - zeta**2))
    filt = resonance(fn, zeta)
    for response in (filt, filt.response):  # with and without the filter's pole frequencies as hints
        row = evaluate(r, response).rows[0]
        assert row.worst == pytest.approx(peak_db, abs=0.01)
        assert row.worst_frequency_hz == pytest.approx(fn * np.sqrt(1 - 2 * zeta**2), rel=1e-4)
        assert row.slack == pytest.approx(45.0 - peak_db, abs=0.01) and row.passed


def test_min_row_of_a_notch_and_slack_signs(tmp_path):
    wn = 2 * np.pi * 10.0
    filt = Filter.notch(wn, 0.01, wn, 0.5)  # depth zn/zd = 0.02 -> -33.98 dB at 10 Hz
    r = reqs("[[gain]]\nband_hz = [5.0, 20.0]\nmin_db = -30.0\nmax_db = 0.5\n", tmp_path)
    rows = {x.bound_kind: x for x in evaluate(r, filt).rows}
    assert rows["min"].worst == pytest.approx(20 * np.log10(0.02), abs=0.01)
    assert rows["min"].worst_frequency_hz == pytest.approx(10.0, rel=1e-4)
    assert rows["min"].slack < 0 and not rows["min"].passed
    assert rows["max"].worst <= 1e-9 and rows["max"].passed


def test_phase_of_a_first_order_lag_and_continuity(tmp_path):
    fc = 0.5
    lag = Filter([Section([0, 1.0], [1 / (2 * np.pi * fc), 1.0], "s")])
    r = reqs("[[phase]]\nfrequency_hz = 1.0\nmin_deg = -60\nmax_deg = -50\n", tmp_path)
    rows = evaluate(r, lag).rows
    exact = -np.degrees(np.arctan(1.0 / fc))
    assert rows[0].worst == pytest.approx(exact, abs=1e-9)
    assert [x.passed for x in rows] == [False, True]  # -63.4 deg: below -60, below -50
    # Four lightly damped poles between DC and 3 Hz: -360 deg, not wrapped to 0.
    cascade = resonance(1.0, 0.01).cascade(resonance(2.0, 0.01))
    assert continuous_phase_deg(cascade.response, [3.0])[0] == pytest.approx(
        np.degrees(np.unwrap(np.angle(cascade.response(np.geomspace(1e-3, 3.0, 100000)))))[-1], abs=1e-6)
    assert continuous_phase_deg(cascade.response, [3.0])[0] < -350


def test_digital_filter_against_closed_form(tmp_path):
    # One real pole: H = (1 - a) / (1 - a z^-1); |H| is largest at DC (0 dB) and falls monotonically.
    a, t = 0.9, 0.02
    filt = Filter([Section([1 - a, 0.0], [1.0, -a], "z", t)])
    r = reqs(f"[meta]\ndomain = 'z'\nsample_time_s = {t}\n[[gain]]\nband_hz = [1.0, 24.0]\nmax_db = -10\n",
             tmp_path)
    row = check_filter(filt, r).rows[0]
    z = np.exp(2j * np.pi * 1.0 * t)
    assert row.worst == pytest.approx(20 * np.log10(abs((1 - a) / (1 - a / z))), abs=1e-9)
    assert row.worst_frequency_hz == pytest.approx(1.0)


def test_measured_response_is_used_on_its_grid(tmp_path):
    f = np.geomspace(0.1, 10, 201)
    h = 1 / (1 + 1j * f / 2.0)
    r = reqs("[[gain]]\nband_hz = [0.5, 5.0]\nmin_db = -20\n[[phase]]\nfrequency_hz = 2.0\nmax_deg = 0\n", tmp_path)
    rows = evaluate(r, FrequencyResponse(f, h)).rows
    assert rows[0].worst == pytest.approx(-45.0, abs=0.05)
    assert rows[1].worst == pytest.approx(20 * np.log10(abs(1 / (1 + 5j / 2))), abs=0.01)


def test_sample_time_mismatch_names_the_key(tmp_path):
    r = reqs("[meta]\ndomain = 'z'\nsample_time_s = 0.02\n[[gain]]\nband_hz = [1.0, 2.0]\nmax_db = 0\n", tmp_path)
    filt = Filter([Section([1.0, 0.0], [1.0, -0.5], "z", 0.01)])
    with pytest.raises(InputFileError, match=r"r.toml: meta.sample_time_s: is 0.02 s"):
        check_filter(filt, r)


@pytest.mark.parametrize("text, place", [
    ("[[gain]]\nband_hz = [2.0, 1.0]\nmax_db = 0\n", "gain[0].band_hz"),
    ("[[gain]]\nband_hz = [1.0, 2.0]\n", "gain[0]: has neither"),
    ("[[phase]]\nfrequency_hz = 0\nmin_deg = 0\n", "phase[0].frequency_hz"),
    ("[meta]\ndomain = 'z'\nsample_time_s = 0.02\n[[phase]]\nfrequency_hz = 25\nmin_deg = 0\n",
     "phase[0].frequency_hz: 25 Hz is at or above the Nyquist"),
    ("[[gain]]\nband_hz = [1.0, 2.0]\nmax_db = 0\nmaxdb = 1\n", "gain[0].maxdb: unknown key"),
    ("[meta]\ndomain = 'z'\n[[gain]]\nband_hz = [1.0, 2.0]\nmax_db = 0\n", "meta.sample_time_s"),
    ("[meta]\norder = 7\n[[gain]]\nband_hz = [1.0, 2.0]\nmax_db = 0\n", "meta.order"),
    ("[design]\nstarts = 2.5\n[[gain]]\nband_hz = [1.0, 2.0]\nmax_db = 0\n", "design.starts"),
    ("[[gain]]\nband_hz = [1.0, 2.0]\nmax_db = 0\n[[gain]]\nband_hz = [1.0, 3.0]\nmin_db = 1\nmax_db = 0\n",
     "gain[1].min_db"),
    ("title = 'x'\n", "title: unknown key"),
    ("[[gain]\n", "invalid TOML"),
])
def test_malformed_files_name_the_place(tmp_path, text, place):
    with pytest.raises(InputFileError) as exc:
        reqs(text, tmp_path)
    assert str(exc.value).startswith(str(tmp_path / "r.toml"))
    assert place in str(exc.value)


def test_shipped_table1_file_matches_the_seed():
    r = read_requirements(model_path("filters/seed000_table1.toml"))
    assert (r.domain, r.sample_time_s, r.order) == ("z", 0.02, 8)
    assert [(p.frequency_hz, p.min_deg, p.max_deg) for p in r.phase] == [
        (0.2, -15.0, None), (0.8, -95.0, -85.0), (0.95, -120.0, -110.0), (1.2, None, -150.0)]
    assert [(g.band_hz, g.min_db, g.max_db) for g in r.gain] == [
        ((0.1, 0.6), -1.0, 1.0), ((0.6, 2.0), None, 1.0), ((1.9, 15.0), None, -26.0), ((1.9, 2.28), None, -32.0)]
    assert [g.weight > 0 for g in r.gain] == [False, False, True, True]
    assert parse_requirements({"gain": [{"band_hz": [1.0, 2.0], "max_db": 0.0}]}).gain[0].weight == 0.0


def test_continuous_phase_stops_refining_a_noise_like_response():
    """A response whose phase jumps at every refinement (numerical noise, as a 12th-order direct
    form near DC gives) stops at the grid cap instead of doubling the grid each pass (it took a
    design round to tens of millions of points and out of memory)."""
    from workbench.core import requirements as rq

    calls = []

    def noisy(f):
        f = np.asarray(f, float)
        calls.append(f.size)
        return np.exp(1j * 1e9 * f)         # 5 deg steps would need ~1e10 points up to 1 Hz

    with pytest.warns(RuntimeWarning, match="not resolved"):
        out = continuous_phase_deg(noisy, [0.5, 1.0])
    assert out.shape == (2,) and np.all(np.isfinite(out))
    assert sum(calls) <= 2 * rq._MAX_PHASE_GRID
