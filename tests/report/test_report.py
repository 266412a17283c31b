"""The report machinery: document model, HTML (rendered in headless Chromium),
PDF (rendered with pdftoppm, text extracted with pdftotext), atomic writing,
progress bars.

The report under test is built from the project's own objects: an 8th-order
elliptic low-pass at 50 Hz checked against seed 000 Table 1 with
``workbench.core.requirements.check_filter``.  Every check compares what a reader
sees (the rendered DOM, the PDF's text) with the computed numbers, formatted
here independently of the renderers.

Chromium and poppler-utils are Debian packages (``apt-get install -y chromium
poppler-utils``); the tests that need them skip, saying so, only when the binary
is missing.
"""

from __future__ import annotations

import csv
import hashlib
import html.parser
import io
import json
import os
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pytest
import scipy.signal as ss
from matplotlib.figure import Figure as MplFigure

from workbench.core.errors import ValidationError
from workbench.core.filters import Filter
from workbench.core.requirements import check_filter, read_requirements
from workbench.io.resources import model_path
from workbench.report import (
    Figure,
    InputFile,
    Paragraph,
    ProgressReporter,
    Report,
    ReportError,
    Section,
    SummaryRow,
    Table,
    coefficient_table,
    summary_rows,
    write_report,
)
from workbench.report.html import render_html
from workbench.report.images import figure_svg, inline_svg
from workbench.report.pdf import render_pdf

TABLE1 = model_path("filters/seed000_table1.toml")
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
PDFTOTEXT, PDFTOPPM, PDFIMAGES = shutil.which("pdftotext"), shutil.which("pdftoppm"), shutil.which("pdfimages")
needs_chromium = pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed "
                                    "(apt-get install -y chromium; .ci/run installs it)")
needs_poppler = pytest.mark.skipif(None in (PDFTOTEXT, PDFTOPPM, PDFIMAGES), reason="poppler-utils is not "
                                   "installed (apt-get install -y poppler-utils; .ci/run installs it)")
LONG_ROWS = 150


# ------------------------------------------------------------------ fixtures
def _bode(filt, req):
    f = np.geomspace(0.05, 24.5, 1500)
    h = filt.response(f)
    fig = MplFigure(figsize=(8, 5.2), layout="constrained")
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    ax1.semilogx(f, 20 * np.log10(np.abs(h)), lw=1.3, label="filter")
    for g in req.gain:
        for b, c in ((g.max_db, "C3"), (g.min_db, "C2")):
            if b is not None:
                ax1.hlines(b, *g.band_hz, colors=c, lw=2)
    ax1.set_ylabel("gain, dB")
    ax1.grid(True, which="both", lw=0.3)
    ax2.semilogx(f, np.degrees(np.unwrap(np.angle(h))), lw=1.3)
    for p in req.phase:
        lo, hi = p.min_deg if p.min_deg is not None else -720, p.max_deg if p.max_deg is not None else 0
        ax2.vlines(p.frequency_hz, lo, hi, colors="C3", lw=3)
    ax2.set_ylabel("phase, deg")
    ax2.set_xlabel("frequency, Hz")
    ax2.grid(True, which="both", lw=0.3)
    return fig


def _pole_zero(filt):
    fig = MplFigure(figsize=(5, 5), layout="constrained")
    ax = fig.subplots()
    t = np.linspace(0, 2 * np.pi, 400)
    ax.plot(np.cos(t), np.sin(t), "k", lw=0.6)
    ax.plot(filt.poles().real, filt.poles().imag, "x", ms=8, label="poles")
    ax.plot(filt.zeros().real, filt.zeros().imag, "o", mfc="none", ms=8, label="zeros")
    ax.set_aspect("equal")
    ax.set_xlabel("real part")
    ax.set_ylabel("imaginary part")
    ax.legend()
    return fig


def _sections(filt):
    f = np.geomspace(0.05, 24.5, 800)
    fig = MplFigure(figsize=(8, 3.6), layout="constrained")
    ax = fig.subplots()
    for k, s in enumerate(filt.sections, 1):
        ax.semilogx(f, 20 * np.log10(np.abs(s.response(f))), label=f"section {k}")
    ax.set_xlabel("frequency, Hz")
    ax.set_ylabel("section gain, dB")
    ax.legend(ncols=4, fontsize=8)
    return fig


