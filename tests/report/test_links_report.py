"""The section "Changing links": its tables on a known table, and the rate-over-time figure's
data against the runs' own samples."""

import numpy as np
import pandas as pd
import pytest

import leaderlab as ll
from leaderlab.report._links import lost_share, plot_rate_over_time, prediction_share, rate_over_time


def test_lost_share_and_prediction_share():
    df = pd.DataFrame({"model": ["euler_links"] * 4, "method": ["kmeans", "kmeans", "random", "random"],
                       "lost_followers": [0, 1, 2, 0], "prediction_right": [True, True, False, True]})
    t = lost_share(df)
    got = dict(zip(t["method"], t["lost_share"]))
    assert got == {"kmeans": 0.5, "random": 0.5}
    assert prediction_share(df) == {"euler_links": 0.75}


def test_rate_over_time_draws_the_runs_samples():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    net = ll.random_geometric_network(40, side=6.0, seed=3)
    series = rate_over_time(net, {"a": [0, 1], "b": [2, 9, 20]}, model="euler")
    r = ll.simulate(net, [0, 1], model="euler", link_radius=3.0)
    assert np.array_equal(series["a"][1], r.info["links"]["rates"])
    fig, ax = plt.subplots()
    lines = plot_rate_over_time(series, ax=ax)
    assert [ln.get_label() for ln in lines] == ["a", "b"]
    assert np.array_equal(lines[0].get_ydata(), series["a"][1])
    plt.close(fig)


def test_links_blocks_on_a_known_table():
    from _synthetic import synthetic_results

    from leaderlab.report._links import SETTINGS, links_blocks
    from leaderlab.report._report import render_markdown

    methods = ("kmeans", "random")
    means = {(m, label): (1.0 if m == "kmeans" else 2.0) * (1.5 if "saturated" in label else 1.0)
             for m in methods for labels in SETTINGS.values() for label in labels}
    df = synthetic_results(means, ks=range(1, 4), repetitions=6)
    # Every random run on the links of saturated_links loses a follower, no other run does.
    df["lost_followers"] = ((df["model"] == "saturated_links") & (df["method"] == "random")).astype(int)
    df["prediction_right"] = np.where(df["model"].str.contains("_"), df["repetition"] < 3, None)
    blocks = links_blocks(df)
    assert blocks[0] == ("h", 2, "Changing links")
    claims = next(b for b in blocks if b[0] == "table")
    assert claims[1][2:] == list(SETTINGS)
    lost = [b for b in blocks if b[0] == "table"][1]
    assert lost[1] == ["model", "runs", "kmeans", "random"]
    by_model = {r[0]: r[1:] for r in lost[2]}
    assert by_model["saturated_links"] == ["36", "0.0%", "100.0%"] and by_model["euler"] == ["36", "0.0%", "0.0%"]
    text = render_markdown(blocks)
    assert "## Changing links" in text and "euler_links 50.0%" in text
    # Without a changing-link setting there is no section.
    assert links_blocks(df[df["model"].isin(["euler", "saturated"])]) == []


def test_links_figure_redraws_the_network_and_draws_each_method(tmp_path):
    import json

    from leaderlab.report._links import links_figure

    cfg = {"network": {"generator": "random_geometric", "n": 40, "side": 6.0, "radius": 3.0,
                       "weights": [0.0, 50.0]},
           "models": {"saturated_links": {"model": "saturated", "link_radius": 3.0}}}
    df = pd.DataFrame({"model": ["saturated_links"] * 2, "method": ["a", "b"], "repetition": [0, 0],
                       "k": [2, 2], "network_seed": [3, 3], "leaders": [json.dumps([0, 1]), json.dumps([2, 9])]})
    rec = links_figure(df, {"config": cfg}, tmp_path, formats=("png",))
    assert not rec.skipped and rec.files["png"].exists() and "k = 2" in rec.caption
    assert links_figure(df, {"config": {}}, tmp_path).skipped


def test_reproduce_runs_the_links_study_full_and_quick():
    from leaderlab import LeaderlabError
    from leaderlab.experiments._presets import preset
    from leaderlab.report._reproduce import study_preset

    assert study_preset("links") == "links" and study_preset("links", quick=True) == "links-quick"
    full, quick = preset("links"), preset("links-quick")
    assert set(full["models"]) == set(quick["models"]) and quick["repetitions"] < full["repetitions"]
    assert full["repetitions"] >= 30
    with pytest.raises(LeaderlabError, match="tiny-quick"):
        study_preset("tiny", quick=True)
