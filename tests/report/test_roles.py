"""Roles as data: which model plays "without limits", "with limits" and "bodies", and which
observable is its time; given by the paper's defaults, a sweep config's [report.roles] or --role."""

import json

import numpy as np
import pytest

from leaderlab import LeaderlabError
from leaderlab._roles import Role, check_role_table, parse_role, resolve_roles
from leaderlab.cli import main
from leaderlab.experiments._config import config_diff, config_hash, load_config
from leaderlab.experiments._sweep import run_sweep
from leaderlab.report import _figures, plot
from leaderlab.report._claims import evaluate_claims
from leaderlab.report._rows import rate_model

from _synthetic import synthetic_results

FAST = ("random", "max_degree", "average_degree", "kmeans", "greedy")


def _two_models():
    """k-means best and max degree worst with limits; the reverse order without them."""
    without = dict(zip(FAST, (20.0, 8.0, 21.0, 30.0, 22.0)))
    with_ = dict(zip(FAST, (40.0, 60.0, 41.0, 30.0, 42.0)))
    means = {**{(m, "euler"): t for m, t in without.items()}, **{(m, "saturated"): t for m, t in with_.items()}}
    return synthetic_results(means, ks=[1, 2, 3], repetitions=8)


def _statuses(claims):
    return [(c.number, c.status, tuple((p.status, tuple(p.counts.values())) for p in c.parts)) for c in claims]


# -- the vocabulary -------------------------------------------------------------------------------
def test_roles_parse_and_layer_over_the_papers():
    assert parse_role("bodies=physical:settle_time") == Role("bodies", "physical", "settle_time")
    assert parse_role(" limits = epuck2 ") == Role("limits", "epuck2", "time")
    r = resolve_roles()
    assert {n: (x.model, x.time) for n, x in r.items()} == {
        "no_limits": ("euler", "time"), "limits": ("saturated", "time"), "bodies": ("physical", "settle_time")}
    r = resolve_roles({"limits": "epuck2"}, {"limits": Role("other", "physical", "settle_time"), "bodies": None})
    assert r["limits"] == Role("limits", "physical", "settle_time") and r["bodies"] is None
    assert r["no_limits"].label == "without physical limits (euler)"
    assert r["limits"].label == "with physical limits (physical, settle_time)"
    for bad, words in (("limits", "expected NAME=MODEL"), ("limitz=euler", "unknown role 'limitz'"),
                       ("limits=", "is not a model label"), ("limits=euler:settle time", "is not a name"),
                       ("limits=1x", "is not a model label")):
        with pytest.raises(LeaderlabError, match=words):
            parse_role(bad)
    with pytest.raises(LeaderlabError, match="unknown role"):
        resolve_roles({"nope": "euler"})
    assert check_role_table({"limits": "epuck2:time"}) == {"limits": "epuck2"}


def test_rate_model_is_the_first_model_playing_a_role():
    roles = resolve_roles()
    assert rate_model({"saturated", "euler"}, roles) == "euler"
    assert rate_model({"saturated", "physical"}, roles) == "saturated"
    assert rate_model({"physical", "continuous"}, roles) == "physical"
    assert rate_model({"epuck2", "continuous"}, roles) == "continuous"  # none plays: sorted
    assert rate_model({"epuck2", "continuous"}, resolve_roles({"limits": "epuck2"})) == "epuck2"
    assert rate_model(set(), roles) is None


# -- the claims read the models through their roles ------------------------------------------------
def test_swapping_the_roles_is_swapping_the_models_in_the_data():
    df = _two_models()
    swapped = evaluate_claims(df, roles={"no_limits": "saturated", "limits": "euler"})
    relabelled = df.assign(model=df["model"].map({"euler": "saturated", "saturated": "euler"}))
    reference = evaluate_claims(relabelled)
    assert _statuses(swapped) == _statuses(reference)
    for a, b in zip(swapped, reference):
        for pa, pb in zip(a.parts, b.parts):
            assert [c["evidence"] for c in pa.cells] == [c["evidence"] for c in pb.cells]
    # The defaults: k-means best with limits only; max degree worst with limits.
    default = {c.number: c for c in evaluate_claims(df)}
    assert [p.status for p in default[1].parts] == ["does not hold", "holds"]
    assert [p.status for p in {c.number: c for c in swapped}[1].parts] == ["holds", "does not hold"]
    assert default[3].parts[0].status == "holds" and "saturated model" in default[3].parts[0].rule
    assert default[1].parts[1].name == "with physical limits (saturated)"


