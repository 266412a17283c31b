"""Every figure a document quotes from a computation is checked against that computation.

A quoted figure names its source in an HTML comment right after it (invisible when the
Markdown is rendered), e.g. in the README::

    3.23 dB<!-- lv: liftoff, Eq. 9 filter: bending_2 margin -->

The number just before the comment (a unit in between is allowed) must equal the source's
value rounded to the decimals printed.  Sources:

``lv: ROW``
    the value of the summary row named ``ROW`` of the shipped launch-vehicle study
    (``models/studies/launch_vehicle_seed000.toml``), from the one run per test session
    that the end-to-end study test also checks (``launch_vehicle_study_run`` in
    ``tests/conftest.py``);
``lv-margin: TIME | FILTER | NAME``
    from the same run, the margin of mode ``NAME`` (or the margin ``NAME``, e.g.
    ``aero_gain_margin``) at flight time ``TIME`` with rate filter ``FILTER``
    (``Eq. 9 filter``, ``Table 1 filter``; ``none`` for the loop without a filter);
``sct-unfiltered: POINT LOOP gain|frequency``
    the shipped generic fighter's loop ``LOOP`` broken at ``POINT`` (``sensor`` or
    ``actuator``) without filters: its worst gain in the structural band (dB) or where
    it occurs (Hz) (``docs/sct.md``).  Cheap: a fast test.
``sct-cross: INPUT OUTPUT REF LO HI``
    the shipped generic fighter: how many dB the peak of INPUT -> OUTPUT lies below the
    peak of INPUT -> REF over LO..HI Hz, each peak the worst over the configurations
    (``docs/sct.md``).  Cheap: a fast test.
``lv-plant: TIME full|blend``
    the number of states of the seed-000 booster's plant at flight time ``TIME``, with
    every rate gyro, or with the autopilot's blended gyros merged into one
    (``docs/launch_vehicle.md``).  Cheap: a fast test.
``notch: KIND PATH [eroded PCT]``
    the generic fighter's constant-weight (1,1,1,1,1) envelope of sensor path ``PATH``
    (``docs/notch.md``): ``bode`` its Bode limit at 1 Hz, ``floor`` its digital floor,
    ``budget`` its lag budget (Bode limit + max(15 %, 0.5 deg)); with ``eroded PCT``, of
    the envelope eroded by +-PCT % in frequency.  Cheap (a few seconds): a fast test.

``lv2: ROW`` and ``lv2-peak: VEHICLE | TIME | MODE | loop|attitude|attitude-unfiltered``
    the second vehicle's study (``models/studies/launch_vehicle_medium_two_stage.toml``): a
    summary row of its run (slow), and a mode's peak without a rate filter (cheap); both checked
    in ``tests/studies/test_medium_two_stage_study.py`` (``docs/launch_vehicle_second.md``).

``disk: lv max_q alpha|frequency|gain|phase``
    the balanced disk margin of the seed-000 booster at max-q with the file's autopilot: alpha,
    where (Hz), the disk-based gain increase (dB) and phase margin (deg) (``docs/disk_margins.md``).
``disk: sct POINT LOOP alpha|frequency|gain|phase``
    the same of the shipped fighter with a 4th-order 3 Hz Butterworth in every sensor path:
    loop-at-a-time (``sensor``/``actuator`` and the channel) or multiloop (``input``/``output``
    ``all``).  Both cheap: a fast test.

The launch-vehicle figures need the study run (slow, in CI); the fast tests check that the
documents carry their markers, that every marker is well formed and names a known source,
and the ``notch:``, ``sct-unfiltered:`` and ``lv-plant:`` figures.  The statements the
README and ``docs/studies.md`` make about the same run in words (stable at every flight
time, the failures are margins) are asserted too, by
:func:`test_the_launch_vehicle_study_statements`.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
MARKER = re.compile(r"(-?\d+(?:\.\d+)?)\s*(?:dB|deg|s|Hz|%)?\s*<!--\s*([a-z][a-z0-9-]*):\s*(.*?)\s*-->")
ANY_MARKER = re.compile(r"<!--\s*(lv|lv-margin|lv-plant|lv2|lv2-peak|notch|sct-unfiltered|sct-cross|disk)\s*:")
SOURCES = ("lv", "lv-margin", "lv-plant", "lv2", "lv2-peak", "notch", "sct-unfiltered", "sct-cross", "disk")
# documents that quote run figures, and at least how many each must carry (so a lost
# marker, or a document that stopped being scanned, fails instead of passing vacuously)
EXPECTED = {"README.md": 6, "docs/studies.md": 4, "docs/notch.md": 30, "docs/sct.md": 3, "docs/launch_vehicle.md": 2,
            "docs/disk_margins.md": 12, "docs/launch_vehicle_second.md": 8,
            "docs/launch_vehicle_flight.md": 11}


def _documents() -> list[Path]:
    return [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]


def quoted_figures() -> list[tuple[str, int, str, str, str]]:
    """(document, line, printed number, source, key) of every marker in the documents."""
    out = []
    for doc in _documents():
        for k, line in enumerate(doc.read_text(encoding="utf-8").splitlines(), 1):
            for m in MARKER.finditer(line):
                out.append((str(doc.relative_to(ROOT)), k, m.group(1), m.group(2), m.group(3)))
    return out


def _decimals(printed: str) -> int:
    return len(printed.split(".", 1)[1]) if "." in printed else 0


def assert_quoted(printed: str, value: float, where: str) -> None:
    """``printed`` is ``value`` rounded to the decimals printed (half a unit of the last digit)."""
    assert value is not None and np.isfinite(value), f"{where}: the source has no finite value ({value})"
    half = 0.5 * 10.0 ** -_decimals(printed)
    assert abs(float(printed) - value) <= half + 1e-9 * max(1.0, abs(value)), \
        f"{where}: the document says {printed}, the computation gives {value:.6g}"


# ------------------------------------------------------------------ fast
def test_the_documents_carry_their_figure_markers():
    figs = quoted_figures()
    counts = {doc: sum(1 for f in figs if f[0] == doc) for doc in EXPECTED}
    for doc, least in EXPECTED.items():
        assert counts[doc] >= least, f"{doc}: {counts[doc]} quoted-figure markers, expected at least {least}"
    # every marker-like comment is parsed (a number must stand right before it)
    for doc in _documents():
        text = doc.read_text(encoding="utf-8")
        n_any = len(ANY_MARKER.findall(text))
        n_parsed = sum(1 for f in figs if f[0] == str(doc.relative_to(ROOT)))
        assert n_any == n_parsed, f"{doc}: {n_any - n_parsed} figure marker(s) without a number right before them"
    assert {f[3] for f in figs} <= set(SOURCES), {f[3] for f in figs}


def test_the_markers_find_the_number_before_them():
    """The parser itself, on a made-up line: it cannot pass by matching nothing."""
    line = "gives 3.23 dB<!-- lv: a b --> and -0.5<!-- notch: bode q --> and 12 deg<!--lv-margin: x | y | z-->"
    got = [(m.group(1), m.group(2), m.group(3)) for m in MARKER.finditer(line)]
    assert got == [("3.23", "lv", "a b"), ("-0.5", "notch", "bode q"), ("12", "lv-margin", "x | y | z")]
    assert_quoted("3.23", 3.2251, "x")
    with pytest.raises(AssertionError):
        assert_quoted("3.23", 3.2351, "x")
    with pytest.raises(AssertionError):
        assert_quoted("0.720", 0.7206, "x")


@pytest.fixture(scope="module")
def fighter_envelopes():
    from workbench.envelopes.design import EnvelopeProblem, weighted_envelopes
    from workbench.io.resources import data_path
    from workbench.io.sct_hdf5 import read_sct
    from workbench.notch.design import NotchSpec, path_envelopes

    data = read_sct(data_path("generic_fighter_sct.h5"))
    env = weighted_envelopes(EnvelopeProblem.from_sct(data), [1.0] * len(data.outputs))
    spec = NotchSpec()
    return {e.name: e for e in path_envelopes(env, spec.crossover_hz, data.outputs)}, spec


def _notch_value(key: str, envelopes, spec) -> float:
    from workbench.notch.envelope import digital_floor_deg
    from workbench.notch.study import LagBudget

    words = key.split()
    kind, path = words[0], words[1]
    env = envelopes[path]
    if words[2:]:
        assert words[2] == "eroded" and len(words) == 4, key
        env = env.eroded(float(words[3]))
    if kind == "bode":
        return env.bode_limit_deg
    if kind == "floor":
        return digital_floor_deg(env, spec)
    if kind == "budget":
        return LagBudget(15.0, 0.5).acceptable_deg(env.bode_limit_deg)
    raise AssertionError(f"unknown notch figure {kind!r} in {key!r}")


def test_notch_figures_are_the_computed_envelope_limits(fighter_envelopes):
    envelopes, spec = fighter_envelopes
    figs = [f for f in quoted_figures() if f[3] == "notch"]
    assert len(figs) >= 30
    for doc, line, printed, _, key in figs:
        assert_quoted(printed, _notch_value(key, envelopes, spec), f"{doc}:{line} ({key})")


def test_sct_figures_are_the_unfiltered_margins():
    """docs/sct.md: "All 8 loops fail 8 dB; the worst is nz at +10.95 dB, 11.5 Hz, clean"."""
    from workbench.io.resources import data_path
    from workbench.io.sct_hdf5 import read_sct
    from workbench.sct.loop_at_a_time import check_gain_stabilization

    rows = check_gain_stabilization(read_sct(data_path("generic_fighter_sct.h5"))).rows
    assert len(rows) == 8 and all(r.status == "fail" for r in rows)
    worst = max(rows, key=lambda r: r.worst_gain_db)
    assert (worst.point, worst.loop, worst.configuration) == ("sensor", "nz", "clean")
    by_loop = {f"{r.point} {r.loop}": r for r in rows}
    figs = [f for f in quoted_figures() if f[3] == "sct-unfiltered"]
    assert len(figs) >= 2
    for doc, line, printed, _, key in figs:
        point, loop, what = key.split()
        r = by_loop[f"{point} {loop}"]
        value = {"gain": r.worst_gain_db, "frequency": r.frequency_hz}[what]
        assert_quoted(printed, value, f"{doc}:{line} ({key})")


def test_sct_cross_axis_peaks_are_the_data():
    from workbench.io.resources import data_path
    from workbench.io.sct_hdf5 import read_sct

    data = read_sct(data_path("generic_fighter_sct.h5"))
    mag = np.stack([np.abs(a) for a in data.plant.values()])           # [configuration, f, out, in]
    figs = [f for f in quoted_figures() if f[3] == "sct-cross"]
    assert figs
    for doc, line, printed, _, key in figs:
        inp, out, ref, lo, hi = key.split()
        band = (data.frequency_hz >= float(lo)) & (data.frequency_hz <= float(hi))
        j = data.inputs.index(inp)
        peak_db = {name: 20 * np.log10(mag[:, band, data.outputs.index(name), j].max()) for name in (out, ref)}
        assert_quoted(printed, peak_db[ref] - peak_db[out], f"{doc}:{line} ({key})")


def test_disk_margin_figures_are_computed():
    import scipy.signal

    from workbench.core.filters import Filter
    from workbench.io.resources import data_path, model_path
    from workbench.io.sct_hdf5 import read_sct
    from workbench.launch_vehicle.autopilot import PDAutopilot
    from workbench.launch_vehicle.disk import loop_disk_margins
    from workbench.launch_vehicle.dispersions import vehicle_margins
    from workbench.launch_vehicle.vehicle import read_vehicle
    from workbench.sct.disk import sct_disk_margins

    figs = [f for f in quoted_figures() if f[3] == "disk"]
    assert len(figs) >= 12
    ft = read_vehicle(model_path("vehicles/large_booster_seed000.toml")).time("max_q")
    res, loop, _ = vehicle_margins(ft, PDAutopilot.from_flight_time(ft))
    rows = {("lv", "max_q"): loop_disk_margins(loop, 0.0, stable=res.closed_loop_stable).rows[0]}
    data = read_sct(data_path("generic_fighter_sct.h5"))
    z, p, k = scipy.signal.butter(4, 2 * np.pi * 3.0, analog=True, output="zpk")
    filters = {o: Filter.from_zpk(z, p, k, "s", name=o) for o in data.outputs}
    for r in sct_disk_margins(data, 0.0, filters, multiloop=True).rows:
        rows[("sct", f"{r.point} {r.loop}")] = r
    for doc, line, printed, _, key in figs:
        words = key.split()
        r = rows[(words[0], " ".join(words[1:-1]))]
        value = {"alpha": r.alpha, "frequency": r.frequency_hz, "gain": r.gain_margin_db[1],
                 "phase": r.phase_margin_deg}[words[-1]]
        assert_quoted(printed, value, f"{doc}:{line} ({key})")


def test_plant_state_counts_are_the_model():
    from workbench.io.resources import model_path
    from workbench.launch_vehicle.autopilot import PDAutopilot
    from workbench.launch_vehicle.model import plant_matrices
    from workbench.launch_vehicle.vehicle import read_vehicle

    vehicle = read_vehicle(model_path("vehicles/large_booster_seed000.toml"))
    figs = [f for f in quoted_figures() if f[3] == "lv-plant"]
    assert len(figs) >= 2
    for doc, line, printed, _, key in figs:
        t, which = key.split()
        ft = vehicle.time(t)
        blend = PDAutopilot.from_flight_time(ft).rate_weights if which == "blend" else None
        assert which in ("full", "blend"), key
        assert_quoted(printed, plant_matrices(ft, rate_blend=blend).A.shape[0], f"{doc}:{line} ({key})")


# ------------------------------------------------------------------ slow: the study run
def _lv_value(source: str, key: str, outcome) -> float:
    if source == "lv":
        rows = {r.name: r for r in outcome.report.summary}
        assert key in rows, f"no summary row {key!r} (have e.g. {list(rows)[:3]})"
        return float(rows[key].value)
    t, filt, name = (s.strip() for s in key.split("|"))
    res = outcome.results["unfiltered"][t] if filt == "none" else outcome.results["filtered"][t][filt]
    modes = {m["name"]: m for m in res.modes}
    if name in modes:
        return modes[name]["margin"]
    return res.margins[name]["value"]


@pytest.mark.slow
def test_launch_vehicle_figures_are_the_study_run(launch_vehicle_study_run):
    _, outcome, _ = launch_vehicle_study_run
    figs = [f for f in quoted_figures() if f[3] in ("lv", "lv-margin")]
    assert len(figs) >= 8
    for doc, line, printed, source, key in figs:
        assert_quoted(printed, _lv_value(source, key, outcome), f"{doc}:{line} ({source}: {key})")


@pytest.mark.slow
def test_the_launch_vehicle_study_statements(launch_vehicle_study_run):
    """What README.md and docs/studies.md say in words about the same run."""
    rc, outcome, _ = launch_vehicle_study_run
    res, report = outcome.results, outcome.report
    # "It ends with FAIL rows"
    assert rc == 1 and report.failed
    # "without a bending filter it is unstable at liftoff and at burnout"
    assert {t for t, r in res["unfiltered"].items() if not r.closed_loop_stable} == {"liftoff", "booster_burnout"}
    # "Every nominal margin passes at every analysed time, with a stable closed loop" (issue 19)
    fl = res["flight"]
    assert fl.verification.passed and len(fl.verification.times) >= 20
    assert all(t.closed_loop_stable for t in fl.verification.times)
    for t, by_filter in res["filtered"].items():
        flown = by_filter[res["flight_name"]]          # the whole-flight filter, or the scheduled set
        assert flown.passed and flown.closed_loop_stable, t
    # "no dispersed case has an unstable closed loop"
    rows = {r.name: r for r in report.summary}
    for t in res["dispersions"]:
        assert rows[f"{t}, dispersed: closed-loop unstable cases"].value == 0
    # "all of them dispersed": no failing row is a nominal or design row
    for r in report.failed:
        assert "dispersed" in r.name, r.name
