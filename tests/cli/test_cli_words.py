"""Error messages name the option as the user wrote it, not the library's parameter (issue 16)."""

from __future__ import annotations

import argparse
import re

import pytest

from workbench.cli._words import in_user_words
from workbench.cli.main import main
from workbench.io.resources import data_path, model_path

INTERNAL = re.compile(r"\b(?:NotchSpec|PDAutopilot|EnvelopeProblem|Criteria)\b|\b[a-z]+_[a-z_]+(?:_db|_hz|_s):")


@pytest.mark.parametrize("argv, option", [
    (["margins", "{V}", "--delay-s", "-1"], "--delay-s"),
    (["envelopes", "{D}", "--margin-db", "nan", "-o", "{OUT}"], "--margin-db"),
    (["envelopes", "{D}", "--crossover-hz", "0", "-o", "{OUT}"], "--crossover-hz"),
    (["sct", "margins", "{D}", "--margin-db", "-5"], "--margin-db"),
    (["sct", "margins", "{D}", "--required-db", "-5"], "--required-db"),      # the deprecated spelling, as written
    (["notch", "{D}", "--sample-rate-hz", "-1", "--quiet", "-o", "{OUT}"], "--sample-rate-hz"),
])
def test_a_bad_option_value_is_named_as_the_user_wrote_it(argv, option, tmp_path, capsys):
    subst = {"{V}": str(model_path("vehicles/large_booster_seed000.toml")),
             "{D}": str(data_path("generic_fighter_sct.h5")), "{OUT}": str(tmp_path / "out")}
    rc = main([subst.get(a, a) for a in argv])
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip() and "is deprecated" not in ln]
    assert rc == 2 and len(err) == 1, err
    assert err[0].startswith(f"workbench: error: {option}: "), err[0]
    assert not INTERNAL.search(err[0]), err[0]
    assert not (tmp_path / "out").exists()


def test_a_name_the_user_did_not_write_is_left_alone():
    p = argparse.ArgumentParser()
    p.add_argument("--margin-db", type=float)
    msg = "margin_db: must be finite and > 0, got -3.0"
    assert in_user_words(msg, p, ["--margin-db", "-3"]) == "--margin-db: must be finite and > 0, got -3.0"
    assert in_user_words(msg, p, ["--margin-db=-3"]) == "--margin-db: must be finite and > 0, got -3.0"
    assert in_user_words(msg, p, []) == msg                    # the value came from a file: its key stays
    assert in_user_words("Criteria: rigid_gain_db must be > 0", p, ["--margin-db", "1"]).startswith("Criteria")


def test_variable_weight_gains_beyond_the_limit_are_refused_before_any_solve(tmp_path, capsys):
    """``--variable-weights 1e6,...`` overflowed exp(W * lag) and ran for minutes (issue 16 item 9)."""
    rc = main(["envelopes", str(data_path("generic_fighter_sct.h5")), "--variable-weights", "1e6,1,1,1,1",
               "--quiet", "--no-figures", "-o", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and err[0].startswith("workbench: error: --variable-weights: "), err
    assert "[1e+06, 1, 1, 1, 1]" in err[0] and "np.float64" not in err[0]
    assert not (tmp_path / "out").exists()


def test_large_variable_weight_gains_give_finite_weights():
    """At the limit (W = 100) the design runs and gives finite envelopes and lags (the weights
    exp(W * lag) / max are formed in log space, so no path's weight is inf / inf)."""
    import numpy as np

    from workbench.envelopes.design import EnvelopeProblem, variable_weight_envelopes
    from workbench.io.sct_hdf5 import read_sct

    problem = EnvelopeProblem.from_sct(read_sct(data_path("generic_fighter_sct.h5")))
    res = variable_weight_envelopes(problem, [100.0, 1.0, 1.0, 1.0, 1.0], max_iter=20)
    assert np.all(np.isfinite(res.max_gain_db[res.in_band])) and np.all(np.isfinite(res.phase_lag_deg))


def test_a_qz_failure_names_the_vehicle_file_and_flight_time(qz_fails, capsys):
    """Extreme parameters can make LAPACK's QZ fail: one line naming the file and flight time,
    exit 2 (issue 16 item 9: it named no file)."""
    vehicle = str(model_path("vehicles/large_booster_seed000.toml"))
    rc = main(["margins", vehicle, "--time", "max_q"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1, err
    assert err[0].startswith(f"workbench: error: {vehicle}: times.max_q: the plant's zeros cannot be computed"), err
