"""Monte Carlo studies and fleets, synchronous path (issue 8): seeds, resumability, failure
accounting, the CLI, the missing-extra error, identify-many on simulator logs.

The cluster paths (2-worker LocalCluster: identical results, a killed worker) are in
tests/test_parallel_cluster.py.
"""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest

from auvsid._validation import InputError
from auvsid.cli import main
from auvsid.parallel import (
    ResultStore,
    Study,
    example_path,
    identify_many,
    load_study,
    open_executor,
    resolve_scheduler,
    run_study,
)
from auvsid.parallel import systems as mc_systems
from auvsid.parallel.study import study_from_dict

pq = pytest.importorskip("pyarrow.parquet")


def small_study(runs=3, **kw):
    base = dict(name="t", seed=11, runs=runs, methods=("po-moesp", "eiv"),
                n_samples=(1000, 3000), input_std=(0.5,))
    return Study(**{**base, **kw})


def run_cli(argv, capsys):
    capsys.readouterr()
    rc = main([str(a) for a in argv])
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


# ------------------------------------------------------------------ study and seeds
def test_example_studies_validate():
    st = load_study(example_path("eiv_consistency"))
    # docs/benchmarks.md (EIV consistency study): N in {2e3, 6e3, 2e4, 6e4},
    # sigma_v in {0.1, 0.3, 0.5}, M >= 50
    assert st.n_samples == (2000, 6000, 20000, 60000)
    assert st.input_std == (0.1, 0.3, 0.5)
    assert (st.output_std, st.process_std, st.order, st.horizon, st.pole) == (0.2, 0.05, 3,
                                                                                4, 0.7)
    assert st.runs == 50 and st.n_cells == 36 and len(st.tasks()) == 1800
    assert load_study(example_path("quick")).n_cells == 4


def test_seeds_are_spawned_children_and_stable_when_runs_grow():
    st = small_study(runs=2)
    big = st.with_runs(5)
    tasks = {t["run_id"]: t for t in big.tasks()}
    root = np.random.SeedSequence(st.seed)
    kids = [[k.spawn(big.runs) for k in c.spawn(len(st.n_samples))]
            for c in root.spawn(len(st.input_std))]
    for t in st.tasks():  # the runs of M = 2 are the first runs of M = 5, same seed and index
        assert tasks[t["run_id"]]["run_index"] == t["run_index"]
        assert tasks[t["run_id"]]["spawn_key"] == t["spawn_key"]
        i_s, i_n, r = t["spawn_key"]
        mine = np.random.SeedSequence(t["seed"], spawn_key=t["spawn_key"])
        assert np.array_equal(mine.generate_state(4), kids[i_s][i_n][r].generate_state(4))
    ids = [t["run_id"] for t in big.tasks()]
    assert len(set(ids)) == len(ids) == 2 * 2 * 5
    # the methods of a cell share each replicate's data (common random numbers)
    keys = {(t["method"], t["n_samples"], t["replicate"]): t["spawn_key"] for t in big.tasks()}
    assert keys[("po-moesp", 3000, 4)] == keys[("eiv", 3000, 4)] == (0, 1, 4)
    assert st.fingerprint() == big.fingerprint() != small_study(seed=12).fingerprint()


@pytest.mark.parametrize("cfg, match", [
    ({"study": {"name": "x", "seed": 1}}, "runs is missing"),
    ({"study": {"name": "x", "seed": 1, "runs": 0}}, "runs must be"),
    ({"study": {"name": "x", "seed": -1, "runs": 2}}, "seed must be"),
    ({"study": {"name": "x", "seed": 1, "runs": 2}, "methods": {"names": ["foo"]}},
     "'foo' is not a method"),
    ({"study": {"name": "x", "seed": 1, "runs": 2}, "noise": {"input_std": [0.1, -1.0]}},
     "input_std must be finite"),
    ({"study": {"name": "x", "seed": 1, "runs": 2}, "data": {"n_samples": [50]}},
     "n_samples must be integers >= 100"),
    ({"study": {"name": "x", "seed": 1, "runs": 2}, "nosie": {}}, "unknown table"),
    ({"study": {"name": "x", "seed": 1, "runs": 2}, "noise": {"sigma": 1.0}}, "unknown key"),
    ({"study": {"name": "x", "seed": 1, "runs": 2}, "excitation": {"kind": "white"}},
     "only 'coloured'"),
])
def test_bad_study_is_one_line_input_error(cfg, match):
    with pytest.raises(InputError, match=match):
        study_from_dict(cfg)


