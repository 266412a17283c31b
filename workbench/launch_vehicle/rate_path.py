"""The loop split into its attitude and rate paths, for requirements on the rate filter alone.

The rate (bending) filter ``H`` multiplies only the rate path of seed 000 Eq. 7::

    L(f) = K_p H_att G_att(f) + K_d G_rat(f) H(f) = A(f) + R(f) H(f)

so a requirement on ``H`` derived from a margin must model ``A`` and ``R`` apart, not scale the
whole loop.  :func:`rate_path_loop` evaluates ``A`` and ``R`` of one flight time on the margin
grid (the loop is linear in ``H``: ``R = L(H = 2) - L(H = 1)``, ``A = L(H = 1) - R``), and
:meth:`RatePathLoop.margins` the margins of ``A + R H`` for many candidate responses ``H`` at
once (one case each, :func:`~workbench.launch_vehicle.margins.compute_margins`).

:func:`margin_box` answers the question a cutting-plane design asks at a failing margin: with
the current filter ``H0`` multiplied by a constant ``p = 10^(dg/20) e^(j dphi)`` near the
margin's frequency, which ``(dg, dphi)`` meet the criterion, and which is the nearest to
``(0, 0)``?  The model is exact for a constant ``p`` over the frequencies that margin depends
on; the verification on the vehicle (``compute_margins`` on the true filtered loop) is the
judge.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from workbench.core.filters import Filter, Section
from workbench.launch_vehicle.autopilot import PDAutopilot
from workbench.launch_vehicle.loop import open_loop
from workbench.launch_vehicle.margins import BatchMargins, Criteria, ModeSet, compute_margins
from workbench.launch_vehicle.vehicle import FlightTime

__all__ = ["RatePathLoop", "rate_path_loop", "MarginBox", "margin_box", "DB_PER_DEG"]

DB_PER_DEG = 0.2        # 1 dB of filter gain is weighed as 5 deg of filter phase (the designer's scale)


@dataclass(frozen=True)
class RatePathLoop:
    """``A`` (attitude path) and ``R`` (rate path without the rate filter) of one flight time
    on a grid ``frequency_hz`` (plus ``A``/``R`` at 0 Hz and, digital, at Nyquist)."""

    label: str
    flight_time_s: float
    frequency_hz: np.ndarray
    A: np.ndarray
    R: np.ndarray
    A_ends: np.ndarray              # [2]: 0 Hz, Nyquist (NaN for an analog loop)
    R_ends: np.ndarray
    modes: ModeSet
    criteria: Criteria
    nyquist_hz: float | None
    sample_time_s: float
    loops: tuple = dataclasses.field(default=(), repr=False, compare=False)   # (L at H = 1, L at H = 2)

    def _ar(self, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``A``, ``R`` at any frequencies, on the loop model (exact, not interpolated)."""
        l1, l2 = self.loops
        z = np.zeros(f.shape, int)
        L1, L2 = l1.evaluate(z, f), l2.evaluate(z, f)
        return 2 * L1 - L2, L2 - L1

    def response(self, filt: Filter | None) -> tuple[np.ndarray, np.ndarray]:
        """``H`` of ``filt`` on the grid and at the two ends (ones for no filter)."""
        if filt is None:
            return np.ones(self.frequency_hz.size, complex), np.ones(2, complex)
        ends = np.array([0.0, self.nyquist_hz if self.nyquist_hz else 0.0])
        return filt.response(self.frequency_hz), filt.response(ends)

    def margins(self, filt: Filter | None, p: ArrayLike) -> BatchMargins:
        """The margins of ``A + R H p_k`` for every factor ``p [k]`` (``H``: ``filt``'s response),
        crossings and mode peaks refined on the model (``A``, ``R`` and ``H`` evaluated exactly)."""
        p = np.atleast_1d(np.asarray(p, complex))
        H0, E0 = self.response(filt)
        L = self.A[None, :] + self.R[None, :] * (p[:, None] * H0[None, :])
        Le = self.A_ends[None, :] + self.R_ends[None, :] * (p[:, None] * E0[None, :])
        f = np.broadcast_to(self.frequency_hz, L.shape)

        def evaluate(case, freq):
            case, freq = np.asarray(case, int), np.asarray(freq, float)
            shape = np.broadcast_shapes(case.shape, freq.shape)
            case, freq = np.broadcast_to(case, shape).ravel(), np.broadcast_to(freq, shape).ravel()
            a, r = self._ar(freq)
            h = filt.response(freq) if filt is not None else 1.0
            return (a + r * h * p[case]).reshape(shape)
        return compute_margins(f, L, evaluate if self.loops else None, self.modes, self.criteria, L_dc=Le[:, 0],
                               L_nyquist=Le[:, 1] if self.nyquist_hz else None, nyquist_hz=self.nyquist_hz)


