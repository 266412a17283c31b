"""The campaign report section (issue 20): rows, the acceptance rule and its verdict, from a
summary made here (no Dask)."""

import pytest

from workbench.core.errors import ValidationError
from workbench.report.document import Figure, Paragraph, Table
from workbench.studies.campaign_section import AcceptanceRule, acceptance, campaign_section


def _summary(fraction=(1.0, 0.995, 1.0), unstable=(0.0, 0.0, 0.0), worst=-3.5):
    m = {"column": "rigid_phase_margin", "unit": "deg", "required": 30.0, "nominal": [41.0, 38.0, 44.0],
         "min": [35.0, worst, 36.0], "p1": [36.0, 31.0, 37.0], "p50": [40.0, 37.0, 43.0], "p99": [42.0, 40.0, 45.0],
         "fraction_passed": list(fraction), "worst_case": [3, 17, 4],
         "worst": {"value": worst, "flight_time_s": 60.0, "case": 17, "perturbation": {"Kp": 1.12, "wb": [0.9, 1.0]}}}
    return {"flight_time_s": [10.0, 60.0, 110.0], "cases": 200, "analyses": 600, "case_rule": "case 0 nominal",
            "margins": {"rigid_phase_margin": m},
            "closed_loop": {"unstable_fraction": list(unstable), "passed_fraction": list(fraction)}}


def test_rows_are_the_worst_over_the_flight_against_the_criterion():
    rows, section = campaign_section(_summary(), label="lvc", prefix="flight: ")
    (row,) = rows
    assert row.name == "flight: worst rigid phase margin" and row.value == -3.5 and row.bound == 30.0
    assert not row.passed and "t = 60 s, case 17" in row.where
    assert row.detail == "99.5 % of the cases pass at 60 s, the fewest over the flight"
    far = _summary(fraction=(0.97, 0.995, 1.0))                 # the fewest pass where the worst value is not
    assert campaign_section(far)[0][0].detail.startswith("97.0 % of the cases pass at 10 s")
    labels = [b.label for b in section.blocks if isinstance(b, (Table, Figure))]
    assert section.label == "lvc" and "lvc-worst" in labels and "lvc-margin-rigid-phase-margin" in labels
    worst = next(b for b in section.blocks if isinstance(b, Table) and b.label == "lvc-worst")
    assert worst.rows[0][4] == 17 and "Kp 1.12" in worst.rows[0][6]


@pytest.mark.parametrize("fraction,unstable,ok,words", [
    ((1.0, 0.995, 1.0), (0.0, 0.0, 0.0), True, ""),
    ((1.0, 0.985, 1.0), (0.0, 0.0, 0.0), False, "98.5 % of the cases meet it at 60 s"),
    ((1.0, 1.0, 1.0), (0.0, 0.005, 0.0), False, "0.5 % of the cases are unstable at 60 s"),
])
def test_the_acceptance_rule_is_judged_from_the_data(fraction, unstable, ok, words):
    passed, misses = acceptance(_summary(fraction, unstable))
    assert passed is ok and (not words or words in misses[0])
    _, section = campaign_section(_summary(fraction, unstable))
    verdict = [b for b in section.blocks if isinstance(b, Paragraph)][1]
    assert ("campaign meets its acceptance rule" in verdict.text) is ok


def test_a_looser_rule_accepts_what_the_default_refuses():
    assert not acceptance(_summary((1.0, 0.97, 1.0)))[0]
    assert acceptance(_summary((1.0, 0.97, 1.0)), AcceptanceRule(fraction_meeting=0.95))[0]


@pytest.mark.parametrize("kw", [{"fraction_meeting": 1.5}, {"unstable_fraction": -0.1}, {"fraction_meeting": True}])
def test_a_bad_rule_is_refused(kw):
    with pytest.raises(ValidationError, match="acceptance rule"):
        AcceptanceRule(**kw)