def _build(date="2026-01-01 00:00:00 UTC"):
    req = read_requirements(TABLE1)
    z, p, k = ss.ellip(8, 1.0, 40.0, 1.9, fs=1 / req.sample_time_s, output="zpk")
    filt = Filter.from_zpk(z, p, k, "z", req.sample_time_s, name="elliptic reference")
    rr = check_filter(filt, req)
    long = Table(("k", "x", "x squared"), [(i, x, x * x) for i, x in enumerate(np.linspace(0, 1, LONG_ROWS))],
                 "A table long enough to split across pages.", "long", (None, ".4f", ".6f"))
    report = Report(
        "Bending filter check", "seed000-table1-elliptic", summary_rows(rr),
        (Section("Filter", (
            Paragraph("An **elliptic** low-pass at `T = 0.02 s` checked against *Table 1* <of seed 000> & more."),
            Figure(_bode(filt, req), "Bode magnitude and phase with the Table 1 masks.", "bode"),
            coefficient_table(filt, label="coefficients"),
            Section("Poles and zeros", (Figure(_pole_zero(filt), "Pole-zero map in the z-plane.", "pole-zero"),)),
            Section("Sections", (Figure(_sections(filt), "Gain of each section.", "sections"),)))),
         Section("Long table", (long,))),
        (InputFile.from_path(TABLE1, "requirements", "models/filters/seed000_table1.toml"),),
        seed=20261214, date=date)
    return report, rr, filt


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    report, rr, filt = _build()
    out = tmp_path_factory.mktemp("report") / "study"
    files = write_report(report, out)
    return report, rr, filt, files


def _fmt(x, spec=".2f"):
    """What a reader should see: fixed decimals, and a zero that is not negative."""
    s = f"{x:+.2f}" if spec.startswith("+") else f"{x:.2f}"
    if float(s) == 0:
        s = ("+" if spec.startswith("+") else "") + s.lstrip("+-")
    return s


# -------------------------------------------------------------- the model
def test_document_validates_its_input():
    fig = MplFigure()
    with pytest.raises(ValidationError, match="used twice"):
        Report("t", "s", sections=(Section("a", (Figure(fig, "c", "same"), Figure(fig, "d", "same"))),))
    with pytest.raises(ValidationError, match="row 1 has 1 cells"):
        Table(("a", "b"), [(1, 2), (3,)])
    with pytest.raises(ValidationError, match="label"):
        Figure(fig, "c", "Has Spaces")
    with pytest.raises(ValidationError, match="matplotlib Figure"):
        Figure("not a figure", "c", "x")
    with pytest.raises(ValidationError, match="relation"):
        SummaryRow("r", 1.0, "dB", 2.0, 1.0, relation="<")
    with pytest.raises(ValidationError, match="three levels"):
        Report("t", "s", sections=(Section("1", (Section("2", (Section("3", (Section("4"),)),)),)),))
    assert SummaryRow("r", 1.0, "dB", 2.0, 1.0, "<=").passed
    assert not SummaryRow("r", 3.0, "dB", 2.0, -1.0, "<=").passed
    assert SummaryRow("r", 3.0, "dB", 2.0, -1.0, "<=", passed=True).passed  # explicit verdict wins


def test_outline_numbers_sections_figures_and_tables(built):
    report = built[0]
    got = [(e.kind, e.number, e.anchor) for e in report.outline()]
    assert got == [("section", "1", "sec-1"), ("figure", "1", "fig-bode"), ("table", "1", "tab-coefficients"),
                   ("section", "1.1", "sec-1-1"), ("figure", "2", "fig-pole-zero"),
                   ("section", "1.2", "sec-1-2"), ("figure", "3", "fig-sections"),
                   ("section", "2", "sec-2"), ("table", "2", "tab-long")]


