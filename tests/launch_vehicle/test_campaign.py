"""Whole-flight campaigns on Dask (issue 20): identical results whatever the workers, the chunks
or the cluster; resume after a kill; the output folder's rules.

The tests that start Dask clusters are marked slow: each worker process imports the
workbench (scipy, numba) before its first task, several seconds on a loaded machine."""

import json
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from workbench.core.errors import OutputError
from workbench.launch_vehicle.campaign import BLOCK_CASES, local_cluster, parse_times, run_campaign
from workbench.launch_vehicle.dispersions import DispersionSpec, case_factors

ROOT = Path(__file__).resolve().parents[2]
TRAJ = ROOT / "models" / "vehicles" / "large_booster_seed000_trajectory.toml"
TIMES = parse_times("8:120:56")            # 8, 64, 120 s
CASES = 70                                 # two blocks, the second one partial


@pytest.fixture(scope="module")
def client2():
    from distributed import Client

    cluster = local_cluster(2)
    client = Client(cluster)
    yield client
    client.close()
    cluster.close()


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The campaign on a LocalCluster of one worker, one chunk per flight time."""
    out = tmp_path_factory.mktemp("one") / "out"
    res = run_campaign(TRAJ, TIMES, CASES, out, workers=1, chunk_cases=100)
    return out, res


def _table(out):
    return pq.read_table(out / "margins.parquet")


def test_case_factors_depend_on_seed_and_case_only():
    spec = DispersionSpec(delay_added_s=(0.0, 0.01))
    whole = case_factors(spec, 4, 2, 7, np.arange(12))
    part = case_factors(spec, 4, 2, 7, [9, 3])
    for k, v in whole.items():
        assert np.array_equal(v[[9, 3]], part[k]), k
        assert np.all(v[0] == (0.0 if k == "delay_added_s" else 1.0)), k      # case 0: nominal
    assert not np.array_equal(case_factors(spec, 4, 2, 8, [3])["Kp"], part["Kp"][1:])


def test_parse_times():
    assert parse_times("0:120:1").size == 121 and parse_times("0:120:1")[-1] == 120.0
    assert parse_times("8:120:56").tolist() == [8.0, 64.0, 120.0]
    assert parse_times("8,72.5").tolist() == [8.0, 72.5]


def test_chunks_of_any_size_give_the_same_rows():
    """In process, no Dask: the rows of a case do not depend on the chunk it is computed in."""
    from workbench.launch_vehicle.autopilot import PDAutopilot
    from workbench.launch_vehicle.campaign import chunk_margins
    from workbench.launch_vehicle.margins import Criteria
    from workbench.launch_vehicle.vehicle import read_vehicle

    ft = read_vehicle(TRAJ).at(64.0)
    ap, crit, spec = PDAutopilot.from_flight_time(ft), Criteria.from_mapping(ft.criteria), DispersionSpec()
    whole = chunk_margins(ft, ap, crit, spec, 3, 0, 2 * BLOCK_CASES)
    second = chunk_margins(ft, ap, crit, spec, 3, BLOCK_CASES, BLOCK_CASES + 7)
    for k, v in second.items():
        assert np.array_equal(v, whole[k][BLOCK_CASES:BLOCK_CASES + 7], equal_nan=v.dtype.kind == "f"), k


@pytest.mark.slow
def test_the_local_cluster_keeps_glibcs_malloc_and_one_blas_thread(client2):
    """Dask's nanny sets MALLOC_TRIM_THRESHOLD_=65536 (48-58 % slower campaigns, bench_campaign.py --dask-malloc);
    the campaign's cluster removes it and keeps one thread per worker."""
    def worker_env():
        from threadpoolctl import threadpool_info

        return os.environ.get("MALLOC_TRIM_THRESHOLD_"), os.environ.get("OPENBLAS_NUM_THREADS"), \
            [i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"]

    seen = client2.run(worker_env)
    assert len(seen) == 2
    for trim, threads, blas in seen.values():
        assert trim is None and threads == "1" and set(blas) == {1}


@pytest.mark.slow
def test_two_workers_equal_one_worker_bit_for_bit(reference, client2, tmp_path):
    out1, res1 = reference
    res2 = run_campaign(TRAJ, TIMES, CASES, tmp_path / "two", client=client2, chunk_cases=BLOCK_CASES)
    a, b = _table(out1), _table(tmp_path / "two")
    assert a.num_rows == len(TIMES) * CASES and a.equals(b)
    assert res2.computed_chunks == 2 * len(TIMES) and res1.computed_chunks == len(TIMES)
    cols = set(a.column_names)
    assert {"flight_time_s", "case", "closed_loop_stable", "aero_gain_margin", "rigid_gain_margin",
            "rigid_phase_margin", "delay_margin", "bending_1_margin", "slosh_LOX_margin"} <= cols
    assert a.column("case").to_pylist()[:3] == [0, 1, 2]
    s1 = json.loads((out1 / "summary.json").read_text())
    s2 = json.loads((tmp_path / "two" / "summary.json").read_text())
    s1.pop("chunks"), s2.pop("chunks")
    assert s1 == s2
    m = s1["margins"]["rigid_phase_margin"]
    assert len(m["p1"]) == len(TIMES) and m["required"] == 30.0 and "perturbation" in m["worst"]
    assert (out1 / "worst_cases.csv").read_text().startswith("margin,flight_time_s,case,value")


@pytest.mark.slow
def test_case_zero_is_the_nominal_vehicle(reference):
    """Case 0 at a tabulated time is the frozen-file vehicle's analysis (to rounding: batched)."""
    from workbench.launch_vehicle.dispersions import vehicle_margins
    from workbench.launch_vehicle.vehicle import read_vehicle

    out, _ = reference
    t = _table(out)
    row = [i for i, (f, c) in enumerate(zip(t.column("flight_time_s").to_pylist(), t.column("case").to_pylist(),
                                            strict=True)) if f == 120.0 and c == 0][0]
    res = vehicle_margins(read_vehicle(TRAJ).time("booster_burnout"))[0]
    assert t.column("rigid_phase_margin")[row].as_py() == pytest.approx(
        res.margins["rigid_phase_margin"]["value"], rel=1e-9)
    assert t.column("closed_loop_stable")[row].as_py() == res.closed_loop_stable


@pytest.mark.slow
def test_kill_and_resume(reference, client2, tmp_path):
    out = tmp_path / "resumed"
    seen = []

    def stop_after_two(event):
        seen.append(event["chunks_done"])
        if event["chunks_done"] >= 2:
            raise KeyboardInterrupt
    with pytest.raises(KeyboardInterrupt):
        run_campaign(TRAJ, TIMES, CASES, out, client=client2, chunk_cases=BLOCK_CASES, progress=stop_after_two)
    assert not (out / "margins.parquet").exists()
    finished = sorted(p.name for p in (out / "chunks").glob("*.parquet"))
    assert len(finished) >= 2
    manifest = json.loads((out / ".workbench-manifest.json").read_text())
    assert all(f"chunks/{n}" in manifest["files"] for n in finished)
    events = []
    res = run_campaign(TRAJ, TIMES, CASES, out, client=client2, chunk_cases=BLOCK_CASES, progress=events.append)
    assert res.reused_chunks == len(finished) and res.computed_chunks == 2 * len(TIMES) - len(finished)
    assert events[0]["reused"] == len(finished)
    assert _table(out).equals(_table(reference[0]))
    again = run_campaign(TRAJ, TIMES, CASES, out, client=client2, chunk_cases=BLOCK_CASES)
    assert again.reused_chunks == 2 * len(TIMES) and again.computed_chunks == 0


@pytest.mark.slow
def test_criteria_overrides_change_the_verdicts_not_the_margins(reference, client2, tmp_path):
    """``criteria=``: every time judges by the file's criteria with the overrides on top (a study's
    ``[criteria]``); the margins are the same numbers, the requirement and the fractions meeting it
    follow the override, and the run is a different one (its chunks are not reused)."""
    out1, _ = reference
    out = tmp_path / "over"
    res = run_campaign(TRAJ, TIMES, CASES, out, client=client2, chunk_cases=BLOCK_CASES,
                       criteria={"rigid_phase_margin_deg": 34.0})
    assert res.reused_chunks == 0
    a, b = _table(out1), _table(out)
    assert a.column("rigid_phase_margin").equals(b.column("rigid_phase_margin"))
    m0 = json.loads((out1 / "summary.json").read_text())["margins"]["rigid_phase_margin"]
    m1 = res.to_dict()["margins"]["rigid_phase_margin"]
    assert m0["required"] == 30.0 and m1["required"] == 34.0
    pm = np.asarray(b.column("rigid_phase_margin").to_pylist(), float)
    t = np.asarray(b.column("flight_time_s").to_pylist(), float)
    for k, time_s in enumerate(TIMES):
        at = pm[t == time_s]
        assert m1["fraction_passed"][k] == pytest.approx(np.mean(at >= 34.0))
        assert m0["fraction_passed"][k] == pytest.approx(np.mean(at >= 30.0))
    assert min(m1["fraction_passed"]) < min(m0["fraction_passed"])
    assert json.loads((out / "campaign.json").read_text())["criteria"] == {"rigid_phase_margin_deg": 34.0}


def test_bad_criteria_overrides_are_one_line(tmp_path):
    from workbench.core.errors import InputFileError

    with pytest.raises(InputFileError, match=r"^run_campaign: criteria\.rigid_phase_margin_deg") as e:
        run_campaign(TRAJ, TIMES, 10, tmp_path / "out", workers=1, criteria={"rigid_phase_margin_deg": -3.0})
    assert "\n" not in str(e.value) and not (tmp_path / "out").exists()


def test_a_foreign_folder_is_refused(tmp_path):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("the user's\n")
    with pytest.raises(OutputError, match="did not write"):
        run_campaign(TRAJ, TIMES, CASES, out, workers=1)
    assert (out / "notes.txt").read_text() == "the user's\n"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
def test_a_separately_started_scheduler_and_worker_give_the_same(reference, tmp_path):
    port = _free_port()
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]),
           "DASK_CONFIG": str(ROOT / "docs" / "dask")}        # the README's worker configuration
    address = f"tcp://127.0.0.1:{port}"
    procs = []
    try:
        procs.append(subprocess.Popen([sys.executable, "-m", "dask", "scheduler", "--host", "127.0.0.1", "--port",
                                       str(port), "--no-dashboard"], env=env, cwd=tmp_path,
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        procs.append(subprocess.Popen([sys.executable, "-m", "dask", "worker", address, "--nthreads", "1",
                                       "--nworkers", "1", "--no-dashboard", "--host", "127.0.0.1"], env=env,
                                      cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        from distributed import Client

        deadline = time.monotonic() + 120
        while True:
            try:
                with Client(address, timeout=5) as c:
                    c.wait_for_workers(1, timeout=60)
                    env_seen = list(c.run(lambda: (os.environ.get("MALLOC_TRIM_THRESHOLD_"),
                                                   os.environ.get("OPENBLAS_NUM_THREADS"))).values())
                break
            except (OSError, TimeoutError):
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.5)
        assert env_seen == [(None, "1")]
        run_campaign(TRAJ, TIMES, CASES, tmp_path / "remote", scheduler=address, chunk_cases=BLOCK_CASES)
        assert _table(tmp_path / "remote").equals(_table(reference[0]))
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                p.kill()


def test_the_figures_of_a_summary(tmp_path):
    from workbench.figures.campaign import campaign_figures

    t = [8.0, 64.0, 120.0]
    summary = {"flight_time_s": t, "cases": 10, "closed_loop": {"unstable_fraction": [0.0, 0.1, 0.0],
                                                                "passed_fraction": [1.0, 0.8, 0.9]},
               "margins": {"rigid_phase_margin": {"unit": "deg", "required": 30.0, "nominal": [50.0, 37.0, 49.0],
                                                  "min": [45.0, 32.0, None], "p1": [45.5, 32.5, 44.0],
                                                  "p99": [55.0, 42.0, 55.0]}}}
    paths = campaign_figures(summary, tmp_path)
    assert [p.name for p in paths] == ["margin_rigid_phase_margin.png", "unstable_fraction.png"]
    assert all(p.stat().st_size > 1000 for p in paths)


def test_a_numerical_fault_on_a_worker_names_the_file_and_flight_time(qz_fails, tmp_path):
    """A QZ failure inside a task (extreme parameters) is one InputFileError naming the vehicle file,
    the flight time and the cases, not a bare error from a worker (in-process workers, so that the
    patched LAPACK reaches them)."""
    from distributed import Client, LocalCluster

    from workbench.core.errors import InputFileError

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None,
                      silence_logs=40) as cluster, Client(cluster) as client:
        with pytest.raises(InputFileError) as info:
            run_campaign(TRAJ, [64.0], 10, tmp_path / "out", client=client)
    msg = str(info.value)
    assert msg.startswith(f"{TRAJ}: flight_time_s 64 (cases 0 to 9): the plant's zeros cannot be computed"), msg
