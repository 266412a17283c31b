"""Launch-vehicle figures: Bode plot with every crossing, Nichols chart with exclusion zones.

For the reports.  Matplotlib with the Agg backend, figures written atomically,
never shown.  Inputs are the open loop of seed 000 Eq. 7 on a grid (Hz) and a
:class:`~workbench.margins.MarginResult`.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .._files import atomic_path  # noqa: E402
from ..margins import MarginResult, nichols_data  # noqa: E402

__all__ = ["bode_figure", "nichols_figure", "save_figure"]


def bode_figure(frequency_hz, L, result: MarginResult | None = None, title: str = ""):
    """Gain and continuous phase of ``L`` against frequency, with every crossing marked."""
    n = nichols_data(frequency_hz, L)
    fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(8, 6))
    ax1.semilogx(n["frequency_hz"], n["gain_db"], lw=1)
    ax1.axhline(0, color="k", lw=0.6)
    ax2.semilogx(n["frequency_hz"], n["phase_deg"], lw=1)
    lo, hi = np.floor(n["phase_deg"].min() / 360) * 360 - 180, np.ceil(n["phase_deg"].max() / 360) * 360 + 180
    for p in np.arange(lo, hi + 1, 360):
        ax2.axhline(p, color="k", lw=0.6, ls=":")
    if result is not None:
        for c in result.crossings:
            if c["frequency_hz"] <= 0:
                continue
            ax = ax2 if c["type"] == "gain_margin" else ax1
            ax.axvline(c["frequency_hz"], color="tab:red" if c["value"] < 0 else "tab:green", lw=0.6, alpha=0.6)
    ax1.set_ylabel("gain (dB)")
    ax2.set_ylabel("phase (deg, continuous)")
    ax2.set_xlabel("frequency (Hz)")
    ax1.set_title(title or "open loop (seed 000 Eq. 7)")
    ax1.grid(True, which="both", alpha=0.3)
    ax2.grid(True, which="both", alpha=0.3)
    return fig


def nichols_figure(frequency_hz, L, gain_margin_db: float = 6.0, phase_margin_deg: float = 30.0,
                   title: str = "", extra=()):
    """Nichols chart (gain dB vs continuous phase) with the critical points and the
    ``+-gain_margin_db x +-phase_margin_deg`` exclusion diamonds around each; ``extra`` are
    further loops (e.g. dispersed cases) drawn thin."""
    n = nichols_data(frequency_hz, L)
    fig, ax = plt.subplots(figsize=(7, 6))
    for fe, Le in extra:
        m = nichols_data(fe, Le)
        ax.plot(m["phase_deg"], m["gain_db"], color="0.7", lw=0.4)
    ax.plot(n["phase_deg"], n["gain_db"], lw=1.2)
    lo, hi = np.floor(n["phase_deg"].min() / 360) * 360 - 180, np.ceil(n["phase_deg"].max() / 360) * 360 + 180
    for p in np.arange(lo, hi + 1, 360):
        ax.fill([p - phase_margin_deg, p, p + phase_margin_deg, p],
                [0, gain_margin_db, 0, -gain_margin_db], color="tab:red", alpha=0.25, lw=0)
        ax.plot(p, 0, "r+")
    ax.set_xlabel("phase (deg, continuous)")
    ax.set_ylabel("gain (dB)")
    ax.set_title(title or "Nichols chart, exclusion zones at the critical points")
    ax.grid(True, alpha=0.3)
    return fig


def save_figure(fig, path, dpi: int = 150) -> None:
    """Write a figure atomically (PNG/PDF/SVG by suffix) and close it."""
    from pathlib import Path

    path = Path(path)
    with atomic_path(path, suffix=path.suffix) as tmp:
        fig.savefig(tmp, dpi=dpi, format=path.suffix.lstrip(".") or "png")
    plt.close(fig)