def test_summary_rows_carry_the_requirement_rows_exactly(built):
    report, rr = built[0], built[1]
    assert len(report.summary) == len(rr.rows) and not report.passed
    for s, r in zip(report.summary, rr.rows, strict=True):
        assert (s.value, s.bound, s.slack, s.passed, s.unit) == (r.worst, r.bound, r.slack, r.passed, r.unit)
        assert s.relation == ("<=" if r.bound_kind == "max" else ">=")
    assert report.verdict_text() == f"FAIL: {len(rr.failed)} of {len(rr.rows)} checks not met"


def test_numbers_are_formatted_once_for_every_renderer():
    from workbench.report.document import format_number

    assert [format_number(v, ".2f") for v in (-0.001, 0.004, -1.005, float("inf"), float("nan"))] == \
        ["0.00", "0.00", "-1.00", "inf", "nan"]
    assert [format_number(v, "+.2f") for v in (-0.001, 1.0, -2.5)] == ["+0.00", "+1.00", "-2.50"]
    assert format_number(None) == "" and format_number(3) == "3" and format_number(0.1, "repr") == "0.1"
    row = SummaryRow("gain max", -0.001, "dB", 1.0, 1.001, "max", "2 Hz")
    assert row.cells()[:6] == ("gain max", "0.00", "dB", "\u2264 1.00", "+1.00", "PASS")


def test_coefficient_table_round_trips_every_double(built):
    filt = built[2]
    table = coefficient_table(filt)
    cells = table.cells()
    num = [float(c[4]) for c in cells]
    den = [float(c[5]) for c in cells]
    assert num == [float(x) for s in filt.sections for x in s.num]  # exact, not approximately
    assert den == [float(x) for s in filt.sections for x in s.den]
    assert [float(c[2]) for c in cells if c[2]] == [0.02] * len(filt.sections)
    assert table.group_starts == tuple(3 * k for k in range(len(filt.sections)))


# ------------------------------------------------------------- the files
def test_write_report_writes_every_file_with_checksums(built):
    report, rr, _, files = built
    assert files.html.is_file() and files.pdf.is_file() and files.summary_csv.is_file()
    assert sorted(p.name for p in files.figures) == sorted(
        f"{n:02d}-{lab}.{ext}" for n, lab in ((1, "bode"), (2, "pole-zero"), (3, "sections")) for ext in ("svg", "pdf"))
    for line in files.checksums.read_text().splitlines():
        digest, name = line.split("  ", 1)
        assert hashlib.sha256((files.directory / name).read_bytes()).hexdigest() == digest
    rows = list(csv.DictReader(io.StringIO(files.summary_csv.read_text())))
    assert [float(r["value"]) for r in rows] == [r.worst for r in rr.rows]  # exact values, not the display
    assert [r["result"] for r in rows] == ["PASS" if r.passed else "FAIL" for r in rr.rows]
    assert not [p for p in files.directory.parent.iterdir() if p.name.startswith(".")]  # no temporary left


class _Broken(MplFigure):
    """A figure whose saving fails (or is interrupted) part-way."""

    def __init__(self, exc, **kw):
        super().__init__(**kw)
        self.exc = exc
        self.subplots().plot([0, 1])

    def savefig(self, fname, **kw):
        if hasattr(fname, "write"):
            fname.write("<svg" if isinstance(fname, io.StringIO) else b"%PDF-1.4")
        raise self.exc


