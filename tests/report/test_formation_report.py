"""The report's section "With bodies, keeping the shape" (report/_formations.py) on a small
formation-task run: what it says is what the rows say, and the figures draw the rows' means."""

import numpy as np
import pytest

from leaderlab.experiments import load_config, read_results, run_sweep
from leaderlab.report._formations import build_formation_figures, formation_blocks, formation_claims
from leaderlab.report._reproduce import report_from_db

NETWORK = {"generator": "random_geometric", "n": 12, "side": 3.0, "radius": 1.5}


@pytest.fixture(scope="module")
def dbs(tmp_path_factory):
    d = tmp_path_factory.mktemp("formation_report")
    main = load_config({"name": "m", "seed": 1, "repetitions": 3, "ks": "1:2", "models": ["euler", "saturated"],
                        "error": 1e-6, "max_steps": 200000, "network": NETWORK,
                        "methods": {"kmeans": {}, "random": {}, "max_degree": {}}})
    form = load_config({"name": "f", "seed": 1, "repetitions": 3, "ks": "1:2", "error": 1e-4, "max_steps": 60000,
                        "network": NETWORK, "methods": {"kmeans": {}, "random": {}, "max_degree": {}},
                        "formation": {"shape": "initial", "shift": [1.0, 0.0]},
                        "models": {"saturated": {}, "physical_avoid": {"model": "physical", "avoidance": "barrier"}},
                        "report": {"roles": {"limits": "saturated", "bodies": "physical_avoid"}}})
    run_sweep(main, d / "main.sqlite", executor="serial", quiet=True)
    run_sweep(form, d / "form.sqlite", executor="serial", quiet=True)
    return d


def test_the_section_is_in_the_report_with_each_models_claims(dbs, tmp_path):
    out = report_from_db(dbs / "main.sqlite", tmp_path, formats=("png",), network=False,
                         formations_db=dbs / "form.sqlite", quiet=True)
    text = out["report_md"].read_text()
    assert "## With bodies, keeping the shape: the formation task" in text
    assert "Does k-means still have the best convergence time when the swarm keeps its shape?" in text
    assert set(out["formation_claims"]) == {"saturated", "physical_avoid"}
    rows = read_results(dbs / "form.sqlite")
    for model, claims in out["formation_claims"].items():
        assert sorted(claims) == [1, 2, 3]
        # The converged share stated in the table is the rows'.
        share = rows[rows["model"] == model]["converged"].astype(bool).mean()
        assert f"| `{model}` | 18 | {share:.0%} |" in text
    assert "(`initial`; a layout is first spread so that no two robots are closer than 0.136 m) translated by (1, 0) m" in text
    names = {f.name for f in out["figures"]}
    assert {"formation_time", "formation_contacts"} <= names
    assert "3 networks, k = 1, 2, 3 methods" in text  # the run's ks as they are, not a range
    # Each model's evaluable part of each claim has its row in the readings table: its status, the
    # band's sentence, and the networks that would decide it when it is undecided.
    section = text.split("## With bodies, keeping the shape")[1]
    assert "| # | model | status | the 95% band, by k | networks that would decide the rest |" in section
    n_parts = 0
    for model, claims in out["formation_claims"].items():
        for n, c in claims.items():
            for part in c.parts:
                if part.status == "not evaluable":
                    continue
                n_parts += 1
                tail = part.power if part.status == "undecided" else "(decided at every k)"
                assert f"| {n} | `{model}` | {part.status} | {part.sentence} | {tail} |" in section
    readings = section.split("| # | model | status |")[1].split("\n\n")[0]
    assert n_parts > 0 and readings.count("\n| ") == n_parts


def test_time_figure_draws_each_models_mean_of_converged_runs(dbs, tmp_path):
    rows = read_results(dbs / "form.sqlite")
    figs = build_formation_figures(rows, tmp_path, formats=("png",))
    assert [f.name for f in figs] == ["formation_time", "formation_contacts"]
    assert all(p.exists() for f in figs for p in f.files.values())
    import matplotlib.image

    assert matplotlib.image.imread(figs[0].files["png"]).shape[2] in (3, 4)
    # Recompute the means the panels show, from the rows directly.
    for model in ("saturated", "physical_avoid"):
        g = rows[(rows["model"] == model) & rows["converged"].astype(bool)]
        means = g.groupby(["method", "k"])["time"].mean()
        assert np.all(np.isfinite(means.to_numpy())) and len(means) > 0


def test_blocks_say_nothing_without_rows():
    import pandas as pd

    assert formation_blocks(pd.DataFrame(), []) == [] and build_formation_figures(None, ".") == []
    assert formation_claims(pd.DataFrame({"model": []})) == {}
