"""The SQLite results database: schema, idempotent writes, inf round trip, refusals."""

import math
import sqlite3

import numpy as np
import pytest

from leaderlab import LeaderlabError
from leaderlab.experiments._results_db import CORE_COLUMNS, ResultsDB, read_results, read_run_info

CONFIG = {"name": "t", "seed": 1, "ks": [1], "methods": {"random": {"method": "random"}}}
CONTRACT_COLUMNS = ["run_id", "repetition", "k", "method", "model", "network_seed", "attempt", "leaders",
                    "rate", "time", "steps", "converged", "reason", "selection_seconds",
                    "simulation_seconds"]


def row(rep=0, k=1, model="euler", converged=True, time=1.5, rate=0.25):
    return {"repetition": rep, "k": k, "method": "random", "model": model, "network_seed": 2**62 + 5,
            "attempt": 0, "leaders": "[3]", "rate": rate, "time": time if converged else math.inf,
            "steps": 1500, "converged": converged, "reason": None if converged else "max_steps",
            "selection_seconds": 0.01, "simulation_seconds": 0.02, "max_speed": 0.1}


def test_round_trip_and_idempotent_writes(tmp_path):
    path = tmp_path / "r.sqlite"
    with ResultsDB(path) as db:
        db.open_run(CONFIG, "h1", n_tasks=2, n_rows=2)
        assert db.write([row(0), row(1, converged=False, rate=float("nan"))]) == 2
        assert db.write([row(0), row(1)]) == 0  # same keys: ignored, first rows kept
        db.add_wall_seconds(1.25, finished=True)
    df = read_results(path)
    assert list(df.columns[: len(CONTRACT_COLUMNS)]) == CONTRACT_COLUMNS
    assert len(df) == 2
    assert df["converged"].dtype == bool and df["converged"].tolist() == [True, False]
    assert df["time"].tolist() == [1.5, math.inf]
    assert df["reason"].tolist() == [None, "max_steps"]
    assert math.isnan(df["rate"][1])
    assert df["network_seed"][0] == 2**62 + 5 and df["steps"].dtype == np.int64
    info = read_run_info(path)
    assert info["config"] == CONFIG and info["config_hash"] == "h1"
    assert info["finished"] is not None and info["wall_seconds"] == 1.25
    assert {"numpy", "scipy", "scikit-learn", "python"} <= set(info["versions"])
    assert sqlite3.connect(path).execute("PRAGMA journal_mode").fetchone()[0] == "wal"


def test_same_config_reopens_the_run_different_config_is_refused(tmp_path):
    path = tmp_path / "r.sqlite"
    with ResultsDB(path) as db:
        run_id = db.open_run(CONFIG, "h1", n_tasks=1, n_rows=1)
        db.write([row()])
    with ResultsDB(path) as db:
        assert db.open_run(CONFIG, "h1", n_tasks=1, n_rows=1) == run_id
        assert db.done_keys() == {(0, 1, "random", "euler")}
    other = dict(CONFIG, seed=2)
    with ResultsDB(path) as db, pytest.raises(LeaderlabError, match=r"different config \(differs in: seed\)"):
        db.open_run(other, "h2", n_tasks=1, n_rows=1)
    assert len(read_results(path)) == 1


def test_bad_paths(tmp_path):
    with pytest.raises(LeaderlabError, match="directory .* does not exist"):
        ResultsDB(tmp_path / "missing" / "r.sqlite")
    with pytest.raises(LeaderlabError, match="it is a directory"):
        ResultsDB(tmp_path)
    junk = tmp_path / "junk.sqlite"
    junk.write_bytes(b"not a database at all" * 100)
    with pytest.raises(LeaderlabError, match="cannot use results database"):
        ResultsDB(junk)
    assert junk.read_bytes() == b"not a database at all" * 100
    other = tmp_path / "other.sqlite"
    sqlite3.connect(other).execute("CREATE TABLE x (a)")
    with pytest.raises(LeaderlabError, match="not a leaderlab results database"):
        ResultsDB(other)
    with pytest.raises(LeaderlabError, match="does not exist"):
        read_results(tmp_path / "nope.sqlite")
    with pytest.raises(LeaderlabError, match="not a leaderlab results database"):
        read_results(other)