def test_an_unplayed_role_leaves_its_parts_not_evaluable():
    claims = evaluate_claims(_two_models(), roles={"no_limits": None}, numbers=[1, 3])
    assert [p.status for p in claims[0].parts] == ["not evaluable", "holds"]
    assert "a model playing no_limits" in claims[0].parts[0].note
    assert claims[1].parts[1].status == "not evaluable"  # good for small k without limits


def test_figures_draw_each_role_s_model(tmp_path, monkeypatch):
    drawn = {}
    real = plot.plot_metric_vs_k

    def spy(summary, metric="time", methods=None, *, model=None, ax=None, title=None, **kw):
        drawn[title.split(":")[0]] = (metric, model)
        return real(summary, metric, methods, model=model, ax=ax, title=title, **kw)

    monkeypatch.setattr(plot, "plot_metric_vs_k", spy)
    df = _two_models()
    recs = {r.name: r for r in _figures.build_figures(df, tmp_path, formats=("png",), network=False,
                                                      roles={"no_limits": "saturated", "limits": None})}
    assert drawn["fig1a"] == ("time", "saturated") and drawn["fig2b"] == ("time", "saturated")
    assert recs["fig1b"].skipped == "no model plays limits" and recs["fig2c"].skipped
    assert not recs["fig1a"].skipped and not recs["fig3a"].skipped


# -- configs and the command line ------------------------------------------------------------------
TINY = {"name": "roles", "seed": 2, "repetitions": 3, "ks": [1, 2], "models": ["euler", "saturated"],
        "error": 1e-4, "max_steps": 100000,
        "network": {"generator": "random_geometric", "n": 10, "side": 3.0, "radius": 1.5},
        "methods": {"random": {}, "max_degree": {}, "kmeans": {}}}


def test_config_report_roles_are_checked_at_load_and_not_part_of_the_run():
    cfg = load_config(dict(TINY, report={"roles": {"no_limits": "saturated", "limits": "euler:time"}}))
    assert cfg["report"] == {"roles": {"no_limits": "saturated", "limits": "euler"}}
    plain = load_config(TINY)
    assert "report" not in plain and config_hash(cfg) == config_hash(plain)
    assert config_diff(cfg, plain) == []
    for report, words in (({"roles": {"limits": "epuck2"}}, "report.roles.limits: model 'epuck2' is not one"),
                          ({"roles": {"limitz": "euler"}}, "unknown role 'limitz'"),
                          ({"roles": {"limits": "euler:"}}, "observable '' is not a name"),
                          ({"roles": ["euler"]}, "must be a table"),
                          ({"colours": {}}, "report.colours: unknown key"), ("euler", "report: must be a table")):
        with pytest.raises(LeaderlabError, match=words):
            load_config(dict(TINY, report=report))


@pytest.fixture(scope="module")
def swapped_db(tmp_path_factory):
    db = tmp_path_factory.mktemp("roles") / "r.sqlite"
    run_sweep(dict(TINY, report={"roles": {"no_limits": "saturated", "limits": "euler"}}), db,
              executor="serial", quiet=True)
    return db


def _status(argv):
    """The exit status of the command line (argparse's usage errors exit)."""
    try:
        return main(argv)
    except SystemExit as exc:
        return exc.code