def test_one_run_scores_the_known_system():
    task = small_study().tasks()[0]
    row = mc_systems.run_lti(task)
    again = mc_systems.run_lti(dict(task))
    assert row["eig_real"] == again["eig_real"] and row["fit_percent"] == again["fit_percent"]
    true = np.array([0.3, 0.5, 0.8])
    assert np.allclose(np.array(row["eig_real"]) - true, row["eig_bias"], atol=1e-12)
    assert 0 < row["eig_err_mean"] <= row["eig_err_max"] < 0.5
    assert 80 < row["fit_percent"] < 100


def test_vehicle_study_runs_and_summarizes_the_fit(tmp_path):
    st = Study(name="veh", seed=4, runs=1, system="remus100-fossen", methods=("po-moesp",),
               n_samples=(600,), input_snr_db=(40.0, 20.0), order=6, horizon=10)
    assert st.is_vehicle and st.tasks()[1]["run_id"] == "po-moesp/N600/snr20/r0000"
    res = run_study(st, tmp_path, scheduler="synchronous")
    assert (res["n_ok"], res["n_failed"]) == (2, 0) and "figure" in res
    rows = pq.read_table(tmp_path / "results.parquet").to_pylist()
    assert all(r["eig_real"] is None and r["input_std"] is None for r in rows)
    assert sorted({r["input_snr_db"] for r in rows}) == [20.0, 40.0]
    cells = {c["input_snr_db"]: c for c in json.loads((tmp_path / "summary.json")
                                                       .read_text())["cells"]}
    assert "eig_bias_max" not in cells[40.0]
    # 60 s of data, 6th-order PO-MOESP, free run on 300 s noise-free (u, q, r): measured
    # 47.8 and 48.1 % (one minute of data limits it more than the noise does)
    assert 40 < cells[40.0]["fit_mean"] < 60 and 40 < cells[20.0]["fit_mean"] < 60
    with pytest.raises(InputError, match="needs its input SNRs"):
        Study(name="v", seed=1, runs=1, system="remus100-fossen")
    with pytest.raises(InputError, match="neither a system"):
        Study(name="v", seed=1, runs=1, system="remus200")
    with pytest.raises(InputError, match="'auto' is not a method"):
        Study(name="v", seed=1, runs=1, methods=("auto",))
    assert load_study(example_path("remus_snr")).n_cells == 18


# ------------------------------------------------------------------ store
def test_store_is_append_only_and_dedups(tmp_path):
    st = ResultStore(tmp_path, flush_every=2)
    for i, status in enumerate(["failed", "ok", "ok"]):
        st.append({"run_index": i % 2, "run_id": f"r{i % 2}", "status": status, "attempts": 3})
    st.flush()
    parts = sorted(p.name for p in (tmp_path / "runs").iterdir())
    assert parts == ["part-000001.parquet", "part-000002.parquet"]  # no temp files left
    again = ResultStore(tmp_path)
    rows = again.rows()
    assert sorted(rows) == ["r0", "r1"] and again.done() == {"r0", "r1"}
    assert rows["r0"]["attempts"] == 6  # the failure's 3 attempts carry over
    table = pq.read_table(again.consolidate())
    assert table.column("run_id").to_pylist() == ["r0", "r1"]