def test_reading_leaves_no_wal_files_and_works_read_only(tmp_path, monkeypatch):
    import leaderlab.experiments._results_db as rdb

    path = tmp_path / "odd ?#name.sqlite"   # characters that would end a file: URI unescaped
    with ResultsDB(path) as db:
        db.open_run(CONFIG, "h1", n_tasks=1, n_rows=1)
        db.write([row()])
    assert len(read_results(path)) == 1 and read_run_info(path)["rows"] == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == [path.name]
    # Without write permission the reader connects read-only, and still reads everything.
    monkeypatch.setattr(rdb.os, "access", lambda *a, **k: False)
    assert len(read_results(path)) == 1 and read_run_info(path)["rows"] == 1


# -- schema 3: tasks, simulations, measurements, declarations ----------------------------------
_V1_RESULTS = """CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE runs (run_id INTEGER PRIMARY KEY, name TEXT NOT NULL, config TEXT NOT NULL,
    config_hash TEXT NOT NULL UNIQUE, versions TEXT NOT NULL, started TEXT NOT NULL, finished TEXT,
    wall_seconds REAL NOT NULL DEFAULT 0, n_tasks INTEGER NOT NULL, n_rows INTEGER NOT NULL);
CREATE TABLE results (run_id INTEGER NOT NULL REFERENCES runs(run_id), repetition INTEGER NOT NULL,
    k INTEGER NOT NULL, method TEXT NOT NULL, model TEXT NOT NULL, network_seed INTEGER NOT NULL,
    attempt INTEGER NOT NULL, leaders TEXT NOT NULL, rate REAL, time REAL, steps INTEGER,
    converged INTEGER NOT NULL, reason TEXT, selection_seconds REAL, simulation_seconds REAL,
    max_speed REAL, PRIMARY KEY (run_id, repetition, k, method, model));
INSERT INTO meta VALUES ('schema_version', '1');
INSERT INTO runs VALUES (1, 't', '{"name": "t", "seed": 1, "ks": [1], "methods": {"random": {"method": "random"}}}',
    'h1', '{}', '2024-01-01', NULL, 0, 2, 2);
INSERT INTO results VALUES (1, 0, 1, 'random', 'euler', 5, 0, '[3]', 0.25, 1.5, 1500, 1, NULL, 0.01, 0.02, 0.1);
"""

BODY_COLUMNS = ["feasible", "settle_time", "residual_error", "contacts", "min_distance", "leader_displacement"]
BODIES = {"feasible": False, "settle_time": 12.5, "residual_error": 0.3, "contacts": 7, "min_distance": 0.0738,
          "leader_displacement": 0.02}


def _v1(path):
    conn = sqlite3.connect(path)
    conn.executescript(_V1_RESULTS)
    conn.commit()
    conn.close()


def _tables(path):
    conn = sqlite3.connect(path)
    try:
        return {name: kind for name, kind in conn.execute("SELECT name, type FROM sqlite_master "
                                                          "WHERE type IN ('table', 'view')")}
    finally:
        conn.close()


def test_version_1_database_is_migrated_and_keeps_its_rows(tmp_path):
    path = tmp_path / "old.sqlite"
    _v1(path)
    with ResultsDB(path) as db:
        db.open_run(CONFIG, "h1", n_tasks=2, n_rows=2)
        assert db.done_keys() == {(0, 1, "random", "euler")}
        body = row(0, model="physical", converged=False) | {"observables": BODIES}
        unsettled = row(1, model="physical", converged=False) | {
            "observables": dict.fromkeys(BODY_COLUMNS) | {"feasible": True, "settle_time": math.inf}}
        assert db.write([body, unsettled]) == 2
    conn = sqlite3.connect(path)
    version = conn.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchone()[0]
    conn.close()
    assert version == "3"
    assert _tables(path)["results"] == "view" and _tables(path)["simulations"] == "table"
    df = read_results(path).set_index(["repetition", "model"])
    old = df.loc[(0, "euler")]
    assert old["time"] == 1.5 and old["feasible"] is None and math.isnan(old["settle_time"])
    assert old["status"] == "converged"
    new = df.loc[(0, "physical")]
    assert new["feasible"] is False
    assert new["settle_time"] == 12.5 and new["contacts"] == 7 and new["min_distance"] == 0.0738
    unsettled = df.loc[(1, "physical")]
    assert unsettled["feasible"] is True and unsettled["settle_time"] == math.inf
    assert math.isnan(unsettled["residual_error"])


