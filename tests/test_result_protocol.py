"""One result protocol on every result type (issue 14 item 2): ``passed`` (a property),
``table()``, ``to_dict()`` and ``save(folder)``, and none of the old spellings
(``table_text``, ``summary``, ``to_json``, ``write_files``, ``write_csv``, ``save_json``,
``save_csv``, ``feasible`` as the verdict)."""

import importlib
import inspect

import pytest

RESULT_TYPES = (
    "workbench.core.requirements:RequirementReport",
    "workbench.launch_vehicle.result:MarginResult",
    "workbench.launch_vehicle.dispersions:DispersionResult",
    "workbench.bending_filter.design:FilterDesignResult",
    "workbench.sct.loop_at_a_time:GainStabilizationResult",
    "workbench.envelopes.design:EnvelopeResult",
    "workbench.notch.result:NotchDesign",
    "workbench.notch.study:SectionStudy",
    "workbench.notch.verify:MarginCheck",
    "workbench.notch.verify:DetuningCheck",
    "workbench.studies.common:StudyOutcome",
    "workbench.core.disk_result:DiskMarginResult",
    "workbench.launch_vehicle.campaign:CampaignResult",
    "workbench.launch_vehicle.flight_requirements:VehicleVerification",
    "workbench.launch_vehicle.flight_schedule:FilterSchedule",
)
OLD_NAMES = ("table_text", "summary", "to_json", "write_files", "write_csv", "save_json", "save_csv", "feasible")


def _load(spec: str):
    module, name = spec.split(":")
    return getattr(importlib.import_module(module), name)


@pytest.mark.parametrize("spec", RESULT_TYPES)
def test_every_result_type_has_the_four_members(spec):
    cls = _load(spec)
    assert isinstance(inspect.getattr_static(cls, "passed", None), property), f"{spec}: passed is not a property"
    for name in ("table", "to_dict", "save"):
        member = inspect.getattr_static(cls, name, None)
        assert inspect.isfunction(member), f"{spec}: no method {name}()"
    assert len(inspect.signature(cls.save).parameters) >= 2, f"{spec}: save takes the folder"


def test_every_protocol_member_is_documented():
    missing = [f"{spec}.{name}" for spec in RESULT_TYPES for name in ("passed", "table", "to_dict", "save")
               if not (getattr(_load(spec), name).__doc__ or "").strip()]
    assert not missing, f"undocumented: {missing}"


@pytest.mark.parametrize("spec", RESULT_TYPES)
def test_no_old_spelling_is_left(spec):
    cls = _load(spec)
    fields = set(getattr(cls, "__dataclass_fields__", {}))
    left = [n for n in OLD_NAMES if n in fields or inspect.getattr_static(cls, n, None) is not None]
    assert not left, f"{spec} still has {left}"


def test_every_public_result_class_is_listed():
    """A class with ``passed`` and ``table`` in the capability packages is a result type: it is in the list."""
    import pkgutil

    import workbench

    listed = {s for s in RESULT_TYPES}
    found = set()
    skip = ("workbench.cli", "workbench.figures", "workbench.report")
    for info in pkgutil.walk_packages(workbench.__path__, "workbench."):
        if info.name.startswith(skip) or info.name.rsplit(".", 1)[-1].startswith("_"):
            continue
        module = importlib.import_module(info.name)
        for name, obj in vars(module).items():
            if inspect.isclass(obj) and obj.__module__ == info.name and not name.startswith("_") \
                    and inspect.getattr_static(obj, "passed", None) is not None and hasattr(obj, "table"):
                found.add(f"{info.name}:{name}")
    assert found <= listed, f"result types not in RESULT_TYPES: {sorted(found - listed)}"


def test_a_study_outcome_prints_dicts_and_saves_its_report(tmp_path):
    import json

    from workbench.report import Report, SummaryRow
    from workbench.studies.common import StudyOutcome

    report = Report("t", "tiny", summary=(SummaryRow("gain margin", 7.5, "dB", 6.0, 1.5, ">="),
                                          SummaryRow("phase margin", 20.0, "deg", 30.0, -10.0, ">=")))
    outcome = StudyOutcome(report, {})
    assert outcome.passed is False
    text = outcome.table()
    assert "gain margin" in text and "FAIL" in text and text.splitlines()[-1] == "FAIL: 1 of 2 checks not met"
    d = json.loads(json.dumps(outcome.to_dict()))
    assert d["passed"] is False and [r["passed"] for r in d["summary"]] == [True, False]
    files = outcome.save(tmp_path / "r")
    assert {p.name for p in files} >= {"report.html", "report.pdf", "summary.csv", "SHA256SUMS"}
    assert all(p.is_file() for p in files)


def test_a_requirement_report_saves_csv_and_json(tmp_path):
    import json

    from workbench.core.requirements import check_filter, read_requirements
    from workbench.io.filter_json import read_filter
    from workbench.io.resources import model_path

    req = read_requirements(model_path("filters/seed000_table1.toml"))
    flt = model_path("filters/large_booster_attitude_filter.json")     # shipped: the test never skips
    report = check_filter(read_filter(flt), req)
    files = report.save(tmp_path)
    assert [p.name for p in files] == ["requirements.csv", "requirements.json"]
    d = json.loads((tmp_path / "requirements.json").read_text())
    assert d["passed"] == report.passed and len(d["rows"]) == len(report.rows)
