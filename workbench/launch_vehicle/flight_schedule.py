"""A scheduled set of rate filters: one per flight-time segment, switched at stated times (issue 19).

One filter for the whole flight (:func:`~workbench.launch_vehicle.flight_design.design_for_flight`)
must give every flight time what it needs at once.  Where two times need changes of the response
that no one filter gives (:func:`~workbench.launch_vehicle.flight_dispersed.time_conflicts`: seed 000's
booster needs less gain near 0.76 Hz at max-q for its LOX slosh and a different change there at
liftoff for bending mode 1), a filter per segment of the flight can serve both.

:func:`design_schedule` keeps the whole-flight filter wherever it meets the acceptance rule and,
in every segment where it does not, designs that segment's own filter with the same loop
(``design_for_flight`` on the segment's analysed times and switch times) and adopts it only when
it passes its rows and every nominal margin there and is judged better on the segment's dispersed
vehicles: fewer unstable cases first, then fewer criteria missing the rule, then, with as many,
fewer points short in all.  (Where the whole-flight filter itself fails a nominal margin in a
segment, at a switch time, a segment design that passes is adopted: the nominal verdict comes
first.)  The judge is the true filtered loop of every dispersed case
(:meth:`~workbench.launch_vehicle.flight_dispersed.DispersedCheck.acceptance`), not the rate-path
scan.  Every filter of the set is verified on the nominal vehicle at every analysed time of its
segment *and at the switch times that bound it*, so that at each switch both the filter switched
from and the one switched to meet every margin.  What this does not analyse: the switching
transient itself (the filter state handed over at the switch; a flight implementation
initializes the new filter's state from the old one's output or cross-fades).
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field, replace
from pathlib import Path

from workbench.core.filters import Filter
from workbench.io.atomic import atomic_write_json, atomic_write_text
from workbench.launch_vehicle.flight_design import FlightDesign, design_for_flight
from workbench.launch_vehicle.flight_requirements import VehicleVerification, verify_on_vehicle
from workbench.launch_vehicle.vehicle import Vehicle

__all__ = ["Segment", "FilterSchedule", "segment_times", "design_schedule", "shortfalls"]


def shortfalls(acc: dict, fraction: float) -> dict:
    """``{time: {criterion: fraction meeting}}`` (the closed loop under ``"closed loop stable"``)
    -> ``{(time, criterion): percentage points short of the rule}`` for every criterion missing it
    (the closed loop: any unstable case)."""
    out = {}
    for t, items in acc.items():
        for name, frac in items.items():
            need = 1.0 if name == "closed loop stable" else fraction
            if frac < need:
                out[(t, name)] = 100 * (need - frac)
    return out


def _better(own: dict, whole: dict) -> bool:
    """Fewer unstable dispersed cases first; then fewer criteria missing the rule; then, with as
    many, fewer points short in all."""
    def unstable(d):
        return sum(v for (_, c), v in d.items() if c == "closed loop stable")
    if abs(unstable(own) - unstable(whole)) > 1e-9:
        return unstable(own) < unstable(whole)
    if len(own) != len(whole):
        return len(own) < len(whole)
    return sum(own.values()) < sum(whole.values()) - 1e-9


@dataclass(frozen=True)
class Segment:
    """One segment of the flight, ``start_s <= t < stop_s`` (s; the first starts at -inf, the last
    stops at +inf), and the filter flown there."""

    start_s: float
    stop_s: float
    filter: Filter
    source: str                                  # "whole-flight filter" or "segment design"
    verification: VehicleVerification            # the filter at the segment's times and its switch times
    short_whole: dict = field(default_factory=dict)   # (time, criterion) -> points short, whole-flight filter
    short_own: dict | None = None                # the same with the segment's own design (None: not designed)
    design: FlightDesign | None = None           # the segment's own design (adopted or not)
    reason: str = ""                             # the decision and what it rests on
    decision: str = ""                           # the decision alone (adopted or not, and by which rule)

    @property
    def span(self) -> str:
        lo = "start" if math.isinf(self.start_s) else f"{self.start_s:g} s"
        hi = "end" if math.isinf(self.stop_s) else f"{self.stop_s:g} s"
        return f"{lo} to {hi}"

    def to_dict(self) -> dict:
        """The segment as plain data (infinite bounds as None)."""
        def fin(x):
            return None if math.isinf(x) else x

        def short(d):
            return None if d is None else [{"time": t, "criterion": c, "points_short": v} for (t, c), v in d.items()]
        return {"start_s": fin(self.start_s), "stop_s": fin(self.stop_s), "source": self.source,
                "filter": self.filter.name, "order": self.filter.order, "passed": self.verification.passed,
                "times": [t.to_dict() for t in self.verification.times], "short_whole": short(self.short_whole),
                "short_own": short(self.short_own), "reason": self.reason,
                "decision": self.decision}


@dataclass(frozen=True)
class FilterSchedule:
    """The filters flown along the flight, switched at ``switch_times_s``.  The result protocol:
    :attr:`passed`, :meth:`table`, :meth:`to_dict`, :meth:`save`."""

    switch_times_s: tuple[float, ...]
    segments: tuple[Segment, ...]
    fraction: float = 0.99

    @property
    def adopted(self) -> bool:
        """A segment flies its own filter (otherwise the schedule is the whole-flight filter throughout)."""
        return any(s.source == "segment design" for s in self.segments)

    @property
    def passed(self) -> bool:
        """Every filter meets every margin at every analysed time of its segment and at its switch times."""
        return all(s.verification.passed for s in self.segments)

    def index_at(self, flight_time_s: float) -> int:
        """The segment flown at ``flight_time_s`` (at a switch time: the one switched to)."""
        return bisect.bisect_right(self.switch_times_s, float(flight_time_s))

    def filter_at(self, flight_time_s: float) -> Filter:
        """The rate filter flown at ``flight_time_s`` (s)."""
        return self.segments[self.index_at(flight_time_s)].filter

    def table(self) -> str:
        """One line a segment: its span, the filter's source and order, its nominal verdict, and the
        criteria missing the rule with the whole-flight filter and with its own design."""
        lines = [f"{'segment':<22} {'filter':<20} order  nominal  short (whole-flight -> own)"]
        for s in self.segments:
            own = "-" if s.short_own is None else str(len(s.short_own))
            verdict = "PASS" if s.verification.passed else "FAIL"
            lines.append(f"{s.span:<22} {s.source:<20} {s.filter.order:>5}  {verdict:<7}  "
                         f"{len(s.short_whole)} -> {own}")
        return "\n".join(lines)

    def to_dict(self) -> dict:
        """The schedule as plain data."""
        return {"switch_times_s": list(self.switch_times_s), "acceptance_fraction": self.fraction,
                "adopted": self.adopted, "passed": self.passed, "segments": [s.to_dict() for s in self.segments]}

    def save(self, folder) -> list[Path]:
        """Write ``schedule.json`` (:meth:`to_dict`), ``schedule.txt`` (:meth:`table`) and every
        segment's filter (``segment_K_filter.json``, docs/formats)."""
        from workbench.io.filter_json import write_filter

        d = Path(folder)
        d.mkdir(parents=True, exist_ok=True)
        atomic_write_json(d / "schedule.json", self.to_dict())
        atomic_write_text(d / "schedule.txt", self.table() + "\n")
        files = [d / "schedule.json", d / "schedule.txt"]
        for k, s in enumerate(self.segments):
            files.append(write_filter(s.filter, d / f"segment_{k}_filter.json"))
        return files