def test_version_1_database_read_only_is_read_as_it_is(tmp_path, monkeypatch):
    import leaderlab.experiments._results_db as rdb

    path = tmp_path / "old.sqlite"
    _v1(path)
    before = path.read_bytes()
    # As the reader sees a file it may not write (chmod does not stop root).
    monkeypatch.setattr(rdb.os, "access", lambda *a, **k: False)
    df = read_results(path)
    assert list(df.columns) == list(CORE_COLUMNS) and len(df) == 1
    assert df["feasible"].iloc[0] is None and math.isnan(df["settle_time"].iloc[0])
    assert df["status"].iloc[0] == "converged"
    assert path.read_bytes() == before


def test_one_row_per_task_per_simulation_and_long_measurements(tmp_path):
    path = tmp_path / "r.sqlite"
    cfg = dict(CONFIG, models={"euler": {"model": "euler"}, "bodies": {"model": "physical"}})
    with ResultsDB(path) as db:
        db.open_run(cfg, "h1", n_tasks=1, n_rows=2)
        objectives = {"spread": 2.5, "missing": None}
        assert db.write([row(0, model="euler") | {"status": "converged", "objectives": objectives},
                         row(0, model="bodies", converged=False) | {
                             "status": "settled", "observables": BODIES, "objectives": objectives}]) == 2
    conn = sqlite3.connect(path)
    try:
        assert conn.execute("SELECT repetition, k, method, network_seed, attempt, leaders, selection_seconds "
                            "FROM tasks").fetchall() == [(0, 1, "random", 2**62 + 5, 0, "[3]", 0.01)]
        assert conn.execute("SELECT model, status, time, converged FROM simulations ORDER BY model").fetchall() == [
            ("bodies", "settled", None, 0), ("euler", "converged", 1.5, 1)]
        long = conn.execute("SELECT model, name, value FROM measurements ORDER BY model, name").fetchall()
        declared = conn.execute("SELECT model, name, role, unit, kind, time FROM declarations").fetchall()
    finally:
        conn.close()
    # The objective once per task (model ""), a None not stored, a bool as 0/1.
    assert long == [("", "spread", 2.5)] + sorted(("bodies", k, float(v)) for k, v in BODIES.items())
    assert ("bodies", "settle_time", "observable", "s", "float", 1) in declared
    assert ("bodies", "feasible", "observable", "", "bool", 0) in declared
    df = read_results(path)
    # A column per measurement present or declared: "missing" is neither; euler declares the lag
    # behind moving leaders (issue 22) and the changing links' observables (issue 23), not
    # measured here.
    from leaderlab.dynamics._links import LINK_OBSERVABLES

    motion = ["lag_max", "lag_mean", "tracking_time", "tracking_error"]
    links = [o.name for o in LINK_OBSERVABLES]
    assert [c for c in df.columns if c not in links] == list(CORE_COLUMNS) + motion + ["spread"]
    assert set(links) <= set(df.columns) and df[motion + links].isna().all().all()
    assert df["spread"].tolist() == [2.5, 2.5]
    assert df["feasible"].tolist() == [False, None] and df["contacts"].tolist()[0] == 7
    assert df["status"].tolist() == ["settled", "converged"]
    assert {d["name"] for d in df.attrs["declarations"]} == set(BODY_COLUMNS) | set(motion) | set(links)


def test_a_migration_that_fails_leaves_the_old_file_as_it_was(tmp_path, monkeypatch):
    import leaderlab.experiments._results_db as rdb

    path = tmp_path / "old.sqlite"
    _v1(path)
    before = read_results_of_copy(path, tmp_path)

    def broken(conn, run_id, declarations):
        # Halfway: the new tables made and filled, the old one not yet dropped.
        raise sqlite3.OperationalError("disk I/O error (simulated)")

    monkeypatch.setattr(rdb, "SCHEMA2_OBSERVABLES", rdb.SCHEMA2_OBSERVABLES)
    monkeypatch.setattr(rdb, "_legacy_rows", lambda conn: [(1, 0, 2, "random", "physical", 5, 0, "[3]", 0.25, None,
                                                            9, 0, "x", 0.01, 0.02, 0.1, 1, None, 0.5, 3, 0.1, 0.0)])
    monkeypatch.setattr(rdb, "_insert_declarations", broken)
    with pytest.raises(LeaderlabError, match="simulated"):
        ResultsDB(path)
    assert "simulations" not in _tables(path) and _tables(path)["results"] == "table"
    monkeypatch.undo()
    assert read_results(path).equals(before)


def read_results_of_copy(path, tmp_path):
    import shutil

    copy = tmp_path / "copy.sqlite"
    shutil.copy(path, copy)
    return read_results(copy)