def _gain_filter(k: float, sample_time_s: float) -> Filter:
    return Filter([Section(np.array([k]), np.array([1.0]), "z", sample_time_s)], name=f"gain {k:g}")


def rate_path_loop(ft: FlightTime, autopilot: PDAutopilot, criteria: Criteria, *,
                   points_per_decade: int = 100, points_per_mode: int = 24) -> RatePathLoop:
    """``A`` and ``R`` of ``ft``'s loop with ``autopilot`` (its rate filter ignored) on the
    margin grid.  Digital autopilots only (the filters are z-domain)."""
    ap = dataclasses.replace(autopilot, rate_filter=None)
    l1 = open_loop(ft, ap)
    l2 = open_loop(ft, dataclasses.replace(ap, rate_filter=_gain_filter(2.0, ap.sample_time_s)))
    f = l1.grid(points_per_decade, points_per_mode)[:1]
    ny = l1.nyquist_hz
    ends = np.array([[0.0, ny if ny else 0.0]])
    L1, L2 = l1.evaluate_grid(f)[0], l2.evaluate_grid(f)[0]
    E1, E2 = l1.evaluate_grid(ends)[0], l2.evaluate_grid(ends)[0]
    R, Re = L2 - L1, E2 - E1
    names, kinds, fm, zm = l1.modes()
    return RatePathLoop(ft.name, float(ft.flight_time_s), f[0], L1 - R, R, E1 - Re, Re, ModeSet(names, kinds, fm, zm),
                        criteria, ny, ap.sample_time_s, (l1, l2))


@dataclass(frozen=True)
class MarginBox:
    """Where ``H0 p`` meets one margin, ``p = 10^(dg/20) e^(j dphi)``: the nearest point
    (``gain_db``, ``phase_deg``; ``None`` if no point of the scanned grid does) and the slack
    of the margin there and at ``p = 1`` (``slack0``)."""

    margin: str
    gain_db: float | None
    phase_deg: float | None
    slack: float
    slack0: float
    gain_sign: int = 0          # +1: the slack grows with the gain there, -1: it falls, 0: flat or unknown
    phase_sign: int = 0         # the same for the phase


def margin_box(rp: RatePathLoop, filt: Filter | None, margin: str, need: float = 0.0, *,
               gains_db=None, phases_deg=None) -> MarginBox:
    """The smallest constant change of the filter response (gain dB, phase deg; distance
    ``|dg| + DB_PER_DEG |dphi|``) after which margin ``margin`` (a key of
    :meth:`BatchMargins.margin_slack`) has a slack of at least ``need`` in the rate-path
    model ``A + R H0 p``."""
    gains_db = np.arange(-2.0, 2.01, 0.25) if gains_db is None else np.asarray(gains_db, float)
    phases_deg = np.arange(-30.0, 30.1, 2.5) if phases_deg is None else np.asarray(phases_deg, float)
    G, P = np.meshgrid(gains_db, phases_deg, indexing="ij")
    bm = rp.margins(filt, (10 ** (G / 20) * np.exp(1j * np.radians(P))).ravel())
    slack = bm.margin_slack()[margin]
    i0 = int(np.argmin(np.abs(G.ravel()) + np.abs(P.ravel())))
    ok = np.isfinite(slack) & (slack >= need)
    if not ok.any():
        return MarginBox(margin, None, None, float(np.nanmax(slack)), float(slack[i0]))
    dist = np.where(ok, np.abs(G.ravel()) + DB_PER_DEG * np.abs(P.ravel()), np.inf)
    k = int(np.argmin(dist))
    S = np.where(np.isfinite(slack), slack, np.nan).reshape(G.shape)
    a, b = np.unravel_index(k, G.shape)

    def sign(axis):
        n = S.shape[axis]
        idx = [a, b]
        lo_i, hi_i = max(idx[axis] - 1, 0), min(idx[axis] + 1, n - 1)
        if lo_i == hi_i:
            return 0
        idx[axis] = hi_i
        up = S[tuple(idx)]
        idx[axis] = lo_i
        dn = S[tuple(idx)]
        d = up - dn
        return 0 if not np.isfinite(d) or abs(d) < 1e-9 else int(np.sign(d))
    return MarginBox(margin, float(G.ravel()[k]), float(P.ravel()[k]), float(slack[k]), float(slack[i0]),
                     sign(0), sign(1))
