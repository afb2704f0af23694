"""Monte Carlo on a real 2-worker ``distributed.LocalCluster`` (issue 8 "Done means"):

* the same seed gives bit-identical results under the synchronous scheduler and the
  cluster (Parquet tables sorted by run id, wall time and worker excluded);
* a worker process killed in the middle of a study: the study completes and every run
  appears exactly once, all "ok", with the same numbers as the synchronous run;
* identify-many on the cluster (found through ``$DASK_SCHEDULER_ADDRESS``) writes each
  log's outputs from the worker.
"""

from __future__ import annotations

import os
import signal
import time

import numpy as np
import pytest

distributed = pytest.importorskip("distributed")
pq = pytest.importorskip("pyarrow.parquet")

from auvsid.parallel import Study, identify_many, run_study  # noqa: E402
from auvsid.parallel.store import VOLATILE  # noqa: E402

STUDY = Study(name="cluster", seed=5, runs=4, methods=("po-moesp", "eiv"),
              n_samples=(4000, 12000), input_std=(0.5,))


def table(path):
    t = pq.read_table(path / "results.parquet")
    return t.drop_columns(list(VOLATILE)).sort_by("run_id")


@pytest.fixture(scope="module")
def sync_result(tmp_path_factory):
    out = tmp_path_factory.mktemp("sync")
    run_study(STUDY, out, scheduler="synchronous", figure=False)
    return out


@pytest.fixture(scope="module")
def cluster():
    c = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                 dashboard_address=None)
    yield c
    c.close()


def test_local_cluster_gives_bit_identical_results(sync_result, tmp_path):
    out = tmp_path / "local"
    res = run_study(STUDY, out, scheduler="local", n_workers=2, figure=False)
    assert res["n_workers"] == 2 and res["scheduler"].startswith("tcp://")
    assert (res["n_ok"], res["n_failed"]) == (16, 0)
    a, b = table(sync_result), table(out)
    assert a.num_rows == b.num_rows == 16
    assert a.equals(b)  # every float identical, not merely close
    workers = set(pq.read_table(out / "results.parquet").column("worker").to_pylist())
    assert len(workers) == 2 and os.getpid() not in {int(w.split(":")[1]) for w in workers}


def test_killed_worker_study_completes_each_run_once(sync_result, cluster, tmp_path):
    out = tmp_path / "killed"
    killed = {}

    def kill_one(ex, row):
        if killed:
            return
        pids = ex.client.run(os.getpid)  # worker address -> pid of the worker process
        addr, pid = sorted(pids.items())[0]
        os.kill(pid, signal.SIGKILL)
        killed.update(addr=addr, pid=pid, after=row["run_id"])

    t0 = time.perf_counter()
    res = run_study(STUDY, out, scheduler=cluster.scheduler_address, retries=2,
                    on_result=kill_one, figure=False)
    assert killed, "no worker was killed"
    assert time.perf_counter() - t0 < 60
    rows = pq.read_table(out / "results.parquet").to_pylist()
    ids = [r["run_id"] for r in rows]
    assert len(ids) == len(set(ids)) == 16  # every run exactly once
    assert all(r["status"] == "ok" for r in rows)
    assert res["executed"] == 16 and res["n_ok"] == 16
    # the stream holds each run once too (nothing yielded twice)
    parts = [pq.read_table(p).column("run_id").to_pylist()
             for p in sorted((out / "runs").glob("part-*.parquet"))]
    assert sorted(sum(parts, [])) == sorted(ids)
    # and the numbers are the same; under load Dask may report the killed worker's task as
    # failed instead of rescheduling it, so that run's attempt count may be 2 instead of 1
    assert all(1 <= r["attempts"] <= 3 for r in rows)
    assert (table(out).drop_columns(["attempts"])
            .equals(table(sync_result).drop_columns(["attempts"])))
    # the nanny restarted the killed worker
    client = distributed.Client(cluster)
    try:
        client.wait_for_workers(2, timeout=30)
        assert killed["pid"] not in client.run(os.getpid).values()
    finally:
        client.close()


def test_identify_many_on_the_cluster(cluster, tmp_path, monkeypatch):
    from auvsid.io import example_log_path

    logs = []
    text = example_log_path().read_text().splitlines()
    for k in range(3):  # three logs: the example log cut at different lengths
        p = tmp_path / "logs" / f"log{k}.csv"
        p.parent.mkdir(exist_ok=True)
        p.write_text("\n".join(text[: 1200 + 300 * k]) + "\n")
        logs.append(p)
    chans = (["n_cmd", "delta_r_cmd", "delta_s_cmd"], ["u", "q", "r"])
    # no --scheduler: the address comes from $DASK_SCHEDULER_ADDRESS, as on a real cluster
    monkeypatch.setenv("DASK_SCHEDULER_ADDRESS", cluster.scheduler_address)
    res = identify_many(logs, tmp_path / "dask", *chans, method="po-moesp", order=4)
    ref = identify_many(logs, tmp_path / "sync", *chans, scheduler="synchronous",
                        method="po-moesp", order=4)
    assert res["n_ok"] == 3
    lengths = [e["summary"]["n_samples"] for e in res["logs"]]
    assert lengths[1] - lengths[0] == lengths[2] - lengths[1] == 300  # each log its own
    for e, r in zip(res["logs"], ref["logs"], strict=True):
        assert e["summary"]["worker"].split(":")[1] != str(os.getpid())  # ran on a worker
        assert e["summary"]["n_samples"] == r["summary"]["n_samples"]
        assert e["summary"]["test_fit_percent"] == r["summary"]["test_fit_percent"]
        from auvsid.model import load_model

        a = load_model(tmp_path / "dask" / e["name"] / "model.json").A
        b = load_model(tmp_path / "sync" / e["name"] / "model.json").A
        assert np.array_equal(a, b)


def test_calibration_coverage_on_the_cluster_equals_synchronous(cluster):
    """The calibration's Monte Carlo coverage (auvsid.parallel.calibration) on the cluster:
    each run's normalised errors bit-identical to the synchronous study's."""
    from auvsid.parallel.calibration import calibration_coverage
    from auvsid.sim import NoiseSpec, load_vehicle
    from auvsid.sim.coefficients import coefficient_values, with_coefficients

    prior = load_vehicle("remus100-fossen")
    names = ["damping.linear[5]", "actuators.delta_r.C_L_delta"]
    truth = dict(zip(names, map(float, coefficient_values(prior, names) * [1.3, 1.25]),
                     strict=True))
    t = np.arange(300) * 0.05
    cmd = np.c_[np.full(300, 1200.0), 0.15 * np.sign(np.sin(2 * np.pi * t / 8)), 0 * t]
    args = (with_coefficients(prior, truth), prior, truth, cmd, 0.05)
    kw = {"noise": NoiseSpec(process_std=[0.2, 0.2, 0.2, 0.002, 0.02, 0.02],
                             output_snr_db=30.0), "n_runs": 4, "seed": 3,
          "nu0": [1.5, 0, 0, 0, 0, 0], "eta0": [0, 0, 30.0, 0, 0, 0]}
    ref = calibration_coverage(*args, **kw)
    res = calibration_coverage(*args, **kw, scheduler=cluster.scheduler_address)
    assert res["scheduler"] == "dask" and res["n_workers"] == 2
    assert ref["scheduler"] == "synchronous"
    assert res["n_ok"] == 4 and res["failed"] == {}
    assert np.array_equal(res["z"], ref["z"])