# ------------------------------------------------------------------ resume and failures
def counting(fn, calls, fail_id=None):
    def task(t):
        calls.append(t["run_id"])
        if t["run_id"] == fail_id:
            raise RuntimeError(f"synthetic failure of {fail_id}")
        return fn(t)
    return task


def test_resume_skips_done_runs_and_never_duplicates(tmp_path):
    st = small_study()
    calls: list = []
    first = run_study(st, tmp_path, scheduler="synchronous", max_results=5,
                      task_fn=counting(mc_systems.run_lti, calls), figure=False)
    assert (first["executed"], first["n_ok"], first["remaining"]) == (5, 5, 7)
    before = {r["run_id"]: r for r in pq.read_table(tmp_path / "results.parquet").to_pylist()}
    calls.clear()
    second = run_study(st, tmp_path, scheduler="synchronous",
                       task_fn=counting(mc_systems.run_lti, calls))
    assert (second["skipped"], second["executed"], second["n_ok"]) == (5, 7, 12)
    assert not set(calls) & set(before)  # the done runs were not recomputed
    rows = pq.read_table(tmp_path / "results.parquet").to_pylist()
    assert len(rows) == len({r["run_id"] for r in rows}) == 12
    for r in rows:
        if r["run_id"] in before:
            assert r == before[r["run_id"]]  # stored rows unchanged, wall time included
    assert [r["run_index"] for r in rows] == sorted(r["run_index"] for r in rows)
    # a larger M resumes too: only the new replicates run
    calls.clear()
    third = run_study(st.with_runs(4), tmp_path, scheduler="synchronous",
                      task_fn=counting(mc_systems.run_lti, calls), figure=False)
    assert third["executed"] == 4 and all(c.endswith("r0003") for c in calls)
    # a smaller M summarises only its runs (results.parquet keeps all 16)
    fourth = run_study(st.with_runs(2), tmp_path, scheduler="synchronous", figure=False)
    assert (fourth["executed"], fourth["n_ok"], fourth["n_runs"]) == (0, 8, 8)
    assert pq.read_table(tmp_path / "results.parquet").num_rows == 16
    # a different study is refused in the same directory
    with pytest.raises(InputError, match="holds another study"):
        run_study(small_study(seed=99), tmp_path, scheduler="synchronous")