def segment_times(times, switch_times_s) -> list[list[tuple[str, float]]]:
    """The analysed ``times`` (label, s) of every segment, each with the switch times that bound it
    (labelled ``switch T s``): ``len(switch_times_s) + 1`` lists."""
    sw = [float(x) for x in switch_times_s]
    bounds = [-math.inf, *sw, math.inf]
    out = []
    for lo, hi in zip(bounds[:-1], bounds[1:], strict=True):
        seg = [(lab, float(t)) for lab, t in times if lo <= t < hi and t not in sw]
        seg += [(f"switch {x:.10g}s", x) for x in (lo, hi) if math.isfinite(x)]
        out.append(sorted(seg, key=lambda p: p[1]))
    return out


def design_schedule(vehicle: Vehicle, times, whole: FlightDesign, switch_times_s, *, check=None,
                    rows_check: bool = False, progress=None, **design_options) -> FilterSchedule:
    """The scheduled set (module docstring): the whole-flight filter ``whole`` in every segment where it
    meets the acceptance rule, a segment's own design where that is judged better.

    Parameters
    ----------
    vehicle : Vehicle
        A trajectory vehicle (switch times are flight times between its analysed ones).
    times : list of (label, s)
        The analysed times ``whole`` was designed to.
    whole : FlightDesign
        The whole-flight design.
    switch_times_s : sequence of float
        Strictly increasing switch times, s.
    check : DispersedCheck, optional
        The dispersed cases of the dispersed flight times; without it only the nominal verdict is
        known, and a segment is redesigned only where the whole-flight filter fails a nominal margin
        (at a switch time).
    rows_check : bool
        Give each segment design the check of its own dispersed times as its ``dispersed`` hook (rows
        from the dispersed vehicles, as the whole-flight design had).
    progress : callable, optional
        ``progress(message)`` per segment.
    **design_options
        Those of :func:`~workbench.launch_vehicle.flight_design.design_for_flight` (base, orders, ...).

    Returns
    -------
    FilterSchedule
    """
    sw = tuple(float(x) for x in switch_times_s)
    if any(b <= a for a, b in zip(sw[:-1], sw[1:], strict=True)):
        raise ValueError(f"switch times must increase strictly, got {list(sw)}")
    say = progress or (lambda msg: None)
    fraction = check.fraction if check is not None else 0.99
    bounds = [-math.inf, *sw, math.inf]
    # the whole-flight filter at every analysed time (its own verification) and at every switch time (once)
    at_switch = verify_on_vehicle(whole.filter, vehicle, [(f"switch {x:.10g}s", x) for x in sw]).times
    whole_at = {v.time_label: v for v in (*whole.verification.times, *at_switch)}
    segments = []
    for k, seg in enumerate(segment_times(times, sw)):
        lo, hi = bounds[k], bounds[k + 1]
        labels = [] if check is None else [lab for lab, t in check.flight_time_s.items() if lo <= t < hi]
        ver_whole = VehicleVerification(whole.filter.name, tuple(whole_at[lab] for lab, _ in seg), vehicle.name)
        short_whole = shortfalls(check.acceptance(whole.filter, labels), fraction) if labels else {}
        keep = Segment(lo, hi, whole.filter, "whole-flight filter", ver_whole, short_whole)
        nominal = ver_whole.passed
        if nominal and not short_whole:
            reason = ("no dispersed check" if check is None else "no dispersed flight time in this segment"
                      if not labels else "it meets the acceptance rule here")
            reason = f"{reason}: the whole-flight filter is kept"
            segments.append(replace(keep, reason=reason, decision=reason))
            say(f"segment {k}: kept")
            continue
        sub = check.only(labels) if check is not None and labels else None
        own = design_for_flight(vehicle, seg, dispersed=sub if rows_check else None,
                                name=f"{whole.filter.name}, segment {k}", **design_options)
        short_own = shortfalls(check.acceptance(own.filter, labels), fraction) if sub is not None else {}
        if not own.passed:
            win, why = False, "not adopted: its rows or its nominal margins fail"
        elif not nominal:
            win, why = True, ("adopted: the whole-flight filter fails a nominal margin here ("
                              + ", ".join(ver_whole.failed_times) + ") and the segment design passes")
        elif _better(short_own, short_whole):
            win, why = True, "adopted: better on the segment's dispersed vehicles"
        else:
            win, why = False, "not adopted: not better on the segment's dispersed vehicles"
        reason = _reason(own, short_own, short_whole, why)
        say(f"segment {k}: {why}")
        if win:
            segments.append(Segment(lo, hi, own.filter, "segment design", own.verification, short_whole, short_own,
                                    own, reason, why))
        else:
            segments.append(replace(keep, short_own=short_own, design=own, reason=reason, decision=why))
    return FilterSchedule(sw, tuple(segments), fraction)


def _reason(own: FlightDesign, short_own: dict, short_whole: dict, why: str) -> str:
    def names(d):
        return ", ".join(f"{c} at {t} ({v:.1f} points)" for (t, c), v in d.items()) or "none"
    text = (f"the whole-flight filter misses the rule on {len(short_whole)} criteria here ({names(short_whole)}); "
            f"the segment's own design (order {own.design.order}, {len(own.rounds)} rounds, rows and nominal "
            f"margins {'PASS' if own.passed else 'FAIL'}) on {len(short_own)} ({names(short_own)})")
    worse = [f"{c} at {t} ({v:.1f} points short, {short_whole.get((t, c), 0.0):.1f} before)"
             for (t, c), v in short_own.items() if v > short_whole.get((t, c), 0.0) + 1e-9]
    if worse:
        text += "; worse with it: " + ", ".join(worse)
    return text + "; " + why
