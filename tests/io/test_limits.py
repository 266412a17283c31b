"""workbench.io.limits and the smaller cases of issue 16 item 9, one test each."""

import os
import tomllib

import numpy as np
import pytest

from tests.io.hostile_cases import dump_toml, small_sct
from workbench.core.errors import InputFileError, ValidationError
from workbench.core.filters import Filter, Section
from workbench.io import limits
from workbench.io.filter_json import read_filter, write_filter
from workbench.io.resources import model_path


def test_check_count_names_the_place_and_the_limit():
    with pytest.raises(InputFileError, match=r"f.json: sections: declares 300 sections; the limit is 256 "
                                             r"\(docs/formats/limits.md\)"):
        limits.check_count(300, limits.MAX_SECTIONS, "f.json", "sections", "sections")
    assert limits.check_count(3, 5, "f", "k", "x") == 3


def test_a_fifo_is_refused_without_blocking(tmp_path):
    fifo = tmp_path / "pipe.toml"
    os.mkfifo(fifo)
    with pytest.raises(InputFileError, match="FIFO"):
        limits.read_input_text(fifo)


@pytest.mark.parametrize("raw,match", [(b"\xff\xfea\x00", "UTF-16"), (b"a = 1\x00", "binary"),
                                       (b"a = 'caf\xe9'\n", "line 1: is not UTF-8")])
def test_text_must_be_utf8(tmp_path, raw, match):
    p = tmp_path / "x.toml"
    p.write_bytes(raw)
    with pytest.raises(InputFileError, match=match):
        limits.read_input_text(p)


def test_check_tree_bounds_nesting_and_integers():
    deep = []
    for _ in range(100):
        deep = [deep]
    with pytest.raises(InputFileError, match="nested deeper than 64"):
        limits.check_tree(deep, "f")
    with pytest.raises(InputFileError, match=r"a\.b\[1\]: integer with 400 digits"):
        limits.check_tree({"a": {"b": [1, int("9" * 400)]}}, "f")
    with pytest.raises(InputFileError, match="64-bit"):
        limits.check_tree({"a": 2 ** 63}, "f", int_bits=64)
    limits.check_tree({"a": [1, 2.5, {"b": 2 ** 62}]}, "f", int_bits=64)


def test_parse_json_deep_and_huge_are_one_line():
    with pytest.raises(InputFileError, match="nested deeper"):
        limits.parse_json("[" * 100_000 + "]" * 100_000, "f.json")
    with pytest.raises(InputFileError, match="f.json"):
        limits.parse_json('{"a": ' + "9" * 5000 + "}", "f.json")


def test_band_coverage_states_what_was_found():
    f = np.r_[np.geomspace(0.1, 4.0, 30), 10.0, np.geomspace(61.0, 100.0, 10)]
    with pytest.raises(InputFileError, match=r"1 point\(s\) inside the band 4.5-60 Hz .* gap"):
        limits.check_band_coverage(f, (4.5, 60.0), "d.h5", "/ attrs.structural_band_hz")
    with pytest.raises(InputFileError, match="not covered: the data span 0.1-30 Hz"):
        limits.check_band_coverage(np.geomspace(0.1, 30.0, 400), (4.5, 60.0), "d.h5", "b")
    limits.check_band_coverage(np.geomspace(0.1, 100.0, 60), (4.5, 60.0), "d.h5", "b")


def test_a_40th_order_section_written_is_read_back(tmp_path):
    """The writer leaves out a zpk whose roots do not reproduce the section (issue 16 item 9)."""
    rng = np.random.default_rng(0)
    r = rng.uniform(0.3, 0.95, 20) * np.exp(1j * rng.uniform(0.1, 3.0, 20))
    z = rng.uniform(0.3, 0.99, 20) * np.exp(1j * rng.uniform(0.1, 3.0, 20))
    num = np.real(np.poly(np.r_[z, z.conj()]))
    den = np.real(np.poly(np.r_[r, r.conj()]))
    filt = Filter([Section(num, den, "z", 0.02)], "x40")
    p = write_filter(filt, tmp_path / "f.json")
    back = read_filter(p)
    f = np.geomspace(0.1, 24.0, 50)
    np.testing.assert_allclose(back.response(f), filt.response(f), rtol=1e-12)


def _fighter(tmp_path, **grid):
    doc = tomllib.loads(model_path("aircraft/generic_fighter.toml").read_text())
    doc["grid"].update(grid)
    p = tmp_path / "m.toml"
    p.write_text(dump_toml(doc))
    return p


@pytest.mark.parametrize("grid,match", [({"seed": 5.5}, "grid.seed: must be an integer"),
                                        ({"points": 300_000_000}, "grid.points: declares 300,000,000"),
                                        ({"points": int("9" * 400)}, "grid.points: integer with 400 digits")])
def test_fighter_grid_is_checked_before_anything_is_allocated(tmp_path, grid, match):
    from workbench.sct.fighter import read_fighter_model

    with pytest.raises(InputFileError, match=match):
        read_fighter_model(_fighter(tmp_path, **grid))


