"""Moving leaders and inertia in sweeps (issue 22): the config keys, bad values refused before
anything is written, rows that carry the models' observables and the lag objectives, the study
presets, and the report's section read from the rows."""

import math

import numpy as np
import pytest

import leaderlab as ll
from leaderlab import LeaderlabError
from leaderlab.experiments._config import load_config, make_network
from leaderlab.experiments._presets import preset
from leaderlab.experiments._results_db import read_results
from leaderlab.experiments._sweep import run_sweep
from leaderlab.selection import objective_score

SMALL = {"name": "motion", "seed": 3, "repetitions": 2, "ks": [1, 3], "error": 1e-6,
         "network": {"generator": "random_geometric", "n": 16, "side": 4.0, "radius": 2.0},
         "methods": {"random": {}, "kmeans": {}, "lag_greedy": {}},
         "objectives": ["lag", "mean_lag"],
         "models": {"euler": {}, "saturated": {},
                    "euler_moving": {"model": "euler", "leader_velocity": [0.05, 0.0]},
                    "saturated_moving": {"model": "saturated", "leader_velocity": [0.05, 0.0]},
                    "double_integrator": {"k_p": 1.0, "k_d": 4.0},
                    "saturated_inertia": {"model": "saturated", "accel_max": 0.5}}}


def test_config_keys_load_and_are_checked():
    cfg = load_config(SMALL)
    assert cfg["models"]["euler_moving"] == {"model": "euler", "leader_velocity": [0.05, 0.0]}
    bad = dict(SMALL, models={"m": {"model": "euler", "leader_velocity": [math.nan, 0.0]}})
    with pytest.raises(LeaderlabError, match="leader_velocity"):
        load_config(bad)
    bad = dict(SMALL, models={"m": {"model": "double_integrator", "k_d": 0.0}})
    with pytest.raises(LeaderlabError, match="k_d"):
        load_config(bad)
    bad = dict(SMALL, models={"m": {"model": "euler", "waypoints": {"3": [[1.0, 1.0]]}}})
    with pytest.raises(LeaderlabError, match="need leader_speed"):
        load_config(bad)


def test_a_bad_motion_config_exits_2_and_writes_nothing(tmp_path, capsys):
    from leaderlab.cli import main

    cfg = tmp_path / "bad.toml"
    cfg.write_text('name = "bad"\nks = [1]\n[network]\ngenerator = "random_geometric"\nn = 10\n'
                   '[methods.random]\n[models.m]\nmodel = "euler"\nleader_velocity = [inf, 0.0]\n')
    db = tmp_path / "r.sqlite"
    assert main(["run", str(cfg), "--db", str(db)]) == 2
    err = capsys.readouterr().err
    assert "leader_velocity" in err and err.count("\n") == 1
    assert not db.exists()


@pytest.fixture(scope="module")
def motion_db(tmp_path_factory):
    db = tmp_path_factory.mktemp("motion") / "r.sqlite"
    run_sweep(load_config(SMALL), db, executor="serial", quiet=True)
    return db


@pytest.fixture(scope="module")
def rows(motion_db):
    return read_results(motion_db)


def test_rows_carry_the_observables_and_the_objectives(rows):
    cfg = load_config(SMALL)
    moving = rows[rows["model"] == "euler_moving"]
    assert len(moving) == 2 * 2 * 3 and moving["lag_max"].notna().all()
    assert rows[rows["model"] == "euler"]["lag_max"].isna().all()
    dbl = rows[rows["model"] == "double_integrator"]
    assert dbl["critical_lambda_min"].eq(4.0).all()
    for _, r in moving.head(4).iterrows():
        net = make_network(cfg["network"], seed=int(r["network_seed"]))
        leaders = np.array(eval(r["leaders"]))  # noqa: S307 - a JSON list of ints we wrote
        again = ll.simulate(net, leaders, model="euler", leader_velocity=(0.05, 0.0), error=1e-6)
        assert r["lag_max"] == again.lag_max and r["time"] == again.time
        # lag_max is 0.05 times the lag objective (max hitting time) of the same leaders.
        # (within the run's error, 1e-6 m, of the tracking target)
        assert r["lag_max"] == pytest.approx(0.05 * objective_score(net, leaders, "lag"), abs=2e-6)
        assert r["lag"] == pytest.approx(objective_score(net, leaders, "lag"), rel=1e-12)
        d = dbl[(dbl["repetition"] == r["repetition"]) & (dbl["k"] == r["k"]) & (dbl["method"] == r["method"])]
        assert d["lambda_min"].iloc[0] == pytest.approx(ll.convergence_rate(net, leaders), rel=1e-9)


