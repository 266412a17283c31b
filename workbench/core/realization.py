"""Implementation forms of a designed filter and their finite-word-length behaviour.

A designed z-plane filter (conjugate zero and pole pairs, seed 000 Eq. 1) can fly
as one direct-form polynomial ratio, as a cascade of 4th-order sections (as seed
000 implements its 8th-order filter "to avoid loss of precision on the target
hardware"), or as biquads.  The response is the same in exact arithmetic; with
rounded coefficients it is not, and it depends on

* which zero pair goes with which pole pair (pairing),
* which pairs share a 4th-order section (grouping), and the section order,
* how the gain is spread over the sections (scaling).

This module enumerates pairings, groupings and orders (cheap for the orders of
bending filters), scales every section so that the peak gain from the input to
each intermediate output is 1 (L-infinity scaling: no internal overflow for a
full-scale sinusoid), and picks the arrangement that keeps the most requirement
slack after coefficient rounding, then the smallest internal gain.

Finite word length: :func:`round_sections` rounds coefficients to float32 or to
signed fixed point ``Qm.n`` (``m`` integer bits excluding the sign, ``n`` fraction
bits, word ``1 + m + n`` bits, saturating), one format per form or the best
precision per coefficient vector; :func:`word_length_report`
re-evaluates every form with :func:`workbench.core.requirements.evaluate` and reports
stability (largest pole radius) and the requirement slack after rounding.
Only coefficient quantization is modelled, not arithmetic round-off noise.
"""

from __future__ import annotations

import functools
import itertools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from workbench.core.errors import ValidationError
from workbench.core.filters import Filter, Section
from workbench.core.requirements import Requirements, evaluate

__all__ = [
    "FixedPointFormat", "Arrangement", "pair_polynomials", "arrange", "sections_for",
    "round_sections", "fixed_point_formats", "word_length_report", "internal_peak_gains", "FORMS",
]

FORMS = ("direct", "fourth_order_sections", "biquads")
_PEAK_GRID = 1024


# ------------------------------------------------------------------ formats
@dataclass(frozen=True)
class FixedPointFormat:
    """Signed fixed point ``Qm.n``: ``m`` integer bits (sign excluded), ``n`` fraction bits."""

    integer_bits: int
    fraction_bits: int

    @property
    def word_bits(self) -> int:
        return 1 + self.integer_bits + self.fraction_bits

    @property
    def name(self) -> str:
        return f"Q{self.integer_bits}.{self.fraction_bits}"

    @classmethod
    def best_precision(cls, coefficients, word_bits: int) -> FixedPointFormat:
        """The format with the most fraction bits that still holds every coefficient."""
        c = np.max(np.abs(np.concatenate([np.ravel(a) for a in coefficients])))
        m = max(0, int(math.floor(math.log2(c))) + 1) if c > 0 else 0
        if m >= word_bits:
            raise ValidationError(f"a {word_bits}-bit word cannot hold coefficients of magnitude {c:g}")
        return cls(m, word_bits - 1 - m)

    def quantize(self, a: np.ndarray) -> np.ndarray:
        q = 2.0 ** self.fraction_bits
        top = (2.0 ** (self.integer_bits + self.fraction_bits) - 1) / q
        return np.clip(np.round(np.asarray(a, float) * q) / q, -top - 1 / q, top)


def _dc_value(poly: np.ndarray, domain: str) -> float:
    """A polynomial's value at DC: ``z = 1`` (sum of coefficients) or ``s = 0`` (last one)."""
    return float(poly[-1]) if domain == "s" else float(np.sum(poly))


