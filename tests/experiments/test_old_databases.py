"""Results databases written by the previous release (schema 2, and schema 1 made from it as the
old migration tests did): read, migrated in place, read as they are where they must not change,
resumed, and compared. The files and main's ``read_results`` of each were made with leaderlab at
main d3aa592 (``data/schema2.toml`` says how)."""

import math
import shutil
import sqlite3
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from leaderlab.experiments._config import load_config
from leaderlab.experiments._results_db import (CORE_COLUMNS, RESULT_COLUMNS, ResultsDB, WriterLock,
                                               read_declarations, read_results, read_run_info,
                                               status_from_reason)
from leaderlab.experiments._sweep import run_sweep

DATA = Path(__file__).parent / "data"
SCHEMAS = ("schema1", "schema2")


def _copy(name, tmp_path):
    path = tmp_path / f"{name}.sqlite"
    shutil.copy(DATA / f"{name}.sqlite", path)
    return path


def _version(path):
    conn = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
    try:
        return conn.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchone()[0]
    finally:
        conn.close()


def assert_as_the_previous_release_read(df, name):
    """Every column the previous release returned, with its dtype's values: floats bit for bit
    (the CSV holds their shortest round-trip text), the rest as text, missing as missing."""
    want = pd.read_csv(DATA / f"{name}_read_results.csv")
    assert list(want.columns) == list(RESULT_COLUMNS) and len(df) == len(want)
    for col in RESULT_COLUMNS:
        got = df[col]
        if got.dtype.kind == "f":
            a, b = got.to_numpy(), want[col].to_numpy(dtype=float)
            same = ((a == b) & (np.signbit(a) == np.signbit(b))) | (np.isnan(a) & np.isnan(b))
            assert same.all(), col
        else:
            have = [None if v is None or (isinstance(v, float) and math.isnan(v)) else str(v) for v in got]
            expect = [None if pd.isna(v) else str(v) for v in want[col]]
            assert have == expect, col
    assert df["feasible"].map(lambda v: v is None or type(v) is bool).all()


@pytest.mark.parametrize("name", SCHEMAS)
def test_old_file_is_migrated_in_place_and_reads_as_before(name, tmp_path):
    path = _copy(name, tmp_path)
    info = read_run_info(path)
    assert _version(path) == name[-1]
    df = read_results(path)
    assert _version(path) == "3" and read_run_info(path) == info
    assert_as_the_previous_release_read(df, name)
    assert list(df.columns) == list(CORE_COLUMNS)
    # The status each row's reason tells; every row of these files has one.
    assert df["status"].notna().all()
    assert (df["status"] == "converged").eq(df["converged"]).all()
    assert set(df.loc[df["reason"].str.startswith("selection failed", na=False), "status"]) == {"selection_failed"}
    # Read again from the new tables: the same frame.
    again = read_results(path)
    pd.testing.assert_frame_equal(again, df)
    conn = sqlite3.connect(path)
    tables = {n: t for n, t in conn.execute("SELECT name, type FROM sqlite_master")}
    (tasks,) = conn.execute("SELECT COUNT(*) FROM tasks").fetchone()
    conn.close()
    assert tables["results"] == "view" and tables["tasks"] == tables["measurements"] == "table"
    assert tasks == len(df.drop_duplicates(["repetition", "k", "method"]))
    if name == "schema2":
        statuses = set(df["status"])
        assert {"converged", "max_steps", "infeasible", "settled", "selection_failed"} <= statuses
        declared = read_declarations(path)
        assert {(d["model"], d["name"]) for d in declared} == {
            ("physical", n) for n in ("feasible", "settle_time", "residual_error", "contacts", "min_distance",
                                      "leader_displacement")}
        assert next(d for d in declared if d["name"] == "settle_time")["time"] is True


@pytest.mark.parametrize("name", SCHEMAS)
def test_old_file_that_must_not_change_is_read_as_it_is(name, tmp_path, monkeypatch):
    import leaderlab.experiments._results_db as rdb

    path = _copy(name, tmp_path)
    before = path.read_bytes()
    # migrate=False, a file without write permission (root included), a writer holding it, a
    # connection that cannot write: each reads the old tables, the same frame, the file intact.
    frames = [read_results(path, migrate=False)]
    path.chmod(0o444)
    frames.append(read_results(path))
    path.chmod(0o644)
    lock = WriterLock(path)  # as a writer of the previous release holds it while it runs
    try:
        frames.append(read_results(path))
    finally:
        lock.release()
    with monkeypatch.context() as m:
        m.setattr(rdb.os, "access", lambda *a, **k: False)
        frames.append(read_results(path))
    assert path.read_bytes() == before and _version(path) == name[-1]
    for df in frames:
        assert_as_the_previous_release_read(df, name)
        assert list(df.columns) == list(CORE_COLUMNS)
    migrated = read_results(path)
    for df in frames:
        pd.testing.assert_frame_equal(df, migrated, check_dtype=True)


