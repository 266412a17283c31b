"""Matplotlib figures as report images: SVG for the HTML, PDF for the PDF.

Both are vector.  The SVG draws text as paths (``svg.fonttype = "path"``), so it
renders the same in any browser with no font installed and no network (its ids are numbered
in order, so the bytes do not depend on where the figure was drawn); the PDF
embeds the fonts as TrueType (``pdf.fonttype = 42``) so the figure's text can be
selected, searched and extracted (``pdftotext``).  Output is deterministic: no
dates, fixed hash salts, so the same figure gives the same bytes.
"""

from __future__ import annotations

import io
import re
from typing import Any

import matplotlib

__all__ = ["figure_svg", "figure_pdf", "inline_svg"]

_SVG_RC: Any = {"svg.fonttype": "path", "svg.image_inline": True}
_PDF_RC: Any = {"pdf.fonttype": 42, "pdf.compression": 6}


def figure_svg(figure, salt: str = "workbench") -> str:
    """The figure as a standalone SVG document (text as paths, no date, ids numbered in order)."""
    buf = io.StringIO()
    with matplotlib.rc_context({**_SVG_RC, "svg.hashsalt": salt}):
        figure.savefig(buf, format="svg", metadata={"Date": None})
    return _numbered_ids(buf.getvalue())


def _numbered_ids(svg: str) -> str:
    """Every ``id`` renamed ``idN`` in order of appearance, with every reference to it: matplotlib
    hashes a clip path's memory address into its id, so the same figure drawn in another process
    (or after other figures) would otherwise give other bytes."""
    names: dict[str, str] = {}
    for old in _ID.findall(svg):
        names.setdefault(old, f"id{len(names)}")
    if not names:
        return svg
    s = _ID.sub(lambda m: f'id="{names[m.group(1)]}"', svg)
    s = _HREF.sub(lambda m: f'{m.group(1)}#{names.get(m.group(2), m.group(2))}"', s)
    return _URL.sub(lambda m: f"url(#{names.get(m.group(1), m.group(1))})", s)


def figure_pdf(figure) -> bytes:
    """The figure as a one-page PDF (embedded TrueType fonts, no creation date)."""
    buf = io.BytesIO()
    with matplotlib.rc_context(_PDF_RC):
        figure.savefig(buf, format="pdf", metadata={"CreationDate": None, "Creator": "stability workbench"})
    return buf.getvalue()


_HEAD = re.compile(r"\A.*?(?=<svg\b)", re.S)
_METADATA = re.compile(r"<metadata\b.*?</metadata>\s*", re.S)
_ID = re.compile(r'\bid="([^"]+)"')
_HREF = re.compile(r'((?:xlink:)?href=")#([^"]+)"')
_URL = re.compile(r"url\(#([^)]+)\)")
_SIZE = re.compile(r'\A(<svg\b[^>]*?)\s+width="[^"]*"\s+height="[^"]*"', re.S)


def inline_svg(svg: str, prefix: str, *, title: str = "") -> str:
    """An SVG document made fit to sit inside HTML beside others.

    Drops the XML declaration, DOCTYPE and RDF metadata; prefixes every ``id``
    and every reference to it (``href="#..."``, ``url(#...)``) with ``prefix`` so
    two figures' clip paths and glyphs never collide; removes the fixed width and
    height (the ``viewBox`` stays, CSS sizes it); adds an accessible title.
    """
    s = _METADATA.sub("", _HEAD.sub("", svg, count=1), count=1)
    s = _ID.sub(lambda m: f'id="{prefix}{m.group(1)}"', s)
    s = _HREF.sub(lambda m: f'{m.group(1)}#{prefix}{m.group(2)}"', s)
    s = _URL.sub(lambda m: f"url(#{prefix}{m.group(1)})", s)
    s = _SIZE.sub(r'\1 role="img" preserveAspectRatio="xMidYMid meet"', s, count=1)
    if title:
        from html import escape

        s = re.sub(r"(<svg\b[^>]*>)", lambda m: f"{m.group(1)}<title>{escape(title)}</title>", s, count=1)
    return s.strip()