def round_sections(sections: list[Section], fmt, word_bits: int | None = None,
                   keep_dc_gain: bool = False) -> list[Section]:
    """Sections with coefficients rounded to ``"float32"``, to one :class:`FixedPointFormat`,
    or (``fmt="fixed"`` with ``word_bits``) to the best-precision ``Qm.n`` of each
    coefficient vector (every numerator and every denominator its own format, as a
    fixed-point implementation with per-vector shifts stores them).

    With ``keep_dc_gain`` the section gain is re-normalized after rounding: each
    section is stored as a gain ``k`` times a numerator scaled to a largest
    coefficient of 1, both rounded in the same format, and ``k`` is computed from
    the ROUNDED numerator and denominator so that the section's DC gain is the
    exact section's (one more coefficient per section).  Without it a section with
    poles or zeros near ``z = 1`` moves its DC gain: a 1e-7 relative change of its
    coefficients moves ``den(1)`` or ``num(1)`` by 1e-3 and more (0.01-0.1 dB).
    Sections with a zero or pole at DC are rounded as they are.

    The response is then evaluated in double precision: this isolates the
    coefficient-quantization error (pole and zero displacement).  A rounded
    leading denominator coefficient that becomes 0 is an error (not realizable),
    as is a coefficient the word cannot hold.
    """
    def rounder(v):
        v = np.asarray(v, float)
        if fmt == "float32":
            return v.astype(np.float32).astype(float)
        if fmt == "fixed":
            if word_bits is None:
                raise ValidationError("round_sections: fmt='fixed' needs word_bits")
            return FixedPointFormat.best_precision([v], word_bits).quantize(v)
        return fmt.quantize(v)

    out = []
    for s in sections:
        den = rounder(s.den)
        num = rounder(s.num)
        if keep_dc_gain:
            num = _renormalized_numerator(s, den, rounder, num)
        if den[0] == 0:
            raise ValidationError(f"rounding to {getattr(fmt, 'name', fmt)} makes a leading denominator coefficient 0")
        out.append(Section(num, den, s.domain, s.sample_time_s))
    return out


def _renormalized_numerator(s: Section, den: np.ndarray, rounder, plain: np.ndarray) -> np.ndarray:
    """``k * b`` with ``b`` the rounded numerator scaled to a largest coefficient of 1 and
    ``k`` the rounded gain that gives the rounded section ``s``'s exact DC gain (``plain``,
    the numerator rounded as it is, when the DC gain is 0, infinite or lost in rounding)."""
    def at_dc(v):
        return float(v[-1]) if s.domain == "s" else float(np.sum(v))
    d_exact, d_rounded, n_exact = at_dc(s.den), at_dc(den), at_dc(s.num)
    top = float(np.max(np.abs(s.num)))
    if d_exact == 0 or d_rounded == 0 or n_exact == 0 or top == 0:
        return plain
    b = rounder(s.num / top)
    if at_dc(b) == 0:
        return plain
    k = rounder(np.array([(n_exact / d_exact) * d_rounded / at_dc(b)]))[0]
    return k * b


def fixed_point_formats(sections: list[Section], word_bits: int) -> list[dict]:
    """The per-vector best-precision formats used by ``round_sections(..., "fixed", word_bits)``."""
    return [{"num": FixedPointFormat.best_precision([s.num], word_bits).name,
             "den": FixedPointFormat.best_precision([s.den], word_bits).name} for s in sections]


# ------------------------------------------------------------ polynomials
def pair_polynomials(zero_upper, pole_upper) -> tuple[np.ndarray, np.ndarray]:
    """Monic quadratics ``z^2 - 2 r cos(th) z + r^2`` ``[k, 3]`` of the upper-half-plane roots."""
    z = np.asarray(zero_upper, complex)
    p = np.asarray(pole_upper, complex)

    def quad(r):
        return np.stack([np.ones(r.size), -2 * r.real, np.abs(r) ** 2], axis=1)
    return quad(z), quad(p)


@functools.lru_cache(maxsize=1)
def _peak_grid_cached() -> tuple[np.ndarray, np.ndarray]:
    w = np.pi * np.geomspace(1e-4, 0.999, _PEAK_GRID)
    vand = np.exp(-1j * w)[None, :] ** np.arange(2 * 8 + 1)[:, None]     # z^-m up to degree 16
    w.flags.writeable = False
    vand.flags.writeable = False
    return w, vand


def _peak_grid(sample_time_s: float) -> np.ndarray:
    """Log grid from 1e-4 Nyquist to just below Nyquist (rad), for peak-gain estimates
    (in z-plane angle, so the same for every sample time)."""
    return _peak_grid_cached()[0]


def _powers(degree: int) -> np.ndarray:
    """``z^-m`` ``[degree + 1, nf]`` on the peak grid (computed once)."""
    w, vand = _peak_grid_cached()
    if degree < vand.shape[0]:
        return vand[:degree + 1]
    return np.exp(-1j * w)[None, :] ** np.arange(degree + 1)[:, None]


@dataclass(frozen=True)
class Arrangement:
    """How the pairs are realized: per section, the (zero pair, pole pair) indices, in order.

    ``sections[m]`` is a tuple of ``(zero_index, pole_index)`` pairs multiplied in
    section ``m``; sections are applied in list order (input first).
    """

    sections: tuple[tuple[tuple[int, int], ...], ...]

    def to_dict(self) -> list:
        return [[{"zero_pair": int(i), "pole_pair": int(j)} for i, j in sec] for sec in self.sections]


