"""The ``campaign`` study kind: read and checked like every study; run into a report (slow: Dask)."""

from pathlib import Path

import pytest

from workbench.core.errors import InputFileError
from workbench.studies.common import parse_study, read_study

ROOT = Path(__file__).resolve().parents[2]
STUDY = ROOT / "models" / "studies" / "campaign_seed000.toml"


def test_the_shipped_study_reads():
    s = read_study(STUDY)
    assert s.kind == "campaign" and s.settings.cases == 100 and s.settings.vehicle.name.endswith("trajectory.toml")


@pytest.mark.parametrize("campaign,words", [({"times": "0:200:10", "cases": 5}, "leaves the table"),
                                            ({"times": "8:120:8"}, "missing key"),
                                            ({"times": "8:120:8", "cases": 5, "colour": 1}, "unknown key")])
def test_a_bad_campaign_table_is_one_line(campaign, words):
    doc = {"study": {"kind": "campaign", "name": "c"},
           "vehicle": {"file": "../vehicles/large_booster_seed000_trajectory.toml"}, "campaign": campaign}
    with pytest.raises(InputFileError, match=words):
        parse_study(doc, STUDY)


@pytest.mark.slow
def test_a_small_campaign_study_gives_its_report(tmp_path):
    from workbench.studies.run import run_study

    doc = {"study": {"kind": "campaign", "name": "c", "seed": 1},
           "vehicle": {"file": "../vehicles/large_booster_seed000_trajectory.toml"},
           "campaign": {"times": "8:120:112", "cases": 5, "workers": 1, "data": str(tmp_path / "data")}}
    out = run_study(parse_study(doc, STUDY))
    names = [r.name for r in out.report.summary]
    assert "worst rigid phase margin" in names and (tmp_path / "data" / "margins.parquet").is_file()
    assert out.results["campaign"].document["cases"] == 5
