"""Study files (``workbench.studies.common``) and ``workbench run``.

Fast tests: the reader (both shipped studies, unknown keys, bad values and missing
files named with the study file and the key, path resolution), the Eq. 9
requirement derivation (closed form), the summary rows against the margin and
dispersion results they come from (cross-formulation with
``DispersionResult.worst``), and the CLI's behaviour on bad input and on a failing
run (the previous report is left untouched).

Slow tests (``-m slow``, run in CI): each shipped study end to end through the
CLI into a report, the HTML rendered in headless Chromium (every figure drawn),
the PDF text extracted with pdftotext and its summary rows compared with the
computed ones; and physical checks of the results (the Eq. 9 filter puts the
bending peak where Eq. 9 says; the envelopes' order of lags; the notch filters
meet their envelopes).
"""

from __future__ import annotations

import argparse
import dataclasses
import html
import json
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from workbench.core.errors import InputFileError, ValidationError, WorkbenchError
from workbench.core.requirements import read_requirements
from workbench.io.resources import model_path
from workbench.studies.common import AircraftSettings, LaunchVehicleSettings, parse_study, read_study

LV = model_path("studies/launch_vehicle_seed000.toml")
AC = model_path("studies/aircraft_seed001.toml")
TABLE1 = model_path("filters/seed000_table1.toml")

_LV_DOC = """
[study]
kind = "launch_vehicle"
name = "tiny"
[vehicle]
file = "vehicles/large_booster_seed000.toml"
[requirements]
table1 = "filters/seed000_table1.toml"
[requirements.eq9]
flight_times = ["max_q"]
"""