def sections_for(zero_upper, pole_upper, gain: float, sample_time_s: float,
                 arrangement: Arrangement) -> tuple[list[Section], list[float]]:
    """L-infinity scaled sections of an arrangement and the internal peak gains.

    Every section is first normalized to unit DC gain; then section ``m`` is scaled
    so that the peak gain (over the Nyquist band) from the input to its output is
    1, except the last, which takes whatever makes the total DC gain equal ``gain``
    times the DC gain of the zpk (i.e. the same response as the zpk).
    Returns the sections and the peak gains (absolute) at every intermediate output.
    """
    zq, pq = pair_polynomials(zero_upper, pole_upper)
    w = _peak_grid(sample_time_s)
    # total DC gain of k * prod(z - z_i)/prod(z - p_j) at z = 1
    dc_total = gain * np.prod(zq.sum(axis=1)) / np.prod(pq.sum(axis=1))
    secs, peaks = [], []
    acc = np.ones(w.size, complex)
    scale_so_far = 1.0
    n = len(arrangement.sections)
    for m, sec in enumerate(arrangement.sections):
        num = np.array([1.0])
        den = np.array([1.0])
        for i, j in sec:
            num = np.convolve(num, zq[i])
            den = np.convolve(den, pq[j])
        num_dc = num / num.sum() * den.sum()          # unit DC gain
        vand = _powers(num.size - 1)
        h = (num_dc @ vand) / (den @ vand)
        acc = acc * h
        if m < n - 1:
            peak = float(np.max(np.abs(acc)))
            g = 1.0 / peak
            acc = acc * g
            scale_so_far *= g
            peaks.append(1.0)
        else:
            g = dc_total / scale_so_far
            acc = acc * g
            peaks.append(float(np.max(np.abs(acc))))
        secs.append(Section(num_dc * g, den.copy(), "z", sample_time_s))
    return secs, peaks


def internal_peak_gains(zero_upper, pole_upper, sample_time_s: float, arrangement: Arrangement) -> float:
    """Worst peak gain from the input to an intermediate output BEFORE scaling (unit DC
    sections): the quantity pairing and ordering keep small."""
    return _internal_peak(_pair_responses(zero_upper, pole_upper), arrangement)


def _pair_responses(zero_upper, pole_upper) -> np.ndarray:
    """``H_zi / H_pj`` ``[k, k, nf]`` of every (zero pair, pole pair) on the peak grid,
    each quadratic normalized to 1 at DC (computed once per arrangement search)."""
    zq, pq = pair_polynomials(zero_upper, pole_upper)
    vand = _powers(2)
    hz = (zq @ vand) / zq.sum(axis=1)[:, None]
    hp = (pq @ vand) / pq.sum(axis=1)[:, None]
    return hz[:, None, :] / hp[None, :, :]


def _internal_peak(ratio: np.ndarray, arrangement: Arrangement) -> float:
    acc = np.ones(ratio.shape[-1], complex)
    worst = 1.0
    for sec in arrangement.sections[:-1]:
        for i, j in sec:
            acc = acc * ratio[i, j]
        worst = max(worst, float(np.max(np.abs(acc))))
    return worst


@functools.lru_cache(maxsize=32)
def _arrangement_list(k: int, per_section: int, limit: int) -> tuple[Arrangement, ...]:
    """The first ``limit`` of :func:`_arrangements` (they depend on the counts only: cached)."""
    return tuple(itertools.islice(_arrangements(k, per_section), limit))


def _arrangements(k: int, per_section: int):
    """Every pairing (zero pair -> pole pair), grouping into sections of ``per_section``
    pairs (the last may hold fewer), and section order."""
    seen = set()
    for perm in itertools.permutations(range(k)):
        pairs = [(perm[j], j) for j in range(k)]
        for order in itertools.permutations(range(k)):
            ordered = [pairs[o] for o in order]
            secs = tuple(tuple(sorted(ordered[m:m + per_section])) for m in range(0, k, per_section))
            if secs in seen:
                continue
            seen.add(secs)
            yield Arrangement(secs)


