"""The checked table of a vehicle file (:mod:`workbench.launch_vehicle.vehicle`): numbers with their
limits, damping ratios, booleans and name -> number maps, each fault one line naming the file and
the dotted key.  Package-internal."""

from __future__ import annotations

import math

from workbench.io._toml import TomlTable

TEXT_KEYS = ("notes", "source", "description")   # free text allowed in every table


class VehicleTable(TomlTable):
    """A vehicle-file table with the file and dotted place, for checked access."""

    FREE_KEYS = frozenset(TEXT_KEYS)

    def number(self, k: str, default=..., *, lo=None, hi=None, lo_open=False, hi_open=False) -> float:
        v = self.raw(k, default)
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise self.error(k, f"must be a number, got {v!r}")
        v = float(v)
        if not math.isfinite(v):
            raise self.error(k, f"must be finite, got {v}")
        if lo is not None and (v < lo or (lo_open and v == lo)):
            raise self.error(k, f"must be {'>' if lo_open else '>='} {lo:g}, got {v:g}")
        if hi is not None and (v > hi or (hi_open and v == hi)):
            raise self.error(k, f"must be {'<' if hi_open else '<='} {hi:g}, got {v:g}")
        return v

    def positive(self, k: str, default=...) -> float:
        return self.number(k, default, lo=0.0, lo_open=True)

    def damping(self, k: str, default=...) -> float:
        v = self.raw(k, default)
        if isinstance(v, (int, float)) and not isinstance(v, bool) and not (0.0 <= v < 1.0):
            raise self.error(k, f"must be in [0, 1), got {v:g}")
        return self.number(k, default)

    def boolean(self, k: str, default=...) -> bool:
        v = self.raw(k, default)
        if not isinstance(v, bool):
            raise self.error(k, f"must be true or false, got {v!r}")
        return v

    def number_map(self, k: str, names, default=..., *, complete: bool, what: str) -> dict:
        """A table of ``name = number`` whose names must be in ``names`` (all of them if ``complete``)."""
        t = self.sub(k, default)
        out = {}
        for name, _ in t.data.items():
            if name not in names:
                raise t.error(name, f"no {what} named {name!r} (have {', '.join(names) or 'none'})")
            out[name] = t.number(name)
        if complete:
            missing = [n for n in names if n not in out]
            if missing:
                raise t.error(missing[0], f"missing key (every {what} needs a value)")
        return out