def _snapshot(folder: Path) -> dict:
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.mark.parametrize("exc", [RuntimeError("disk on fire"), KeyboardInterrupt()])
def test_a_failed_or_interrupted_write_leaves_the_previous_report(tmp_path, exc):
    good = Report("t", "s", (SummaryRow("r", 1.0, "dB", 2.0, 1.0, "<="),),
                  (Section("A", (Paragraph("first"),)),), date="d", versions=())
    out = tmp_path / "rep"
    write_report(good, out)
    before = _snapshot(out)
    bad = Report("t", "s", (), (Section("A", (Paragraph("second"), Figure(_Broken(exc), "c", "broken"))),),
                 date="d", versions=())
    if isinstance(exc, KeyboardInterrupt):
        with pytest.raises(KeyboardInterrupt):
            write_report(bad, out)
    else:
        with pytest.raises(ReportError, match=r"rep: report not written \(rendering figure 1 \('broken'\) "
                                              r"failed: RuntimeError: disk on fire\); the previous report"):
            write_report(bad, out)
    assert _snapshot(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rep"]


def _small_report():
    fig = MplFigure(figsize=(4, 3), layout="constrained")
    ax = fig.subplots()
    ax.semilogx([0.1, 1, 10], [0, -3, -20])
    ax.set_xlabel("frequency, Hz")
    return Report("Small", "small-study", (SummaryRow("gain max", -3.0, "dB", -1.0, 2.0, "<=", "1 Hz"),),
                  (Section("Only", (Paragraph("text"), Figure(fig, "A line.", "line"),
                                    Table(("a", "b"), [(1, 0.5)], "Numbers."))),),
                  seed=1, date="2026-01-01 00:00:00 UTC")


def test_rendering_is_deterministic():
    a, b = _small_report(), _small_report()
    assert render_html(a) == render_html(b)
    assert render_pdf(a) == render_pdf(b)


# ------------------------------------------------------------------ HTML
class _Cells(html.parser.HTMLParser):
    """Collects the text of every cell of the table with a given id."""

    def __init__(self, table_id):
        super().__init__()
        self.table_id, self.depth, self.rows, self.cell = table_id, 0, [], None

    def handle_starttag(self, tag, attrs):
        if tag == "table" and (dict(attrs).get("id") == self.table_id or self.depth):
            self.depth += 1
        elif self.depth and tag == "tr":
            self.rows.append([])
        elif self.depth and tag == "td":
            self.cell = []

    def handle_endtag(self, tag):
        if tag == "table" and self.depth:
            self.depth -= 1
        elif tag == "td" and self.cell is not None:
            self.rows[-1].append("".join(self.cell).strip())
            self.cell = None

    def handle_data(self, data):
        if self.cell is not None:
            self.cell.append(data)


def _table_cells(text, table_id):
    p = _Cells(table_id)
    p.feed(text)
    return [r for r in p.rows if r]


def test_html_is_self_contained_and_escapes_text(built):
    text = built[3].html.read_text()
    for bad in ("<script", "<link", "<img", "<iframe", "@import", " src=", "<object", "<embed"):
        assert bad not in text
    # every http(s) reference is an XML namespace name, never something to fetch
    for m in re.finditer(r"https?://", text):
        assert re.search(r'xmlns(:\w+)?="$', text[max(0, m.start() - 20):m.start()]), text[m.start() - 60:m.end() + 40]
    assert re.findall(r"url\((?!#)", text) == []
    assert "&lt;of seed 000&gt; &amp; more" in text and "<strong>elliptic</strong>" in text
    ids = re.findall(r'\bid="([^"]+)"', text)
    assert len(ids) == len(set(ids)), "duplicate ids: the inline SVGs would clash"


def test_html_summary_and_coefficients_match_the_computation(built):
    report, rr, filt, files = built
    text = files.html.read_text()
    rows = _table_cells(text, "summary-table")
    assert len(rows) == len(rr.rows)
    for cells, r in zip(rows, rr.rows, strict=True):
        rel = "\u2264" if r.bound_kind == "max" else "\u2265"
        assert cells[1:6] == [_fmt(r.worst), r.unit, f"{rel} {_fmt(r.bound)}", _fmt(r.slack, "+.2f"),
                              ("\u2713 PASS" if r.passed else "\u2717 FAIL")]
    coef = _table_cells(text, "tab-coefficients")
    assert [float(c[4]) for c in coef] == [float(x) for s in filt.sections for x in s.num]
    assert [float(c[5]) for c in coef] == [float(x) for s in filt.sections for x in s.den]


def test_inline_svg_prefixes_ids_and_references():
    fig = MplFigure(figsize=(2, 2))
    ax = fig.subplots()
    ax.plot([0, 1], [0, 1])
    ax.set_title("x")
    svg = inline_svg(figure_svg(fig), "p-")
    ids = set(re.findall(r'\bid="([^"]+)"', svg))
    refs = set(re.findall(r'href="#([^"]+)"', svg)) | set(re.findall(r"url\(#([^)]+)\)", svg))
    assert ids and all(i.startswith("p-") for i in ids)
    assert refs and refs <= ids  # every reference resolves inside this figure
    assert svg.startswith("<svg") and "<metadata" not in svg and 'width="' not in svg.split(">", 1)[0]


def test_figure_svg_numbers_its_ids_in_order_so_the_bytes_do_not_depend_on_addresses():
    """matplotlib hashes a clip path's memory address into its id: the ids are renumbered, every
    reference follows, and the same figure drawn after other objects were made gives the same bytes."""
    def draw():
        fig = MplFigure(figsize=(3, 2))
        for a in fig.subplots(1, 2):
            a.semilogx([0.1, 1, 10], [0, -3, -20], marker="o")
            a.set_title("x")
        return fig
    fig = draw()
    first = figure_svg(fig, salt="s")
    ids = re.findall(r'\bid="([^"]+)"', first)
    assert ids == [f"id{k}" for k in range(len(ids))] and len(ids) > 3
    refs = set(re.findall(r'href="#([^"]+)"', first)) | set(re.findall(r"url\(#([^)]+)\)", first))
    assert refs and refs <= set(ids) and any(r for r in re.findall(r"clip-path=\"url\(#([^)]+)\)", first))
    others = [MplFigure().subplots() for _ in range(20)]   # other objects alive, other addresses
    assert figure_svg(fig, salt="s") == first
    assert figure_svg(draw(), salt="s") == first       # a new figure object: its clip paths at other addresses
    del others


_PROBE = """<script>
window.addEventListener("load", function () {
  var figs = Array.prototype.map.call(document.querySelectorAll("figure.report-figure"), function (f) {
    var s = f.querySelector("svg"), r = s ? s.getBoundingClientRect() : {width: 0, height: 0};
    return {id: f.id, width: r.width, height: r.height, marks: s ? s.querySelectorAll("path, use").length : 0,
            caption: (f.querySelector("figcaption") || {}).textContent || ""};
  });
  var out = {figures: figs, svgs: document.querySelectorAll("svg").length,
             resources: performance.getEntriesByType("resource").map(function (e) { return e.name; }),
             toc: Array.prototype.map.call(document.querySelectorAll("nav.toc a"), function (a) {
               return [a.getAttribute("href"), !!document.getElementById(a.getAttribute("href").slice(1))]; })};
  var pre = document.createElement("pre"); pre.id = "probe"; pre.textContent = JSON.stringify(out);
  document.body.appendChild(pre);
});
</script>"""


def _chromium(*args, timeout=120):
    """Headless Chromium with no way to reach any network: its own network namespace
    when we may make one, and in any case no DNS and a dead loopback proxy."""
    user = tempfile.mkdtemp(prefix="chromium-profile-")
    cmd = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
           "--disable-component-update", "--disable-sync", "--no-first-run", "--disable-default-apps",
           "--disable-extensions", "--no-pings", "--disable-domain-reliability",
           "--host-resolver-rules=MAP * ~NOTFOUND", "--proxy-server=127.0.0.1:9", f"--user-data-dir={user}",
           *args]
    unshare = shutil.which("unshare")
    if unshare and os.geteuid() == 0 and subprocess.run([unshare, "--net", "true"],
                                                         capture_output=True).returncode == 0:
        cmd = [unshare, "--net", *cmd]
    try:
        return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    finally:
        shutil.rmtree(user, ignore_errors=True)


