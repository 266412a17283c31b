"""Number-of-sections study (seed 001, III.C, Fig. 6) and margin verification with the designed filters."""

import numpy as np
import pytest

from workbench.errors import ValidationError
from workbench.filters import Filter, notch_section
from workbench.loops import check_gain_stabilization
from workbench.notch_design import NotchSpec, PathEnvelope
from workbench.resources import data_path
from workbench.sct_hdf5 import SCTData
from workbench.section_study import choose_sections, section_study, verify_margins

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
    study = section_study([env], 3, NotchSpec(sample_rate_hz=None, n_starts=1), min_improvement_deg=0.1)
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


def test_designed_filters_meet_the_margins_exact_and_bound():
    data = _siso_data()
    before = check_gain_stabilization(data, 8.0, sensor_filters=None, method="auto")
    assert not before.passed                                              # the resonance needs a notch
    # SISO: the broken loop is L = P C F, so the envelope is -8 dB - |P C| (worst configuration) in band
    lpc = 20 * np.log10(np.max([np.abs(data.plant[c][:, 0, 0]) for c in data.configurations], axis=0))
    band = (GRID >= 4.0) & (GRID <= 60.0)
    g = np.where(band, np.minimum(0.0, -8.0 - lpc), 0.0)
    g[g > -1e-6] = 0.0
    env = PathEnvelope("q", GRID, g)
    study = section_study([env], 2, NotchSpec(n_starts=1))
    design = study.design_at(study.max_sections)
    assert design.feasible, design.paths["q"].message()
    check = verify_margins(data, design.filters, 8.0)
    assert check.passed and check.bound.passed
    for r in check.exact.rows:
        assert r.margin_db >= 8.0
    assert "Magnitude bound" in check.table()


@pytest.mark.slow
def test_generic_fighter_two_sections_meet_all_margins(tmp_path):
    """Whole chain on the shipped data set at N = 2 (the closing-note run uses N up to 8)."""

    from workbench.envelopes import EnvelopeProblem, weighted_envelopes
    from workbench.sct_hdf5 import read_sct

    path = data_path("generic_fighter_sct.h5")  # shipped with the package
    data = read_sct(path)
    env = weighted_envelopes(EnvelopeProblem.from_sct(data), np.ones(len(data.outputs)))
    study = section_study(env, 2, NotchSpec(n_starts=1))
    design = study.design_at(2)
    assert design.feasible
    check = verify_margins(data, design.filters, 8.0)
    assert check.passed, check.exact.table()
    for ds in study.designs.values():
        assert ds[1].phase_lag_deg <= ds[0].phase_lag_deg + 1e-9
