"""The PDF renderer's table layout."""
def test_scaled_column_widths_keep_every_column_usable():
    """A table too wide even at 7 pt is scaled to the page; a column next to one long unbreakable
    cell keeps at least the padding and a few characters (it got a negative width before)."""
    import pytest

    from workbench.report.pdf import _scaled_widths

    w = _scaled_widths([2000.0, 30.0, 12.0, 40.0], 480.0)
    assert sum(w) == pytest.approx(480.0) and min(w) >= 24.0 - 1e-9
    assert w[1:] == pytest.approx([24.0] * 3) and w[0] == pytest.approx(480.0 - 72.0)
    mid = _scaled_widths([1000.0, 300.0, 10.0], 480.0)          # the middle column stays proportional
    assert mid[2] == pytest.approx(24.0) and mid[0] / mid[1] == pytest.approx(1000.0 / 300.0)
    wide = _scaled_widths([100.0, 200.0], 480.0)
    assert wide == pytest.approx([160.0, 320.0])
