"""Sweeps end to end with the real select_leaders and simulate, on tiny networks.

Identical rows whatever the executor (serial, processes, a dask LocalCluster, a dask scheduler and
worker started as processes); resume after deleting rows, after SIGKILL and after Ctrl-C; seeds
from the task's key; timeouts; the CLI's refusals with exit status 2.
"""

import json
import os
import signal
import socket
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from leaderlab import LeaderlabError, convergence_rate
from leaderlab.experiments._config import load_config, make_network
from leaderlab.experiments._results_db import read_results, read_run_info
from leaderlab.experiments._sweep import run_sweep
from leaderlab.experiments._tasks import network_seed, run_task, run_tasks, task_groups, tasks_of

TIMING = ["selection_seconds", "simulation_seconds"]

SMALL = {
    "name": "small",
    "seed": 7,
    "repetitions": 2,
    "ks": [1, 2],
    "network": {"generator": "random_geometric", "n": 10, "side": 3.0, "radius": 1.5},
    "methods": {"random": {}, "max_degree": {}, "kmeans": {}},
    "models": ["euler", "saturated"],
    "error": 1e-4,
    "max_steps": 100000,
}


def comparable(df):
    return df.drop(columns=TIMING).reset_index(drop=True)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    path = tmp_path_factory.mktemp("ref") / "serial.sqlite"
    run_sweep(SMALL, path, executor="serial", quiet=True)
    return read_results(path)


def test_serial_rows_are_complete_and_consistent(reference):
    cfg = load_config(SMALL)
    assert len(reference) == len(tasks_of(cfg)) * 2 == 24
    assert not reference.duplicated(["repetition", "k", "method", "model"]).any()
    assert reference["converged"].all() and np.isfinite(reference["time"]).all()
    # One network per repetition, shared by every k, method and model (attempt 0).
    for rep, g in reference.groupby("repetition"):
        assert g["network_seed"].nunique() == 1
        assert g["network_seed"].iloc[0] == network_seed(cfg["seed"], rep)
    assert reference["network_seed"].nunique() == 2
    # The same leaders for every model of a task; the stored rate is that of the leaders on the
    # network drawn again from the stored network_seed.
    for (rep, k, method), g in reference.groupby(["repetition", "k", "method"]):
        assert g["leaders"].nunique() == 1 and set(g["model"]) == {"euler", "saturated"}
        net = make_network(cfg["network"], seed=int(g["network_seed"].iloc[0]))
        leaders = json.loads(g["leaders"].iloc[0])
        assert len(leaders) == k
        assert convergence_rate(net, leaders) == pytest.approx(g["rate"].iloc[0], rel=1e-9)