def test_negative_csv_frequency_is_named(tmp_path):
    from tests.io.hostile_cases import CHANNEL_MAP
    from workbench.sct.importer import read_channel_map, read_csv_frf

    m = tmp_path / "map.toml"
    m.write_text(dump_toml(CHANNEL_MAP))
    c = tmp_path / "x.csv"
    c.write_text("frequency_hz,GYRO_Q/ELEV:re,GYRO_Q/ELEV:im,ACC_NZ/ELEV:re,ACC_NZ/ELEV:im\n-1,1,0,1,0\n2,1,0,1,0\n")
    with pytest.raises(InputFileError, match=r"x.csv: line 2: negative frequency -1 Hz"):
        read_csv_frf(c, read_channel_map(m))


def test_envelope_crossover_beyond_the_data_is_refused():
    from workbench.envelopes.problem import EnvelopeProblem

    with pytest.raises(ValidationError, match="crossover_hz: 1e.09 Hz lies outside the data"):
        EnvelopeProblem.from_sct(small_sct(), crossover_hz=1e9)


def test_the_limits_document_states_the_module_values():
    """docs/formats/limits.md quotes every limit; each figure equals the constant the readers use."""
    from pathlib import Path

    text = (Path(__file__).resolve().parents[2] / "docs" / "formats" / "limits.md").read_text(encoding="utf-8")
    rows = {"frequency points": limits.MAX_FREQUENCY_POINTS, "configurations": limits.MAX_CONFIGURATIONS,
            "channels": limits.MAX_CHANNELS, "response values": limits.MAX_RESPONSE_ELEMENTS,
            "sections": limits.MAX_SECTIONS, "coefficients per section": limits.MAX_SECTION_ORDER + 1,
            "total order": limits.MAX_TOTAL_ORDER, "design order": limits.MAX_DESIGN_ORDER,
            "design starts": limits.MAX_DESIGN_STARTS, "workers": limits.MAX_WORKERS,
            "delay frames": limits.MAX_DELAY_FRAMES,
            "dispersion cases": limits.MAX_DISPERSION_CASES, "nesting": limits.MAX_NESTING}
    for name, value in rows.items():
        assert f"| {name} | {value:,}" in text, name
    assert f"| document file | {limits.MAX_DOCUMENT_BYTES // 1024 ** 2} MiB" in text
    assert f"| measurement file | {limits.MAX_TEXT_BYTES // 1024 ** 2} MiB" in text
    assert f"| HDF5 file | {limits.MAX_BINARY_BYTES // 1024 ** 3} GiB" in text
    assert f"1/{limits.MIN_POINTS_PER_DECADE} decade" in text
    from workbench.envelopes.design import MIN_ENVELOPE_GAIN_DB

    assert f"[{MIN_ENVELOPE_GAIN_DB:g}, 0] dB" in text
    from workbench.io.resources import data_path
    from workbench.io.sct_hdf5 import read_sct

    d = read_sct(data_path("generic_fighter_sct.h5"))      # "the largest shipped data set" as quoted
    assert f"{d.frequency_hz.size:,} frequencies, {len(d.configurations)} configurations" in text
    assert f"{len(d.outputs)} outputs and {len(d.inputs)} inputs" in text


def test_a_filter_whose_zpk_gain_overflows_is_written_without_zpk_and_read_back(tmp_path):
    """num 1e300 over den 1e-300: the zpk gain is inf, so no zpk is written (a null gain would
    be refused by the reader), and the file reads back; no overflow warning."""
    import json
    import warnings

    from workbench.core.filters import Filter, Section
    from workbench.io.filter_json import read_filter, write_filter

    f = Filter([Section([1e300, 0.0], [1e-300, 0.5], "z", 0.02)], "big")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        write_filter(f, tmp_path / "big.json")
    assert "zpk" not in json.loads((tmp_path / "big.json").read_text())
    back = read_filter(tmp_path / "big.json")
    assert back.sections[0].num[0] == 1e300 and back.sections[0].den[0] == 1e-300


@pytest.mark.parametrize("where", ["stat", "open"])
def test_an_unreadable_file_is_one_line_exit_2(tmp_path, monkeypatch, capsys, where):
    """``chmod 000`` does not stop root (CI runs as root), so the refusal is made here by the
    system call failing with EACCES, at the stat or at the open."""
    import errno

    from workbench.cli.main import main

    vehicle = tmp_path / "vehicle.toml"
    vehicle.write_bytes(model_path("vehicles/large_booster_seed000.toml").read_bytes())
    real = getattr(limits.os, where)

    def denied(path, *args, **kwargs):
        if str(path) == str(vehicle):
            raise PermissionError(errno.EACCES, "Permission denied", str(path))
        return real(path, *args, **kwargs)
    monkeypatch.setattr(limits.os, where, denied)
    rc = main(["margins", str(vehicle), "--time", "max_q"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and err == [f"workbench: error: {vehicle}: permission denied"], err
