"""The ``[flight]`` table of a launch-vehicle study: one bending filter for the whole flight.

Keys (docs/studies.md): ``times`` (at least this many analysed flight times, default 20),
``orders`` (even orders tried lowest first, ``auto``; default ``[8, 10, 12]``), ``starts``
(default 8), ``max_rounds`` (design-verify-cut rounds, default 8), ``rate_gain_db`` (the
flown filter's passband gain; default from the requirement set's passband rows),
``need_db`` / ``need_deg`` (slack a cut asks for), ``drop_phase_rows`` (base phase rows the
vehicle-derived ones replace), ``acceptance_fraction`` (of dispersed cases that must meet each
criterion, default 0.99), ``campaign_cases`` (cases of a whole-flight dispersion campaign with the
flown filter at every analysed time, on Dask: :func:`workbench.launch_vehicle.campaign.run_campaign`;
default 0, none; needs a trajectory vehicle), ``reach_gain_db`` / ``reach_phase_deg`` (half-ranges of the
constant changes of the flown filter's response scanned over the dispersed cases of every criterion
that misses the acceptance rule, five steps each: what one rate filter can reach,
:mod:`workbench.launch_vehicle.flight_dispersed`; default 2 dB, 20 deg; 0 turns the scan off),
``dispersed_rows`` (criteria whose least change meeting the rule, where it can alone, becomes rows of
the design after every round: a dispersed requirement; default none), ``switch_times_s`` (flight
times, s, strictly increasing, inside the trajectory, at which a scheduled set may switch filters:
:func:`workbench.launch_vehicle.flight_schedule.design_schedule`; default none, one filter).
See :mod:`workbench.launch_vehicle.flight_design`.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["FlightSettings", "parse_flight"]


@dataclass(frozen=True)
class FlightSettings:
    """The choices of the whole-flight filter design (``[flight]``)."""

    times: int = 20
    orders: tuple[int, ...] = (8, 10, 12)
    starts: int = 8
    max_rounds: int = 8
    rate_gain_db: float | None = None
    need_db: float = 0.2
    need_deg: float = 1.5
    drop_phase_rows: tuple[int, ...] = ()
    acceptance_fraction: float = 0.99
    campaign_cases: int = 0
    reach_gain_db: float = 2.0
    reach_phase_deg: float = 20.0
    dispersed_rows: tuple[str, ...] = ()
    switch_times_s: tuple[float, ...] = ()


def parse_flight(t, n_base_phase: int, max_order: int, max_starts: int, trajectory: bool = True,
                 modes: tuple[str, ...] | None = None, span_s: tuple[float, float] | None = None) -> FlightSettings:
    """``[flight]`` from a study table ``t`` (the study reader's checked table: ``integer``,
    ``number``, ``numbers``, ``indices``, ``has``, ``error``, ``finish``); ``modes``: the vehicle's
    slosh and bending mode names (a ``dispersed_rows`` entry must be one of them or a rigid-body
    criterion; None: any ``slosh_*`` or ``bending_*`` name); ``span_s``: the trajectory's first and last
    time, s (switch times must lie strictly inside)."""
    times = t.integer("times", 20, lo=1, hi=200)
    orders = tuple(int(o) for o in t.numbers("orders", (8.0, 10.0, 12.0), lo=2.0))
    for o in orders:
        if o != int(o) or int(o) % 2 or int(o) > max_order:
            raise t.error("orders", f"every order must be an even integer from 2 to {max_order}, got {o:g}")
    starts = t.integer("starts", 8, lo=1, hi=max_starts)
    rounds = t.integer("max_rounds", 8, lo=1, hi=50)
    gain = t.number("rate_gain_db", lo=-6.0, hi=6.0) if t.has("rate_gain_db") else None
    need_db = t.number("need_db", 0.2, lo=0.0, hi=6.0)
    need_deg = t.number("need_deg", 1.5, lo=0.0, hi=30.0)
    drop = t.indices("drop_phase_rows")
    for i in drop:
        if i >= n_base_phase:
            raise t.error("drop_phase_rows", f"the requirement set has phase rows 0..{n_base_phase - 1}, not {i}")
    frac = t.number("acceptance_fraction", 0.99, lo=0.0, hi=1.0)
    campaign = t.integer("campaign_cases", 0, lo=0, hi=1_000_000)
    if campaign and not trajectory:
        raise t.error("campaign_cases", "a campaign needs a trajectory vehicle file "
                      "(docs/formats/vehicle-trajectory.md)")
    reach_g = t.number("reach_gain_db", 2.0, lo=0.0, hi=12.0)
    reach_p = t.number("reach_phase_deg", 20.0, lo=0.0, hi=90.0)
    known = ("aero_gain_margin", "rigid_gain_margin", "rigid_phase_margin")
    d_rows = t.strings("dispersed_rows", ())
    for name in d_rows:
        if name in known:
            continue
        if modes is None and not name.startswith(("slosh_", "bending_")):
            raise t.error("dispersed_rows", f"{name!r} is not a criterion ({', '.join(known)}, or a mode name)")
        if modes is not None and name not in modes:
            raise t.error("dispersed_rows", f"{name!r} is not a criterion of this vehicle ({', '.join(known)}, "
                          f"or one of its modes: {', '.join(modes)})")
    if d_rows and not (reach_g > 0 and reach_p > 0):
        raise t.error("dispersed_rows", "needs the reach scan (reach_gain_db and reach_phase_deg > 0)")
    switch = () if t.raw("switch_times_s", None) == [] else t.numbers("switch_times_s", ())
    if switch:
        if not trajectory:
            raise t.error("switch_times_s", "a filter schedule needs a trajectory vehicle file "
                          "(docs/formats/vehicle-trajectory.md)")
        if any(b <= a for a, b in zip(switch[:-1], switch[1:], strict=True)):
            raise t.error("switch_times_s", f"must increase strictly, got {list(switch)}")
        if span_s is not None and not all(span_s[0] < x < span_s[1] for x in switch):
            raise t.error("switch_times_s", f"every switch time must lie inside the trajectory, "
                          f"{span_s[0]:g} to {span_s[1]:g} s, got {list(switch)}")
    t.finish()
    return FlightSettings(times, orders, starts, rounds, gain, need_db, need_deg, drop, frac, campaign, reach_g,
                          reach_p, tuple(d_rows), tuple(float(x) for x in switch))