@needs_chromium
def test_html_renders_every_figure_in_chromium(built, tmp_path):
    report, _, _, files = built
    probe = tmp_path / "probe.html"
    probe.write_text(files.html.read_text().replace("</body>", _PROBE + "</body>"))
    res = _chromium("--virtual-time-budget=5000", "--window-size=1280,900", "--dump-dom", probe.as_uri())
    m = re.search(r'<pre id="probe">(.*?)</pre>', res.stdout, re.S)
    assert m, f"Chromium rendered no probe (rc {res.returncode}): {res.stderr[-2000:]}"
    got = json.loads(html.unescape(m.group(1)))
    expected = [e.anchor for e in report.figures()]
    assert [f["id"] for f in got["figures"]] == expected
    assert got["svgs"] == len(expected)
    for f, e in zip(got["figures"], report.figures(), strict=True):
        w_in, h_in = e.item.size_in
        assert f["width"] > 300 and f["height"] > 100, f
        assert f["width"] / f["height"] == pytest.approx(w_in / h_in, rel=0.02)  # drawn at its own aspect
        assert f["marks"] > 20 and f["caption"].startswith(f"Figure {e.number}.")
    assert got["resources"] == []  # the page fetched nothing
    assert got["toc"] and all(ok for _, ok in got["toc"])  # every contents link has its target