def test_old_file_resumes_under_its_config(tmp_path):
    # The stored config's hash is the one this release computes for the same file (a config
    # without objectives hashes as before the key existed): nothing is recomputed.
    path = _copy("schema2", tmp_path)
    before = read_results(path, migrate=False)
    summary = run_sweep(load_config(DATA / "schema2.toml"), path, executor="serial", quiet=True)
    assert summary["tasks_computed"] == 0 and summary["finished"] and _version(path) == "3"
    after = read_results(path)
    # The resumed run declares today's observables of its models (euler's and saturated's lag
    # behind moving leaders, issue 22, and changing links, issue 23): columns with nothing
    # measured; the rest as before.
    from leaderlab.dynamics._links import LINK_OBSERVABLES

    new = [c for c in after.columns if c not in before.columns]
    allowed = {"lag_max", "lag_mean", "tracking_time", "tracking_error"} | {o.name for o in LINK_OBSERVABLES}
    assert set(new) <= allowed and {o.name for o in LINK_OBSERVABLES} <= set(new)
    assert after[new].isna().all().all()
    pd.testing.assert_frame_equal(after[list(before.columns)], before)


def test_compare_results_reads_old_and_new_files_alike(tmp_path, capsys):
    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
    try:
        import compare_results
    finally:
        sys.path.pop(0)
    old = _copy("schema2", tmp_path)
    new = tmp_path / "new.sqlite"
    shutil.copy(old, new)
    read_results(new)  # migrated
    before = old.read_bytes()
    assert compare_results.main(str(old), str(new)) == 0
    assert "IDENTICAL" in capsys.readouterr().out and old.read_bytes() == before
    conn = sqlite3.connect(new)
    conn.execute("UPDATE simulations SET rate = rate * (1 + 2e-16) WHERE model = 'euler' AND rate > 0")
    conn.commit()
    conn.close()
    assert compare_results.main(str(old), str(new)) == 1
    assert "DIFFERENT in: rate" in capsys.readouterr().out


@pytest.mark.parametrize("converged, reason, status", [
    (True, None, "converged"),
    (False, "selection failed: exact_1d needs a connected path or ring graph", "selection_failed"),
    (False, "3 followers in components without a leader never converge to the leaders (rate 0)", "leaderless"),
    (False, "explicit Euler is unstable: dt * lambda_max(L_FF) = 2.1 >= 2, the iteration diverges (lower dt)",
     "diverged"),
    (False, "the states are too large for float64 arithmetic: max |x| == 1e+300", "overflow"),
    (False, "limit infeasible with bodies: 45 pairs of limit positions closer than two radii; not settled either",
     "infeasible"),
    (False, "settled before reaching the limit (a leader was pushed)", "settled"),
    (False, "criterion not met within max_steps == 12000 steps", "max_steps"),
    (False, "convergence time 3.1 s is beyond the horizon max_steps * dt = 2 s", "max_steps"),
    (False, "something a later release may say", None),
])
def test_status_of_a_row_stored_without_one(converged, reason, status):
    assert status_from_reason(converged, reason) == status


def test_schema_1_and_2_writers_rows_get_written_beside_new_ones(tmp_path):
    # A new writer on a migrated file stores its rows in the new tables, beside the old ones.
    path = _copy("schema1", tmp_path)
    cfg = read_run_info(path)["config"]
    with ResultsDB(path) as db:
        db.open_run(cfg, read_run_info(path)["config_hash"], n_tasks=1, n_rows=1)
        n = len(db.done_keys())
        assert db.write([{"repetition": 9, "k": 1, "method": "random", "model": "euler", "network_seed": 1,
                          "attempt": 0, "leaders": "[0]", "rate": 1.0, "time": 2.0, "steps": 2000,
                          "converged": True, "status": "converged", "reason": None, "selection_seconds": 0.0,
                          "simulation_seconds": 0.0, "max_speed": 0.5}]) == 1
        assert len(db.done_keys()) == n + 1
    df = read_results(path)
    assert len(df) == 19 and df.iloc[-1]["repetition"] == 9 and df.iloc[-1]["time"] == 2.0


def test_this_release_computes_the_same_rows_and_the_status_their_reasons_told(tmp_path):
    # The fixture's sweep again (every model, bodies and a failed selection included): every
    # column but the timings as the previous release stored it, floats bit for bit, and each
    # run's own status equal to the one told from the old reason.
    new = tmp_path / "again.sqlite"
    run_sweep(load_config(DATA / "schema2.toml"), new, executor="serial", quiet=True)
    got = read_results(new)
    assert_as_the_previous_release_read(_with_old_timings(got), "schema2")
    old = read_results(_copy("schema2", tmp_path))
    assert got["status"].tolist() == old["status"].tolist()


def _with_old_timings(df):
    want = pd.read_csv(DATA / "schema2_read_results.csv")
    return df.assign(selection_seconds=want["selection_seconds"].to_numpy(),
                     simulation_seconds=want["simulation_seconds"].to_numpy(),
                     run_id=want["run_id"].to_numpy())