def test_the_report_section_from_the_rows(rows, tmp_path):
    from leaderlab.report._claims import evaluate_claims
    from leaderlab.report._motion import SETTINGS, motion_blocks, motion_claims, motion_figures

    claims = motion_claims(rows)
    assert set(claims) == {"static", "moving", "inertia"}
    for name, (_, roles) in SETTINGS.items():
        want = evaluate_claims(rows, numbers=(1, 2, 3, 4, 5), roles=dict(roles))
        assert [c.status for c in claims[name]] == [c.status for c in want]
    figs = motion_figures(rows, tmp_path)
    assert figs[0].files["png"].exists()
    blocks = motion_blocks(rows, figs)
    table = next(b for b in blocks if b[0] == "table")
    assert [r[0] for r in table[2]] == ["1", "2", "3", "4", "5"]
    assert [r[2:] for r in table[2]] == [[claims[s][i].status for s in claims] for i in range(5)]
    # Claim 1's readings: one row per setting and evaluable part, the part's own status, band
    # sentence and power note.
    readings = next(b for b in blocks if b[0] == "table" and b[1][0] == "setting")
    want = [[SETTINGS[s][0], p.name, p.status, p.sentence, p.power or "(decided at every k)"]
            for s in claims for p in claims[s][0].parts if p.status != "not evaluable"]
    assert readings[2] == want and len(want) == 6


def test_the_figure_draws_the_means_by_method_and_k(rows):
    import matplotlib

    matplotlib.use("Agg")
    from leaderlab.report._motion import _by_k, plot_by_k

    fig = matplotlib.figure.Figure()
    ax = fig.subplots()
    lines = plot_by_k(_by_k(rows, "euler_moving", "lag_max"), ax=ax)
    moving = rows[rows["model"] == "euler_moving"]
    for line in lines:
        g = moving[moving["method"] == line.get_label()].groupby("k")["lag_max"].mean()
        np.testing.assert_array_equal(line.get_xdata(), g.index.to_numpy())
        np.testing.assert_allclose(line.get_ydata(), g.to_numpy(), rtol=1e-15)


@pytest.mark.parametrize("name", ["beyond-paper-motion", "beyond-paper-motion-quick"])
def test_the_study_presets(name):
    cfg = preset(name)
    assert cfg["repetitions"] == (30 if name == "beyond-paper-motion" else 2)
    assert cfg["seed"] == preset("paper")["seed"]
    assert set(cfg["methods"]) >= {"greedy", "random", "max_degree", "average_degree", "kmeans", "huge_random",
                                   "eigenvector_greedy", "top_single", "lag_greedy"}
    assert cfg["models"]["euler_moving"]["leader_velocity"] == [0.05, 0.0]
    d = cfg["models"]["double_integrator"]
    crit = d["k_d"] ** 2 / (4 * d["k_p"])
    # Inside the rates the methods reach at k = 1..9 on the paper's networks (1.8 to 64 1/s).
    assert 1.8 < crit < 64


def test_leaderlab_report_with_the_motion_database(motion_db, rows, tmp_path, capsys):
    from leaderlab.cli import main
    from leaderlab.report._motion import motion_claims

    out = tmp_path / "rep"
    assert main(["report", str(motion_db), "--out", str(out), "--no-network", "--formats", "png",
                 "--motion", str(motion_db)]) == 0
    printed = capsys.readouterr().out
    claims = motion_claims(rows)
    for setting, cs in claims.items():
        assert f"  {setting}: " + ", ".join(f"claim {c.number} {c.status}" for c in cs) in printed
    md = (out / "report.md").read_text()
    assert "## Leaders that move, robots with inertia" in md
    assert (out / "motion_lag_time.png").exists() and (out / "inertia_time.png").exists()