@needs_chromium
def test_html_screenshot_shows_the_report(built, tmp_path):
    from PIL import Image

    shot = tmp_path / "shot.png"
    res = _chromium("--hide-scrollbars", "--window-size=1280,2000", f"--screenshot={shot}", built[3].html.as_uri())
    assert shot.is_file(), res.stderr[-2000:]
    im = np.asarray(Image.open(shot).convert("L"), float)
    assert im.shape == (2000, 1280)
    dark = im < 128
    assert 0.005 < dark.mean() < 0.5  # text and figures drawn, not blank and not black
    # the FAIL banner (dark red) is there near the top: a dark wide block in the first 300 px
    assert dark[:300].mean(axis=1).max() > 0.12


# ------------------------------------------------------------------- PDF
def _pdf_pages(pdf: Path) -> list[str]:
    out = subprocess.run([PDFTOTEXT, "-layout", str(pdf), "-"], capture_output=True, text=True, check=True).stdout
    return out.split("\f")[:-1] if out.endswith("\f") else out.split("\f")


@needs_poppler
def test_pdf_summary_table_matches_the_computed_rows(built):
    rr, files = built[1], built[3]
    pages = _pdf_pages(files.pdf)
    summary = next(p for p in pages if re.search(r"^\s*Summary\s*$", p, re.M) and "checks," in p)
    lines = [ln for ln in summary.splitlines() if re.match(r"\s*(gain|phase)\[\d+\]", ln)]
    assert len(lines) == len(rr.rows)
    for ln, r in zip(lines, rr.rows, strict=True):
        rel = "\u2264" if r.bound_kind == "max" else "\u2265"
        tokens = ln.split()
        assert tokens[0] == r.label
        want = [_fmt(r.worst), r.unit, rel, _fmt(r.bound), _fmt(r.slack, "+.2f")]
        i = tokens.index(want[0])
        assert tokens[i:i + 5] == want, ln
        assert ("PASS" if r.passed else "FAIL") in tokens[i + 5:i + 7]
    n_fail = len(rr.failed)
    assert f"{len(rr.rows)} checks, {len(rr.rows) - n_fail} pass, {n_fail} fail" in summary
    assert "FAIL: 5 of 11 checks not met" in pages[0] and n_fail == 5


@needs_poppler
def test_pdf_pages_are_numbered_and_the_contents_point_to_them(built):
    report, files = built[0], built[3]
    pages = _pdf_pages(files.pdf)
    n = len(pages)
    from pypdf import PdfReader

    assert len(PdfReader(files.pdf).pages) == n
    for i, text in enumerate(pages, 1):
        assert re.search(rf"page {i} of {n}\s*$", text.rstrip()), f"page {i} has no 'page {i} of {n}'"
    contents = pages[1]
    assert re.search(r"^\s*Contents\s*$", contents, re.M)
    entries = [("Summary", "Summary")] + [(f"{e.number} {e.item.title}", e.item.title)
                                          for e in report.outline() if e.kind == "section"]
    for shown, title in entries:
        m = re.search(rf"^\s*{re.escape(shown)}[ .]*?(\d+)\s*$", contents, re.M)
        assert m, f"contents has no entry {shown!r}:\n{contents}"
        page = int(m.group(1))
        assert re.search(rf"^\s*(\d[\d.]*\s+)?{re.escape(title)}\s*$", pages[page - 1], re.M), \
            f"{shown!r} is not a heading on page {page}"
    # title page: study, date, seed, inputs with their SHA-256, versions
    first = pages[0]
    for s in ("seed000-table1-elliptic", "2026-01-01 00:00:00 UTC", "20261214", "seed000_table1.toml",
              report.inputs[0].sha256, "reportlab", "numpy"):
        assert s in first, s


