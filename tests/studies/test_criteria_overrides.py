"""A launch-vehicle study's ``[criteria]`` reach every verdict it gives (issue 19): the margins at
the named times, the dispersions, the whole-flight design's verification and its campaign judge
by the vehicle file's criteria with the study's on top, so one margin has one verdict.

Slow (``-m slow``): a reduced copy of the shipped seed-000 study (6 analysed times, one order,
2 design rounds, 100 dispersed cases, a 20-case campaign, no schedule), about a minute."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import pytest

from workbench.cli.main import main

ROOT = Path(__file__).resolve().parents[2]
NAMED = {"liftoff": 8, "max_q": 72, "booster_burnout": 120}


def _reduced_study(tmp_path: Path, required_deg: float) -> Path:
    src = (ROOT / "models" / "studies" / "launch_vehicle_seed000.toml").read_text(encoding="utf-8")
    models = ROOT / "models"
    swaps = [("../vehicles/", f"{models / 'vehicles'}/"), ("../filters/", f"{models / 'filters'}/"),
             ("times = 20 ", "times = 6 "), ("orders = [8, 12]", "orders = [12]"),
             ("starts = 12\nmax_rounds = 8", "starts = 6\nmax_rounds = 2"),
             ("campaign_cases = 200", "campaign_cases = 20"),
             ("cases = 1000", "cases = 100"), ("switch_times_s = [36.0]", "switch_times_s = []"),
             ("[design]\norder = 8\nstarts = 12", "[design]\norder = 8\nstarts = 4")]
    for old, new in swaps:
        assert src.count(old) == 1, old
        src = src.replace(old, new)
    p = tmp_path / "study.toml"
    p.write_text(src + f"\n[criteria]\nrigid_phase_margin_deg = {required_deg}\n", encoding="utf-8")
    return p


@pytest.mark.slow
def test_a_criteria_override_reaches_every_verdict(tmp_path):
    out = tmp_path / "out"
    assert main(["run", str(_reduced_study(tmp_path, 31.0)), "-o", str(out), "--quiet"]) in (0, 1)
    assert "rigid_phase_margin_deg = 31</code>" in (out / "report.html").read_text(encoding="utf-8")
    with open(out / "summary.csv", newline="", encoding="utf-8") as fh:
        rows = {r["check"]: r for r in csv.DictReader(fh)}
    # every rigid phase margin the study judges (nominal at the named times, the dispersed worst
    # cases, the campaign's worst) is held to the study's 31 deg, not the file's 30
    pm = {k: r for k, r in rows.items() if "rigid phase margin" in k and r["unit"] == "deg"}
    kinds = {"whole-flight filter: rigid", "dispersed: worst rigid", "whole-flight campaign, dispersed: worst"}
    assert all(any(k in name for name in pm) for k in kinds), sorted(pm)
    for name, r in pm.items():
        assert float(r["bound"]) == 31.0, name
        assert math.isclose(float(r["slack"]), float(r["value"]) - 31.0, abs_tol=1e-9), name
    # the design's own verification at the named times agrees with the margin rows there: its
    # least slack is the least of that time's margins in dB and deg, the delay margin aside (so the
    # verification judged by 31 deg too)
    for label, t in NAMED.items():
        least = float(rows[f"whole flight, {label} ({t} s): least margin slack"]["value"])
        own = [float(r["slack"]) for k, r in rows.items()
               if k.startswith(f"{label}, whole-flight filter: ") and r["unit"] in ("dB", "deg")]
        assert len(own) >= 8 and least == pytest.approx(min(own), abs=1e-3), label