def _write(tmp_path, text, name="study.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


# ------------------------------------------------------------------ reader
def test_the_shipped_studies_read():
    lv = read_study(LV)
    assert lv.kind == "launch_vehicle" and lv.name == "launch_vehicle_seed000" and lv.seed == 20261214
    s = lv.settings
    assert isinstance(s, LaunchVehicleSettings)
    assert s.flight_times == ("liftoff", "max_q", "booster_burnout") and s.eq9_mode == "bending_1"
    assert s.vehicle.is_file() and s.table1 == TABLE1.resolve() and s.dispersion_cases == 1000
    assert s.margins_filter == "flight" and s.flight is not None and s.flight.times >= 20      # issue 19
    ac = read_study(AC)
    assert ac.kind == "aircraft" and isinstance(ac.settings, AircraftSettings)
    assert ac.settings.data.name == "generic_fighter_sct.h5" and ac.settings.design_on == "minimax"


def test_defaults_and_shipped_path_lookup(tmp_path):
    st = read_study(_write(tmp_path, _LV_DOC))
    s = st.settings
    assert st.name == "tiny" and st.title == "tiny" and st.seed == 0
    assert set(s.flight_times) == {"max_q", "liftoff", "booster_burnout"}   # every flight time of the file
    assert s.vehicle == model_path("vehicles/large_booster_seed000.toml").resolve()  # found in models/
    assert s.eq9_phi_b_deg == -270.0 and s.eq9_tolerance_deg == 5.0 and s.margins_filter == "eq9"
    assert s.dispersion_flight_times == () and s.order is None


def test_a_path_relative_to_the_study_wins_over_the_shipped_one(tmp_path):
    (tmp_path / "filters").mkdir()
    local = tmp_path / "filters" / "seed000_table1.toml"
    shutil.copy(TABLE1, local)
    st = read_study(_write(tmp_path, _LV_DOC))
    assert st.settings.table1 == local.resolve()


@pytest.mark.parametrize("edit, place", [
    ("[study]\nkind = \"launch_vehicle\"\nname = \"tiny\"\ncolour = 1", "study.colour"),
    ("[requirements.eq9]\nflight_times = [\"max_q\"]\nwobble = 2", "requirements.eq9.wobble"),
    ("[design]\norder = 8\nstart = 3", "design.start"),
    ("[dispersion]\ncase = 3", "dispersion.case"),
    ("[extra]\nx = 1", "extra"),
])
def test_unknown_keys_name_the_file_and_the_key(tmp_path, edit, place):
    text = _LV_DOC
    table = edit.split("\n", 1)[0]
    if table in text:
        text = text.replace(table + "\n" + ("kind = \"launch_vehicle\"\nname = \"tiny\"\n" if table == "[study]" else
                                            "flight_times = [\"max_q\"]\n" if "eq9" in table else ""), "")
    p = _write(tmp_path, text + "\n" + edit + "\n")
    with pytest.raises(InputFileError) as e:
        read_study(p)
    assert str(e.value).startswith(f"{p}: {place}: unknown key")


@pytest.mark.parametrize("extra, place, words", [
    ("[dispersion]\nflight_times = [\"max_Q\"]", "dispersion.flight_times", "no flight time 'max_Q'"),
    ("[dispersion]\ncases = 0", "dispersion.cases", "must be >= 1"),
    ("[dispersion]\nbending_damping_scale = [1.0, 0.5]", "dispersion.bending_damping_scale", "low <= high"),
    ("[design]\norder = 7", "design.order", "must be even"),
    ("[design]\nmargins_filter = \"best\"", "design.margins_filter", "must be one of"),
    ("[criteria]\nrigid_phase_margin = 30", "criteria.rigid_phase_margin", "unknown key"),
    ("[disk]\ngain_margin_db = -6", "disk.gain_margin_db", "must be >= 0"),
    ("[disk]\nskew = \"S\"", "disk.skew", "must be a finite number"),
    ("[disk]\nphase = 35", "disk.phase", "unknown key"),
])
def test_bad_values_name_the_file_and_the_key(tmp_path, extra, place, words):
    p = _write(tmp_path, _LV_DOC + "\n" + extra + "\n")
    with pytest.raises(InputFileError) as e:
        read_study(p)
    msg = str(e.value)
    assert msg.startswith(f"{p}: {place}: ") and words in msg, msg


def test_disk_keys_are_read_with_their_defaults(tmp_path):
    from workbench.studies.common import DiskSettings

    assert read_study(_write(tmp_path, _LV_DOC)).settings.disk == DiskSettings(0.0, 6.0, 35.0)
    p = _write(tmp_path, _LV_DOC + "\n[disk]\nskew = 1\ngain_margin_db = 4.5\nphase_margin_deg = 30\n")
    assert read_study(p).settings.disk == DiskSettings(1.0, 4.5, 30.0)


def test_missing_files_and_kinds(tmp_path):
    p = _write(tmp_path, _LV_DOC.replace("vehicles/large_booster_seed000.toml", "vehicles/nope.toml"))
    with pytest.raises(InputFileError, match=r"vehicle\.file: file 'vehicles/nope\.toml' not found \(looked in"):
        read_study(p)
    p = _write(tmp_path, "[study]\nkind = \"rocket\"\n")
    with pytest.raises(InputFileError, match=r"study\.kind: must be one of 'launch_vehicle', 'aircraft'"):
        read_study(p)
    p = _write(tmp_path, "[study\nkind = 1")
    with pytest.raises(InputFileError, match="invalid TOML"):
        read_study(p)
    with pytest.raises(InputFileError, match=r"absent\.toml: no such file"):
        read_study(tmp_path / "absent.toml")


def test_aircraft_keys_are_checked(tmp_path):
    base = "[study]\nkind = \"aircraft\"\n[data]\nfile = \"generic_fighter_sct.h5\"\n"
    ok = parse_study({"study": {"kind": "aircraft"}, "data": {"file": "generic_fighter_sct.h5"}}, tmp_path / "a.toml")
    assert ok.settings.sections == "auto" and ok.settings.study_paths == ("q", "nz", "p", "r", "ny")
    assert ok.settings.lag_budget == (15.0, 0.5)
    off = parse_study({"study": {"kind": "aircraft"}, "data": {"file": "generic_fighter_sct.h5"},
                       "notch": {"lag_budget": "off"}}, tmp_path / "a.toml")
    assert off.settings.lag_budget is None
    cases = [
        ("[notch]\nlag_budget = [15]", "notch.lag_budget", "must have 2 numbers"),
        ("[notch]\nlag_budget = [15, -1]", "notch.lag_budget", ">= 0"),
        ("[notch]\nlag_budget = \"none\"", "notch.lag_budget", "or \"off\""),
        ("[envelopes]\nweights = [1, 1]", "envelopes.weights", "must have 5 numbers"),
        ("[envelopes]\ndesign_on = \"best\"", "envelopes.design_on", "must be one of"),
        ("[notch]\nsections = { q = 2, nz = 2 }", "notch.sections", "no number of sections for p, r, ny"),
        ("[notch]\nsections = { q = 0, nz = 2, p = 2, r = 2, ny = 2 }", "notch.sections.q", "integer from 1 to 256"),
        ("[notch]\nstudy_paths = [\"q\"]", "notch.sections", "does not include nz, p, r, ny"),
        ("[notch]\nstudy_paths = [\"pitch\"]", "notch.study_paths", "no sensor path 'pitch'"),
        ("[data]\nconfigurations = [\"dirty\"]", "data.configurations", "no configuration 'dirty'"),
    ]
    for extra, place, words in cases:
        text = base + extra + "\n" if not extra.startswith("[data]") else \
            base.replace("[data]\n", "[data]\n" + extra.split("\n", 1)[1] + "\n")
        p = _write(tmp_path, text)
        with pytest.raises(InputFileError) as e:
            read_study(p)
        assert str(e.value).startswith(f"{p}: {place}: ") and words in str(e.value), str(e.value)


def test_with_seed_replaces_the_seed_only():
    st = read_study(LV)
    assert st.with_seed(None) is st
    other = st.with_seed(7)
    assert other.seed == 7 and other.settings is st.settings and other.name == st.name
    with pytest.raises(ValidationError):
        st.with_seed(-1)


# ------------------------------------------------------------ computations
def test_derived_requirements_replace_the_bending_rows_by_the_eq9_rows():
    from workbench.studies.launch_vehicle import Eq9Target, derived_requirements

    base = read_requirements(TABLE1)
    targets = [Eq9Target("max_q", "bending_1", 0.97, 3.0, -360.0, complex(-0.9, -0.3), -161.57),
               Eq9Target("liftoff", "bending_1", 0.81, 3.0, -360.0, complex(-0.9, -0.2), -167.5)]
    req = derived_requirements(base, targets, 4.0, replace_rows=(1, 2), drop_rows=(3,))
    assert [p.frequency_hz for p in req.phase] == [0.20, 0.81, 0.97]          # sorted, Table 1 rows 1-3 gone
    assert req.phase[0].min_deg == -15.0 and req.phase[0].max_deg is None
    assert (req.phase[1].min_deg, req.phase[1].max_deg) == pytest.approx((-171.5, -163.5))
    assert (req.phase[2].min_deg, req.phase[2].max_deg) == pytest.approx((-165.57, -157.57))
    assert req.gain == base.gain and req.sample_time_s == base.sample_time_s and req.order == base.order
    assert [p.index for p in req.phase] == [0, 1, 2]


def test_eq9_target_puts_the_open_loop_at_r_exp_j_phi_b():
    """Independent of required_rate_filter's algebra: the loop recomputed with H_rat from
    the Eq. 7 sum equals r e^(j phi_b), and r is the unfiltered loop's magnitude."""
    from workbench.launch_vehicle.autopilot import PDAutopilot
    from workbench.launch_vehicle.margins import Criteria
    from workbench.launch_vehicle.vehicle import read_vehicle
    from workbench.studies.launch_vehicle import eq9_target

    ft = read_vehicle(model_path("vehicles/large_booster_seed000.toml")).time("max_q")
    ap = dataclasses.replace(PDAutopilot.from_flight_time(ft), rate_filter=None)
    for phi in (-270.0, -360.0):
        t = eq9_target(ft, ap, "bending_1", phi, Criteria())
        from workbench.launch_vehicle.loop import open_loop

        loop = open_loop(ft, ap)
        f = np.array([t.frequency_hz])
        L1 = loop.evaluate(0, f)[0]                        # H_rat = 1
        g = loop.plant_response(np.array([0]), f)[0]
        h_att = ap.attitude_filter.response(f)[0] if ap.attitude_filter else 1.0
        L = ap.Kp * h_att * g[0] + ap.Kd_s * t.response * g[1]  # Eq. 7 with H_rat of Eq. 9
        assert abs(L1) == pytest.approx(t.r, rel=1e-9)
        assert L == pytest.approx(t.r * np.exp(1j * np.radians(phi)), rel=1e-9)
        assert -360.0 < t.phase_deg <= 0.0
        assert np.exp(1j * np.radians(t.phase_deg)) == pytest.approx(t.response / abs(t.response), abs=1e-12)
        assert 0.9 < t.frequency_hz < 1.0  # first bending near 0.9 Hz (seed 000); coupled frequency at max-q


def _margins(ft, ap):
    from workbench.launch_vehicle.dispersions import vehicle_margins

    return vehicle_margins(ft, ap)[0]


def test_margin_rows_carry_every_margin_and_its_verdict():
    from workbench.launch_vehicle.autopilot import PDAutopilot
    from workbench.launch_vehicle.vehicle import read_vehicle
    from workbench.studies.launch_vehicle import margin_rows

    ft = read_vehicle(model_path("vehicles/large_booster_seed000.toml")).time("booster_burnout")
    res = _margins(ft, PDAutopilot.from_flight_time(ft))
    rows = margin_rows(res, "t: ")
    assert len(rows) == len(res.margins) + len(res.modes) + 1
    assert all(r.name.startswith("t: ") for r in rows)
    assert all(r.passed for r in rows) == res.passed
    for r, m in zip(rows[len(res.margins):-1], res.modes, strict=True):
        assert r.passed == m["passed"] and r.unit == m["unit"] and r.bound == m["required"]
        if m["margin"] is not None:
            assert r.slack == pytest.approx(m["margin"] - m["required"])
    z = rows[-1]
    assert z.value == res.stability["closed_loop_unstable_poles"] and z.passed == res.closed_loop_stable


def test_dispersion_rows_agree_with_the_dispersion_worst_case():
    """Cross-formulation: the summary's worst cases equal DispersionResult.worst() (lead's code)."""
    from workbench.launch_vehicle.autopilot import PDAutopilot
    from workbench.launch_vehicle.dispersions import DispersionSpec, run_dispersion
    from workbench.launch_vehicle.margins import Criteria
    from workbench.launch_vehicle.vehicle import read_vehicle
    from workbench.studies.launch_vehicle import _dispersion, dispersion_rows

    ft = read_vehicle(model_path("vehicles/large_booster_seed000.toml")).time("max_q")
    ap = PDAutopilot.from_flight_time(ft)
    crit = Criteria.from_mapping(ft.criteria)
    mine, f, L = _dispersion(ft, DispersionSpec(), 12, 3, ap, crit)
    theirs = run_dispersion(ft, DispersionSpec(), 12, 3, autopilot=ap, criteria=crit)
    w = theirs.worst()
    rows = {r.name.split(": ", 1)[1]: r for r in dispersion_rows(mine, "x: ")}
    for key, label in (("aero_gain_margin_db", "worst aero gain margin"), ("rigid_phase_margin_deg",
                                                                          "worst rigid phase margin")):
        assert rows[label].value == pytest.approx(w[key]["value"]) and rows[label].where.startswith(
            f"case {w[key]['case']} ")
    for name in theirs.margins.modes.names:
        assert rows[f"worst {name} margin"].slack == pytest.approx(w[f"{name}_margin_minus_required"]["value"])
    assert rows["closed-loop unstable cases"].value == w["closed_loop"]["unstable_cases"]
    assert L.shape[0] == 12 and f.shape == L.shape


# ------------------------------------------------------------------ CLI
def _args(study, out, quiet=True, seed=None):
    return argparse.Namespace(study=Path(study), output=Path(out), quiet=quiet, seed=seed, force=False)


def test_run_rejects_a_bad_study_with_one_line(tmp_path, capsys):
    from workbench.cli import run as run_cli

    p = _write(tmp_path, _LV_DOC + "\n[design]\norder = 7\n")
    with pytest.raises(InputFileError) as e:
        run_cli.run(_args(p, tmp_path / "out"))
    assert e.value.exit_code == 2 and "\n" not in str(e.value) and "design.order" in str(e.value)
    assert not (tmp_path / "out").exists()


def test_a_failed_run_leaves_the_previous_report_and_says_so(tmp_path, capsys, monkeypatch):
    from workbench.cli import run as run_cli
    from workbench.io.atomic import MANIFEST, atomic_directory
    from workbench.studies import run as study_mod

    out = tmp_path / "out"
    with atomic_directory(out) as tmp:          # a previous report, written by the workbench
        (tmp / "report.html").write_text("previous")

    def boom(study, progress=None):
        raise ValidationError("solver exploded")
    monkeypatch.setattr(study_mod, "run_study", boom)
    with pytest.raises(WorkbenchError, match="solver exploded"):
        run_cli.run(_args(_write(tmp_path, _LV_DOC), out))
    assert (out / "report.html").read_text() == "previous"
    assert sorted(p.name for p in out.iterdir()) == sorted([MANIFEST, "report.html"])
    err = capsys.readouterr().err
    assert f"study tiny failed; {out} left as it was" in err


# ------------------------------------------------------------- end to end
def _report_helpers():
    from tests.report import test_report as tr  # the report tests' Chromium and poppler helpers

    return tr


def _run_study_cli(path, out, seed=None):
    """Run through the CLI module and return (exit code, outcome) -- the outcome recomputed
    is not needed: the CLI's report is checked against the rows it wrote (summary.csv, exact)."""
    from workbench.cli import run as run_cli
    from workbench.studies import run as study_mod

    captured = {}
    real = study_mod.run_study

    def spy(study, progress=None):
        captured["outcome"] = real(study, progress)
        return captured["outcome"]
    study_mod.run_study = spy
    try:
        rc = run_cli.run(_args(path, out, seed=seed))
    finally:
        study_mod.run_study = real
    return rc, captured["outcome"]


def _check_rendered_report(outcome, out: Path, tmp_path: Path):
    tr = _report_helpers()
    report = outcome.report
    files = {p.name for p in out.iterdir()}
    assert {"report.html", "report.pdf", "summary.csv", "SHA256SUMS", "figures"} <= files
    # summary.csv holds the exact computed rows
    lines = (out / "summary.csv").read_text().splitlines()[1:]
    assert len(lines) == len(report.summary)
    # HTML: the summary table shows the computed rows
    text = (out / "report.html").read_text()
    # numbers as numbers (issue 13 item 4): every summary cell's value reads back, no numpy repr anywhere
    from tests.cli.test_cli_outputs import _csv_cells_are_numbers, _no_numpy_reprs
    _csv_cells_are_numbers(out / "summary.csv")
    _no_numpy_reprs(out)
    cells = tr._table_cells(text, "summary-table")
    assert len(cells) == len(report.summary)
    for c, r in zip(cells, report.summary, strict=True):
        want = r.cells()
        assert c[1:5] == list(want[1:5]) and c[5].endswith(r.verdict), (c, want)
    # Chromium: every figure is drawn, at its own aspect ratio, with its caption; nothing fetched
    if tr.CHROMIUM is not None:
        probe = tmp_path / "probe.html"
        probe.write_text(text.replace("</body>", tr._PROBE + "</body>"))
        res = tr._chromium("--virtual-time-budget=8000", "--window-size=1280,900", "--dump-dom", probe.as_uri(),
                           timeout=240)
        m = re.search(r'<pre id="probe">(.*?)</pre>', res.stdout, re.S)
        assert m, f"Chromium rendered no probe (rc {res.returncode}): {res.stderr[-2000:]}"
        got = json.loads(html.unescape(m.group(1)))
        expected = report.figures()
        assert [f["id"] for f in got["figures"]] == [e.anchor for e in expected]
        for f, e in zip(got["figures"], expected, strict=True):
            w_in, h_in = e.item.size_in
            assert f["width"] > 300 and f["height"] > 100, f
            assert f["width"] / f["height"] == pytest.approx(w_in / h_in, rel=0.03)
            assert f["marks"] > 20 and f["caption"].startswith(f"Figure {e.number}.")
        assert got["resources"] == [] and all(ok for _, ok in got["toc"])
    else:
        pytest.skip("chromium is not installed (apt-get install -y chromium; .ci/run installs it)")
    # PDF: its text holds every summary row's numbers in order, the verdict and the counts
    if None in (tr.PDFTOTEXT, tr.PDFTOPPM):
        pytest.skip("poppler-utils is not installed")
    pages = tr._pdf_pages(out / "report.pdf")
    from tests.cli.test_cli_outputs import REPR
    assert REPR.search("\n".join(pages)) is None, REPR.search("\n".join(pages))   # no numpy repr in the PDF text
    assert report.verdict_text() in pages[0] and report.study_name in pages[0]
    assert str(report.seed) in pages[0]
    title_page = re.sub(r"\s+", "", pages[0])       # a long hash may wrap in its table cell
    for inp in report.inputs:
        assert inp.sha256 in title_page and re.sub(r"\s+", "", inp.path) in title_page
    # the summary: from its page up to the page where section 1 begins (the contents page excluded)
    first = next(i for i, p in enumerate(pages) if "checks," in p and re.search(r"^\s*Summary\s*$", p, re.M))
    heading = re.compile(rf"^\s*1\s+{re.escape(report.sections[0].title)}\s*$", re.M)
    last = next(i for i in range(first, len(pages)) if heading.search(pages[i]))
    text = " ".join(pages[first:last + 1])
    n, n_fail = len(report.summary), len(report.failed)
    assert f"{n} checks, {n - n_fail} pass, {n_fail} fail" in re.sub(r"\s+", " ", text)
    # row by row, in order: value, unit, bound and slack cells then the verdict (compared without
    # whitespace: names wrap inside their cell and pdftotext may drop the space after a relation sign)
    flat = re.sub(r"\s+", "", text)
    pos = 0
    for r in report.summary:
        c = r.cells()
        needle = re.sub(r"\s+", "", "".join(c[1:5]))
        i = flat.find(needle, pos)
        assert i >= 0, f"summary row {r.name!r} ({' '.join(c[1:5])}) not found in the PDF after {flat[pos:pos + 80]!r}"
        pos = i + len(needle)
        assert flat[pos:pos + 6].lstrip("\u2713\u2717").startswith(r.verdict), (r.name, flat[pos:pos + 10])
    # issue 17: every FAIL row marked in each table showing it and named in the findings; the PDF's text
    # at least 7 pt as printed (figures included); headers never broken inside a word; no overflow at 1400 px
    from tests.report import rendering

    assert rendering.check_marks(report, out) > 0
    sizes = rendering.pdf_font_sizes(out / "report.pdf")
    small = [s for s in sizes if s[0] < 6.95]
    assert sizes and not small, f"{len(small)} text runs below 7 pt, e.g. {small[:5]}"
    assert rendering.header_breaks(report) == []
    if tr.CHROMIUM is not None:
        assert rendering.html_overflow(tr._chromium, out / "report.html", tmp_path) == []
    # pages render
    import subprocess

    subprocess.run([tr.PDFTOPPM, "-r", "20", "-png", "-f", "1", "-l", "3", str(out / "report.pdf"),
                    str(tmp_path / "p")], check=True)
    assert len(list(tmp_path.glob("p-*.png"))) == 3


@pytest.mark.slow
def test_launch_vehicle_study_end_to_end(tmp_path, launch_vehicle_study_run):
    rc, outcome, out = launch_vehicle_study_run      # one run per session (tests/conftest.py)
    report = outcome.report
    assert rc == (0 if report.passed else 1)
    res = outcome.results
    # the designs meet their requirement rows (both sets are feasible at order 8)
    for key in ("eq9", "table1"):
        assert res["designs"][key].passed, res["designs"][key].table()
    # physics: the Eq. 9 filter places the bending-1 peak near phi_b (mod 360) at max-q, so the mode
    # is phase-stabilized with a large margin there, and the Eq. 9 row's target is what the loop gives
    tgt = res["targets"][0]
    mq = res["filtered"]["max_q"]["Eq. 9 filter"]
    b1 = next(m for m in mq.modes if m["name"] == "bending_1")
    d = (b1["peak_phase_deg"] - tgt.phi_b_deg + 180.0) % 360.0 - 180.0
    # the derived row fixes the filter's phase at the mode (target +- 5 deg, binding at an edge in
    # the optimal designs) but not its gain there, which also moves the loop's peak phase: over
    # design seeds 0-5 the near-optimal designs put d at 19-32 deg (both designer versions)
    assert abs(d) < 35.0 and b1["stabilization"] == "phase", (b1, tgt)
    assert b1["margin"] >= 30.0, b1      # seed 000 section 3: phase-stabilized bending, 30 deg
    # dispersion is seeded: the same study gives the same rows
    assert report.seed == read_study(LV).seed
    disp = res["dispersions"]["max_q"]
    assert disp.cases.n == read_study(LV).settings.dispersion_cases
    # issue 17: the margin tables judge every loop (filtered or not) by the summary's own rows: an unstable
    # loop reads UNSTABLE and is marked, every failing value carries the mark and nothing else does
    tabs = {e.item.label: e.item for e in report.tables()}
    rigid = tabs["margins-by-flight-time"]
    for (t, filt, *_), shown in zip(rigid.rows, rigid.cells(), strict=True):
        loop = res["filtered"][t][filt] if filt != "none" else res["unfiltered"][t]
        assert shown[2] == ("stable" if loop.closed_loop_stable else "UNSTABLE \u2717"), (t, filt, shown)
    for tab in (rigid, tabs["margins-by-flight-time-modes"]):
        for i, j, chk in tab.checks():
            assert ("\u2717" in tab.cells()[i][j]) == (not chk.passed) and ((i, j) in tab.failing_cells()) == \
                (not chk.passed)
    assert "phase[1], phase[2] replaced by the Eq. 9 rows and phase[3] dropped" in tabs["derived-requirements"].caption
    # issue 19: the flown whole-flight filter passes every nominal margin at every analysed time (>= 20),
    # with a stable closed loop there, and every nominal margin at the named times
    fl = res["flight"]
    assert fl.passed and len(fl.verification.times) >= 20, fl.verification.table()
    assert all(t.closed_loop_stable for t in fl.verification.times)
    for t in read_study(LV).settings.flight_times:
        assert res["filtered"][t][res["flight_name"]].passed, t
    _check_schedule(res, report)
    _check_rendered_report(outcome, out, tmp_path)


def _check_schedule(res, report):
    """Issue 19's scheduled set in the shipped study (switch at 36 s): every filter passes at its
    segment's times and switch times; each time flies its segment's filter (margins recomputed here);
    the judge's fractions are those of the study's own dispersion; the rule's verdict follows."""
    from workbench.launch_vehicle.autopilot import PDAutopilot
    from workbench.launch_vehicle.dispersions import acceptance, vehicle_margins
    from workbench.launch_vehicle.flight_schedule import shortfalls
    from workbench.launch_vehicle.vehicle import read_vehicle

    sch = res["schedule"]
    s = read_study(LV).settings
    assert sch is not None and sch.switch_times_s == s.flight.switch_times_s
    assert res["flight_name"] == ("scheduled filter set" if sch.adopted else "whole-flight filter")
    for k, seg in enumerate(sch.segments):
        at = {v.flight_time_s for v in seg.verification.times if v.time_label.startswith("switch ")}
        assert at == {x for x in (seg.start_s, seg.stop_s) if np.isfinite(x)}, (k, at)
        assert seg.verification.passed and all(v.closed_loop_stable for v in seg.verification.times), k
        if seg.source == "segment design":
            assert seg.short_own is not None and len(seg.short_own) <= len(seg.short_whole)
    vehicle = read_vehicle(s.vehicle)
    for t in s.flight_times:
        ft = vehicle.times[t]
        ap = dataclasses.replace(PDAutopilot.from_flight_time(ft), rate_filter=sch.filter_at(ft.flight_time_s))
        mine = vehicle_margins(ft, ap)[0]
        shown = res["filtered"][t][res["flight_name"]]
        for key in ("aero_gain_margin", "rigid_gain_margin", "rigid_phase_margin"):
            assert mine.margins[key]["value"] == pytest.approx(shown.margins[key]["value"], rel=1e-9), (t, key)
    for seg in sch.segments:
        labels = [t for t in res["dispersions"] if seg.start_s <= vehicle.times[t].flight_time_s < seg.stop_s]
        if seg.source != "segment design" or not labels:
            continue
        acc = {t: {a["criterion"]: a["fraction"] for a in acceptance(res["dispersions"][t], 0.99)} for t in labels}
        assert shortfalls(acc, s.flight.acceptance_fraction).keys() == seg.short_own.keys()
        for key, v in shortfalls(acc, s.flight.acceptance_fraction).items():
            assert v == pytest.approx(seg.short_own[key], abs=1e-9), key
    # what docs/launch_vehicle_flight.md says of the shipped run: the liftoff segment flies its own design,
    # bending_2 at liftoff is worse with it, the segment from 36 s keeps the whole-flight filter because
    # its own design does not pass
    first, rest = sch.segments
    assert sch.adopted and first.source == "segment design" and rest.source == "whole-flight filter"
    key = ("liftoff", "bending_2")
    assert first.short_own[key] > first.short_whole[key] and "worse with it: bending_2 at liftoff" in first.reason
    assert ("liftoff", "bending_1") in first.short_whole and ("liftoff", "bending_1") not in first.short_own
    assert rest.design is not None and not rest.design.passed and rest.reason.endswith("nominal margins fail")
    rows = {r.name: r for r in report.summary}
    for k, seg in enumerate(sch.segments):
        row = rows[f"filter schedule, segment {k} ({seg.span}): flight times passing"]
        assert row.passed and row.value == len(seg.verification.times)


@pytest.mark.slow
def test_aircraft_study_end_to_end(tmp_path):
    out = tmp_path / "ac"
    rc, outcome = _run_study_cli(AC, out)
    report = outcome.report
    assert rc == (0 if report.passed else 1)
    res = outcome.results
    env = res["envelopes"]
    # minimax has the least largest lag of the three allocations (its defining property)
    worst = {k: float(np.max(v.phase_lag_deg)) for k, v in env.items()}
    assert worst["minimax"] <= min(worst.values()) + 0.01
    # every designed path lags at least its envelope's Bode limit (a minimum-phase filter below the
    # envelope cannot beat it) and meets the envelope
    for p in res["design"].paths.values():
        assert p.phase_lag_deg >= p.bode_limit_deg - 0.01 and p.feasible
    # the margins with the filters: exact rows pass wherever the bound rows pass (the bound is conservative)
    chk = res["margins"]
    for e, b in zip(chk.exact.rows, chk.bound.rows, strict=True):
        assert (e.point, e.loop) == (b.point, b.loop)
        if b.passed:
            assert e.margin_db >= b.margin_db - 1e-9 and e.passed
    # issue 17: one computation per label -- the float32 table's "above envelope" is Table 3's moved by the
    # rounding only (a few micro-dB here), and the section study names the N flown beside the rule's
    tabs = {e.item.label: e.item for e in report.tables()}
    t3, t10 = tabs["notch-designs"], tabs["notch-word-length"]
    j3, j10 = t3.header.index("above envelope, dB"), t10.header.index("above envelope, dB")
    for r3, r10 in zip(t3.rows, t10.rows, strict=True):
        assert r3[0] == r10[0] and abs(r10[j10] - r3[j3].row.value) < 1e-3, (r3, r10)
    flown = [r for r in tabs["section-study"].rows if r[-1] == "flown"]
    assert {r[0]: r[1] for r in flown} == {p: d.n_sections for p, d in res["design"].paths.items()
                                           if p in res["section_study"].designs}
    # the section study is non-increasing in N
    for ds in res["section_study"].designs.values():
        lags = [d.phase_lag_deg for d in ds]
        assert all(b <= a + 1e-9 for a, b in zip(lags, lags[1:], strict=False))
    _check_rendered_report(outcome, out, tmp_path)