@needs_poppler
def test_pdf_figures_are_vector_with_captions_and_pages_render(built, tmp_path):
    report, files = built[0], built[3]
    images = subprocess.run([PDFIMAGES, "-list", str(files.pdf)], capture_output=True, text=True, check=True)
    assert len(images.stdout.strip().splitlines()) == 2  # the header only: no raster image anywhere
    text = "\n".join(_pdf_pages(files.pdf))
    for e in report.figures():
        assert f"Figure {e.number}. {e.item.caption}" in re.sub(r"\s+", " ", text)
    for label in ("frequency, Hz", "gain, dB", "phase, deg", "real part", "imaginary part", "section gain, dB"):
        assert label in text  # figure text is real text (embedded TrueType), not paths or pixels
    subprocess.run([PDFTOPPM, "-r", "40", "-png", str(files.pdf), str(tmp_path / "p")], check=True)
    from PIL import Image

    pngs = sorted(tmp_path.glob("p-*.png"))
    assert len(pngs) == len(_pdf_pages(files.pdf))
    # the Bode page has much more ink than the text-only contents page
    ink = [float((np.asarray(Image.open(p).convert("L")) < 160).mean()) for p in pngs]
    bode_page = next(i for i, t in enumerate(_pdf_pages(files.pdf)) if "Figure 1." in t)
    assert ink[bode_page] > 2 * ink[1]


@needs_poppler
def test_pdf_long_table_splits_with_repeated_header_and_exact_coefficients(built):
    filt, files = built[2], built[3]
    pages = _pdf_pages(files.pdf)
    with_long = [p for p in pages if re.search(r"^\s*k\s+x\s+x squared\s*$", p, re.M)]
    assert len(with_long) >= 2, "the long table should continue on a second page with its header"
    ks = [int(m.group(1)) for p in with_long for m in re.finditer(r"^\s*(\d+)\s+[01]\.\d{4}\s", p, re.M)]
    assert ks == list(range(LONG_ROWS))
    text = "\n".join(pages)
    for s in filt.sections:
        for x in (*s.num, *s.den):
            assert repr(float(x)) in text


# -------------------------------------------------------------- progress
class _Tty(io.StringIO):
    def isatty(self):
        return True


def test_progress_is_silent_when_quiet_and_short_in_logs():
    quiet = io.StringIO()
    items = list(ProgressReporter(quiet=True, stream=quiet).track(range(5), "design"))
    assert items == list(range(5)) and quiet.getvalue() == ""

    log = io.StringIO()
    assert list(ProgressReporter(stream=log).track(range(200), "sweep")) == list(range(200))
    lines = log.getvalue().splitlines()
    assert lines[0] == "sweep (200 steps) ..." and re.fullmatch(r"sweep: done, 200/200 in \d+\.\d s", lines[1])
    assert len(lines) == 2  # a log gets two lines, not one per step

    tty = _Tty()
    with ProgressReporter(stream=tty).bar("design", 3) as bar:
        for _ in range(3):
            bar.advance()
    out = tty.getvalue()
    assert "\r" in out and "[" + "#" * 28 + "] 3/3" in out and out.endswith("\n")

    tty = _Tty()
    with pytest.raises(RuntimeError):
        with ProgressReporter(stream=tty).bar("design", 3) as bar:
            bar.advance()
            raise RuntimeError("solver failed")
    assert "1/3" in tty.getvalue() and "failed" in tty.getvalue()


def test_write_report_reports_progress_only_when_asked(tmp_path, capsys):
    report = _small_report()
    write_report(report, tmp_path / "quiet")
    assert capsys.readouterr() == ("", "")
    stream = io.StringIO()
    write_report(report, tmp_path / "loud", progress=ProgressReporter(stream=stream))
    text = stream.getvalue()
    assert "figures (1 step)" in text and "done, 1/1" in text and "wrote" in text
    assert capsys.readouterr() == ("", "")  # all of it went to the stream asked for
