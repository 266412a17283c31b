"""A report as a paginated PDF: title page, table of contents with page numbers
and links, the summary, numbered sections, tables that split across pages with
their header repeated, and vector figures with captions; "page i of n" on every
page and a PDF outline (bookmarks) mirroring the contents.

The route installs from PyPI alone, with no system library: reportlab (a
pure-Python wheel) lays out the pages, and each figure is matplotlib's own
vector PDF, stamped into the space reportlab reserved for it with pypdf (pure
Python).  The figures are therefore exactly what matplotlib draws, fonts
embedded as TrueType so their text can be selected and extracted.  Body text is
set in DejaVu Sans, the font matplotlib ships, embedded, so the PDF carries
every glyph it uses (Greek letters, degree signs, inequality signs).

How the stamping works: a :class:`_FigureSlot` flowable of the figure's scaled
size records, when reportlab draws it, the page and the absolute position it
landed on; after the build, pypdf merges the figure's page there, scaled.
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from html import escape
from pathlib import Path

import matplotlib
from pypdf import PdfReader, PdfWriter, Transformation
from reportlab.lib import colors
from reportlab.lib.enums import TA_CENTER, TA_LEFT, TA_RIGHT
from reportlab.lib.fonts import addMapping
from reportlab.lib.pagesizes import A4
from reportlab.lib.styles import ParagraphStyle
from reportlab.pdfbase import pdfmetrics
from reportlab.pdfbase.pdfmetrics import stringWidth
from reportlab.pdfbase.ttfonts import TTFont
from reportlab.pdfgen.canvas import Canvas
from reportlab.platypus import (
    BaseDocTemplate,
    Flowable,
    Frame,
    LongTable,
    NextPageTemplate,
    PageBreak,
    PageTemplate,
    Spacer,
    TableStyle,
)
from reportlab.platypus import Paragraph as P
from reportlab.platypus import Table as RLTable
from reportlab.platypus.tableofcontents import TableOfContents

from workbench.report.document import Figure, OutlineEntry, Paragraph, Report, Section, SummaryRow, Table
from workbench.report.images import figure_pdf

__all__ = ["render_pdf"]

_FONTS_REGISTERED = False
SANS, SANS_B, SANS_I, SANS_BI, MONO = "WB-Sans", "WB-Sans-Bold", "WB-Sans-Oblique", "WB-Sans-BoldOblique", "WB-Mono"


def _register_fonts() -> None:
    """Register DejaVu Sans (from matplotlib's data) with reportlab, once."""
    global _FONTS_REGISTERED
    if _FONTS_REGISTERED:
        return

    ttf = Path(matplotlib.get_data_path()) / "fonts" / "ttf"
    for name, file in ((SANS, "DejaVuSans.ttf"), (SANS_B, "DejaVuSans-Bold.ttf"),
                       (SANS_I, "DejaVuSans-Oblique.ttf"), (SANS_BI, "DejaVuSans-BoldOblique.ttf"),
                       (MONO, "DejaVuSansMono.ttf")):
        pdfmetrics.registerFont(TTFont(name, str(ttf / file)))
    addMapping(SANS, 0, 0, SANS)
    addMapping(SANS, 1, 0, SANS_B)
    addMapping(SANS, 0, 1, SANS_I)
    addMapping(SANS, 1, 1, SANS_BI)
    addMapping(MONO, 0, 0, MONO)
    addMapping(MONO, 1, 0, MONO)
    addMapping(MONO, 0, 1, MONO)
    addMapping(MONO, 1, 1, MONO)
    _FONTS_REGISTERED = True


# Colours (grayscale-safe: PASS is light, FAIL is dark with white text).
INK, MUTED, RULE, SOFT, ACCENT = "#1b1f24", "#5b6570", "#c9d0d7", "#f1f3f5", "#1f4e79"
PASS_BG, PASS_INK, FAIL_BG, FAIL_INK = "#e6f4ea", "#14532d", "#8f1d1d", "#ffffff"


@dataclass
class _Styles:
    body: object
    small: object
    cell: object
    cell_r: object
    cell_mono: object
    cell_mono_r: object
    head: object
    head_r: object
    caption: object
    h: dict
    title: object
    subtitle: object
    kicker: object
    toc: list


def _styles() -> _Styles:
    ink = colors.HexColor(INK)
    body = ParagraphStyle("body", fontName=SANS, fontSize=9.5, leading=13.5, textColor=ink, spaceAfter=6)
    small = ParagraphStyle("small", parent=body, fontSize=8, leading=10.5, spaceAfter=0)
    cell = ParagraphStyle("cell", parent=body, fontSize=7.8, leading=9.6, spaceAfter=0, alignment=TA_LEFT)
    cell_r = ParagraphStyle("cell_r", parent=cell, alignment=TA_RIGHT)
    cell_mono = ParagraphStyle("cell_mono", parent=cell, fontName=MONO, fontSize=7.4)
    cell_mono_r = ParagraphStyle("cell_mono_r", parent=cell_mono, alignment=TA_RIGHT)
    head = ParagraphStyle("head", parent=cell, fontName=SANS_B)
    head_r = ParagraphStyle("head_r", parent=head, alignment=TA_RIGHT)
    caption = ParagraphStyle("caption", parent=body, fontSize=8.6, leading=11.5, spaceBefore=4, spaceAfter=12)
    accent = colors.HexColor(ACCENT)
    h = {1: ParagraphStyle("h1", parent=body, fontName=SANS_B, fontSize=16, leading=20, spaceBefore=0,
                           spaceAfter=10, textColor=accent, keepWithNext=1),
         2: ParagraphStyle("h2", parent=body, fontName=SANS_B, fontSize=12.5, leading=16, spaceBefore=12,
                           spaceAfter=6, keepWithNext=1),
         3: ParagraphStyle("h3", parent=body, fontName=SANS_B, fontSize=10.5, leading=14, spaceBefore=9,
                           spaceAfter=4, keepWithNext=1)}
    title = ParagraphStyle("title", parent=body, fontName=SANS_B, fontSize=24, leading=29, spaceAfter=6)
    subtitle = ParagraphStyle("subtitle", parent=body, fontSize=12.5, leading=16, textColor=colors.HexColor(MUTED),
                              spaceAfter=12)
    kicker = ParagraphStyle("kicker", parent=body, fontSize=8.5, textColor=colors.HexColor(MUTED), spaceAfter=4)
    toc = [ParagraphStyle("toc0", parent=body, fontName=SANS_B, fontSize=10.5, leading=15, leftIndent=0,
                          firstLineIndent=0, spaceBefore=5),
           ParagraphStyle("toc1", parent=body, fontSize=9.5, leading=13, leftIndent=16, firstLineIndent=0),
           ParagraphStyle("toc2", parent=body, fontSize=9, leading=12, leftIndent=32, firstLineIndent=0)]
    return _Styles(body, small, cell, cell_r, cell_mono, cell_mono_r, head, head_r, caption, h, title, subtitle,
                   kicker, toc)


def _markup(text: str) -> str:
    """Paragraph inline markup (``**b**``, ``*i*``, ```code```) as reportlab's XML-ish markup."""
    out = []
    for style, piece in Paragraph(text).runs():
        t = escape(piece, quote=False)
        out.append(f"<b>{t}</b>" if style == "b" else f"<i>{t}</i>" if style == "i"
                   else f'<font face="{MONO}">{t}</font>' if style == "code" else t)
    return "".join(out)


# ------------------------------------------------------------- flowables
class _Heading(P):
    """A heading that enters the contents and the PDF outline."""

    def __init__(self, text, style, level, key, toc_text):
        super().__init__(text, style)
        self.toc_level, self.key, self.toc_text = level, key, toc_text


class _FigureSlot(Flowable):
    """Reserves ``width x height`` points; records the page and absolute position
    it was drawn at, where the figure's own PDF page is stamped afterwards."""

    def __init__(self, width, height, index, placements):
        super().__init__()
        self.width, self.height, self.index, self.placements = width, height, index, placements
        self.keepWithNext = 1  # with its caption (and a heading before it keeps with it)

    def wrap(self, availWidth, availHeight):
        return self.width, self.height

    def draw(self):
        x, y = self.canv.absolutePosition(0, 0)
        self.placements[self.index] = (self.canv.getPageNumber(), x, y, self.width, self.height)


def _canvas_class(footer_left: str):
    """A canvas that knows the page count: pages are kept until ``save`` and then
    stamped with ``page i of n`` (the standard two-step numbering)."""

    class NumberedCanvas(Canvas):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            self._pages = []

        def showPage(self):
            self._pages.append(dict(self.__dict__))
            self._startPage()

        def save(self):
            n = len(self._pages)
            for state in self._pages:
                self.__dict__.update(state)
                w, _ = self._pagesize
                self.saveState()
                self.setFont(SANS, 7.5)
                self.setFillColor(colors.HexColor(MUTED))
                self.setStrokeColor(colors.HexColor(RULE))
                self.setLineWidth(0.5)
                self.line(_MARGIN, 14 * _MM, w - _MARGIN, 14 * _MM)
                self.drawString(_MARGIN, 10 * _MM, footer_left)
                self.drawRightString(w - _MARGIN, 10 * _MM, f"page {self._pageNumber} of {n}")
                self.restoreState()
                Canvas.showPage(self)
            Canvas.save(self)

    return NumberedCanvas


_MM = 72 / 25.4
_MARGIN = 18 * _MM


def _column_widths(header: list[str] | None, rows: list[list[str]], fonts: list[tuple[str, float]],
                   wrap: list[bool], width: float) -> list[float] | None:
    """Natural column widths (headers measured in bold), shrinking only the
    wrappable columns, in proportion to how much each can give, to fit ``width``.

    No column is made narrower than its longest word (header words included), so a
    header or a cell never breaks inside a word; None when that cannot fit ``width``
    (the caller sets the table smaller)."""

    pad = 8.0 + 3.0  # cell padding plus a margin against rounding in Paragraph.wrap
    natural, minimum = [], []
    for j, (font, size) in enumerate(fonts):
        col = [row[j] for row in rows]
        nat = max((stringWidth(c, font, size) for c in col), default=0.0)
        head_words = header[j].split() if header else []
        head_word = max([stringWidth(w, SANS_B, size) for w in head_words] + [0.0])
        if header:
            nat = max(nat, stringWidth(header[j], SANS_B, size))
        nat += pad
        if wrap[j]:
            words = [w for c in col for w in c.split()]
            longest = max([stringWidth(w, font, size) for w in words] + [head_word])
            mn = min(nat, max(longest + pad, 48.0))
        else:
            mn = min(nat, max(max((stringWidth(c, font, size) for c in col), default=0.0), head_word) + pad)
        natural.append(nat)
        minimum.append(mn)
    if sum(natural) <= width:
        return natural
    if sum(minimum) > width:
        return None
    flex = [n - m for n, m in zip(natural, minimum, strict=True)]
    excess = sum(natural) - width
    return [n - f * excess / sum(flex) for n, f in zip(natural, flex, strict=True)]


class _Builder:
    """Turns a :class:`Report` into a reportlab story."""

    def __init__(self, report: Report, frame_width: float, frame_height: float, pdfs: dict | None):
        self.report = report
        self.st = _styles()
        self.width, self.height = frame_width, frame_height
        self.placements: dict[int, tuple] = {}
        self.figures: list[bytes] = []
        self.pdfs = pdfs or {}

    # -- tables -----------------------------------------------------------
    def _table(self, header, rows, *, numeric, mono=(), verdict_col=None, groups=(), repeat=True,
               header_row=True, mono_size=None, failing=frozenset()):

        texts = [[(("\u2713 " + c) if (j == verdict_col or c in ("PASS", "FAIL")) else c)
                  for j, c in enumerate(r)] for r in rows]
        verdicts = {j for j in range(len(header)) if j == verdict_col or any(r[j] in ("PASS", "FAIL") for r in rows)}
        bold = {j for _, j in failing}      # failing cells are set in bold: measured so
        short = {j for j in range(len(header)) if max((len(r[j]) for r in rows), default=0) <= 12}   # "4.4 deg ✗"
        wrap = [not numeric[j] and j not in mono and j not in verdicts and j not in short for j in range(len(header))]
        widths = None
        for size in (None, 7.2, 7.0):   # a table too wide for its words is set smaller, never below 7 pt
            st = self.st
            if size is not None:
                st = _Styles(**{**st.__dict__, **{k: ParagraphStyle(k, parent=getattr(st, k), fontSize=size,
                                                                    leading=size * 1.23)
                                                  for k in ("cell", "cell_r", "head", "head_r")}})
            msize = mono_size if mono_size else (None if size is None else min(size, st.cell_mono.fontSize))
            if msize:
                st = _Styles(**{**st.__dict__,
                                "cell_mono": ParagraphStyle("m", parent=st.cell_mono, fontSize=msize),
                                "cell_mono_r": ParagraphStyle("mr", parent=st.cell_mono_r, fontSize=msize)})
            fonts = [((MONO, st.cell_mono.fontSize) if j in mono else
                      (SANS_B, st.cell.fontSize) if j in verdicts or j in bold else (SANS, st.cell.fontSize))
                     for j in range(len(header))]
            widths = _column_widths(list(header) if header_row else None, texts, fonts, wrap, self.width)
            if widths is not None:
                break
        if widths is None:   # still too wide at 7 pt: scale the columns (words may break; not in the shipped reports)
            nat = _column_widths(list(header) if header_row else None, texts, fonts, wrap, 1e9)
            widths = _scaled_widths(nat, self.width)

        def cell(text, j, head=False):
            if head:
                return P(escape(text, quote=False), st.head_r if numeric[j] else st.head)
            style = (st.cell_mono_r if numeric[j] else st.cell_mono) if j in mono else \
                (st.cell_r if numeric[j] else st.cell)
            return P(escape(text, quote=False), style)

        data = []
        if header_row:
            data.append([cell(h, j, True) for j, h in enumerate(header)])
        style = [("VALIGN", (0, 0), (-1, -1), "TOP"),
                 ("LEFTPADDING", (0, 0), (-1, -1), 4), ("RIGHTPADDING", (0, 0), (-1, -1), 4),
                 ("TOPPADDING", (0, 0), (-1, -1), 2.2), ("BOTTOMPADDING", (0, 0), (-1, -1), 2.6),
                 ("LINEBELOW", (0, 0), (-1, -1), 0.35, colors.HexColor(RULE))]
        off = 1 if header_row else 0
        if header_row:
            style += [("BACKGROUND", (0, 0), (-1, 0), colors.HexColor(SOFT)),
                      ("LINEBELOW", (0, 0), (-1, 0), 1.0, colors.HexColor(INK))]
        for i, row in enumerate(rows):
            r = i + off
            out = []
            for j, c in enumerate(row):
                if j == verdict_col or c in ("PASS", "FAIL") and verdict_col is None:
                    ok = c == "PASS"
                    vs = ParagraphStyle("v", parent=st.head, alignment=TA_CENTER,
                                        textColor=colors.HexColor(PASS_INK if ok else FAIL_INK))
                    out.append(P(("\u2713 " if ok else "\u2717 ") + c, vs))
                    style.append(("BACKGROUND", (j, r), (j, r), colors.HexColor(PASS_BG if ok else FAIL_BG)))
                elif (i, j) in failing:
                    fs = ParagraphStyle("f", parent=cell(c, j).style, fontName=SANS_B,
                                        textColor=colors.HexColor(FAIL_INK))
                    out.append(P(escape(c, quote=False), fs))
                    style.append(("BACKGROUND", (j, r), (j, r), colors.HexColor(FAIL_BG)))
                else:
                    out.append(cell(c, j))
            data.append(out)
            if i in groups and i:
                style.append(("LINEABOVE", (0, r), (-1, r), 1.0, colors.HexColor("#9aa3ad")))
        t = LongTable(data, colWidths=widths, repeatRows=1 if (repeat and header_row) else 0, splitByRow=1,
                      hAlign="LEFT")
        t.setStyle(TableStyle(style))
        return t

    def _caption(self, kind: str, number: str, text: str, keep_with_next: bool):
        style = ParagraphStyle("cap", parent=self.st.caption, keepWithNext=int(keep_with_next),
                               spaceBefore=8 if keep_with_next else 4, spaceAfter=4 if keep_with_next else 12)
        return P(f"<b>{kind} {number}.</b> {_markup(text)}", style)

    # -- blocks -----------------------------------------------------------
    def heading(self, text: str, level: int, key: str, number: str = ""):
        shown = f'<font color="{ACCENT}">{number}</font>\u2002{escape(text, quote=False)}' if number else \
            escape(text, quote=False)
        toc = f"{number}\u2002{escape(text, quote=False)}" if number else escape(text, quote=False)
        return _Heading(f'<a name="{key}"/>{shown}', self.st.h[min(level, 3)], level, key, toc)

    def summary(self):
        rows = self.report.summary
        if not rows:
            return [P("This report holds no requirement or margin checks.", self.st.body)]
        n_fail = sum(not r.passed for r in rows)
        intro = P(f"{len(rows)} checks, {len(rows) - n_fail} pass, {n_fail} fail. Slack is the distance to the "
                  "bound, positive when the check passes.", self.st.body)
        numeric = [h in ("value", "bound", "slack") for h in SummaryRow.HEADER]
        t = self._table(SummaryRow.HEADER, [r.cells() for r in rows], numeric=numeric,
                        verdict_col=SummaryRow.HEADER.index("result"))
        return [intro, t]

    def table(self, entry: OutlineEntry):
        tab: Table = entry.item
        out = [self._caption("Table", entry.number, tab.caption, True)]
        out.append(self._table(tab.header, tab.cells(), numeric=tab.numeric_columns(), mono=tab.monospace,
                               groups=tab.group_starts, failing=tab.failing_cells()))

        out.append(Spacer(1, 10))
        return out

    def figure(self, entry: OutlineEntry):
        fig: Figure = entry.item
        w_in, h_in = fig.size_in
        w, h = w_in * 72, h_in * 72
        scale = min(1.0, self.width / w, 0.62 * self.height / h)
        index = len(self.figures)
        self.figures.append(self.pdfs.get(fig.label) or figure_pdf(fig.figure))
        slot = _FigureSlot(w * scale, h * scale, index, self.placements)
        return [slot, self._caption("Figure", entry.number, fig.caption, False)]

    def findings(self):
        out = [self.heading("Findings", 1, "findings")]
        for b in self.report.findings:
            if isinstance(b, Paragraph):
                out.append(P(_markup(b.text), self.st.body))
            else:
                out.append(self._table(b.header, b.cells(), numeric=b.numeric_columns(), mono=b.monospace,
                                       groups=b.group_starts, failing=b.failing_cells()))
                out.append(Spacer(1, 8))
        return out

    def title_page(self):
        r, st = self.report, self.st
        out = [Spacer(1, 30 * _MM), P("STABILITY WORKBENCH REPORT", st.kicker),
               P(escape(r.title, quote=False), st.title),
               P(f"Study: {escape(r.study_name, quote=False)}", st.subtitle)]
        ok = r.passed or not r.summary

        vs = ParagraphStyle("verdict", parent=st.body, fontName=SANS_B, fontSize=12, leading=15, spaceAfter=0,
                            textColor=colors.HexColor(PASS_INK if ok else FAIL_INK))
        banner = RLTable([[P(escape(r.verdict_text(), quote=False), vs)]], hAlign="LEFT")
        banner.setStyle(TableStyle([("BACKGROUND", (0, 0), (-1, -1), colors.HexColor(PASS_BG if ok else FAIL_BG)),
                                    ("BOX", (0, 0), (-1, -1), 1.2, colors.HexColor(PASS_INK if ok else FAIL_BG)),
                                    ("LEFTPADDING", (0, 0), (-1, -1), 9), ("RIGHTPADDING", (0, 0), (-1, -1), 9),
                                    ("TOPPADDING", (0, 0), (-1, -1), 5), ("BOTTOMPADDING", (0, 0), (-1, -1), 6)]))
        out += [banner]
        if r.failures_text():
            fs = ParagraphStyle("failures", parent=st.body, fontName=SANS_B, textColor=colors.HexColor(FAIL_BG),
                                spaceBefore=6)
            out.append(P(escape(r.failures_text(), quote=False), fs))
        out.append(Spacer(1, 8 * _MM))
        facts = [("Date", r.date), ("Random seed", "none used" if r.seed is None else str(r.seed)),
                 ("Workbench", dict(r.versions).get("workbench", "unknown"))]
        out.append(self._table(("", ""), facts, numeric=[False, False], header_row=False))
        out.append(Spacer(1, 5 * _MM))
        if r.abstract:
            out.append(P(_markup(r.abstract), st.body))
        if r.inputs:
            out.append(P("Inputs", st.h[3]))
            out.append(self._table(("file (role)", "SHA-256"),
                                   [(f"{i.path} ({i.role})" if i.role else i.path, i.sha256) for i in r.inputs],
                                   numeric=[False, False], mono=(1,), mono_size=7.0))
        if r.versions:
            out.append(P("Software", st.h[3]))
            v = list(r.versions)
            half = (len(v) + 1) // 2
            left, right = v[:half], v[half:] + [("", "")] * (2 * half - len(v))
            rows = [(a[0], a[1], b[0], b[1]) for a, b in zip(left, right, strict=True)]
            out.append(self._table(("package", "version", "package", "version"), rows,
                                   numeric=[False] * 4, mono=(1, 3)))
        return out


def render_pdf(report: Report, path=None, figure_pdfs: dict[str, bytes] | None = None) -> bytes:
    """The report as PDF bytes (and written to ``path`` when given, not atomically:
    :func:`workbench.report.write.write_report` handles the atomic move).

    ``figure_pdfs`` maps figure labels to PDF bytes already made by
    :func:`workbench.report.images.figure_pdf` (to render each figure once)."""
    _register_fonts()

    page_w, page_h = A4
    frame_w, frame_h = page_w - 2 * _MARGIN, page_h - 20 * _MM - 22 * _MM
    b = _Builder(report, frame_w, frame_h, figure_pdfs)
    header_text = f"{report.title} \u2014 {report.study_name}"

    class Doc(BaseDocTemplate):
        def afterFlowable(self, flowable):
            if isinstance(flowable, _Heading):
                if flowable.key != "contents-page":  # the contents do not list themselves
                    self.notify("TOCEntry", (flowable.toc_level - 1, flowable.toc_text, self.page, flowable.key))
                self.canv.bookmarkPage(flowable.key, fit="XYZ", top=self.frame._y + flowable.height + 12,
                                       left=0, zoom=0)
                self.canv.addOutlineEntry(flowable.toc_text.replace("\u2002", " "), flowable.key,
                                          flowable.toc_level - 1, closed=flowable.toc_level > 1)

    def on_body(canvas, doc):
        canvas.saveState()
        canvas.setFont(SANS, 7.5)
        canvas.setFillColor(colors.HexColor(MUTED))
        canvas.drawString(_MARGIN, page_h - 12 * _MM, header_text[:120])
        canvas.restoreState()

    buf = io.BytesIO()
    doc = Doc(buf, pagesize=A4, leftMargin=_MARGIN, rightMargin=_MARGIN, topMargin=20 * _MM,
              bottomMargin=22 * _MM, title=f"{report.title}: {report.study_name}", author="stability workbench",
              subject=report.study_name, creator=f"stability workbench {dict(report.versions).get('workbench', '')}",
              invariant=1)
    frame = Frame(_MARGIN, 22 * _MM, frame_w, frame_h, id="body", leftPadding=0, rightPadding=0, topPadding=0,
                  bottomPadding=0)
    doc.addPageTemplates([PageTemplate("title", [frame]), PageTemplate("body", [frame], onPage=on_body)])

    toc = TableOfContents(levelStyles=b.st.toc, dotsMinLevel=0)
    story = [NextPageTemplate("body"), *b.title_page(), PageBreak()]
    if report.findings:
        story += [*b.findings(), PageBreak()]
    story += [b.heading("Contents", 1, "contents-page"), toc, PageBreak(),
             b.heading("Summary", 1, "summary"), *b.summary()]
    for event, item in report.events():
        if event == "open":
            sec: Section = item.item
            if item.level == 1:
                story.append(PageBreak())
            story.append(b.heading(sec.title, item.level, item.anchor, item.number))
        elif event == "paragraph":

            story.append(P(_markup(item.text), b.st.body))
        elif event == "table":
            story.extend(b.table(item))
        elif event == "figure":
            story.extend(b.figure(item))
    footer = f"stability workbench {dict(report.versions).get('workbench', '')} \u00b7 {report.date}"
    doc.multiBuild(story, canvasmaker=_canvas_class(footer[:100]))

    # Stamp the figures (matplotlib's vector PDF pages) into their slots.
    writer = PdfWriter(clone_from=PdfReader(io.BytesIO(buf.getvalue())))
    for index, data in enumerate(b.figures):
        if index not in b.placements:
            raise RuntimeError(f"figure {index + 1} was never placed on a page")
        page_no, x, y, w, h = b.placements[index]
        fig_page = PdfReader(io.BytesIO(data)).pages[0]
        fw, fh = float(fig_page.mediabox.width), float(fig_page.mediabox.height)
        s = min(w / fw, h / fh)
        writer.pages[page_no - 1].merge_transformed_page(fig_page, Transformation().scale(s, s).translate(x, y))
    writer.add_metadata({"/Title": f"{report.title}: {report.study_name}", "/Author": "stability workbench",
                         "/Subject": report.study_name})
    out = io.BytesIO()
    writer.write(out)
    data = out.getvalue()
    if path is not None:
        Path(path).write_bytes(data)
    return data


def _scaled_widths(natural, total: float, least: float = 24.0) -> list[float]:
    """Column widths proportional to ``natural`` that add up to ``total`` (pt), none below
    ``least`` (the cell padding and a few characters): a narrow column next to one long
    unbreakable cell keeps room for its text instead of a negative width."""
    widths = [w * total / sum(natural) for w in natural]
    least = min(least, total / len(widths))
    for _ in range(len(widths)):
        low = [w < least for w in widths]
        if not any(low):
            break
        spare = sum(w for w, lo in zip(widths, low, strict=True) if not lo)
        need = total - least * sum(low)
        widths = [least if lo else w * need / spare for w, lo in zip(widths, low, strict=True)]
    return widths