def arrange(zero_upper, pole_upper, gain: float, sample_time_s: float, pairs_per_section: int,
            score=None, score_top: int = 200, max_candidates: int = 5000) -> tuple[Arrangement, list[Section], dict]:
    """Choose pairing, grouping and order for sections of ``pairs_per_section`` pairs.

    ``score(sections) -> float`` (larger is better; e.g. the least requirement slack
    after float32 rounding) ranks the ``score_top`` candidates of smallest internal
    peak gain; ties (within 1e-3) and the
    no-score case go to the smallest internal peak gain.  Returns the arrangement,
    its L-infinity scaled sections and a summary dict.
    """
    k = len(zero_upper)
    if k == 0:
        raise ValidationError("arrange: no pairs")
    ratio = _pair_responses(zero_upper, pole_upper)
    cands = [(_internal_peak(ratio, arr), arr) for arr in _arrangement_list(k, pairs_per_section, max_candidates)]
    cands.sort(key=lambda c: c[0])
    best = None
    for peak, arr in cands[:score_top]:
        secs, peaks = sections_for(zero_upper, pole_upper, gain, sample_time_s, arr)
        s = score(secs) if score is not None else 0.0
        key = (round(s, 3), -peak)
        if best is None or key > best[0]:
            best = (key, arr, secs, peak, s)
        if score is None:
            break
    assert best is not None           # the loop ran at least once (no pairs raised above)
    _, arr, secs, peak, s = best
    return arr, secs, {"internal_peak_gain_unscaled": peak, "score": s, "candidates": len(cands)}


# ------------------------------------------------------- word-length study
def _max_pole_radius(sections: list[Section]) -> float:
    return max((float(np.max(np.abs(s.poles()))) for s in sections if s.order > 0), default=0.0)


def word_length_report(req: Requirements, forms: dict[str, list[Section]], word_bits: int = 24,
                       fraction_bits: int | None = None, keep_dc_gain: bool = False) -> dict:
    """Stability and requirement slack of each implementation form after rounding.

    ``forms`` maps a form name (e.g. ``"direct"``, ``"fourth_order_sections"``,
    ``"biquads"``) to its sections.  For each form it reports, in double precision,
    after rounding to float32, and after rounding to fixed point with ``word_bits``-bit
    words (``fixed_<word_bits>``: per-vector best-precision ``Qm.n``, or one
    ``Q(word_bits-1-fraction_bits).fraction_bits`` for the whole form when
    ``fraction_bits`` is given), the largest pole radius, stability, the least
    requirement slack, whether every row passes (by
    :func:`workbench.core.requirements.evaluate`), the failing rows and the change
    of the DC gain (dB).  ``keep_dc_gain`` re-normalizes each section's gain after
    rounding (:func:`round_sections`).  A format that cannot hold a coefficient is
    recorded (``passed`` False, ``error``), never raised: it is a finding, not bad input.
    """
    out: dict[str, dict] = {}
    fixed_label = f"fixed_{word_bits}bit"
    for name, secs in forms.items():
        entry: dict[str, dict[str, Any]] = {}
        fixed: str | FixedPointFormat
        if fraction_bits is None:
            fixed = "fixed"
        else:
            fixed = FixedPointFormat(word_bits - 1 - int(fraction_bits), int(fraction_bits))
        dc = Filter(secs).dc_gain()
        for label, fmt in (("double", None), ("float32", "float32"), (fixed_label, fixed)):
            try:
                rs = secs if fmt is None else round_sections(secs, fmt, word_bits, keep_dc_gain)
                if label == fixed_label:
                    formats = fixed.name if isinstance(fixed, FixedPointFormat) else \
                        fixed_point_formats(secs, word_bits)
            except ValidationError as exc:
                entry[label] = {"passed": False, "error": str(exc), "failed_rows": []}
                continue
            rmax = _max_pole_radius(rs)
            item: dict[str, Any] = {"max_pole_radius": rmax, "stable": bool(rmax < 1.0)}
            with np.errstate(divide="ignore", invalid="ignore"):
                change = 20 * np.log10(abs(Filter(rs).dc_gain() / dc))
            item["dc_gain_change_db"] = float(change) if np.isfinite(change) else None
            if label == fixed_label:
                item["formats"] = formats
                if isinstance(fixed, FixedPointFormat):
                    peak = max(float(np.max(np.abs(np.concatenate([s.num, s.den])))) for s in secs)
                    item["saturated"] = bool(peak >= 2.0 ** fixed.integer_bits)
            if rmax < 1.0:
                rep = evaluate(req, Filter(rs))
                item["min_slack"] = float(min(r.slack for r in rep.rows))
                item["passed"] = bool(rep.passed)
                item["failed_rows"] = [f"{r.label} {r.bound_kind}" for r in rep.failed]
            else:
                item["passed"] = False
                item["failed_rows"] = ["unstable"]
            entry[label] = item
        out[name] = entry
    return out
