"""Selection objectives on sweep rows: the config's ``objectives`` (default none: the paper's
rows and config hashes as before), scored once per task on its leaders and stored for every row
of the task, in the measurements table and as one column of the wide table."""

import json
import sqlite3

import numpy as np
import pandas as pd
import pytest

from leaderlab import LeaderlabError
from leaderlab._declare import Objective
from leaderlab.experiments._config import config_hash, load_config, make_network
from leaderlab.experiments._presets import preset
from leaderlab.experiments._results_db import read_declarations, read_results, read_run_info
from leaderlab.experiments._sweep import run_sweep
from leaderlab.selection._objectives import OBJECTIVES

SMALL = {"name": "obj", "seed": 2, "repetitions": 2, "ks": [1, 3], "models": ["euler", "physical"],
         "error": 1e-4, "max_steps": 2000,
         "network": {"generator": "random_geometric", "n": 10, "side": 3.0, "radius": 1.5},
         "methods": {"random": {}, "max_degree": {}, "exact_1d": {}}}


def _degree_sum(net, leaders):
    # An objective of our own: the leaders' summed weighted degree (higher is better).
    return float(np.asarray(net.degrees)[np.asarray(leaders)].sum())


@pytest.fixture
def degree_sum(monkeypatch):
    obj = Objective("degree_sum", "1/s", "higher", "the leaders' summed weighted degree", score=_degree_sum)
    monkeypatch.setitem(OBJECTIVES, "degree_sum", obj)
    return obj


def test_no_objectives_by_default_and_the_paper_hashes_as_before(tmp_path):
    import shutil
    from pathlib import Path

    cfg = preset("paper-quick")
    assert cfg["objectives"] == []
    # The hash of a config without objectives leaves the key out: a file of the previous
    # release (its hash stored then) resumes. The fixture's hash was computed by main d3aa592.
    data = Path(__file__).parent / "data"
    shutil.copy(data / "schema2.sqlite", tmp_path / "old.sqlite")
    stored = read_run_info(tmp_path / "old.sqlite")["config_hash"]
    assert config_hash(load_config(data / "schema2.toml")) == stored


def test_objectives_are_checked_at_load(degree_sum, monkeypatch):
    assert load_config(dict(SMALL, objectives=["degree_sum"]))["objectives"] == ["degree_sum"]
    assert config_hash(load_config(dict(SMALL, objectives=["degree_sum"]))) != config_hash(load_config(SMALL))
    for value, words in ((["nope"], "unknown objective 'nope'; valid: rate, spacing, lag, mean_lag, degree_sum"),
                         (["degree_sum", "degree_sum"], "listed twice"),
                         (["rate"], "column of every row already"),
                         (7, "must be a list")):
        with pytest.raises(LeaderlabError, match=f"config: objectives: .*{words}"):
            load_config(dict(SMALL, objectives=value))
    monkeypatch.setitem(OBJECTIVES, "contacts", Objective("contacts", "", "lower", "x", score=_degree_sum))
    with pytest.raises(LeaderlabError, match="also an observable of model 'physical'"):
        load_config(dict(SMALL, objectives=["contacts"]))


def test_objectives_are_scored_once_per_task_and_stored_on_every_row(degree_sum, tmp_path):
    db = tmp_path / "o.sqlite"
    run_sweep(dict(SMALL, objectives=["degree_sum"]), db, executor="serial", quiet=True)
    df = read_results(db)
    assert df.columns[-1] == "degree_sum" and len(df) == 2 * 2 * 3 * 2
    cfg = read_run_info(db)["config"]
    for (rep, k, method), g in df.groupby(["repetition", "k", "method"]):
        assert len(g) == 2 and g["degree_sum"].nunique(dropna=False) == 1
        if method == "exact_1d":  # its selection fails on these networks: nothing to score
            assert g["degree_sum"].isna().all() and set(g["status"]) == {"selection_failed"}
            continue
        net = make_network(cfg["network"], seed=int(g["network_seed"].iloc[0]))
        assert g["degree_sum"].iloc[0] == _degree_sum(net, json.loads(g["leaders"].iloc[0]))
    conn = sqlite3.connect(db)
    try:
        (stored,) = conn.execute("SELECT COUNT(*) FROM measurements WHERE name = 'degree_sum' AND model = ''").fetchone()
    finally:
        conn.close()
    assert stored == 2 * 2 * 2  # once per task that selected leaders
    declared = [d for d in read_declarations(db) if d["role"] == "objective"]
    assert declared == [{"model": "", "name": "degree_sum", "role": "objective", "unit": "1/s", "better": "higher",
                         "kind": "float", "time": False, "description": "the leaders' summed weighted degree"}]
    # The rows without objectives are those of the same sweep without them, bit for bit.
    plain = tmp_path / "p.sqlite"
    run_sweep(SMALL, plain, executor="serial", quiet=True)
    timings = ["selection_seconds", "simulation_seconds"]
    a = read_results(plain).drop(columns=timings)
    b = df.drop(columns=timings + ["degree_sum"])
    assert a.equals(b)


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_export_writes_the_status_observables_and_objectives(degree_sum, tmp_path, suffix):
    from leaderlab.cli import main

    db = tmp_path / "o.sqlite"
    run_sweep(dict(SMALL, repetitions=1, ks=[1], objectives=["degree_sum"]), db, executor="serial", quiet=True)
    df = read_results(db)
    out = tmp_path / f"rows{suffix}"
    assert main(["export", str(db), "-o", str(out)]) == 0
    back = pd.read_csv(out) if suffix == ".csv" else pd.read_parquet(out)
    assert list(back.columns) == list(df.columns)
    assert back["status"].tolist() == df["status"].tolist()
    np.testing.assert_array_equal(back["degree_sum"].to_numpy(float), df["degree_sum"].to_numpy(float))
    np.testing.assert_array_equal(back["settle_time"].to_numpy(float), df["settle_time"].to_numpy(float))
    phys = df["model"] == "physical"
    flags = [None if pd.isna(v) else bool(v) for v in back.loc[phys, "feasible"]]
    assert flags == df.loc[phys, "feasible"].tolist() and None in flags and False in flags