def _client_threads():
    """The client's BLAS and OpenMP thread counts by library, and its thread variables."""
    from threadpoolctl import threadpool_info

    return ({p["filepath"]: p["num_threads"] for p in threadpool_info()},
            {v: os.environ.get(v) for v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS")})


@pytest.fixture(scope="module")
def processes_run(tmp_path_factory):
    """SMALL on 2 worker processes, once for the tests that need such a run (worker start-up
    is most of its cost): its rows, and the client's thread settings just before and after."""
    import sklearn.cluster  # noqa: F401  (its OpenMP runtime is loaded from the start)
    from threadpoolctl import threadpool_limits

    path = tmp_path_factory.mktemp("processes") / "p.sqlite"
    with threadpool_limits(limits=2, user_api="blas"):  # a count a leaked limit would change
        before = _client_threads()
        run_sweep(SMALL, path, executor="processes", workers=2, quiet=True)
        after = _client_threads()
    return read_results(path), before, after


def test_processes_and_local_dask_cluster_give_identical_rows(reference, processes_run, tmp_path):
    pd.testing.assert_frame_equal(comparable(processes_run[0]), comparable(reference))
    run_sweep(SMALL, tmp_path / "d.sqlite", executor="dask", workers=2, quiet=True)
    pd.testing.assert_frame_equal(comparable(read_results(tmp_path / "d.sqlite")), comparable(reference))


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_for_workers(address, n, timeout=60):
    from distributed import Client

    with Client(address, timeout="30s") as c:
        c.wait_for_workers(n, timeout=timeout)


def test_dask_scheduler_and_worker_processes_give_identical_rows(reference, tmp_path):
    dask = Path(sys.executable).with_name("dask")
    if not dask.exists():
        pytest.skip("the dask command line is not installed")
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    procs = []
    try:
        procs.append(subprocess.Popen([str(dask), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                                       "--no-dashboard"], stdout=subprocess.DEVNULL,
                                      stderr=subprocess.DEVNULL, start_new_session=True))
        procs.append(subprocess.Popen([str(dask), "worker", address, "--nworkers", "2", "--nthreads", "1",
                                       "--no-dashboard", "--host", "127.0.0.1"],
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                      start_new_session=True))
        _wait_for_workers(address, 2)
        run_sweep(SMALL, tmp_path / "s.sqlite", executor="dask", scheduler=address, quiet=True)
    finally:
        for p in reversed(procs):
            try:
                os.killpg(p.pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()
    pd.testing.assert_frame_equal(comparable(read_results(tmp_path / "s.sqlite")), comparable(reference))


def test_resume_computes_only_the_missing_rows(reference, tmp_path):
    path = tmp_path / "r.sqlite"
    run_sweep(SMALL, path, executor="serial", quiet=True)
    with sqlite3.connect(path) as conn:
        conn.execute("DELETE FROM simulations WHERE k = 2 AND method = 'kmeans'")
        conn.execute("DELETE FROM simulations WHERE repetition = 1 AND method = 'random' AND model = 'saturated'")
    kept = read_results(path)
    summary = run_sweep(SMALL, path, executor="serial", quiet=True)
    assert summary["tasks_computed"] == 2 + 2 and summary["finished"]
    again = read_results(path)
    pd.testing.assert_frame_equal(comparable(again), comparable(reference))
    # Rows that were kept are untouched, timings included.
    merged = kept.merge(again, on=["repetition", "k", "method", "model"], suffixes=("", "_new"))
    assert (merged["selection_seconds"] == merged["selection_seconds_new"]).all()
    assert run_sweep(SMALL, path, executor="serial", quiet=True)["tasks_computed"] == 0


GROUPED = dict(SMALL, name="grouped", ks=[1, 2, 3, 5], network=dict(SMALL["network"], n=14),
               methods={"greedy": {}, "huge_random": {"samples": 300}, "random": {}, "kmeans": {},
                        "eigenvector_greedy": {}, "top_single": {}},
               models={"euler": {}, "saturated": {}, "loop": {"model": "euler", "method": "loop"}})


def _row_values(result):
    return [{c: v for c, v in r.items() if c not in TIMING} for r in result["rows"]]


@pytest.mark.parametrize("resample", [False, True])
def test_grouped_tasks_give_the_rows_of_single_tasks(resample, monkeypatch):
    """A group (one repetition: each prefix-consistent method from one pick order, each model's
    runs stepped together) gives each task the rows it gets computed alone; with resampling too
    (some runs cut by max_steps, so tasks move to other networks on their own)."""
    import functools

    import leaderlab.experiments._tasks as tasks_mod
    from leaderlab.selection._registry import ORDERS

    cfg = load_config(GROUPED if not resample else dict(GROUPED, max_steps=12000, on_timeout="resample",
                                                          max_resamples=2))
    tasks_mod._warm_up(cfg)  # once per process, on its own tiny network: not counted below
    calls = {name: [] for name in ORDERS}

    def counted(name, real):
        @functools.wraps(real)  # the same signature: _select reads which options it takes
        def fn(net, k, **kw):
            calls[name].append(k)
            return real(net, k, **kw)
        return fn

    for name, real in list(ORDERS.items()):
        monkeypatch.setitem(ORDERS, name, counted(name, real))
    groups = list(task_groups(cfg, tasks_of(cfg)))
    assert [len(g) for g in groups] == [24, 24] and all(len({t[0] for t in g}) == 1 for g in groups)
    grouped = {}
    for g in groups:
        tasks_mod._ORDER_CACHE.clear()
        for c in calls.values():
            c.clear()
        out = run_tasks(cfg, g)
        assert out["tasks"] == len(g) and len(out["task_seconds"]) == len(g)
        # Each prefix-consistent method ran once per network it was asked on (attempts 0 to the
        # last one of its tasks), to the largest k asked there: k = 5 on the first.
        for name in ("greedy", "eigenvector_greedy", "top_single"):
            last = max(r["attempt"] for r in out["rows"] if r["method"] == name)
            assert len(calls[name]) == last + 1 and calls[name][0] == 5 and max(calls[name]) == 5, name
        for t, i in zip(g, range(0, len(out["rows"]), 3)):
            grouped[t] = _row_values(out)[i:i + 3]
    if resample:
        assert len({r[0]["attempt"] for r in grouped.values()}) > 1
    for t in tasks_of(cfg):
        tasks_mod._ORDER_CACHE.clear()
        assert _row_values(run_task(cfg, t)) == grouped[t], t


def test_on_timeout_record_and_resample(tmp_path):
    cfg = dict(SMALL, ks=[1], methods={"max_degree": {}}, repetitions=1, max_steps=3)
    run_sweep(cfg, tmp_path / "rec.sqlite", executor="serial", quiet=True)
    df = read_results(tmp_path / "rec.sqlite")
    assert (~df["converged"]).all() and np.isinf(df["time"]).all()
    assert df["reason"].str.contains("max_steps").all() and (df["attempt"] == 0).all()
    cfg = dict(cfg, on_timeout="resample", max_resamples=2)
    run_sweep(cfg, tmp_path / "res.sqlite", executor="serial", quiet=True)
    df = read_results(tmp_path / "res.sqlite")
    assert (df["attempt"] == 2).all() and (~df["converged"]).all()
    assert (df["network_seed"] == network_seed(7, 0, 2)).all()
    # A network that does converge is not resampled.
    cfg = dict(cfg, max_steps=100000)
    run_sweep(cfg, tmp_path / "ok.sqlite", executor="serial", quiet=True)
    assert (read_results(tmp_path / "ok.sqlite")["attempt"] == 0).all()


# -- the command line ----------------------------------------------------------------------------
def _main(capsys, *args):
    """The CLI in this process (fast); returns (status, stdout, stderr)."""
    from leaderlab.cli import main

    status = main(list(args))
    out = capsys.readouterr()
    return status, out.out, out.err


def _write_toml(path, cfg):
    lines = []
    for key, value in cfg.items():
        if not isinstance(value, dict):
            lines.append(f"{key} = {json.dumps(value)}")
    lines.append("[network]")
    lines += [f"{k} = {json.dumps(v)}" for k, v in cfg["network"].items()]
    for label in cfg["methods"]:
        lines.append(f"[methods.{label}]")
    path.write_text("\n".join(lines) + "\n")
    return path


def test_cli_run_summary_export_and_refusals(reference, tmp_path, capsys):
    toml = _write_toml(tmp_path / "small.toml", SMALL)
    db = tmp_path / "cli.sqlite"
    status, _, err = _main(capsys, "run", str(toml), "--db", str(db), "--executor", "serial")
    assert status == 0, err
    assert "tasks to run" in err and "about" in err  # the estimate (stderr is not a terminal: no bar)
    # The estimate is printed once every method has been timed (both repetitions' groups, here).
    import re
    timed = int(re.search(r"from (\d+) timed tasks", err).group(1))
    assert 6 <= timed <= 12 and err.count("timed tasks") == 1
    pd.testing.assert_frame_equal(comparable(read_results(db)), comparable(reference))
    info = read_run_info(db)
    assert info["finished"] and info["config"] == load_config(SMALL)

    status, out, _ = _main(capsys, "summary", str(db))
    assert status == 0 and "kmeans" in out and "95%" in out
    assert out.index("random ") < out.index("max_degree ") < out.index("kmeans ")  # config order
    for fmt in ("csv", "parquet"):
        path = tmp_path / f"out.{fmt}"
        status, _, err = _main(capsys, "export", str(db), "--format", fmt, "-o", str(path))
        assert status == 0, err
        back = pd.read_csv(path) if fmt == "csv" else pd.read_parquet(path)
        assert len(back) == 24 and list(back.columns) == list(reference.columns)
        assert np.array_equal(back["time"].to_numpy(), reference["time"].to_numpy())

    # A changed config under the same database: refused, one line, nothing lost.
    changed = _write_toml(tmp_path / "changed.toml", dict(SMALL, seed=8))
    before = read_results(db)
    status, _, err = _main(capsys, "run", str(changed), "--db", str(db), "--executor", "serial")
    assert status == 2 and err.count("\n") == 1
    assert "different config (differs in: seed)" in err
    pd.testing.assert_frame_equal(read_results(db), before)

    # Unwritable database paths, a file that is not a database, bad arguments.
    junk = tmp_path / "junk.sqlite"
    junk.write_text("not a database\n" * 50)
    for bad in (tmp_path / "no" / "such" / "dir.sqlite", tmp_path, junk):
        status, _, err = _main(capsys, "run", str(toml), "--db", str(bad), "--executor", "serial")
        assert status == 2 and err.count("\n") == 1 and err.startswith("leaderlab: error:"), err
    assert junk.read_text() == "not a database\n" * 50
    status, _, err = _main(capsys, "run", "--preset", "tiny", str(toml), "--db", str(db))
    assert status == 2 and "not both" in err


# A config whose run lasts several seconds (well over the 2 s between commits), for killing
# part-way (150 repetitions: with the batched kernel 36 were done before the kill).
LONG = dict(SMALL, name="long", repetitions=150, ks=[1, 2, 3], error=1e-9,
            network={"generator": "random_geometric", "n": 30, "side": 6.0, "radius": 2.0})


def _rows(db):
    try:
        with sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=10) as conn:
            return conn.execute("SELECT COUNT(*) FROM results").fetchone()[0]
    except sqlite3.DatabaseError:
        return 0


@pytest.fixture(scope="module")
def long_reference(tmp_path_factory):
    path = tmp_path_factory.mktemp("long") / "ref.sqlite"
    run_sweep(LONG, path, executor="serial", quiet=True)
    return read_results(path)


def _start_and_wait(toml, db, min_rows):
    proc = subprocess.Popen([sys.executable, "-m", "leaderlab", "run", str(toml), "--db", str(db),
                             "--executor", "serial", "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    t0 = time.monotonic()
    while _rows(db) < min_rows:
        assert proc.poll() is None, proc.stderr.read()
        assert time.monotonic() - t0 < 120
        time.sleep(0.05)
    return proc


def test_interrupted_then_killed_then_resumed_gives_the_uninterrupted_table(long_reference, tmp_path):
    total = len(long_reference)
    toml = _write_toml(tmp_path / "long.toml", LONG)
    db = tmp_path / "k.sqlite"
    # Ctrl-C: stops cleanly after the running task, exit status 130, finished rows kept.
    proc = _start_and_wait(toml, db, 1)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    after_int = _rows(db)
    assert proc.returncode == 130 and "interrupted" in err, err
    assert 0 < after_int < total, "the run ended before it could be interrupted"
    # SIGKILL part-way through the resumed run.
    proc = _start_and_wait(toml, db, after_int + 1)
    proc.kill()
    proc.communicate(timeout=60)
    assert proc.returncode == -signal.SIGKILL
    after_kill = _rows(db)
    assert after_int < after_kill < total, "the run ended before it could be killed"
    r = subprocess.run([sys.executable, "-m", "leaderlab", "run", str(toml), "--db", str(db),
                        "--executor", "serial", "--quiet"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    df = read_results(db)
    assert len(df) == total and not df.duplicated(["repetition", "k", "method", "model"]).any()
    pd.testing.assert_frame_equal(comparable(df), comparable(long_reference))
    info = read_run_info(db)
    assert info["finished"] is not None and info["rows"] == total


def test_run_sweep_rejects_bad_executor_before_touching_the_db(tmp_path):
    with pytest.raises(LeaderlabError, match="executor == 'threads'"):
        run_sweep(SMALL, tmp_path / "x.sqlite", executor="threads")
    with pytest.raises(LeaderlabError, match="--scheduler needs --executor dask"):
        run_sweep(SMALL, tmp_path / "x.sqlite", executor="serial", scheduler="tcp://127.0.0.1:1")
    assert not (tmp_path / "x.sqlite").exists()


def test_progress_bar_only_on_a_terminal():
    import io

    from leaderlab.experiments._progress import Progress, format_duration

    class Tty(io.StringIO):
        def isatty(self):
            return True

    tty = Tty()
    p = Progress(10, 2, stream=tty, interval=0)
    p.update(3)
    p.close()
    text = tty.getvalue()
    assert "5/10 tasks" in text and "/s" in text and "ETA" in text and text.endswith("\n")
    for stream, quiet in ((io.StringIO(), False), (Tty(), True)):
        p = Progress(10, stream=stream, quiet=quiet, interval=0)
        p.update(5)
        p.close()
        assert stream.getvalue() == ""
    assert format_duration(3725) == "1h 02m" and format_duration(75) == "1m 15s"


def test_client_thread_settings_are_left_as_they_were(tmp_path, processes_run, two_blas_threads):
    """Serial runs (and the estimate, and the client's help while workers start) limit BLAS
    and OpenMP to one thread only while they compute, not for good."""
    import sklearn.cluster  # noqa: F401  (its OpenMP runtime is loaded from the start)

    before, env = _client_threads()
    run_sweep(SMALL, tmp_path / "t.sqlite", executor="serial", quiet=True)
    after, env_after = _client_threads()
    assert {f: after[f] for f in before} == before and env_after == env
    # The run on worker processes (shared with the test above), between its own two readings.
    rows, (before, env), (after, env_after) = processes_run
    assert {f: after[f] for f in before} == before and env_after == env
    assert read_results(tmp_path / "t.sqlite").drop(columns=["selection_seconds", "simulation_seconds"]).equals(
        rows.drop(columns=["selection_seconds", "simulation_seconds"]))


def test_sweep_rows_carry_the_bodies_fields(tmp_path):
    from leaderlab.experiments._results_db import read_results
    from leaderlab.experiments._sweep import run_sweep

    cfg = {"name": "bodies", "seed": 3, "repetitions": 1, "ks": [1, 2], "models": ["saturated", "physical"],
           "error": 1e-6, "max_steps": 3000, "network": {"generator": "random_geometric", "n": 10, "side": 3.0},
           "methods": {"random": {}}}
    run_sweep(cfg, tmp_path / "b.sqlite", executor="serial", quiet=True)
    df = read_results(tmp_path / "b.sqlite")
    phys = df[df["model"] == "physical"]
    sat = df[df["model"] == "saturated"]
    assert len(phys) == 2 and phys["feasible"].map(type).eq(bool).all()
    assert (phys["min_distance"] > 0).all() and phys["contacts"].notna().all()
    assert sat["feasible"].isna().all() and sat["settle_time"].isna().all()
    # Same networks and leaders for both models (a paired comparison).
    assert phys["leaders"].tolist() == sat["leaders"].tolist()


# -- the paper-quick preset: the rows of the code before the speed work ------------------------
PAPER_QUICK_ROWS = Path(__file__).parent / "data" / "paper_quick_rows.csv.gz"


def _as_recorded(db):
    df = comparable(read_results(db)).drop(columns=["run_id"])
    for col in ("rate", "time", "max_speed"):
        df[col] = [float(v).hex() for v in df[col]]
    return df.sort_values(["repetition", "k", "method", "model"]).reset_index(drop=True)


# By default the record's six methods and both models on all ten networks at five of its nine
# ks: serially k = 1 (huge random enumerates every set), 3 (it samples, ordering sets by their
# Rayleigh bounds) and 9 (the largest, greedy's longest prefix), on 2 worker processes k = 2
# and 6 (600 of the 1080 rows; the record's every row is checked by the slow cases, the whole
# preset under each executor). Rows depend on (repetition, k, method, model) only (seeds keyed
# by the task), so a subset of ks or methods gives the record's rows.
@pytest.mark.parametrize("executor,workers,ks", [
    ("serial", 1, [1, 3, 9]),
    ("processes", 2, [2, 6]),
    pytest.param("serial", 1, None, marks=pytest.mark.slow),
    pytest.param("processes", 2, None, marks=pytest.mark.slow),
])
def test_paper_quick_rows_equal_those_before_the_speed_work(executor, workers, ks, tmp_path):
    """Every row of ``paper-quick`` of its original six methods (1080: 540 tasks, euler and
    saturated), every column of the record but the timings, floats bit for bit, against the rows
    the code before grouped tasks, the batched kernel, greedy prefixes and the compiled subset
    search computed (commit 4e40d8b, recorded in data/paper_quick_rows.csv.gz). Methods and
    columns added to the preset since are not in the record. With ``ks``, the record's six
    methods only, at those k."""
    import tomllib

    from leaderlab.experiments._presets import preset, preset_text

    expected = pd.read_csv(PAPER_QUICK_ROWS, keep_default_na=False, na_values=[])
    assert len(expected) == 1080 and expected["method"].nunique() == 6
    if ks is None:
        config = preset("paper-quick")
    else:
        config = tomllib.loads(preset_text("paper-quick"))
        assert set(config["methods"]) > set(expected["method"])
        config["methods"] = {m: v for m, v in config["methods"].items() if m in set(expected["method"])}
        config["ks"] = ks
        expected = expected[expected["k"].isin(ks)].reset_index(drop=True)
        assert len(expected) == 120 * len(ks)
    run_sweep(config, tmp_path / "q.sqlite", executor=executor, workers=workers, quiet=True)
    got = _as_recorded(tmp_path / "q.sqlite")
    got = got[got["method"].isin(set(expected["method"]))].reset_index(drop=True)
    assert len(got) == len(expected)
    for col in expected.columns:
        want = expected[col].tolist()
        have = got[col].tolist()
        if col in ("reason",):
            have = ["" if v is None else v for v in have]
        if col in ("rate", "max_speed"):
            # From LAPACK (the rate; euler's closed-form speeds from its eigenvectors), whose
            # OpenBLAS kernels differ between CPUs in the last bits: the record was made on an
            # AVX-512 machine.
            a, b = np.array([float.fromhex(v) for v in have]), np.array([float.fromhex(v) for v in want])
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=0, err_msg=col)
            continue
        if col in ("steps", "time"):
            # A run stops where its error crosses 5e-10 m, measured from the limit state, a LAPACK
            # solve: its last bits differ between CPUs, which moves the crossing by one step in
            # rare runs (1 of the 1080 on an AVX2 machine). Such rows may differ by one step;
            # every other row is equal bit for bit.
            hs, ws = got["steps"].tolist(), expected["steps"].tolist()
            moved = [i for i, (h, w) in enumerate(zip(hs, ws)) if int(h) != int(w)]
            assert len(moved) <= 3 and all(abs(int(hs[i]) - int(ws[i])) == 1 for i in moved), moved
            same = [i for i in range(len(have)) if i not in moved]
            assert [str(have[i]) for i in same] == [str(want[i]) for i in same], col
            continue
        assert [str(v) for v in have] == [str(v) for v in want], col


def test_task_groups_cover_every_task_once_the_first_ones_diagonally(monkeypatch):
    import leaderlab.experiments._tasks as tasks_mod

    monkeypatch.setattr(tasks_mod, "GROUP_TASKS", 2)  # 3 methods x 2 ks: one group per method
    cfg = load_config(dict(SMALL, repetitions=5, ks=[1, 2]))
    groups = list(task_groups(cfg, tasks_of(cfg)))
    assert sorted(t for g in groups for t in g) == sorted(tasks_of(cfg))
    assert all(len({t[0] for t in g}) == 1 and len({t[2] for t in g}) == 1 for g in groups)
    # The first 3 groups: 3 methods on 3 different networks; the first 6 time each method on two.
    first = [(g[0][0], g[0][2]) for g in groups[:3]]
    assert len({r for r, _ in first}) == 3 and len({m for _, m in first}) == 3
    six = [(g[0][0], g[0][2]) for g in groups[:6]]
    assert all(len({r for r, m in six if m == method}) == 2 for method in cfg["methods"])
    # A resumed sweep's missing tasks (some repetitions partly stored) are grouped the same way.
    missing = [t for t in tasks_of(cfg) if not (t[0] == 1 and t[2] == "kmeans")]
    again = list(task_groups(cfg, missing))
    assert sorted(t for g in again for t in g) == sorted(missing)


def test_bodies_configs_are_cut_into_one_method_per_group():
    # Robots with bodies step one run at a time, seconds each: a repetition's runs are shared
    # among the workers, one method's ks per group; the rows are those of single tasks.
    cfg = load_config(dict(SMALL, ks=[1, 2, 3], models=["saturated", "physical"], max_steps=400,
                           network=dict(SMALL["network"], n=8, side=2.0)))
    groups = list(task_groups(cfg, tasks_of(cfg)))
    assert [len(g) for g in groups] == [3] * 6
    assert all(len({t[0] for t in g}) == 1 and len({t[2] for t in g}) == 1 for g in groups)
    assert sorted(t for g in groups for t in g) == sorted(tasks_of(cfg))
    for g in groups[:2]:
        out = run_tasks(cfg, g)
        for t, i in zip(g, range(0, len(out["rows"]), 2)):
            alone = _row_values(run_task(cfg, t))
            assert _row_values(out)[i:i + 2] == alone, t
    # Without bodies a repetition stays one group.
    plain = load_config(dict(SMALL, ks=[1, 2, 3]))
    assert [len(g) for g in task_groups(plain, tasks_of(plain))] == [9, 9]


_NO_COMPILE_AFTER_WARM_UP = r"""
import sys
import numba
from leaderlab.experiments import _tasks
from leaderlab.experiments._presets import preset

def compiled():
    out = {}
    for name, mod in list(sys.modules.items()):
        if name.startswith("leaderlab"):
            for attr, obj in vars(mod).items():
                if isinstance(obj, numba.core.dispatcher.Dispatcher):
                    out[f"{name}.{attr}"] = len(obj.signatures)
    return out

cfg = preset("paper-quick")
_tasks._warm_up(cfg)
before = compiled()
group = [t for t in _tasks.tasks_of(cfg) if t[0] == 5]
_tasks.run_tasks(cfg, group)
after = compiled()
new = {k: v for k, v in after.items() if v > before.get(k, 0)}
print("NEW", new)
"""


def test_no_kernel_compiles_inside_a_timed_task():
    """The per-process warm-up compiles every kernel a paper-quick group uses, so that no task's
    time holds a compilation (seconds each). Repetition 5 has a k = 1 task whose euler run the
    closed form leaves to the compiled loop, alone in its batch (the single-run kernel, which
    the warm-up once missed: 7 s inside that task on a fresh install)."""
    out = subprocess.run([sys.executable, "-c", _NO_COMPILE_AFTER_WARM_UP], capture_output=True,
                         text=True, check=True)
    assert "NEW {}" in out.stdout, out.stdout + out.stderr[-2000:]
