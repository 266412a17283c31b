"""The number-of-sections study (seed 001, sections III.B-C).

Seed 001, III.C and Fig. 6: the lag a path's filter adds at the rigid-body
crossover falls toward the Bode limit of its envelope as sections are added;
"the number of filter sections required can be frozen when the addition of
one more section does not improve the phase lag significantly".  Here:

* :func:`section_study` designs every path with ``N = 1 ... max_sections``
  sections, NESTED: the ``N`` design starts (among others) from the ``N - 1``
  design plus one section, and is never worse than it (an inactive section is
  the fallback), so the lag is non-increasing in ``N``.  A path whose rule has
  not frozen ``N`` by ``max_sections`` (its last section still gains at least
  ``min_improvement_deg``) is continued alone, ``N + 1, N + 2, ...``, until the
  rule freezes or ``extend_to`` is reached (the seed's conclusion: "A priori
  knowledge of the number of filter sections in a sensor path is not
  required"); a path still gaining at the cap is flagged (:attr:`SectionStudy.capped`);
* :func:`choose_sections` is the rule: the smallest feasible ``N`` within the
  acceptable lag (:class:`LagBudget`: the Bode limit plus max(15 %, 0.5 deg), the
  seed's "tradeoff ... between the computational load and an acceptable phase
  lag") at which one more section improves the lag by less than
  ``min_improvement_deg``, and so does every further block of sections on
  average (robust to plateaus); a path not yet within the budget is extended
  (up to ``extend_to``) and, if it never gets there, N is where sections stop
  paying, with a note.

The margins with the designed filters: :mod:`workbench.notch.verify`.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from workbench.core.errors import ValidationError
from workbench.io.atomic import atomic_write_json, atomic_write_text
from workbench.io.limits import MAX_SECTIONS
from workbench.io.numbers import finite_or_none as num
from workbench.notch.design import _check_method, _parallel_map, _parallel_workers, _report_to_parent, design_pool
from workbench.notch.envelope import PathEnvelope, digital_floor_deg, path_envelopes
from workbench.notch.result import NotchDesign, PathDesign
from workbench.notch.spec import NotchSpec

__all__ = ["LagBudget", "SectionStudy", "section_study", "DEFAULT_EXTEND_TO", "BELOW_BODE_TOLERANCE_DEG",
           "choose_sections"]


@dataclass(frozen=True)
class LagBudget:
    """The acceptable lag at the crossover: the Bode limit plus ``max(excess_percent % of it, excess_deg)``.

    Seed 001 (III.C and the conclusion): the number of sections "can be selected
    based on a tradeoff study between the computational load and an acceptable
    phase lag", with the Bode limit "identifying the optimum number of filter
    sections" (the lag approaches it as sections are added, Fig. 6).  This is the
    acceptable lag; :func:`choose_sections` keeps adding sections until a path is
    within it, then freezes ``N`` where more sections stop paying.  The default,
    15 % or 0.5 deg whichever is larger, is the tolerance the notch issue asks of
    the designed filters.
    """

    excess_percent: float = 15.0
    excess_deg: float = 0.5

    def __post_init__(self):
        for name in ("excess_percent", "excess_deg"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v >= 0):
                raise ValidationError(f"lag budget: {name} must be a finite number >= 0, got {v!r}")

    def acceptable_deg(self, bode_limit_deg: float) -> float:
        """The largest acceptable lag (deg) for a path with this Bode limit (deg)."""
        b = float(bode_limit_deg)
        return b + max(self.excess_percent / 100.0 * abs(b), self.excess_deg)

    def to_dict(self) -> dict:
        return {"excess_percent": float(self.excess_percent), "excess_deg": float(self.excess_deg)}


def choose_sections(phase_lag_deg: Sequence[float], feasible: Sequence[bool] | None = None,
                    min_improvement_deg: float = 0.1, acceptable_deg: float | None = None) -> int:
    """The seed's rule (III.C), made robust to plateaus: freeze ``N`` when more sections stop paying.

    ``phase_lag_deg[k]`` is the lag with ``k + 1`` sections.  ``N`` SETTLES when,
    for every feasible ``M > N`` in the study, ``lag(N) - lag(M) <
    min_improvement_deg * (M - N)``: one more section gains less than
    ``min_improvement_deg``, and so does every further block of sections on
    average.  For a lag curve with shrinking gains this is the seed's "one more
    section does not improve the phase lag significantly" (``M = N + 1``
    decides); a plateau followed by a drop (the designer took two sections to use
    one more) does not stop it early.

    Without ``acceptable_deg`` the choice is the smallest feasible settled ``N``.
    With it (the acceptable lag of :class:`LagBudget`, deg) the choice is the
    smallest feasible settled ``N`` whose lag is at most ``acceptable_deg`` (the
    seed's tradeoff between sections and an acceptable lag); if no ``N`` studied
    is that good, the smallest feasible settled ``N`` as without it.  When no
    ``N`` qualifies, the largest ``N`` studied; when none is feasible, the largest
    ``N`` (the closest to feasible).
    """
    lags = [float(v) for v in phase_lag_deg]
    if not lags:
        raise ValidationError("choose_sections: no lags")
    if not (math.isfinite(min_improvement_deg) and min_improvement_deg >= 0):
        raise ValidationError(f"choose_sections: min_improvement_deg must be finite and >= 0, "
                              f"got {min_improvement_deg}")
    if acceptable_deg is not None and not math.isfinite(acceptable_deg):
        raise ValidationError(f"choose_sections: acceptable_deg must be finite, got {acceptable_deg}")
    ok = [True] * len(lags) if feasible is None else [bool(v) for v in feasible]

    def settled(k):
        later = [m for m in range(k + 1, len(lags)) if ok[m]]
        return ok[k] and bool(later) and all(lags[k] - lags[m] < min_improvement_deg * (m - k) for m in later)

    within = [k for k in range(len(lags)) if ok[k] and acceptable_deg is not None and lags[k] <= acceptable_deg]
    for k in within or range(len(lags) - 1):
        if settled(k):
            return k + 1
    return len(lags)


@dataclass
class SectionStudy:
    """Designs per path, ``designs[path][N - 1]`` for ``N = 1 ... len(designs[path])``, and the chosen ``N``.

    The lengths may differ between paths (ragged): every path is studied for
    ``N = 1 ... max_sections``, and a path whose rule had not frozen ``N`` there
    was continued up to at most ``extend_to`` sections.

    The result protocol: :attr:`passed`, :meth:`table`, :meth:`to_dict`, :meth:`save`.
    """

    designs: dict[str, list[PathDesign]]
    spec: NotchSpec
    min_improvement_deg: float = 0.1
    digital_floor_deg: dict[str, float] = field(default_factory=dict)   # per path, see notch_design
    extend_to: int | None = None       # the extension's cap (None: no extension)
    base_sections: int | None = None   # N = 1 ... base_sections for every path (None: the shortest path's)
    lag_budget: LagBudget | None = None   # the acceptable lag (None: the rule alone decides)

    @property
    def max_sections(self) -> int:
        """The ``N`` studied for every path (``1 ... max_sections``); extended paths have more."""
        return self.base_sections or min(len(v) for v in self.designs.values())

    @property
    def studied_sections(self) -> dict[str, int]:
        """Per path the largest ``N`` designed."""
        return {p: len(ds) for p, ds in self.designs.items()}

    @property
    def extended(self) -> dict[str, bool]:
        """Per path: was it continued beyond :attr:`max_sections`?"""
        base = self.max_sections
        return {p: len(ds) > base for p, ds in self.designs.items()}

    @property
    def acceptable_deg(self) -> dict[str, float]:
        """Per path the acceptable lag of :attr:`lag_budget` (deg); empty without a budget."""
        if self.lag_budget is None:
            return {}
        return {p: self.lag_budget.acceptable_deg(self.bode_limit_deg(p)) for p in self.designs}

    @property
    def budget_met(self) -> dict[str, bool]:
        """Per path: some feasible ``N`` studied is within the acceptable lag (empty without a budget)."""
        acc = self.acceptable_deg
        return {p: any(d.feasible and d.phase_lag_deg <= acc[p] for d in ds) for p, ds in self.designs.items()
                if p in acc}

    @property
    def chosen(self) -> dict[str, int]:
        """Per path the ``N`` picked by :func:`choose_sections` (with the path's acceptable lag)."""
        acc = self.acceptable_deg
        return {p: choose_sections([d.phase_lag_deg for d in ds], [d.feasible for d in ds], self.min_improvement_deg,
                                   acc.get(p))
                for p, ds in self.designs.items()}

    @property
    def capped(self) -> dict[str, bool]:
        """Per path: the rule did NOT freeze ``N`` inside the studied range.

        The chosen ``N`` is then the last one studied only because the study
        stopped there (one more section still gained at least
        ``min_improvement_deg``, the lag budget was reached only at the last ``N``,
        or the last design is the only feasible one): it is the cap, not the
        rule's answer.  Never true for a single-``N`` study.
        """
        chosen = self.chosen
        return {p: len(ds) > 1 and chosen[p] == len(ds) for p, ds in self.designs.items()}

    @property
    def passed(self) -> bool:
        """Every path's chosen design (:attr:`chosen`) meets its envelope.

        Whether ``N`` was frozen by the rule (:attr:`capped`) and the lag budget
        was reached (:attr:`budget_met`) are reported per path, not part of this.
        """
        chosen = self.chosen
        return all(ds[chosen[p] - 1].feasible for p, ds in self.designs.items())

    def bode_limit_deg(self, path: str) -> float:
        return self.designs[path][0].bode_limit_deg

    def design_at(self, n_sections: int | Mapping[str, int] | None = None) -> NotchDesign:
        """The :class:`NotchDesign` at one ``N`` for all paths, per-path ``N``, or (None) the chosen ones."""
        pick = self.chosen if n_sections is None else n_sections
        out = {}
        for p, ds in self.designs.items():
            n = pick[p] if isinstance(pick, Mapping) else int(pick)
            if not 1 <= n <= len(ds):
                raise ValidationError(f"design_at: path {p!r} was studied for N = 1..{len(ds)}, not {n}")
            out[p] = ds[n - 1]
        return NotchDesign(out, self.spec)

    def rows(self) -> list[dict]:
        """One row per path and studied ``N``; ``capped`` is the path's :attr:`capped` flag on each of its rows."""
        chosen, capped, acc = self.chosen, self.capped, self.acceptable_deg
        out = []
        for p, ds in self.designs.items():
            for d in ds:
                out.append({"path": p, "n_sections": d.n_sections, "phase_lag_deg": d.phase_lag_deg,
                            "bode_limit_deg": d.bode_limit_deg,
                            "digital_floor_deg": self.digital_floor_deg.get(p, math.nan),
                            "excess_lag_deg": d.excess_lag_deg,
                            "excess_percent": 100.0 * d.excess_lag_deg / d.bode_limit_deg if d.bode_limit_deg > 0
                            else math.nan, "feasible": d.feasible, "max_violation_db": d.max_violation_db,
                            "violation_frequency_hz": d.violation_frequency_hz,
                            "inactive_sections": d.inactive_sections, "chosen": d.n_sections == chosen[p],
                            "capped": capped[p], "acceptable_lag_deg": acc.get(p, math.nan)})
        return out

    def to_csv(self) -> str:
        rows = self.rows()
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        cols = list(rows[0]) if rows else []
        w.writerow(cols)
        for r in rows:
            w.writerow([f"{v:.6g}" if isinstance(v, float) else int(v) if isinstance(v, bool) else v
                        for v in (r[c] for c in cols)])
        return buf.getvalue()

    def to_dict(self) -> dict:
        """Per path the lags against ``N``, the chosen ``N`` and whether the rule froze it (JSON)."""
        chosen, capped, acc, met = self.chosen, self.capped, self.acceptable_deg, self.budget_met

        return {"crossover_hz": self.spec.crossover_hz, "min_improvement_deg": self.min_improvement_deg,
                "max_sections": self.max_sections, "extend_to": self.extend_to,
                "lag_budget": None if self.lag_budget is None else self.lag_budget.to_dict(),
                "passed": self.passed, "capped": any(capped.values()),
                "paths": [{"path": p, "n_sections_studied": len(ds), "extended": len(ds) > self.max_sections,
                           "chosen_n_sections": chosen[p], "capped": capped[p],
                           "bode_limit_deg": num(self.bode_limit_deg(p)),
                           "digital_floor_deg": num(self.digital_floor_deg.get(p, math.nan)),
                           "acceptable_lag_deg": num(acc.get(p, math.nan)), "lag_budget_met": met.get(p),
                           "phase_lag_deg": [num(d.phase_lag_deg) for d in ds],
                           "feasible": [bool(d.feasible) for d in ds]} for p, ds in self.designs.items()]}

    def notes(self) -> list[str]:
        """One line per path that was extended or whose N was not frozen by the rule (the table's footnotes)."""
        chosen, capped, base = self.chosen, self.capped, self.max_sections
        acc, met = self.acceptable_deg, self.budget_met
        out = []
        for p, ds in self.designs.items():
            if capped[p]:
                gain = ds[-2].phase_lag_deg - ds[-1].phase_lag_deg if len(ds) > 1 else math.nan
                out.append(f"{p}: N NOT FROZEN by the rule: N = {len(ds)} is the "
                           f"{'extension cap' if len(ds) > base else 'largest N studied'} (the last section still "
                           f"gains {gain:.3f} deg >= {self.min_improvement_deg:g}); chosen N = {chosen[p]} is the cap")
            elif len(ds) > base:
                alone = choose_sections([d.phase_lag_deg for d in ds], [d.feasible for d in ds],
                                        self.min_improvement_deg)
                if p in acc and alone < chosen[p]:
                    out.append(f"{p}: extended beyond N = {base} to N = {len(ds)}; more sections stop paying from "
                               f"N = {alone} ({ds[alone - 1].phase_lag_deg:.3f} deg), above its lag budget of "
                               f"{acc[p]:.3f} deg; within the budget the rule froze N = {chosen[p]}")
                else:
                    out.append(f"{p}: extended beyond N = {base} (still gaining there) to N = {len(ds)}; "
                               f"the rule froze N = {chosen[p]}")
            if p in met and not met[p]:
                best = min((d.phase_lag_deg for d in ds if d.feasible), default=math.nan)
                out.append(f"{p}: lag budget NOT reached: no N up to {len(ds)} is within {acc[p]:.3f} deg (best "
                           f"{best:.3f})" + ("" if capped[p] else f"; N = {chosen[p]} by the rule alone (more "
                                             f"sections gain < {self.min_improvement_deg:g} deg each)"))
            below = [d for d in ds if d.phase_lag_deg < d.bode_limit_deg - BELOW_BODE_TOLERANCE_DEG]
            if below:
                worst = min(below, key=lambda d: d.phase_lag_deg - d.bode_limit_deg)
                out.append(f"{p}: lag BELOW the Bode limit at N = {', '.join(str(d.n_sections) for d in below)} "
                           f"(by up to {worst.bode_limit_deg - worst.phase_lag_deg:.3f} deg): phase lead bought "
                           f"with passband attenuation below the crossover, not a better filter "
                           f"(see NotchSpec.passband_ripple_db)")
        return out

    def table(self) -> str:
        """Phase lag against the number of sections per path, with the chosen N."""
        paths = list(self.designs)
        capped = self.capped
        budget = "" if self.lag_budget is None else "within the lag budget and "
        lines = [f"Phase lag (deg) at {self.spec.crossover_hz:g} Hz against the number of sections "
                 f"(* chosen: {budget}more sections gain < {self.min_improvement_deg:g} deg each; "
                 f"! envelope not met; + N not frozen by the rule: the cap)",
                 f"{'N':>3}" + "".join(f"{p + ('+' if capped[p] else ''):>11}" for p in paths)]
        chosen = self.chosen
        for n in range(1, max(self.studied_sections.values()) + 1):
            cells = []
            for p in paths:
                ds = self.designs[p]
                if n > len(ds):
                    cells.append(f"{'':>11}")
                    continue
                d = ds[n - 1]
                mark = ("*" if chosen[p] == n else " ") + (" " if d.feasible else "!")
                cells.append(f"{d.phase_lag_deg:>9.3f}{mark}")
            lines.append(f"{n:>3}" + "".join(cells))
        lines.append("Bode" + "".join(f"{self.bode_limit_deg(p):>10.3f} " for p in paths)[1:])
        if self.digital_floor_deg:
            lines.append("dig." + "".join(f"{self.digital_floor_deg.get(p, math.nan):>10.3f} " for p in paths)[1:]
                         + "  (digital floor: the envelope met exactly, digital images below the analog split)")
        if self.lag_budget is not None:
            b = self.lag_budget
            lines.append("bud." + "".join(f"{self.acceptable_deg[p]:>10.3f} " for p in paths)[1:]
                         + f"  (lag budget: Bode + max({b.excess_percent:g} %, {b.excess_deg:g} deg))")
        lines += [f"  {note}" for note in self.notes()]
        return "\n".join(lines)

    def save(self, out_dir) -> list[Path]:
        """Write ``section_study.csv``, ``section_study.json`` and ``section_study.txt``."""
        out = Path(out_dir)
        atomic_write_text(out / "section_study.csv", self.to_csv())
        atomic_write_json(out / "section_study.json", self.to_dict())
        atomic_write_text(out / "section_study.txt", self.table() + "\n")
        return [out / "section_study.csv", out / "section_study.json", out / "section_study.txt"]


DEFAULT_EXTEND_TO = 16     # the extension's cap: twice the seed's Fig. 6 range
# A lag this far below the envelope's Bode limit is flagged: the limit assumes 0 dB below the
# structural band, and a design under it is buying lead with passband attenuation
# (the default 0.01 dB passband ripple is worth about 0.02 deg at most).
BELOW_BODE_TOLERANCE_DEG = 0.05


def section_study(envelopes, max_sections: int = 8, spec: NotchSpec | None = None, *,
                  outputs: Sequence[str] | None = None, min_improvement_deg: float = 0.1,
                  progress=None, beam_width: int = 2, extend_to: int | None = DEFAULT_EXTEND_TO,
                  lag_budget: LagBudget | None = LagBudget(), workers: int | None = None,
                  method: str = "compiled") -> SectionStudy:
    """Design every path with ``N = 1 ... max_sections`` sections, nested (seed 001, Fig. 6), extended
    where the rule has not frozen ``N``.

    ``envelopes``: an envelope set (``workbench.envelopes.design.EnvelopeResult``-like) or a
    list of :class:`PathEnvelope`.  The ``N`` designs start from the best
    ``beam_width`` feasible ``N - 1`` designs (:func:`workbench.notch.design.design_pool`),
    and the reported one is never worse than the best of them.

    Extension (seed 001, III.C: N is "frozen when the addition of one more section
    does not improve the phase lag significantly", and "A priori knowledge of the
    number of filter sections ... is not required"): a path whose
    :func:`choose_sections` picks the last ``N`` studied (one more section still
    gained ``min_improvement_deg`` or more) is continued alone with ``N + 1,
    N + 2, ...`` (same beam, warm starts from its best ``N - 1`` designs; the compiled designer's lean
    search there, see ``lean`` in :func:`workbench.notch.design.design_pool`) until
    the rule picks an ``N`` below the last one studied, or ``extend_to`` sections
    are reached; there :attr:`SectionStudy.capped` says the ``N`` was not frozen.
    ``extend_to`` None, 0 or ``max_sections``: no extension.

    ``lag_budget`` (:class:`LagBudget`, default Bode + max(15 %, 0.5 deg); None:
    none): the rule chooses the smallest settled ``N`` within the acceptable lag,
    so a path not yet within it is extended even where one section gains less
    than ``min_improvement_deg`` (until it is within and settled, or the cap).
    ``progress(path, design)`` is called after each design (e.g. to print; with
    ``workers`` > 1 from a thread of this process, as the workers report them).

    The paths are independent and run in ``workers`` forked processes (default
    ``min(2, cpu count)``; 1: in this process); each path's designs are the same
    whatever ``workers`` and the BLAS thread setting (one BLAS thread in every
    design, no wall-clock limits, seeded starts).  ``method`` (see
    :func:`workbench.notch.design.design_path`): ``"reference"`` is the designer
    before issue 18, run in this process (benchmark comparison).
    """
    _check_method(method)
    spec = spec or NotchSpec()
    if not (isinstance(max_sections, int) and not isinstance(max_sections, bool) and 1 <= max_sections <= MAX_SECTIONS):
        raise ValidationError(f"max_sections: must be an integer from 1 to {MAX_SECTIONS} "
                              f"(docs/formats/limits.md), got {str(max_sections)[:30]}")
    if extend_to is None or (isinstance(extend_to, int) and not isinstance(extend_to, bool) and extend_to == 0):
        cap = max_sections
    elif isinstance(extend_to, int) and not isinstance(extend_to, bool) and extend_to >= max_sections:
        cap = extend_to
    else:
        raise ValidationError(f"extend_to: must be 0/None (no extension) or an integer >= max_sections "
                              f"({max_sections}), got {extend_to!r}")
    envs: list[PathEnvelope] = list(envelopes) if isinstance(envelopes, (list, tuple)) else \
        path_envelopes(envelopes, spec.crossover_hz, outputs)
    min_improvement_deg = float(min_improvement_deg)
    if not (math.isfinite(min_improvement_deg) and min_improvement_deg >= 0):
        raise ValidationError(f"min_improvement_deg: must be finite and >= 0, got {min_improvement_deg}")
    if workers is not None and not (isinstance(workers, int) and not isinstance(workers, bool) and workers >= 1):
        raise ValidationError(f"workers: must be an integer >= 1, got {workers!r}")
    task = (max_sections, cap, spec, min_improvement_deg, beam_width, lag_budget, method)
    designs = {name: ds for name, ds in _run_paths(envs, task, workers, progress)}
    return SectionStudy(designs, spec, min_improvement_deg, {e.name: digital_floor_deg(e, spec) for e in envs},
                        cap if cap > max_sections else None, max_sections, lag_budget)


def _study_path(env: PathEnvelope, task, progress=None) -> list[PathDesign]:
    """One path's nested designs ``N = 1, 2, ...`` with its extension (see :func:`section_study`)."""
    max_sections, cap, spec, min_improvement_deg, beam_width, lag_budget, method = task
    ds: list[PathDesign] = []
    beam: list[PathDesign] = []
    n = 0
    while n < cap:
        n += 1
        if n > max_sections:
            acc = None if lag_budget is None else lag_budget.acceptable_deg(ds[0].bode_limit_deg)
            c = choose_sections([d.phase_lag_deg for d in ds], [d.feasible for d in ds], min_improvement_deg, acc)
            if c < len(ds) and (acc is None or ds[c - 1].phase_lag_deg <= acc):
                break              # frozen: the rule picks an N below the last one studied (within budget)
        pool = design_pool(env, n, spec, warm=beam, method=method, lean=n > max_sections and method == "compiled")
        ds.append(pool[0])
        beam = [d for d in pool if d.feasible][:beam_width] or pool[:1]
        if progress is not None:
            progress(env.name, pool[0])
    return ds


def _run_paths(envs, task, workers, progress):
    """``(name, designs)`` per path in ``envs`` order, in ``workers`` forked processes when > 1."""
    if task[-1] != "compiled" or _parallel_workers(workers, len(envs)) <= 1:
        return [(env.name, _study_path(env, task, progress)) for env in envs]
    out = _parallel_map(_study_path, [(env, task, None if progress is None else _report_to_parent) for env in envs],
                        workers, progress)
    return [(env.name, ds) for env, ds in zip(envs, out, strict=True)]