def test_report_reads_the_roles_of_the_run_config_and_of_role_options(swapped_db, tmp_path, capsys):
    from leaderlab.experiments._results_db import read_results

    rows = read_results(swapped_db)
    assert main(["report", str(swapped_db), "--out", str(tmp_path / "a"), "--no-network", "--formats", "png"]) == 0
    md = (tmp_path / "a" / "report.md").read_text()
    assert "without physical limits: saturated (time); with physical limits: euler (time)" in md
    assert "with physical limits (euler)" in md
    expected = {c.number: c.status for c in evaluate_claims(rows, roles={"no_limits": "saturated",
                                                                          "limits": "euler"})}
    out = capsys.readouterr().out
    assert all(f"  claim {n}: {s}" in out for n, s in expected.items())
    # --role overrides the config, role by role.
    assert main(["report", str(swapped_db), "--out", str(tmp_path / "b"), "--no-network", "--formats", "png",
                 "--role", "limits=saturated"]) == 0
    md = (tmp_path / "b" / "report.md").read_text()
    assert "without physical limits: saturated (time); with physical limits: saturated (time)" in md
    assert sorted(expected) == [1, 2, 3, 4, 5, 6]


@pytest.mark.parametrize("role, words", [
    ("limits=epuck2", "model 'epuck2' is not in the results (models: euler, saturated)"),
    ("bodies=euler:settle_time", "model 'euler' does not measure 'settle_time'"),
    ("limits=euler:no_such_column", "the results have no observable 'no_such_column'"),
    ("limits=euler:rate", "'rate' is not a time of model 'euler'"),
    ("limits=saturated:steps", "'steps' is not a time of model 'saturated'"),
    ("nobody=euler", "unknown role 'nobody'"),
])
def test_a_role_the_data_cannot_play_is_one_line_exit_2_and_nothing_written(swapped_db, tmp_path, capsys, role,
                                                                               words):
    out = tmp_path / "never"
    assert _status(["report", str(swapped_db), "--out", str(out), "--role", role]) == 2
    err = capsys.readouterr().err.strip()
    assert words in err and "\n" not in err and not out.exists()


def test_reproduce_refuses_a_role_before_any_sweep(tmp_path, capsys):
    from leaderlab.report._reproduce import reproduce

    with pytest.raises(LeaderlabError, match="model 'epuck2' is not run by 'tiny'"):
        reproduce(tmp_path / "out", preset_name="tiny", roles={"limits": "epuck2"}, executor="serial", quiet=True)
    assert not (tmp_path / "out").exists()
    assert _status(["reproduce", "--preset", "tiny", "--out", str(tmp_path / "cli"), "--role", "limits=epuck2",
                    "--role", "limits=euler"]) == 2
    assert "given twice" in capsys.readouterr().err and not (tmp_path / "cli").exists()


def test_the_papers_constants_are_where_the_library_reads_them():
    import inspect

    import leaderlab._paper as paper
    from leaderlab import simulate
    from leaderlab.dynamics._saturated import V_MAX
    from leaderlab.experiments._optimality import FULL_KS

    params = inspect.signature(simulate).parameters
    assert (params["error"].default, params["dt"].default, params["max_steps"].default) == (5e-10, 1e-3, 2_000_000)
    assert (paper.ERROR, paper.DT, paper.MAX_STEPS) == (5e-10, 1e-3, 2_000_000)
    assert V_MAX == paper.SPEED_LIMIT == 0.154 and FULL_KS[:9] == paper.FIGURE_KS == tuple(range(1, 10))
    assert plot.METHOD_LABELS["huge_random"] == "huge random (10000 draws)"
    assert np.isclose(paper.WEIGHTS[1], 50.0) and paper.N_AGENTS == 100


@pytest.mark.parametrize("report, words", [({"roles": {"limits": 5}}, "limits == 5, must be text"),
                                           ({"roles": {"spy": "euler"}}, "unknown role 'spy'"),
                                           (["roles"], "config report: must be a table")])
def test_a_stored_config_s_roles_are_checked_when_read(swapped_db, tmp_path, capsys, report, words):
    import shutil
    import sqlite3

    db = tmp_path / "copy.sqlite"
    shutil.copy(swapped_db, db)
    with sqlite3.connect(db) as conn:
        (text,) = conn.execute("SELECT config FROM runs").fetchone()
        conn.execute("UPDATE runs SET config = ?", (json.dumps(dict(json.loads(text), report=report)),))
    conn.close()
    assert _status(["report", str(db), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert words in err and "results database" in err and "\n" not in err
    assert not (tmp_path / "out").exists()