def test_killed_command_resumes_from_its_parts(tmp_path):
    # the CLI process is SIGKILLed once its first part is on disk; a rerun completes the
    # study with every run once, skipping those written before the kill
    import signal
    import subprocess
    import time

    out = tmp_path / "mc"
    code = "import sys; from auvsid.cli import main; sys.exit(main(sys.argv[1:]))"
    argv = ["montecarlo", str(example_path("quick")), "--scheduler", "synchronous",
            "--runs", "12", "--out", str(out)]
    proc = subprocess.Popen([sys.executable, "-c", code, *argv], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    try:
        t0 = time.monotonic()
        while not (out.exists() and list((out / "runs").glob("part-*.parquet"))):
            assert proc.poll() is None, "the study ended before a part was written"
            assert time.monotonic() - t0 < 30
            time.sleep(0.05)
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.wait()
    done = ResultStore(out).done()
    assert 0 < len(done) < 48
    assert not (out / "results.parquet").exists()  # killed before the end
    res = run_study(load_study(example_path("quick")).with_runs(12), out,
                    scheduler="synchronous", figure=False)
    assert res["skipped"] == len(done) and res["executed"] == 48 - len(done)
    ids = pq.read_table(out / "results.parquet").column("run_id").to_pylist()
    assert len(ids) == len(set(ids)) == 48


def test_interrupted_study_keeps_its_buffered_results(tmp_path):
    seen = []

    def interrupt(ex, row):
        seen.append(row["run_id"])
        if len(seen) == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_study(small_study(), tmp_path, scheduler="synchronous", on_result=interrupt)
    assert ResultStore(tmp_path).done() == set(seen)  # fewer than flush_every, yet on disk


def test_failing_run_is_retried_then_recorded_then_rerun(tmp_path):
    st = small_study(runs=2)
    bad = st.tasks()[1]["run_id"]
    calls: list = []
    res = run_study(st, tmp_path, scheduler="synchronous", retries=2,
                    task_fn=counting(mc_systems.run_lti, calls, bad), figure=False)
    assert calls.count(bad) == 3  # 1 + 2 retries
    assert (res["n_ok"], res["n_failed"]) == (7, 1)
    rows = {r["run_id"]: r for r in pq.read_table(tmp_path / "results.parquet").to_pylist()}
    assert len(rows) == 8
    assert rows[bad]["status"] == "failed" and rows[bad]["attempts"] == 3
    assert rows[bad]["error"] == f"RuntimeError: synthetic failure of {bad}"
    assert rows[bad]["eig_err_max"] is None
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["n_failed"] == 1
    # a rerun retries only the failed run; it succeeds now and its attempts add up
    calls.clear()
    res = run_study(st, tmp_path, scheduler="synchronous",
                    task_fn=counting(mc_systems.run_lti, calls), figure=False)
    assert calls == [bad] and (res["n_ok"], res["n_failed"]) == (8, 0)
    row = next(r for r in pq.read_table(tmp_path / "results.parquet").to_pylist()
               if r["run_id"] == bad)
    assert row["status"] == "ok" and row["attempts"] == 4 and row["error"] is None


# ------------------------------------------------------------------ CLI
def test_cli_montecarlo_quick_study(tmp_path, capsys):
    out = tmp_path / "mc"
    rc, stdout, err = run_cli(["montecarlo", example_path("quick"), "--scheduler",
                               "synchronous", "--out", out, "--json"], capsys)
    assert rc == 0, err
    res = json.loads(stdout)
    assert (res["n_runs"], res["n_ok"], res["executed"]) == (12, 12, 12)
    assert sorted(p.name for p in out.iterdir()) == [".auvsid-manifest.json",
                                                     "results.parquet", "runs", "study.json",
                                                     "summary.json", "summary.png"]
    cells = {(c["method"], c["n_samples"]): c
             for c in json.loads((out / "summary.json").read_text())["cells"]}
    # docs/theory/eiv.md: PO-MOESP's slowest-pair bias plateaus (~0.13 at 2e3); measured here
    # 0.14-0.18
    assert cells[("po-moesp", 2000)]["eig_bias_max"] > 0.1
    assert cells[("po-moesp", 6000)]["eig_bias_max"] > 0.1
    assert cells[("po-moesp", 6000)]["eig_std_max"] < 0.05
    assert all(c["fit_mean"] > 80 for c in cells.values())
    # rerun: nothing left to do; --runs 4 adds one replicate per cell; --seed changes study
    rc, stdout, _ = run_cli(["montecarlo", example_path("quick"), "--scheduler",
                             "synchronous", "--out", out, "--json", "--runs", "4"], capsys)
    assert rc == 0 and (json.loads(stdout)["skipped"], json.loads(stdout)["executed"]) == (12, 4)
    rc, _, err = run_cli(["montecarlo", example_path("quick"), "--scheduler", "synchronous",
                          "--out", out, "--seed", "8"], capsys)
    assert rc == 2 and "holds another study" in err and len(err.strip().splitlines()) == 1


def test_cli_montecarlo_reports_failures_with_exit_1(tmp_path, capsys, monkeypatch):
    real = mc_systems.run_lti

    def flaky(task):
        if task["replicate"] == 0 and task["method"] == "eiv" and task["n_samples"] == 2000:
            raise FloatingPointError("diverged")
        return real(task)

    monkeypatch.setattr(mc_systems, "run_lti", flaky)
    out = tmp_path / "mc"
    rc, _, err = run_cli(["montecarlo", example_path("quick"), "--scheduler", "synchronous",
                          "--runs", "1", "--retries", "1", "--out", out], capsys)
    assert rc == 1
    assert err.strip() == (f"auvsid: error: 1 of 4 runs failed after their retries; their "
                           f"errors are in {out}/results.parquet (status 'failed'); rerun to "
                           "retry them")
    row = next(r for r in pq.read_table(out / "results.parquet").to_pylist()
               if r["status"] == "failed")
    assert row["run_id"] == "eiv/N2000/su0.5/r0000" and row["attempts"] == 2
    assert row["error"] == "FloatingPointError: diverged"


def test_without_dask_synchronous_works_and_cluster_names_the_extra(tmp_path, capsys,
                                                                   monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed -> ImportError
    monkeypatch.delenv("DASK_SCHEDULER_ADDRESS", raising=False)
    assert resolve_scheduler(None) == "synchronous"
    for sched in ("local", "tcp://127.0.0.1:8786"):
        with pytest.raises(InputError, match=r"needs dask.distributed: pip install "
                                             r"'auvsid\[parallel\]'"):
            with open_executor(sched):
                pass
    rc, _, err = run_cli(["montecarlo", example_path("quick"), "--scheduler", "local",
                          "--out", tmp_path / "a"], capsys)
    assert rc == 2 and err.strip() == (
        "auvsid: error: auvsid montecarlo --scheduler local needs dask.distributed: pip "
        "install 'auvsid[parallel]' (or use --scheduler synchronous)")
    rc, stdout, err = run_cli(["montecarlo", example_path("quick"), "--runs", "1", "--out",
                               tmp_path / "b", "--json"], capsys)  # default: synchronous
    assert rc == 0, err
    assert json.loads(stdout)["scheduler"] == "synchronous"


def test_scheduler_address_from_environment(monkeypatch):
    monkeypatch.setenv("DASK_SCHEDULER_ADDRESS", "tcp://sched.example:8786")
    assert resolve_scheduler(None) == "tcp://sched.example:8786"
    with pytest.raises(InputError, match="expected synchronous, local or an address"):
        resolve_scheduler("cluster")


# ------------------------------------------------------------------ identify-many
COLUMNS = ["t", "n_cmd", "delta_r_cmd", "delta_s_cmd", "u", "v", "w", "p", "q", "r"]
IO = ["--inputs", "n_cmd,delta_r_cmd,delta_s_cmd", "--outputs", "u,q,r", "--time", "t"]


def write_log(path, duration, seed):
    """A 10 Hz CSV log of the REMUS 100 simulator with Case 2 noise (as test_cli_workflow)."""
    from auvsid.experiments.case2 import default_noise
    from auvsid.experiments.data import open_loop_record

    path.parent.mkdir(parents=True, exist_ok=True)
    rec = open_loop_record("remus100-fossen", duration, noise=default_noise(), seed=seed)
    np.savetxt(path, np.column_stack([rec.t, rec.u, rec.y]), delimiter=",",
               header=",".join(COLUMNS), comments="", fmt="%.10g")
    return path


@pytest.fixture(scope="module")
def fleet_logs(tmp_path_factory):
    root = tmp_path_factory.mktemp("fleet")
    return [write_log(root / "dive1" / "mission.csv", 150.0, 1),
            write_log(root / "dive2" / "mission.csv", 150.0, 2),
            write_log(root / "trial.csv", 150.0, 3)]


def test_identify_many_cli(fleet_logs, tmp_path, capsys):
    out = tmp_path / "fleet"
    argv = ["identify-many", *fleet_logs, *IO, "--method", "po-moesp", "--order", "4",
            "--scheduler", "synchronous", "--out", out, "--json"]
    rc, stdout, err = run_cli(argv, capsys)
    assert rc == 0, err
    res = json.loads(stdout)
    assert [e["name"] for e in res["logs"]] == ["dive1__mission", "dive2__mission", "trial"]
    assert (res["n_ok"], res["n_failed"], res["n_skipped"]) == (3, 0, 0)
    assert sorted(p.name for p in out.iterdir()) == [".auvsid-manifest.json",
                                                     "dive1__mission", "dive2__mission",
                                                     "fleet.json", "trial"]
    for e in res["logs"]:
        assert sorted(p.name for p in (out / e["name"]).iterdir()) == ["model.json",
                                                                      "summary.json"]
        s = json.loads((out / e["name"] / "summary.json").read_text())
        assert s["n_samples"] == 1500 and s["n_train"] == 900 and s["model"]["order"] == 4
        # a 4th-order linear PO-MOESP, free run from rest, last 60 s held out: measured
        # u 73-78, q 44-48, r 66-69 % on the three logs
        fit = s["test_fit_percent"]
        assert fit["u"] > 65 and fit["q"] > 35 and fit["r"] > 55, fit
    # the model written on the worker is the one identify would give on the same data
    import auvsid
    from auvsid import io

    d = io.read_log(fleet_logs[2], ["n_cmd", "delta_r_cmd", "delta_s_cmd"], ["u", "q", "r"],
                    time="t")
    ref = auvsid.identify(d.u[:900], d.y[:900], dt=d.dt, method="po-moesp", order=4)
    got = auvsid.model.load_model(out / "trial" / "model.json")
    assert np.allclose(got.A, ref.A, atol=1e-10)
    # rerun: every log skipped; a missing channel fails that log, recorded, exit 1
    rc, stdout, _ = run_cli(argv, capsys)
    assert rc == 0 and json.loads(stdout)["n_skipped"] == 3
    bad = tmp_path / "bad.csv"
    bad.write_text(fleet_logs[2].read_text().replace(",q,", ",qq,", 1))
    rc, stdout, err = run_cli([*argv[:4], bad, *argv[4:]], capsys)
    assert rc == 1 and "1 of 4 logs failed" in err
    entry = next(e for e in json.loads(stdout)["logs"] if e["name"] == "bad")
    assert entry["status"] == "failed" and "q" in entry["error"] and entry["attempts"] == 2


def test_identify_many_refuses_bad_input(fleet_logs, tmp_path):
    with pytest.raises(InputError, match="is given twice"):
        identify_many([fleet_logs[0], fleet_logs[0]], tmp_path, ["n_cmd"], ["u"])
    with pytest.raises(FileNotFoundError, match="no such log file"):
        identify_many([tmp_path / "nope.csv"], tmp_path, ["n_cmd"], ["u"])


@pytest.mark.slow
def test_shipped_eiv_consistency_study_meets_section_6_4(tmp_path):
    # the shipped docs/benchmarks.md study at M = 20 and σ_u = 0.5 (240 runs, 18 s): ordinary and
    # PO-MOESP bias constant in N, EIV bias small, spreads shrink.  Measured at M = 50
    # (README figure): moesp bias 0.24; PO 0.131 -> 0.133, std 0.047 -> 0.013; EIV bias
    # <= 0.023, std 0.132 -> 0.042 from N = 2e3 to 6e4.
    from dataclasses import replace

    st = replace(load_study(example_path("eiv_consistency")), input_std=(0.5,), runs=20)
    res = run_study(st, tmp_path, scheduler="synchronous", figure=False)
    assert res["n_ok"] == 240
    c = {(x["method"], x["n_samples"]): x
         for x in json.loads((tmp_path / "summary.json").read_text())["cells"]}
    assert all(c[("moesp", n)]["eig_bias_max"] > 0.2 for n in st.n_samples)
    po = [c[("po-moesp", n)]["eig_bias_max"] for n in st.n_samples]
    assert min(po) > 0.1 and max(po) - min(po) < 0.03
    assert c[("eiv", 60000)]["eig_bias_max"] < 0.25 * c[("po-moesp", 60000)]["eig_bias_max"]
    assert c[("eiv", 60000)]["eig_std_max"] < 0.5 * c[("eiv", 2000)]["eig_std_max"]
    assert c[("po-moesp", 60000)]["eig_std_max"] < 0.5 * c[("po-moesp", 2000)]["eig_std_max"]
